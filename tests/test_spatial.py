"""Arms in 3-D: a 7-joint arm cut out of Talos puts a hat on its own head.

The whole pipeline runs as for the planar arms (numerical IK + quintic baseline, collocation,
independent verification, report and plots), and the results are checked against
references that do not share its code: forward kinematics of the full Talos model (every
other joint at its reference pose) for the final pose, pin.rnea for the torques, and the
verifier's per-interval re-integration with pin.aba for the dynamics.
"""

from __future__ import annotations

import json

import numpy as np
import pinocchio as pin
import pytest

from conftest import ROOT, run_cli, solved
from hatopt.problem import ProblemError, load_problem, parse_problem
from hatopt.model.robots import _example_robot

TALOS = ROOT / "problems" / "talos_hat.yaml"


@pytest.fixture(scope="module")
def talos():
    return solved(TALOS)  # the shipped file: one start (multistart: false), refined; minutes


@pytest.mark.slow  # a Talos solve with the body's and the hat's capsules: minutes
@pytest.mark.solves("talos_hat")
def test_the_optimum_puts_the_hat_on_the_head_clear_of_the_body_and_the_baseline_does_not(talos):
    """The optimiser keeps the body's and the hat's capsules (and the wrist's joint ranges) apart
    and brings the crown down the head's axis; coal on the robot's collision meshes and the
    hat's (every pair that matters, 1 kHz) finds every pair apart along the optimum but the
    crown's inside on the head, where it rests. The quintic to the same IK solution comes in
    sideways, presses the crown's inside into the head and breaks joint 5's velocity limit."""
    assert talos.result.success
    verdict, baseline = talos.verdict, talos.baseline_verdict
    assert verdict.feasible, verdict.violations
    assert verdict.body_pairs_checked > 600 and verdict.min_clearance_m > 0
    assert verdict.placement["axis_offset_m"] < 5e-3 and abs(verdict.placement["brim_tilt_deg"]) < 1
    assert -1e-3 <= verdict.placement["crown_inside_distance_m"] <= 5e-4  # resting on the head
    assert verdict.placement["descent"]["max_lateral_m"] <= 2e-3
    assert not baseline.feasible
    kinds = sorted(v.split(" ")[0] for v in baseline.violations)
    assert kinds == ["clearance:", "descent:", "velocity"], baseline.violations
    assert any("hat/crown_inside vs head_2_link" in v and "deeper than the 1 mm allowed" in v for v in baseline.violations)
    assert verdict.effort < 0.6 * baseline.effort  # 411 vs 847 N²m²s measured


G1 = ROOT / "problems" / "g1_hat.yaml"
HUMANOIDS = [pytest.param(TALOS, id="talos", marks=pytest.mark.solves("talos_hat")),
             pytest.param(G1, id="g1", marks=pytest.mark.solves("g1_hat"))]


@pytest.mark.slow  # a G1 solve with the body's and the hat's capsules: 8 minutes
@pytest.mark.solves("g1_hat")
def test_g1_puts_the_hat_on_its_head_clear_of_its_body_and_the_baseline_does_not():
    """The second humanoid, judged by the same gate: coal on G1's meshes and the hat's at 1 kHz
    finds the optimum clear of the body, the crown centred and level on the head and lowered
    down its axis; the quintic to the same IK solution never comes down the axis and pushes the
    crown's top into the head."""
    run = solved(G1)
    verdict, baseline = run.verdict, run.baseline_verdict
    assert run.result.success and verdict.feasible, verdict.violations
    assert verdict.body_pairs_checked > 150 and verdict.min_clearance_m > 0
    assert verdict.placement["axis_offset_m"] < 5e-3 and abs(verdict.placement["brim_tilt_deg"]) < 1
    assert -1e-3 <= verdict.placement["crown_inside_distance_m"] <= 5e-4  # resting on the head
    assert verdict.placement["descent"]["max_lateral_m"] <= 2e-3
    assert np.all(np.abs(run.result.trajectory.sample(run.result.trajectory.knots)["v"]) <= 3.0 + 1e-6)  # the cap
    assert not baseline.feasible
    assert any(v.startswith("clearance: hat/crown_top vs head_link") for v in baseline.violations), baseline.violations
    assert verdict.effort < 0.5 * baseline.effort  # 11.3 vs 46.0 N²m²s measured


