"""Figures of a solved problem: the workspace, joint motion, torques, snapshots and an animation.

Every figure is drawn with matplotlib's non-interactive "Agg" backend (no screen needed),
written atomically (:func:`hatopt.files.atomic_path`) and closed after saving so that a long
batch of problems does not accumulate open figures.

Conventions shared by all figures: lengths in metres, angles in degrees on the joint plot,
velocities in rad/s, torques in N·m, time in seconds. Each planner keeps one colour in
every figure (baseline grey, collocation blue); the hat is drawn as in the problem file:
the brim a segment of ``brim_width_m`` from the gripper along the gripper's +x axis, the
crown a ``crown_width_m`` × ``crown_height_m`` rectangle centred on the brim on the
gripper's -y side.
"""

from __future__ import annotations

import math
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
import pinocchio as pin  # noqa: E402
from matplotlib import animation  # noqa: E402
from matplotlib.lines import Line2D  # noqa: E402
from matplotlib.patches import Circle, Patch, Polygon  # noqa: E402
from PIL import Image  # noqa: E402

from hatopt.outputs.files import atomic_path  # noqa: E402
from hatopt.planners.ik import ELBOW_DOWN, ELBOW_UP, JointLimitError, UnreachableGoalError, planar_ik  # noqa: E402
from hatopt.model.robots import GRIPPER_FRAME, link_lengths  # noqa: E402

DPI = 120
GIF_DPI = 72
GIF_FPS = 25
GIF_HOLD_S = 0.6  # the final pose is held this long before the GIF loops
N_SNAPSHOTS = 8
WORKSPACE_SAMPLES = 200_000
WORKSPACE_GRID = 241  # cells per side of the brim-horizontal grid
LIMIT_COLOR = "#d62728"
HAT_COLOR = "#8c564b"
REGION_COLOR = "#ff9f1c"
JOINT_COLORS = ["#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d"]
PLANNER_COLORS = {"baseline": "#6b6b6b", "collocation": "#1f77b4"}
SPARE_PLANNER_COLORS = ["#2ca02c", "#9467bd", "#17becf", "#bcbd22"]
PLANNER_STYLES = {"baseline": "-.", "collocation": "-"}
SPARE_PLANNER_STYLES = [":", (0, (5, 1, 1, 1)), (0, (1, 1))]


# ----------------------------------------------------------------------------- helpers


def planner_colors(names) -> dict[str, str]:
    """A fixed colour per planner name (baseline grey, collocation blue, others from a palette)."""
    spare = iter(SPARE_PLANNER_COLORS * 4)
    return {name: PLANNER_COLORS.get(name) or next(spare) for name in names}


def _planner_styles(names) -> dict[str, object]:
    """A fixed line style per planner name (baseline dash-dot, collocation solid)."""
    spare = iter(SPARE_PLANNER_STYLES * 4)
    return {name: PLANNER_STYLES.get(name) or next(spare) for name in names}


def _joint_color(i: int) -> str:
    return JOINT_COLORS[i % len(JOINT_COLORS)]


def _save(fig, path: Path, dpi: int = DPI) -> Path:
    """Save as PNG atomically; bbox "tight" keeps legends placed outside the axes in the image."""
    path = Path(path)
    try:
        with atomic_path(path) as tmp:
            fig.savefig(tmp, format="png", dpi=dpi, bbox_inches="tight", pad_inches=0.12)
    finally:
        plt.close(fig)
    return path


def _title(problem) -> str:
    return problem.name or "problem"


def _samples(trajectory, target: int = 600):
    """Dense samples (times, dict) of a trajectory: at least ``target`` points, knots included."""
    intervals = max(len(trajectory.knots) - 1, 1)
    per = max(4, math.ceil(target / intervals))
    t = trajectory.dense_times(per)
    return t, trajectory.sample(t)


