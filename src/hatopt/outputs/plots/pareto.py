"""The effort-against-duration figure of a sweep (:mod:`hatopt.pareto`): minimum effort at
each fixed duration, the infeasible points crossed, the minimum time T* dashed.

Drawn here with the other figures so that it gets the same backend and atomic save; the
sweep itself (solving, the JSON and CSV) stays in :mod:`hatopt.pareto`.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hatopt.outputs.files import atomic_path
from hatopt.outputs.plots.style import DPI, PLANNER_COLORS, plt


def plot_pareto(path: Path, data: dict) -> Path:
    """pareto.png from a sweep's ``data`` (as :func:`hatopt.pareto.sweep` returns it)."""
    fig, ax = plt.subplots(figsize=(7.0, 4.6))
    durations = np.array([r["duration_s"] for r in data["points"]])
    efforts = np.array([r["effort"] for r in data["points"]])
    ok = np.array([r["feasible"] for r in data["points"]])
    ax.plot(durations, efforts, "-", color="#1f77b4", lw=1.5, label="optimum: minimum effort at a fixed duration")
    ax.scatter(durations[ok], efforts[ok], color="#1f77b4", zorder=3, label="feasible (verified)")
    if (~ok).any():
        ax.scatter(durations[~ok], efforts[~ok], marker="x", color="#d62728", zorder=3, label="not feasible")
    if all("baseline_effort" in r for r in data["points"]):  # sweeps written before the baseline was kept lack it
        base = np.array([r["baseline_effort"] for r in data["points"]])
        base_ok = np.array([r["baseline_feasible"] for r in data["points"]])
        ax.plot(durations, base, "-.", color=PLANNER_COLORS["baseline"], lw=1.4,
                label="baseline (IK + quintic) at the same duration")
        ax.scatter(durations[base_ok], base[base_ok], color=PLANNER_COLORS["baseline"], s=18, zorder=3)
        if (~base_ok).any():
            ax.scatter(durations[~base_ok], base[~base_ok], marker="x", color=PLANNER_COLORS["baseline"], zorder=3,
                       label="baseline not feasible (why: pareto.json)")
    ax.axvline(data["minimum_time_s"], color="#d62728", ls="--", lw=1.2,
               label=f"minimum time T* = {data['minimum_time_s']:.3f} s")
    ax.set_xlabel("duration T (s)")
    ax.set_ylabel("effort ∫Στ² dt (N²·m²·s)")
    ax.set_title(f"{data['problem']}: effort against duration")
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8.5)
    fig.tight_layout()
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=DPI)
    finally:
        plt.close(fig)
    return path
