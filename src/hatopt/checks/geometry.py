"""The hat must never hit the head: clearance between the moving arm and hat and fixed obstacles.

Two independent computations of the same quantity, the signed distance (negative when
penetrating) between every *moving body* and every *obstacle* of a :class:`Scene`:

* :func:`clearance_constraints` — smooth CasADi expressions g(q) for the optimiser's path
  constraints, built so that **g(q) >= 0 implies a true clearance >= margin** for every pair;
* :func:`coal_clearance` / :func:`min_clearance_along` — the verification: coal (hpp-fcl)
  distances between extruded 3-D shapes placed by Pinocchio's forward kinematics, sampled
  along a whole trajectory. Nothing is shared with the smooth side except the dimensions.

Geometry (world xy-plane, the arm's plane of motion): obstacles are circles, boxes and
capsules; the moving bodies (:func:`moving_bodies`) are the links (capsules), the brim and
the crown (boxes). Every body and obstacle is a *rounded box* (:class:`Body`), so that one
smooth point-to-body bound serves every pair.

Proof of the guarantee, the cover argument and the coal pitfalls: docs/clearance.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import lru_cache
from typing import TYPE_CHECKING

import casadi
import coal
import numpy as np
import pinocchio as pin

from hatopt.problem.hat import CONTACT_PARTS, HULL_PARTS
from hatopt.problem.obstacles import Box, Circle, Scene

if TYPE_CHECKING:  # the hat's dimensions come from the problem file; only its type is needed here
    from hatopt.problem.schema import Hat
from hatopt.model.robots import GRIPPER_FRAME, is_planar_z, link_lengths

SMOOTHING_M = 1e-4  # eps of the smooth lower bounds (see docs/clearance.md)
COVER_MARGIN_FLOOR_M = 0.01  # interior samples are spaced as if the margin were at least this
COVER_GRID_M = 5e-4  # grid of the numerical cover check



# ----------------------------------------------------------------------------- bodies


@dataclass(frozen=True)
class Body:
    """A rounded box: half-sizes ``hx >= hy >= 0`` dilated by ``radius``, in its own frame.

    The frame sits at ``pose = (x, y, angle)`` in ``frame`` (a model frame; ``None`` for the
    world, i.e. a fixed obstacle). The body's long axis, its centre line, is the frame's x.
    ``shares_start``: the centre line's first point is the previous body's last (link i+1
    starts where link i ends), so its sample is not repeated.
    """

    name: str
    frame: str | None
    pose: tuple[float, float, float]
    hx: float
    hy: float
    radius: float
    shares_start: bool = False

    @property
    def kind(self) -> str:
        if self.hx == 0 and self.hy == 0:
            return "disc"
        return "segment" if self.hy == 0 else "box"

    def vertices(self) -> list[tuple[float, float]]:
        """Vertices of the core (before rounding) in the body frame."""
        if self.kind == "disc":
            return [(0.0, 0.0)]
        if self.kind == "segment":
            return [(-self.hx, 0.0), (self.hx, 0.0)]
        hx, hy = self.hx, self.hy
        return [(-hx, -hy), (hx, -hy), (hx, hy), (-hx, hy)]

    def vertex_label(self) -> str:
        return {"disc": "centre", "segment": "end", "box": "corner"}[self.kind]


def _rounded_box(name, frame, x, y, angle, half_a, half_b, radius, shares_start=False) -> Body:
    """A Body with its long axis along x (swapping the half-sizes and turning by 90 deg if needed)."""
    if half_b > half_a:
        half_a, half_b, angle = half_b, half_a, angle + math.pi / 2
    return Body(name, frame, (float(x), float(y), float(angle)), float(half_a), float(half_b), float(radius),
                shares_start)


def _hat_bodies(parts) -> list[Body]:
    return [_rounded_box(p.name, GRIPPER_FRAME, *p.centre, 0.0, *p.half_sizes, 0.0) for p in parts]


def moving_bodies(model: pin.Model, scene: Scene, hat: Hat | None, hull: bool = False) -> list[Body]:
    """The robot's moving parts: ``link1``..``linkN`` (capsules), then the hat's parts.

    Link i rides on frame ``link{i}`` (at joint i, x along the link); the hat's parts on the
    ``gripper`` frame (``problem.hat.HatSection.parts``: ``brim`` and ``crown`` for a solid crown;
    the brim either side of the opening, the crown's walls and top, outer and inner halves, for a
    hollow one). ``hull=True``: the hat as two rectangles containing it (``HatSection.hull``).
    ``hat=None`` gives the links only.
    """
    lengths = link_lengths(model)
    rho = scene.link_radius_m
    bodies = [_rounded_box(f"link{i + 1}", f"link{i + 1}", length / 2, 0.0, 0.0, length / 2, 0.0, rho,
                           shares_start=i > 0)
              for i, length in enumerate(lengths)]
    if hat is not None:
        section = hat.section(scene.brim_thickness_m)
        bodies += _hat_bodies(section.hull() if hull else section.parts())
    return bodies


CONTACT_PENETRATION_M = 1e-3  # the crown's inside may press this far into the head it rests on


def required_clearance(body: str, obstacle: str, scene: Scene, target: str | None) -> float:
    """The clearance the pair must keep (m; negative: a penetration allowed).

    Every pair keeps ``scene.margin_m``, except against the obstacle the hat is put on
    (``target``, ``goal.place_on``): there the crown's inside (``problem.hat.CONTACT_PARTS``) may
    touch it, up to :data:`CONTACT_PENETRATION_M`, and the hat's other parts (brim, the crown's
    outside) must clear it (>= 0, they rest millimetres from it). The links keep the margin.
    """
    if target is None or obstacle != target or body.startswith("link") or body in HULL_PARTS:
        return scene.margin_m
    return -CONTACT_PENETRATION_M if body in CONTACT_PARTS else 0.0


def obstacle_bodies(scene: Scene) -> list[Body]:
    """The scene's obstacles as fixed Bodies (world frame)."""
    out = []
    for name, shape in scene.obstacles.items():
        if isinstance(shape, Circle):
            out.append(Body(name, None, (*map(float, shape.center_m), 0.0), 0.0, 0.0, float(shape.radius_m)))
        elif isinstance(shape, Box):
            out.append(_rounded_box(name, None, *shape.center_m, math.radians(shape.angle_deg),
                                    shape.size_m[0] / 2, shape.size_m[1] / 2, 0.0))
        else:
            a, b = np.asarray(shape.a_m, float), np.asarray(shape.b_m, float)
            mid, d = (a + b) / 2, b - a
            out.append(_rounded_box(name, None, mid[0], mid[1], math.atan2(d[1], d[0]), np.linalg.norm(d) / 2, 0.0,
                                    shape.radius_m))
    return out