def forward_points(model, data, q):
    """World xy of the joints (shoulder first), the gripper, and the gripper's 2x2 rotation."""
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    joints = [data.oMi[j].translation[:2].copy() for j in range(1, model.njoints)]
    grip = data.oMf[model.getFrameId(GRIPPER_FRAME)]
    points = np.array(joints + [grip.translation[:2].copy()])
    return points, grip.rotation[:2, :2].copy()


def hat_outline(hat, origin, rotation):
    """(brim segment 2x2, crown polygon 4x2) in world xy for a gripper at ``origin``/``rotation``."""
    bw, cw, ch = hat.brim_width_m, hat.crown_width_m, hat.crown_height_m
    brim = np.array([[0.0, 0.0], [bw, 0.0]])
    c = bw / 2
    crown = np.array([[c - cw / 2, 0.0], [c + cw / 2, 0.0], [c + cw / 2, -ch], [c - cw / 2, -ch]])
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
    radius = 0.5 * hat.crown_width_m
    local = np.array([0.5 * hat.brim_width_m, radius + 0.025])  # gripper +y: below the brim at the goal
    return origin + rot @ local, radius


def _draw_arm(ax, model, data, q, color, alpha=1.0, hat=None, lw=4.0, zorder=3, label=None, joint_size=28):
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


OBSTACLE_FACE, OBSTACLE_EDGE = "#f3d9b1", "#a07850"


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


def _draw_obstacles(ax, scene):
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
        _draw_obstacles(ax, problem.scene)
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


def _goal_label(problem) -> str:
    x, y = problem.goal.position_m
    angle = f", {problem.goal.orientation_deg:g}°" if problem.robot.n_joints >= 3 else ""  # 2R: position only
    return f"goal: gripper at ({x:.2f}, {y:.2f}) m{angle}"


def _draw_goal(ax, problem, size: float = 220):
    p, _ = _goal_frame(problem)
    ax.scatter([p[0]], [p[1]], marker="*", s=size, color="gold", edgecolors="black", linewidths=0.8, zorder=8)


def _scene_handles(problem, small: bool = False) -> list:
    """Legend entries of the scene elements drawn by _draw_reference, _draw_goal and _draw_arm."""
    ms = 9 if small else 13
    handles = [Line2D([], [], color="gray", ls=":", lw=1.2, label="gripper path")]
    if problem.hat is not None:
        handles.append(Patch(facecolor=HAT_COLOR, alpha=0.55, edgecolor=HAT_COLOR, label="hat (brim + crown)"))
    handles += [
        Line2D([], [], marker="*", ms=ms, color="gold", mec="black", ls="none", label=_goal_label(problem)),
        Line2D([], [], marker="s", ms=ms * 0.5, color="black", ls="none", label="shoulder (origin)"),
    ]
    if problem.scene is not None:
        handles.append(Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE,
                             label=f"obstacles (clearance ≥ {problem.scene.margin_m * 1000:g} mm)"))
    elif problem.hat is not None:
        handles.append(Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE, ls="--",
                             label="head and body (schematic, not an obstacle)"))
    handles.append(Line2D([], [], color="black", marker=r"$\downarrow$", ms=ms * 0.8, ls="none",
                          label="gravity g"))
    return handles


def _bounds(points: np.ndarray, margin: float = 0.06):
    lo, hi = points.min(0) - margin, points.max(0) + margin
    return lo, hi


# --------------------------------------------------------------------------- workspace


def reachable_points(model, n: int = WORKSPACE_SAMPLES, seed: int = 0) -> np.ndarray:
    """Gripper xy for ``n`` joint vectors drawn uniformly within the model's position limits.

    Closed-form planar forward kinematics (joint 1 at the origin, link i along joint i's x
    axis, as :func:`hatopt.robots.planar_arm` builds it); checked against Pinocchio in the tests.
    """
    rng = np.random.default_rng(seed)
    lo = np.asarray(model.lowerPositionLimit, float)
    hi = np.asarray(model.upperPositionLimit, float)
    return gripper_positions(model, rng.uniform(lo, hi, size=(n, lo.size)))


