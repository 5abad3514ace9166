"""The main job for one problem: both planners, the same checks, the report and the plots.

problem → precheck → model → baseline (IK + quintic) → collocation (warm-started from the
baseline; optionally refined, collision-free, minimum-time) → verify each (Pinocchio, and coal
for the clearance) → ``results/NAME/`` (report.json, report.md, CSVs, PNGs).

:func:`plan` is the planning and checking; :func:`hatopt.api.solve` wraps it (with the report),
and :func:`solve_problem`, the command line's path, is ``solve`` then ``Result.save``.
"""

from __future__ import annotations

import contextlib
import contextvars
import time
from dataclasses import dataclass, field, replace
from pathlib import Path

from hatopt.checks import verify as _checks
from hatopt.checks.geometry import clearance_function
from hatopt.checks.verify import SolverOutcome, Verdict
from hatopt.forked import forkable, run_jobs
from hatopt.planners.backends import BACKENDS
from hatopt.planners.baseline import BaselinePlan, plan_baseline, quintic_min_duration
from hatopt.planners.collocation import CollocationResult, PathConstraint, transcribe_and_solve
from hatopt.checks.active import active_limits
from hatopt.planners.optimality import optimality_check
from hatopt.planners.multistart import Beside, StartOutcome, best, placed, solve_starts, warm_starts
from hatopt.planners.refine import Refinement, solve_refined
from hatopt.problem import Problem
from hatopt.task import Task

# The optimiser imposes the clearance at the nodes only and keeps this much beyond the margin
# there, so that between the nodes (seen by the 1 kHz coal check) it stays above the margin.
# Imposing it at interior points too would cost more per iteration (larger Hessian blocks);
# the dip between nodes it has to cover: docs/measurements.md.
CLEARANCE_GUARD_M = 2e-3

# A worker process rebuilds the NLP (its solver cache is empty) and imports hatopt first, about
# 2 s on this machine; in this process the further starts reuse the cached solver (same
# structure) and pay only their solve. So the starts go to processes only when a solve takes
# longer than a build plus that start-up (on hat_3r_head: build 14 s, solve 8 s: in process).
WORKER_STARTUP_S = 2.0

# the progress callback of the solve running in this context (see stages): told each stage in words
_on_stage: contextvars.ContextVar = contextvars.ContextVar("hatopt_on_stage", default=None)


@contextlib.contextmanager
def stages(on_stage):
    """Within the block, the pipeline tells ``on_stage(text)`` the stage it enters (verifying ...)."""
    token = _on_stage.set(on_stage)
    try:
        yield
    finally:
        _on_stage.reset(token)


def stage(text: str) -> None:
    """Tell the progress callback set by :func:`stages`, if any, that ``text`` begins."""
    callback = _on_stage.get()
    if callback is not None:
        callback(text)


@dataclass
class Outcome:
    """What :func:`solve_problem` did: the report, where it went, the files, the run's timings."""

    report: dict
    folder: Path
    files: list[Path]
    timings: dict = field(default_factory=dict)
    result: object = None  # the hatopt.api.Result

    @property
    def feasible(self) -> bool:
        """True when the optimiser's plan passed every check (exit code 0 of ``hatopt solve``)."""
        return bool(self.report["planners"].get("collocation", {}).get("feasible", False))


def path_constraint(task: Task) -> PathConstraint | None:
    """The task's path constraints for the optimiser: the scene's obstacles (planar; for
    ``goal.place_on`` with the final descent along the crown's axis, ``planners.descent``), or
    the robot's own body as capsules around its collision meshes (an arm cut out of a humanoid;
    capsule pairs already overlapping at rest are left out, see body.proxies); None when there
    is nothing to avoid. Clearance rows are imposed lazily (planners.lazy)."""
    if task.scene is not None:
        function, names = clearance_function(task.model, task.scene, task.hat, target=task.place_on)
        if task.place_on is not None:
            from hatopt.planners.descent import with_descent

            constraint = with_descent(task, function, names, CLEARANCE_GUARD_M)
        else:
            constraint = PathConstraint(function, names, CLEARANCE_GUARD_M)
        return replace(constraint, kernels=scene_kernels(task, constraint, len(names)))
    if task.body_proxies is not None and task.body_proxies.pairs:
        from hatopt.body.proxies import clearance_function as body_clearance_function, clearance_kernels

        stage("fitting capsules to the robot's collision meshes")
        function, names = body_clearance_function(task.body_proxies)
        kernels = clearance_kernels(task.body_proxies)  # the same capsule rows, for their derivatives
        if task.place_on is not None:
            from hatopt.planners.descent import body_with_descent

            return body_with_descent(task, function, names, CLEARANCE_GUARD_M, kernels)
        return PathConstraint(function, names, CLEARANCE_GUARD_M, kernels=kernels)
    return None


