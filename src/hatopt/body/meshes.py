"""What a collision piece is made of, read from its coal geometry: points, triangles, depth.

Two uses, two kinds of point sets, both in the piece's own frame:

* :func:`enclosing_points` — balls (centres and radii, radius 0 for a vertex) whose convex hull
  contains the piece's solid: a mesh's vertices, a box's corners, a cylinder's circumscribed
  24-gon prism, a sphere or capsule's own balls. Anything convex that contains them contains
  the piece; the proxies are fitted to them.
* :class:`Solid` — points *of* the solid (mesh vertices, primitive surface points) and a
  depth function (a lower bound of the distance to the boundary for points inside), for the
  gate's penetration depth: the largest depth of a point of A inside B is a lower bound of
  the translation needed to separate them.

Inside a mesh: the half-spaces of its convex hull (coal/qhull), exact when the mesh is
convex (most of Talos's collision meshes are their own hull), less the depth its surface
dips below the hull otherwise (:class:`Solid`); nothing is claimed inside an open mesh.
"""

from __future__ import annotations

import math

import coal
import numpy as np

CYLINDER_SIDES = 24
_RAY = np.array([0.5773, 0.5774, 0.5775]) / np.linalg.norm([0.5773, 0.5774, 0.5775])  # no mesh is aligned with it


def is_mesh(shape) -> bool:
    return isinstance(shape, coal.BVHModelBase)


def mesh_arrays(shape) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of a coal BVH mesh."""
    vertices = np.asarray(shape.vertices(), float)
    triangles = np.array([[shape.tri_indices(i)[k] for k in range(3)] for i in range(shape.num_tris)], int)
    return vertices, triangles.reshape(-1, 3)


def _circle(radius: float, sides: int, circumscribed: bool) -> np.ndarray:
    angle = 2 * np.pi * np.arange(sides) / sides
    r = radius / math.cos(math.pi / sides) if circumscribed else radius
    return np.stack([r * np.cos(angle), r * np.sin(angle)], axis=1)


def _rings(radius: float, half_length: float, circumscribed: bool) -> np.ndarray:
    ring = _circle(radius, CYLINDER_SIDES, circumscribed)
    return np.concatenate([np.column_stack([ring, np.full(len(ring), z)]) for z in (-half_length, half_length)])


def enclosing_points(shape) -> tuple[np.ndarray, np.ndarray, np.ndarray | None]:
    """``(centres (n, 3), radii (n,), triangles or None)``: balls whose hull contains the solid.

    For a mesh the balls are its vertices (radius 0) and the triangles index them, so that a
    fit can keep each triangle (or each piece of its subdivision) inside one convex piece.
    """
    if is_mesh(shape):
        vertices, triangles = mesh_arrays(shape)
        return vertices, np.zeros(len(vertices)), triangles
    if isinstance(shape, coal.Convex):
        points = np.asarray(shape.points(), float)
        return points, np.zeros(len(points)), None
    if isinstance(shape, coal.Box):
        h = np.asarray(shape.halfSide, float)
        corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * h
        return corners, np.zeros(8), None
    if isinstance(shape, coal.Cylinder):
        points = _rings(shape.radius, shape.halfLength, circumscribed=True)
        return points, np.zeros(len(points)), None
    if isinstance(shape, coal.Sphere):
        return np.zeros((1, 3)), np.array([shape.radius]), None
    if isinstance(shape, coal.Capsule):
        ends = np.array([[0, 0, -shape.halfLength], [0, 0, shape.halfLength]], float)
        return ends, np.full(2, shape.radius), None
    raise NotImplementedError(f"no enclosing points for a coal {type(shape).__name__}")


def is_closed(vertices: np.ndarray, triangles: np.ndarray) -> bool:
    """Every edge is shared by an even, nonzero number of triangles (a closed surface), once
    coincident vertices are merged (STL files repeat them)."""
    scale = max(1e-9, float(np.ptp(vertices, axis=0).max()))
    _, inverse = np.unique(np.round(vertices / scale, 9), axis=0, return_inverse=True)
    t = inverse.ravel()[triangles]
    edges = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(edges, axis=0, return_counts=True)
    return bool(np.all(counts % 2 == 0))


def enclosed_volume(vertices: np.ndarray, triangles: np.ndarray) -> float:
    """Volume a closed mesh encloses (divergence theorem; either orientation)."""
    a, b, c = (vertices[triangles[:, k]] for k in range(3))
    return abs(float(np.einsum("ij,ij->i", a, np.cross(b, c)).sum()) / 6.0)


def hull_of(shape) -> coal.Convex:
    """coal's convex hull of a mesh (qhull), built once and kept on the shape."""
    if shape.convex is None:
        shape.buildConvexHull(True, "Qt")
    return shape.convex


def hull_planes(hull: coal.Convex) -> tuple[np.ndarray, np.ndarray]:
    """Facet normals (m, 3) and offsets (m,) of a coal hull: inside iff n.x + offset <= 0."""
    return np.asarray(hull.normals(), float), np.asarray(hull.offsets(), float)


def surface_dip(vertices: np.ndarray, triangles: np.ndarray, planes) -> float:
    """An upper bound of how deep the mesh surface goes below its hull's boundary (0 when
    convex): per triangle, max_y min_f depth_f(y) <= min_f (max over its three vertices)."""
    n, offset = planes
    below = -(vertices @ n.T + offset)  # (V, F): depth of each vertex under each facet plane
    worst = 0.0
    for start in range(0, len(triangles), 2000):  # chunks: (T, 3, F) gets large (G1: 19k x 1k)
        worst = max(worst, float(below[triangles[start:start + 2000]].max(axis=1).min(axis=1).max()))
    return max(worst, 0.0)