def _rot2(angle: float) -> np.ndarray:
    c, s = math.cos(angle), math.sin(angle)
    return np.array([[c, -s], [s, c]])


# ----------------------------------------------------------------------------- smooth bounds


def _eps2() -> float:
    return SMOOTHING_M**2


def _abs_below(x):
    """x^2 / sqrt(x^2 + eps^2) <= |x|, off by < 0.3 eps (and ~eps^2 / 2|x| far from 0)."""
    return x * x / casadi.sqrt(x * x + _eps2())


def _max_below(a, b):
    """A smooth lower bound of max(a, b), off by < 0.15 eps."""
    return 0.5 * (a + b + _abs_below(a - b))


def _min0_below(a):
    """A smooth lower bound of min(a, 0), off by <= eps / 2 (and ~eps^2 / 4|a| far from 0)."""
    return 0.5 * (a - casadi.sqrt(a * a + _eps2()))


def _relu2(s):
    """tau(s): relu(s)^2 - eps^2/4 < tau(s) <= relu(s)^2 for s >= 0, 0 <= tau(s) < eps^2/4 for s < 0."""
    return 0.5 * s * s * (1 + s / casadi.sqrt(s * s + _eps2()))


def sd_lower_bound(x, y, hx: float, hy: float, radius: float, positive: tuple[bool, bool] | None = None):
    """Smooth lower bound of the signed distance from the point (x, y) (in the body's frame) to
    the rounded box (hx, hy, radius). CasADi expressions or floats; proof: docs/clearance.md.
    ``positive``: whether hx and hy are > 0, when they are symbols (``planners.planar_kernels``)."""
    d2 = 0.0
    correction = 0.0
    positive = (hx > 0, hy > 0) if positive is None else positive
    for s, h, h_positive in ((x, hx, positive[0]), (y, hy, positive[1])):
        if h_positive:
            d2 = d2 + _relu2(s - h) + _relu2(-s - h)
            correction += _eps2() / 2
        else:
            d2 = d2 + s * s
    d2 = d2 - correction
    out = d2 / casadi.sqrt(d2 + correction + _eps2())
    if positive[0] and positive[1]:  # a box has an inside; capsules and discs have min(M, 0) = 0 exactly
        out = out + _min0_below(_max_below(_abs_below(x) - hx, _abs_below(y) - hy))
    return out - radius


