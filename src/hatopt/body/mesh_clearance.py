"""The independent gate: coal distances on the actual collision meshes along a whole trajectory.

For every pair of :func:`hatopt.body.collision.body_collision`, the smallest *signed mesh
clearance* over samples at >= ``rate_hz`` (1 kHz by default) covering the whole motion,
its time, and the smallest of all. Nothing is shared with the optimiser's proxies.

The signed mesh clearance of a pair at one configuration:

* apart: coal's distance between the two meshes (primitives as themselves);
* overlapping: minus the largest depth of a point of one solid inside the other
  (:func:`hatopt.body.meshes.penetration_lower_bound`), a lower bound of the penetration
  depth measured on the meshes. coal alone would not do: it reports 0 for meshes whose
  surfaces cross, and a *positive* distance for a piece wholly inside another (the optimum
  of ``problems/talos_hat.yaml`` puts Talos's wrist sensor cylinder 30.7 mm deep inside the
  thigh, where coal's mesh distance says 4.7 mm apart). Inside an open mesh (most of G1's,
  half of iCub's) no depth is claimed: crossing surfaces give 0.

Speed. coal's mesh-mesh distance costs 30-750 us per pair here (Talos; ~250 us typical), so
3 s at 1 kHz on Talos's 477 pairs would take ~6 minutes; even the convex hulls' GJK at every
sample takes ~3 s. So each sample j of a pair only gets *lower bounds* of its clearance s_j
until they prove it cannot be the minimum:

* the hulls: hull signed distance <= s (hull distance <= mesh distance when apart, hull
  penetration >= mesh penetration), computed by ``pin.computeDistances`` at every
  ``coarse_stride``-th sample and by coal at any other sample on demand;
* the motion: no point of one piece moves relative to the other by more than the *travel*
  C_j - C_k between two samples (sum over the joints between them of lever arm x the
  integral of |qdot|, bounded from the sampled v and a), so any clearance or hull value at
  k bounds s_j >= value_k - |C_j - C_k|.

Pair by pair, the sample with the lowest bound is refined (hull, then mesh) until no bound is
below the best mesh value found, less 0.01 mm + 1 % of it. For a pair that stays apart the
result is then its minimum over *all* the samples to that tolerance, as if every one had
been computed on the meshes; hulls and travel only decide which samples need not be (never
the verdict). Once a pair is found inside, every sample where it might be deeper could need
its depth (the hulls overstate penetration, e.g. 90 vs 60 mm for Talos's gripper in its
torso), so the search stops after ``depth_evaluations`` more (20) of the deepest-looking
samples: the verdict "inside" is exact, the depth reported is the largest lower bound found
there, itself a lower bound of the worst penetration.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass

import coal
import numpy as np
import pinocchio as pin

from hatopt.body.collision import REVOLUTE_JOINTS, BodyCollision, Pair, bounding_sphere
from hatopt.body.meshes import hull_of, is_mesh, penetration_lower_bound, solid

# A pair's minimum is exact to within these (samples are skipped only when their bound is
# above the best value found minus the tolerance); 10 um also covers GJK/EPA's own tolerance.
_ABS_TOLERANCE_M = 1e-5
_REL_TOLERANCE = 0.01  # of the pair's clearance when positive: 0.2 mm at 20 mm


@dataclass(frozen=True)
class PairMinimum:
    """A pair's smallest signed mesh clearance over the samples (negative: inside) and when."""

    pair: Pair
    distance_m: float
    time_s: float

    @property
    def label(self) -> str:
        return self.pair.label


@dataclass
class MeshClearance:
    """:func:`mesh_clearance`'s answer, per pair in the order of ``body.pairs``."""

    per_pair: list[PairMinimum]
    minimum: PairMinimum | None  # the smallest of all (None without pairs)
    samples: int
    rate_hz: float  # the actual sampling rate (>= the requested one)
    mesh_evaluations: int  # samples x pairs computed on the meshes (the rest were bounded away)
    hull_evaluations: int  # samples x pairs whose hull distance was computed beyond the coarse pass
    seconds: float