def gripper_positions(model, q: np.ndarray) -> np.ndarray:
    """Vectorised planar forward kinematics: gripper xy (m, k x 2) for joint vectors q (k x n)."""
    theta = np.cumsum(np.atleast_2d(q), axis=1)
    lengths = link_lengths(model)
    return np.stack([np.cos(theta) @ lengths, np.sin(theta) @ lengths], axis=1)


def _shift_feasible(a: np.ndarray, lo: float, hi: float, tol: float = 1e-12) -> np.ndarray:
    """True where some a + 2 pi k lies in [lo - tol, hi + tol] (ik._into_limits succeeds)."""
    two_pi = 2 * math.pi
    return np.floor((hi + tol - a) / two_pi) >= np.ceil((lo - tol - a) / two_pi)


def orientation_mask(model, xs, ys, angle: float | None, exact: bool = False):
    """Boolean grid (len(ys), len(xs)): can the gripper be at (x, y) with its x axis at ``angle``?

    True where :func:`hatopt.ik.planar_ik` has a solution within the joint limits. With
    ``exact=True`` it calls ``planar_ik`` at every point (slow: ~0.3 ms a point); otherwise
    the same closed form is evaluated vectorised (wrist point in the annulus, some branch's
    joint angles shiftable by 2 pi into the limits); the tests check the two agree. For a
    2R arm pass ``angle=None`` (position only). Returns ``None`` for arms planar_ik does not
    solve (other than 2 or 3 joints).
    """
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    n = model.njoints - 1
    if n not in (2, 3):
        return None
    if (n == 3) != (angle is not None):
        raise ValueError("pass an angle for a 3R arm and angle=None for a 2R arm")
    if exact:
        mask = np.zeros((ys.size, xs.size), bool)
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                try:
                    mask[i, j] = bool(planar_ik(model, (x, y), angle))
                except (UnreachableGoalError, JointLimitError):
                    pass
        return mask
    lengths = link_lengths(model)
    l1, l2 = lengths[0], lengths[1]
    X, Y = np.meshgrid(xs, ys)
    if n == 3:
        wx, wy = X - lengths[2] * math.cos(angle), Y - lengths[2] * math.sin(angle)
    else:
        wx, wy = X, Y
    c2 = (wx**2 + wy**2 - l1**2 - l2**2) / (2 * l1 * l2)
    reachable = np.abs(c2) <= 1 + 1e-12
    base = np.arccos(np.clip(c2, -1.0, 1.0))
    lo = np.asarray(model.lowerPositionLimit, float)
    hi = np.asarray(model.upperPositionLimit, float)
    ok = np.zeros_like(reachable)
    for q2 in (-base, base):
        q1 = np.arctan2(wy, wx) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        q1 = q1 - 2 * math.pi * np.round(q1 / (2 * math.pi))
        joints = [q1, q2] + ([] if n == 2 else [angle - q1 - q2])
        good = np.ones_like(reachable)
        for k, a in enumerate(joints):
            if k == 2:
                a = a - 2 * math.pi * np.round(a / (2 * math.pi))
            good &= _shift_feasible(a, lo[k], hi[k])
        ok |= good
    return reachable & ok


def _fill_sampling_holes(counts: np.ndarray) -> np.ndarray:
    """Give empty histogram cells with at least 5 of 8 non-empty neighbours a count of 0.5.

    Where few joint configurations reach a cell, random sampling leaves isolated empty cells
    inside the reachable set; they are sampling noise, not holes in the workspace.
    """
    filled = counts > 0
    padded = np.pad(filled, 1)
    neighbours = sum(np.roll(np.roll(padded, di, 0), dj, 1)[1:-1, 1:-1]
                     for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0))
    out = counts.astype(float).copy()
    out[(~filled) & (neighbours >= 5)] = 0.5
    return out


