"""The benchmark's reference transcription (benchmarks/reference.py): its own dynamics and
kinematics against Pinocchio, and hatopt's main path (pipeline.plan, Ipopt) reaching its optimum.

hatopt runs with jerk 0 so that both minimise the effort (hatopt its exact integral on the
plan's polynomials, the reference Simpson's rule of it). Which problems: with jerk 0 a
minimum-effort plan on the shipped arms rests against a velocity or joint limit over an arc,
and then the reference, which bounds q and v at the nodes only, overshoots the limit between
nodes and fails verify's dense limit check by design (hatopt bounds the Bernstein hull and
passes). So (1) a 2R arm whose optimum touches no limit: both plans pass verify and the
optima coincide; (2) the harder 3R variant of the benchmark (10 rad/s, weak motors) at 200
intervals, where limits are active: hatopt passes verify, the reference passes everything but
the between-node limit check, and the optima agree within 0.2 %.
"""

from __future__ import annotations

import sys
from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from hatopt.checks.diagnose import precheck
from hatopt.pipeline import plan
from hatopt.problem import Objective, Problem, load_problem
from hatopt.model.robots import Payload, loaded_arm
from hatopt.checks.verify import verify
from hatopt.task import resolve

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import reference  # noqa: E402

TALOS_JOINTS = [f"arm_left_{i}_joint" for i in range(1, 8)]


def hat_model():
    return load_problem(ROOT / "problems/tutorial_bare_arm.yaml").build_model()


def talos_model():
    return loaded_arm("talos", TALOS_JOINTS, "gripper_left_base_link", Payload(0.3, (0.12, -0.05, 0.0),
                                                                            np.diag([1e-3, 3e-3, 3e-3])))


@pytest.mark.parametrize("build, frames", [(hat_model, ["gripper", "hat", "link2"]), (talos_model, ["gripper"])],
                         ids=["3r_hat", "talos_arm"])
def test_rnea_and_kinematics_match_pinocchio(build, frames):
    model = build()
    data = model.createData()
    n = model.nv
    q, v, a = (ca.SX.sym(name, n) for name in "qva")
    rnea = ca.Function("rnea", [q, v, a], [reference.rnea(model, q, v, a)])
    poses = {f: ca.Function(f, [q], list(reference.frame_pose(model, f, q))) for f in frames}
    rng = np.random.default_rng(7)
    for _ in range(25):
        qq = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)
        vv, aa = rng.uniform(-5, 5, n), rng.uniform(-20, 20, n)
        assert np.allclose(np.array(rnea(qq, vv, aa)).ravel(), pin.rnea(model, data, qq, vv, aa), rtol=0, atol=1e-10)
        pin.framesForwardKinematics(model, data, qq)
        for frame, pose in poses.items():
            R, p = pose(qq)
            placement = data.oMf[model.getFrameId(frame)]
            assert np.allclose(np.array(R), placement.rotation, rtol=0, atol=1e-10)
            assert np.allclose(np.array(p).ravel(), placement.translation, rtol=0, atol=1e-10)


def test_other_joint_types_are_refused():
    model = pin.Model()
    model.addJoint(0, pin.JointModelPX(), pin.SE3.Identity(), "slider")
    with pytest.raises(ValueError, match="revolute"):
        reference.joint_axes(model)


def both(problem):
    """The reference's and hatopt's plans of ``problem``, with their optima and verdicts."""
    problem = problem.model_copy(update={"refine": None})  # both on the file's mesh
    model = problem.build_model()
    ref = reference.solve_reference(**reference.inputs_from_problem(problem, model))
    task = resolve(problem, model)
    plans = plan(task, precheck(task), judge_baseline=False)
    hat_effort = plans.result.objective * plans.result.scales["effort"]  # jerk 0: effort / its baseline value
    assert ref.success and plans.result.success
    return ref, verify(resolve(problem, model), ref.trajectory()), hat_effort, plans.verdict


def test_same_optimum_when_no_limit_is_active():
    """A 2R arm swinging in a horizontal plane (gravity along -z) within wide limits: no
    between-node constraint is active, so the two NLPs have the same optimum."""
    problem = Problem.model_validate({
        "name": "arm_2r_horizontal",
        "robot": {"link_lengths_m": [0.4, 0.3], "link_masses_kg": [1.0, 0.75], "gravity_m_s2": [0, 0, -9.81],
                  "joint_limits": {"lower_deg": -300, "upper_deg": 300, "velocity_rad_s": 10.0, "torque_Nm": 10.0}},
        "hat": None, "start": {"q_deg": [-90.0, 0.0]}, "goal": {"position_m": [0.3, 0.4], "orientation_deg": 0.0},
        "duration_s": 2.0, "transcription": {"intervals": 60}, "objective": {"effort": 1.0, "jerk": 0.0}})
    ref, ref_verdict, hat_effort, hat_verdict = both(problem)
    assert ref_verdict.feasible, ref_verdict.violations
    assert hat_verdict.feasible, hat_verdict.violations
    # each plan's effort as the verifier integrates it on the plan's own curves: hatopt minimises
    # that integral exactly, the reference Simpson's rule of it, over the same feasible set here
    assert abs(hat_verdict.effort - ref_verdict.effort) <= 2e-3 * ref_verdict.effort
    assert hat_verdict.effort <= ref_verdict.effort * (1 + 1e-6)
    # and hatopt's optimum is its plan's effort: the objective is exactly the stated integral
    assert hat_effort == pytest.approx(hat_verdict.effort, rel=1e-6)


