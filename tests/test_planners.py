"""The baseline and the optimum on the shipped problems, judged by the independent verifier."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from conftest import PROBLEMS, ROOT, SPATIAL, solved
from hatopt.problem import Discretisation as Transcription, Objective


def test_quintic_boundary_conditions_and_goal_pose(hat_3r):
    trajectory = hat_3r.baseline.trajectory
    problem, model = hat_3r.problem, hat_3r.model
    ends = trajectory.sample([0.0, problem.duration_s])
    np.testing.assert_allclose(ends["q"][0], problem.q_start, atol=1e-15)
    np.testing.assert_allclose(ends["q"][1], hat_3r.baseline.goal_solution.q, atol=1e-15)
    np.testing.assert_allclose(ends["v"], 0.0, atol=1e-15)
    np.testing.assert_allclose(ends["a"], 0.0, atol=1e-12)
    # the goal configuration puts the gripper where the tutorial asks, by Pinocchio FK
    data = model.createData()
    pin.framesForwardKinematics(model, data, ends["q"][1])
    placement = data.oMf[model.getFrameId("gripper")]
    np.testing.assert_allclose(placement.translation[:2], [0.0, 0.5], atol=1e-12)
    np.testing.assert_allclose(placement.rotation[:2, 0], [-1.0, 0.0], atol=1e-12)  # brim along -x


def test_quintic_derivatives_and_torques_match_finite_differences_and_rnea(hat_3r):
    trajectory, model = hat_3r.baseline.trajectory, hat_3r.model
    t = np.linspace(0.05, 1.95, 39)
    eps = 1e-6
    s, plus, minus = trajectory.sample(t), trajectory.sample(t + eps), trajectory.sample(t - eps)
    np.testing.assert_allclose(s["v"], (plus["q"] - minus["q"]) / (2 * eps), atol=1e-7)
    np.testing.assert_allclose(s["a"], (plus["v"] - minus["v"]) / (2 * eps), atol=1e-6)
    data = model.createData()
    for i in range(len(t)):
        np.testing.assert_allclose(s["tau"][i], pin.rnea(model, data, s["q"][i], s["v"][i], s["a"][i]), atol=1e-12)


# talos_hat and g1_hat take minutes (the body's capsules); their verdicts are tested in tests/test_spatial.py (slow);
# hat_3r_min_time's free-duration solve with the head and torso takes two minutes (`pytest -m slow`;
# its minimum time is also checked by test_beyond's pareto and test_backends' Fatrop/Ipopt cases)
FEASIBLE = [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem == "hat_3r_min_time" else [])
            for p in PROBLEMS if p.stem not in SPATIAL]


@pytest.mark.parametrize("path", FEASIBLE)
def test_optimum_is_feasible_and_beats_a_feasible_baseline(path):
    run = solved(path)
    verdict = run.verdict
    assert run.result.success, run.result.status
    assert verdict.feasible, verdict.violations
    assert verdict.final_position_error_m <= 1e-6
    assert verdict.final_orientation_error_rad <= 1e-6
    tol = run.problem.verify.limit_rel_tol
    assert np.all(np.array(verdict.peak_torque) <= np.array(verdict.torque_limit) * (1 + tol))
    assert np.all(np.array(verdict.peak_velocity) <= np.array(verdict.velocity_limit) * (1 + tol))
    if run.task.free_time:  # minimum time: at least as fast as the time-scaled quintic
        assert verdict.duration_s <= run.baseline_verdict.duration_s
    elif run.baseline_verdict.feasible:
        assert verdict.effort <= run.baseline_verdict.effort


def test_hermite_simpson_defect_falls_at_least_eightfold_per_doubling():
    # the order holds for smooth optima on uniform meshes; hat_3r's minimum-effort optimum has a
    # 0.03 s boundary layer (the wrist reaching its velocity limit) that 25-100 intervals do not
    # resolve (docs/objective.md), so here a jerk term makes it smooth and refinement is off
    defects = []
    for n in (25, 50, 100):
        run = solved(ROOT / "problems" / "tutorial_bare_arm.yaml", transcription=Transcription(intervals=n),
                     objective=Objective(jerk=1e-4), refine=None)
        assert run.result.success
        defects.append(max(run.verdict.max_interval_defect_q_rad, run.verdict.max_interval_defect_v_rad_s))
    assert defects[0] / defects[1] >= 8, defects
    assert defects[1] / defects[2] >= 8, defects


@pytest.mark.solves("hat_3r_weak_shoulder")
def test_baseline_torque_violation_is_named_by_joint_and_time_and_optimum_stays_within():
    run = solved(ROOT / "problems" / "hat_3r_weak_shoulder.yaml")
    assert not run.baseline_verdict.feasible
    torque = [v for v in run.baseline_verdict.violations if v.startswith("torque joint 1 exceeds its limit 6")]
    assert len(torque) == 1, run.baseline_verdict.violations
    # the quintic's shoulder torque by pin.rnea, sampled independently, locates the violation
    trajectory = run.baseline.trajectory
    t = np.linspace(0, trajectory.duration, 4001)
    over = t[np.abs(trajectory.sample(t)["tau"][:, 0]) > 6.0]
    message = torque[0]
    first, last = (float(x) for x in message.split("over ")[1].removesuffix(" s").split("–"))
    assert abs(first - over[0]) < 0.05 and abs(last - over[-1]) < 0.05, (message, over[0], over[-1])
    excess = float(message.split(" by ")[1].split(" ")[0])
    assert excess == pytest.approx(np.max(np.abs(trajectory.sample(t)["tau"][:, 0])) - 6.0, rel=1e-2)
    assert run.verdict.feasible
    assert max(run.verdict.peak_torque[0], 0) <= 6.0 * (1 + 1e-6)