def hull_geometry(geometry: pin.GeometryModel, pairs) -> pin.GeometryModel:
    """The same pieces with every mesh replaced by its convex hull (coal/qhull), and ``pairs``."""
    hulls = pin.GeometryModel()
    for g in geometry.geometryObjects:
        shape = hull_of(g.geometry) if is_mesh(g.geometry) else g.geometry
        hulls.addGeometryObject(pin.GeometryObject(g.name, g.parentJoint, g.parentFrame, g.placement, shape))
    for pair in pairs:
        hulls.addCollisionPair(pin.CollisionPair(pair.first, pair.second))
    return hulls


class MeshGate:
    """Signed mesh clearances of a body's pairs; build once, query many trajectories."""

    def __init__(self, body: BodyCollision, depth_evaluations: int = 20):
        self.body = body
        self.depth_evaluations = int(depth_evaluations)  # per pair, once a penetration is found
        self.model = body.model
        self.data = body.model.createData()
        self.hulls = hull_geometry(body.geometry, body.pairs)
        self.hull_data = self.hulls.createData()
        objects = body.geometry.geometryObjects
        self._shapes = [g.geometry for g in objects]
        self._solids = [solid(g.geometry) for g in objects]
        self._request = coal.DistanceRequest()
        self._result = coal.DistanceResult()
        self._hull_fns: dict = {}  # (a, b) -> coal.ComputeDistance on the hulls (it keeps raw pointers:
        # the hull shapes live in self.hulls)

    def signed(self, a: int, b: int, Ma: pin.SE3, Mb: pin.SE3, hull_value: float = -1.0) -> float:
        """Signed mesh clearance of geometries a and b placed at Ma, Mb (module docstring);
        ``hull_value`` >= 0 (their hulls apart) skips the search for points inside."""
        if hull_value < 0:  # depth first: coal's mesh distance is slowest for a piece deep inside another
            depth = penetration_lower_bound(self._solids[a], Ma, self._solids[b], Mb)
            if depth > 0:
                return -depth
        self._result.clear()
        d = coal.distance(self._shapes[a], _transform(Ma), self._shapes[b], _transform(Mb), self._request,
                          self._result)
        return float(d)  # apart; 0 when the meshes' surfaces meet (signed for primitives)

    def at(self, q) -> np.ndarray:
        """Signed mesh clearance of every pair at one configuration (every pair on the meshes)."""
        geom_data = self.body.geometry.createData()
        pin.updateGeometryPlacements(self.model, self.data, self.body.geometry, geom_data, np.asarray(q, float))
        return np.array([self.signed(p.first, p.second, geom_data.oMg[p.first], geom_data.oMg[p.second])
                         for p in self.body.pairs])

    def along(self, trajectory, rate_hz: float = 1000.0, coarse_stride: int = 10) -> MeshClearance:
        """The smallest signed mesh clearance of every pair over samples at >= ``rate_hz``."""
        if not rate_hz > 0:
            raise ValueError(f"rate_hz must be positive, got {rate_hz}")
        start = time.perf_counter()
        t0 = float(trajectory.knots[0]) if hasattr(trajectory, "knots") else 0.0
        n = max(2, math.ceil(trajectory.duration * rate_hz) + 1)
        times = t0 + np.linspace(0.0, trajectory.duration, n)
        sampled = trajectory.sample(times)
        rate = (n - 1) / trajectory.duration
        if not self.body.pairs:
            return MeshClearance([], None, n, rate, 0, 0, time.perf_counter() - start)
        qs = np.asarray(sampled["q"], float)
        coarse = np.unique(np.append(np.arange(0, n, max(1, int(coarse_stride))), n - 1))
        if "v" not in sampled or "a" not in sampled:
            coarse = np.arange(n)  # no velocities: no travel bound, hulls at every sample
        hulls = self._hulls_at(qs[coarse])
        placed = _Placements(self, qs)
        travel = self._travel(times, sampled)
        per_pair, counts = [], np.zeros(2, int)
        for p, pair in enumerate(self.body.pairs):
            best, k = self._pair_minimum(pair, placed, coarse, hulls[:, p], travel(pair), counts)
            per_pair.append(PairMinimum(pair, best, float(times[k])))
        overall = min(per_pair, key=lambda m: m.distance_m)
        return MeshClearance(per_pair, overall, n, rate, int(counts[1]), int(counts[0]),
                             time.perf_counter() - start)

    def _hulls_at(self, qs: np.ndarray) -> np.ndarray:
        """Hull signed distances (len(qs) x pairs) by ``pin.computeDistances``."""
        out = np.empty((len(qs), len(self.body.pairs)))
        results = self.hull_data.distanceResults
        for k, q in enumerate(qs):
            pin.computeDistances(self.model, self.data, self.hulls, self.hull_data, q)
            out[k] = [r.min_distance for r in results]
        return out

    def _pair_minimum(self, pair: Pair, placed, coarse, coarse_hull, travel, counts) -> tuple[float, int]:
        """Best-first refinement of one pair (module docstring): ``(minimum, sample)``."""
        n = len(placed)
        if travel is None:  # no travel bound: the hull at every sample
            if len(coarse) == n:
                lower = coarse_hull.copy()
            else:
                lower = np.array([self._hull(pair, placed, k) for k in range(n)])
                counts[0] += n
            level = np.ones(n, np.int8)
        else:
            lower = _interpolated_bound(coarse, coarse_hull, travel)
            level = np.zeros(n, np.int8)  # 0: bound only, 1: hull known, 2: mesh known
            level[coarse] = 1
        hull = np.full(n, np.nan)
        hull[level == 1] = lower[level == 1]
        best, best_k = math.inf, int(np.argmin(lower))
        inside = 0  # mesh evaluations since a penetration was found
        # the samples' bounds, inf once known on the meshes: the candidates for refinement. A new
        # value v at k raises only the bounds below v - |C_j - C_k|, and every candidate's bound is
        # >= this round's lowest, so only the samples with |C_j - C_k| < v - lowest can change:
        # a window of the (nondecreasing) travel, the same bounds as raising all n each time
        candidates = np.where(level == 2, np.inf, lower)
        while inside < self.depth_evaluations:
            k = int(candidates.argmin())
            bound = candidates[k]
            if not math.isfinite(bound):
                break
            if math.isfinite(best) and bound + _ABS_TOLERANCE_M + _REL_TOLERANCE * max(best, 0.0) >= best:
                break
            if level[k] == 0:
                value = hull[k] = self._hull(pair, placed, k)
                counts[0] += 1
                level[k] = 1
                candidates[k] = max(bound, value)
            else:
                value = self.signed(pair.first, pair.second, placed(pair.first, k), placed(pair.second, k),
                                    float(hull[k]))
                counts[1] += 1
                level[k] = 2
                candidates[k] = np.inf
                inside += best <= 0 or value <= 0
                if value < best:
                    best, best_k = value, k
            if travel is not None:
                raise_bounds(candidates, travel, k, value, bound)
        return float(best), best_k

    def _hull(self, pair: Pair, placed, k: int) -> float:
        fn = self._hull_fns.get((pair.first, pair.second))
        if fn is None:
            shapes = self.hulls.geometryObjects
            fn = self._hull_fns[pair.first, pair.second] = coal.ComputeDistance(shapes[pair.first].geometry,
                                                                                 shapes[pair.second].geometry)
        self._result.clear()
        return float(fn(placed.transform(pair.first, k), placed.transform(pair.second, k), self._request,
                        self._result))

    def _travel(self, times: np.ndarray, sampled: dict):
        """``pair -> C`` (or None): C[k] bounds how far any point of one piece of the pair can
        have moved relative to the other between the first sample and sample k."""
        if "v" not in sampled or "a" not in sampled:
            return lambda pair: None
        v, a = np.abs(np.asarray(sampled["v"], float)), np.abs(np.asarray(sampled["a"], float))
        dt = np.diff(times)[:, None]
        # |qdot| within a step <= the larger end value + the larger end |qddot| * dt / 2
        step = (np.maximum(v[1:], v[:-1]) + np.maximum(a[1:], a[:-1]) * dt / 2) * dt
        joint_travel = np.vstack([np.zeros((1, step.shape[1])), np.cumsum(step, axis=0)])
        arms = self._lever_arms()

        def travel(pair: Pair):
            levers = _relative_levers(self.model, arms, self.body.geometry, pair)
            return None if levers is None else joint_travel @ levers

        return travel

    def _lever_arms(self) -> list[dict[int, float] | None]:
        """Per piece: for each joint carrying it, a bound of the distance from that joint's
        origin to any point of the piece (None past a non-revolute joint)."""
        model, out = self.model, []
        for g in self.body.geometry.geometryObjects:
            centre, radius = bounding_sphere(g)
            arms, j, offset = {}, g.parentJoint, float(np.linalg.norm(centre) + radius)
            while j > 0 and arms is not None:
                if model.joints[j].shortname() not in REVOLUTE_JOINTS:
                    arms = None
                    break
                arms[j] = offset
                offset += float(np.linalg.norm(model.jointPlacements[j].translation))
                j = model.parents[j]
            out.append(arms)
        return out