@pytest.mark.slow  # the same solves
@pytest.mark.parametrize("path", HUMANOIDS)
def test_final_pose_measured_on_the_full_robot(path):
    """Put the plan's final joint angles into the full robot's model (not the cut-out arm)."""
    run = solved(path)
    problem = run.problem
    robot = _example_robot(problem.robot.name)
    full, q = robot.model, robot.q0.copy()
    for name, value in zip(problem.robot.joints, run.result.trajectory.sample([run.result.duration_s])["q"][0]):
        q[full.idx_qs[full.getJointId(name)]] = value
    data = full.createData()
    pin.framesForwardKinematics(full, data, q)
    # the grasp as the file states it, on the full robot's hand
    placement = data.oMf[full.getFrameId(problem.robot.tip_frame)] * problem.robot.grasp.placement()
    assert np.allclose(placement.translation, problem.goal.position_m, atol=1e-6)
    assert np.linalg.norm(pin.log3(run.task.goal.rotation.T @ placement.rotation)) < 1e-6
    # at rest: the gripper's y axis straight down (the crown up), its x axis (along the brim) at the yaw
    yaw = np.radians(problem.goal.grasp_yaw_deg)
    assert np.allclose(placement.rotation[:, 1], [0, 0, -1], atol=1e-6)
    assert np.allclose(placement.rotation[:, 0], [np.cos(yaw), np.sin(yaw), 0], atol=1e-6)


@pytest.mark.slow  # the same solves
@pytest.mark.parametrize("path", HUMANOIDS)
def test_torques_are_inverse_dynamics_of_the_motion(path):
    talos = solved(path)
    model = talos.model
    data = model.createData()
    trajectory = talos.result.trajectory
    samples = trajectory.sample(trajectory.knots)
    for q, v, a, tau in zip(samples["q"], samples["v"], samples["a"], samples["tau"]):
        assert np.allclose(pin.rnea(model, data, q, v, a), tau, atol=1e-8)
    assert np.all(np.abs(samples["tau"]) <= model.effortLimit * (1 + 1e-6))


@pytest.mark.slow  # a Talos solve through the CLI, figures included: minutes
def test_cli_writes_the_report_and_the_3d_figures(tmp_path):
    result = run_cli("solve", TALOS, "--out", tmp_path)
    assert result.returncode == 0, result.stderr  # the optimum keeps clear of the robot's own body
    folder = tmp_path / "talos_hat"
    assert sorted(p.name for p in folder.glob("*.png")) == ["joints.png", "path3d.png", "snapshots.png", "torques.png"]
    assert (folder / "animation.gif").stat().st_size > 50_000 and (folder / "animation.html").stat().st_size > 1e6
    report = json.loads((folder / "report.json").read_text())
    assert report["goal"]["place_on"] == "head_2_link" and report["resting"]["contact"] == "hat/crown_inside"
    assert report["planners"]["collocation"]["feasible"] and not report["planners"]["baseline"]["feasible"]
    assert report["planners"]["collocation"]["body_pairs_checked"] > 400


