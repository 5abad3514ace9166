"""Capsules that contain given balls, and the distance between two capsules: exact and smooth.

Fitting (:func:`fit_capsule`). For an axis line (point c, unit u) and a radius R, the shortest
segment [c + a u, c + b u] whose capsule of radius R contains every ball (centre p, radius
r) is given in closed form: with s the axial and rho the radial coordinate of p,
``a = min(s + sqrt((R - r)^2 - rho^2))`` and ``b = max(s - sqrt((R - r)^2 - rho^2))`` (a
sphere when a >= b). So *any* line and any R >= max(rho + r) give a capsule containing
every ball, by construction; the volume pi R^2 (b - a) + 4/3 pi R^3 is then minimised over
R (nested grids) and over the line (Nelder-Mead from the principal axis). The
optimiser only decides how tight the capsule is, never whether it contains the balls;
:func:`contains` checks it independently.

Distance. A capsule's signed distance to another is D - r1 - r2, with D the distance between
their segments (exact: :func:`capsule_distance`). For the optimiser, :func:`smooth_distance`
is a C-infinity lower bound of it, for CasADi expressions or numbers: for any vector n with
|n| <= 1 and points x, y of the two segments, |x - y| >= n.(x - y) >= min over segment 1 of n.x
- max over segment 2 of n.y = n.(m1 - m2) - |n.u|/2 - |n.v|/2 (m the midpoints, u and v the
segments), and sqrt(z^2 + eps^2) >= |z|. So **g <= the true signed distance for every n and
every configuration**, penetration included. n is the unit vector between approximate
closest points (three alternating projections with smooth clamps, from the closest points
of the two lines); it only affects how tight g is: exact up to ~eps when the closest points
are a vertex or an interior pair, and within ~eps_n^2 / D otherwise.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import casadi
import coal
import numpy as np

SMOOTHING_M = 1e-4  # eps of |z| <= sqrt(z^2 + eps^2): the bound is low by at most eps (0.1 mm) per segment
_DIRECTION_EPS_M = 1e-6  # n = d / sqrt(|d|^2 + eps_n^2): |n| < 1, costs ~eps_n^2 / (2 D)
_CLAMP_EPS = 1e-4  # smooth clamp of the segment parameters (only steers n)
_PARALLEL_EPS = 1e-9  # m^4: regularises the line-line solve for parallel segments


@dataclass(frozen=True)
class Capsule:
    """All points within ``radius`` of the segment [a, b] (a == b: a sphere), in some frame."""

    a: np.ndarray
    b: np.ndarray
    radius: float

    @property
    def length(self) -> float:
        return float(np.linalg.norm(self.b - self.a))

    @property
    def volume(self) -> float:
        return math.pi * self.radius**2 * self.length + 4.0 / 3.0 * math.pi * self.radius**3

    def transformed(self, R: np.ndarray, p: np.ndarray) -> Capsule:
        return Capsule(R @ self.a + p, R @ self.b + p, self.radius)


def segment_distance(p: np.ndarray, a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Distance from points p (k, 3) to the segment [a, b] (numpy)."""
    d = b - a
    L2 = float(d @ d)
    t = np.zeros(len(p)) if L2 == 0 else np.clip((p - a) @ d / L2, 0.0, 1.0)
    return np.linalg.norm(p - (a + t[:, None] * d), axis=1)


def contains(capsule: Capsule, centres: np.ndarray, radii: np.ndarray | None = None, tol: float = 0.0) -> bool:
    """Every ball (centre, radius) lies inside the capsule, to ``tol``."""
    radii = np.zeros(len(centres)) if radii is None else radii
    return bool(np.all(segment_distance(centres, capsule.a, capsule.b) + radii <= capsule.radius + tol))


def _segment_for(s: np.ndarray, rho: np.ndarray, r: np.ndarray, R):
    """Axial interval [lo, hi] of the shortest capsule of radius R about the axis (module
    docstring), for one R or an array of them (then arrays)."""
    R = np.asarray(R, float)
    h = np.sqrt(np.maximum((R[..., None] - r) ** 2 - rho**2, 0.0))
    lo, hi = np.min(s + h, axis=-1), np.max(s - h, axis=-1)
    mid = 0.5 * (lo + hi)
    sphere = lo >= hi  # a sphere suffices: any centre in [hi, lo]
    return np.where(sphere, mid, lo), np.where(sphere, mid, hi)


def _best_radius(s: np.ndarray, rho: np.ndarray, r: np.ndarray) -> tuple[float, float, float, float]:
    """``(volume, R, lo, hi)`` minimising the volume over R for a fixed axis (nested grids)."""
    R0 = float(np.max(rho + r))
    lo_R, hi_R = R0, R0 + 0.5 * float(np.ptp(s)) + 1e-9
    for _ in range(3):
        grid = np.linspace(lo_R, hi_R, 16)
        lo, hi = _segment_for(s, rho, r, grid)
        volume = np.pi * grid**2 * (hi - lo) + 4.0 / 3.0 * np.pi * grid**3
        i = int(np.argmin(volume))
        step = grid[1] - grid[0]
        lo_R, hi_R = max(R0, grid[i] - step), grid[i] + step
    return float(volume[i]), float(grid[i]), float(lo[i]), float(hi[i])


