"""Pictures of the robot's meshes along plans, drawn with matplotlib: a PNG of a few poses and a GIF.

:func:`render_snapshots` draws one panel per plan (or, with ``layout="strip"``, one row per plan
and one column per time); in each overlay panel the robot's fixed parts are drawn once and its
moving parts (the arm and the hat) at every chosen time, faint early and solid at the end, with
the path of the hat's middle as a line. :func:`render_gif` animates the plans side by side.

Every triangle of a panel is in one ``Poly3DCollection``, which matplotlib sorts back to front
(painter's algorithm), so the arm hides the head and the head the arm as they should; shading is
Lambertian from a light above and to the side of the camera, two-sided. Meshes are decimated to a
triangle budget (:meth:`RobotScene.meshes`) because matplotlib projects and sorts every triangle
on the CPU; fixed parts far from the arm's sweep (Talos's legs) are left out, so the moving parts
and what they pass near fill the picture.

:class:`Picture` keeps each panel's projection so that tests can find where a 3-D point lands in
the image (:meth:`Picture.to_pixels`).
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np
from mpl_toolkits.mplot3d import proj3d
from mpl_toolkits.mplot3d.art3d import Line3DCollection, Poly3DCollection

from hatopt.render.scene import RobotScene, sample_plans

BACKGROUND = "#ffffff"
PLAN_COLORS = {"baseline": "#6b6b6b", "optimum": "#1f77b4", "collocation": "#1f77b4"}
SPARE_COLORS = ["#2ca02c", "#9467bd", "#d62728", "#17becf"]
PLAN_TITLES = {"baseline": "baseline: quintic in joint space", "optimum": "optimum: collocation",
               "collocation": "optimum: collocation"}
DEFAULT_FRACTIONS = (0.0, 1 / 3, 2 / 3, 1.0)
SNAPSHOT_TRIANGLES = 40000  # the whole robot, before the parts far from the arm are left out
STRIP_TRIANGLES = 20000
GIF_TRIANGLES = 14000


@dataclass(frozen=True)
class Camera:
    """Where the picture is seen from: matplotlib's azimuth and elevation (degrees) about the
    ``vertical_axis``, and a perspective focal length (``None``: orthographic)."""

    azim: float = 38.0
    elev: float = 14.0
    vertical_axis: str = "z"
    focal_length: float | None = 2.0

    def eye(self) -> np.ndarray:
        """Unit vector from the scene towards the camera, in world coordinates."""
        a, e = math.radians(self.azim), math.radians(self.elev)
        internal = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
        # matplotlib rolls (x, y, z) so that the vertical axis comes last; undo that roll
        shift = {"x": 0, "y": 1, "z": 2}[self.vertical_axis] - 2
        return np.roll(internal, shift)


def default_camera(scene: RobotScene) -> Camera:
    """Front-left for a z-up humanoid (x forward, y left); the arm's plane, seen slightly from the side and above, for a y-up planar arm."""
    if scene.up == "y":
        return Camera(azim=-28.0, elev=18.0, vertical_axis="y")
    return Camera(vertical_axis=scene.up)


@dataclass
class _Panel:
    M: np.ndarray
    trans: object  # frozen transData


@dataclass
class Picture:
    """A rendered image: its path, size in pixels, the time it took, and each panel's projection."""

    path: Path
    width: int
    height: int
    seconds: float
    triangles: int
    panels: list = field(default_factory=list)
    labels: list = field(default_factory=list)  # per panel: the plan's name (and, in strips, the time)
    label_boxes: list = field(default_factory=list)  # the time labels' boxes: (left, top, right, bottom) pixels

    def to_pixels(self, panel: int, points) -> np.ndarray:
        """(N, 2) image pixels (column, row from the top) where the world ``points`` (N, 3) are drawn in ``panel``."""
        p = np.atleast_2d(np.asarray(points, float))
        x, y, _ = proj3d.proj_transform(p[:, 0], p[:, 1], p[:, 2], self.panels[panel].M)
        d = self.panels[panel].trans.transform(np.column_stack([x, y]))
        return np.column_stack([d[:, 0], self.height - d[:, 1]])


def plan_color(name: str, k: int) -> str:
    return PLAN_COLORS.get(name, SPARE_COLORS[k % len(SPARE_COLORS)])


