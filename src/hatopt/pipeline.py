"""The main job for one problem: both planners, the same checks, the report and the plots.

problem → precheck → model → baseline (IK + quintic) → collocation (warm-started from the
baseline; optionally refined, collision-free, minimum-time) → verify each (Pinocchio, and coal
for the clearance) → ``results/NAME/`` (report.json, report.md, CSVs, PNGs).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from hatopt.planners.baseline import BaselinePlan, plan_baseline, quintic_min_duration
from hatopt.planners.collocation import CollocationResult, transcribe_and_solve
from hatopt.checks.diagnose import ImpossibleProblem, precheck
from hatopt.checks.geometry import clearance_function, min_clearance_along
from hatopt.outputs.plots import plot_solution
from hatopt.problem import Problem
from hatopt.planners.refine import solve_refined
from hatopt.planners.backends import describe_status
from hatopt.outputs.report import build_report, planner_entry, write_results
from hatopt.checks.verify import Verdict, verify

CLEARANCE_RATE_HZ = 1000.0  # coal checks the clearance at this rate over the whole motion
CLEARANCE_TOL_M = 1e-6
# The optimiser imposes the clearance at the nodes only and keeps this much beyond the margin
# there, so that between the nodes (seen by the 1 kHz coal check) it stays above the margin.
# Imposing it at interior points too would cost more per iteration (larger Hessian blocks);
# the dip between nodes it has to cover: docs/measurements.md.
CLEARANCE_GUARD_M = 2e-3


@dataclass
class Outcome:
    report: dict
    folder: Path
    files: list[Path]

    @property
    def feasible(self) -> bool:
        """True when the optimiser's plan passed every check (exit code 0 of ``hatopt solve``)."""
        return bool(self.report["planners"].get("collocation", {}).get("feasible", False))


def path_constraints(problem: Problem, model):
    """The problem's collision-avoidance constraints: (CasADi function of q, names, lower bound), or None."""
    if problem.scene is None:
        return None
    return (*clearance_function(model, problem.scene, problem.hat), CLEARANCE_GUARD_M)


def baseline_duration(problem: Problem, model, goal) -> tuple[float, float | None]:
    """Duration of the baseline: the file's, or for a free duration the shortest at which the
    time-scaled quintic keeps every limit (the upper bound when none does)."""
    if not problem.duration_free:
        return float(problem.duration_s), None
    shortest = quintic_min_duration(model, problem.q_start, goal[0].q, problem.duration_bounds_s)
    return (shortest if shortest is not None else problem.duration_bounds_s[1]), shortest


def check_clearance(problem: Problem, model, trajectory, verdict) -> None:
    """Add the coal clearance of ``trajectory`` (and a violation below the margin) to ``verdict``."""
    if problem.scene is None:
        return
    found = min_clearance_along(model, problem.scene, problem.hat, trajectory, rate_hz=CLEARANCE_RATE_HZ)
    if not np.isfinite(found["min_clearance_m"]):  # a scene without obstacles: nothing to clear
        return
    verdict.min_clearance_m = found["min_clearance_m"]
    margin = problem.scene.margin_m
    if found["min_clearance_m"] < margin - CLEARANCE_TOL_M:
        verdict.feasible = False
        verdict.violations.append(
            f"clearance: {found['pair']} {found['min_clearance_m'] * 1000:.1f} mm apart at {found['time_s']:.3f} s, "
            f"below the {margin * 1000:g} mm margin"
        )


@dataclass
class Plans:
    """Both planners' plans for one problem, with their verdicts and the report's extra sections."""

    model: object
    baseline: BaselinePlan
    result: CollocationResult
    baseline_verdict: Verdict | None  # None when the caller did not ask for it (see plan)
    verdict: Verdict
    extra: dict


def plan(problem: Problem, model, goal, on_iteration=None, judge_baseline: bool = True) -> Plans:
    """Run both planners on ``problem`` (goal: from :func:`~hatopt.diagnose.precheck`) and verify
    both; with ``judge_baseline=False`` the baseline only warm-starts the optimiser (sweeps)."""
    duration, shortest_quintic = baseline_duration(problem, model, goal)
    baseline = plan_baseline(problem, model, goal, duration)
    constraints = path_constraints(problem, model)
    extra = {"ik_solutions": [{"branch": s.branch, "q_rad": s.q.tolist()} for s in baseline.ik_solutions]}
    if problem.refine is not None:
        refine = problem.refine
        refined = solve_refined(problem, model, baseline.trajectory, refine.tolerance, refine.max_rounds,
                                refine.max_intervals, on_iteration, constraints)
        result = refined.result
        extra["refinement"] = {"converged": refined.converged, "tolerance": refine.tolerance,
                               "rounds": refined.history}
    else:
        result = transcribe_and_solve(problem, model, baseline.trajectory, on_iteration, path_constraints=constraints)

    baseline_verdict = verify(problem, model, baseline.trajectory) if judge_baseline else None
    verdict = verify(problem, model, result.trajectory)
    if judge_baseline:
        check_clearance(problem, model, baseline.trajectory, baseline_verdict)
    check_clearance(problem, model, result.trajectory, verdict)
    if not result.success:
        verdict.feasible = False
        verdict.violations[:0] = [f"solver: {problem.solver.backend.capitalize()} stopped with {describe_status(result.status)}"] + [
            f"last iterate: {v}" for v in result.constraint_violations]
    if problem.duration_free:
        extra["minimum_time"] = minimum_time_summary(result, shortest_quintic)
    return Plans(model, baseline, result, baseline_verdict, verdict, extra)


def solve_problem(problem: Problem, source: str, out_dir: Path, on_iteration=None, plots: bool = True) -> Outcome:
    """Plan ``problem`` with both planners, verify both, write everything to ``out_dir/NAME``."""
    model = problem.build_model()
    folder = Path(out_dir) / problem.name
    try:
        goal = precheck(problem, model)
    except ImpossibleProblem as exc:
        report = build_report(problem, source, {}, {"impossible": True, "reasons": exc.reasons})
        return Outcome(report, folder, write_results(folder, report, {}))
    plans = plan(problem, model, goal, on_iteration)
    result = plans.result
    planners = {
        "baseline": planner_entry(plans.baseline_verdict, {
            "solve_time_s": None, "iterations": None, "solver_status": "closed form",
            "ik_branch": plans.baseline.goal_solution.branch,
        }),
        "collocation": planner_entry(plans.verdict, {
            "solve_time_s": result.solve_time_s, "build_time_s": result.build_time_s,
            "iterations": result.iterations, "solver_status": result.status,
            "solver_backend": problem.solver.backend,
            **({"compiled_code": result.compiled} if result.compiled is not None else {}),
        }),
    }
    report = build_report(problem, source, planners, plans.extra)
    trajectories = {"baseline": plans.baseline.trajectory, "collocation": result.trajectory}
    files = write_results(folder, report, trajectories)
    if plots:
        files += plot_solution(problem, model, folder, trajectories, plans.baseline.ik_solutions)
    return Outcome(report, folder, files)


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
