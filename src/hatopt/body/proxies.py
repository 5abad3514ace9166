"""Capsules around the humanoid's body for the optimiser, and their smooth clearances in CasADi.

Every body in a pair of :func:`hatopt.body.collision.body_collision` gets one to
``max_capsules`` capsules (:func:`fit_proxies`): a moving body is everything on one joint of
the arm (Talos's ``arm_left_7_joint`` carries the wrist, its sensor and the whole gripper),
a fixed body is one link (the torso, the head, a thigh; G1's head and torso are one rigid
body in the URDF, but one capsule around both would bury the head in the torso's width).

The capsules are fitted to :func:`hatopt.body.meshes.enclosing_points` of the body's pieces
so that **every vertex of every collision mesh lies inside a capsule**, and every triangle
too: a triangle's three vertices are inside one same capsule, which is convex. A body split
in k > 1 capsules (k-means) has its triangles subdivided first (a hull's long thin
triangles would otherwise force every capsule to span the body); each sub-triangle is then
inside one capsule, so the surface is still covered. Primitives (Talos's wrist cylinders,
G1's shoulder cylinders) are kept whole in one capsule. Splitting is kept only when it
saves at least ``min_gain`` of the volume.

:func:`clearance_function` gives ``q -> d``, one row per capsule pair that can meet (from
the body pairs), each a C-infinity lower bound of the capsules' signed distance
(:func:`hatopt.body.capsules.smooth_distance`); so ``d(q) >= margin`` implies that the mesh
surfaces inside are at least ``margin`` apart (and, from a start where they are apart, that
the solids never meet). Capsule pairs that already overlap in the reference pose cannot be
satisfied from the start: they are left out, and reported.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field

import casadi
import numpy as np
import pinocchio as pin

from hatopt.model.symbolic import SymbolicModel
from hatopt.body.capsules import Capsule, capsule_distance, contains, fit_capsule, smooth_distance
from hatopt.body.collision import BodyCollision
from hatopt.body.meshes import enclosing_points, hull_of, is_mesh


@dataclass(frozen=True)
class Proxy:
    """One capsule of a body, in the frame of the reduced-model joint carrying it (0: world)."""

    name: str  # the body's name, with ".k" when the body has several capsules
    body: str
    joint: int
    capsule: Capsule


@dataclass
class BodyFit:
    """A body's capsules and how much larger than its pieces' hulls they are."""

    name: str
    joint: int
    pieces: tuple[str, ...]  # geometry names
    proxies: list[int]  # indices into ProxySet.proxies
    hull_volume: float  # sum of the pieces' convex hull (or primitive) volumes, m^3
    proxy_volume: float  # volume of the union of its capsules, m^3 (Monte Carlo, 1 %)

    @property
    def excess(self) -> float:
        """Relative volume excess of the capsules over the pieces' hulls (0.5: 50 % larger)."""
        return self.proxy_volume / self.hull_volume - 1.0


@dataclass
class ProxySet:
    """The capsules of a cut-out arm's body pairs and the capsule pairs to keep apart."""

    collision: BodyCollision
    proxies: list[Proxy]
    bodies: dict[str, BodyFit]
    pairs: list[tuple[int, int]]  # proxy indices, the moving one first
    rest_distance: np.ndarray  # exact capsule distance at the reference pose, per pair
    overlapping_at_rest: list[tuple[str, float]] = field(default_factory=list)  # left out

    @property
    def names(self) -> list[str]:
        return [f"{self.proxies[a].name}/{self.proxies[b].name}" for a, b in self.pairs]

    def placed(self, q) -> list[Capsule]:
        """Every capsule in the world at configuration q (numpy forward kinematics)."""
        model = self.collision.model
        data = model.createData()
        pin.forwardKinematics(model, data, np.asarray(q, float))
        out = []
        for p in self.proxies:
            M = data.oMi[p.joint]
            out.append(p.capsule.transformed(M.rotation, M.translation))
        return out

    def exact(self, q) -> np.ndarray:
        """Exact signed distance (coal) of every capsule pair at q."""
        world = self.placed(q)
        return np.array([capsule_distance(world[a], world[b]) for a, b in self.pairs])

    def summary(self) -> list[str]:
        lines = []
        for fit in self.bodies.values():
            lines.append(f"{fit.name}: {len(fit.proxies)} capsule(s) for {len(fit.pieces)} piece(s), "
                         f"{fit.proxy_volume * 1e3:.2f} L vs hulls {fit.hull_volume * 1e3:.2f} L "
                         f"(+{fit.excess * 100:.0f} %)")
        lines.append(f"capsule pairs: {len(self.pairs)}; overlapping at rest (left out): "
                     + (", ".join(f"{n} ({d * 1e3:.1f} mm)" for n, d in self.overlapping_at_rest) or "none"))
        return lines


