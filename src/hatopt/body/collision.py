"""Which parts of its own body a cut-out arm can hit: the reduced collision geometry and its pairs.

An arm cut out of an example-robot-data humanoid (:func:`hatopt.model.robots.loaded_arm`) moves a
few joints; every other joint is locked at the robot's reference pose ``q0``. Reducing the
full robot's collision :class:`pinocchio.GeometryModel` with the same
``pin.buildReducedModel(model, [geom], locked, q0)`` keeps all of its geometry: pieces on
the arm ride on the reduced model's joints (*moving*), the rest of the body becomes geometry
fixed in the world (*fixed*, parent joint 0).

The pairs that matter (:func:`body_collision`) are every moving piece against every fixed
piece and against the moving pieces of other rigid bodies, less

* **adjacent** pairs: the two pieces sit on the same rigid body of the *full* robot (the
  links joined by fixed URDF joints, e.g. Talos's wrist sensor and gripper on
  ``arm_left_7_joint``, G1's head on its torso) or on two rigid bodies joined by one joint
  (parent/child: ``arm_left_4_link`` / ``arm_left_5_link``; the shoulder against the torso
  it is mounted on). They touch at the joint by construction;
* **out of reach** pairs: a fixed piece farther from the arm's first joint than any point of
  the moving piece can ever be (the sum of the joint offsets along the chain plus the
  piece's bounding sphere, for every configuration), plus ``reach_slack_m``;
* pairs **in contact at the reference pose** (coal mesh distance <= ``contact_tolerance_m``
  at ``q0``): the arm starts there, so no motion could be required to keep them apart. They
  are reported, since a real overlap at rest is a modelling fact worth knowing.

The kept pairs are also stored as the reduced geometry model's ``collisionPairs`` (in the
order of :attr:`BodyCollision.pairs`), so ``pin.computeDistances`` evaluates exactly them.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import coal
import numpy as np
import pinocchio as pin

from hatopt.model.robots import _example_robot

REVOLUTE_JOINTS = ("JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned")


@dataclass(frozen=True)
class Pair:
    """Two collision pieces: geometry indices (the moving one first), names and links."""

    first: int
    second: int
    names: tuple[str, str]  # geometry object names, e.g. ("arm_left_7_link_0", "torso_2_link_0")
    links: tuple[str, str]  # the links (frames) they are attached to
    kind: str  # "moving/fixed" or "moving/moving"
    rest_distance: float  # coal mesh distance at the reference pose, m (0 when the meshes intersect)
    required_m: float = 0.0  # the clearance the gate asks; < 0: contact allowed that deep (the crown on the head)

    @property
    def label(self) -> str:
        return f"{self.links[0]} vs {self.links[1]}"


@dataclass
class BodyCollision:
    """The reduced collision geometry of a cut-out arm and the pairs that matter."""

    robot: str
    joints: tuple[str, ...]
    model: pin.Model  # the reduced model the geometry refers to
    geometry: pin.GeometryModel  # the full robot's collision geometry, reduced; collisionPairs = pairs
    q_ref: np.ndarray  # the arm's joints at the robot's reference pose
    moving: np.ndarray  # per geometry: attached to a moving joint
    rigid_body: tuple[str, ...]  # per geometry: the full robot's joint carrying it (its rigid body)
    pairs: list[Pair]
    in_contact: list[Pair] = field(default_factory=list)  # excluded: touching at the reference pose
    adjacent: list[tuple[str, str]] = field(default_factory=list)  # excluded: adjacent (geometry names)
    out_of_reach: list[tuple[str, str]] = field(default_factory=list)  # excluded: can never meet
    hat: tuple[int, ...] = ()  # geometry indices of the hat's pieces (``body.hat_shape``), if any
    hat_section: object = None  # the hat's HatSection (its pieces' dimensions)
    target: str | None = None  # the link the hat is put on (its crown's inside may touch it)
    in_hand: list[tuple[str, str, float]] = field(default_factory=list)  # hat piece, hand piece, distance

    def link(self, index: int) -> str:
        """The link (frame) a geometry is attached to; a hat piece's own name (``hat/brim``)."""
        return _link_name(self.model, self.geometry, self.hat, index)

    def summary(self) -> list[str]:
        """Counts and the excluded-at-rest pairs, as report lines."""
        n = self.geometry.ngeoms
        moving = int(self.moving.sum())
        kinds = [p.kind for p in self.pairs]
        lines = [(f"{self.robot} arm ({len(self.joints)} joints): {n} collision pieces, {moving} moving, "
                  f"{n - moving} fixed"),
                 (f"pairs kept: {len(self.pairs)} ({kinds.count('moving/fixed')} moving/fixed, "
                  f"{kinds.count('moving/moving')} moving/moving); excluded: {len(self.adjacent)} adjacent, "
                  f"{len(self.out_of_reach)} out of reach, {len(self.in_contact)} in contact at rest")]
        lines += [f"in contact at rest: {p.label} ({p.rest_distance * 1e3:.1f} mm)" for p in self.in_contact]
        if self.in_hand:
            piece, hand, d = min(self.in_hand, key=lambda item: item[2])
            lines.append(f"the hat in the hand: {len(self.hat)} pieces; closest to the hand {piece} vs {hand}, "
                         + (f"{d * 1e3:.1f} mm apart" if d > 0 else "touching or inside"))
        if self.target is not None:
            lines.append(f"the hat goes on {self.target}: the crown's inside may touch it (<= 1 mm deep), nothing else")
        return lines