def _axis_coordinates(points: np.ndarray, c: np.ndarray, u: np.ndarray):
    rel = points - c
    s = rel @ u
    rho = np.sqrt(np.maximum(np.einsum("ij,ij->i", rel, rel) - s * s, 0.0))
    return s, rho


def _frame(u: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Two unit vectors completing u to an orthonormal basis."""
    helper = np.eye(3)[int(np.argmin(np.abs(u)))]
    e1 = np.cross(u, helper)
    e1 /= np.linalg.norm(e1)
    return e1, np.cross(u, e1)


def _nelder_mead(f, x0: np.ndarray, step: np.ndarray, iterations: int = 160) -> np.ndarray:
    """A plain Nelder-Mead minimiser (no SciPy here): only ever makes a fit tighter."""
    simplex = [x0] + [x0 + np.eye(len(x0))[i] * step[i] for i in range(len(x0))]
    values = [f(x) for x in simplex]
    for _ in range(iterations):
        order = np.argsort(values)
        simplex, values = [simplex[i] for i in order], [values[i] for i in order]
        if values[-1] - values[0] <= 1e-3 * abs(values[0]):
            break
        centroid = np.mean(simplex[:-1], axis=0)
        reflected = centroid + (centroid - simplex[-1])
        fr = f(reflected)
        if fr < values[0]:
            expanded = centroid + 2 * (centroid - simplex[-1])
            fe = f(expanded)
            simplex[-1], values[-1] = (expanded, fe) if fe < fr else (reflected, fr)
        elif fr < values[-2]:
            simplex[-1], values[-1] = reflected, fr
        else:
            contracted = centroid + 0.5 * (simplex[-1] - centroid)
            fc = f(contracted)
            if fc < values[-1]:
                simplex[-1], values[-1] = contracted, fc
            else:
                simplex = [simplex[0] + 0.5 * (x - simplex[0]) for x in simplex]
                values = [f(x) for x in simplex]
    return simplex[int(np.argmin(values))]


def hull_vertices(points: np.ndarray) -> np.ndarray:
    """The vertices of the points' convex hull (coal/qhull); all the points when they are few
    or (nearly) flat: coal 3.0.3's qhull call crashes the process on coplanar input."""
    points = np.unique(np.asarray(points, float), axis=0)
    if len(points) < 8:
        return points
    spread = np.linalg.svd(points - points.mean(axis=0), compute_uv=False)
    if spread[-1] <= 1e-4 * spread[0]:
        return points
    bvh = coal.BVHModelOBBRSS()
    bvh.beginModel(0, len(points))
    bvh.addVertices(points)
    bvh.endModel()
    bvh.buildConvexHull(False, "Qt")
    return np.asarray(bvh.convex.points(), float)


def fit_capsule(centres: np.ndarray, radii: np.ndarray | None = None) -> Capsule:
    """The smallest capsule found that contains every ball (centre, radius) (module docstring).

    The fit runs on the balls' extreme points; the final segment and radius are recomputed in
    closed form from *all* the balls, so containment holds whatever the optimiser did.
    """
    centres = np.asarray(centres, float)
    radii = np.zeros(len(centres)) if radii is None else np.asarray(radii, float)
    if np.all(radii == 0):
        work, work_r = hull_vertices(centres), None
    else:
        work, work_r = centres, radii
    work_r = np.zeros(len(work)) if work_r is None else work_r
    centroid = work.mean(axis=0)
    _, _, vt = np.linalg.svd(work - centroid, full_matrices=False)
    u0 = vt[0]
    e1, e2 = _frame(u0)
    scale = float(np.ptp(work @ vt.T, axis=0).max()) + 1e-9

    def line(x):
        u = u0 + x[0] * e1 + x[1] * e2
        return centroid + scale * (x[2] * e1 + x[3] * e2), u / np.linalg.norm(u)

    def volume(x):
        c, u = line(x)
        return _best_radius(*_axis_coordinates(work, c, u), work_r)[0]

    x = _nelder_mead(volume, np.zeros(4), np.array([0.15, 0.15, 0.05, 0.05]), iterations=80)
    c, u = line(x)
    R = _best_radius(*_axis_coordinates(work, c, u), work_r)[1]
    s, rho = _axis_coordinates(centres, c, u)  # every ball, not only the extreme points
    R = max(R, float(np.max(rho + radii)))
    lo, hi = (float(x) for x in _segment_for(s, rho, radii, R))
    if hi - lo < 1e-6:  # a sphere (within R + (hi - lo) / 2 of the midpoint), exactly: b == a
        R, lo, hi = R + 0.5 * (hi - lo), 0.5 * (lo + hi), 0.5 * (lo + hi)
    # an extreme ball touches the surface: 1 nm more absorbs the rounding of c + lo u
    return Capsule(c + lo * u, c + hi * u, R * (1 + 1e-9) + 1e-9)


def segment_pair_distances(a1: np.ndarray, b1: np.ndarray, a2: np.ndarray, b2: np.ndarray) -> np.ndarray:
    """Distances between the segments [a1_i, b1_i] and [a2_i, b2_i] ((n, 3) arrays; a == b is a
    point), all at once: the closest points by Ericson's clamped solution (Real-Time Collision
    Detection, 5.1.9). Thousands of capsule pairs in milliseconds, where coal one pair at a time
    (:func:`capsule_distance`, the checks' reference) takes 0.6 ms a pair."""
    d1, d2, r = b1 - a1, b2 - a2, a1 - a2
    a, e, f = (np.einsum("ij,ij->i", x, y) for x, y in ((d1, d1), (d2, d2), (d2, r)))
    c, b = np.einsum("ij,ij->i", d1, r), np.einsum("ij,ij->i", d1, d2)
    tiny = 1e-18
    point1, point2 = a <= tiny, e <= tiny
    safe_a, safe_e = np.where(point1, 1.0, a), np.where(point2, 1.0, e)
    denom = a * e - b * b
    s = np.where(denom > tiny * np.maximum(a * e, tiny), np.clip((b * f - c * e) / np.where(denom > 0, denom, 1.0), 0, 1), 0.0)
    t = (b * s + f) / safe_e
    s = np.where(t < 0, np.clip(-c / safe_a, 0, 1), np.where(t > 1, np.clip((b - c) / safe_a, 0, 1), s))
    t = np.clip(t, 0, 1)
    # one of the segments a point: the other's parameter alone
    s = np.where(point1, 0.0, np.where(point2, np.clip(-c / safe_a, 0, 1), s))
    t = np.where(point1, np.where(point2, 0.0, np.clip(f / safe_e, 0, 1)), np.where(point2, 0.0, t))
    gap = (a1 + s[:, None] * d1) - (a2 + t[:, None] * d2)
    return np.sqrt(np.einsum("ij,ij->i", gap, gap))


def capsule_distance(c1: Capsule, c2: Capsule) -> float:
    """Exact signed distance between two capsules (coal), for checks."""
    shapes, transforms = [], []
    for c in (c1, c2):
        axis = c.b - c.a
        length = float(np.linalg.norm(axis))
        z = axis / length if length > 0 else np.array([0.0, 0.0, 1.0])
        e1, e2 = _frame(z)
        shapes.append(coal.Capsule(c.radius, length) if length > 0 else coal.Sphere(c.radius))
        transforms.append(coal.Transform3s(np.column_stack([e1, e2, z]), 0.5 * (c.a + c.b)))
    return float(coal.distance(shapes[0], transforms[0], shapes[1], transforms[1], coal.DistanceRequest(),
                               coal.DistanceResult()))


def _symbolic(x) -> bool:
    return isinstance(x, (casadi.SX, casadi.MX))


def _sqrt(x):
    return casadi.sqrt(x) if _symbolic(x) else math.sqrt(float(x))


def _dot(x, y):
    if _symbolic(x) or _symbolic(y):
        return casadi.dot(x, y)
    return float(np.dot(np.asarray(x, float).ravel(), np.asarray(y, float).ravel()))


def _soft_clamp(x):
    """A C-infinity clamp to [0, 1] (within ~_CLAMP_EPS)."""
    def soft_relu(z):
        return 0.5 * (z + _sqrt(z * z + _CLAMP_EPS**2))
    return x + soft_relu(-x) - soft_relu(x - 1)


def smooth_distance(a1, b1, r1: float, a2, b2, r2: float, sphere1: bool = False, sphere2: bool = False):
    """C-infinity lower bound of the signed distance between the capsules (a1, b1, r1) and
    (a2, b2, r2): CasADi 3-vectors or numpy arrays (then a float). ``sphere1``/``sphere2``:
    that capsule has a zero-length segment (b == a). See the module docstring."""
    u, v, w = b1 - a1, b2 - a2, a1 - a2
    uu, vv, uv, uw, vw = _dot(u, u), _dot(v, v), _dot(u, v), _dot(u, w), _dot(v, w)
    if sphere1:
        s = 0.0
        t = 0.0 if sphere2 else _soft_clamp(vw / vv)
    elif sphere2:
        t = 0.0
        s = _soft_clamp(-uw / uu)
    else:  # closest points of the two lines, then alternating projections on the segments
        s = _soft_clamp((uv * vw - uw * vv) / (uu * vv - uv * uv + _PARALLEL_EPS))
        t = _soft_clamp((uv * s + vw) / vv)
        s = _soft_clamp((uv * t - uw) / uu)
        t = _soft_clamp((uv * s + vw) / vv)
    d = w + s * u - t * v
    n = d / _sqrt(_dot(d, d) + _DIRECTION_EPS_M**2)
    out = (_dot(n, 0.5 * (a1 + b1) - 0.5 * (a2 + b2)) - 0.5 * _sqrt(_dot(n, u) ** 2 + SMOOTHING_M**2)
           - 0.5 * _sqrt(_dot(n, v) ** 2 + SMOOTHING_M**2) - r1 - r2)
    return out if _symbolic(out) else float(out)
