"""Cost reports: ``report.json`` (the contract other tools read), ``report.md``, trajectory CSVs.

The JSON holds one object per planner under ``"planners"`` with the verifier's figures
and the solver's record; the Markdown is the same table a
student can paste; each ``trajectory_PLANNER.csv`` has the header
``t,q1..qn,v1..vn,a1..an,tau1..taun`` and enough rows to redraw every plot.
"""

from __future__ import annotations

import io
import json
from pathlib import Path

import numpy as np

from hatopt import __version__
from hatopt.outputs.files import write_text
from hatopt.trajectory import Trajectory

CSV_SAMPLES_PER_INTERVAL = 10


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
        "planners": planners,
    }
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


def markdown(report: dict) -> str:
    """The report as a Markdown page: one row per planner, then the violations."""
    lines = [
        f"# {report['problem']}",
        "",
        report["description"] or "",
        "",
        f"Source: `{report['source']}` · duration {duration_text(report)} · "
        f"{report['transcription']['method']}, {report['transcription']['intervals']} intervals · "
        f"hatopt {report['hatopt_version']}",
        "",
        "| planner | feasible | effort ∫Στ² dt (N²·m²·s) | peak torque (N·m) | torque limit (N·m) | duration (s) "
        "| solve time (s) | iterations | final pose error (m / rad) | max interval defect (rad, rad/s) "
        "| open-loop drift (m) | min clearance (mm) | solver status |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, p in report["planners"].items():
        lines.append(
            f"| {name} | {'yes' if p['feasible'] else '**no**'} | {p['effort']:.4g} | {_fmt_list(p['peak_torque'])} "
            f"| {_fmt_list(p['torque_limit'])} | {p['duration_s']:g} | {_fmt(p.get('solve_time_s'), '.3f')} "
            f"| {_fmt(p.get('iterations'), 'd')} | {p['final_position_error_m']:.1e} / {p['final_orientation_error_rad']:.1e} "
            f"| {p['max_interval_defect_q_rad']:.1e}, {p['max_interval_defect_v_rad_s']:.1e} "
            f"| {p['resim_final_position_error_m']:.2g} "
            f"| {_fmt(None if p['min_clearance_m'] is None else 1000 * p['min_clearance_m'], '.1f')} "
            f"| {p.get('solver_status', '—')} |"
        )
    lines.append("")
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
    for note in report.get("notes", []):
        lines.append(f"> {note}")
        lines.append("")
    lines.append(
        "Open-loop drift: the gripper's distance from the goal when the plan's torques are replayed "
        "from the start without feedback; an arm ending near upright drifts for any plan, so it is "
        "reported, not gated. The feasibility gate is the per-interval re-integration defect."
    )
    return "\n".join(lines) + "\n"


def write_results(folder: Path, report: dict, trajectories: dict[str, Trajectory]) -> list[Path]:
    """Write report.json, report.md and one CSV per planner into ``folder``.

    Every text is made before any file is touched, and each file is then renamed into place:
    a failure while preparing the results leaves the previous ones exactly as they were.
    """
    texts = {f"trajectory_{name}.csv": trajectory_csv(trajectory) for name, trajectory in trajectories.items()}
    texts["report.json"] = json.dumps(report, indent=2, default=_jsonable) + "\n"
    texts["report.md"] = markdown(report)
    return [write_text(folder / name, text) for name, text in texts.items()]


def _jsonable(value):
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, np.ndarray):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def comparison_markdown(reports: list[dict]) -> str:
    """``results/comparison.md``: every planner of every problem in one table."""
    lines = [
        "# Comparison across problems and planners",
        "",
        "| problem | planner | feasible | effort (N²·m²·s) | peak torque / limit (max over joints) | duration (s) "
        "| solve time (s) | iterations | violations |",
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
                f"| {ratio:.2f} | {p['duration_s']:g} | {_fmt(p.get('solve_time_s'), '.3f')} "
                f"| {_fmt(p.get('iterations'), 'd')} | {len(p['violations'])} |"
            )
    return "\n".join(lines) + "\n"