def reduced_collision_model(robot: str, joints, model: pin.Model | None = None):
    """``(reduced model, reduced collision GeometryModel, q_ref)`` for the arm moving ``joints``.

    The same reduction as :func:`hatopt.model.robots.loaded_arm` (every other joint locked at the
    robot's ``q0``). With ``model`` given (e.g. ``loaded_arm``'s, which adds frames and the
    hat), it is checked to have the same joints and the geometry's frames, and returned.
    """
    full_robot = _example_robot(robot)
    full = full_robot.model
    joints = tuple(joints)
    unknown = [j for j in joints if not full.existJointName(j)]
    if unknown:
        raise ValueError(f"{robot} has no joint {unknown[0]!r}")
    locked = [j for j in range(1, full.njoints) if full.names[j] not in joints]
    reduced, geometries = pin.buildReducedModel(full, [full_robot.collision_model], locked, full_robot.q0)
    geom = geometries[0]
    q_ref = np.concatenate([full_robot.q0[full.idx_qs[full.getJointId(reduced.names[j])]:][:reduced.nqs[j]]
                            for j in range(1, reduced.njoints)])
    if model is None:
        return reduced, geom, q_ref
    names = [model.names[j] for j in range(model.njoints)]
    if names != [reduced.names[j] for j in range(reduced.njoints)]:
        raise ValueError(f"the model's joints {names[1:]} are not the arm cut out of {robot} with {list(joints)}")
    for g in geom.geometryObjects:
        if (g.parentFrame >= model.nframes or model.frames[g.parentFrame].name != reduced.frames[g.parentFrame].name
                or g.parentJoint != reduced.frames[g.parentFrame].parentJoint):
            raise ValueError(f"the model's frames differ from the reduced {robot} model's at {g.name!r}")
    return model, geom, q_ref


def _chain_reach(model: pin.Model) -> tuple[np.ndarray, np.ndarray]:
    """Per joint: its root moving joint (parent = universe) and a bound of the distance from the
    root's origin to the joint's origin at every configuration (inf past a non-revolute joint)."""
    root = np.zeros(model.njoints, int)
    reach = np.zeros(model.njoints)
    for j in range(1, model.njoints):
        parent = model.parents[j]
        revolute = model.joints[j].shortname() in REVOLUTE_JOINTS
        if parent == 0:
            root[j], reach[j] = j, 0.0 if revolute else np.inf
        else:
            root[j] = root[parent]
            offset = np.linalg.norm(model.jointPlacements[j].translation)
            reach[j] = reach[parent] + offset if revolute else np.inf
    return root, reach


