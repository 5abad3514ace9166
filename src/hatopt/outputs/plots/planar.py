"""Figures of a planar arm in its plane: the arm and hat drawn at a pose, the scene's
obstacles (or the schematic head), the goal marker, stroboscopic snapshots and the GIF.

The drawing helpers live here because the snapshots, the animation and the workspace
figure all draw the same arm, hat, scene and goal, and must draw them identically.
The hat is drawn as in the problem file (``problem.hat.HatSection``): the brim from the gripper
along the gripper's +x axis, the crown centred on it on the gripper's -y side, hollow (walls
and top) or, for the older flat keys, a solid rectangle.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
from matplotlib import animation
from matplotlib.lines import Line2D
from matplotlib.patches import Circle, Patch, Polygon
from PIL import Image

from hatopt.model.robots import GRIPPER_FRAME
from hatopt.outputs.files import atomic_path
from hatopt.outputs.plots.style import planner_colors, plt, save_png, title

GIF_DPI = 72
GIF_FPS = 25
GIF_HOLD_S = 0.6  # the final pose is held this long before the GIF loops
GIF_MAX_FRAMES = 250  # 10 s at GIF_FPS; a longer motion is shown sped up (the label says how much)
N_SNAPSHOTS = 8
HAT_COLOR = "#8c564b"
OBSTACLE_FACE, OBSTACLE_EDGE = "#f3d9b1", "#a07850"


# ------------------------------------------------------------------------- geometry


def forward_points(model, data, q):
    """World xy of the joints (shoulder first), the gripper, and the gripper's 2x2 rotation."""
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    joints = [data.oMi[j].translation[:2].copy() for j in range(1, model.njoints)]
    grip = data.oMf[model.getFrameId(GRIPPER_FRAME)]
    points = np.array(joints + [grip.translation[:2].copy()])
    return points, grip.rotation[:2, :2].copy()


def hat_outline(hat, origin, rotation):
    """(brim polyline k x 2, crown polygon m x 2) in world xy for a gripper at ``origin``/``rotation``.

    A solid crown (the older flat keys) is its outline rectangle over a brim segment; a hollow one
    is the section of its walls and top (an upside-down U, open at the brim) over the brim either
    side of the opening (the polyline has a NaN row at the gap).
    """
    s = hat.section()
    c, o, h, R2 = s.axis_x, s.outer_half_width, s.crown_height, 2 * s.brim_radius
    if s.hollow:
        r, w, b = s.crown_radius, s.wall, s.brim_thickness / 2
        brim = np.array([[0.0, 0.0], [c - o, 0.0], [np.nan, np.nan], [c + o, 0.0], [R2, 0.0]])
        crown = np.array([[c - o, b], [c - o, -h], [c + o, -h], [c + o, b], [c + r, b], [c + r, -h + w],
                          [c - r, -h + w], [c - r, b]])
    else:
        brim = np.array([[0.0, 0.0], [R2, 0.0]])
        crown = np.array([[c - o, 0.0], [c + o, 0.0], [c + o, -h], [c - o, -h]])
    to_world = lambda local: origin + local @ rotation.T  # noqa: E731
    return to_world(brim), to_world(crown)


def _goal_frame(problem):
    phi = math.radians(problem.goal.orientation_deg)
    rot = np.array([[math.cos(phi), -math.sin(phi)], [math.sin(phi), math.cos(phi)]])
    return np.asarray(problem.goal.position_m, float), rot


def head_circle(problem):
    """(centre, radius) of a schematic head under the brim of the hat placed at the goal, as the
    shipped scenes model it (the brim rests just above the head; the crown is on the far side)."""
    hat = problem.hat
    if hat is None:
        return None
    origin, rot = _goal_frame(problem)
    section = hat.section()
    radius = section.outer_half_width
    local = np.array([section.axis_x, radius + 0.025])  # gripper +y: below the brim at the goal
    return origin + rot @ local, radius


# -------------------------------------------------------------------------- drawing