def sd_exact(points: np.ndarray, hx: float, hy: float, radius: float) -> np.ndarray:
    """Exact signed distance from points (k, 2) in the body frame to the rounded box (numpy)."""
    p = np.atleast_2d(points)
    a, b = np.abs(p[:, 0]) - hx, np.abs(p[:, 1]) - hy
    return np.hypot(np.maximum(a, 0), np.maximum(b, 0)) + np.minimum(np.maximum(a, b), 0) - radius


# ----------------------------------------------------------------------------- interior samples


def _grid(hx, hy, rho, step, within):
    """Grid points of spacing <= step over the body's bounding box, kept if within ``within`` of it."""
    xs = np.linspace(-hx - rho, hx + rho, max(2, math.ceil(2 * (hx + rho) / step) + 1))
    ys = np.linspace(-hy - rho, hy + rho, max(2, math.ceil(2 * (hy + rho) / step) + 1))
    pts = np.stack(np.meshgrid(xs, ys, indexing="ij"), -1).reshape(-1, 2)
    return pts[sd_exact(pts, hx, hy, rho) <= within]


def _all_in_discs(pts, centres, radii) -> bool:
    for chunk in range(0, len(pts), 8192):
        p = pts[chunk:chunk + 8192]
        gap = np.sqrt(((p[:, None, :] - centres[None]) ** 2).sum(-1)) - radii[None]
        if not (gap.min(axis=1) <= 0).all():
            return False
    return True


def _covered(body_dims, centres, radii, grid) -> bool:
    """True when the discs (centres, radii) cover the rounded box ``body_dims = (hx, hy, rho)``.

    Every point of the body is within h = grid/sqrt(2) of a grid point that is itself within
    h of the body; requiring all those grid points inside the discs shrunk by h makes the check
    a proof, not a sample. A coarse grid (a necessary condition) rejects most candidates first.
    """
    hx, hy, rho = body_dims
    centres, radii = np.asarray(centres, float).reshape(-1, 2), np.asarray(radii, float)
    if not _all_in_discs(_grid(hx, hy, rho, 8 * grid, 0.0), centres, radii):
        return False
    h = grid / math.sqrt(2)
    keep = radii > h
    return _all_in_discs(_grid(hx, hy, rho, grid, h), centres[keep], radii[keep] - h)


MAX_SAMPLES = 400  # per body; more means a margin far too small for the body's size


