"""Evidence that the reported optimum is one (planners/optimality.py, checks/active.py).

Every shipped problem's optimum, re-solved on twice its mesh with Legendre–Gauss–Radau of
degree 3, agrees within 0.5 % in its stated figure (the objective, or T* when the duration is
free). The active limits the report names are where the plan really is at its limits.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import PROBLEMS, ROOT, SPATIAL, solved
from hatopt.checks.active import ACTIVE_FRACTION, active_limits
from hatopt.pipeline import path_constraint
from hatopt.planners.optimality import TOLERANCE, optimality_check

# the hat-on-head problems (obstacles, descent) and the 7-joint arm: a minute to several each; `pytest -m slow`
SLOW = {"hat_3r", "hat_3r_head", "hat_3r_min_time", "hat_3r_weak_shoulder", *SPATIAL}


@pytest.mark.parametrize("path", [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem in SLOW else [])
                                  for p in PROBLEMS])
def test_the_optimum_agrees_with_radau_on_twice_the_mesh(path):
    run = solved(path)
    assert run.result.success, run.result.status
    check = optimality_check(run.task, run.result, path_constraint(run.task))
    assert check["converged"], check["status"]
    assert check["intervals"] == 2 * (len(run.result.trajectory.knots) - 1)
    assert check["relative_difference"] <= TOLERANCE, check
    assert check["agrees"]


def test_the_reported_active_limits_are_where_the_plan_is_at_its_limits():
    run = solved(ROOT / "problems" / "tutorial_bare_arm.yaml")
    model, trajectory = run.model, run.result.trajectory
    rows = active_limits(run.task, trajectory)
    assert rows, "hat_3r's optimum rides its velocity limits"
    limits = {"velocity": np.asarray(model.velocityLimit), "torque": np.asarray(model.effortLimit)}
    key = {"velocity": "v", "torque": "tau", "position": "q"}
    for row in rows:
        middle = (row["from_s"] + row["to_s"]) / 2
        value = trajectory.sample(np.array([middle]))[key[row["limit"]]][0, row["joint"] - 1]
        if row["limit"] == "position":
            bound = (model.upperPositionLimit if row["side"] == "upper" else model.lowerPositionLimit)[row["joint"] - 1]
            span = model.upperPositionLimit[row["joint"] - 1] - model.lowerPositionLimit[row["joint"] - 1]
            assert abs(value - bound) <= ACTIVE_FRACTION * span + 1e-9, row
        else:
            bound = limits[row["limit"]][row["joint"] - 1] * (1 if row["side"] == "upper" else -1)
            assert abs(value - bound) <= ACTIVE_FRACTION * abs(bound) + 1e-9, row
    # and off the arcs the plan is away from its velocity limits (a dense independent sample)
    t = np.linspace(0.0, trajectory.duration, 4001)
    v = trajectory.sample(t)["v"]
    at_limit = np.abs(v) >= (1 - ACTIVE_FRACTION) * np.asarray(model.velocityLimit)
    covered = np.zeros_like(at_limit)
    for row in rows:
        if row["limit"] == "velocity":
            step = trajectory.duration / 4000 * 25  # the report's grid is coarser than this sample
            covered[(t >= row["from_s"] - step) & (t <= row["to_s"] + step), row["joint"] - 1] = True
    assert not np.any(at_limit & ~covered)


def test_a_minimum_time_plan_rides_a_limit_almost_all_the_time():
    """Time-optimal control with bounded inputs is bang-bang: at (almost) every instant some
    limit is active (Pontryagin). The reported arcs must cover nearly the whole motion."""
    run = solved(ROOT / "problems" / "tutorial_bare_arm.yaml", duration_s="free")  # nothing but the limits
    trajectory = run.result.trajectory
    t = np.linspace(0.0, trajectory.duration, 2001)
    covered = np.zeros(t.shape, bool)
    for row in active_limits(run.task, trajectory):
        covered |= (t >= row["from_s"]) & (t <= row["to_s"])
    assert covered.mean() >= 0.9, covered.mean()