def draw_arm(ax, model, data, q, color, alpha=1.0, hat=None, lw=4.0, zorder=3, label=None, joint_size=28):
    points, rot = forward_points(model, data, q)
    ax.plot(points[:, 0], points[:, 1], "-", color=color, lw=lw, alpha=alpha, solid_capstyle="round",
            zorder=zorder, label=label)
    ax.scatter(points[:-1, 0], points[:-1, 1], s=joint_size, color="white", edgecolors=color, linewidths=1.5,
               alpha=alpha, zorder=zorder + 0.1)
    ax.scatter(points[-1:, 0], points[-1:, 1], s=joint_size * 0.6, color=color, alpha=alpha, zorder=zorder + 0.1)
    if hat is not None:
        brim, crown = hat_outline(hat, points[-1], rot)
        ax.add_patch(Polygon(crown, closed=True, facecolor=HAT_COLOR, edgecolor=HAT_COLOR, alpha=0.55 * alpha,
                             zorder=zorder - 0.2))
        ax.plot(brim[:, 0], brim[:, 1], "-", color=HAT_COLOR, lw=lw * 0.9, alpha=alpha, solid_capstyle="butt",
                zorder=zorder - 0.1)
    return points


def obstacle_outline(shape, samples: int = 48) -> np.ndarray:
    """Closed outline (k x 2) of a scene obstacle: circle, (rotated) box or capsule."""
    if shape.type == "circle":
        angle = np.linspace(0, 2 * np.pi, samples)
        return np.asarray(shape.center_m) + shape.radius_m * np.column_stack([np.cos(angle), np.sin(angle)])
    if shape.type == "box":
        w, h = shape.size_m
        a = math.radians(shape.angle_deg)
        rot = np.array([[math.cos(a), -math.sin(a)], [math.sin(a), math.cos(a)]])
        corners = np.array([[-w, -h], [w, -h], [w, h], [-w, h]]) / 2
        return np.asarray(shape.center_m) + corners @ rot.T
    a, b = np.asarray(shape.a_m, float), np.asarray(shape.b_m, float)
    heading = math.atan2(*(b - a)[::-1])
    half = np.linspace(-np.pi / 2, np.pi / 2, samples // 2)
    cap_b = b + shape.radius_m * np.column_stack([np.cos(heading + half), np.sin(heading + half)])
    cap_a = a + shape.radius_m * np.column_stack([np.cos(heading + np.pi + half), np.sin(heading + np.pi + half)])
    return np.vstack([cap_b, cap_a])


def draw_obstacles(ax, scene):
    """The scene's obstacles as filled shapes, each labelled with its name."""
    for name, shape in scene.obstacles.items():
        outline = obstacle_outline(shape)
        ax.add_patch(Polygon(outline, closed=True, facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE, lw=1.2,
                             zorder=1, alpha=0.9))
        centre = outline.mean(axis=0)
        ax.text(centre[0], centre[1], name, ha="center", va="center", fontsize=8, color="#6b4e2e", zorder=1.5)


def _draw_reference(ax, problem, gravity=None):
    """Shoulder, the scene's obstacles (or a schematic head and body), gravity arrow."""
    ax.scatter([0], [0], marker="s", s=50, color="black", zorder=6)
    head = head_circle(problem) if problem.scene is None else None
    if problem.scene is not None:
        draw_obstacles(ax, problem.scene)
    if head is not None:
        centre, r = head
        ax.add_patch(Circle(centre, r, facecolor="#f3d9b1", edgecolor="#a07850", lw=1.2, ls="--", zorder=1,
                            alpha=0.8))
        # neck and shoulder line of the body, schematic
        ax.plot([centre[0], centre[0], 0.0], [centre[1] - r, 0.0, 0.0], color="#a07850", lw=1.2, ls="--",
                zorder=1, alpha=0.8)
    if gravity is not None and np.linalg.norm(gravity[:2]) > 0:
        g = np.asarray(gravity[:2], float) / np.linalg.norm(gravity[:2])
        tail = np.array([0.93, 0.95]) - 0.5 * 0.09 * (g + np.array([0.0, 1.0]))
        ax.annotate("", xy=tail + 0.09 * g, xytext=tail, xycoords="axes fraction",
                    arrowprops=dict(arrowstyle="-|>", color="black", lw=1.5), zorder=7)
        ax.text(tail[0] - 0.02, tail[1] + 0.045 * g[1], "g", transform=ax.transAxes, ha="right", va="center",
                fontsize=11, style="italic")


def goal_label(problem) -> str:
    x, y = problem.goal.position_m
    if hasattr(problem.goal, "place_on"):
        return f"goal: the hat on the {problem.goal.place_on} (gripper at ({x:.3f}, {y:.3f}) m)"
    angle = f", {problem.goal.orientation_deg:g}°" if problem.robot.n_joints >= 3 else ""  # 2R: position only
    return f"goal: gripper at ({x:.2f}, {y:.2f}) m{angle}"


def _draw_goal(ax, problem, size: float = 220):
    p, _ = _goal_frame(problem)
    ax.scatter([p[0]], [p[1]], marker="*", s=size, color="gold", edgecolors="black", linewidths=0.8, zorder=8)


def _scene_handles(problem, small: bool = False) -> list:
    """Legend entries of the scene elements drawn by _draw_reference, _draw_goal and draw_arm."""
    ms = 9 if small else 13
    handles = [Line2D([], [], color="gray", ls=":", lw=1.2, label="gripper path")]
    if problem.hat is not None:
        handles.append(Patch(facecolor=HAT_COLOR, alpha=0.55, edgecolor=HAT_COLOR, label="hat (brim + crown)"))
    handles += [
        Line2D([], [], marker="*", ms=ms, color="gold", mec="black", ls="none", label=goal_label(problem)),
        Line2D([], [], marker="s", ms=ms * 0.5, color="black", ls="none", label="shoulder (origin)"),
    ]
    if problem.scene is not None:
        touch = (f"; the crown's inside may touch the {problem.goal.place_on}" if hasattr(problem.goal, "place_on")
                 else "")
        handles.append(Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE,
                             label=f"obstacles (clearance ≥ {problem.scene.margin_m * 1000:g} mm{touch})"))
    elif problem.hat is not None:
        handles.append(Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE, ls="--",
                             label="head and body (schematic, not an obstacle)"))
    handles.append(Line2D([], [], color="black", marker=r"$\downarrow$", ms=ms * 0.8, ls="none",
                          label="gravity g"))
    return handles


