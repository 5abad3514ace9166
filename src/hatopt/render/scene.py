"""What the pictures show: the robot's parts as triangle meshes placed by forward kinematics, and the hat.

Both renderers (:mod:`.snapshots`, matplotlib; :mod:`.html`, meshcat's three.js viewer) draw
the same :class:`RobotScene`: the *full* robot (a ``pinocchio.Model`` and its visual
``GeometryModel``, e.g. ``example_robot_data.load("talos")``), of which only the named joints
move; every other joint stays at ``q0``. A plan's ``q`` (one column per moving joint, in the
order of ``joints``) is put into the full configuration by joint name.

Every part is a triangle mesh in its own frame, rigidly attached to a joint of the model
(joint 0: the world): meshes come from the geometry's BVH (already scaled by ``meshScale``),
primitives (box, cylinder, sphere, capsule, convex) are tessellated here. Meshes can be
decimated (quadric edge collapse, ``fast_simplification``) for matplotlib, which sorts and
draws every triangle on the CPU.

The hat (:class:`HatShape`) is a brim, a flat closed cylinder, and a crown, a cylinder open
at the brim and closed at the top. Its frame has the origin at the brim's centre and z along
the crown's axis, pointing out of the crown; the caller places that frame relative to a frame
of the model. hatopt's problems hold the hat by the brim's edge, the brim along the gripper's
+x axis and the crown on the gripper's -y side (:func:`brim_edge_placement`).

Planar arms (:func:`hatopt.robots.planar_arm`: no meshes) get a geometry model made here
(:func:`planar_geometry_model`): a capsule per link, a disc at each joint, and the problem's
obstacles (circles as spheres, boxes as boxes, capsules as capsules, all centred on the
plane of motion, so that their sections there are the planar shapes).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

HAT_RGBA = (0.549, 0.337, 0.294, 1.0)  # the 2-D plots' HAT_COLOR, #8c564b
LINK_RGBA = (0.55, 0.60, 0.68, 1.0)
JOINT_RGBA = (0.25, 0.27, 0.30, 1.0)
OBSTACLE_RGBA = (0.93, 0.80, 0.69, 1.0)
SEGMENTS = 32  # around cylinders, capsules and the hat


# ----------------------------------------------------------------------------- the hat


def brim_edge_placement(brim_radius: float) -> pin.SE3:
    """The hat frame in the gripper frame as hatopt holds it: the gripper at the brim's edge,
    the brim's centre ``brim_radius`` along the gripper's +x axis, the crown towards the gripper's -y."""
    return pin.SE3(pin.utils.rotate("x", math.pi / 2), np.array([brim_radius, 0.0, 0.0]))


@dataclass(frozen=True)
class HatShape:
    """A hat: brim (closed flat cylinder) and crown (cylinder open at the brim), in the hat frame.

    The hat frame has its origin at the brim's centre, z along the crown's axis (out of the
    crown); the brim spans z in [-t/2, t/2], the crown z in [t/2, t/2 + crown_height].
    ``placement`` is the hat frame in the model frame named ``frame``.
    """

    frame: str
    placement: pin.SE3
    brim_radius: float = 0.15
    brim_thickness: float = 0.01
    crown_radius: float = 0.08
    crown_height: float = 0.10
    rgba: tuple = HAT_RGBA

    def meshes(self) -> list[tuple[str, np.ndarray, np.ndarray, pin.SE3]]:
        """(name, vertices, faces, placement in the hat frame) of the brim and the crown."""
        t = self.brim_thickness
        brim_v, brim_f = cylinder_mesh(self.brim_radius, t, closed=(True, True))
        crown_v, crown_f = cylinder_mesh(self.crown_radius, self.crown_height, closed=(False, True))
        return [("hat_brim", brim_v, brim_f, pin.SE3.Identity()),
                ("hat_crown", crown_v, crown_f, pin.SE3(np.eye(3), np.array([0.0, 0.0, t / 2 + self.crown_height / 2])))]

    def centre_offset(self) -> np.ndarray:
        """The middle of the hat (half-way up the crown) in the hat frame: what the path lines follow."""
        return np.array([0.0, 0.0, (self.brim_thickness + self.crown_height) / 2])


