"""Figures of a solved problem: the workspace, joint motion, torques, snapshots, an animation
(planar arms) or the 3-D path and the robot's meshes (arms in 3-D), an HTML animation of both
plans (every arm), and the effort-against-duration sweep.

One module per kind of figure (``series``, ``planar``, ``workspace``, ``spatial``, ``pareto``;
shared styles in ``style``); :func:`plot_solution` writes the set that fits the problem.
Units in every figure: metres, degrees on the joint plot, rad/s, N·m, seconds.
"""

from __future__ import annotations

import time
from pathlib import Path

from hatopt.forked import run_jobs
from hatopt.outputs.figure_names import solution_figures
from hatopt.outputs.files import atomic_path
from hatopt.outputs.plots.pareto import plot_pareto
from hatopt.outputs.plots.planar import animate, plot_snapshots
from hatopt.outputs.plots.series import plot_joints, plot_torques
from hatopt.outputs.plots.spatial import plot_path_3d
from hatopt.outputs.plots.style import plt
from hatopt.outputs.plots.workspace import _plot_workspace, plot_workspace

__all__ = ["animate", "plot_joints", "plot_pareto", "plot_path_3d", "plot_snapshots", "plot_solution",
           "plot_torques", "plot_workspace", "plt", "solution_figures"]

# the figures in the order they are handed to the workers, the dearest first (the rest after)
FIGURE_COST = {name: rank for rank, name in enumerate(("animation.gif", "snapshots.png", "workspace.png"))}
GIF_FRAMES_3D = 20  # render_gif of a 3-D arm: ~0.6 s a frame for Talos on this machine
HTML_TRIANGLES_3D = 40_000  # Talos's page: 2.4 MB instead of 5.4 MB at full resolution (docs/rendering.md)


def plot_solution(task, folder: Path, trajectories: dict, ik_solutions, gif: bool = True, notes=None,
                  on_figure=None, timings: dict | None = None) -> list[Path]:
    """Write :func:`solution_figures` to ``folder``: for a planar arm workspace.png, joints.png,
    torques.png, snapshots.png (and animation.gif); for an arm in 3-D joints.png, torques.png,
    path3d.png and the robot's meshes along both plans, snapshots.png (a strip of poses) and
    animation.gif; for every arm animation.html (both plans, self-contained; ``notes``: a line per
    plan under its controls). ``on_figure(name)`` is called before each figure; ``timings`` gets
    the seconds each took (and ``robot_scene``: making the robot's drawable scene, once, before
    the figures are handed to the workers of ``hatopt.forked``)."""
    problem, model = task.problem, task.model
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    timings = {} if timings is None else timings
    scene = []  # made once, on first use (Talos: loads and decimates its meshes)

    def robot_scene():
        if not scene:
            from hatopt.render.scene import scene_from_problem

            scene.append(scene_from_problem(problem, model))
        return scene[0]

    def snapshots_3d(path):
        from hatopt.render.snapshots import render_snapshots

        with atomic_path(path, suffix=".png") as tmp:
            render_snapshots(robot_scene(), trajectories, tmp, layout="strip",
                             title=f"{problem.name}: both plans at the start, a third, two thirds and the end")
        return path

    def gif_3d(path):
        from hatopt.render.snapshots import render_gif

        with atomic_path(path, suffix=".gif") as tmp:
            render_gif(robot_scene(), trajectories, tmp, frames=GIF_FRAMES_3D)
        return path

    def html(path):
        from hatopt.render.html import write_html

        with atomic_path(path, suffix=".html") as tmp:
            write_html(robot_scene(), trajectories, tmp, max_triangles=None if task.planar else HTML_TRIANGLES_3D,
                       title=f"hatopt: {problem.name}", notes=notes)
        return path

    if task.planar:
        makers = {"workspace.png": lambda p: _plot_workspace(problem, model, p, ik_solutions),
                  "joints.png": lambda p: plot_joints(problem, model, p, trajectories),
                  "torques.png": lambda p: plot_torques(problem, model, p, trajectories),
                  "snapshots.png": lambda p: plot_snapshots(problem, model, p, trajectories),
                  "animation.gif": lambda p: animate(problem, model, p, trajectories)}
    else:
        makers = {"joints.png": lambda p: plot_joints(problem, model, p, trajectories),
                  "torques.png": lambda p: plot_torques(problem, model, p, trajectories),
                  "path3d.png": lambda p: plot_path_3d(problem, model, p, trajectories),
                  "snapshots.png": snapshots_3d, "animation.gif": gif_3d}
    makers["animation.html"] = html
    names = solution_figures(task.planar, gif)
    started = time.perf_counter()
    robot_scene()  # before the workers fork (hatopt.forked): each starts with it
    timings["robot_scene"] = time.perf_counter() - started  # the meshes, loaded and decimated once for all
    longest_first = sorted(names, key=lambda name: FIGURE_COST.get(name, len(FIGURE_COST)))
    drawn = run_jobs({name: (lambda name=name: makers[name](folder / name)) for name in longest_first}, on_figure)
    timings.update({name: seconds for name, (_, seconds) in drawn.items()})
    return [drawn[name][0] for name in names]
