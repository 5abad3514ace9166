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
from pathlib import Path

import casadi
import numpy as np
import pinocchio as pin

from hatopt.model.symbolic import SymbolicModel
from hatopt.body.capsules import (Capsule, capsule_distance, contains, fit_capsule, segment_distance,
                                  segment_pair_distances, smooth_distance)
from hatopt.body.collision import REVOLUTE_JOINTS, BodyCollision, _set_pairs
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


@dataclass(frozen=True)
class JointRange:
    """A joint kept within [lower, upper] (rad) so that mesh pairs the capsules cannot keep apart
    stay apart (see :func:`_joint_ranges`): the rows ``q - lower`` and ``upper - q``."""

    joint: int  # index into q of the reduced model
    name: str
    lower: float
    upper: float
    pairs: tuple[str, ...]  # the mesh pairs it keeps apart
    margin_m: float  # the grid's Lipschitz margin the distances were checked against


@dataclass
class ProxySet:
    """The capsules of a cut-out arm's body pairs and the capsule pairs to keep apart."""

    collision: BodyCollision
    proxies: list[Proxy]
    bodies: dict[str, BodyFit]
    pairs: list[tuple[int, int]]  # proxy indices, the moving one first
    rest_distance: np.ndarray  # exact capsule distance at the reference pose, per pair
    overlapping_at_rest: list[tuple[str, float]] = field(default_factory=list)  # left out
    joint_ranges: list[JointRange] = field(default_factory=list)  # for the mesh pairs those leave uncovered
    uncovered: list[str] = field(default_factory=list)  # mesh pairs neither capsules nor a range keep apart

    @property
    def names(self) -> list[str]:
        """Row names: the capsule pairs', then two per joint range."""
        return [f"{self.proxies[a].name}/{self.proxies[b].name}" for a, b in self.pairs] + [
            f"range:{r.name}:{side}" for r in self.joint_ranges for side in ("lower", "upper")]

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

    def distances(self, q) -> np.ndarray:
        """The same signed distances as :meth:`exact`, all pairs at once (``capsules.segment_pair_distances``)."""
        world = self.placed(q)
        if not self.pairs:
            return np.zeros(0)
        first, second = ([world[i] for i in side] for side in zip(*self.pairs))
        ends = [np.array([getattr(c, end) for c in side]) for side in (first, second) for end in ("a", "b")]
        radii = np.array([c.radius for c in first]) + np.array([c.radius for c in second])
        return segment_pair_distances(*ends) - radii

    def summary(self) -> list[str]:
        lines = []
        for fit in self.bodies.values():
            lines.append(f"{fit.name}: {len(fit.proxies)} capsule(s) for {len(fit.pieces)} piece(s), "
                         f"{fit.proxy_volume * 1e3:.2f} L vs hulls {fit.hull_volume * 1e3:.2f} L "
                         f"(+{fit.excess * 100:.0f} %)")
        lines.append(f"capsule pairs: {len(self.pairs)}; overlapping at rest (left out): "
                     + (", ".join(f"{n} ({d * 1e3:.1f} mm)" for n, d in self.overlapping_at_rest) or "none"))
        for r in self.joint_ranges:
            lines.append(f"{r.name} kept within [{np.degrees(r.lower):.1f}, {np.degrees(r.upper):.1f}] deg for "
                         f"{', '.join(r.pairs)} (mesh distances on a grid, {r.margin_m * 1e3:.1f} mm margin)")
        if self.uncovered:
            lines.append("mesh pairs left to the gate alone: " + ", ".join(self.uncovered))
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


def _covered(collision: BodyCollision, index: int, capsules: list[Capsule], edge_m: float) -> bool:
    """Piece ``index`` lies inside the union of ``capsules`` (its joint's frame): every piece of
    its triangles subdivided to ``edge_m`` inside one capsule (a primitive: all its balls)."""
    if not capsules:
        return False
    units = _units(collision, [index], edge_m)
    if len(units.primitives):
        centres, radii = units.primitives[0]
        return any(contains(c, centres, radii, tol=1e-9) for c in capsules)
    triangles = units.triangles.reshape(-1, 3)
    inside = np.array([segment_distance(triangles, c.a, c.b) <= c.radius + 1e-9 for c in capsules])
    return bool(inside.reshape(len(capsules), -1, 3).all(axis=2).any(axis=0).all())


COARSE = 8  # the joint-range grid is first computed at every 8th point (see _joint_ranges)


