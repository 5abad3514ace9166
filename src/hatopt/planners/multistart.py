"""The best of several local optima: the optimiser started from several warm starts.

A minimum-effort problem has several local optima (the arm swings one way or the other, it
ends in one IK configuration or another), and which one Ipopt returns depends on its warm
start. :func:`warm_starts` lists the starts the file allows:

* the quintic to every admissible IK solution of the goal (``goal.ik_branch: best``) or to
  the one the file names (an explicit branch is honoured);
* ``multistart.perturbed`` perturbed quintics: the quintic plus a smooth bump
  64 s³(1 − s)³ · δ (zero position, velocity and acceleration change at both ends, so the
  boundary conditions hold), δ drawn per joint within a fraction of the joint's range.

Every start is solved on the file's mesh with the *same* cost scales (those of the first
start, the baseline), so the objectives compare. :func:`solve_starts` runs them in parallel
processes (``multistart.workers``), within ``multistart.budget_s``; starts not begun by then
are reported as skipped. The caller keeps the best converged one (and refines it).
"""

from __future__ import annotations

import concurrent.futures as futures
import multiprocessing
import time
from dataclasses import dataclass
from typing import Callable

import numpy as np

from hatopt.forked import forkable, run_jobs, worker_count
from hatopt.planners.collocation import CollocationResult, PathConstraint, transcribe_and_solve
from hatopt.task import Task
from hatopt.trajectory import QuinticTrajectory, add_bump

PERTURBATION_OF_RANGE = 0.25  # |δ_i| ≤ this fraction of joint i's range (finite limits), else 1 rad


@dataclass(frozen=True)
class WarmStart:
    """One start: a label for the report, the goal configuration and the bump amplitude δ."""

    label: str
    q_goal: np.ndarray
    offset: np.ndarray | None = None  # δ per joint, rad; None: the plain quintic


class BumpedQuintic(QuinticTrajectory):
    """The quintic from q0 to q1 plus 64 s³(1 − s)³ · offset: same ends, same rest at both."""

    def __init__(self, model, q0, q1, total_time, offset, intervals: int = 50):
        super().__init__(model, q0, q1, total_time, intervals)
        self.offset = np.asarray(offset, float)

    def sample(self, t):
        return add_bump(super().sample(t), t, self.total_time, self.offset, self.model, self._data)


def warm_starts(task: Task, goal) -> list[WarmStart]:
    """The starts of the module docstring, the baseline's (the file's branch rule) first."""
    chosen, solutions = goal
    settings = task.problem.multistart
    starts = [WarmStart(f"quintic to {chosen.branch}", chosen.q)]
    if settings is None:
        return starts
    if task.goal.ik_branch == "best":
        starts += [WarmStart(f"quintic to {s.branch}", s.q) for s in solutions
                   if not np.allclose(s.q, chosen.q, atol=1e-9)]
    rng = np.random.default_rng(settings.seed)
    model = task.model
    span = np.asarray(model.upperPositionLimit, float) - np.asarray(model.lowerPositionLimit, float)
    amplitude = np.where(np.isfinite(span), PERTURBATION_OF_RANGE * span, 1.0)
    goals = list(starts)
    for i in range(settings.perturbed):
        base = goals[i % len(goals)]
        offset = rng.uniform(-1.0, 1.0, size=model.nq) * amplitude
        starts.append(WarmStart(f"perturbed {i + 1} of the {base.label}", base.q_goal, offset))
    return starts


def placed(task: Task, trajectory):
    """``trajectory`` as a warm start: when the hat goes on a head (``goal.place_on``) bent to
    approach it from above (``planners.approach``), keeping a perturbed start's bump on the way
    up, else as it is."""
    if task.placement is None:
        return trajectory
    from hatopt.planners.approach import approach_warm_start

    return approach_warm_start(task, trajectory, getattr(trajectory, "offset", None))


def start_trajectory(task: Task, start: WarmStart, duration: float):
    """The warm-start trajectory of ``start`` over ``duration`` seconds (see :func:`placed`)."""
    intervals = task.problem.transcription.intervals
    if start.offset is None:
        trajectory = QuinticTrajectory(task.model, task.q_start, start.q_goal, duration, intervals=intervals)
    else:
        trajectory = BumpedQuintic(task.model, task.q_start, start.q_goal, duration, start.offset, intervals)
    return placed(task, trajectory)