def _bounds(points: np.ndarray, margin: float = 0.06):
    lo, hi = np.nanmin(points, 0) - margin, np.nanmax(points, 0) + margin
    return lo, hi


# ------------------------------------------------------------------------- snapshots


def _scene_bounds(problem, model, trajectories, n_samples: int = 60):
    """Common xy bounds of every pose (arm and hat), the head and the goal, for all planners."""
    data = model.createData()
    points = [np.zeros((1, 2)), np.asarray(problem.goal.position_m, float)[None]]
    head = head_circle(problem)
    if problem.scene is not None:
        points += [obstacle_outline(shape) for shape in problem.scene.obstacles.values()]
    elif head is not None:
        points.append(np.array([head[0] - head[1], head[0] + head[1]]))
    for traj in trajectories.values():
        t = np.linspace(0, traj.duration, n_samples) + traj.knots[0]
        for q in traj.sample(t)["q"]:
            arm, rot = forward_points(model, data, q)
            points.append(arm)
            if problem.hat is not None:
                brim, crown = hat_outline(problem.hat, arm[-1], rot)
                points += [brim, crown]
    return _bounds(np.vstack(points))


def _gripper_path(model, data, traj, n: int = 200):
    t = np.linspace(0, traj.duration, n) + traj.knots[0]
    return np.array([forward_points(model, data, q)[0][-1] for q in traj.sample(t)["q"]])


def _panels(problem, model, trajectories):
    """What every one-panel-per-planner figure needs: names, colours, data, bounds, height/width."""
    names = list(trajectories)
    lo, hi = _scene_bounds(problem, model, trajectories)
    width, height = hi - lo
    return names, planner_colors(names), model.createData(), (lo, hi), height / width