class _Placements:
    """Every piece's placement at every sample (forward kinematics once per sample)."""

    def __init__(self, gate: MeshGate, qs: np.ndarray):
        geometry, data = gate.body.geometry, gate.model.createData()
        geom_data = geometry.createData()
        self._moving = [int(i) for i in np.flatnonzero(gate.body.moving)]
        self._rot = {i: np.empty((len(qs), 3, 3)) for i in self._moving}
        self._pos = {i: np.empty((len(qs), 3)) for i in self._moving}
        for k, q in enumerate(qs):
            pin.forwardKinematics(gate.model, data, q)
            pin.updateGeometryPlacements(gate.model, data, geometry, geom_data)
            for i in self._moving:
                M = geom_data.oMg[i]
                self._rot[i][k], self._pos[i][k] = M.rotation, M.translation
        self._fixed = {int(i): geom_data.oMg[int(i)].copy() for i in np.flatnonzero(~gate.body.moving)}
        self._fixed_transforms = {i: _transform(M) for i, M in self._fixed.items()}
        self._transforms: dict = {}  # (piece, sample) -> coal's transform, made on first use
        self._n = len(qs)

    def __len__(self) -> int:
        return self._n

    def __call__(self, i: int, k: int) -> pin.SE3:
        return self._fixed[i] if i in self._fixed else pin.SE3(self._rot[i][k], self._pos[i][k])

    def transform(self, i: int, k: int) -> coal.Transform3s:
        """Piece ``i``'s placement at sample ``k`` as coal takes it, made once (a piece of the hand
        meets every piece of the body at the same samples)."""
        made = self._fixed_transforms.get(i)
        if made is None:
            made = self._transforms.get((i, k))
        if made is None:
            made = self._transforms[i, k] = coal.Transform3s(self._rot[i][k], self._pos[i][k])
        return made


