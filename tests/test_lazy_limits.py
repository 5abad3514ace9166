"""Limits between the nodes imposed lazily (planners/lazy_limits.py) give the full problem's answer.

The numeric check of the Bernstein coefficients must flag exactly the intervals whose rows of
the full NLP are violated, and the lazy solve must end where the full one does, keeping every
row, on the harder 3R variant (fast joints, weak motors: limits active on long arcs).
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from conftest import ROOT
from hatopt.checks.diagnose import precheck
from hatopt.pipeline import baseline_duration
from hatopt.planners import lazy_limits
from hatopt.planners.baseline import plan_baseline
from hatopt.planners.collocation import Transcription, transcribe_and_solve
from hatopt.planners.schemes import make_scheme
from hatopt.problem import load_problem
from hatopt.task import resolve

BARE = ROOT / "problems" / "tutorial_bare_arm.yaml"


def _hard(intervals: int, mode: str):
    """The bench's harder variant: 10 rad/s, 6/4/1.5 N·m (the quintic needs 8.3 N·m), one solve."""
    problem = load_problem(BARE)
    limits = problem.robot.joint_limits.model_copy(update={"velocity_rad_s": 10.0, "torque_Nm": [6.0, 4.0, 1.5]})
    return problem.model_copy(update={
        "robot": problem.robot.model_copy(update={"joint_limits": limits}), "multistart": None, "refine": None,
        "transcription": problem.transcription.model_copy(update={"intervals": intervals,
                                                                  "limits_between_nodes": mode})})


@pytest.fixture(scope="module")
def hard():
    task = resolve(_hard(20, "all"))
    goal = precheck(task)
    baseline = plan_baseline(task, goal, baseline_duration(task, goal)[0])
    return task, baseline.trajectory


def test_the_numeric_check_flags_exactly_the_intervals_the_nlp_rows_reject(hard):
    task, warm = hard
    scheme = make_scheme("hermite-simpson")
    nlp = Transcription(task, scheme, np.full(20, 1 / 20), warm)
    blocks = [b for b in nlp.blocks if b.name.endswith(" between nodes")]
    rows = ca.Function("rows", [nlp.variables(), nlp.parameters()], [b.expr for b in blocks])
    rng = np.random.default_rng(3)
    times = nlp.node_times(warm.duration)
    guess = warm.sample(times)
    for trial in range(4):  # the quintic (which breaks the torque limit), then perturbed motions
        scale = 0.0 if trial == 0 else 0.3
        q, v, a = (guess[key] * (1 + scale * rng.standard_normal(guess[key].shape)) for key in ("q", "v", "a"))
        data = task.model.createData()
        tau = np.array([pin.rnea(task.model, data, *state) for state in zip(q, v, a)])  # the motion's torques
        x = nlp.arrange(np.vstack([q.T, v.T, a.T, tau.T]), warm.duration)
        values = rows(x, nlp.parameter_values())
        expected = {kind: np.zeros(20, bool) for kind in lazy_limits.KINDS}
        for block, value in zip(blocks, values):
            value = np.array(value)
            kind = block.name.split()[0]
            broken = (value < block.lower[:, None] - 1e-6) | (value > block.upper[:, None] + 1e-6)
            expected[kind] |= broken.any(axis=0)
        found = lazy_limits.hull_violations(task.model, scheme, nlp.trajectory(x))
        for kind in lazy_limits.KINDS:
            assert np.array_equal(found[kind], expected[kind]), (trial, kind, found[kind], expected[kind])
        if trial == 0:
            assert found["torque"].any()  # the quintic breaks the torque limit between the nodes


def test_the_lazy_solve_keeps_every_row_and_is_an_optimum_of_the_full_problem(hard):
    """The lazy plan satisfies every row, and the full NLP started from it stays there: it is a
    local optimum of the full problem. (On this mesh it is a better one than the full NLP finds
    from the quintic, 0.0569 against 0.0586: two local optima.)"""
    _, warm = hard
    full_task, lazy_task = resolve(_hard(20, "all")), resolve(_hard(20, "lazy"))
    lazy = transcribe_and_solve(lazy_task, warm)
    assert lazy.success
    broken = lazy_limits.hull_violations(lazy_task.model, make_scheme("hermite-simpson"), lazy.trajectory)
    assert not any(b.any() for b in broken.values()), broken
    assert lazy.limit_rows["imposed"] < lazy.limit_rows["total"] and lazy.limit_rows["solves"] >= 2
    again = transcribe_and_solve(full_task, lazy.trajectory, scales=lazy.scales)
    assert again.success and again.objective == pytest.approx(lazy.objective, rel=1e-4)  # Ipopt tolerances
    full = transcribe_and_solve(full_task, warm)
    assert full.success and lazy.objective <= full.objective * (1 + 1e-6)
