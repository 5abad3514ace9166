"""Is the hat on the head? The resting condition and the final descent, measured from a plan.

For ``goal: {place_on: head}`` (planar; in 3-D the same on the head link's meshes), independently of how the goal pose was computed
(``hatopt.placement``) and of the optimiser's constraints (``planners.descent``):

* **resting** at the plan's final configuration (``pin.framesForwardKinematics``): the crown's
  axis through the head's top (the circle's or the upright box's centre line) within
  :data:`AXIS_TOL_M`, the brim level within :data:`LEVEL_TOL_DEG`, and the crown's inside
  touching the head: coal's smallest distance between the crown's inner parts and the head in
  [-``CONTACT_PENETRATION_M``, :data:`TOUCH_TOL_M`] (touching, not hovering, not pressed in);
* **descent**: the crown's axis point (at the opening) sampled at :data:`RATE_HZ` over the final
  ``descent_m`` of its approach (from the last time it was that far above its final height):
  its largest distance from the axis must stay within ``lateral_tol_m``, and the hat must have
  been that high at all (a hat slid in sideways never was).
"""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin

from hatopt.checks.geometry import CONTACT_PENETRATION_M, CoalScene
from hatopt.model.robots import GRIPPER_FRAME
from hatopt.problem.hat import CONTACT_PARTS

AXIS_TOL_M = 5e-3
LEVEL_TOL_DEG = 1.0
TOUCH_TOL_M = 5e-4
RATE_HZ = 1000.0
TOL = 1e-6  # numerical slack on every threshold