@pytest.mark.parametrize("change,message", [
    (("arm_left_7_joint]", "arm_left_7_jont]"), "robot.joints.6 (line 18): talos has no joint 'arm_left_7_jont'; "
                                                "did you mean 'arm_left_7_joint'?"),
    (("tip_frame: gripper_left_base_link", "tip_frame: left_hand"), "robot.tip_frame (line 19): talos has no frame "
                                                                    "'left_hand'"),
    (("q_deg: [21.9, 53.2, -46.3, -79.3, 139.0, -43.3, -0.3]", "q_deg: [21.9, 53.2, -46.3, -79.3, 139.0, -43.3]"),
     "start.q_deg: has 6 values but the arm has 7 joints"),
    (("q_deg: [21.9, 53.2,", "q_deg: [94.8, 53.2,"), "start.q_deg.0 (line 35): joint arm_left_1_joint starts at 94.8 "
                                                     "deg, outside its URDF limits [-90, 30] deg"),
    (("place_on: head_2_link", "place_on: head_3_link"), "goal.place_on (line 42): talos has no collision mesh on a "
                                                         "link 'head_3_link'; links with one: "),
    (("grasp_yaw_deg: -75", "grasp_yaw_deg: [-75]"), "goal.grasp_yaw_deg (line 43): "),
    (("  crown: {radius_m: 0.10, height_m: 0.12, wall_m: 0.005}", ""),
     "goal.place_on (line 42): needs a hat with a hollow crown"),
    (("duration_s: 3.0", "duration_s: 3.0\nduration_bounds_s: [2.0, 1.0]"),
     "duration_bounds_s (line 48): lower bound 2 s is not below the upper bound 1 s"),
    (("duration_s: 3.0", "duration_s: 3.0\nscene: {margin_m: 0.02}"), "scene (line 48): obstacles are supported for planar "
                                                                      "arms only"),
    (("tip_frame: gripper_left_base_link", "tip_frame: gripper_left_base_link\n  velocity_cap_rad_s: [1, 2]"),
     "robot.velocity_cap_rad_s (line 20): has 2 values but the arm has 7 joints"),
    (("tip_frame: gripper_left_base_link", "tip_frame: gripper_left_base_link\n  velocity_cap_rad_s: -1"),
     "robot.velocity_cap_rad_s"),
])
def test_bad_spatial_files_name_the_field(change, message):
    text = TALOS.read_text()
    assert change[0] in text
    with pytest.raises(ProblemError) as caught:
        parse_problem(text.replace(*change), "talos.yaml")
    assert message in str(caught.value), str(caught.value)


def test_a_velocity_cap_lowers_the_urdfs_limits_and_only_those_above_it():
    text = TALOS.read_text()
    urdf = parse_problem(text, "talos.yaml").build_model().velocityLimit
    capped = parse_problem(text.replace("tip_frame: gripper_left_base_link",
                                        "tip_frame: gripper_left_base_link\n  velocity_cap_rad_s: 2.5"),
                           "talos.yaml").build_model().velocityLimit
    assert urdf.min() < 2.5 < urdf.max()  # Talos's URDF: 1.95 to 5.9 rad/s
    assert np.array_equal(capped, np.minimum(urdf, 2.5))
    per_joint = [1, 2, 3, 4, 5, 6, 7]
    capped = parse_problem(text.replace("tip_frame: gripper_left_base_link",
                                        f"tip_frame: gripper_left_base_link\n  velocity_cap_rad_s: {per_joint}"),
                           "talos.yaml").build_model().velocityLimit
    assert np.array_equal(capped, np.minimum(urdf, per_joint))


def test_an_unreachable_spatial_goal_is_reported_before_any_solver(tmp_path):
    path = tmp_path / "far.yaml"
    text = TALOS.read_text()
    goal = text[text.index("goal:\n"):text.index("duration_s:")]
    path.write_text(text.replace(goal, "goal: {position_m: [0.0, 0.04, 3.0], rpy_deg: [-90, 0, -75]}\n"))
    result = run_cli("solve", path, "--out", tmp_path / "out", "--no-plots")
    assert result.returncode == 1 and "Traceback" not in result.stderr
    report = json.loads((tmp_path / "out" / "talos_hat" / "report.json").read_text())
    assert report["impossible"] and "not reached by frame 'gripper'" in report["reasons"][0]


def test_the_shipped_spatial_problem_loads_as_one():
    problem = load_problem(TALOS)
    assert not problem.robot.planar and problem.robot.n_joints == 7


def test_the_planar_workspace_command_refuses_a_3d_arm_in_one_line(tmp_path):
    result = run_cli("workspace", TALOS, "--out", tmp_path)
    assert result.returncode == 2 and "Traceback" not in result.stderr
    assert "planar arms" in result.stderr and not any(tmp_path.iterdir())