@lru_cache(maxsize=256)
def interior_samples(hx: float, hy: float, radius: float, margin: float) -> tuple[tuple[float, float, float], ...]:
    """Points ``(x_j, y_j, d_j)`` inside a body (its frame) for the overlap argument.

    d_j is the radius of the largest disc about the point inside the body. The points are the
    fewest on evenly spaced rows (the centre line first, then 2, 3, ... rows) such that the
    discs of radius d_j + max(margin, floor) about them, with the discs of radius
    ``radius + max(margin, floor)`` about the core's vertices, cover the whole body (verified
    by :func:`_covered`). A segment's points include its ends (they are its vertices); a box's
    rows stop short of its ends (the corners are the vertices).
    """
    reach = max(margin, COVER_MARGIN_FLOOR_M)
    body = Body("", None, (0.0, 0.0, 0.0), hx, hy, radius)
    if body.kind == "disc":
        return ((0.0, 0.0, radius),)
    grid = min(COVER_GRID_M, reach / 10)
    vertex_discs = [] if body.kind == "segment" else [(v, radius + reach) for v in body.vertices()]
    best = None
    for rows in range(1, 1 + (1 if body.kind == "segment" else 16)):
        ys = [0.0] if rows == 1 else [-hy + (2 * k + 1) * hy / rows for k in range(rows)]
        thick = radius + hy / rows
        n0 = max(1, math.ceil(2 * hx / (2 * math.sqrt((thick + reach) ** 2 - thick**2))))
        for n in range(n0, 2 * n0 + 4):  # (if these do not cover, more rows are needed)
            xs = -hx + 2 * hx * np.arange(n + 1) / n
            if body.kind == "box":
                xs = xs[1:-1]
            count = len(xs) * rows
            if count > MAX_SAMPLES or (best is not None and count >= len(best)):
                break
            samples = [(float(x), float(y), float(radius + min(hx - abs(x), hy - abs(y)) if body.kind == "box"
                                                  else radius))
                       for y in ys for x in xs]
            discs = [((x, y), d + reach) for x, y, d in samples] + vertex_discs
            if _covered((hx, hy, radius), [c for c, _ in discs], [r for _, r in discs], grid):
                best = samples
                break
    if best is None:
        raise ValueError(f"a body of half-sizes {hx:g} x {hy:g} m needs more than {MAX_SAMPLES} interior "
                         f"samples for margin {margin:g} m")
    return tuple(best)


# ----------------------------------------------------------------------------- smooth constraints


class _Placed:
    """A body's pose in the world plane: CasADi expressions (moving) or DM (fixed)."""

    def __init__(self, body: Body, p=None, R=None):
        self.body = body
        x, y, angle = body.pose
        self._offset = (x, y, math.cos(angle), math.sin(angle))
        if body.frame is None:
            self.o, self.ex, self.ey = casadi.DM.zeros(2), casadi.DM([1.0, 0.0]), casadi.DM([0.0, 1.0])
        else:
            self.o, self.ex, self.ey = p[0:2], R[0:2, 0], R[0:2, 1]
        self.c = self.world(0.0, 0.0)
        ca, sa = self._offset[2:]
        self.u, self.v = self.ex * ca + self.ey * sa, -self.ex * sa + self.ey * ca

    def world(self, lx: float, ly: float):
        """The body-frame point (lx, ly) in the world; the offsets are folded numerically first so
        that a point fixed in the world (the shoulder) comes out constant."""
        fx, fy = self.folded(lx, ly)
        return self.o + self.ex * fx + self.ey * fy

    def folded(self, lx: float, ly: float) -> tuple[float, float]:
        """The body-frame point (lx, ly) in the body's model frame (numbers)."""
        x, y, ca, sa = self._offset
        fx, fy = x + ca * lx - sa * ly, y + sa * lx + ca * ly
        return (0.0 if abs(fx) < 1e-15 else fx), (0.0 if abs(fy) < 1e-15 else fy)

    def fixed_numbers(self) -> tuple[float, ...]:
        """A fixed body's centre and axes in the world, (cx, cy, ux, uy, vx, vy)."""
        return _floats(self.c, self.u, self.v)

    def sd(self, w):
        """sd_lb of the world point w (expression or number) to this body."""
        d = w - self.c
        x = self.u[0] * d[0] + self.u[1] * d[1]
        y = self.v[0] * d[0] + self.v[1] * d[1]
        b = self.body
        return sd_lower_bound(x, y, b.hx, b.hy, b.radius)


def _require_planar(model: pin.Model) -> None:
    if not is_planar_z(model):
        raise NotImplementedError("the smooth clearance constraints are for planar arms (joints about z); "
                                  "coal_clearance works in 3-D")