def raise_bounds(candidates: np.ndarray, travel: np.ndarray, k: int, value: float, lowest: float) -> None:
    """Raise every sample's bound to ``value - |travel_j - travel_k|`` where that is higher, in
    place, given that none of ``candidates`` is below ``lowest``: only samples with
    |travel_j - travel_k| < value - lowest can change, a window of the nondecreasing travel
    (bisection; widened a little for rounding: raising over more samples is always right)."""
    if not value > lowest:
        return
    reach = (value - lowest) * (1 + 1e-9) + 1e-12
    lo = int(travel.searchsorted(travel[k] - reach, "right"))
    hi = int(travel.searchsorted(travel[k] + reach, "left"))
    window = candidates[lo:hi]
    np.maximum(window, value - np.abs(travel[lo:hi] - travel[k]), out=window)


def _transform(M: pin.SE3) -> coal.Transform3s:
    return coal.Transform3s(M.rotation, M.translation)


def _interpolated_bound(coarse: np.ndarray, values: np.ndarray, travel: np.ndarray) -> np.ndarray:
    """At every sample, the best bound from the two coarse samples around it: v_k - |C_j - C_k|."""
    n = len(travel)
    right = np.clip(np.searchsorted(coarse, np.arange(n)), 0, len(coarse) - 1)
    left = np.clip(right - 1, 0, len(coarse) - 1)
    out = np.full(n, -np.inf)
    for side in (left, right):
        k = coarse[side]
        out = np.maximum(out, values[side] - np.abs(travel - travel[k]))
    return out