def bounding_sphere(g: pin.GeometryObject) -> tuple[np.ndarray, float]:
    """Centre (in the parent joint's frame) and radius of a sphere containing the piece."""
    shape = g.geometry
    shape.computeLocalAABB()
    return g.placement.act(np.asarray(shape.aabb_center, float)), float(shape.aabb_radius)


def _point_distance(point: np.ndarray, g: pin.GeometryObject, placement: pin.SE3) -> float:
    """coal distance from a point to a piece placed at ``placement`` (<= 0 inside a primitive)."""
    tiny = 1e-6
    request, result = coal.DistanceRequest(), coal.DistanceResult()
    d = coal.distance(coal.Sphere(tiny), coal.Transform3s(np.eye(3), point), g.geometry,
                      coal.Transform3s(placement.rotation, placement.translation), request, result)
    return d + tiny


def add_hat(model: pin.Model, geom: pin.GeometryModel, section) -> tuple[int, ...]:
    """Attach the hat's pieces (``body.hat_shape.hat_meshes``) to the model's gripper frame;
    their geometry indices."""
    from hatopt.body.hat_shape import hat_meshes
    from hatopt.model.robots import GRIPPER_FRAME

    fid = model.getFrameId(GRIPPER_FRAME)
    frame = model.frames[fid]
    return tuple(geom.addGeometryObject(pin.GeometryObject(name, frame.parentJoint, fid, frame.placement, mesh))
                 for name, mesh, _, _ in hat_meshes(section))


