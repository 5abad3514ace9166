"""Effort against duration: how much cheaper the placement gets when it may take longer.

First the minimum time T* (the problem with ``duration_s: free``), then the problem's own
fixed-duration objective (effort, plus its regularisers) at durations from T* to
``factor`` × T*, each solved and verified as ``hatopt solve`` would. Writes ``pareto.json``, ``pareto.csv`` and ``pareto.png``.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from hatopt.checks.diagnose import precheck
from hatopt.outputs.files import write_text
from hatopt.outputs.plots.pareto import plot_pareto
from hatopt.pipeline import plan
from hatopt.problem import Problem
from hatopt.task import resolve

DEFAULT_POINTS = 8
DEFAULT_FACTOR = 3.0


def sweep(problem: Problem, points: int = DEFAULT_POINTS, factor: float = DEFAULT_FACTOR, on_point=None) -> dict:
    """T* and the minimum effort at ``points`` durations in [T*, factor·T*] (geometric spacing)."""
    free = resolve(problem.model_copy(update={"duration_s": "free"}))
    goal = precheck(free)
    fastest = plan(free, goal)
    if not fastest.result.success:
        raise RuntimeError(f"the minimum-time problem did not solve: {fastest.result.status}")
    t_star = fastest.result.duration_s
    rows = []
    # just above T* the fixed-time problem is barely feasible; start the sweep a hair above it
    for i, duration in enumerate(t_star * np.geomspace(1.01, factor, points)):
        fixed = free.with_problem(problem.model_copy(update={"duration_s": float(duration)}))
        run = plan(fixed, goal, judge_baseline=False)  # warm-started from the baseline, as `hatopt solve`
        rows.append({"duration_s": float(duration), "effort": run.verdict.effort, "feasible": run.verdict.feasible,
                     "iterations": run.result.iterations, "solver_status": run.result.status})
        if on_point is not None:
            on_point(i + 1, points)
    return {"problem": problem.name, "minimum_time_s": t_star, "factor": factor, "points": rows}


def write_sweep(folder: Path, data: dict) -> list[Path]:
    """pareto.json, pareto.csv and pareto.png in ``folder``."""
    folder = Path(folder)
    lines = ["duration_s,effort,feasible,iterations"] + [
        f"{r['duration_s']:.6g},{r['effort']:.8g},{int(r['feasible'])},{r['iterations']}" for r in data["points"]]
    written = [write_text(folder / "pareto.json", json.dumps(data, indent=2) + "\n"),
               write_text(folder / "pareto.csv", "\n".join(lines) + "\n")]
    return written + [plot_pareto(folder / "pareto.png", data)]
