"""The multi-start keeps the best of several local optima (planners/multistart.py).

The reference problem: a 2R arm swinging in a horizontal plane from q = (0°, 120°) to the
point (0.5, 0) m. Its goal has two IK solutions within the limits; the one nearest the start
in joint space (elbow-down, the baseline's) leads to an optimum of effort 0.042, the other
(elbow-up) to one of 0.012 (each measured alone with its branch named in the file).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from hatopt import forked, pipeline
from hatopt.checks.diagnose import precheck
from hatopt.pipeline import plan
from hatopt.planners import multistart
from hatopt.problem import Problem
from hatopt.task import resolve


def two_optima(ik_branch: str, multistart=None, **updates) -> Problem:
    data = {
        "name": "two_optima",
        "robot": {"link_lengths_m": [0.4, 0.3], "link_masses_kg": [1.0, 0.75], "gravity_m_s2": [0, 0, -9.81],
                  "joint_limits": {"lower_deg": -170, "upper_deg": 170, "velocity_rad_s": 10.0, "torque_Nm": 10.0}},
        "hat": None, "start": {"q_deg": [0.0, 120.0]},
        "goal": {"position_m": [0.5, 0.0], "orientation_deg": 0.0, "ik_branch": ik_branch},
        "duration_s": 1.5, "transcription": {"intervals": 30}, **updates}
    if multistart is not None:
        data["multistart"] = multistart
    return Problem.model_validate(data)


def _effort(problem: Problem) -> tuple[float, object]:
    task = resolve(problem)
    plans = plan(task, precheck(task), judge_baseline=False)
    assert plans.result.success and plans.verdict.feasible, plans.verdict.violations
    return plans.verdict.effort, plans


@pytest.fixture(scope="module")
def branch_optima() -> dict:
    """Each branch's optimum alone: one start, the branch named in the file."""
    return {branch: _effort(two_optima(branch, multistart=False))[0] for branch in ("elbow-up", "elbow-down")}


def test_the_two_branches_are_distinct_local_optima(branch_optima):
    assert branch_optima["elbow-down"] > 3 * branch_optima["elbow-up"]  # measured 0.0416 vs 0.0121


@pytest.mark.parametrize("order", ["as listed", "reversed"])
def test_the_better_optimum_is_returned_whatever_the_start_order(order, branch_optima, monkeypatch):
    if order == "reversed":
        listed = pipeline.warm_starts
        monkeypatch.setattr(pipeline, "warm_starts", lambda task, goal: listed(task, goal)[::-1])
    effort, plans = _effort(two_optima("best", multistart={"perturbed": 1}))
    assert effort == pytest.approx(branch_optima["elbow-up"], rel=1e-6)
    rows = plans.extra["multistart"]["starts"]
    assert len(rows) == 3 and sum(row["chosen"] for row in rows) == 1
    chosen = next(row for row in rows if row["chosen"])
    assert chosen["objective"] == min(row["objective"] for row in rows if row["converged"])
    assert plans.extra["multistart"]["spread"] > 1.0  # the report shows how far apart the optima are
    # the baseline keeps the tutorial's rule: the branch nearest the start
    assert plans.baseline.goal_solution.branch == "elbow-down"


def test_a_named_branch_is_honoured(branch_optima):
    effort, plans = _effort(two_optima("elbow-down", multistart={"perturbed": 0}))
    assert effort == pytest.approx(branch_optima["elbow-down"], rel=1e-6)
    assert [row["start"] for row in plans.extra["multistart"]["starts"]] == ["quintic to elbow-down"]


@pytest.mark.parametrize("workers", [
    pytest.param("forked", marks=pytest.mark.skipif(forked.worker_count(2) < 2, reason="one usable core")),
    "spawned"])
def test_parallel_starts_give_the_serial_results(workers, monkeypatch):
    """Forked workers (after this process has run Ipopt: its OpenBLAS threads re-created in them)
    and spawned ones (where a process cannot fork) give the serial optima, and say when each ends."""
    task = resolve(two_optima("best", multistart={"perturbed": 1, "workers": 2}))
    goal = precheck(task)
    starts = multistart.warm_starts(task, goal)
    first = pipeline.transcribe_and_solve(task, multistart.start_trajectory(task, starts[0], 1.5))
    serial = multistart.solve_starts(task, starts[1:], 1.5, None, first.scales, parallel=False)
    forks = []
    if workers == "spawned":
        monkeypatch.setattr(multistart, "forkable", lambda: False)
    else:
        run_jobs = multistart.run_jobs
        monkeypatch.setattr(multistart, "run_jobs", lambda *a, **k: forks.append(forked.worker_count(2, k["workers"]))
                            or run_jobs(*a, **k))
    ended = []
    parallel = multistart.solve_starts(task, starts[1:], 1.5, None, first.scales, parallel=True,
                                       on_done=ended.append)
    assert sorted(ended) == sorted(o.start.label for o in serial)
    assert forks == ([] if workers == "spawned" else [2])  # the forked path, with two workers
    assert [o.start.label for o in parallel] == [o.start.label for o in serial]
    for a, b in zip(serial, parallel):
        assert a.converged and b.converged
        assert b.result.objective == pytest.approx(a.result.objective, rel=1e-9)


