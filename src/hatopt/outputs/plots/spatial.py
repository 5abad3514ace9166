"""The figure of an arm in 3-D: the path of the goal frame for each planner, with the
start, the goal and the first joint, in the robot's world frame (z up).

Spatial problems have no plane to draw the arm in, so this one figure replaces the
planar workspace, snapshots and animation for them.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin

from hatopt.outputs.plots.style import planner_colors, planner_styles, plt, save_png, title


def plot_path_3d(problem, model, path: Path, trajectories: dict) -> Path:
    """The gripper's path in 3-D for each planner, with the start, the goal and the arm's base."""
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401 - registers the 3-D projection

    data = model.createData()
    frame = model.getFrameId(problem.goal.frame)
    fig = plt.figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    colors, styles = planner_colors(trajectories), planner_styles(trajectories)
    for name, traj in trajectories.items():
        points = []
        for q in traj.sample(np.linspace(0.0, traj.duration, 200) + traj.knots[0])["q"]:
            pin.framesForwardKinematics(model, data, q)
            points.append(data.oMf[frame].translation.copy())
        points = np.array(points)
        ax.plot(*points.T, color=colors[name], linestyle=styles[name], lw=2, label=f"{name}: {problem.goal.frame} path")
    pin.framesForwardKinematics(model, data, problem.q_start)
    ax.scatter(*data.oMf[frame].translation, color="black", s=40, label="start")
    ax.scatter(*np.asarray(problem.goal.position_m, float), color="tab:red", marker="*", s=160, label="goal")
    base = data.oMi[1].translation
    ax.scatter(*base, color="tab:gray", marker="s", s=40, label=f"first joint ({model.names[1]})")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.set_zlabel("z (m, up)")
    ax.set_title(f"{title(problem)}: {problem.goal.frame} path, {model.nv}-joint arm of {problem.robot.name}")
    ax.legend(loc="upper left", fontsize=8)
    return save_png(fig, path)