def _all_branches(problem, model):
    """Every IK branch of the goal ignoring joint limits: list of (branch, q, within_limits)."""
    angle = math.radians(problem.goal.orientation_deg) if problem.robot.controls_orientation() else None
    wide = model.copy()
    wide.lowerPositionLimit = np.full(model.nq, -4 * math.pi)
    wide.upperPositionLimit = np.full(model.nq, 4 * math.pi)
    try:
        raw = planar_ik(wide, problem.goal.position_m, angle, frame=problem.goal.frame)
    except (ValueError, UnreachableGoalError):
        return []
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    out = []
    for s in raw:
        q = np.array([(a + math.pi) % (2 * math.pi) - math.pi for a in s.q])
        bad = [i for i in range(q.size) if not _shift_feasible(np.array(q[i]), lo[i], hi[i])]
        out.append((s.branch, q, bad))
    return out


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
    counts = _fill_sampling_holes(counts.T)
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
        _draw_obstacles(ax, problem.scene)
        handles.append(Patch(facecolor=OBSTACLE_FACE, edgecolor=OBSTACLE_EDGE,
                             label=f"obstacles (clearance ≥ {problem.scene.margin_m * 1000:g} mm)"))

    styles = {ELBOW_UP: "#2ca02c", ELBOW_DOWN: "#9467bd"}
    chosen = {s.branch for s in (ik_solutions or [])}
    given = list(ik_solutions or [])
    drawn = set()
    for s in given:
        color = styles.get(s.branch, "#17becf")
        _draw_arm(ax, model, data, s.q, color, hat=problem.hat, zorder=4)
        q_deg = ", ".join(f"{math.degrees(a):.0f}" for a in s.q)
        handles.append(Line2D([], [], color=color, lw=4, marker="o", mfc="white",
                              label=f"{s.branch} IK solution, q = ({q_deg})°"))
        drawn.add(s.branch)
    if given and problem.hat is not None:
        handles.append(Patch(facecolor=HAT_COLOR, alpha=0.55, edgecolor=HAT_COLOR, label="hat at the goal"))
    for branch, q, bad in _all_branches(problem, model):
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
                          label=_goal_label(problem)))

    ax.set_xlim(-extent, extent)
    ax.set_ylim(-extent, extent)
    ax.set_aspect("equal")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, lw=0.4, alpha=0.5)
    ax.set_title(f"{_title(problem)}: valid workspace of the gripper")
    ax.legend(handles=handles, loc="upper center", bbox_to_anchor=(0.5, -0.1), ncol=1, fontsize=8.5, framealpha=0.9)
    fig.tight_layout()
    return _save(fig, path)


# ---------------------------------------------------------------------------- joints


def _limit_lines(ax, values, label_fmt):
    """Dashed horizontal limit lines; a value shared by several joints is drawn once, in grey."""
    groups: dict[float, list[int]] = {}
    for i, v in enumerate(values):
        groups.setdefault(round(float(v), 9), []).append(i)
    for v, joints in groups.items():
        color = _joint_color(joints[0]) if len(joints) == 1 else "#444444"
        ax.axhline(v, color=color, ls="--", lw=1.1, alpha=0.9, zorder=1)
        names = ", ".join(f"q{j + 1}" for j in joints) if len(joints) < len(values) else "all joints"
        ax.annotate(label_fmt.format(names=names, v=v), xy=(1.0, v), xycoords=("axes fraction", "data"),
                    xytext=(3, 0), textcoords="offset points", fontsize=7, color=color, va="center", ha="left")