def scene_kernels(task: Task, constraint: PathConstraint, clearance_rows: int):
    """The kernels of a planar scene's path rows: its first ``clearance_rows`` by kind
    (``planners.planar_kernels``, compiled once per arm and set of kinds), the rest (the descent)
    row by row."""
    import casadi as ca

    from hatopt.checks.geometry import clearance_recipes
    from hatopt.model.symbolic import SymbolicModel
    from hatopt.planners.planar_kernels import planar_kernels

    q = ca.SX.sym("q", task.model.nq)
    extra = ca.Function("extra", [q], [constraint.function(q)[clearance_rows:]])
    recipes = clearance_recipes(task.model, task.scene, task.hat, target=task.place_on)
    if len(recipes) != clearance_rows:  # both from one cached build: a mismatch is a bug, not bad input
        raise RuntimeError(f"{len(recipes)} clearance recipes for {clearance_rows} clearance rows")
    return planar_kernels(SymbolicModel(task.model), recipes, extra)


def baseline_duration(task: Task, goal) -> tuple[float, float | None]:
    """Duration of the baseline: the file's, or for a free duration the shortest at which the
    time-scaled quintic keeps every limit (the upper bound when none does)."""
    if not task.free_time:
        return task.duration.seconds, None
    bounds = task.duration.bounds_s
    shortest = quintic_min_duration(task.model, task.q_start, goal[0].q, bounds)
    return (shortest if shortest is not None else bounds[1]), shortest


def solver_residuals(stats: dict) -> dict | None:
    """The solver's own optimality measures at its last iterate (Ipopt: primal and dual
    infeasibility, barrier parameter), or None when the backend does not report them."""
    iterations = (stats or {}).get("iterations")
    if not iterations or not iterations.get("inf_du"):
        return None
    return {"primal_infeasibility": float(iterations["inf_pr"][-1]), "dual_infeasibility": float(iterations["inf_du"][-1]),
            "barrier": float(iterations["mu"][-1])}


def solver_outcome(result: CollocationResult) -> SolverOutcome:
    """How the optimiser's solve ended, in words, for the verdict."""
    backend = BACKENDS[result.backend]
    return SolverOutcome(result.success, f"{backend.label} stopped with {backend.describe(result.status)}",
                         result.constraint_violations)


@dataclass
class Plans:
    """Both planners' plans for one task, with their verdicts and the report's extra sections."""

    task: Task
    baseline: BaselinePlan
    result: CollocationResult
    baseline_verdict: Verdict | None  # None when the caller did not ask for it (see plan)
    verdict: Verdict
    extra: dict
    timings: dict = field(default_factory=dict)  # the run's times (the starts' wall times), for timings.json

    @property
    def model(self):
        return self.task.model


class Phases:
    """Wall seconds of a run's consecutive phases, by name (timings.json's ``phases_s``)."""

    def __init__(self):
        self.seconds: dict[str, float] = {}
        self._last = time.perf_counter()

    def end(self, name: str) -> None:
        """The phase since the last ``end`` is over: record it under ``name`` (nothing if empty)."""
        now = time.perf_counter()
        if name:
            self.seconds[name] = round(self.seconds.get(name, 0.0) + now - self._last, 3)
        self._last = now