def _shade(triangles: np.ndarray, rgba: np.ndarray, light: np.ndarray) -> np.ndarray:
    """Per-triangle colours: ambient plus two-sided Lambert from ``light``."""
    n = np.cross(triangles[:, 1] - triangles[:, 0], triangles[:, 2] - triangles[:, 0])
    norm = np.linalg.norm(n, axis=1)
    cos = np.abs(n @ light) / np.where(norm > 0, norm, 1.0)
    k = 0.42 + 0.58 * cos
    out = rgba.copy()
    out[:, :3] = np.clip(rgba[:, :3] * k[:, None] + 0.06 * cos[:, None] ** 8, 0.0, 1.0)
    return out


def _light(camera: Camera, up: str) -> np.ndarray:
    eye = camera.eye()
    vertical = np.eye(3)["xyz".index(up)]
    side = np.cross(vertical, eye)
    light = eye + 0.8 * vertical + 0.35 * side
    return light / np.linalg.norm(light)


def _region(scene: RobotScene, meshes, configurations, margin: float) -> tuple[np.ndarray, np.ndarray]:
    """Bounds of the moving parts over ``configurations``, grown by ``margin``: what the picture shows."""
    moving = [p.moving for p in scene.parts]
    lo, hi = np.full(3, np.inf), np.full(3, -np.inf)
    for q in configurations:
        for tri in scene.world_meshes(q, meshes, only=moving):
            if tri is not None:
                lo = np.minimum(lo, tri.reshape(-1, 3).min(0))
                hi = np.maximum(hi, tri.reshape(-1, 3).max(0))
    return lo - margin, hi + margin


def _collect(scene: RobotScene, meshes, poses, region, light, static_alpha=1.0):
    """Triangles and colours of one panel: fixed parts once (clipped to ``region``), moving parts per pose."""
    tris, colors = [], []
    lo, hi = region
    moving = np.array([p.moving for p in scene.parts])
    for k, (q, alpha) in enumerate(poses):
        world = scene.world_meshes(q, meshes, only=moving if k > 0 else None)
        for part, tri in zip(scene.parts, world):
            if tri is None:
                continue
            a = alpha if part.moving else static_alpha
            if not part.moving and part.kind == "robot":  # obstacles are always shown whole
                c = tri.mean(axis=1)
                keep = np.all((c >= lo) & (c <= hi), axis=1)
                tri = tri[keep]
            if len(tri) == 0:
                continue
            rgba = np.tile(np.array([*part.rgba[:3], a * part.rgba[3]]), (len(tri), 1))
            tris.append(tri)
            colors.append(_shade(tri, rgba, light))
    if not tris:
        return np.zeros((0, 3, 3)), np.zeros((0, 4))
    return np.concatenate(tris), np.concatenate(colors)


def _setup_axes(ax, camera: Camera, lo: np.ndarray, hi: np.ndarray):
    centre, half = (lo + hi) / 2, (hi - lo) / 2
    ax.set_xlim(centre[0] - half[0], centre[0] + half[0])
    ax.set_ylim(centre[1] - half[1], centre[1] + half[1])
    ax.set_zlim(centre[2] - half[2], centre[2] + half[2])
    ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-3)), zoom=1.0)
    ax.view_init(elev=camera.elev, azim=camera.azim, vertical_axis=camera.vertical_axis)
    if camera.focal_length is None:
        ax.set_proj_type("ortho")
    else:
        ax.set_proj_type("persp", focal_length=camera.focal_length)
    ax.set_axis_off()
    ax.computed_zorder = False
    ax.set_facecolor(BACKGROUND)



def _display(ax, points: np.ndarray) -> np.ndarray:
    """Display pixels (from the figure's bottom left) of world points under the axes' projection."""
    ax.apply_aspect()  # what drawing does first: a 3-D axes is made square within its position
    x, y, _ = proj3d.proj_transform(points[:, 0], points[:, 1], points[:, 2], ax.get_proj())
    return ax.transData.transform(np.column_stack([x, y]))