def plot_joints(problem, model, path: Path, trajectories: dict) -> Path:
    """Joint angles (deg) and velocities (rad/s) against time; limits dashed."""
    names = list(trajectories)
    styles = _planner_styles(names)
    n = problem.robot.n_joints
    fig, (ax_q, ax_v) = plt.subplots(2, 1, figsize=(9.5, 7.0), sharex=True)
    t_end = 0.0
    for name in names:
        t, s = _samples(trajectories[name])
        t_end = max(t_end, float(t[-1]))
        for i in range(n):
            ax_q.plot(t, np.degrees(s["q"][:, i]), ls=styles[name], color=_joint_color(i), lw=1.8)
            ax_v.plot(t, s["v"][:, i], ls=styles[name], color=_joint_color(i), lw=1.8)
    _limit_lines(ax_q, np.degrees(model.lowerPositionLimit), "{names} min {v:g}°")
    _limit_lines(ax_q, np.degrees(model.upperPositionLimit), "{names} max {v:g}°")
    _limit_lines(ax_v, np.asarray(model.velocityLimit, float), "{names} +{v:g} rad/s")
    _limit_lines(ax_v, -np.asarray(model.velocityLimit, float), "{names} {v:g} rad/s")
    ax_v.axhline(0, color="black", lw=0.5, alpha=0.5)

    handles = [Line2D([], [], color=_joint_color(i), lw=2.5, label=f"joint {i + 1}") for i in range(n)]
    handles += [Line2D([], [], color="black", ls=styles[name], lw=1.8, label=name) for name in names]
    handles += [Line2D([], [], color="#444444", ls="--", lw=1.1, label="limit")]
    fig.legend(handles=handles, loc="lower center", ncol=len(handles), fontsize=9, frameon=False)
    ax_q.set_ylabel("joint angle q (deg)")
    ax_v.set_ylabel(r"joint velocity $\dot q$ (rad/s)")
    ax_v.set_xlabel("time t (s)")
    ax_q.set_title("joint angles")
    ax_v.set_title("joint velocities")
    for ax in (ax_q, ax_v):
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlim(0, t_end)
    fig.suptitle(f"{_title(problem)}: joint angles and velocities ({' vs '.join(names)})")
    fig.tight_layout(rect=(0, 0.05, 1, 1))
    return _save(fig, path)


# --------------------------------------------------------------------------- torques