@dataclass(frozen=True)
class RowRecipe:
    """One smooth clearance row as numbers on a generic form, for ``planners.planar_kernels``:
    row = sd_lower_bound(x, y, hx, hy, radius) - const, (x, y) the point in the body's frame.

    ``body_moves``: the body rides ``frame`` and the point is fixed in the world (numbers: the
    body's pose in the frame (fx, fy, cos, sin), the point (wx, wy), 0, 0); otherwise the body is
    fixed and the point rides ``frame`` (numbers: the body's centre and axes (cx, cy, ux, uy, vx,
    vy), the point in the frame (fx, fy)); then hx, hy, radius, const. ``box``: hx > 0, hy > 0."""

    frame: str
    body_moves: bool
    box: tuple[bool, bool]
    numbers: tuple[float, ...]


def _floats(*vectors) -> tuple[float, ...]:
    """The entries of numeric CasADi vectors, as floats."""
    return tuple(float(v) for vector in vectors for v in casadi.DM(vector).full().ravel())


def _moving_body_recipe(part: "_Placed", point, const: float) -> RowRecipe:
    b = part.body
    fx, fy = part.folded(0.0, 0.0)
    wx, wy = _floats(point)
    return RowRecipe(b.frame, True, (b.hx > 0, b.hy > 0),
                     (fx, fy, part._offset[2], part._offset[3], wx, wy, 0.0, 0.0, b.hx, b.hy, b.radius, const))


def _moving_point_recipe(part: "_Placed", obst: "_Placed", lx: float, ly: float, const: float) -> RowRecipe:
    o = obst.body
    return RowRecipe(part.body.frame, False, (o.hx > 0, o.hy > 0),
                     (*obst.fixed_numbers(), *part.folded(lx, ly), o.hx, o.hy, o.radius, const))


def _components(model: pin.Model, sym, scene: Scene, hat: Hat | None, q, shared: bool = False,
                target: str | None = None, recipes: list | None = None):
    """All constraint expressions in q with their names (constant ones included).

    With a ``target`` (the obstacle the hat is put on) the rows are: the links and the hat's hull
    (two rectangles containing it: fewer rows, still conservative) against every obstacle, with the
    margin; and the hat's exact parts against the target, each pair with its own required
    clearance (:func:`required_clearance`). The planner imposes the hull-target rows before the
    final descent and the exact-target rows during it (``planners.descent``).
    ``shared=False`` leaves out a link's first centre-line point, the previous link's last one
    (same point, same radius: the same constraint); ``True`` keeps it, for per-pair bounds.
    ``recipes``: a list that gets each row's :class:`RowRecipe`, in the rows' order.
    """
    recipes = [] if recipes is None else recipes
    placements = {}

    def placed(bodies):
        out = []
        for body in bodies:
            if body.frame not in placements:
                placements[body.frame] = sym.frame_placement(body.frame)(q)
            out.append(_Placed(body, *placements[body.frame]))
        return out

    exact = placed(moving_bodies(model, scene, hat))
    hull = placed(moving_bodies(model, scene, hat, hull=True)) if target is not None else exact
    fixed = [_Placed(b) for b in obstacle_bodies(scene)]
    if target is None:
        pairs = [(part, obst) for part in exact for obst in fixed]
    else:
        pairs = ([(part, obst) for part in hull for obst in fixed]
                 + [(part, obst) for part in exact for obst in fixed
                    if obst.body.name == target and not part.body.name.startswith("link")])
    exprs, names = [], []
    for part, obst in pairs:
            O = obst.body
            P = part.body
            m = required_clearance(P.name, O.name, scene, target)
            reach = max(m, COVER_MARGIN_FLOOR_M)
            pair = f"{P.name}/{O.name}"
            if O.kind == "disc":
                exprs.append(part.sd(obst.c) - O.radius - m)
                names.append(pair)
                recipes.append(_moving_body_recipe(part, obst.c, O.radius + m))
                continue
            if P.kind != "segment":  # (a) P's corners; a segment's ends are its samples
                for k, (lx, ly) in enumerate(P.vertices()):
                    exprs.append(obst.sd(part.world(lx, ly)) - P.radius - reach)
                    names.append(f"{pair}:{P.vertex_label()}{k + 1}")
                    recipes.append(_moving_point_recipe(part, obst, lx, ly, P.radius + reach))
            for k, (lx, ly) in enumerate(O.vertices()):  # (b) O's vertices
                exprs.append(part.sd(obst.world(lx, ly)) - O.radius - m)
                names.append(f"{pair}:{O.name}.{O.vertex_label()}{k + 1}")
                recipes.append(_moving_body_recipe(part, obst.world(lx, ly), O.radius + m))
            for j, (lx, ly, d) in enumerate(interior_samples(P.hx, P.hy, P.radius, m)):  # (c) points inside P
                if j == 0 and P.shares_start and P.kind == "segment" and not shared:
                    continue
                exprs.append(obst.sd(part.world(lx, ly)) - d - reach)
                names.append(f"{pair}:s{j}")
                recipes.append(_moving_point_recipe(part, obst, lx, ly, d + reach))
    return exprs, names