def _panel_axes(fig, rect, camera: Camera, lo, hi, points: np.ndarray, fill: float = 0.96):
    """A 3-D axes whose ``points`` (the mesh's vertices) fill ``fill`` of ``rect`` (figure fraction), centred.

    matplotlib draws a 3-D axes in a square and centres the limits' box in it with a wide margin;
    here the square is as large as the panel's longer side (its background left transparent, so
    that it may overlap the neighbours), zoomed and moved until the points fill the panel.
    Returns the axes and the height/width of the points' projection.
    """
    fw, fh = fig.bbox.width, fig.bbox.height
    W, H = fw * rect[2], fh * rect[3]
    cx, cy = fw * (rect[0] + rect[2] / 2), fh * (rect[1] + rect[3] / 2)
    side = max(W, H)
    pos = [(cx - side / 2) / fw, (cy - side / 2) / fh, side / fw, side / fh]
    ax = fig.add_axes(pos, projection="3d")
    _setup_axes(ax, camera, lo, hi)
    ax.patch.set_visible(False)
    zoom, aspect = 1.0, 1.0
    for _ in range(6):
        d = _display(ax, points)
        w, h = np.ptp(d[:, 0]), np.ptp(d[:, 1])
        aspect = h / max(w, 1e-9)
        centre = (d.min(0) + d.max(0)) / 2
        pos[0] += (cx - centre[0]) / fw
        pos[1] += (cy - centre[1]) / fh
        ax.set_position(pos)
        scale = min(W * fill / max(w, 1e-9), H * fill / max(h, 1e-9))
        if abs(scale - 1.0) < 0.005:
            break
        zoom *= scale
        ax.set_box_aspect(tuple(np.maximum(hi - lo, 1e-3)), zoom=zoom)
    return ax, aspect


def _draw_triad(ax, origin, length: float):
    """World axes x, y, z (red, green, blue) of ``length`` from ``origin``."""
    for k, (name, color) in enumerate(zip("xyz", ("#d62728", "#2ca02c", "#1f77b4"))):
        end = np.array(origin, float)
        end[k] += length
        ax.plot(*np.column_stack([origin, end]), color=color, lw=2.0, zorder=5)
        ax.text(*(origin + (end - origin) * 1.3), name, color=color, fontsize=8, ha="center", va="center", zorder=6)


