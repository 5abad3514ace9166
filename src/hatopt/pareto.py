"""Effort against duration: how much cheaper the placement gets when it may take longer.

First the minimum time T* (the problem with ``duration_s: free``), then the problem's own
fixed-duration objective (effort, plus its regularisers) at durations from T* to
``factor`` × T*, each solved and verified as ``hatopt solve`` would, with the baseline (IK +
quintic) at the same durations; a point that is not feasible says why (its first violation).
Writes ``pareto.json``, ``pareto.csv`` and ``pareto.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hatopt.checks.diagnose import precheck
from hatopt.outputs.files import write_text
from hatopt.pipeline import plan
from hatopt.problem import Problem
from hatopt.task import resolve

DEFAULT_POINTS = 8
DEFAULT_FACTOR = 3.0


def sweep(problem: Problem, points: int = DEFAULT_POINTS, factor: float = DEFAULT_FACTOR, on_point=None,
          client=None) -> dict:
    """T* and the minimum effort at ``points`` durations in [T*, factor·T*] (geometric spacing);
    with a Dask ``client``, the fixed-duration solves run on its workers (``hatopt sweep``'s engine)."""
    free = resolve(problem.model_copy(update={"duration_s": "free"}))
    goal = precheck(free)
    fastest = plan(free, goal)
    if not fastest.result.success:
        raise RuntimeError(f"the minimum-time problem did not solve: {fastest.result.status}")
    t_star = fastest.result.duration_s
    # just above T* the fixed-time problem is barely feasible; start the sweep a hair above it
    durations = [float(d) for d in t_star * np.geomspace(1.01, factor, points)]
    if client is not None:
        rows = _on_cluster(problem, durations, client, on_point)
    else:
        rows = []
        for i, duration in enumerate(durations):
            fixed = free.with_problem(problem.model_copy(update={"duration_s": duration}))
            run = plan(fixed, goal)  # warm-started from the baseline, both judged, as `hatopt solve`
            rows.append(_row(duration, run.verdict.effort, run.verdict.feasible, run.verdict.violations,
                             run.result.total_iterations, run.result.status, run.baseline_verdict))
            if on_point is not None:
                on_point(i + 1, points)
    return {"problem": problem.name, "minimum_time_s": t_star, "factor": factor, "points": rows}


def _reason(feasible: bool, violations) -> str:
    """Why a point is not feasible: its first violation (the solver's status comes first when it
    failed), or "" for a feasible one."""
    return "" if feasible else (violations[0] if violations else "not feasible")


def _row(duration, effort, feasible, violations, iterations, status, baseline) -> dict:
    """One point of the sweep: the optimum at ``duration`` and the baseline (a Verdict, or its
    report.json entry) at the same duration."""
    b = baseline if isinstance(baseline, dict) else {"effort": baseline.effort, "feasible": baseline.feasible,
                                                     "violations": baseline.violations}
    return {"duration_s": duration, "effort": effort, "feasible": feasible, "reason": _reason(feasible, violations),
            "iterations": iterations, "solver_status": status, "baseline_effort": b["effort"],
            "baseline_feasible": b["feasible"], "baseline_reason": _reason(b["feasible"], b["violations"])}


def _on_cluster(problem: Problem, durations: list[float], client, on_point) -> list[dict]:
    """The fixed-duration solves as tasks of ``hatopt sweep``'s engine (one duration each)."""
    from distributed import as_completed

    from hatopt.studies.axes import problem_hash
    from hatopt.studies.sweep import solve_chunk

    variants = [Problem.model_validate({**problem.model_dump(mode="json"), "duration_s": d}) for d in durations]
    futures = {client.submit(solve_chunk, [(problem_hash(v), v.model_dump(mode="json"))], "pareto", pure=False): i
               for i, v in enumerate(variants)}
    rows: list = [None] * len(variants)
    for done, future in enumerate(as_completed(futures), 1):
        i, record = futures[future], future.result()[0]
        if record["status"] != "ok":
            raise RuntimeError(f"the solve at {durations[i]:.3f} s ended {record['status']}: {record['error']}")
        entry, baseline = record["report"]["planners"]["collocation"], record["report"]["planners"]["baseline"]
        rows[i] = _row(durations[i], entry["effort"], entry["feasible"], entry["violations"], entry["iterations"],
                       entry["solver_status"], baseline)
        if on_point is not None:
            on_point(done, len(variants))
    return rows


def _csv_field(text: str) -> str:
    """A CSV field: quoted, inner quotes doubled (reasons contain commas)."""
    return '"' + text.replace('"', '""') + '"' if text else ""


PARETO_FILES = ("pareto.json", "pareto.csv", "pareto.png")


def write_sweep(folder: Path, data: dict) -> list[Path]:
    """pareto.json, pareto.csv and pareto.png in ``folder``, replacing the previous three as one
    set (``outputs.publish``; the folder's other files, a solve's, stay)."""
    from hatopt.outputs.publish import staged

    folder = Path(folder)
    lines = ["duration_s,effort,feasible,iterations,baseline_effort,baseline_feasible,reason,baseline_reason"] + [
        f"{r['duration_s']:.6g},{r['effort']:.8g},{int(r['feasible'])},{r['iterations']},{r['baseline_effort']:.8g},"
        f"{int(r['baseline_feasible'])},{_csv_field(r['reason'])},{_csv_field(r['baseline_reason'])}"
        for r in data["points"]]
    with staged(folder, owned=lambda name: name in PARETO_FILES) as staging:
        write_text(staging / "pareto.json", json.dumps(data, indent=2) + "\n")
        write_text(staging / "pareto.csv", "\n".join(lines) + "\n")
        from hatopt.outputs.plots.pareto import plot_pareto  # matplotlib: only when drawing (the CLI imports this module)

        plot_pareto(staging / "pareto.png", data)
    return [folder / name for name in PARETO_FILES]