def _relative_levers(model: pin.Model, arms, geometry: pin.GeometryModel, pair: Pair) -> np.ndarray | None:
    """Per velocity index, the lever arm of the joints that move one piece relative to the
    other (those below the inner piece's joint on the outer piece's serial chain); None when
    the two are on different branches or past a non-revolute joint."""
    a, b = pair.first, pair.second
    ja, jb = geometry.geometryObjects[a].parentJoint, geometry.geometryObjects[b].parentJoint
    if arms[a] is None or arms[b] is None:
        return None
    if jb == 0 or jb in arms[a]:
        outer, inner = a, jb
    elif ja in arms[b]:
        outer, inner = b, ja
    else:
        return None
    above = set()
    while inner > 0:
        above.add(inner)
        inner = model.parents[inner]
    levers = np.zeros(model.nv)
    for j, r in arms[outer].items():
        if j not in above:
            levers[model.idx_vs[j]] = r
    return levers


def mesh_clearance(body: BodyCollision, trajectory, rate_hz: float = 1000.0) -> MeshClearance:
    """The smallest signed mesh clearance of every pair of ``body`` along ``trajectory``
    (anything with ``sample(t) -> {"q", "v", "a"}`` arrays (len(t), n) and ``duration``;
    ``knots[0]`` is the start time when present), sampled uniformly at >= ``rate_hz``.
    Without "v" and "a" every sample gets its hull distance (slower, same answer)."""
    return MeshGate(body).along(trajectory, rate_hz)


def clearance_verdicts(result: MeshClearance, margin_m: float = 0.0) -> list[str]:
    """One line per pair closer than ``margin_m`` (closest first), e.g.
    ``"clearance: arm_left_7_link vs torso_2_link 12.3 mm inside at 1.234 s"``; empty if none.
    A pair whose ``required_m`` is negative (the crown's inside on the head it is put on) may be
    that deep inside instead."""
    def required(m: PairMinimum) -> float:
        return m.pair.required_m if m.pair.required_m < 0 else margin_m

    lines = []
    for m in sorted(result.per_pair, key=lambda m: m.distance_m - required(m)):
        if m.distance_m >= required(m):
            break
        if m.distance_m < 0:
            what = f"{-m.distance_m * 1e3:.1f} mm inside"
            if required(m) < 0:
                what += f", deeper than the {-required(m) * 1e3:g} mm allowed"
        elif m.distance_m == 0:
            what = "meshes intersect"
        else:
            what = f"{m.distance_m * 1e3:.1f} mm apart, below the {margin_m * 1e3:.0f} mm margin"
        lines.append(f"clearance: {m.label} {what} at {m.time_s:.3f} s")
    return lines