@pytest.mark.parametrize("parallel", [True, False])
def test_a_budget_of_zero_skips_the_further_starts(parallel):
    task = resolve(two_optima("best", multistart={"perturbed": 1, "budget_s": 1e-9}))
    goal = precheck(task)
    starts = multistart.warm_starts(task, goal)
    outcomes = multistart.solve_starts(task, starts[1:], 1.5, None, {}, parallel=parallel)
    assert all(o.result is None and o.summary()["status"].startswith("skipped") for o in outcomes)


def test_a_perturbed_start_keeps_the_boundary_conditions_and_its_derivatives():
    task = resolve(two_optima("best"))
    goal = precheck(task)
    start = multistart.warm_starts(task, goal)[-1]
    assert start.offset is not None and np.any(start.offset != 0)
    trajectory = multistart.start_trajectory(task, start, 1.5)
    ends = trajectory.sample(np.array([0.0, 1.5]))
    np.testing.assert_allclose(ends["q"], [task.q_start, start.q_goal], atol=1e-12)
    np.testing.assert_allclose(ends["v"], 0.0, atol=1e-12)
    np.testing.assert_allclose(ends["a"], 0.0, atol=1e-12)
    t, dt = np.linspace(0.1, 1.4, 7), 1e-6  # v and a are the derivatives of q and v (central differences)
    s, ahead, behind = trajectory.sample(t), trajectory.sample(t + dt), trajectory.sample(t - dt)
    np.testing.assert_allclose((ahead["q"] - behind["q"]) / (2 * dt), s["v"], atol=1e-6)
    np.testing.assert_allclose((ahead["v"] - behind["v"]) / (2 * dt), s["a"], atol=1e-5)
    data = task.model.createData()
    for q, v, a, tau in zip(s["q"], s["v"], s["a"], s["tau"]):
        np.testing.assert_allclose(pin.rnea(task.model, data, q, v, a), tau, atol=1e-12)


def test_a_sweep_worker_solves_its_starts_itself(monkeypatch):
    """A Dask worker is a daemonic process, which may not start the multistart's process pool
    ("daemonic processes are not allowed to have children", a shoulder_torque variant): there the
    starts run in the worker itself."""
    import multiprocessing
    from types import SimpleNamespace

    from hatopt.planners import multistart

    assert multistart.pool_size(4, 3) == min(3, multiprocessing.cpu_count())
    monkeypatch.setattr(multistart.multiprocessing, "current_process", lambda: SimpleNamespace(daemon=True))
    assert multistart.pool_size(4, 3) == 1


@pytest.mark.parametrize("parallel", [True, False])
def test_a_start_that_raises_is_one_failed_start(monkeypatch, parallel):
    task = resolve(two_optima("best", multistart={"perturbed": 1, "workers": 2}))
    starts = multistart.warm_starts(task, precheck(task))
    first = pipeline.transcribe_and_solve(task, multistart.start_trajectory(task, starts[0], 1.5))
    solve_one = multistart._solve_one

    def failing(task, start, *args):
        if start is starts[1]:
            raise RuntimeError("the solver broke")
        return solve_one(task, start, *args)

    monkeypatch.setattr(multistart, "_solve_one", failing)
    outcomes = multistart.solve_starts(task, starts[1:], 1.5, None, first.scales, parallel=parallel)
    assert outcomes[0].result is None and outcomes[0].summary()["status"] == "failed: RuntimeError: the solver broke"
    assert outcomes[1].converged


def test_starts_that_reach_one_optimum_keep_the_first_and_a_better_one_wins():
    from types import SimpleNamespace

    def outcome(label, objective):
        result = SimpleNamespace(success=True, objective=objective)
        return multistart.StartOutcome(multistart.WarmStart(label, np.zeros(2)), result)

    same = [outcome("first", 0.46730198320167), outcome("second", 0.46730198319848)]  # 7e-12 apart
    assert multistart.best(same).start.label == "first"
    better = [outcome("first", 0.4673), outcome("second", 0.4600)]
    assert multistart.best(better).start.label == "second"


