"""The verifier catches what it must: wrong dynamics, limit violations, a missed goal."""

from __future__ import annotations

import numpy as np

from hatopt.planners.schemes import HermiteSimpson
from hatopt.trajectory import PolynomialTrajectory
from hatopt.checks.verify import interval_defects, limit_violations, verify
from hatopt.task import resolve


def _hermite_simpson_from(trajectory, n, torque_scale=1.0):
    t = np.linspace(0.0, trajectory.duration, 2 * n + 1)
    s = trajectory.sample(t)
    return PolynomialTrajectory.from_nodes(HermiteSimpson(), np.linspace(0.0, trajectory.duration, n + 1), s["q"].T,
                                           s["v"].T, s["a"].T, s["tau"].T * torque_scale)


def test_reintegration_accepts_consistent_torques_and_rejects_wrong_ones(hat_3r):
    exact = _hermite_simpson_from(hat_3r.baseline.trajectory, 50)
    gaps_q, gaps_v = interval_defects(hat_3r.model, exact, 1e-3)
    assert max(gaps_q.max(), gaps_v.max()) < 1e-5
    wrong = _hermite_simpson_from(hat_3r.baseline.trajectory, 50, torque_scale=1.05)
    verdict = verify(hat_3r.task, wrong)
    assert not verdict.feasible
    assert any(v.startswith("dynamics: re-integration gap") for v in verdict.violations)
    assert verdict.max_interval_defect_v_rad_s > 1e-3


def test_quintic_reintegrates_to_integrator_precision(hat_3r):
    verdict = hat_3r.baseline_verdict
    assert verdict.max_interval_defect_v_rad_s < 1e-9
    assert verdict.feasible


def test_limit_violation_is_grouped_into_one_named_span():
    t = np.linspace(0.0, 1.0, 101)
    values = np.zeros((101, 2))
    values[30:61, 1] = 7.5  # joint 2 over its 6.0 limit by 1.5 from 0.30 to 0.60 s
    messages = limit_violations("torque", "N·m", t, values, [-6.0, -6.0], [6.0, 6.0], 1e-6)
    assert messages == ["torque joint 2 exceeds its limit 6 N·m by 1.5 N·m over 0.300–0.600 s"]
    values[30:61, 1] = 6.0 * (1 + 1e-7)  # within the relative tolerance
    assert limit_violations("torque", "N·m", t, values, [-6.0, -6.0], [6.0, 6.0], 1e-6) == []


def test_missed_goal_is_reported(hat_3r):
    goal = hat_3r.problem.goal.model_copy(update={"position_m": (0.0, 0.49)})
    problem = hat_3r.problem.model_copy(update={"goal": goal})
    verdict = verify(resolve(problem, hat_3r.model), hat_3r.result.trajectory)
    assert not verdict.feasible
    assert abs(verdict.final_position_error_m - 0.01) < 1e-6
    assert any("final pose" in v for v in verdict.violations)
