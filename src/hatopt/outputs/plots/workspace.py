"""The workspace figure of a planar arm: where the gripper can reach, where it can hold the
goal's orientation, the goal's IK arms (the chosen ones solid, the excluded ones dashed).

It draws what :mod:`hatopt.outputs.workspace` computes, with the arm, hat, obstacles and
goal drawn as in the snapshots (:mod:`hatopt.outputs.plots.planar`).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from hatopt.model.robots import link_lengths
from hatopt.outputs.plots.planar import (HAT_COLOR, OBSTACLE_EDGE, OBSTACLE_FACE, draw_arm, draw_obstacles,
                                         forward_points, goal_label)
from hatopt.outputs.plots.style import plt, save_png, title
from hatopt.outputs.workspace import fill_sampling_holes, goal_branches, orientation_mask, reachable_points
from hatopt.planners.ik import ELBOW_DOWN, ELBOW_UP

WORKSPACE_GRID = 241  # cells per side of the brim-horizontal grid
REGION_COLOR = "#ff9f1c"


def plot_workspace(task, path: Path, ik_solutions=None) -> Path:
    """The valid workspace of ``task``'s planar arm (see :func:`_plot_workspace`)."""
    return _plot_workspace(task.problem, task.model, path, ik_solutions)


def _plot_workspace(problem, model, path: Path, ik_solutions=None) -> Path:
    """The gripper's reachable set, where the brim can be at the goal orientation, the goal's IK arms."""
    path = Path(path)
    data = model.createData()
    reach = float(np.sum(link_lengths(model)))
    extent = reach * 1.08
    fig, ax = plt.subplots(figsize=(6.6, 7.6))

    pts = reachable_points(model)
    bins = np.linspace(-extent, extent, 141)
    counts, _, _ = np.histogram2d(pts[:, 0], pts[:, 1], bins=[bins, bins])
    counts = fill_sampling_holes(counts.T)
    density = np.ma.masked_equal(counts, 0)
    top = np.log1p(counts.max())
    # light shades only: the smallest count maps to a pale blue, the largest to a medium blue
    ax.imshow(np.log1p(density), origin="lower", extent=(-extent, extent, -extent, extent), cmap="Blues",
              vmin=-0.3 * top, vmax=2.4 * top, interpolation="nearest", zorder=0)
    handles = [Patch(facecolor="#c6dbef", edgecolor="none",
                     label="reachable by the gripper within joint limits\n(darker: more joint configurations)")]

    n = model.njoints - 1
    angle = math.radians(problem.goal.orientation_deg) if problem.robot.controls_orientation() else None
    grid = np.linspace(-extent, extent, WORKSPACE_GRID)
    mask = orientation_mask(model, grid, grid, angle)
    if mask is not None and mask.any():
        ax.contourf(grid, grid, mask.astype(float), levels=[0.5, 1.5], colors=[REGION_COLOR], alpha=0.6, zorder=1)
        ax.contour(grid, grid, mask.astype(float), levels=[0.5], colors=["#c96f00"], linewidths=1.0, zorder=1)
        what = (f"gripper at {problem.goal.orientation_deg:g}° (brim horizontal, as at the goal)"
                if n == 3 else "reachable (2R: position only)")
        handles.append(Patch(facecolor=REGION_COLOR, alpha=0.6, edgecolor="#c96f00", label=what))

    ax.scatter([0], [0], marker="s", s=60, color="black", zorder=6)
    handles.append(Line2D([], [], marker="s", color="black", ls="none", label="shoulder (origin)"))
    if problem.scene is not None:
        draw_obstacles(ax, problem.scene)
        handles.append(Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE,
                             label=f"obstacles (clearance ≥ {problem.scene.margin_m * 1000:g} mm)"))

    styles = {ELBOW_UP: "#2ca02c", ELBOW_DOWN: "#9467bd"}
    chosen = {s.branch for s in (ik_solutions or [])}
    given = list(ik_solutions or [])
    drawn = set()
    for s in given:
        color = styles.get(s.branch, "#17becf")
        draw_arm(ax, model, data, s.q, color, hat=problem.hat, zorder=4)
        q_deg = ", ".join(f"{math.degrees(a):.0f}" for a in s.q)
        handles.append(Line2D([], [], color=color, lw=4, marker="o", mfc="white",
                              label=f"{s.branch} IK solution, q = ({q_deg})°"))
        drawn.add(s.branch)
    if given and problem.hat is not None:
        handles.append(Patch(facecolor=HAT_COLOR, alpha=0.55, edgecolor=HAT_COLOR, label="hat at the goal"))
    for branch, q, bad in goal_branches(problem, model):
        if branch in drawn or branch in chosen:
            continue
        color = styles.get(branch, "#17becf")
        pts_arm, _ = forward_points(model, data, q)
        ax.plot(pts_arm[:, 0], pts_arm[:, 1], ls=(0, (3, 2)), color=color, lw=2.2, zorder=3.5)
        ax.scatter(pts_arm[:-1, 0], pts_arm[:-1, 1], s=18, color="white", edgecolors=color, zorder=3.6)
        lo, hi = np.degrees(model.lowerPositionLimit), np.degrees(model.upperPositionLimit)
        note = "; ".join(f"q{i + 1} = {math.degrees(q[i]):.0f}° outside [{lo[i]:g}, {hi[i]:g}]°" for i in bad)
        note = f"excluded: {note}" if bad else "within limits, not selected"
        handles.append(Line2D([], [], color=color, lw=2.2, ls=(0, (3, 2)), label=f"{branch} IK solution ({note})"))

    goal = np.asarray(problem.goal.position_m, float)
    ax.scatter([goal[0]], [goal[1]], marker="*", s=260, color="gold", edgecolors="black", linewidths=0.8, zorder=8)
    handles.append(Line2D([], [], marker="*", ms=14, color="gold", mec="black", ls="none",
                          label=goal_label(problem)))

    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_title(f"{title(problem)}: valid workspace of the gripper")
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1, fontsize=8.5, framealpha=0.9)
    fig.tight_layout()
    return save_png(fig, path)
