"""Cost reports: ``report.json`` (the contract other tools read), ``report.md``, trajectory CSVs.

The JSON holds one object per planner under ``"planners"`` with the verifier's figures
and the solver's record; the Markdown is the same table a
student can paste; each ``trajectory_PLANNER.csv`` has the header
``t,q1..qn,v1..vn,a1..an,tau1..taun`` and enough rows to redraw every plot.

Nothing in report.json or report.md depends on the machine or the run: the solve and build
times (and the compiled library's path) go to ``timings.json`` beside them, which git ignores,
so solving a shipped problem again leaves the committed reports as they were. The folder also
gets ``problem.json`` and ``plans.npz``, from which both plans are rebuilt (``outputs.export``).
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from hatopt import __version__
from hatopt.outputs.files import write_bytes, write_text
from hatopt.trajectory import Trajectory
from hatopt.problem.budget import MAX_REPLAY_STEPS

CSV_SAMPLES_PER_INTERVAL = 10
TIMINGS_FILE = "timings.json"
# a planner record's keys that depend on the machine or the run: they go to timings.json
TIMING_KEYS = ("solve_time_s", "build_time_s")


class OutputCollision(ValueError):
    """The result folder holds the results of another problem file; nothing was written."""

    def __init__(self, folder: Path, previous: str, source: str):
        self.folder, self.previous, self.source = Path(folder), previous, source
        super().__init__(f"{self.folder}/ holds the results of {previous}, not of {source}; nothing written: "
                         f"save elsewhere or give the problem another name (name: in the file)")


def _candidates(source: str, folder: Path) -> set[Path]:
    """Where a report's ``source`` may be: as written, from here and from the folder above the
    results folder (a report written from the project's root says ``problems/NAME.yaml``)."""
    path = Path(source)
    if path.is_absolute():
        return {path.resolve()}
    return {(Path.cwd() / path).resolve(), (Path(folder).resolve().parent.parent / path).resolve()}


def check_destination(folder: str | Path, source: str) -> None:
    """Raise :class:`OutputCollision` when ``folder`` holds a report.json made from another source
    file than ``source`` (paths compared resolved); a folder without one is free."""
    folder = Path(folder)
    try:
        previous = json.loads((folder / "report.json").read_text(encoding="utf-8")).get("source")
    except (FileNotFoundError, NotADirectoryError):
        return
    except (OSError, ValueError, AttributeError):
        previous = "an unreadable report.json"
    if not isinstance(previous, str):
        previous = "an unknown source"
    if Path(source).resolve() in _candidates(previous, folder):
        return
    raise OutputCollision(folder, previous, source)


def _solve_lines(entry: dict) -> list[str]:
    """report.md's list of the NLP solves that led to the optimum, when there was more than one
    (lazy clearance rounds, refined meshes): the planner table's iterations are their sum."""
    solves = entry.get("solves") or []
    if len(solves) < 2:
        return []
    lines = [f"**Solves** that led to the optimum ({len(solves)}; the iterations above are their sum; "
             "their times are in timings.json):", "",
             "| mesh (intervals) | round | constraints | iterations |", "|---|---|---|---|"]
    lines += [f"| {s['intervals']} | {s['round']}{' (raced)' if s.get('raced') else ''} | {s['constraints']} "
              f"| {s['iterations']} |" for s in solves]
    return lines + [""]


def split_timings(solver: dict) -> tuple[dict, dict]:
    """A planner's solver record without what depends on the machine or the run, and that part."""
    kept = {k: v for k, v in solver.items() if k not in TIMING_KEYS}
    timings = {k: solver[k] for k in TIMING_KEYS if solver.get(k) is not None}
    compiled = solver.get("compiled_code")
    if compiled is not None:  # the library's path is the machine's; whether it was compiled now, the run's
        kept["compiled_code"] = {"used": compiled.get("library") is not None,
                                 **({"scope": compiled["scope"]} if compiled.get("scope") else {}),
                                 **({"note": compiled["note"]} if compiled.get("note") else {})}
        timings["compiled_code"] = compiled
    return kept, timings


def mesh_intervals(report: dict) -> int:
    """The intervals of the mesh the optimiser's plan is on: the last refinement round's, else the file's."""
    rounds = report.get("refinement", {}).get("rounds") or []
    return int(rounds[-1]["intervals"]) if rounds else int(report["transcription"]["intervals"])


def mesh_text(report: dict) -> str:
    """The mesh in words: "50 intervals", or "83 intervals (refined from 20)"."""
    used, given = mesh_intervals(report), report["transcription"]["intervals"]
    return f"{used} intervals" + (f" (refined from {given})" if used != given else "")


def planner_entry(verdict, solver: dict) -> dict:
    """One planner's report object: the verdict's figures plus its solver record."""
    entry = verdict.to_dict()
    entry.update(solver)
    return entry


def build_report(problem, source: str, planners: dict, extra: dict | None = None) -> dict:
    """The ``report.json`` object for one problem."""
    report = {
        "problem": problem.name,
        "source": source,
        "description": problem.description.strip(),
        "hatopt_version": __version__,
        "duration_s": problem.duration_s,
        "transcription": problem.transcription.model_dump(),
        "goal": problem.goal.model_dump(mode="json"),
        "rk4_step_s": problem.verify.rk4_step_s,  # asked; each planner's entry has the step used
        "planners": planners,
    }
    if hasattr(problem.goal, "resting"):  # goal.place_on: where the hat rests, computed from the shapes
        report["resting"] = problem.goal.resting.to_dict()
    report.update(extra or {})
    return report


def trajectory_csv(trajectory: Trajectory) -> str:
    """The trajectory sampled densely as CSV text (header t,q1..qn,v1..vn,a1..an,tau1..taun)."""
    times = trajectory.dense_times(CSV_SAMPLES_PER_INTERVAL)
    samples = trajectory.sample(times)
    n = samples["q"].shape[1]
    header = ["t"] + [f"{name}{j + 1}" for name in ("q", "v", "a", "tau") for j in range(n)]
    table = np.column_stack([times, samples["q"], samples["v"], samples["a"], samples["tau"]])
    buffer = io.StringIO()
    np.savetxt(buffer, table, delimiter=",", header=",".join(header), comments="", fmt="%.10g")
    return buffer.getvalue()


def peak_torque_ratio(entry: dict) -> float:
    """A planner's largest peak torque as a fraction of its joint's limit (over the joints)."""
    return max(t / lim for t, lim in zip(entry["peak_torque"], entry["torque_limit"]))


def duration_text(report: dict) -> str:
    """The problem's duration in words: seconds, or free with the optimum found."""
    if report["duration_s"] == "free":
        return f"free (optimum {report['minimum_time']['optimal_duration_s']:.3f} s)" if "minimum_time" in report \
            else "free"
    return f"{report['duration_s']:g} s"


def _fmt_list(values, digits=3) -> str:
    return ", ".join(f"{v:.{digits}g}" for v in values)


def _fmt(value, spec: str) -> str:
    return "—" if value is None else format(value, spec)


FIGURE_TITLES = {"workspace.png": "valid workspace", "joints.png": "joint angles and velocities",
                 "torques.png": "torques against their limits", "snapshots.png": "snapshots of both plans",
                 "path3d.png": "the gripper's path in 3-D", "animation.gif": "animation"}


def _optimum_lines(report: dict) -> list[str]:
    """The report.md sections on the optimum: its terms, every warm start, the solver's
    residuals, the limits it rides and the optimality check."""
    from hatopt.checks.active import describe

    lines = []
    objective = report.get("objective")
    if objective and objective.get("terms"):
        parts = ", ".join(f"{name} {term['value']:.6g} ({term['share']:.1%} of the optimum)"
                          for name, term in objective["terms"].items())
        lines += [f"**Objective** {objective['value']:.6g}: {parts}.", ""]
    multistart = report.get("multistart")
    if multistart:
        lines += [f"**Warm starts** ({len(multistart['starts'])}; kept: {multistart['chosen']}, spread of the "
                  f"converged optima {multistart['spread']:.2%}):", "",
                  "| start | status | objective | effort | duration (s) | iterations |", "|---|---|---|---|---|---|"]
        for row in multistart["starts"]:
            mark = " **(kept)**" if row.get("chosen") else ""
            lines.append(f"| {row['start']}{mark} | {row['status']} | {_fmt(row.get('objective'), '.6g')} "
                         f"| {_fmt(row.get('effort'), '.6g')} | {_fmt(row.get('duration_s'), '.4g')} "
                         f"| {_fmt(row.get('iterations'), 'd')} |")
        lines.append("")
    optimum = report.get("optimum")
    if optimum:
        residuals = optimum.get("solver_residuals")
        if residuals:
            lines += [f"**KKT residuals** at the solver's last iterate: primal infeasibility "
                      f"{residuals['primal_infeasibility']:.1e}, dual infeasibility "
                      f"{residuals['dual_infeasibility']:.1e}, barrier parameter {residuals['barrier']:.1e}.", ""]
        retried = optimum.get("retried_monotone")
        if retried:
            lines += [f"**Barrier update:** the last solve with Ipopt's adaptive barrier update ended at "
                      f"{retried['status']} after {retried['iterations']} iterations; it was solved again from "
                      f"the same start with the monotone one (both counted in its iterations).", ""]
        active = describe(optimum.get("active_limits", []))
        lines += (["**Active limits** (the optimum rides them):", ""] + [f"- {line}" for line in active]
                  if active else ["**Active limits:** none; no position, velocity or torque limit is reached."])
        lines.append("")
    check = report.get("optimality_check")
    if check:
        lines += [f"**Optimality check:** re-solved on {check['intervals']} intervals with {check['scheme']} "
                  f"({check['status']}): {check['figure']} {check['check']:.6g} against {check['plan']:.6g}, "
                  f"{check['relative_difference']:.3%} apart ({'agrees' if check['agrees'] else '**does not agree**'} "
                  f"within {check['tolerance']:.1%}).", ""]
    return lines


def _replay_step_lines(report: dict) -> list[str]:
    """A sentence when the re-integration ran at a coarser step than verify.rk4_step_s asked
    (``checks.verify.replay_step`` bounds a long plan's replay to a fixed number of steps)."""
    asked = report.get("rk4_step_s")
    used = max((p.get("rk4_step_s") or 0.0 for p in report["planners"].values()), default=0.0)
    if asked is None or used <= asked * (1 + 1e-9):
        return []
    return ["", f"Re-integration step: {1000 * used:.3g} ms instead of verify.rk4_step_s = {1000 * asked:.3g} ms, "
                f"so that replaying the {duration_text(report)} plan takes at most "
                f"{MAX_REPLAY_STEPS:,} RK4 steps per pass."]


def markdown(report: dict, figures=()) -> str:
    """The report as a Markdown page: one row per planner, then the violations, then ``figures``
    (file names in the same folder) embedded."""
    lines = [
        f"# {report['problem']}",
        "",
        report["description"] or "",
        "",
        f"Source: `{report['source']}` · duration {duration_text(report)} · "
        f"{report['transcription']['method']}, {mesh_text(report)} · "
        f"hatopt {report['hatopt_version']}",
        "",
        "| planner | feasible | effort ∫Στ² dt (N²·m²·s) | peak torque (N·m) | torque limit (N·m) "
        "| peak velocity (rad/s) | duration (s) "
        "| iterations | final pose error (m / rad) | max interval defect (rad, rad/s) "
        "| open-loop drift (m) | min clearance (mm) | solver status |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, p in report["planners"].items():
        lines.append(
            f"| {name} | {'yes' if p['feasible'] else '**no**'} | {p['effort']:.4g} | {_fmt_list(p['peak_torque'])} "
            f"| {_fmt_list(p['torque_limit'])} | {_fmt_list(p['peak_velocity'])} | {p['duration_s']:g} "
            f"| {_fmt(p.get('iterations'), 'd')} | {p['final_position_error_m']:.1e} / {p['final_orientation_error_rad']:.1e} "
            f"| {p['max_interval_defect_q_rad']:.1e}, {p['max_interval_defect_v_rad_s']:.1e} "
            f"| {p['resim_final_position_error_m']:.2g} "
            f"| {_fmt(None if p['min_clearance_m'] is None else 1000 * p['min_clearance_m'], '.1f')} "
            f"| {p.get('solver_status', '—')} |"
        )
    lines.append("")
    if report.get("warnings"):
        lines += ["**Warnings** (valid input that is probably a slip):", ""]
        lines += [f"- {w}" for w in report["warnings"]] + [""]
    if report.get("impossible"):
        lines.append("**No plan: the problem is impossible.**")
        lines.append("")
        lines.extend(f"- {reason}" for reason in report["reasons"])
        lines.append("")
    for name, p in report["planners"].items():
        if p["violations"]:
            lines.append(f"**{name} violations**")
            lines.append("")
            lines.extend(f"- {v}" for v in p["violations"])
            lines.append("")
    if "resting" in report:
        rest = report["resting"]
        if "axis_xy_m" in rest:  # in 3-D, on the head link's meshes
            (ax, ay), grip = rest["axis_xy_m"], rest["gripper_position_m"]
            lines += [f"**Resting pose** (computed from the meshes): the crown's axis vertical through the top of "
                      f"{rest['obstacle']} ({ax:.4f}, {ay:.4f}, {rest['head_top_z_m']:.4f}) m, the opening at "
                      f"z = {rest['opening_z_m']:.4f} m ({rest['contact']} touches first; the head reaches "
                      f"{1000 * rest['head_inside_crown_m']:.1f} mm into the crown), the gripper at "
                      f"({grip[0]:.4f}, {grip[1]:.4f}, {grip[2]:.4f}) m, holding the brim from yaw "
                      f"{rest['grasp_yaw_deg']:g}°.", ""]
        else:
            lines += [f"**Resting pose** (computed from the shapes): the crown's axis at x = {rest['axis_x_m']:.4f} m, "
                      f"the opening at y = {rest['opening_y_m']:.4f} m ({rest['contact']}; the {rest['obstacle']} "
                      f"reaches {1000 * rest['head_inside_crown_m']:.1f} mm into the crown), the gripper at "
                      f"({rest['gripper_position_m'][0]:.4f}, {rest['gripper_position_m'][1]:.4f}) m, "
                      f"{rest['gripper_orientation_deg']:g}°.", ""]
        for name, p in report["planners"].items():
            descent = (p.get("placement") or {}).get("descent")
            if descent:
                lines += [f"- {name}: over its last {100 * report['goal']['descent_m']:g} cm down (from "
                          f"{descent['from_time_s']:.3f} s) the crown's axis is at most "
                          f"{1000 * descent['max_lateral_m']:.2f} mm from the {rest['obstacle']}'s, the brim at most "
                          f"{descent['max_tilt_deg']:.2f}° from level"]
        lines.append("")
    if "minimum_time" in report:
        lines += [f"**Minimum time:** {report['minimum_time']['verdict']}.", ""]
    if "refinement" in report:
        refinement = report["refinement"]
        lines += [f"**Mesh refinement** to a re-integration gap below {refinement['tolerance']:g} per interval "
                  f"({'reached' if refinement['converged'] else 'NOT reached'}):", "",
                  "| round | intervals | max gap (rad, rad/s) | solver status | iterations |", "|---|---|---|---|---|"]
        lines += [f"| {r['round']} | {r['intervals']} | {r['max_estimate']:.3g} | {r['solver_status']} "
                  f"| {r['iterations']} |" for r in refinement["rounds"]]
        lines.append("")
        if refinement.get("stopped"):
            lines += [f"Refinement stopped: {refinement['stopped']}.", ""]
    lines += _solve_lines(report["planners"].get("collocation", {}))
    lines += _optimum_lines(report)
    for note in report.get("notes", []):
        lines.append(f"> {note}")
        lines.append("")
    for name in figures:
        if name.endswith(".html"):
            lines += [f"[{name}]({name}): both plans animated in a browser (opens from disk; "
                      f"or `hatopt view` on this folder)", ""]
        else:
            lines += [f"![{FIGURE_TITLES.get(name, Path(name).stem)}]({name})", ""]
    lines.append(
        "Open-loop drift: the gripper's distance from the goal when the plan's torques are replayed "
        "from the start without feedback; an arm ending near upright drifts for any plan, so it is "
        "reported, not gated. The feasibility gate is the per-interval re-integration defect."
    )
    lines += _replay_step_lines(report)
    return "\n".join(lines) + "\n"


def write_results(folder: Path, report: dict, trajectories: dict[str, Trajectory], problem=None,
                  figures=()) -> list[Path]:
    """Write report.json, report.md, one CSV per planner, and (given the problem) problem.json and
    plans.npz into ``folder``; report.md embeds ``figures``.

    Every file is made before any is touched, and each is then renamed into place:
    a failure while preparing the results leaves the previous ones exactly as they were.
    """
    from hatopt.outputs.export import PLANS_FILE, PROBLEM_FILE, plans_archive, problem_json

    texts = {f"trajectory_{name}.csv": trajectory_csv(trajectory) for name, trajectory in trajectories.items()}
    if problem is not None:
        texts[PROBLEM_FILE] = problem_json(problem)
    blobs = {PLANS_FILE: plans_archive(trajectories)} if trajectories else {}
    texts["report.json"] = json.dumps(report, indent=2, default=_jsonable) + "\n"
    texts["report.md"] = markdown(report, figures)
    return ([write_bytes(folder / name, data) for name, data in blobs.items()]
            + [write_text(folder / name, text) for name, text in texts.items()])


def write_timings(folder: Path, timings: dict) -> Path:
    """``timings.json``: the run's times (solve, build, figures), kept out of the reports."""
    return write_text(Path(folder) / TIMINGS_FILE, json.dumps(timings, indent=2, default=_jsonable) + "\n")


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def comparison_markdown(reports: list[dict]) -> str:
    """``results/comparison.md``: every planner of every problem in one table (no times: they are
    the machine's, in each folder's timings.json)."""
    lines = [
        "# Comparison across problems and planners",
        "",
        "| problem | planner | feasible | effort (N²·m²·s) | peak torque / limit (max over joints) | duration (s) "
        "| intervals | iterations | violations |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for report in reports:
        if report.get("impossible"):
            lines.append(f"| {report['problem']} | — | impossible | — | — | {duration_text(report)} | — | — "
                         f"| {len(report['reasons'])} |")
        for name, p in report["planners"].items():
            ratio = peak_torque_ratio(p)
            lines.append(
                f"| {report['problem']} | {name} | {'yes' if p['feasible'] else '**no**'} | {p['effort']:.4g} "
                f"| {ratio:.2f} | {p['duration_s']:g} | {mesh_intervals(report)} "
                f"| {_fmt(p.get('iterations'), 'd')} | {len(p['violations'])} |"
            )
    lines += ["", "Iterations: every solve that led to the optimum (the chosen warm start's lazy clearance "
              "rounds and the refined meshes; each problem's report.md lists them); intervals: the last mesh's."]
    return "\n".join(lines) + "\n"