def hat_from_problem(problem, frame: str | None = None, placement: pin.SE3 | None = None,
                     brim_thickness: float | None = None) -> HatShape | None:
    """The problem's hat (``hat`` section: brim and crown widths, crown height), or None.

    ``frame`` defaults to the problem's gripper: ``robot.tip_frame`` for example-robot-data arms,
    ``gripper`` for planar ones; ``placement`` to :func:`brim_edge_placement`; the brim's
    thickness to the scene's ``brim_thickness_m`` (planar problems) or 1 cm.
    """
    hat = getattr(problem, "hat", None)
    if hat is None:
        return None
    if frame is None:
        frame = getattr(problem.robot, "tip_frame", None) or "gripper"
    section = problem.hat_section()
    if brim_thickness is None:
        brim_thickness = section.brim_thickness
    radius = section.brim_radius
    if placement is None:
        placement = brim_edge_placement(radius)
        grasp = getattr(problem.robot, "grasp", None)
        if grasp is not None and frame == getattr(problem.robot, "tip_frame", None):
            placement = grasp.placement() * placement  # the gripper frame is at the grasp in tip_frame
    return HatShape(frame=frame, placement=placement,
                    brim_radius=radius, brim_thickness=float(brim_thickness),
                    crown_radius=section.outer_half_width, crown_height=section.crown_height)


# ----------------------------------------------------------------------------- tessellation


def cylinder_mesh(radius: float, height: float, closed=(True, True), segments: int = SEGMENTS):
    """A cylinder about z, centred at the origin; caps at -h/2 and +h/2 when ``closed`` says so.

    Cap vertices are separate from the side's, so that smooth (per-vertex) normals stay sharp at the rims.
    """
    a = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    ring = np.stack([radius * np.cos(a), radius * np.sin(a)], axis=1)
    lo = np.column_stack([ring, np.full(segments, -height / 2)])
    hi = np.column_stack([ring, np.full(segments, height / 2)])
    vertices = [lo, hi]
    i = np.arange(segments)
    j = (i + 1) % segments
    faces = [np.column_stack([i, j, segments + j]), np.column_stack([i, segments + j, segments + i])]
    n = 2 * segments
    for cap, (z, ring_z, flip) in zip(closed, ((-height / 2, lo, True), (height / 2, hi, False))):
        if not cap:
            continue
        vertices.append(ring_z)
        vertices.append(np.array([[0.0, 0.0, z]]))
        centre = n + segments
        tri = np.column_stack([np.full(segments, centre), n + i, n + j])
        faces.append(tri[:, [0, 2, 1]] if flip else tri)
        n += segments + 1
    return np.vstack(vertices), np.vstack(faces).astype(np.int64)