def _parity_inside(points: np.ndarray, tri: np.ndarray, ray: np.ndarray) -> np.ndarray:
    """Odd number of crossings of the ray from each point (Moller-Trumbore, vectorised)."""
    v0, e1, e2 = tri[:, 0], tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0]
    h = np.cross(ray, e2)
    a = np.einsum("ij,ij->i", e1, h)
    ok = np.abs(a) > 1e-15
    f = np.where(ok, 1.0 / np.where(ok, a, 1.0), 0.0)
    s = points[:, None, :] - v0[None]
    u = f * np.einsum("ktj,tj->kt", s, h)
    q = np.cross(s, e1[None])
    v = f * (q @ ray)
    t = f * np.einsum("ktj,tj->kt", q, e2)
    hit = ok & (u >= 0) & (v >= 0) & (u + v <= 1) & (t > 0)
    return hit.sum(axis=1) % 2 == 1


class Solid:
    """A collision piece as points of its solid and a depth function, in its own frame.

    For a closed mesh whose surface stays within ``dip`` of its hull H's boundary, a point
    deeper than ``dip`` inside H is inside the mesh and at least ``depth_H - dip`` from its
    surface: that surface lies in the shell of thickness ``dip`` under H's boundary, so the
    deeper core of H is connected and free of it, hence inside the mesh (checked once, by ray
    parity at H's vertex centroid). Exact for a convex mesh (dip 0); nothing is claimed for
    shallower points, or inside an open mesh.
    """

    def __init__(self, shape):
        self.shape = shape
        self.kind, self.dip = "primitive", 0.0
        if is_mesh(shape):
            vertices, triangles = mesh_arrays(shape)
            self.points = vertices
            self._box = vertices.min(axis=0), vertices.max(axis=0)
            hull = hull_of(shape)
            self._planes = hull_planes(hull)
            self.dip = surface_dip(vertices, triangles, self._planes)
            centre = np.asarray(hull.points(), float).mean(axis=0)
            core = -float((self._planes[0] @ centre + self._planes[1]).max())  # the centre's depth in H
            if not is_closed(vertices, triangles):
                self.kind = "open mesh"
            elif self.dip <= 1e-9:
                self.kind = "convex mesh"
            elif core > self.dip and _parity_inside(centre[None], vertices[triangles], _RAY)[0]:
                self.kind = "closed mesh"
            else:
                self.kind = "open mesh"  # no core known to be inside: claim nothing
        elif isinstance(shape, coal.Box):
            h = np.asarray(shape.halfSide, float)
            self.points = enclosing_points(shape)[0]
            self._depth = lambda x: np.min(h - np.abs(x), axis=1)
        elif isinstance(shape, coal.Cylinder):
            r, hl = shape.radius, shape.halfLength
            self.points = _rings(r, hl, circumscribed=False)  # on the surface: points of the solid
            self._depth = lambda x: np.minimum(r - np.hypot(x[:, 0], x[:, 1]), hl - np.abs(x[:, 2]))
        elif isinstance(shape, (coal.Sphere, coal.Capsule)):
            r, hl = shape.radius, getattr(shape, "halfLength", 0.0)
            self.points = _rings(r, hl, circumscribed=False)
            self._depth = lambda x: r - np.hypot(np.hypot(x[:, 0], x[:, 1]), np.maximum(np.abs(x[:, 2]) - hl, 0))
        else:
            raise NotImplementedError(f"no solid for a coal {type(shape).__name__}")

    @property
    def has_depth(self) -> bool:
        return self.kind != "open mesh"

    def depth(self, x: np.ndarray) -> np.ndarray:
        """Per point (k, 3) in this frame: a lower bound of its distance to the boundary when
        inside; a value <= 0 otherwise (``-inf`` where nothing is claimed)."""
        x = np.atleast_2d(np.asarray(x, float))
        if self.kind == "primitive":
            return self._depth(x)
        out = np.full(len(x), -np.inf)
        if self.kind == "open mesh":
            return out
        lo, hi = self._box
        near = np.flatnonzero(np.all((x > lo) & (x < hi), axis=1))
        if len(near):
            n, offset = self._planes
            out[near] = -(x[near] @ n.T + offset).max(axis=1) - self.dip
        return out


def solid(shape, _cache: dict = {}) -> Solid:  # noqa: B006 - a deliberate per-process cache
    """:class:`Solid` of a coal shape, built once per shape object (the cache keeps it alive)."""
    hit = _cache.get(id(shape))
    if hit is None or hit.shape is not shape:
        hit = _cache[id(shape)] = Solid(shape)
    return hit


def penetration_lower_bound(a: Solid, Ma, b: Solid, Mb) -> float:
    """Largest depth of a point of one solid inside the other (>= 0), with placements M (SE3-like
    ``rotation``/``translation``): a lower bound of the translation needed to separate them."""
    best = 0.0
    for p, Mp, s, Ms in ((a, Ma, b, Mb), (b, Mb, a, Ma)):
        if not s.has_depth:
            continue
        world = p.points @ np.asarray(Mp.rotation).T + np.asarray(Mp.translation)
        local = (world - np.asarray(Ms.translation)) @ np.asarray(Ms.rotation)
        best = max(best, float(np.max(s.depth(local), initial=0.0)))
    return best
