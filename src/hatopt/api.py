"""The Python API: load a problem, solve it with both planners, look at the plans, save them.

    import hatopt

    problem = hatopt.load("problems/hat_3r.yaml")
    result = hatopt.solve(problem)
    result.optimum.verdict.feasible, result.optimum.verdict.effort
    state = result.optimum.trajectory.sample([0.0, 0.5, 1.0])   # {"q", "v", "a", "tau"}: (3, n) arrays
    result.save("results/hat_3r")                              # what `hatopt solve` writes

``hatopt solve`` is :func:`solve` then :meth:`Result.save` (``pipeline.solve_problem``), so a
folder saved from Python is the one the command line writes, and :func:`load_plans` (or
``hatopt export``) reads either back.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

from hatopt.checks.verify import Verdict
from hatopt.outputs.export import SavedPlans, load_plans
from hatopt.problem import Problem, load_problem
from hatopt.trajectory import Trajectory

__all__ = ["PlannerResult", "Result", "SavedPlans", "load", "load_plans", "solve"]

_SOURCE = "_hatopt_source"  # the file load() read, remembered on the problem for solve()
PLOT_KINDS = ("joints", "torques", "snapshots", "workspace", "path3d")


def load(path: str | Path, **changes) -> Problem:
    """Read and validate a problem file (YAML); raises :class:`hatopt.problem.ProblemError` with
    one line naming the file, the field, the line and the reason.

    ``changes`` override the file's top-level fields, validated as the file's are; a mapping
    updates a section key by key: ``load(path, transcription={"intervals": 20}, duration_s=2.5)``.
    """
    problem = load_problem(path)
    if changes:
        problem = _changed(problem, changes, str(path))
    object.__setattr__(problem, _SOURCE, str(path))
    return problem


def _changed(problem: Problem, changes: dict, source: str) -> Problem:
    from pydantic import ValidationError

    from hatopt.problem import ProblemError

    data = problem.model_dump(mode="json", warnings=False)
    for key, value in changes.items():
        if key not in Problem.model_fields:
            raise ProblemError(f"{source}: {key}: no such field of a problem")
        if isinstance(value, dict) and isinstance(data.get(key), dict):
            data[key] = {**data[key], **value}
        else:
            data[key] = value
    try:
        return Problem.model_validate(data)
    except ValidationError as exc:
        details = "; ".join(f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors())
        raise ProblemError(f"{source} (with {', '.join(changes)} changed): {details}") from None


@dataclass(frozen=True)
class PlannerResult:
    """One planner's plan: the trajectory, the verifier's verdict and the solver's record."""

    name: str  # "baseline" or "collocation"
    trajectory: Trajectory
    verdict: Verdict
    solver: dict  # solver_status, iterations, backend ...; the times are in Result.timings

    @property
    def feasible(self) -> bool:
        return self.verdict.feasible

    @property
    def violations(self) -> list[str]:
        return self.verdict.violations

    @property
    def effort(self) -> float:
        return self.verdict.effort