def plan(task: Task, goal, on_iteration=None, judge_baseline: bool = True, check: bool = False) -> Plans:
    """Run both planners on ``task`` (goal: from :func:`~hatopt.checks.diagnose.precheck`) and verify
    both; with ``judge_baseline=False`` the baseline only warm-starts the optimiser (sweeps);
    with ``check`` the optimum is re-solved on twice its mesh with another scheme
    (``extra["optimality_check"]``, see ``planners.optimality``)."""
    problem = task.problem
    phases = Phases()
    duration, shortest_quintic = baseline_duration(task, goal)
    baseline = plan_baseline(task, goal, duration)
    phases.end("baseline quintic")
    constraint = path_constraint(task)
    phases.end("clearance rows (proxies, pairs, functions)" if constraint is not None else "")
    extra = {"ik_solutions": [{"branch": s.branch, "q_rad": s.q.tolist()} for s in baseline.ik_solutions]}
    timings: dict = {"phases_s": phases.seconds}
    chosen, refined = _best_start(task, goal, baseline, duration, constraint, on_iteration, extra, timings)
    phases.end("optimiser on the file's mesh" + (" (every start)" if problem.multistart is not None else ""))
    if problem.refine is not None:
        refine = problem.refine
        beside = refined is not None  # refined beside the last starts, inside the phase above
        if refined is None:
            stage("refining the mesh")
            refined = solve_refined(task, chosen.trajectory, refine.tolerance, refine.max_rounds,
                                    refine.max_intervals, on_iteration, constraint, first=chosen)
        result = refined.result
        extra["refinement"] = {"converged": refined.converged, "tolerance": refine.tolerance,
                               "rounds": refined.history, "intervals": len(refined.fractions),
                               **({"stopped": refined.stopped} if not refined.converged else {})}
        phases.end("mesh refinement" + (" (done beside the starts, above)" if beside else ""))
    else:
        result = chosen

    baseline_verdict, verdict = _verify_both(task, baseline.trajectory if judge_baseline else None, result)
    phases.end("verification (both plans)")
    if task.free_time:
        extra["minimum_time"] = minimum_time_summary(result, shortest_quintic)
    # what the optimum is made of: each term's value (own units), weight, scale and share
    extra["objective"] = {"value": result.objective, "terms": result.terms}
    extra["optimum"] = {"solver_residuals": solver_residuals(result.stats),
                        "active_limits": active_limits(task, result.trajectory)}
    retried = (result.stats or {}).get("retried_monotone")
    if retried:  # the last solve needed Ipopt's monotone barrier update (backends.RETRY_MONOTONE)
        extra["optimum"]["retried_monotone"] = retried
    if check:
        stage("checking the optimum on twice the mesh with Radau 3")
        extra["optimality_check"] = optimality_check(task, result, constraint)
        phases.end("optimality check")
    return Plans(task, baseline, result, baseline_verdict, verdict, extra, timings)


def _verify_both(task: Task, baseline, result: CollocationResult) -> tuple[Verdict | None, Verdict]:
    """The verdicts of the baseline (None: not judged) and of the optimum; for an arm in 3-D side
    by side in forked workers (``hatopt.forked``: coal on the meshes at 1 kHz is most of it, 4-5 s
    a plan on Talos); for a planar arm, whose checks take a fraction of a second, here. Each
    verification is announced as a stage from this process."""
    plans = {"optimum": (result.trajectory, solver_outcome(result))}
    if baseline is not None:
        plans = {"baseline": (baseline, None), **plans}

    def announce(name: str) -> None:
        stage(f"verifying the {getattr(plans[name][0], 'planner', 'new')} plan")

    jobs = {name: (lambda plan=plan: _checks.verify(task, *plan)) for name, plan in plans.items()}
    verdicts = run_jobs(jobs, announce, parallel=not task.planar)
    return (verdicts["baseline"][0] if baseline is not None else None), verdicts["optimum"][0]


