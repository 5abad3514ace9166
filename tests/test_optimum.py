"""The reported optimum is the optimum of the objective the file states (docs/objective.md).

No default term bends it (a jerk "regulariser" of 1e-4 used to cost 5 % effort on hat_3r and
80 % on a 3R arm with weaker motors), minimum time does not depend on the baseline's fallback
duration, and the default plan still passes the re-integration gate (by mesh refinement).
"""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from conftest import ROOT, SPATIAL
from hatopt.checks.diagnose import ImpossibleProblem, precheck
from hatopt.checks.verify import verify
from hatopt.pipeline import baseline_duration, plan
from hatopt.planners.baseline import plan_baseline
from hatopt.planners.collocation import transcribe_and_solve
from hatopt.problem import Discretisation, Objective, load_problem
from hatopt.task import resolve

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"
EFFORT_ONLY = Objective(effort=1.0, power=0.0, jerk=0.0)


def _limits(problem, **changed):
    limits = problem.robot.joint_limits.model_copy(update=changed)
    return problem.model_copy(update={"robot": problem.robot.model_copy(update={"joint_limits": limits})})


def _pure_effort_on_the_same_mesh(task, goal, trajectory):
    """The effort-only optimum on the mesh of ``trajectory``, warm-started from the baseline."""
    fractions = np.diff(trajectory.knots) / trajectory.duration
    pure = task.with_problem(task.problem.model_copy(update={"objective": EFFORT_ONLY}))
    baseline = plan_baseline(pure, goal, baseline_duration(pure, goal)[0])
    return transcribe_and_solve(pure, baseline.trajectory, fractions=fractions), pure


@pytest.mark.parametrize("variant", ["hat_3r", "weak motors, |v| <= 10"])
def test_the_default_objective_is_the_effort_and_its_plan_passes_the_gate(variant):
    problem = load_problem(HAT)
    if variant != "hat_3r":  # the reviewer's harder 3R case: the old regulariser cost 80 % there
        problem = _limits(problem, velocity_rad_s=[10.0] * 3, torque_Nm=[6.0, 6.0, 2.0])
    task = resolve(problem)
    goal = precheck(task)
    run = plan(task, goal, judge_baseline=False)
    assert run.result.success and run.verdict.feasible, run.verdict.violations
    assert set(run.extra["objective"]["terms"]) == {"effort"}  # nothing but what the file asks for
    pure, pure_task = _pure_effort_on_the_same_mesh(task, goal, run.result.trajectory)
    pure_verdict = verify(pure_task, pure.trajectory)
    assert pure.success and pure_verdict.feasible, pure_verdict.violations
    assert run.verdict.effort == pytest.approx(pure_verdict.effort, rel=1e-3)


def _weak_free(upper: float, **objective):
    """The bare arm with weak motors (6 / 4 / 1.5 N·m) and a free duration: no uniform time-scaling
    of the quintic keeps the 6 N·m shoulder (its path needs more even at rest), so the baseline
    falls back to ``upper``."""
    problem = _limits(load_problem(HAT), torque_Nm=[6.0, 4.0, 1.5])
    problem = problem.model_copy(update={"duration_s": "free", "duration_bounds_s": (0.3, upper), "refine": None,
                                         "transcription": Discretisation(intervals=60),
                                         "objective": problem.objective.model_copy(update=objective)})
    task = resolve(problem)
    goal = precheck(task)
    duration, shortest = baseline_duration(task, goal)
    assert shortest is None and duration == upper  # the fallback this test is about
    run = plan(task, goal, judge_baseline=False)
    assert run.result.success, run.result.status
    return run


def test_minimum_time_is_the_pure_minimum_time_whatever_the_fallback_duration():
    default = _weak_free(10.0)
    pure = _weak_free(10.0, free_time_regulariser=0.0)
    short_bound = _weak_free(2.0)
    t_default, t_pure, t_short = (r.result.duration_s for r in (default, pure, short_bound))
    regulariser = Objective().free_time_regulariser
    # proven bound: T* ≤ T_pure (1 + regulariser) (see Transcription._objective); 0.5 % asked
    assert t_pure * (1 - 1e-6) <= t_default <= t_pure * (1 + regulariser) + 1e-6
    assert t_default == pytest.approx(t_pure, rel=5e-3)
    assert t_short == pytest.approx(t_default, rel=1e-4)  # the upper bound (and fallback) 10 s -> 2 s
    terms = default.extra["objective"]["terms"]
    assert terms["time"]["value"] == pytest.approx(t_default)
    assert terms["effort"]["share"] <= regulariser


JOINTS = st.tuples(st.floats(0.5, 1.5), st.floats(0.3, 1.0), st.floats(0.1, 0.4))


@settings(max_examples=3, deadline=None, derandomize=True, suppress_health_check=[HealthCheck.too_slow])
@given(masses=JOINTS, torque=st.tuples(st.floats(8.0, 16.0), st.floats(4.0, 8.0), st.floats(1.5, 3.0)),
       velocity=st.floats(2.5, 8.0))
def test_on_random_arms_the_default_optimum_is_the_pure_effort_optimum(masses, torque, velocity):
    problem = load_problem(HAT)
    problem = _limits(problem, torque_Nm=list(torque), velocity_rad_s=[velocity] * 3)
    problem = problem.model_copy(update={
        "robot": problem.robot.model_copy(update={"link_masses_kg": list(masses)}), "refine": None,
        "multistart": None,  # one start: the same local optimum as the pure-effort solve below
        "transcription": Discretisation(intervals=30)})
    task = resolve(problem)
    try:
        goal = precheck(task)
    except ImpossibleProblem:
        assume(False)
    run = plan(task, goal, judge_baseline=False)
    assume(run.result.success)
    pure, _ = _pure_effort_on_the_same_mesh(task, goal, run.result.trajectory)
    assert pure.success, pure.status
    default_effort = run.extra["objective"]["terms"]["effort"]["value"]
    pure_effort = pure.terms["effort"]["value"]
    assert default_effort == pytest.approx(pure_effort, rel=1e-3)


SLOW_PROBLEMS = {"hat_3r_head", "hat_3r_min_time", "hat_3r_weak_shoulder", *SPATIAL}  # `pytest -m slow`


@pytest.mark.parametrize("path", [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem in SLOW_PROBLEMS
                                               else []) for p in sorted((ROOT / "problems").glob("*.yaml"))])
def test_every_shipped_optimum_is_made_of_the_stated_terms_only(path):
    """A fixed-duration problem's objective is its effort and nothing else; a minimum-time
    problem's is T with the regulariser's share within its proven 0.1 % bound."""
    from conftest import solved

    run = solved(path)
    terms = run.extra["objective"]["terms"]
    if run.task.free_time:
        assert set(terms) == {"time", "effort"}
        assert terms["effort"]["share"] <= Objective().free_time_regulariser
        assert terms["time"]["value"] == pytest.approx(run.result.trajectory.duration, rel=1e-12)
    else:
        assert set(terms) == {"effort"} and terms["effort"]["share"] == 1.0
        # the term is the plan's effort as the verifier integrates it
        assert terms["effort"]["value"] == pytest.approx(run.verdict.effort, rel=1e-6)