def _cached(name: str, key_parts: list, compute, to_json, from_json):
    """``compute()``, kept as JSON in the compile cache's folder under ``name`` and a hash of
    ``key_parts`` (JSON-able; bytes hashed as they are): read back through ``from_json`` when
    there, written through ``to_json`` (atomically) when not. A cache that cannot be read or
    written is only not used."""
    import hashlib
    import json
    import os

    from hatopt.planners.compiled import cache_dir

    digest = hashlib.sha256()
    for part in key_parts:
        digest.update(part if isinstance(part, bytes) else json.dumps(part).encode())
    path = cache_dir() / f"{name}_{digest.hexdigest()[:24]}.json"
    try:
        return from_json(json.loads(path.read_text()))
    except (OSError, ValueError, KeyError, TypeError):
        pass
    value = compute()
    try:
        path.parent.mkdir(parents=True, exist_ok=True)
        temporary = path.with_suffix(f".{os.getpid()}.tmp")
        temporary.write_text(json.dumps(to_json(value)))
        os.replace(temporary, path)
    except OSError:
        pass
    return value


def _cached_joint_ranges(collision: BodyCollision, pairs: list, step_rad: float, anchors=()
                         ) -> tuple[list[JointRange], list[str]]:
    """:func:`_joint_ranges`, cached (:func:`_cached`) by what it depends on (the robot, the arm,
    the pairs, the limits, the reference pose and the step): the grid costs ~15 s on Talos."""
    model = collision.model
    key = [collision.robot, list(collision.joints), [p.names for p in pairs], step_rad,
           np.round(collision.q_ref, 12).tolist(), np.round(model.lowerPositionLimit, 12).tolist(),
           np.round(model.upperPositionLimit, 12).tolist(), 1, [np.round(a, 9).tolist() for a in anchors]]
    return _cached("joint_ranges", [key], lambda: _joint_ranges(collision, pairs, step_rad, anchors=anchors),
                   lambda value: {"ranges": [r.__dict__ | {"pairs": list(r.pairs)} for r in value[0]],
                                  "uncovered": value[1]},
                   lambda stored: ([JointRange(r["joint"], r["name"], r["lower"], r["upper"], tuple(r["pairs"]),
                                               r["margin_m"]) for r in stored["ranges"]], list(stored["uncovered"])))


@functools.cache
def _fitting_code() -> bytes:
    """The source of the fitting code (this module, ``capsules`` and ``meshes``), read once."""
    from hatopt.body import capsules as capsules_module, meshes as meshes_module

    return b"".join(Path(m.__file__).read_bytes() for m in (capsules_module, meshes_module)) + Path(__file__).read_bytes()


def _cached_capsules_for(collision: BodyCollision, indices, *options) -> tuple[list[Capsule], float]:
    """:func:`_capsules_for`, cached (:func:`_cached`) by the pieces (their enclosing points and
    placements, moving or fixed), the options and the fitting code itself (:func:`_fitting_code`):
    the fits cost ~17 s on Talos."""
    objects = collision.geometry.geometryObjects
    key = [_fitting_code(), list(options)]
    for i in indices:
        centres, radii, triangles = enclosing_points(objects[i].geometry)
        key += [np.ascontiguousarray(a, float).tobytes() for a in (centres, radii, objects[i].placement.homogeneous)]
        key += [np.ascontiguousarray(triangles if triangles is not None else [], int).tobytes(),
                int(objects[i].parentJoint > 0)]
    return _cached("capsules", key, lambda: _capsules_for(collision, indices, *options),
                   lambda value: {"capsules": [[c.a.tolist(), c.b.tolist(), c.radius] for c in value[0]],
                                  "volume": value[1]},
                   lambda stored: ([Capsule(np.array(a, float), np.array(b, float), float(r))
                                    for a, b, r in stored["capsules"]], float(stored["volume"])))


