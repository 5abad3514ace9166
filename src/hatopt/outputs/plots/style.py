"""What every figure shares: the non-interactive backend, one colour and line style per
planner, the title, and the atomic PNG save that also closes the figure.

Kept apart so that each planner looks the same in every figure, and so that importing any
figure module selects matplotlib's "Agg" backend (no screen needed) before pyplot loads.
"""

from __future__ import annotations

from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402

from hatopt.outputs.files import atomic_path  # noqa: E402

DPI = 120
PLANNER_COLORS = {"baseline": "#6b6b6b", "collocation": "#1f77b4"}
SPARE_PLANNER_COLORS = ["#2ca02c", "#9467bd", "#17becf", "#bcbd22"]
PLANNER_STYLES = {"baseline": "-.", "collocation": "-"}
SPARE_PLANNER_STYLES = [":", (0, (5, 1, 1, 1)), (0, (1, 1))]

__all__ = ["DPI", "plt", "planner_colors", "planner_styles", "save_png", "title"]


def planner_colors(names) -> dict[str, str]:
    """A fixed colour per planner name (baseline grey, collocation blue, others from a palette)."""
    spare = iter(SPARE_PLANNER_COLORS * 4)
    return {name: PLANNER_COLORS.get(name) or next(spare) for name in names}


def planner_styles(names) -> dict[str, object]:
    """A fixed line style per planner name (baseline dash-dot, collocation solid)."""
    spare = iter(SPARE_PLANNER_STYLES * 4)
    return {name: PLANNER_STYLES.get(name) or next(spare) for name in names}


def save_png(fig, path: Path, dpi: int = DPI) -> Path:
    """Save as PNG atomically, then close the figure (a long batch does not accumulate open
    figures); bbox "tight" keeps legends placed outside the axes in the image."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.12)
    finally:
        plt.close(fig)
    return path


def title(problem) -> str:
    """The figure title's prefix: the problem's name."""
    return problem.name or "problem"