@dataclass
class StartOutcome:
    """How one start ended on the file's mesh (``result`` None when it was not run)."""

    start: WarmStart
    result: CollocationResult | None
    wall_s: float = 0.0
    note: str = ""

    @property
    def converged(self) -> bool:
        return self.result is not None and self.result.success

    def summary(self) -> dict:
        """The report's row: label, status, objective, effort, duration, iterations (the wall
        time, which differs from run to run, goes to timings.json: ``pipeline.Plans.timings``)."""
        row = {"start": self.start.label}
        if self.result is None:
            return {**row, "status": self.note or "not run"}
        terms = self.result.terms
        row.update({"status": self.result.status, "converged": self.result.success,
                    "objective": float(self.result.objective), "iterations": self.result.iterations,
                    "duration_s": float(self.result.trajectory.duration)})
        if "effort" in terms:
            row["effort"] = terms["effort"]["value"]
        if self.note:
            row["note"] = self.note
        return row


def _solve_one(task: Task, start: WarmStart, duration: float, path_constraint: PathConstraint | None,
               scales: dict) -> tuple[CollocationResult, float]:
    began = time.perf_counter()
    # racing=False: a further start's lazy rounds restart where the first start's would race, so
    # its plan is the same in a forked worker, in this process or in a spawned one
    result = transcribe_and_solve(task, start_trajectory(task, start, duration), None,
                                  path_constraint=path_constraint, scales=scales, racing=False)
    # the iteration record crosses processes trimmed to its last entry (the residuals reported)
    stats = result.solution.stats
    if stats.get("iterations"):
        stats["iterations"] = {key: values[-1:] for key, values in stats["iterations"].items()}
    return result, time.perf_counter() - began


def _solve_in_worker(problem, start: WarmStart, duration: float, scales: dict):
    """A worker process: resolve the task again (models are rebuilt, not pickled) and solve."""
    from hatopt.pipeline import path_constraint
    from hatopt.task import resolve

    task = resolve(problem)
    return _solve_one(task, start, duration, path_constraint(task), scales)


def pool_size(wanted: int, starts: int) -> int:
    """Processes for the starts: ``multistart.workers``, at most one per start and core; one (this
    process) inside a daemonic process, such as a Dask worker of ``hatopt sweep``, which may not
    have children (and already has its core)."""
    if multiprocessing.current_process().daemon:
        return 1
    return max(1, min(wanted, starts, multiprocessing.cpu_count()))


@dataclass
class Beside:
    """A job (no arguments) for :func:`solve_starts` to run in a worker once one is free, after the
    starts, when they run in forked workers; ``result`` is then its ``(value, seconds)`` (value
    None if it raised), else None: not run (no workers), stopped (the budget used up, or every
    start ended and ``wanted(outcomes)`` said it is not wanted), or its worker died. Its worker
    dying (out of memory, say) breaks the pool, and the starts still running fail with it."""

    job: Callable[[], object]
    wanted: Callable[[list], bool] = lambda outcomes: True
    result: tuple | None = None


def solve_starts(task: Task, starts: list[WarmStart], duration: float, path_constraint: PathConstraint | None,
                 scales: dict, on_done=None, parallel: bool = True, beside: Beside | None = None) -> list[StartOutcome]:
    """Solve every start (the first is already solved by the caller and not in ``starts``) on
    the file's mesh with ``scales``, in up to ``multistart.workers`` processes (in this one when
    ``parallel`` is false), within the budget (starts not begun by then are skipped, running ones
    abandoned when they run in workers): forked workers where ``hatopt.forked`` can fork (they
    start with this process's models and solvers), else spawned ones, which resolve the task
    again. A start whose solve raises, or whose worker dies, is one failed start.
    ``on_done(label)`` is told as each start that ran ends; ``beside``: see :class:`Beside`."""
    settings = task.problem.multistart
    deadline = time.monotonic() + settings.budget_s
    outcomes = [StartOutcome(s, None) for s in starts]
    workers = pool_size(settings.workers, len(starts)) if parallel else 1
    if workers > 1 and not forkable():
        return _solve_spawned(task, outcomes, duration, scales, deadline, on_done, workers)
    beside_runs = beside is not None and worker_count(len(starts) + 1, workers) > 1  # not one after the other
    return _solve_as_jobs(task, outcomes, duration, path_constraint, scales, deadline, on_done, workers,
                          beside if beside_runs else None)