def _joint_ranges(collision: BodyCollision, pairs: list, step_rad: float, max_joints: int = 2,
                  anchors=()) -> tuple[list[JointRange], list[str]]:
    """Joint ranges that keep the moving/moving mesh ``pairs`` apart, and the pairs none can.

    Between two pieces of the arm the relative pose depends only on the joints between them; with
    at most ``max_joints`` of them (the forearm and the wrist sensor: the two wrist joints) coal's
    mesh distance is computed on a grid over their whole ranges, spacing ``step_rad``. A change of
    joint j by Δ moves a point of the outer piece by at most |Δ| R_j (R_j: its distance bound
    from joint j's origin), so every configuration within the grid's cells is at least the
    nearest grid point's distance minus ``margin`` = Σ_j step/2 · R_j. The joints are kept in a box
    of the grid around the reference pose where the distance exceeds the margin at every grid
    point, grown one step at a time on each side in turn for as long as it stays clear. With
    ``anchors`` (configurations the motion must reach: its start, its goal), the box starts as
    the smallest one holding them and the reference pose, when that box is clear."""
    model, geometry = collision.model, collision.geometry
    objects = geometry.geometryObjects
    groups: dict = {}
    for p in pairs:
        ja, jb = sorted((objects[p.first].parentJoint, objects[p.second].parentJoint))
        groups.setdefault((ja, jb), []).append(p)
    ranges, uncovered = [], []
    data, geometry_data = model.createData(), None
    try:
        for (ja, jb), group in groups.items():
            chain, j = [], jb
            while j > ja:
                chain.append(j)
                j = model.parents[j]
            chain = chain[::-1]
            labels = tuple(p.label for p in group)
            if j != ja or ja == 0 or len(chain) > max_joints or any(
                    model.joints[k].shortname() not in REVOLUTE_JOINTS or model.nqs[k] != 1 for k in chain):
                uncovered += labels
                continue
            extent = 0.0
            for p in group:
                far = p.second if objects[p.second].parentJoint == jb else p.first
                centres, radii, _ = enclosing_points(objects[far].geometry)
                centres = centres @ objects[far].placement.rotation.T + objects[far].placement.translation
                extent = max(extent, float(np.max(np.linalg.norm(centres, axis=1) + radii)))
            reach = [sum(float(np.linalg.norm(model.jointPlacements[k].translation)) for k in chain[i + 1:]) + extent
                     for i in range(len(chain))]
            margin = sum(step_rad / 2 * r for r in reach)
            index = [model.idx_qs[k] for k in chain]
            grids = [np.linspace(model.lowerPositionLimit[i], model.upperPositionLimit[i],
                                 int(np.ceil((model.upperPositionLimit[i] - model.lowerPositionLimit[i]) / step_rad)) + 1)
                     for i in index]
            _set_pairs(geometry, [(p.first, p.second) for p in group])
            geometry_data = geometry.createData()
            q = np.array(collision.q_ref, float)

            def distance_at(cell) -> float:
                for i, g, k in zip(index, grids, cell):
                    q[i] = g[k]
                pin.computeDistances(model, data, geometry, geometry_data, q)
                return min(r.min_distance for r in geometry_data.distanceResults)

            # every COARSE-th grid point first; a point within a coarse cell of one is clear without
            # computing when that point's distance, less the most the pieces move in between, is
            coarse = {}
            for cell in np.ndindex(*[len(g[::COARSE]) for g in grids]):
                coarse[cell] = distance_at(tuple(k * COARSE for k in cell))
            clear = np.empty([len(g) for g in grids], bool)
            for cell in np.ndindex(*clear.shape):
                near = tuple(min(int(round(k / COARSE)), len(g[::COARSE]) - 1) for k, g in zip(cell, grids))
                moved = sum(abs(g[k] - g[c * COARSE]) * r for k, c, g, r in zip(cell, near, grids, reach))
                clear[cell] = coarse[near] - moved > margin or distance_at(cell) > margin
            lo = [int(np.argmin(np.abs(g - collision.q_ref[i]))) for i, g in zip(index, grids)]
            hi = list(lo)
            if not clear[tuple(lo)]:
                uncovered += labels
                continue
            if anchors:  # start from the box around the reference pose and the anchors, if it is clear
                cells = [[int(np.argmin(np.abs(g - a[i]))) for i, g in zip(index, grids)] for a in anchors]
                box_lo = [min([lo[k]] + [c[k] for c in cells]) for k in range(len(grids))]
                box_hi = [max([hi[k]] + [c[k] for c in cells]) for k in range(len(grids))]
                if clear[tuple(slice(a, b + 1) for a, b in zip(box_lo, box_hi))].all():
                    lo, hi = box_lo, box_hi
            growing = True
            while growing:  # grow the box one grid step at a time, each side in turn, while all of it is clear
                growing = False
                for axis in range(len(grids)):
                    for side in (-1, 1):
                        edge = (lo if side < 0 else hi)[axis] + side
                        if not 0 <= edge < len(grids[axis]):
                            continue
                        slab = tuple(slice(edge, edge + 1) if k == axis else slice(lo[k], hi[k] + 1)
                                     for k in range(len(grids)))
                        if clear[slab].all():
                            (lo if side < 0 else hi)[axis] = edge
                            growing = True
            for axis, (i, g) in enumerate(zip(index, grids)):
                if lo[axis] > 0 or hi[axis] < len(g) - 1:
                    ranges.append(JointRange(int(i), model.names[chain[axis]], float(g[lo[axis]]), float(g[hi[axis]]),
                                             labels, margin))
    finally:
        _set_pairs(geometry, collision.pairs)  # the gate's pairs, as body_collision left them
    return ranges, uncovered