_FUNCTIONS: dict = {}  # (kind, id(model), id(sym), scene, hat) -> (model, sym, Function, names)
_MAX_FUNCTIONS = 32


def _build_function(model, sym, scene, hat, full: bool, target: str | None = None):
    q = casadi.SX.sym("q", model.nq)
    recipes = []
    exprs, names = _components(model, sym, scene, hat, q, shared=full, target=target, recipes=recipes)
    keep, kept_names, kept_recipes = [], [], []
    for e, name, recipe in zip(exprs, names, recipes):
        e = casadi.SX(e)
        if full or casadi.depends_on(e, q):
            keep.append(e)
            kept_names.append(name)
            kept_recipes.append(recipe)
            continue
        value = float(casadi.evalf(e))
        if value < 0:
            body, obstacle = pair_of(name).split("/")
            raise ValueError(f"clearance {name} is violated at every configuration (by {-value:.4g} m): "
                             f"obstacle {obstacle!r} is closer than margin_m to a point of {body} that "
                             f"never moves (the shoulder)")
    g = casadi.vertcat(*keep) if keep else casadi.SX(0, 1)
    return casadi.Function("clearance", [q], [g], ["q"], ["g"]), kept_names, kept_recipes


def _cached_function(model, scene, hat, sym, full: bool, target: str | None = None):
    hit = _cached(model, scene, hat, sym, full, target)
    return hit[2], list(hit[3])


def _cached(model, scene, hat, sym, full: bool, target: str | None = None) -> tuple:
    """(model, sym, Function, names, recipes), built once per key."""
    from hatopt.model.symbolic import SymbolicModel

    _require_planar(model)
    key = (full, id(model), id(sym), scene.model_dump_json(), None if hat is None else hat.model_dump_json(),
           target)
    hit = _FUNCTIONS.get(key)
    if hit is None or hit[0] is not model or hit[1] is not sym:
        f, names, recipes = _build_function(model, SymbolicModel(model) if sym is None else sym, scene, hat, full,
                                            target)
        if len(_FUNCTIONS) >= _MAX_FUNCTIONS:
            _FUNCTIONS.pop(next(iter(_FUNCTIONS)))
        hit = _FUNCTIONS[key] = (model, sym, f, names, recipes)
    return hit


def clearance_recipes(model: pin.Model, scene: Scene, hat: Hat | None, target: str | None = None) -> list[RowRecipe]:
    """The :class:`RowRecipe` of each row of :func:`clearance_function` (same order)."""
    return list(_cached(model, scene, hat, None, False, target)[4])


def clearance_function(model: pin.Model, scene: Scene, hat: Hat | None, sym=None, target: str | None = None):
    """``(casadi.Function q -> g, names)``: the constraints of :func:`clearance_constraints`.

    Built once per (model, sym, scene, hat, target) and cached, so calling it at every node is cheap.
    ``target``: the obstacle the hat is put on (``goal.place_on``), see :func:`required_clearance`.
    """
    return _cached_function(model, scene, hat, sym, full=False, target=target)