@functools.lru_cache(maxsize=64)
def _template(n: int) -> np.ndarray:
    """Barycentric weights (n^2, 3, 3) of the n^2 triangles tiling a triangle, edges / n."""
    def w(i, j):
        return ((n - i - j) / n, i / n, j / n)
    up = [(w(i, j), w(i + 1, j), w(i, j + 1)) for i in range(n) for j in range(n - i)]
    down = [(w(i + 1, j), w(i + 1, j + 1), w(i, j + 1)) for i in range(n) for j in range(n - i - 1)]
    return np.array(up + down, float)


def _subdivided(triangles: np.ndarray, edge_m: float) -> np.ndarray:
    """Triangles (m, 3, 3) tiled into smaller ones with every edge <= edge_m (same surface)."""
    longest = np.linalg.norm(triangles - np.roll(triangles, -1, axis=1), axis=2).max(axis=1)
    n = np.maximum(1, np.ceil(longest / edge_m)).astype(int)
    return np.concatenate([np.einsum("kvw,twd->tkvd", _template(int(k)), triangles[n == k]).reshape(-1, 3, 3)
                           for k in np.unique(n)])


@dataclass
class _Units:
    """A body's pieces as units to keep whole in one capsule, in the carrying joint's frame: mesh
    triangles (m, 3, 3) and primitives (their enclosing balls)."""

    triangles: np.ndarray
    primitives: list[tuple[np.ndarray, np.ndarray]]

    def centroids(self) -> np.ndarray:
        return np.concatenate([self.triangles.mean(axis=1).reshape(-1, 3),
                               np.array([c.mean(axis=0) for c, _ in self.primitives]).reshape(-1, 3)])

    def balls(self, members: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        m = len(self.triangles)
        tri = self.triangles[members[members < m]].reshape(-1, 3)
        prims = [self.primitives[i - m] for i in members[members >= m]]
        centres = np.concatenate([tri] + [c for c, _ in prims])
        radii = np.concatenate([np.zeros(len(tri))] + [r for _, r in prims])
        return centres, radii


def _units(collision: BodyCollision, indices, edge_m: float | None = None) -> _Units:
    """The body's pieces as :class:`_Units`, mesh triangles subdivided to edges <= ``edge_m``
    when given (sub-triangles tile the same surface, so covering them covers it)."""
    triangles, primitives = [], []
    for i in indices:
        g = collision.geometry.geometryObjects[i]
        centres, radii, tri = enclosing_points(g.geometry)
        centres = centres @ g.placement.rotation.T + g.placement.translation
        if tri is None:
            primitives.append((centres, radii))
        else:
            triangles.append(centres[tri] if edge_m is None else _subdivided(centres[tri], edge_m))
    return _Units(np.concatenate(triangles) if triangles else np.zeros((0, 3, 3)), primitives)


def _split(units: _Units, k: int) -> list[np.ndarray]:
    """k clusters of units (k-means of their centroids, started along the principal axis)."""
    centroids = units.centroids()
    if k == 1:
        return [np.arange(len(centroids))]
    mean = centroids.mean(axis=0)
    axis = np.linalg.svd(centroids - mean, full_matrices=False)[2][0]
    s = (centroids - mean) @ axis
    centres = mean + np.quantile(s, (np.arange(k) + 0.5) / k)[:, None] * axis
    for _ in range(25):
        label = np.argmin(((centroids[:, None] - centres[None]) ** 2).sum(axis=2), axis=1)
        centres = np.array([centroids[label == j].mean(axis=0) if np.any(label == j) else centres[j]
                            for j in range(k)])
    return [np.flatnonzero(label == j) for j in range(k) if np.any(label == j)]


def _fit(units: _Units, k: int) -> list[Capsule]:
    capsules = []
    for cluster in _split(units, k):
        centres, radii = units.balls(cluster)
        capsule = fit_capsule(centres, radii)
        assert contains(capsule, centres, radii, tol=1e-9), "a fitted capsule must contain its balls"
        capsules.append(capsule)
    return capsules


def union_volume(capsules: list[Capsule], samples: int = 40000, seed: int = 0) -> float:
    """Volume of a union of capsules (Monte Carlo in their bounding box, ~1 %)."""
    lo = np.min([np.minimum(c.a, c.b) - c.radius for c in capsules], axis=0)
    hi = np.max([np.maximum(c.a, c.b) + c.radius for c in capsules], axis=0)
    x = np.random.default_rng(seed).uniform(lo, hi, (samples, 3))
    inside = np.zeros(samples, bool)
    for c in capsules:
        d = c.b - c.a
        L2 = float(d @ d)
        t = np.zeros(samples) if L2 == 0 else np.clip((x - c.a) @ d / L2, 0, 1)
        inside |= np.linalg.norm(x - (c.a + t[:, None] * d), axis=1) <= c.radius
    return float(inside.mean() * np.prod(hi - lo))


def _piece_volume(shape) -> float:
    return float(hull_of(shape).computeVolume() if is_mesh(shape) else shape.computeVolume())


def _capsules_for(collision: BodyCollision, indices, max_capsules: int, min_gain: float,
                  split_min_volume_m3: float, split_edge_m: float) -> tuple[list[Capsule], float]:
    """The body's capsules and the union's volume: one, or k <= max_capsules when the best k
    saves at least ``min_gain`` of the volume (tried for the arm's bodies, for fixed bodies
    above ``split_min_volume_m3`` and for those one capsule fits loosely)."""
    single = _fit(_units(collision, indices), 1)
    best, best_volume = single, union_volume(single)
    hull = sum(_piece_volume(collision.geometry.geometryObjects[i].geometry) for i in indices)
    moving = collision.geometry.geometryObjects[indices[0]].parentJoint > 0
    loose = best_volume > 2.0 * hull and hull >= split_min_volume_m3 / 20  # doubled, and not a finger
    if max_capsules < 2 or not (moving or loose or hull >= split_min_volume_m3):
        return best, best_volume
    units = _units(collision, indices, split_edge_m)
    for k in range(2, max_capsules + 1):
        capsules = _fit(units, k)
        volume = union_volume(capsules)
        if volume < (1 - min_gain) * union_volume(single) and volume < best_volume:
            best, best_volume = capsules, volume
    return best, best_volume


def fit_proxies(collision: BodyCollision, max_capsules: int = 4, min_gain: float = 0.2,
                split_min_volume_m3: float = 0.005, split_edge_m: float = 0.03,
                rest_tolerance_m: float = 0.0) -> ProxySet:
    """Capsules for every body in ``collision.pairs`` and the capsule pairs (module docstring).

    The arm's bodies, fixed bodies whose pieces' hulls exceed ``split_min_volume_m3`` (5 L:
    Talos's torso, pelvis, thighs) and those above a twentieth of it that one capsule more than
    doubles (G1's chest logo), are also fitted
    with 2..``max_capsules`` capsules, their triangles subdivided to
    ``split_edge_m`` and clustered; the best is kept if it saves ``min_gain`` of the volume.
    Capsule pairs closer than ``rest_tolerance_m`` at the reference pose are left out (and
    listed in ``overlapping_at_rest``).
    """
    objects = collision.geometry.geometryObjects

    def key(i: int):  # the arm's rigid bodies; the rest of the body link by link
        j = objects[i].parentJoint
        return ("joint", j) if j > 0 else ("link", objects[i].parentFrame)

    used_keys = {key(i) for p in collision.pairs for i in (p.first, p.second)}
    groups: dict = {}
    for i in range(len(objects)):
        if key(i) in used_keys:
            groups.setdefault(key(i), []).append(i)
    proxies, bodies, body_of = [], {}, {}
    for indices in groups.values():
        name = collision.link(indices[0])
        capsules, volume = _capsules_for(collision, indices, max_capsules, min_gain, split_min_volume_m3,
                                         split_edge_m)
        joint = objects[indices[0]].parentJoint
        first = len(proxies)
        for c_index, capsule in enumerate(capsules):
            label = name if len(capsules) == 1 else f"{name}.{c_index + 1}"
            proxies.append(Proxy(label, name, joint, capsule))
        bodies[name] = BodyFit(name, joint, tuple(objects[i].name for i in indices),
                               list(range(first, len(proxies))),
                               sum(_piece_volume(objects[i].geometry) for i in indices), volume)
        for i in indices:
            body_of[i] = name
    candidate = []
    for p in collision.pairs:
        for a in bodies[body_of[p.first]].proxies:
            for b in bodies[body_of[p.second]].proxies:
                if (a, b) not in candidate:
                    candidate.append((a, b))
    result = ProxySet(collision, proxies, bodies, candidate, np.zeros(len(candidate)))
    rest = result.exact(collision.q_ref)
    keep = rest > rest_tolerance_m
    result.overlapping_at_rest = [(f"{proxies[a].name}/{proxies[b].name}", float(d))
                                  for (a, b), d, k in zip(candidate, rest, keep) if not k]
    result.pairs = [pair for pair, k in zip(candidate, keep) if k]
    result.rest_distance = rest[keep]
    return result


def _joint_frame(model: pin.Model, joint: int) -> int:
    return int(model.getFrameId(model.names[joint], pin.FrameType.JOINT))


def clearance_function(proxies: ProxySet, sym: SymbolicModel | None = None) -> tuple[casadi.Function, list[str]]:
    """``(Function q -> d, row names)``: per capsule pair ``"<capsule>/<capsule>"``, a smooth
    lower bound of its signed distance (m); add ``d(q) >= margin`` rows to a transcription."""
    model = proxies.collision.model
    sym = SymbolicModel(model) if sym is None else sym
    q = casadi.SX.sym("q", model.nq)
    placement = {}
    ends = []
    for p in proxies.proxies:
        if p.joint == 0:
            ends.append((casadi.DM(p.capsule.a), casadi.DM(p.capsule.b)))
            continue
        if p.joint not in placement:
            placement[p.joint] = sym.frame_placement(_joint_frame(model, p.joint))(q)
        pos, rot = placement[p.joint]
        ends.append(tuple(pos + casadi.mtimes(rot, casadi.DM(end)) for end in (p.capsule.a, p.capsule.b)))
    rows = []
    for a, b in proxies.pairs:
        ca, cb = proxies.proxies[a].capsule, proxies.proxies[b].capsule
        rows.append(smooth_distance(*ends[a], ca.radius, *ends[b], cb.radius, ca.length == 0, cb.length == 0))
    d = casadi.vertcat(*rows) if rows else casadi.SX(0, 1)
    return casadi.Function("body_clearance", [q], [d], ["q"], ["d"]), proxies.names