def plot_snapshots(problem, model, path: Path, trajectories: dict, n_snapshots: int = N_SNAPSHOTS) -> Path:
    """Stroboscopic poses of the arm and hat, one panel per planner, opacity rising with time."""
    names, colors, data, (lo, hi), aspect = _panels(problem, model, trajectories)
    panel_w = 4.6
    panel_h = max(2.5, min(7.0, panel_w * aspect))
    fig, axes = plt.subplots(1, len(names), figsize=(panel_w * len(names) + 0.4, panel_h + 1.6), squeeze=False,
                             sharey=True)
    axes = axes[0]
    gravity = problem.robot.gravity_m_s2
    for k, (ax, name) in enumerate(zip(axes, names)):
        traj = trajectories[name]
        times = np.linspace(0, traj.duration, n_snapshots) + traj.knots[0]
        qs = traj.sample(times)["q"]
        _draw_reference(ax, problem, gravity)
        path_xy = _gripper_path(model, data, traj)
        ax.plot(path_xy[:, 0], path_xy[:, 1], ":", color=colors[name], lw=1.2, zorder=2, label="gripper path")
        for j, q in enumerate(qs):
            alpha = 0.18 + 0.82 * j / max(n_snapshots - 1, 1)
            draw_arm(ax, model, data, q, colors[name], alpha=alpha, hat=problem.hat, lw=3.5, zorder=3 + 0.01 * j)
        # start pose outlined in black for reference
        start_pts, _ = forward_points(model, data, qs[0])
        ax.plot(start_pts[:, 0], start_pts[:, 1], "-", color="black", lw=1.0, zorder=5, label="start pose (t = 0)")
        _draw_goal(ax, problem)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)")
        if k == 0:
            ax.set_ylabel("y (m)")
        ax.grid(True, lw=0.4, alpha=0.5)
        step = traj.duration / max(n_snapshots - 1, 1)
        ax.set_title(f"{name}: {n_snapshots} poses, one every {step:.2f} s", fontsize=10)
    handles = [Line2D([], [], color=colors[name], lw=3.5, marker="o", mfc="white", label=f"{name} arm")
               for name in names]
    handles.append(Line2D([], [], color="black", lw=1.0, label="start pose (t = 0)"))
    handles += _scene_handles(problem)
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=8.5, frameon=False)
    fig.suptitle(f"{title(problem)}: stroboscopic snapshots (fainter = earlier)")
    fig.tight_layout(rect=(0, 0.85 / (panel_h + 1.6), 1, 1 - 0.35 / (panel_h + 1.6)))  # room for the title
    return save_png(fig, path)


# ------------------------------------------------------------------------- animation


class _BlitPillowWriter(animation.PillowWriter):
    """A PillowWriter that grabs the canvas as it stands instead of re-rendering the figure.

    ``PillowWriter.grab_frame`` calls ``savefig`` (a full redraw, mostly tick labels; timing:
    docs/measurements.md); :func:`animate` instead restores a pre-rendered background and
    draws only the moving artists, then hands the canvas pixels to the writer. If a future matplotlib
    changes the writer's internals this falls back to the ordinary (slower) grab.
    """

    def grab_frame(self, **savefig_kwargs):
        frames = getattr(self, "_frames", None)
        if not isinstance(frames, list):
            return super().grab_frame(**savefig_kwargs)
        canvas = self.fig.canvas
        w, h = canvas.get_width_height(physical=True)
        image = Image.frombuffer("RGBA", (w, h), bytes(canvas.buffer_rgba()), "raw", "RGBA", 0, 1)
        frames.append(image.convert("RGB"))