def _or_none(job):
    """``job()``, or None when it raises (a job beside the starts must not fail them)."""
    try:
        return job()
    except Exception:
        return None


def _skipped(settings) -> str:
    return f"skipped: multistart.budget_s {settings.budget_s:g} s used up"


def _failed(error: BaseException) -> str:
    return f"failed: {type(error).__name__}: {error}"


def _solve_as_jobs(task: Task, outcomes: list[StartOutcome], duration: float, path_constraint, scales: dict,
                  deadline: float, on_done, workers: int, beside: Beside | None = None) -> list[StartOutcome]:
    """:func:`solve_starts` here (``workers`` 1) or in forked workers (``hatopt.forked.run_jobs``,
    which runs them here where it cannot fork)."""
    settings = task.problem.multistart

    def job(start: WarmStart):
        try:
            return (*_solve_one(task, start, duration, path_constraint, scales), "")
        except Exception as error:
            return None, 0.0, _failed(error)

    def ended(name: str, value) -> None:
        if name == "beside":
            beside.result = value
            return
        outcome = outcomes[int(name)]
        outcome.result, outcome.wall_s, outcome.note = value[0]
        if on_done is not None:
            on_done(outcome.start.label)

    jobs = {str(i): (lambda start=o.start: job(start)) for i, o in enumerate(outcomes)}
    stop_when = None
    if beside is not None:
        jobs["beside"] = lambda: _or_none(beside.job)
        names = [name for name in jobs if name != "beside"]
        stop_when = lambda results: "beside" not in results and all(n in results for n in names) \
            and not beside.wanted(outcomes)  # noqa: E731
    try:
        run_jobs(jobs, workers=workers, on_done=ended, deadline=deadline, stop_when=stop_when)
    except Exception as error:  # a worker that died (BrokenProcessPool), a result that would not pickle
        for outcome in outcomes:
            if outcome.result is None and not outcome.note:
                outcome.note = _failed(error)
    for outcome in outcomes:
        if outcome.result is None and not outcome.note:
            outcome.note = _skipped(settings)
    return outcomes


def _solve_spawned(task: Task, outcomes: list[StartOutcome], duration: float, scales: dict, deadline: float,
                   on_done, workers: int) -> list[StartOutcome]:
    """:func:`solve_starts` in spawned workers (where this process cannot fork), which resolve
    the task again (models are rebuilt, not pickled)."""
    settings = task.problem.multistart
    context = multiprocessing.get_context("spawn")
    with futures.ProcessPoolExecutor(workers, mp_context=context) as pool:
        pending = {pool.submit(_solve_in_worker, task.problem, o.start, duration, scales): o for o in outcomes}
        try:
            for future in futures.as_completed(pending, timeout=max(0.0, deadline - time.monotonic())):
                outcome = pending[future]
                try:
                    outcome.result, outcome.wall_s = future.result()
                except Exception as error:  # a start that crashes its worker is one failed start
                    outcome.note = _failed(error)
                if on_done:
                    on_done(outcome.start.label)
        except futures.TimeoutError:
            for future, outcome in pending.items():
                if not future.done():
                    future.cancel()
                    outcome.note = _skipped(settings)
            for process in list(getattr(pool, "_processes", {}).values()):
                process.terminate()  # a running solve past the budget is abandoned
    return outcomes


# a later start is chosen only when its objective is lower by more than this times max(1, |f|):
# starts that reach one optimum differ by ~1e-12 (the solver's tolerance), which must not pick
# the start
TIE_REL = 1e-8


def best(outcomes: list[StartOutcome]) -> StartOutcome | None:
    """The converged start of least objective (ties within :data:`TIE_REL` x max(1, |f|): the
    earlier start), or None."""
    chosen = None
    for outcome in (o for o in outcomes if o.converged):
        value = float(outcome.result.objective)
        if chosen is None or value < float(chosen.result.objective) - TIE_REL * max(1.0, abs(value)):
            chosen = outcome
    return chosen
