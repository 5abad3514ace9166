"""The main job for one problem: both planners, the same checks, the report and the plots.

problem → model → baseline (IK + quintic) → collocation (warm-started from the baseline)
→ verify each → ``results/NAME/`` (report.json, report.md, CSVs, PNGs).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from .baseline import plan_baseline
from .collocation import describe_status, transcribe_and_solve
from .diagnose import ImpossibleProblem, precheck
from .problem import Problem
from .report import build_report, planner_entry, write_results
from .verify import verify


@dataclass
class Outcome:
    report: dict
    folder: Path
    files: list[Path]

    @property
    def feasible(self) -> bool:
        """True when the optimiser's plan passed every check (exit code 0 of ``hatopt solve``)."""
        return bool(self.report["planners"].get("collocation", {}).get("feasible", False))


def solve_problem(problem: Problem, source: str, out_dir: Path, on_iteration=None, plots: bool = True) -> Outcome:
    """Plan ``problem`` with both planners, verify both, write everything to ``out_dir/NAME``."""
    model = problem.build_model()
    folder = Path(out_dir) / problem.name
    try:
        goal = precheck(problem, model)
    except ImpossibleProblem as exc:
        report = build_report(problem, source, {}, {"impossible": True, "reasons": exc.reasons})
        return Outcome(report, folder, write_results(folder, report, {}))
    baseline = plan_baseline(problem, model, goal)
    result = transcribe_and_solve(problem, model, baseline.goal_solution.q, baseline.trajectory, on_iteration)

    baseline_verdict = verify(problem, model, baseline.trajectory)
    optimum_verdict = verify(problem, model, result.trajectory)
    if not result.success:
        optimum_verdict.feasible = False
        optimum_verdict.violations.insert(0, f"solver: Ipopt stopped with {describe_status(result.status)}")

    planners = {
        "baseline": planner_entry(baseline_verdict, {
            "solve_time_s": None, "iterations": None, "solver_status": "closed form",
            "ik_branch": baseline.goal_solution.branch,
        }),
        "collocation": planner_entry(optimum_verdict, {
            "solve_time_s": result.solve_time_s, "build_time_s": result.build_time_s,
            "iterations": result.iterations, "solver_status": result.status,
        }),
    }
    extra = {"ik_solutions": [{"branch": s.branch, "q_rad": s.q.tolist()} for s in baseline.ik_solutions]}
    report = build_report(problem, source, planners, extra)
    trajectories = {"baseline": baseline.trajectory, "collocation": result.trajectory}
    files = write_results(folder, report, trajectories)
    if plots:
        from .plots import plot_solution

        files += plot_solution(problem, model, folder, trajectories, baseline.ik_solutions)
    return Outcome(report, folder, files)