def sphere_mesh(radius: float, rings: int = 12, segments: int = SEGMENTS, z_stretch: float = 0.0):
    """A UV sphere of ``radius`` about the origin; with ``z_stretch`` > 0 its hemispheres are
    moved apart by that much each way along z (a capsule of half-length ``z_stretch``)."""
    theta = np.linspace(0.0, np.pi, 2 * (rings // 2) + 1)
    eq = len(theta) // 2
    phi = np.linspace(0.0, 2 * np.pi, segments, endpoint=False)
    shifts = [z_stretch] * (eq + 1) + [-z_stretch] * (len(theta) - eq)
    angles = list(theta[:eq + 1]) + list(theta[eq:])
    verts = [np.column_stack([radius * np.sin(th) * np.cos(phi), radius * np.sin(th) * np.sin(phi),
                              np.full(segments, radius * np.cos(th) + dz)]) for th, dz in zip(angles, shifts)]
    i = np.arange(segments)
    j = (i + 1) % segments
    faces = []
    for k in range(len(verts) - 1):
        a, b = k * segments, (k + 1) * segments
        faces.append(np.column_stack([a + i, b + i, b + j]))
        faces.append(np.column_stack([a + i, b + j, a + j]))
    return np.vstack(verts), np.vstack(faces).astype(np.int64)


def box_mesh(half: Sequence[float]):
    """A box of half-sizes ``half`` about the origin (24 vertices: sharp edges with smooth normals)."""
    hx, hy, hz = map(float, half)
    verts, faces = [], []
    for axis in range(3):
        for sign in (-1.0, 1.0):
            u, w = [k for k in range(3) if k != axis]
            quad = np.zeros((4, 3))
            quad[:, axis] = sign
            quad[:, u] = [-1, 1, 1, -1]
            quad[:, w] = [-1, -1, 1, 1]
            base = len(verts) * 4
            verts.append(quad * [hx, hy, hz])
            tri = np.array([[0, 1, 2], [0, 2, 3]]) + base
            # outward winding: normal (u x w) must point along sign * axis
            if np.cross(np.eye(3)[u], np.eye(3)[w])[axis] * sign < 0:
                tri = tri[:, [0, 2, 1]]
            faces.append(tri)
    return np.vstack(verts), np.vstack(faces).astype(np.int64)


def geometry_mesh(geometry) -> tuple[np.ndarray, np.ndarray, bool] | None:
    """(vertices, faces, smooth) of a coal geometry, or None when it is of a kind not drawn.

    ``smooth``: per-vertex normals look right (tessellated primitives); CAD meshes are drawn flat.
    """
    import coal

    if isinstance(geometry, coal.BVHModelBase):
        vertices = np.asarray(geometry.vertices(), float)
        faces = np.array([[tri[0], tri[1], tri[2]] for tri in
                          (geometry.tri_indices(k) for k in range(geometry.num_tris))], dtype=np.int64)
        return vertices, faces.reshape(-1, 3), False
    if isinstance(geometry, coal.Box):
        return (*box_mesh(geometry.halfSide), True)
    if isinstance(geometry, coal.Cylinder):
        return (*cylinder_mesh(geometry.radius, 2 * geometry.halfLength), True)
    if isinstance(geometry, coal.Capsule):
        return (*sphere_mesh(geometry.radius, z_stretch=geometry.halfLength), True)
    if isinstance(geometry, coal.Sphere):
        return (*sphere_mesh(geometry.radius), True)
    if isinstance(geometry, coal.ConvexBase):
        points = np.asarray(geometry.points(), float)
        faces = []
        for k in range(geometry.num_polygons):
            poly = geometry.polygons(k)
            idx = [poly[i] for i in range(poly.size())]
            faces += [[idx[0], idx[i], idx[i + 1]] for i in range(1, len(idx) - 1)]
        return points, np.asarray(faces, np.int64).reshape(-1, 3), False
    return None


def decimate(vertices: np.ndarray, faces: np.ndarray, target_triangles: int):
    """The mesh with about ``target_triangles`` triangles (quadric edge collapse); unchanged when smaller."""
    if len(faces) <= target_triangles:
        return vertices, faces
    import fast_simplification

    v, f = fast_simplification.simplify(np.asarray(vertices, np.float32), np.asarray(faces, np.int32),
                                        target_reduction=1.0 - target_triangles / len(faces))
    return np.asarray(v, float), np.asarray(f, np.int64)


# ----------------------------------------------------------------------------- the scene


@dataclass
class Part:
    """One rigid triangle mesh: ``vertices`` in its own frame, placed at ``placement`` in ``joint``'s frame."""

    name: str
    vertices: np.ndarray
    faces: np.ndarray
    rgba: tuple
    joint: int
    placement: pin.SE3
    moving: bool
    smooth: bool = False
    kind: str = "robot"  # "robot", "hat" or "obstacle"


class RobotScene:
    """The full robot, its moving joints, its visual parts and the hat, placed by forward kinematics.

    ``joints``: the names of the joints that a plan's ``q`` columns drive, in that order (each a
    1-DOF joint of ``model``); every other coordinate stays at ``q0`` (the model's neutral
    configuration by default). ``up``: the world's vertical axis (``"z"``; ``"y"`` for planar arms,
    whose gravity is along -y), used for the default cameras.
    """

    def __init__(self, model: pin.Model, visual_model: pin.GeometryModel | None, joints: Sequence[str],
                 q0: np.ndarray | None = None, hat: HatShape | None = None, up: str | None = None,
                 name: str | None = None):
        self.model = model
        self.data = model.createData()
        self.joints = list(joints)
        self.name = name or model.name
        index = []
        for joint in self.joints:
            if not model.existJointName(joint):
                raise ValueError(f"{self.name} has no joint {joint!r}")
            jm = model.joints[model.getJointId(joint)]
            if jm.nq != 1:
                raise ValueError(f"joint {joint!r} has {jm.nq} coordinates; only 1-DOF joints can be driven")
            index.append(jm.idx_q)
        self._q_index = np.array(index, dtype=int)
        self.q0 = np.array(q0, float) if q0 is not None else pin.neutral(model)
        if self.q0.shape != (model.nq,):
            raise ValueError(f"q0 has {self.q0.size} coordinates; {self.name} has {model.nq}")
        self.hat = hat
        if up is None:
            g = np.asarray(model.gravity.linear, float)
            up = "xyz"[int(np.argmax(np.abs(g)))] if np.linalg.norm(g) > 0 else "z"
        self.up = up
        self.parts = self._make_parts(visual_model)
        self._decimated: dict[int, list[tuple[np.ndarray, np.ndarray]]] = {}

    # ---- parts

    def _moving_joint(self, joint: int) -> bool:
        driven = {self.model.getJointId(j) for j in self.joints}
        return any(j in driven for j in self.model.supports[joint])

    def _make_parts(self, visual_model) -> list[Part]:
        parts = []
        if visual_model is not None:
            for g in visual_model.geometryObjects:
                mesh = geometry_mesh(g.geometry)
                if mesh is None:
                    warnings.warn(f"{g.name}: a {type(g.geometry).__name__} is not drawn", stacklevel=3)
                    continue
                vertices, faces, smooth = mesh
                if len(faces) == 0:
                    continue
                rgba = tuple(float(c) for c in g.meshColor)
                kind = "obstacle" if g.name.startswith("obstacle_") else "robot"
                parts.append(Part(g.name, vertices, faces, rgba, int(g.parentJoint), g.placement,
                                  self._moving_joint(int(g.parentJoint)), smooth, kind))
        if self.hat is not None:
            if not self.model.existFrame(self.hat.frame):
                raise ValueError(f"{self.name} has no frame {self.hat.frame!r} to hold the hat")
            frame = self.model.frames[self.model.getFrameId(self.hat.frame)]
            for name, vertices, faces, local in self.hat.meshes():
                parts.append(Part(name, vertices, faces, tuple(self.hat.rgba), int(frame.parentJoint),
                                  frame.placement * self.hat.placement * local,
                                  self._moving_joint(int(frame.parentJoint)), True, "hat"))
        return parts

    @property
    def triangles(self) -> int:
        """Triangles of all parts at full resolution."""
        return int(sum(len(p.faces) for p in self.parts))

    def meshes(self, max_triangles: int | None = None) -> list[tuple[np.ndarray, np.ndarray]]:
        """(vertices, faces) of every part, decimated so that all parts have about ``max_triangles``.

        Each mesh part keeps the same fraction of its triangles (at least 48 each); the hat and
        tessellated primitives are kept as they are.
        """
        if max_triangles is None or max_triangles >= self.triangles:
            return [(p.vertices, p.faces) for p in self.parts]
        if max_triangles not in self._decimated:
            fixed = sum(len(p.faces) for p in self.parts if p.smooth)
            reducible = self.triangles - fixed
            keep = max(0.0, (max_triangles - fixed) / max(reducible, 1))
            out = []
            for p in self.parts:
                if p.smooth:
                    out.append((p.vertices, p.faces))
                else:
                    out.append(decimate(p.vertices, p.faces, max(48, int(keep * len(p.faces)))))
            self._decimated[max_triangles] = out
        return self._decimated[max_triangles]

    # ---- kinematics

    def configuration(self, q) -> np.ndarray:
        """The full robot's configuration for the moving joints at ``q`` (others at ``q0``)."""
        q = np.asarray(q, float).ravel()
        if q.size != len(self.joints):
            raise ValueError(f"q has {q.size} values; the scene drives {len(self.joints)} joints")
        full = self.q0.copy()
        full[self._q_index] = q
        return full

    def transforms(self, q) -> np.ndarray:
        """(parts, 4, 4) world placements of every part for the moving joints at ``q``."""
        pin.forwardKinematics(self.model, self.data, self.configuration(q))
        out = np.empty((len(self.parts), 4, 4))
        for k, part in enumerate(self.parts):
            out[k] = (self.data.oMi[part.joint] * part.placement).homogeneous
        return out

    def hat_centre(self, q) -> np.ndarray | None:
        """The world position of the hat's middle (see :meth:`HatShape.centre_offset`), or None."""
        if self.hat is None:
            return None
        pin.forwardKinematics(self.model, self.data, self.configuration(q))
        frame = self.model.frames[self.model.getFrameId(self.hat.frame)]
        M = self.data.oMi[frame.parentJoint] * frame.placement * self.hat.placement
        return M.act(self.hat.centre_offset())

    def world_meshes(self, q, meshes=None, only=None) -> list[np.ndarray]:
        """Per part, its triangles in the world: (faces, 3, 3) arrays (``only``: a mask of parts)."""
        meshes = meshes if meshes is not None else self.meshes()
        T = self.transforms(q)
        out = []
        for k, (vertices, faces) in enumerate(meshes):
            if only is not None and not only[k]:
                out.append(None)
                continue
            w = vertices @ T[k, :3, :3].T + T[k, :3, 3]
            out.append(w[faces])
        return out


# ----------------------------------------------------------------------------- plans


@dataclass
class SampledTrajectory:
    """A plan given by samples: ``q`` (len(times), n) linearly interpolated (for tests and caches)."""

    times: np.ndarray
    q: np.ndarray
    planner: str = "sampled"

    def __post_init__(self):
        self.times = np.asarray(self.times, float)
        self.q = np.asarray(self.q, float).reshape(len(self.times), -1)

    @property
    def duration(self) -> float:
        return float(self.times[-1] - self.times[0])

    def sample(self, t) -> dict[str, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float)) + self.times[0]
        return {"q": np.column_stack([np.interp(t, self.times, self.q[:, j]) for j in range(self.q.shape[1])])}


def sample_plans(plans: Mapping[str, object], times_per_plan) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """{name: (times, q)} with ``times_per_plan(duration)`` giving each plan's times."""
    out = {}
    for name, trajectory in plans.items():
        t = np.asarray(times_per_plan(float(trajectory.duration)), float)
        out[name] = (t, np.asarray(trajectory.sample(t)["q"], float))
    return out


# ----------------------------------------------------------------------------- scenes of hatopt's problems


def planar_geometry_model(model: pin.Model, link_radius: float = 0.025, obstacles: Mapping | None = None,
                          rgba=LINK_RGBA) -> pin.GeometryModel:
    """Visual geometry of a planar arm (:func:`hatopt.robots.planar_arm`): a capsule along each link,
    a dark disc at each joint, and ``obstacles`` (a problem scene's ``obstacles``) fixed in the world."""
    import coal

    from hatopt.model.robots import link_lengths

    geom = pin.GeometryModel()
    lengths = link_lengths(model)
    along_x = pin.utils.rotate("y", math.pi / 2)  # coal's capsules and cylinders lie along z
    for i, length in enumerate(lengths):
        joint = i + 1
        g = pin.GeometryObject(f"link{joint}", joint, pin.SE3(along_x, np.array([length / 2, 0.0, 0.0])),
                               coal.Capsule(link_radius, length / 2))
        g.meshColor = np.array(rgba, float)
        geom.addGeometryObject(g)
        disc = pin.GeometryObject(f"joint{joint}", joint, pin.SE3.Identity(),
                                  coal.Cylinder(1.35 * link_radius, 2.6 * link_radius))
        disc.meshColor = np.array(JOINT_RGBA, float)
        geom.addGeometryObject(disc)
    for name, shape in (obstacles or {}).items():
        kind = getattr(shape, "type", None)
        if kind == "circle":
            g = pin.GeometryObject(f"obstacle_{name}", 0, pin.SE3(np.eye(3), np.array([*shape.center_m, 0.0])),
                                   coal.Sphere(shape.radius_m))
        elif kind == "box":
            sx, sy = shape.size_m
            R = pin.utils.rotate("z", math.radians(getattr(shape, "angle_deg", 0.0)))
            g = pin.GeometryObject(f"obstacle_{name}", 0, pin.SE3(R, np.array([*shape.center_m, 0.0])),
                                   coal.Box(sx, sy, min(sx, sy)))
        elif kind == "capsule":
            a, b = np.array(shape.a_m, float), np.array(shape.b_m, float)
            d = b - a
            R = pin.utils.rotate("z", math.atan2(d[1], d[0])) @ along_x
            g = pin.GeometryObject(f"obstacle_{name}", 0, pin.SE3(R, np.array([*(a + b) / 2, 0.0])),
                                   coal.Capsule(shape.radius_m, np.linalg.norm(d) / 2))
        else:
            warnings.warn(f"obstacle {name!r} of type {kind!r} is not drawn", stacklevel=2)
            continue
        g.meshColor = np.array(OBSTACLE_RGBA, float)
        geom.addGeometryObject(g)
    return geom


def scene_from_problem(problem, model: pin.Model | None = None, hat: HatShape | None | bool = True) -> RobotScene:
    """The :class:`RobotScene` of a hatopt problem: for ``example-robot-data`` arms the full robot
    (``example_robot_data.load``) with its visual meshes and ``q0``; for planar arms
    :func:`planar_geometry_model` with the problem's obstacles. ``hat=True``: the problem's hat
    (:func:`hat_from_problem`); False/None: none; a :class:`HatShape`: that one."""
    if hat is True:
        hat = hat_from_problem(problem)
    elif hat is False:
        hat = None
    if not problem.robot.planar:
        from hatopt.model.robots import _example_robot

        robot = _example_robot(problem.robot.name)
        return RobotScene(robot.model, robot.visual_model, problem.robot.joints, q0=robot.q0, hat=hat,
                          up="z", name=problem.robot.name)
    model = model if model is not None else problem.build_model()
    scene = getattr(problem, "scene", None)
    geom = planar_geometry_model(model, scene.link_radius_m if scene is not None else 0.025,
                                 scene.obstacles if scene is not None else None)
    joints = [model.names[j] for j in range(1, model.njoints)]
    return RobotScene(model, geom, joints, hat=hat, name=getattr(problem, "name", model.name))


__all__ = ["HatShape", "Part", "RobotScene", "SampledTrajectory", "brim_edge_placement", "decimate",
           "hat_from_problem", "planar_geometry_model", "sample_plans", "scene_from_problem"]