def body_collision(robot: str, joints, model: pin.Model | None = None, contact_tolerance_m: float = 0.0,
                   reach_slack_m: float = 0.05, hat=None, target: str | None = None) -> BodyCollision:
    """The reduced collision geometry of the arm moving ``joints`` of ``robot`` and its pairs.

    See the module docstring for which pairs are kept. ``model``: the reduced arm model to
    attach the geometry to (default: built here; ``loaded_arm``'s is accepted). Pairs are
    ordered moving piece by moving piece, in geometry order.

    ``hat``: a hollow hat's ``HatSection``; its pieces ride on the gripper frame and pair with
    every piece but the hand's own (which holds it: their distances are ``in_hand``).
    ``target``: the link the hat is put on; the crown's inside may touch its pieces up to
    ``CONTACT_PENETRATION_M`` deep (``Pair.required_m``).
    """
    from hatopt.checks.geometry import CONTACT_PENETRATION_M
    from hatopt.body.hat_shape import CONTACT_PIECES, PREFIX

    full_robot = _example_robot(robot)
    full = full_robot.model
    model, geom, q_ref = reduced_collision_model(robot, joints, model)
    hat_pieces = add_hat(model, geom, hat) if hat is not None else ()
    objects = geom.geometryObjects
    full_joint = {g.name: g.parentJoint for g in full_robot.collision_model.geometryObjects}
    body = [full_joint.get(g.name, -1) for g in objects]  # -1: the hat, a body of its own
    moving = np.array([g.parentJoint > 0 for g in objects])
    if target is not None and not any(model.frames[g.parentFrame].name == target and g.parentJoint == 0
                                      for g in objects):
        fixed = sorted({model.frames[g.parentFrame].name for g in objects if g.parentJoint == 0})
        raise ValueError(f"{robot} has no fixed collision body {target!r}; its fixed bodies are {', '.join(fixed)}")

    def adjacent(a: int, b: int) -> bool:
        ja, jb = body[a], body[b]
        if ja < 0 or jb < 0:
            return False
        return ja == jb or full.parents[ja] == jb or full.parents[jb] == ja

    data = model.createData()
    pin.forwardKinematics(model, data, q_ref)
    pin.updateGeometryPlacements(model, data, geom, geom.createData())
    root, reach = _chain_reach(model)
    spheres = [bounding_sphere(g) for g in objects]

    def out_of_reach(a: int, b: int) -> bool:
        j = objects[a].parentJoint
        if not np.isfinite(reach[j]):
            return False
        centre, radius = spheres[a]
        bound = reach[j] + np.linalg.norm(centre) + radius
        origin = data.oMi[int(root[j])].translation
        g = objects[b]
        return _point_distance(origin, g, g.placement) > bound + reach_slack_m

    candidates, adjacent_pairs, unreachable = [], [], []
    for a in map(int, np.flatnonzero(moving)):
        for b in range(len(objects)):
            if b == a or (moving[b] and not _first(a, b, hat_pieces)):
                continue  # each moving/moving pair once, the hat's piece first
            if objects[b].parentJoint == objects[a].parentJoint:
                continue  # no pair within one rigid body of the arm (the hat and the hand holding it)
            names = (objects[a].name, objects[b].name)
            if adjacent(a, b):
                adjacent_pairs.append(names)
            elif not moving[b] and out_of_reach(a, b):
                unreachable.append(names)
            else:
                candidates.append((int(a), int(b)))

    def link(i: int) -> str:
        return _link_name(model, geom, hat_pieces, i)

    rest = _mesh_distances(model, geom, candidates, q_ref)
    kept, touching = [], []
    for (a, b), d in zip(candidates, rest):
        contact = (a in hat_pieces and objects[a].name.removeprefix(PREFIX) in CONTACT_PIECES
                   and not moving[b] and link(b) == target)
        pair = Pair(a, b, (objects[a].name, objects[b].name), (link(a), link(b)),
                    "moving/moving" if moving[b] else "moving/fixed", float(d),
                    -CONTACT_PENETRATION_M if contact else 0.0)
        (touching if d <= contact_tolerance_m else kept).append(pair)
    hand = [(a, b) for a in hat_pieces for b in range(len(objects))
            if b not in hat_pieces and objects[b].parentJoint == objects[a].parentJoint]
    in_hand = [(objects[a].name, link(b), float(d)) for (a, b), d in zip(hand, _mesh_distances(model, geom, hand, q_ref))]
    _set_pairs(geom, kept)
    return BodyCollision(robot, tuple(joints), model, geom, q_ref, moving,
                         tuple(full.names[j] if j >= 0 else "hat" for j in body), kept, touching, adjacent_pairs,
                         unreachable, hat_pieces, hat if hat_pieces else None, target, in_hand)


def _link_name(model: pin.Model, geom: pin.GeometryModel, hat: tuple[int, ...], index: int) -> str:
    """The link (frame) geometry ``index`` is attached to, or a hat piece's own name."""
    g = geom.geometryObjects[index]
    return g.name if index in hat else model.frames[g.parentFrame].name


def _first(a: int, b: int, hat: tuple[int, ...]) -> bool:
    """Whether moving/moving pair (a, b) is listed as such: a hat piece first, else in index order."""
    if (a in hat) != (b in hat):
        return a in hat
    return b > a


def _set_pairs(geom: pin.GeometryModel, pairs) -> None:
    geom.removeAllCollisionPairs()
    for p in pairs:
        a, b = (p.first, p.second) if isinstance(p, Pair) else p
        geom.addCollisionPair(pin.CollisionPair(int(a), int(b)))


def _mesh_distances(model: pin.Model, geom: pin.GeometryModel, pairs, q) -> np.ndarray:
    """coal distances of ``pairs`` (index tuples) at q, through ``pin.computeDistances``."""
    if not pairs:
        return np.zeros(0)
    _set_pairs(geom, pairs)
    gdata = geom.createData()
    pin.computeDistances(model, model.createData(), geom, gdata, np.asarray(q, float))
    return np.array([r.min_distance for r in gdata.distanceResults])