def animate(problem, model, path: Path, trajectories: dict, fps: int = GIF_FPS, dpi: int = GIF_DPI) -> Path:
    """A GIF of every planner side by side at ``fps`` frames per second of motion (looping)."""
    path = Path(path)
    names, colors, data, (lo, hi), aspect = _panels(problem, model, trajectories)
    panel_w = 3.4
    axes_h = min(5.0, max(1.6, (panel_w - 0.55) * aspect))
    fig, axes = plt.subplots(1, len(names), figsize=(panel_w * len(names), axes_h + 1.25), squeeze=False,
                             dpi=dpi)
    axes = axes[0]
    duration = max(t.duration for t in trajectories.values())
    n_motion = min(int(round(duration * fps)) + 1, GIF_MAX_FRAMES)  # a long plan plays faster than real time
    speed = max(1.0, duration * fps / max(n_motion - 1, 1))
    n_frames = n_motion + int(round(GIF_HOLD_S * fps))
    times = np.minimum(np.arange(n_frames) * speed / fps, duration)

    states = []
    for ax, name in zip(axes, names):
        traj = trajectories[name]
        qs = traj.sample(np.minimum(times, traj.duration) + traj.knots[0])["q"]
        _draw_reference(ax, problem, problem.robot.gravity_m_s2)
        _draw_goal(ax, problem, 120)
        path_xy = _gripper_path(model, data, traj)
        ax.plot(path_xy[:, 0], path_xy[:, 1], ":", color=colors[name], lw=1.0, zorder=2)
        (arm,) = ax.plot([], [], "-o", color=colors[name], lw=3, ms=4, mfc="white", zorder=4, animated=True)
        (brim,) = ax.plot([], [], "-", color=HAT_COLOR, lw=3, zorder=3.9, animated=True)
        crown = Polygon(np.zeros((4, 2)), closed=True, facecolor=HAT_COLOR, edgecolor=HAT_COLOR, alpha=0.55,
                        zorder=3.8, animated=True)
        ax.add_patch(crown)
        ax.set_xlim(lo[0], hi[0])
        ax.set_ylim(lo[1], hi[1])
        ax.set_aspect("equal", adjustable="box")
        ax.set_xlabel("x (m)", fontsize=8)
        ax.set_ylabel("y (m)", fontsize=8)
        ax.tick_params(labelsize=7)
        ax.grid(True, lw=0.3, alpha=0.5)
        ax.set_title(name, fontsize=9, color=colors[name])
        label = ax.text(0.04, 0.04, "", transform=ax.transAxes, fontsize=8, animated=True)
        states.append((ax, qs, arm, brim, crown, label))
    handles = [Line2D([], [], color=colors[name], lw=3, marker="o", ms=4, mfc="white", label=f"{name} arm")
               for name in names]
    handles += _scene_handles(problem, small=True)
    fig.legend(handles=handles, loc="lower center", ncol=4, fontsize=6.5, frameon=False)
    fig.suptitle(f"{title(problem)}: the motion of each planner", fontsize=9)
    fig.tight_layout(rect=(0, 0.13, 1, 1))

    def update(frame):
        canvas.restore_region(background)
        for ax, qs, arm, brim, crown, label in states:
            pts, rot = forward_points(model, data, qs[frame])
            arm.set_data(pts[:, 0], pts[:, 1])
            moving = [arm, label]
            if problem.hat is not None:
                b, c = hat_outline(problem.hat, pts[-1], rot)
                brim.set_data(b[:, 0], b[:, 1])
                crown.set_xy(c)
                moving += [crown, brim]
            label.set_text(f"t = {times[frame]:.2f} s" + (f" (×{speed:.3g} speed)" if speed > 1.0 else ""))
            for artist in sorted(moving, key=lambda a: a.get_zorder()):
                ax.draw_artist(artist)

    canvas = fig.canvas
    canvas.draw()  # everything static; the animated artists are skipped
    background = canvas.copy_from_bbox(fig.bbox)

    # PillowWriter picks the image format from the file name: the temporary file ends in .gif
    try:
        with atomic_path(path, suffix=".gif") as tmp:
            writer = _BlitPillowWriter(fps=fps)
            with writer.saving(fig, str(tmp), dpi):
                for frame in range(n_frames):
                    update(frame)
                    writer.grab_frame()
    finally:
        plt.close(fig)
    return path
