"""Figures of a solved problem: the workspace, joint motion, torques, snapshots, an animation
(planar arms) or the 3-D path (arms in 3-D), and the effort-against-duration sweep.

One module per kind of figure (``series``, ``planar``, ``workspace``, ``spatial``, ``pareto``;
shared styles in ``style``); :func:`plot_solution` writes the set that fits the problem.
Units in every figure: metres, degrees on the joint plot, rad/s, N·m, seconds.
"""

from __future__ import annotations

from pathlib import Path

from hatopt.outputs.plots.pareto import plot_pareto
from hatopt.outputs.plots.planar import animate, plot_snapshots
from hatopt.outputs.plots.series import plot_joints, plot_torques
from hatopt.outputs.plots.spatial import plot_path_3d
from hatopt.outputs.plots.style import plt
from hatopt.outputs.plots.workspace import _plot_workspace, plot_workspace

__all__ = ["animate", "plot_joints", "plot_pareto", "plot_path_3d", "plot_snapshots", "plot_solution",
           "plot_torques", "plot_workspace", "plt"]


def plot_solution(task, folder: Path, trajectories: dict, ik_solutions, gif: bool = True) -> list[Path]:
    """Write workspace.png, joints.png, torques.png, snapshots.png (and animation.gif) to ``folder``;
    for an arm in 3-D, joints.png, torques.png and path3d.png (the planar figures do not apply)."""
    problem, model = task.problem, task.model
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    if not task.planar:
        return [plot_joints(problem, model, folder / "joints.png", trajectories),
                plot_torques(problem, model, folder / "torques.png", trajectories),
                plot_path_3d(problem, model, folder / "path3d.png", trajectories)]
    files = [
        _plot_workspace(problem, model, folder / "workspace.png", ik_solutions),
        plot_joints(problem, model, folder / "joints.png", trajectories),
        plot_torques(problem, model, folder / "torques.png", trajectories),
        plot_snapshots(problem, model, folder / "snapshots.png", trajectories),
    ]
    if gif:
        files.append(animate(problem, model, folder / "animation.gif", trajectories))
    return files
