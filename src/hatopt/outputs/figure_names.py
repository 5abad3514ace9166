"""The names of the figures a solve writes, without importing matplotlib (a ``--no-plots`` solve
needs the names, to know which files of an earlier set it keeps, but draws nothing)."""

from __future__ import annotations


def solution_figures(planar: bool, gif: bool = True) -> list[str]:
    """The files ``outputs.plots.plot_solution`` writes, in its order."""
    if planar:
        names = ["workspace.png", "joints.png", "torques.png", "snapshots.png"]
    else:
        names = ["joints.png", "torques.png", "path3d.png", "snapshots.png"]
    return names + (["animation.gif"] if gif else []) + ["animation.html"]