def _axis_poses(model, section, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World position of the crown's axis point at the opening (n, 3) and the gripper's rotation
    (n, 3, 3) at each configuration of ``qs`` (Pinocchio's forward kinematics)."""
    data = model.createData()
    fid = model.getFrameId(GRIPPER_FRAME)
    local = np.array([section.axis_x, section.brim_thickness / 2, 0.0])
    points, rotations = [], []
    for q in np.atleast_2d(qs):
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        points.append(M.rotation @ local + M.translation)
        rotations.append(M.rotation.copy())
    return np.array(points), np.array(rotations)


def axis_points(model, section, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World xy of the crown's axis point at the opening, and the brim's tilt (rad, 0 = level with
    the grip on the +x side), at each configuration of ``qs``."""
    points, rotations = _axis_poses(model, section, qs)
    x_axis = rotations[:, :2, 0]  # the gripper's x points along -x at rest
    return points[:, :2], np.arctan2(-x_axis[:, 1], -x_axis[:, 0])


def head_axis_x(shape) -> float:
    """The vertical line through the head's top: the centre's x (circle, upright box)."""
    return float(shape.center_m[0])


def check_placement(task, trajectory) -> tuple[dict, list[str]]:
    """``(figures, violations)`` of the resting condition and the descent (see the module docstring)."""
    if not task.planar:
        return _check_spatial(task, trajectory)
    problem, model = task.problem, task.model
    goal, section = problem.goal, problem.hat_section()
    shape = problem.scene.obstacles[goal.place_on]

    q_end = trajectory.sample([trajectory.duration])["q"][0]
    (point,), (tilt,) = axis_points(model, section, q_end[None])
    axis_x = head_axis_x(shape)
    offset = float(point[0] - axis_x)
    scene = CoalScene(model, problem.scene, problem.hat)
    distances = dict(zip(scene.pairs, scene.distances(q_end)))
    contact = min(distances[f"{part}/{goal.place_on}"] for part in CONTACT_PARTS)
    figures = {"axis_offset_m": offset, "brim_tilt_deg": math.degrees(tilt), "crown_inside_distance_m": contact,
               "opening_y_m": float(point[1])}
    times = _sample_times(trajectory)
    points, tilts = axis_points(model, section, trajectory.sample(times)["q"])
    return judged(goal, figures, abs(offset), abs(math.degrees(tilt)), contact, times, points[:, 1],
                  np.abs(points[:, 0] - axis_x), np.degrees(np.abs(tilts)))


def _sample_times(trajectory) -> np.ndarray:
    t0 = float(trajectory.knots[0])
    return t0 + np.linspace(0.0, trajectory.duration, max(2, math.ceil(trajectory.duration * RATE_HZ) + 1))


def judged(goal, figures: dict, offset: float, tilt_deg: float, contact: float, times, heights, laterals,
           tilts_deg) -> tuple[dict, list[str]]:
    """``(figures, violations)`` from the measurements: at rest the axis ``offset`` from the head's
    top, the brim's ``tilt_deg`` and the crown's inside ``contact`` distance; along the motion,
    per sample time, the axis point's height, its distance from the head's axis and the tilt."""
    violations = []
    if offset > AXIS_TOL_M + TOL:
        violations.append(f"resting: the crown's axis is {offset * 1000:.1f} mm from the {goal.place_on}'s top")
    if tilt_deg > LEVEL_TOL_DEG + TOL:
        violations.append(f"resting: the brim is tilted {tilt_deg:.2f}° (at most {LEVEL_TOL_DEG:g}°)")
    if contact > TOUCH_TOL_M + TOL:
        violations.append(f"resting: the crown's inside is {contact * 1000:.2f} mm above the {goal.place_on}, "
                          f"not on it")
    elif contact < -CONTACT_PENETRATION_M - TOL:
        violations.append(f"resting: the crown's inside presses {-contact * 1000:.2f} mm into the {goal.place_on} "
                          f"(at most {CONTACT_PENETRATION_M * 1000:g} mm)")
    above = np.flatnonzero(heights - heights[-1] >= goal.descent_m)
    if above.size == 0:
        figures["descent"] = None
        violations.append(f"descent: the hat is never {goal.descent_m * 100:g} cm above its resting height, so it "
                          f"does not come down onto the {goal.place_on} along the crown's axis")
        return figures, violations
    start = int(above[-1])
    worst = start + int(np.argmax(laterals[start:]))
    figures["descent"] = {"from_time_s": float(times[start]), "max_lateral_m": float(laterals[worst]),
                          "at_time_s": float(times[worst]), "max_tilt_deg": float(np.max(tilts_deg[start:]))}
    if laterals[worst] > goal.lateral_tol_m + TOL:
        violations.append(f"descent: the crown's axis strays {laterals[worst] * 1000:.1f} mm from the "
                          f"{goal.place_on}'s axis at {times[worst]:.3f} s, over the last "
                          f"{goal.descent_m * 100:g} cm (at most {goal.lateral_tol_m * 1000:g} mm)")
    return figures, violations


def axis_points_3d(model, section, qs: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """World position of the crown's axis point at the opening, and the crown's axis tilt from
    vertical (deg), at each configuration of ``qs`` (an arm in 3-D)."""
    points, rotations = _axis_poses(model, section, qs)
    up = -rotations[:, :, 1]  # the crown's axis, from the opening to the top
    return points, np.degrees(np.arctan2(np.hypot(up[:, 0], up[:, 1]), up[:, 2]))


def _contact_distance(task, q) -> float:
    """The smallest signed mesh clearance (the gate's, ``body.mesh_clearance``) between the crown's
    inside and the head it is put on, at configuration q."""
    gate, body = task.body_gate, task.body
    pairs = [p for p in body.pairs if p.required_m < 0]
    geom_data = body.geometry.createData()
    pin.updateGeometryPlacements(gate.model, gate.data, body.geometry, geom_data, np.asarray(q, float))
    return min(gate.signed(p.first, p.second, geom_data.oMg[p.first], geom_data.oMg[p.second]) for p in pairs)


def _check_spatial(task, trajectory) -> tuple[dict, list[str]]:
    """:func:`check_placement` for an arm in 3-D: the head is the link ``goal.place_on``, its axis
    the vertical through its top (``body.resting.head_top`` of its meshes, recomputed here)."""
    from hatopt.body.resting import head_pieces, head_top

    problem, model = task.problem, task.model
    goal, section = problem.goal, problem.hat_section()
    top = head_top(head_pieces(problem.robot.name, goal.place_on))
    q_end = trajectory.sample([trajectory.duration])["q"][0]
    (point,), (tilt,) = axis_points_3d(model, section, q_end[None])
    offset = float(np.hypot(*(point[:2] - top[:2])))
    contact = _contact_distance(task, q_end)
    figures = {"axis_offset_m": offset, "brim_tilt_deg": float(tilt), "crown_inside_distance_m": contact,
               "opening_z_m": float(point[2]), "head_top_m": [float(v) for v in top]}
    times = _sample_times(trajectory)
    points, tilts = axis_points_3d(model, section, trajectory.sample(times)["q"])
    return judged(goal, figures, offset, float(tilt), contact, times, points[:, 2],
                  np.hypot(points[:, 0] - top[0], points[:, 1] - top[1]), tilts)