@dataclass
class Result:
    """Both plans of a problem, judged; or, when the problem is impossible, the reasons.

    ``report`` is report.json's content (nothing in it depends on the machine); ``timings`` the
    run's solve and build times (timings.json); ``baseline`` and ``optimum`` are None for an
    impossible problem.
    """

    problem: Problem
    source: str
    report: dict
    timings: dict = field(default_factory=dict)
    baseline: PlannerResult | None = None
    optimum: PlannerResult | None = None
    task: object = None
    plans: object = None  # the pipeline's Plans (model, IK solutions, solver result)

    @property
    def impossible(self) -> bool:
        return bool(self.report.get("impossible"))

    @property
    def reasons(self) -> list[str]:
        """Why the problem is impossible (diagnosed before any solver ran); empty otherwise."""
        return list(self.report.get("reasons", []))

    @property
    def feasible(self) -> bool:
        """True when the optimiser's plan passed every check (exit code 0 of ``hatopt solve``)."""
        return self.optimum is not None and self.optimum.feasible

    @property
    def trajectories(self) -> dict[str, Trajectory]:
        """{"baseline": ..., "collocation": ...}, as the files name them (empty when impossible)."""
        if self.optimum is None:
            return {}
        return {"baseline": self.baseline.trajectory, "collocation": self.optimum.trajectory}

    def _notes(self) -> dict[str, str]:
        notes = {}
        for name, entry in self.report.get("planners", {}).items():
            count = len(entry["violations"])
            words = "feasible" if entry["feasible"] else f"NOT feasible ({count} violation{'' if count == 1 else 's'})"
            notes[name] = f"{entry['duration_s']:.3g} s, effort {entry['effort']:.4g} N²m²s, {words}"
        return notes

    def save(self, folder: str | Path, plots: bool = True, *, overwrite: bool = False, on_stage=None) -> list[Path]:
        """Write the result into ``folder``: report.json, report.md, problem.json, plans.npz, the
        trajectory CSVs, timings.json and (``plots``) the figures, the robot's pictures and
        animation.html. Refuses (:class:`~hatopt.outputs.report.OutputCollision`, nothing written)
        a folder holding the results of another source file, unless ``overwrite``.

        The files replace the folder's previous ones as one set (:mod:`hatopt.outputs.publish`):
        they are written into a sibling folder and swapped in with one rename, so a failure or
        an interruption at any moment leaves either the previous set or the new one, never a
        mix. Files of the folder that this does not write (pareto's, exports) are kept."""
        from hatopt.outputs.figure_names import solution_figures
        from hatopt.outputs.publish import staged
        from hatopt.outputs.report import check_destination, write_results, write_timings

        folder = Path(folder)
        if not overwrite:
            check_destination(folder, self.source)
        tell = on_stage or (lambda text: None)
        timings = dict(self.timings)
        with staged(folder, owned=_owned_files(keep_figures=not plots and not self.impossible)) as staging:
            tell(f"writing {folder}/")
            if self.impossible:
                written = write_results(staging, self.report, {}, self.problem)
                return [folder / path.name for path in written]
            trajectories = self.trajectories
            planned = solution_figures(self.task.planar)
            figures = planned if plots else [name for name in planned if (folder / name).exists()]
            files = write_results(staging, self.report, trajectories, self.problem, figures)
            if plots:
                from hatopt.outputs.plots import plot_solution  # matplotlib: imported only to draw

                drawn: dict[str, float] = {}
                files += plot_solution(self.task, staging, trajectories, self.plans.baseline.ik_solutions,
                                       notes=self._notes(), on_figure=lambda name: tell(f"drawing {name}"),
                                       timings=drawn)
                timings["figures_s"] = drawn
            files.append(write_timings(staging, timings))
            tell(f"replacing {folder}/ with the new set")
        return [folder / path.name for path in files]

    def plot(self, path: str | Path, kind: str = "joints") -> Path:
        """Draw one figure of both plans to ``path`` (PNG): ``kind`` joints, torques, snapshots
        (the robot at a few times), workspace (planar arms) or path3d (arms in 3-D)."""
        from hatopt.outputs import plots

        if self.optimum is None:
            raise ValueError("the problem is impossible: there is no plan to draw")
        if kind not in PLOT_KINDS:
            raise ValueError(f"kind must be one of {', '.join(PLOT_KINDS)}, not {kind!r}")
        problem, model, trajectories = self.problem, self.task.model, self.trajectories
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        if kind == "joints":
            return plots.plot_joints(problem, model, path, trajectories)
        if kind == "torques":
            return plots.plot_torques(problem, model, path, trajectories)
        if kind == "workspace" and self.task.planar:
            return plots.plot_workspace(self.task, path, self.plans.baseline.ik_solutions)
        if kind == "path3d" and not self.task.planar:
            return plots.plot_path_3d(problem, model, path, trajectories)
        if kind == "snapshots":
            if self.task.planar:
                return plots.plot_snapshots(problem, model, path, trajectories)
            from hatopt.render.scene import scene_from_problem
            from hatopt.render.snapshots import render_snapshots

            return render_snapshots(scene_from_problem(problem), trajectories, path, layout="strip").path
        raise ValueError(f"a {kind} figure is drawn for {'arms in 3-D' if kind == 'path3d' else 'planar arms'}")