def clearance_constraints(model: pin.Model, sym, scene: Scene, hat: Hat | None, q, target: str | None = None):
    """Smooth path constraints ``(g(q), names)``: g >= 0 implies clearance >= ``scene.margin_m``
    (with a ``target``: each pair's :func:`required_clearance`).

    ``sym`` is a :class:`~hatopt.symbolic.SymbolicModel` of ``model``; ``q`` a CasADi vector
    (SX or MX, e.g. the state at one collocation node) or numbers (then g is a DM). Each name
    is ``"<body>/<obstacle>"`` or ``"<body>/<obstacle>:<feature>"``; the part before ':' names
    the pair (:func:`pair_of`). A violated constraint that does not depend on q (the shoulder
    against a torso too close) raises ``ValueError``. The formulation and its proof:
    docs/clearance.md.
    """
    f, names = clearance_function(model, scene, hat, sym, target)
    return f(q), names


def smooth_pair_clearance(model: pin.Model, scene: Scene, hat: Hat | None, q, sym=None,
                          target: str | None = None) -> dict[str, np.ndarray]:
    """Per (body, obstacle) pair, the smooth lower bound of the clearance (min g + margin).

    ``q`` is one configuration (nq,) (values are floats) or several (k, nq) (arrays of k).
    Unlike g, the minimum includes the constraints :func:`clearance_constraints` files under
    another pair or drops: a link's first joint (the previous link's last, same constraint)
    and the constants (the shoulder). Comparable pair by pair with :meth:`CoalScene.distances`.
    """
    f, names = _cached_function(model, scene, hat, sym, full=True, target=target)
    qa = np.asarray(q, float)
    values = np.asarray(f.map(len(np.atleast_2d(qa)))(np.atleast_2d(qa).T)).reshape(len(names), -1)
    out: dict = {}
    for pair in dict.fromkeys(pair_of(n) for n in names):
        rows = [i for i, n in enumerate(names) if pair_of(n) == pair]
        low = values[rows].min(axis=0) + required_clearance(*pair.split("/"), scene, target)
        out[pair] = float(low[0]) if qa.ndim == 1 else low
    return out


def pair_of(name: str) -> str:
    """The ``"<body>/<obstacle>"`` pair of a constraint name."""
    return name.split(":", 1)[0]


# ----------------------------------------------------------------------------- coal verification


def extrusion_height(model: pin.Model, scene: Scene, hat: Hat | None) -> float:
    """Common z-extent of the extruded shapes: several times the whole scene's size."""
    bodies = moving_bodies(model, scene, hat) + obstacle_bodies(scene)
    size = max([2 * (b.hx + b.hy + b.radius) for b in bodies] + [float(np.sum(link_lengths(model)))])
    return max(2.0, 4.0 * size)


_ROT_Z_TO_X = np.array([[0.0, 0.0, 1.0], [0.0, 1.0, 0.0], [-1.0, 0.0, 0.0]])  # R_y(90 deg): z -> x


def _coal_geometry(body: Body, height: float):
    """The coal shape of a body, and its rotation in the body frame (capsules lie along x)."""
    if body.kind == "disc":  # an upright capsule: exact (analytic) against the links, unlike
        return coal.Capsule(body.radius, height), np.eye(3)  # coal.Cylinder (see docs/clearance.md)
    if body.radius == 0:
        return coal.Box(2 * body.hx, 2 * body.hy, height), np.eye(3)
    if body.kind == "segment":
        return coal.Capsule(body.radius, 2 * body.hx), _ROT_Z_TO_X
    raise NotImplementedError(f"{body.name}: a rounded box with hy > 0 and a radius has no coal primitive")


def _pose_se3(body: Body, extra_rotation: np.ndarray) -> pin.SE3:
    x, y, angle = body.pose
    rz = np.eye(3)
    rz[:2, :2] = _rot2(angle)
    return pin.SE3(rz @ extra_rotation, np.array([x, y, 0.0]))