def plot_torques(problem, model, path: Path, trajectories: dict) -> Path:
    """Torque per joint against time for each planner; ± limits red dashed, excess shaded."""
    names = list(trajectories)
    colors = planner_colors(names)
    styles = _planner_styles(names)
    n = problem.robot.n_joints
    limits = np.asarray(model.effortLimit, float)
    rel_tol = problem.verify.limit_rel_tol
    fig, axes = plt.subplots(n, 1, figsize=(9.5, 2.3 * n + 1.2), sharex=True, squeeze=False)
    axes = axes[:, 0]
    exceeded: set[str] = set()
    samples = {name: _samples(trajectories[name]) for name in names}
    t_end = max(float(t[-1]) for t, _ in samples.values())
    for i, ax in enumerate(axes):
        lim = float(limits[i])
        peaks = []
        for name in names:
            t, s = samples[name]
            tau = s["tau"][:, i]
            ax.plot(t, tau, color=colors[name], ls=styles[name], lw=1.8)
            over = np.abs(tau) > lim * (1 + rel_tol)
            if over.any():
                exceeded.add(name)
                ax.fill_between(t, lim, tau, where=tau > lim, color=colors[name], alpha=0.35, interpolate=True,
                                zorder=2)
                ax.fill_between(t, -lim, tau, where=tau < -lim, color=colors[name], alpha=0.35, interpolate=True,
                                zorder=2)
                ax.plot(t, np.where(over, tau, np.nan), color=LIMIT_COLOR, lw=2.4, zorder=4, solid_capstyle="butt")
            peak = float(np.max(np.abs(tau)))
            peaks.append(f"{name} {peak:.2f} N·m ({100 * peak / lim:.0f} %)")
        for sign in (1, -1):
            ax.axhline(sign * lim, color=LIMIT_COLOR, ls="--", lw=1.2, zorder=1)
        ax.axhline(0, color="black", lw=0.5, alpha=0.5)
        ax.set_ylabel(f"τ{i + 1} (N·m)")
        ax.set_title(f"joint {i + 1}: limit ±{lim:g} N·m; peak |τ|: " + ", ".join(peaks), fontsize=9, loc="left")
        ax.grid(True, lw=0.4, alpha=0.5)
        ax.set_xlim(0, t_end)
        top = max(lim * 1.15, max(np.max(np.abs(s["tau"][:, i])) for _, s in samples.values()) * 1.08)
        ax.set_ylim(-top, top)
    axes[-1].set_xlabel("time t (s)")
    handles = [Line2D([], [], color=colors[name], ls=styles[name], lw=1.8, label=name) for name in names]
    handles.append(Line2D([], [], color=LIMIT_COLOR, ls="--", lw=1.2, label="± torque limit"))
    for name in names:
        if name in exceeded:
            handles.append(Patch(facecolor=matplotlib.colors.to_rgba(colors[name], 0.35), edgecolor=LIMIT_COLOR,
                                 lw=1.5, label=f"{name} exceeds the limit"))
    if not exceeded:
        handles.append(Patch(facecolor="none", edgecolor="none", label="no planner exceeds a limit"))
    axes[0].legend(handles=handles, loc="upper left", bbox_to_anchor=(1.01, 1.0), fontsize=9, borderaxespad=0)
    fig.suptitle(f"{_title(problem)}: joint torques")
    fig.tight_layout(rect=(0, 0, 1, 1 - 0.35 / fig.get_figheight()))  # keep the title clear of joint 1's
    return _save(fig, path)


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
            _draw_arm(ax, model, data, q, colors[name], alpha=alpha, hat=problem.hat, lw=3.5, zorder=3 + 0.01 * j)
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
    fig.suptitle(f"{_title(problem)}: stroboscopic snapshots (fainter = earlier)")
    fig.tight_layout(rect=(0, 0.85 / (panel_h + 1.6), 1, 1 - 0.35 / (panel_h + 1.6)))  # room for the title
    return _save(fig, path)


# ------------------------------------------------------------------------- animation


class _BlitPillowWriter(animation.PillowWriter):
    """A PillowWriter that grabs the canvas as it stands instead of re-rendering the figure.

    ``PillowWriter.grab_frame`` calls ``savefig`` (a full redraw, ~0.1 s a frame here, mostly
    tick labels); :func:`animate` instead restores a pre-rendered background and draws only
    the moving artists, then hands the canvas pixels to the writer. If a future matplotlib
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
    n_motion = int(round(duration * fps)) + 1
    n_frames = n_motion + int(round(GIF_HOLD_S * fps))
    times = np.minimum(np.arange(n_frames) / fps, duration)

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
        crown = Polygon(np.zeros((4, 2)), closed=True, facecolor=HAT_COLOR, alpha=0.55, zorder=3.8, animated=True)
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
    fig.suptitle(f"{_title(problem)}: the motion of each planner", fontsize=9)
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
            label.set_text(f"t = {times[frame]:.2f} s")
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


# ---------------------------------------------------------------------------- entry


def plot_path_3d(problem, model, path: Path, trajectories: dict) -> Path:
    """The gripper's path in 3-D for each planner, with the start, the goal and the arm's base."""
    from mpl_toolkits.mplot3d import Axes3D  # noqa: F401 - registers the 3-D projection

    data = model.createData()
    frame = model.getFrameId(problem.goal.frame)
    fig = plt.figure(figsize=(7.5, 6.5))
    ax = fig.add_subplot(projection="3d")
    colors, styles = planner_colors(trajectories), _planner_styles(trajectories)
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
    ax.set_title(f"{_title(problem)}: {problem.goal.frame} path, {model.nv}-joint arm of {problem.robot.name}")
    ax.legend(loc="upper left", fontsize=8)
    return _save(fig, path)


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