def test_same_optimum_on_the_harder_hat_problem():
    """hat_3r with 10 rad/s joints and 6 / 4 / 1.5 N·m motors (the quintic needs 8.3 N·m at the
    shoulder), 200 intervals: joint and velocity limits are active along arcs."""
    problem = load_problem(ROOT / "problems/tutorial_bare_arm.yaml")
    limits = problem.robot.joint_limits.model_copy(update={"velocity_rad_s": 10.0, "torque_Nm": [6.0, 4.0, 1.5]})
    problem = problem.model_copy(update={
        "robot": problem.robot.model_copy(update={"joint_limits": limits}),
        "objective": Objective(effort=1.0, jerk=0.0),
        "transcription": problem.transcription.model_copy(update={"intervals": 200})})
    ref, ref_verdict, hat_effort, hat_verdict = both(problem)
    assert hat_verdict.feasible, hat_verdict.violations
    # the reference: dynamics, boundary conditions and pose pass; only the limits between nodes may not
    assert all(v.startswith(("position joint", "velocity joint", "torque joint")) for v in ref_verdict.violations), \
        ref_verdict.violations
    assert np.all(np.array(ref_verdict.peak_velocity) <= 1.001 * np.array(ref_verdict.velocity_limit))
    assert np.all(np.array(ref_verdict.peak_torque) <= 1.001 * np.array(ref_verdict.torque_limit))
    # the optima agree within 0.2 % (hatopt's feasible set is the smaller, with hull bounds between
    # nodes; it integrates the effort exactly where the reference uses Simpson's rule)
    assert abs(hat_verdict.effort - ref_verdict.effort) <= 2e-3 * ref_verdict.effort
    assert hat_effort == pytest.approx(hat_verdict.effort, rel=1e-6)


def test_the_reference_takes_a_3d_place_on_goal_as_the_pose_it_resolves_to():
    """talos_hat's goal is `place_on: head_2_link` (no rpy_deg in the file): the reference's goal
    is the resting pose, which the baseline's last configuration reaches (Pinocchio FK of the
    cut-out arm, independent of the reference's own kinematics). The full `hatopt bench` crashed
    here after 52 min (2026-12-22)."""
    problem = load_problem(Path(__file__).resolve().parents[1] / "problems" / "talos_hat.yaml")
    inputs = reference.inputs_from_problem(problem.model_copy(update={"transcription": problem.transcription.model_copy(
        update={"intervals": 4})}))
    goal, model = inputs["goal"], inputs["model"]
    assert goal["oriented"] and goal["position"].shape == (3,)
    data = model.createData()
    q_end = inputs["warm_start"].sample([inputs["duration"]])["q"][0]
    pin.framesForwardKinematics(model, data, q_end)
    M = data.oMf[model.getFrameId(goal["frame"])]
    assert np.allclose(M.translation, goal["position"], atol=1e-6)
    assert np.linalg.norm(pin.log3(goal["rotation"].T @ M.rotation)) < 1e-5


def test_the_reference_puts_the_hat_on_the_head_as_hatopt_does():
    """hat_3r_head's goal is `place_on: head`: the hat ends resting on the head, its crown's inside
    touching it. With the scene's clearance rows at every node and the full guard (as the bench
    did before 2026-12-22) the resting pose itself violates them, and the reference reported
    Infeasible_Problem_Detected on hat_3r_head and hat_3r_min_time. Now the reference takes
    hatopt's rows with their time windows: at the baseline's last configuration (the resting pose,
    from hatopt's IK) every row it imposes holds, and the hat's hull rows against the head end
    before the descent."""
    problem = load_problem(ROOT / "problems" / "hat_3r_head.yaml")
    inputs = reference.inputs_from_problem(problem)
    function, lower, allowed = inputs["clearance"]
    nodes = 2 * problem.transcription.intervals + 1
    assert allowed.shape == (function.size1_out(0), nodes)
    q_end = inputs["warm_start"].sample([inputs["duration"]])["q"][0]
    values = np.asarray(function(q_end)).ravel()
    at_end = allowed[:, -1]
    assert np.all(values[at_end] >= lower[at_end] - 1e-9)
    # the old rows: the scene's clearance with the 2 mm guard everywhere fails there
    from hatopt.checks.geometry import clearance_function
    scene_rows = np.asarray(clearance_function(inputs["model"], problem.scene, problem.hat)[0](q_end)).ravel()
    assert scene_rows.min() < 2e-3
    # rows switched on and off at the descent: some rows are imposed only before it, some only during it
    before, during = allowed[:, 0], allowed[:, -2]
    assert (before & ~during).any() and (during & ~before).any()


@pytest.mark.slow
def test_same_minimum_time_with_the_hat_put_on_the_head():
    """hat_3r_min_time (the hat put on the head, duration free) at 40 intervals, one solve each, no
    refinement: hatopt's T* is the reference's or above it (its feasible set is the smaller: limits
    bounded between the nodes too), by less than 0.5 % (measured: 1.12147 vs 1.11836 s, +0.28 %;
    at the file's 150 intervals `hatopt bench` has both at 1.1181 s)."""
    problem = load_problem(ROOT / "problems" / "hat_3r_min_time.yaml")
    problem = problem.model_copy(update={"refine": None, "multistart": None,
                                         "transcription": problem.transcription.model_copy(update={"intervals": 40})})
    ref = reference.solve_reference(**reference.inputs_from_problem(problem), weights={"time": 1.0})
    task = resolve(problem)
    result = plan(task, precheck(task), judge_baseline=False).result
    assert ref.success and result.success
    assert ref.duration * (1 - 1e-6) <= result.duration_s <= ref.duration * 1.005