class CoalScene:
    """The scene's obstacles and the robot's moving bodies as coal shapes, built once.

    :meth:`distances` places the bodies with ``pin.framesForwardKinematics`` and returns
    ``coal`` signed distances for every (body, obstacle) pair, named like the constraints.
    """

    def __init__(self, model: pin.Model, scene: Scene, hat: Hat | None):
        self.model = model
        self.data = model.createData()
        height = extrusion_height(model, scene, hat)
        self._bodies = []
        for body in moving_bodies(model, scene, hat):
            geom, rot = _coal_geometry(body, height)
            self._bodies.append((body.name, model.getFrameId(body.frame), _pose_se3(body, rot), geom))
        obstacles = self._obstacles = []  # coal's ComputeDistance keeps raw pointers: hold the shapes
        for body in obstacle_bodies(scene):
            geom, rot = _coal_geometry(body, height)
            M = _pose_se3(body, rot)
            obstacles.append((body.name, coal.Transform3s(M.rotation, M.translation), geom))
        self.pairs: list[str] = []
        self._pairs = []
        for i, (bname, _, _, bgeom) in enumerate(self._bodies):
            for oname, otf, ogeom in obstacles:
                self.pairs.append(f"{bname}/{oname}")
                # obstacle first: coal 3.0.3 returns the z-escape depth (wrong) for a penetrating
                # Capsule given before a Cylinder; every other order and pair type here is right
                self._pairs.append((i, otf, coal.ComputeDistance(ogeom, bgeom)))
        self._request = coal.DistanceRequest()
        self._request.gjk_tolerance = 1e-8
        self._request.epa_tolerance = 1e-8
        self._result = coal.DistanceResult()

    def body_transforms(self, q) -> list:
        pin.framesForwardKinematics(self.model, self.data, np.asarray(q, float))
        out = []
        for _, fid, local, _ in self._bodies:
            M = self.data.oMf[fid] * local
            out.append(coal.Transform3s(M.rotation, M.translation))
        return out

    def distances(self, q) -> np.ndarray:
        """Signed distance (m) of every pair in :attr:`pairs` at configuration q."""
        tfs = self.body_transforms(q)
        out = np.empty(len(self._pairs))
        req, res = self._request, self._result
        for k, (i, otf, fn) in enumerate(self._pairs):
            res.clear()
            out[k] = fn(otf, tfs[i], req, res)
        return out

    def clearance(self, q) -> tuple[float, str | None]:
        if not self._pairs:
            return math.inf, None
        d = self.distances(q)
        k = int(np.argmin(d))
        return float(d[k]), self.pairs[k]


def coal_clearance(model: pin.Model, scene: Scene, hat: Hat | None, q) -> tuple[float, str | None]:
    """``(distance_m, pair)``: the smallest coal signed distance over all (body, obstacle) pairs
    at q (negative: penetration depth), and its ``"<body>/<obstacle>"`` name; ``(inf, None)``
    without obstacles. Builds the shapes each call; reuse a :class:`CoalScene` in loops."""
    return CoalScene(model, scene, hat).clearance(q)


def min_clearance_along(model: pin.Model, scene: Scene, hat: Hat | None, trajectory,
                        rate_hz: float = 1000.0) -> dict:
    """The smallest coal clearance over a whole trajectory, sampled uniformly at >= ``rate_hz``.

    Returns ``{"min_clearance_m", "time_s", "pair", "per_pair_m": {pair: min}, "samples"}``
    (``min_clearance_m`` is ``inf`` and ``time_s``/``pair`` ``None`` without obstacles).
    """
    if not rate_hz > 0:
        raise ValueError(f"rate_hz must be positive, got {rate_hz}")
    checker = CoalScene(model, scene, hat)
    t0 = float(trajectory.knots[0]) if hasattr(trajectory, "knots") else 0.0
    n = max(2, math.ceil(trajectory.duration * rate_hz) + 1)
    times = t0 + np.linspace(0.0, trajectory.duration, n)
    if not checker.pairs:
        return {"min_clearance_m": math.inf, "time_s": None, "pair": None, "per_pair_m": {}, "samples": n}
    qs = trajectory.sample(times)["q"]
    d = np.array([checker.distances(q) for q in qs])
    k, p = np.unravel_index(int(np.argmin(d)), d.shape)
    return {
        "min_clearance_m": float(d[k, p]),
        "time_s": float(times[k]),
        "pair": checker.pairs[p],
        "per_pair_m": {name: float(v) for name, v in zip(checker.pairs, d.min(axis=0))},
        "per_pair_time_s": {name: float(times[i]) for name, i in zip(checker.pairs, d.argmin(axis=0))},
        "samples": n,
    }