def _best_start(task: Task, goal, baseline: BaselinePlan, duration: float, constraint, on_iteration,
                extra: dict, timings: dict) -> tuple[CollocationResult, Refinement | None]:
    """The optimum from the baseline's quintic and, with ``multistart``, from every other warm
    start (``planners.multistart``), all on the file's mesh and with the baseline's scales; the
    best converged one (the first start when none converges). Every start's row goes to
    ``extra["multistart"]``, each start's wall time to ``timings``.

    With ``refine``, the first start's refinement runs in a worker once one is free, beside the
    last starts (``multistart.Beside``): when the first start is the best (hat_3r, its minimum
    time), it comes back refined (the second of the pair; None otherwise), while the slowest
    start still runs; when another start is the best, it is stopped once the starts have ended.
    The same refinement as after the starts: only its place differs."""
    began = time.perf_counter()
    first = transcribe_and_solve(task, placed(task, baseline.trajectory), on_iteration, path_constraint=constraint)
    starts = warm_starts(task, goal)
    outcomes = [StartOutcome(starts[0], first, time.perf_counter() - began)]
    beside = None
    if len(starts) > 1:
        stage(f"solving from {len(starts) - 1} more warm starts")
        # forked workers start at once; spawned ones (where this process cannot fork) pay
        # WORKER_STARTUP_S to import and build again
        parallel = forkable() or first.solve_time_s > first.build_time_s + WORKER_STARTUP_S
        refine = task.problem.refine
        first_outcome = outcomes[0]
        beside = None if refine is None else Beside(lambda: solve_refined(
            task, first.trajectory, refine.tolerance, refine.max_rounds, refine.max_intervals, None, constraint,
            first=first), wanted=lambda others: (best([first_outcome, *others]) or first_outcome) is first_outcome)
        outcomes += solve_starts(task, starts[1:], duration, constraint, first.scales,
                                 on_done=lambda label: stage(f"warm start done: {label}"), parallel=parallel,
                                 beside=beside)
    winner = best(outcomes) or outcomes[0]
    timings["multistart_wall_s"] = {o.start.label: round(o.wall_s, 3) for o in outcomes if o.result is not None}
    if task.problem.multistart is not None:
        objectives = [float(o.result.objective) for o in outcomes if o.converged]
        extra["multistart"] = {
            "starts": [o.summary() | {"chosen": o is winner} for o in outcomes],
            "chosen": winner.start.label,
            "spread": (max(objectives) / min(objectives) - 1) if len(objectives) > 1 and min(objectives) > 0
            else 0.0,
        }
    early = beside.result[0] if beside is not None and beside.result is not None and winner is outcomes[0] else None
    if early is not None:
        stage("the mesh was refined beside the other starts (the first start is the best)")
    return winner.result, early


def solve_problem(problem: Problem, source: str, out_dir: Path, on_iteration=None, plots: bool = True,
                  on_stage=None, check: bool = False, on_warning=None) -> Outcome:
    """Plan ``problem`` with both planners, verify both, write everything to ``out_dir/NAME``:
    :func:`hatopt.api.solve`, then :meth:`~hatopt.api.Result.save`. Refuses (OutputCollision,
    before solving, nothing written) a folder holding the results of another source file."""
    from hatopt.api import solve
    from hatopt.outputs.report import check_destination

    folder = Path(out_dir) / problem.name
    check_destination(folder, source)
    result = solve(problem, on_iteration, source=source, on_stage=on_stage, on_warning=on_warning, check=check)
    files = result.save(folder, plots=plots, on_stage=on_stage)
    return Outcome(result.report, folder, files, result.timings, result)


def minimum_time_summary(result, shortest_quintic: float | None) -> dict:
    """T* of the optimiser against the shortest uniformly time-scaled quintic, in words too."""
    summary = {"optimal_duration_s": result.duration_s, "baseline_min_duration_s": shortest_quintic}
    if shortest_quintic is None:
        summary["verdict"] = "no uniform time-scaling of the quintic keeps every limit within the bounds"
    else:
        ratio = shortest_quintic / result.duration_s
        summary["verdict"] = (f"the optimum places the hat in {result.duration_s:.3f} s, {ratio:.2f}× faster than "
                              f"the quintic baseline can within the same limits ({shortest_quintic:.3f} s)")
    return summary