def _occupancy(display: np.ndarray, fig, cell: float = 6.0):
    """A coarse raster (cells of ``cell`` pixels) of where the drawing is, from projected mesh points."""
    nx, ny = int(fig.bbox.width // cell) + 1, int(fig.bbox.height // cell) + 1
    grid = np.zeros((nx, ny), bool)
    ij = np.floor(display / cell).astype(int)
    ok = (ij[:, 0] >= 0) & (ij[:, 0] < nx) & (ij[:, 1] >= 0) & (ij[:, 1] < ny)
    grid[ij[ok, 0], ij[ok, 1]] = True
    for _ in range(2):  # close the gaps between vertices
        g = grid.copy()
        g[1:] |= grid[:-1]
        g[:-1] |= grid[1:]
        g[:, 1:] |= grid[:, :-1]
        g[:, :-1] |= grid[:, 1:]
        grid = g
    return grid, cell


def _covered(box, occupancy) -> float:
    """Fraction of ``box`` (display pixels) over the drawing."""
    grid, cell = occupancy
    i0, i1 = max(int(box[0] // cell), 0), min(int(box[2] // cell) + 1, grid.shape[0])
    j0, j1 = max(int(box[1] // cell), 0), min(int(box[3] // cell) + 1, grid.shape[1])
    if i1 <= i0 or j1 <= j0:
        return 0.0
    return float(grid[i0:i1, j0:j1].mean())


def _place_labels(fig, anchors: np.ndarray, texts, color, avoid: list, occupancy, fontsize=9,
                  radius=(40, 60, 85, 115, 150)):
    """Time labels near ``anchors`` (display pixels), each where it overlaps no other label, no
    anchor, none of the ``avoid`` boxes and as little of the drawing as it can; joined to its
    anchor by a thin line."""
    renderer = fig.canvas.get_renderer()
    placed, drawn = list(avoid), []
    fw, fh = fig.bbox.width, fig.bbox.height
    for (ax_, ay_), text in zip(anchors, texts):
        label = fig.text(0, 0, text, fontsize=fontsize, color=color, ha="center", va="center", zorder=10,
                         bbox={"boxstyle": "round,pad=0.25", "fc": "white", "ec": color, "lw": 0.7, "alpha": 0.92})
        ext = label.get_window_extent(renderer)
        w, h = ext.width + 6, ext.height + 6
        best, best_cost = None, np.inf
        for r in radius:
            for angle in np.radians(np.arange(0, 360, 30) + 15):
                x, y = ax_ + r * math.cos(angle), ay_ + r * 0.75 * math.sin(angle)
                box = (x - w / 2, y - h / 2, x + w / 2, y + h / 2)
                if box[0] < 2 or box[2] > fw - 2 or box[1] < 2 or box[3] > fh - 2:
                    continue
                cost = r / 100 + sum(_overlap(box, b) for b in placed) / (w * h) * 50
                cost += sum(_inside(a, box) for a in anchors) * 20 + _covered(box, occupancy) * 6
                if cost < best_cost:
                    best, best_cost = (x, y, box), cost
        if best is None:
            best = (ax_, ay_ + 40, (ax_ - w / 2, ay_ + 40 - h / 2, ax_ + w / 2, ay_ + 40 + h / 2))
        x, y, box = best
        label.set_position((x / fw, y / fh))
        placed.append(box)
        drawn.append(box)
        fig.add_artist(matplotlib.lines.Line2D([ax_ / fw, x / fw], [ay_ / fh, y / fh], transform=fig.transFigure,
                                               color=color, lw=0.7, zorder=9))
        fig.add_artist(matplotlib.lines.Line2D([ax_ / fw], [ay_ / fh], transform=fig.transFigure, marker="o",
                                               ms=3, color=color, zorder=9))
    avoid.extend(drawn)
    return drawn


def _overlap(a, b) -> float:
    w = min(a[2], b[2]) - max(a[0], b[0])
    h = min(a[3], b[3]) - max(a[1], b[1])
    return max(w, 0.0) * max(h, 0.0)


def _inside(p, box) -> bool:
    return box[0] <= p[0] <= box[2] and box[1] <= p[1] <= box[3]


def _hat_point(scene: RobotScene, q) -> np.ndarray:
    """Where a pose's label points: the hat's middle, or the last moving part without a hat."""
    c = scene.hat_centre(q)
    if c is not None:
        return c
    T = scene.transforms(q)
    moving = [k for k, p in enumerate(scene.parts) if p.moving]
    return T[moving[-1], :3, 3] if moving else T[-1, :3, 3]


def _draw_mesh(ax, tris, colors):
    edge = colors.copy()
    edge[colors[:, 3] < 0.999, 3] = 0.0  # seams hidden on solid faces only: edges would double a ghost's alpha
    collection = Poly3DCollection(tris, facecolors=colors, edgecolors=edge, linewidths=0.25, zorder=1)
    ax.add_collection3d(collection)
    return collection


def _vertices(tris: np.ndarray, limit: int = 6000) -> np.ndarray:
    v = tris.reshape(-1, 3)
    return v[:: max(1, len(v) // limit)]


def _bounds(arrays) -> tuple[np.ndarray, np.ndarray]:
    pts = np.concatenate([a.reshape(-1, 3) for a in arrays if len(a)])
    return pts.min(0), pts.max(0)


def _data_aspect(camera: Camera, points: np.ndarray, lo, hi) -> float:
    """Height/width of ``points`` as the camera sees them (measured on a throwaway figure)."""
    fig = plt.figure(figsize=(4, 4), dpi=50)
    _, aspect = _panel_axes(fig, (0, 0, 1, 1), camera, lo, hi, points)
    plt.close(fig)
    return float(np.clip(aspect, 0.4, 2.5))


def render_snapshots(scene: RobotScene, plans: Mapping[str, object], path, fractions: Sequence[float] = DEFAULT_FRACTIONS,
                     layout: str = "strip", camera: Camera | None = None, max_triangles: int | None = None,
                     margin: float = 0.12, panel_width: float | None = None, dpi: int = 110,
                     title: str | None = None, titles: Mapping[str, str] | None = None) -> Picture:
    """A PNG of the robot at ``fractions`` of each plan's duration (start, 1/3, 2/3, end by default).

    ``plans``: {name: trajectory} (``.duration``, ``.sample(t)["q"]``, q over ``scene.joints``).
    ``layout="overlay"``: one panel per plan, the poses superposed (faint to solid) with the hat's
    path and time labels; ``"strip"``: one row per plan, one panel per time. Fixed parts farther
    than ``margin`` from the moving parts' sweep are left out. Returns a :class:`Picture`.
    """
    t0 = time.perf_counter()
    camera = camera or default_camera(scene)
    titles = {**PLAN_TITLES, **(titles or {})}
    if max_triangles is None:
        max_triangles = SNAPSHOT_TRIANGLES if layout == "overlay" else STRIP_TRIANGLES
    meshes = scene.meshes(max_triangles)
    fractions = [float(f) for f in fractions]
    sampled = sample_plans(plans, lambda d: np.array(fractions) * d)
    region = _region(scene, meshes, [q for _, qs in sampled.values() for q in qs], margin)
    light = _light(camera, scene.up)
    names = list(plans)
    alphas = np.append(np.linspace(0.18, 0.45, len(fractions) - 1), 1.0) if len(fractions) > 1 else np.ones(1)
    if layout == "overlay":
        grid, rows, cols = [(name, None) for name in names], 1, len(names)
    elif layout == "strip":
        grid, rows, cols = [(name, k) for name in names for k in range(len(fractions))], len(names), len(fractions)
    else:
        raise ValueError(f"layout must be 'overlay' or 'strip', not {layout!r}")

    panels_data = []
    for name, k in grid:
        qs = sampled[name][1]
        poses = list(zip(qs, alphas)) if k is None else [(qs[k], 1.0)]
        panels_data.append(_collect(scene, meshes, poses, region, light))
    lo, hi = _bounds([t for t, _ in panels_data])
    points = np.concatenate([_vertices(t) for t, _ in panels_data])
    aspect = _data_aspect(camera, points, lo, hi)
    panel_width = panel_width or (5.2 if layout == "overlay" else 3.0)
    title_h, caption_h = (0.45 if layout == "overlay" else 0.5), 0.3
    fill = 0.86 if layout == "overlay" else 0.96  # room around the robot for the time labels
    panel_h = panel_width * aspect
    size = (panel_width * cols, rows * (panel_h + title_h) + caption_h + (0.35 if title else 0.0))
    fig = plt.figure(figsize=size, dpi=dpi, facecolor=BACKGROUND)
    fh = size[1]
    panels, labels, total, avoid = [], [], 0, []
    for idx, ((name, k), (tris, colors)) in enumerate(zip(grid, panels_data)):
        r, c = divmod(idx, cols)
        y0 = (caption_h + (rows - 1 - r) * (panel_h + title_h)) / fh
        rect = (c / cols, y0, 1.0 / cols, panel_h / fh)
        ax, _ = _panel_axes(fig, rect, camera, lo, hi, points, fill=fill)
        _draw_mesh(ax, tris, colors)
        total += len(tris)
        color = plan_color(name, names.index(name))
        times, qs = sampled[name]
        if k is None:
            _, qd = sample_plans({name: plans[name]}, lambda d: np.linspace(0.0, d, 121))[name]
            path3d = np.array([_hat_point(scene, q) for q in qd])
            ax.add_collection3d(Line3DCollection([path3d], colors=[color], linewidths=2.0, zorder=4))
            heading = titles.get(name, name)
        else:
            heading = (f"{titles.get(name, name)}\n" if c == 0 else "\n") + f"t = {times[k]:.2f} s"
        fig.text(rect[0] + rect[2] / 2, y0 + (panel_h + title_h * 0.45) / fh, heading, ha="center", va="center",
                 fontsize=11 if k is None else 9, color=color)
        if idx == 0:
            corners = np.array([[x, y, z] for x in (lo[0], hi[0]) for y in (lo[1], hi[1]) for z in (lo[2], hi[2])])
            corner = corners[np.argmin(_display(ax, corners).sum(axis=1))]  # the one drawn lowest and leftmost
            _draw_triad(ax, corner + 0.03 * (lo + hi - 2 * corner), 0.08 * float(np.max(hi - lo)))
        panels.append(_Panel(ax.get_proj(), ax.transData.frozen()))
        labels.append(name if k is None else f"{name}@{times[k]:.3g}")
        if k is None and len(fractions) > 1:
            anchors = _display(ax, np.array([_hat_point(scene, q) for q in qs]))
            occupancy = _occupancy(_display(ax, np.concatenate([tris.reshape(-1, 3), path3d])), fig)
            _place_labels(fig, anchors, [f"t = {t:.2f} s" for t in times], color, avoid, occupancy)
    boxes = [(b[0], fh * dpi - b[3], b[2], fh * dpi - b[1]) for b in avoid]  # from the top, as images count
    caption = ("Poses at the times labelled, faint early and solid at the end; the line is the path of the hat's middle. "
               if layout == "overlay" else "")
    caption += f"World axes x, y, z in red, green, blue; {total / len(grid) / 1000:.0f}k triangles a panel."
    fig.text(0.5, caption_h / 2 / fh, caption, ha="center", va="center", fontsize=8, color="#444444")
    if title:
        fig.text(0.5, 1.0 - 0.2 / fh, title, ha="center", va="center", fontsize=12)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=dpi, facecolor=BACKGROUND)
    width, height = fig.canvas.get_width_height()
    plt.close(fig)
    return Picture(path, width, height, time.perf_counter() - t0, total, panels, labels, boxes)


def render_gif(scene: RobotScene, plans: Mapping[str, object], path, frames: int = 24, camera: Camera | None = None,
               max_triangles: int = GIF_TRIANGLES, margin: float = 0.12, panel_width: float = 4.2, dpi: int = 80,
               hold_end_s: float = 1.0, titles: Mapping[str, str] | None = None) -> Picture:
    """An animated GIF of the plans side by side, ``frames`` frames from t = 0 to the longest duration
    (a shorter plan rests at its end), played at the plans' own speed, the last frame held ``hold_end_s``."""
    from PIL import Image

    t0 = time.perf_counter()
    camera = camera or default_camera(scene)
    titles = {**PLAN_TITLES, **(titles or {})}
    meshes = scene.meshes(max_triangles)
    names = list(plans)
    longest = max(float(tr.duration) for tr in plans.values())
    times = np.linspace(0.0, longest, frames)
    sampled = {name: np.asarray(tr.sample(np.minimum(times, float(tr.duration)))["q"], float)
               for name, tr in plans.items()}
    coarse = [q for qs in sampled.values() for q in qs]  # every frame: the picture must hold the highest reach
    region = _region(scene, meshes, coarse, margin)
    light = _light(camera, scene.up)
    # the extent of everything the frames show: fixed parts once, moving parts at the coarse poses
    seen = [_collect(scene, meshes, [(coarse[0], 1.0)], region, light)[0]]
    seen += [_collect(scene, meshes, [(coarse[0], 0.0), (q, 1.0)], region, light)[0] for q in coarse[1:]]
    lo, hi = _bounds(seen)
    points = np.concatenate([_vertices(t, 800) for t in seen])
    aspect = _data_aspect(camera, points, lo, hi)
    title_h = 0.55
    size = (panel_width * len(names), panel_width * aspect + title_h)
    dense = sample_plans(plans, lambda d: np.linspace(0.0, d, 81))
    paths = {name: np.array([_hat_point(scene, q) for q in dense[name][1]]) for name in names}
    images, panels, total = [], [], 0
    fig = plt.figure(figsize=size, dpi=dpi, facecolor=BACKGROUND)
    axes = []
    for c, name in enumerate(names):  # the axes once: a 3-D axes costs more to make than to draw
        rect = (c / len(names), 0.0, 1.0 / len(names), (size[1] - title_h) / size[1])
        ax, _ = _panel_axes(fig, rect, camera, lo, hi, points)
        color = plan_color(name, c)
        ax.add_collection3d(Line3DCollection([paths[name]], colors=[color], linewidths=1.5, alpha=0.7, zorder=4))
        fig.text(rect[0] + rect[2] / 2, 1.0 - 0.38 * title_h / size[1], titles.get(name, name), ha="center",
                 va="center", fontsize=10, color=color)
        panels.append(_Panel(ax.get_proj(), ax.transData.frozen()))
        axes.append(ax)
    clock = fig.text(0.5, 1.0 - 0.8 * title_h / size[1], "", ha="center", va="center", fontsize=9)
    drawn = [None] * len(names)
    for i, t in enumerate(times):
        for c, name in enumerate(names):
            if drawn[c] is not None:
                drawn[c].remove()
            tris, colors = _collect(scene, meshes, [(sampled[name][i], 1.0)], region, light)
            drawn[c] = _draw_mesh(axes[c], tris, colors)
            total += len(tris) if i == 0 else 0
        clock.set_text(f"t = {t:.2f} s")
        fig.canvas.draw()
        images.append(Image.frombuffer("RGBA", fig.canvas.get_width_height(), bytes(fig.canvas.buffer_rgba()),
                                       "raw", "RGBA", 0, 1).convert("RGB"))
    width, height = fig.canvas.get_width_height()
    plt.close(fig)
    step_ms = max(20, round(1000 * longest / max(frames - 1, 1)))
    durations = [step_ms] * (frames - 1) + [int(1000 * hold_end_s) + step_ms]
    palette = images[-1].quantize(colors=255, method=Image.Quantize.MEDIANCUT)
    quantized = [im.quantize(palette=palette, dither=Image.Dither.NONE) for im in images]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    quantized[0].save(path, save_all=True, append_images=quantized[1:], duration=durations, loop=0, disposal=1)
    return Picture(path, width, height, time.perf_counter() - t0, total, panels, list(names))


__all__ = ["Camera", "Picture", "default_camera", "render_gif", "render_snapshots"]
