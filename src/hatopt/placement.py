"""Where a hat rests on a head, worked out from the geometry (``goal: {place_on: head}``).

A planar problem's goal can name an obstacle of its scene instead of a gripper pose. The hat
then ends upright (brim level, crown up: the gripper at 180°), its crown's axis through the
head's top, lowered along that axis until the crown's inside first touches the head:

* a **circle** head (centre c, radius R_h) under an opening of half-width r < R_h: the opening's
  edges meet the circle at height c_y + sqrt(R_h² - r²); if the crown is too shallow for that,
  the inside of its top meets the head's top first (at c_y + R_h - inside height);
* an upright **box** head (half-width W, top y_t): an opening narrower than the box rests on its top
  (y_t); a wider one drops over it until the inside of the top touches (y_t - inside height).

:func:`resting_pose` returns the resting pose (and the gripper pose the IK and the optimiser are
given); ``checks.verify`` measures the result independently (coal at the final configuration).
The last part of the motion is a descent along the crown's axis (``pipeline.path_constraint``,
``checks.verify``): :func:`axis_point` is the point whose lateral deviation is bounded.
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from hatopt.problem.hat import HatSection
from hatopt.problem.obstacles import Box, Circle

REST_ORIENTATION_DEG = 180.0  # brim level, crown (gripper -y) up, the grip on the +x side


@dataclass(frozen=True)
class Resting:
    """The hat at rest on ``obstacle`` (world xy, m)."""

    obstacle: str
    axis_x_m: float  # the crown's axis (vertical) through the head's top
    opening_y_m: float  # the crown's opening (the brim's underside) at rest: the resting height
    head_top_y_m: float
    contact: str  # which part of the crown's inside touches the head, in words
    gripper_position_m: tuple[float, float]
    gripper_orientation_deg: float = REST_ORIENTATION_DEG

    @property
    def depth_m(self) -> float:
        """How far the head reaches into the crown, above the opening."""
        return self.head_top_y_m - self.opening_y_m

    def to_dict(self) -> dict:
        return {**asdict(self), "head_inside_crown_m": self.depth_m}


def resting_pose(section: HatSection, name: str, shape) -> Resting:
    """The resting pose of a hollow hat ``section`` on the obstacle ``shape`` (see the module docstring).

    Raises ``ValueError`` for a solid crown or a turned box (the schema reports both first).
    """
    if not section.hollow:
        raise ValueError("a hat with a solid crown cannot be put on a head")
    r, inside = section.crown_radius, section.inside_height
    if isinstance(shape, Circle):
        (cx, cy), rh = shape.center_m, shape.radius_m
        top = cy + rh
        on_edges = cy + math.sqrt(rh**2 - r**2) if r < rh else -math.inf
        on_top = top - inside
        contact = ("the opening's edges on the head" if on_edges >= on_top else "the inside of the crown's top on "
                   "the head's top")
        opening = max(on_edges, on_top)
    elif isinstance(shape, Box):
        if abs(math.remainder(shape.angle_deg, 180.0)) > 1e-9:
            raise ValueError("a hat rests on an upright box only (angle_deg 0)")
        (cx, cy), (width, height) = shape.center_m, shape.size_m
        top = cy + height / 2
        if r < width / 2:
            opening, contact = top, "the opening's edges on the box's top"
        else:
            opening, contact = top - inside, "the inside of the crown's top on the box's top"
    else:
        raise ValueError(f"a hat cannot rest on a {shape.type}")
    grip = (cx + section.axis_x, opening + section.brim_thickness / 2)
    return Resting(name, float(cx), float(opening), float(top), contact, (float(grip[0]), float(grip[1])))


def axis_point(section: HatSection, origin, rotation) -> np.ndarray:
    """World xy of the crown's axis at the opening, for a gripper at ``origin`` (2,) with the 2x2
    ``rotation`` (numpy or CasADi): the point the descent keeps on the axis."""
    local = np.array([section.axis_x, section.brim_thickness / 2])
    return origin + rotation @ local


def placement_issues(problem) -> list:
    """Problems of ``goal.place_on`` (each naming its field); with none, the goal's resting pose is set."""
    from hatopt.problem.messages import Issue, closest

    at = ("goal", "place_on")
    name = problem.goal.place_on
    if not problem.robot.planar:
        return _spatial_placement_issues(problem)
    if problem.goal.grasp_yaw_deg is not None:
        return [Issue(("goal", "grasp_yaw_deg"), "is for arms in 3-D (a planar arm holds the brim in its plane)")]
    obstacles = problem.scene.obstacles if problem.scene is not None else {}
    if name not in obstacles:
        hint = closest(name, list(obstacles))
        known = f"the scene's obstacles are {', '.join(obstacles)}" if obstacles else "the problem has no scene obstacles"
        return [Issue(at, f"names no obstacle of the scene ({known})" + (f"; did you mean {hint!r}?" if hint else ""),
                      see=(("scene",),) if problem.scene is not None else ())]
    if problem.hat is None:
        return [Issue(at, "needs a hat", see=(("hat",),))]
    section = problem.hat_section()
    if not section.hollow:
        return [Issue(at, "a hat with a solid crown cannot go on a head; give hat.crown (radius_m, height_m, "
                          "wall_m) for a hollow one", see=(("hat",),))]
    shape = obstacles[name]
    if shape.type == "capsule" or (shape.type == "box" and abs(math.remainder(shape.angle_deg, 180.0)) > 1e-9):
        return [Issue(at, f"the hat rests on a circle or an upright box; {name!r} is a "
                          f"{'turned box' if shape.type == 'box' else shape.type}",
                      see=(("scene", "obstacles", name),))]
    problem.goal._rest = resting_pose(section, name, shape)
    return []


def _spatial_placement_issues(problem) -> list:
    """``place_on`` for an arm in 3-D: a link of the robot with collision meshes, a hollow hat;
    with none, the resting pose (``body.resting``) is set on the goal."""
    from hatopt.body.resting import resting_on
    from hatopt.problem.messages import Issue

    at = ("goal", "place_on")
    if problem.hat is None or not problem.hat_section().hollow:
        return [Issue(at, "needs a hat with a hollow crown (hat.brim, hat.crown: radius_m, height_m, wall_m)",
                      see=(("hat",),))]
    yaw = problem.goal.grasp_yaw_deg if problem.goal.grasp_yaw_deg is not None else 0.0
    try:
        problem.goal._rest = resting_on(problem.hat_section(), problem.robot.name, problem.goal.place_on, yaw)
    except ValueError as exc:
        return [Issue(at, str(exc))]
    return []