def test_perturbed_starts_onto_a_head_are_perturbed():
    """With ``goal.place_on`` the warm start approaches from above (planners.approach); a perturbed
    start keeps its bump on the way up (it used to be the unperturbed approach, bit for bit), ends
    where the plain one does, at rest."""
    from conftest import ROOT
    from hatopt.problem import load_problem

    task = resolve(load_problem(ROOT / "problems" / "hat_3r.yaml"))
    starts = multistart.warm_starts(task, precheck(task))
    plain, bumped = (multistart.start_trajectory(task, s, 2.0) for s in (starts[0], starts[1]))
    assert starts[1].offset is not None
    t = np.linspace(0.0, 2.0, 41)
    a, b = plain.sample(t), bumped.sample(t)
    split = plain.split
    up = t < split
    np.testing.assert_allclose(b["q"][~up], a["q"][~up], atol=1e-12)  # the descent is the same
    bump = 64 * (t[up] / split) ** 3 * (1 - t[up] / split) ** 3
    np.testing.assert_allclose(b["q"][up] - a["q"][up], bump[:, None] * starts[1].offset, atol=1e-12)
    ends = bumped.sample(np.array([0.0, split, 2.0]))
    np.testing.assert_allclose(ends["v"], 0.0, atol=1e-12)
    np.testing.assert_allclose(ends["a"], 0.0, atol=1e-12)


@pytest.mark.skipif(forked.worker_count(2) < 2, reason="one usable core: no worker to lose")
def test_a_worker_that_dies_is_a_failed_start_not_a_failed_run(monkeypatch):
    import os

    task = resolve(two_optima("best", multistart={"perturbed": 1, "workers": 2}))
    starts = multistart.warm_starts(task, precheck(task))
    monkeypatch.setattr(multistart, "_solve_one", lambda *args: os._exit(3))  # in the worker: it dies
    outcomes = multistart.solve_starts(task, starts[1:], 1.5, None, {}, parallel=True)
    assert all(o.result is None and o.summary()["status"].startswith("failed: BrokenProcessPool") for o in outcomes)


@pytest.mark.skipif(not forked.forkable() or forked.worker_count(2) < 2, reason="needs two cores and fork")
@pytest.mark.parametrize("ik_branch, first_wins", [("elbow-up", True), ("best", False)])
def test_the_first_start_refined_beside_the_others_is_the_refinement_after_them(ik_branch, first_wins, monkeypatch):
    """``pipeline._best_start`` refines the first start in a worker beside the last starts; when
    the first start is the best (the elbow-up goal: its quintic leads to the better optimum) that
    refinement is kept, else (``best``: the first start is the quintic to elbow-down, the elbow-up
    start wins) it is stopped and the winner refined after. Either way the plan and its refinement
    history equal those of the refinement run after the starts, in this process (for ``best``
    trivially: both refine after; what that case checks is that the refinement beside is not used)."""
    problem = two_optima(ik_branch, multistart={"perturbed": 2}, transcription={"intervals": 12})
    stages = []
    with pipeline.stages(stages.append):
        _, beside = _effort(problem)
    monkeypatch.setattr(pipeline, "Beside", lambda job, wanted: None)  # no job beside the starts
    _, after = _effort(problem)
    chosen = after.extra["multistart"]["chosen"]
    assert (chosen == after.extra["multistart"]["starts"][0]["start"]) == first_wins
    assert ("the mesh was refined beside the other starts (the first start is the best)" in stages) == first_wins
    assert ("refining the mesh" in stages) == (not first_wins)
    assert beside.extra["refinement"] == after.extra["refinement"]
    assert len(beside.extra["refinement"]["rounds"]) > 1  # a refinement that solved, not only estimated
    np.testing.assert_array_equal(beside.result.solution.x, after.result.solution.x)


def test_a_job_beside_the_starts_that_raises_or_is_not_wanted_leaves_them_alone():
    """``multistart.Beside``: a job that raises gives (None, seconds) and the starts their
    optima; one not wanted once the starts have ended is stopped (no result) without waiting."""
    if not forked.forkable() or forked.worker_count(3) < 2:
        pytest.skip("needs two cores and fork")
    task = resolve(two_optima("best", multistart={"perturbed": 1, "workers": 2}))
    starts = multistart.warm_starts(task, precheck(task))
    scales = pipeline.transcribe_and_solve(task, multistart.start_trajectory(task, starts[0], 1.5)).scales

    def broken():
        raise RuntimeError("no")

    raising = multistart.Beside(broken)
    outcomes = multistart.solve_starts(task, starts[1:], 1.5, None, scales, parallel=True, beside=raising)
    assert all(o.converged for o in outcomes) and raising.result is not None and raising.result[0] is None

    import time

    slow = multistart.Beside(lambda: time.sleep(30) or "done", wanted=lambda outcomes: False)
    began = time.perf_counter()
    outcomes = multistart.solve_starts(task, starts[1:], 1.5, None, scales, parallel=True, beside=slow)
    assert all(o.converged for o in outcomes) and slow.result is None
    assert time.perf_counter() - began < 20