def fit_proxies(collision: BodyCollision, max_capsules: int = 4, min_gain: float = 0.2,
                split_min_volume_m3: float = 0.005, split_edge_m: float = 0.03,
                rest_tolerance_m: float = 0.0, range_step_rad: float = 0.02, anchors=()) -> ProxySet:
    """Capsules for every body in ``collision.pairs`` and the capsule pairs (module docstring).

    The arm's bodies, fixed bodies whose pieces' hulls exceed ``split_min_volume_m3`` (5 L:
    Talos's torso, pelvis, thighs) and those above a twentieth of it that one capsule more than
    doubles (G1's chest logo), are also fitted
    with 2..``max_capsules`` capsules, their triangles subdivided to
    ``split_edge_m`` and clustered; the best is kept if it saves ``min_gain`` of the volume.
    Capsule pairs closer than ``rest_tolerance_m`` at the reference pose are left out (and
    listed in ``overlapping_at_rest``). A mesh pair of the arm that the remaining capsule pairs
    do not cover (one piece inside capsules whose pairs with all of the other body's are kept)
    is kept apart by a joint range instead where its pieces are at most two joints apart
    (:func:`_joint_ranges`, grid spacing ``range_step_rad``, holding the ``anchors``
    configurations where it can); the others are listed in ``uncovered`` (the gate alone judges them).
    """
    objects = collision.geometry.geometryObjects

    def key(i: int):  # the arm's rigid bodies; the rest of the body link by link; the hat: crown, brim
        if i in collision.hat:
            return ("hat", hat_body(objects[i].name))
        j = objects[i].parentJoint
        return ("joint", j) if j > 0 else ("link", objects[i].parentFrame)

    used_keys = {key(i) for p in collision.pairs for i in (p.first, p.second)}
    groups: dict = {}
    for i in range(len(objects)):
        if key(i) in used_keys:
            groups.setdefault(key(i), []).append(i)
    proxies, bodies, body_of = [], {}, {}
    for group, indices in groups.items():
        if group[0] == "hat":
            name, capsules = group[1], _hat_capsules(collision, group[1])
            volume = sum(c.volume for c in capsules)
        else:
            name = collision.link(indices[0])
            capsules, volume = _cached_capsules_for(collision, indices, max_capsules, min_gain, split_min_volume_m3,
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
    candidate = list(dict.fromkeys((a, b) for p in collision.pairs for a in bodies[body_of[p.first]].proxies
                                   for b in bodies[body_of[p.second]].proxies))  # in order, once each
    result = ProxySet(collision, proxies, bodies, candidate, np.zeros(len(candidate)))
    rest = result.distances(collision.q_ref)
    keep = rest > rest_tolerance_m
    result.overlapping_at_rest = [(f"{proxies[a].name}/{proxies[b].name}", float(d))
                                  for (a, b), d, k in zip(candidate, rest, keep) if not k]
    result.pairs = [pair for pair, k in zip(candidate, keep) if k]
    result.rest_distance = rest[keep]
    kept = set(result.pairs)
    left_out = {(proxies[a].body, proxies[b].body) for (a, b), k in zip(candidate, keep) if not k}
    open_pairs = []
    for p in collision.pairs:
        A, B = bodies[body_of[p.first]], bodies[body_of[p.second]]
        if (A.name, B.name) not in left_out:
            continue
        safe_b = [proxies[b].capsule for b in B.proxies if all((a, b) in kept for a in A.proxies)]
        safe_a = [proxies[a].capsule for a in A.proxies if all((a, b) in kept for b in B.proxies)]
        if not (_covered(collision, p.second, safe_b, split_edge_m) or _covered(collision, p.first, safe_a, split_edge_m)):
            open_pairs.append(p)
    moving = [p for p in open_pairs if p.kind == "moving/moving"]
    result.joint_ranges, result.uncovered = _cached_joint_ranges(collision, moving, range_step_rad, tuple(anchors))
    result.uncovered += [p.label for p in open_pairs if p.kind != "moving/moving"]
    return result


def hat_body(piece: str) -> str:
    """The proxy body of a hat piece (``hat/brim`` -> ``hat_brim``; the crown's pieces -> ``hat_crown``)."""
    return "hat_brim" if piece.endswith("brim") else "hat_crown"


def _hat_capsules(collision: BodyCollision, body: str) -> list[Capsule]:
    """The hat's capsules (``body.hat_shape.hat_capsules``, every point of the hat inside) in the
    frame of the joint that carries the gripper."""
    from hatopt.body.hat_shape import PREFIX, hat_capsules
    from hatopt.model.robots import GRIPPER_FRAME

    model = collision.model
    M = model.frames[model.getFrameId(GRIPPER_FRAME)].placement
    capsules = hat_capsules(collision.hat_section)[PREFIX + body.removeprefix("hat_")]
    return [c.transformed(M.rotation, M.translation) for c in capsules]


def _joint_frame(model: pin.Model, joint: int) -> int:
    return int(model.getFrameId(model.names[joint], pin.FrameType.JOINT))


@functools.cache
def _pair_distance(sphere_a: bool, sphere_b: bool) -> casadi.Function:
    """:func:`smooth_distance` of two capsules given as (a, b, radius of each, world frame: 14
    numbers) as one SX Function: called on each pair's symbolic ends, it is inlined in C++ rather
    than rebuilt operation by operation in Python (19 s for Talos's 4570 pairs, now ~1 s)."""
    x = casadi.SX.sym("capsules", 14)
    d = smooth_distance(x[0:3], x[3:6], x[6], x[7:10], x[10:13], x[13], sphere_a, sphere_b)
    return casadi.Function("pair_distance", [x], [d])


def clearance_kernels(proxies: ProxySet, sym: SymbolicModel | None = None):
    """The capsule-pair rows of :func:`clearance_function` (its first ``len(proxies.pairs)`` rows)
    as ``planners.row_kernels.RowKernels``: one function of (q, the pair's capsules: ends a, b
    and radius of each, 14 numbers; a moving capsule's ends in its joint's frame) per kind of
    pair (the two joints, which capsules are spheres)."""
    from hatopt.planners.row_kernels import RowKernels

    model = proxies.collision.model
    sym = SymbolicModel(model) if sym is None else sym
    kinds: dict = {}
    kind, params = [], []
    for a, b in proxies.pairs:
        pa, pb = proxies.proxies[a], proxies.proxies[b]
        key = (pa.joint, pb.joint, pa.capsule.length == 0, pb.capsule.length == 0)
        kind.append(kinds.setdefault(key, len(kinds)))
        params.append(np.concatenate([pa.capsule.a, pa.capsule.b, [pa.capsule.radius],
                                      pb.capsule.a, pb.capsule.b, [pb.capsule.radius]]))
    functions = []
    for joint_a, joint_b, sphere_a, sphere_b in kinds:
        q, p = casadi.SX.sym("q", model.nq), casadi.SX.sym("p", 14)
        ends = []
        for joint, offset in ((joint_a, 0), (joint_b, 7)):
            local = (p[offset : offset + 3], p[offset + 3 : offset + 6])
            if joint == 0:
                ends.append(local)
            else:
                pos, rot = sym.frame_placement(_joint_frame(model, joint))(q)
                ends.append(tuple(pos + casadi.mtimes(rot, end) for end in local))
        d = _pair_distance(sphere_a, sphere_b)(casadi.vertcat(*ends[0], p[6], *ends[1], p[13]))
        functions.append(casadi.Function(f"pair_{joint_a}_{joint_b}", [q, p], [d], ["q", "p"], ["d"]))
    return RowKernels(tuple(functions), np.array(kind, int), np.array(params, float).T.reshape(14, len(kind)))


def clearance_function(proxies: ProxySet, sym: SymbolicModel | None = None) -> tuple[casadi.Function, list[str]]:
    """``(Function q -> d, row names)``: per capsule pair ``"<capsule>/<capsule>"``, a smooth
    lower bound of its signed distance (m), then per joint range its two sides (rad); add
    ``d(q) >= margin`` rows to a transcription."""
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
        distance = _pair_distance(ca.length == 0, cb.length == 0)
        rows.append(distance(casadi.vertcat(*ends[a], ca.radius, *ends[b], cb.radius)))
    for r in proxies.joint_ranges:  # rad, against the same lower bound: a little inside the range
        rows += [q[r.joint] - r.lower, r.upper - q[r.joint]]
    d = casadi.vertcat(*rows) if rows else casadi.SX(0, 1)
    return casadi.Function("body_clearance", [q], [d], ["q"], ["d"]), proxies.names
