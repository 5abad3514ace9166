"""Where a hat rests on a humanoid's head in 3-D, worked out from the head's collision meshes.

``goal: {place_on: head_2_link, grasp_yaw_deg: -15}`` for an arm cut out of a humanoid: the hat
ends level (its crown's axis vertical), the axis through the head's top (the highest point of
the named link's collision meshes in the robot's reference pose), and lowered along that axis
until it first touches the head. The height is found by bisection on coal's collision test
between the hat's own pieces (``body.hat_shape.hat_meshes``, the gate's hat) and the head's
meshes, to :data:`HEIGHT_TOL_M`: the resting height is the lowest height at which nothing of
the hat touches the head, so the gate sees it just touching there.

The grip is where the gripper holds the brim's edge: the gripper's x axis (from the grip to
the crown's axis) points along the world yaw ``grasp_yaw_deg``, its y axis straight down.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import coal
import numpy as np
import pinocchio as pin

from hatopt.body.hat_shape import hat_meshes
from hatopt.body.meshes import solid

HEIGHT_TOL_M = 1e-5
SCAN_STEP_M = 2e-3  # finer than any part of the hat (walls 5 mm, brim 1 cm)


@dataclass(frozen=True)
class SpatialResting:
    """The hat at rest on the link ``obstacle`` (world frame, m)."""

    obstacle: str
    axis_xy_m: tuple[float, float]  # the crown's axis (vertical) through the head's top
    opening_z_m: float  # the crown's opening (the brim's underside) at rest: the resting height
    head_top_z_m: float
    contact: str  # which piece of the hat touches the head first
    grasp_yaw_deg: float
    gripper_position_m: tuple[float, float, float]
    gripper_rpy_deg: tuple[float, float, float]

    @property
    def depth_m(self) -> float:
        """How far the head reaches into the crown, above the opening."""
        return self.head_top_z_m - self.opening_z_m

    def rotation(self) -> np.ndarray:
        return gripper_rotation(self.grasp_yaw_deg)

    def to_dict(self) -> dict:
        return {**asdict(self), "head_inside_crown_m": self.depth_m}


def gripper_rotation(yaw_deg: float) -> np.ndarray:
    """The gripper at rest: x horizontal along ``yaw_deg`` (grip -> axis), y straight down."""
    return pin.rpy.rpyToMatrix(math.radians(-90.0), 0.0, math.radians(yaw_deg))


def head_pieces(robot: str, link: str) -> list[tuple[object, pin.SE3]]:
    """``(coal geometry, world placement)`` of every collision piece of ``link`` in the robot's
    reference pose. Raises ``ValueError`` naming the links that have collision pieces."""
    from hatopt.model.robots import _example_robot

    full = _example_robot(robot)
    model, geom = full.model, full.collision_model
    data, gdata = model.createData(), geom.createData()
    pin.updateGeometryPlacements(model, data, geom, gdata, full.q0)
    pieces = [(g.geometry, gdata.oMg[i]) for i, g in enumerate(geom.geometryObjects)
              if model.frames[g.parentFrame].name == link]
    if not pieces:
        links = sorted({model.frames[g.parentFrame].name for g in geom.geometryObjects})
        raise ValueError(f"{robot} has no collision mesh on a link {link!r}; links with one: {', '.join(links)}")
    return pieces


def head_top(pieces) -> np.ndarray:
    """The highest point (world) of the pieces' solids."""
    best = None
    for shape, M in pieces:
        points = solid(shape).points @ M.rotation.T + M.translation
        top = points[np.argmax(points[:, 2])]
        if best is None or top[2] > best[2]:
            best = top
    return np.asarray(best, float)


def _gripper_at(section, axis_xy, opening_z: float, rotation: np.ndarray) -> pin.SE3:
    """The gripper's pose that puts the crown's axis point at the opening on (axis_xy, opening_z)."""
    local = np.array([section.axis_x, section.brim_thickness / 2, 0.0])  # the axis at the brim's underside
    point = np.array([axis_xy[0], axis_xy[1], opening_z])
    return pin.SE3(rotation, point - rotation @ local)


def resting_on(section, robot: str, link: str, grasp_yaw_deg: float) -> SpatialResting:
    """The resting pose of the hollow hat ``section`` on ``robot``'s ``link`` (module docstring)."""
    pieces = head_pieces(robot, link)
    top = head_top(pieces)
    rotation = gripper_rotation(grasp_yaw_deg)
    hat = [(name, mesh) for name, mesh, _, _ in hat_meshes(section)]
    request, result = coal.CollisionRequest(), coal.CollisionResult()

    def touching(z: float) -> list[str]:
        M = _gripper_at(section, top[:2], z, rotation)
        Mt = coal.Transform3s(M.rotation, M.translation)
        hits = []
        for name, mesh in hat:
            for shape, P in pieces:
                result.clear()
                if coal.collide(mesh, Mt, shape, coal.Transform3s(P.rotation, P.translation), request, result):
                    hits.append(name)
                    break
        return hits

    high = top[2] + 0.01  # the opening above the head's top: nothing touches
    if touching(high):
        raise ValueError(f"the hat touches {link} even above its top")
    low = high  # step down to the first touch (not monotone further down: the hat would pass the head)
    while not touching(low):
        high, low = low, low - SCAN_STEP_M
        if low < top[2] - section.crown_height - section.brim_radius:
            raise ValueError(f"the hat slides over {link} without touching it (the crown is wider than the head)")
    while high - low > HEIGHT_TOL_M:
        mid = (high + low) / 2
        if touching(mid):
            low = mid
        else:
            high = mid
    contact = ", ".join(touching(low)) or "?"
    grip = _gripper_at(section, top[:2], high, rotation)
    rpy = np.degrees(pin.rpy.matrixToRpy(grip.rotation))
    return SpatialResting(link, (float(top[0]), float(top[1])), float(high), float(top[2]), contact,
                          float(grasp_yaw_deg), tuple(float(v) for v in grip.translation),
                          tuple(float(v) for v in rpy))