def solve(problem: Problem, on_iteration=None, *, source: str | None = None, on_stage=None,
          on_warning=None, check: bool = False) -> Result:
    """Plan ``problem`` with both planners (IK + quintic baseline, collocation optimum) and verify
    both with the same checks.

    ``on_iteration(k)``: called at each solver iteration (k from 1, again from 1 at each mesh
    refinement round); raising in it (KeyboardInterrupt) stops the solve and is raised here.
    ``on_stage(text)``: told each stage in words ("building the NLP", "verifying the baseline
    plan"). ``on_warning(text)``: told each plausibility hint (radians in a degree field, a
    duration far beyond the need: ``problem.plausibility``) before the solve; they are also
    ``report["warnings"]``. ``check``: also re-solve the optimum on twice its mesh with another scheme
    (``report["optimality_check"]``). ``source``: the file, for report.json (default: the one :func:`load` read).
    An impossible problem (unreachable, too weak, too short) is a Result with ``impossible``
    and ``reasons``, not an exception.
    """
    from hatopt.checks.diagnose import ImpossibleProblem, precheck
    from hatopt.outputs.report import build_report, planner_entry, split_timings
    from hatopt.pipeline import plan, stages
    from hatopt.problem.plausibility import duration_hint, unit_hints
    from hatopt.task import resolve

    if source is None:
        source = getattr(problem, _SOURCE, None) or "<python>"
    tell = on_stage or (lambda text: None)
    warn = on_warning or (lambda text: None)
    building = "building the NLP" + (" (and compiling it, once per problem: about a minute)"
                                     if problem.solver.compile else "")
    tell(building)
    started = time.perf_counter()
    hints = unit_hints(problem)
    for hint in hints:
        warn(hint)
    task = resolve(problem)
    try:
        goal = precheck(task)
    except ImpossibleProblem as exc:
        report = build_report(problem, source, {}, {"impossible": True, "reasons": exc.reasons,
                                                    **({"warnings": hints} if hints else {})})
        return Result(problem, source, report, {"wall_time_s": time.perf_counter() - started}, task=task)
    for hint in duration_hint(problem, task.model, task.q_start, goal[0].q):
        hints.append(hint)
        warn(hint)
    prepared_s = time.perf_counter() - started  # the model, the goal's IK and the prechecks
    with stages(tell):
        plans = plan(task, goal, on_iteration, check=check)
    if "phases_s" in plans.timings:
        plans.timings["phases_s"] = {"model, goal IK and prechecks": round(prepared_s, 3), **plans.timings["phases_s"]}
    optimum = plans.result
    baseline_solver = {"solve_time_s": None, "iterations": None, "solver_status": "closed form",
                       "ik_branch": plans.baseline.goal_solution.branch}
    # the effort of every solve that led to the plan (the chosen start's lazy rounds, the refined
    # meshes), not only the last one's: Talos's last solve is 7 of its 138 iterations
    solver = {"solve_time_s": optimum.total_solve_time_s, "build_time_s": optimum.build_time_s,
              "iterations": optimum.total_iterations, "solver_status": optimum.status,
              "solver_backend": optimum.backend,
              **({"solves": [{k: v for k, v in s.items() if k not in ("solve_s", "split")} for s in optimum.solves]}
                 if optimum.solves else {}),
              **({"compiled_code": optimum.compiled} if optimum.compiled is not None else {})}
    baseline_record, baseline_times = split_timings(baseline_solver)
    record, times = split_timings(solver)
    planners = {"baseline": planner_entry(plans.baseline_verdict, baseline_record),
                "collocation": planner_entry(plans.verdict, record)}
    report = build_report(problem, source, planners, {**plans.extra, **({"warnings": hints} if hints else {})})
    solves = [{k: s[k] for k in ("intervals", "round", "constraints", "iterations", "solve_s", "raced")}
              for s in optimum.solves]
    timings = {"planners": {"baseline": baseline_times,
                            "collocation": {**times, "split": optimum.total_split, **({"solves": solves} if solves else {})}},
               **plans.timings, "wall_time_s": time.perf_counter() - started}
    return Result(problem, source, report, timings,
                  PlannerResult("baseline", plans.baseline.trajectory, plans.baseline_verdict, baseline_record),
                  PlannerResult("collocation", optimum.trajectory, plans.verdict, record), task, plans)


def _owned_files(keep_figures: bool):
    """Which files of a result folder a solve's set owns (replaced or removed by a new set):
    the reports, plans, CSVs and timings, and the figures unless ``keep_figures`` (--no-plots
    keeps the figures drawn before, as report.md embeds them)."""
    from hatopt.outputs.export import PLANS_FILE, PROBLEM_FILE
    from hatopt.outputs.figure_names import solution_figures
    from hatopt.outputs.report import TIMINGS_FILE

    names = {"report.json", "report.md", PROBLEM_FILE, PLANS_FILE, TIMINGS_FILE}
    figures = set(solution_figures(True)) | set(solution_figures(False))

    def owned(name: str) -> bool:
        return (name in names or (name.startswith("trajectory_") and name.endswith(".csv"))
                or (name in figures and not keep_figures))

    return owned
