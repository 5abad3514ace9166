"""Obstacles that make a problem impossible, found before any solver runs.

Three cases no plan can get round, each with its reason in words:

* an obstacle within ``link_radius_m + margin_m`` of the shoulder (joint 1): that part of the
  first link never moves, so no configuration keeps the clearance; this is also where a margin
  or a link radius that no motion can keep (``margin_m: 1e308``, ``link_radius_m: 1e9``) shows;
* the arm and hat at the start closer to an obstacle than the margin: every plan starts there;
* every goal configuration (each IK solution of the goal pose) closer than the margin: every
  plan ends at one of them.

The distances are the verifier's own (coal on the extruded shapes, ``checks.geometry``), except
at the shoulder, a point, where the obstacle's exact signed distance is used, so that absurd
sizes are caught before any shape is built from them.
"""

from __future__ import annotations

import math

import numpy as np

from hatopt.checks.geometry import required_clearance, CoalScene, obstacle_bodies, sd_exact

CLEARANCE_TOL_M = 1e-6  # as the verifier's gate (checks.verify)


def _point_distance(body, point: np.ndarray) -> float:
    """Signed distance from a world point of the plane to a fixed obstacle (negative inside)."""
    x, y, angle = body.pose
    c, s = math.cos(angle), math.sin(angle)
    d = point - np.array([x, y])
    local = np.array([[c * d[0] + s * d[1], -s * d[0] + c * d[1]]])
    return float(sd_exact(local, body.hx, body.hy, body.radius)[0])


def fixed_part_reasons(model, scene) -> list[str]:
    """Obstacles within reach of the shoulder, which no motion moves (see the module's docstring)."""
    shoulder = np.asarray(model.jointPlacements[1].translation, float)[:2]
    keep = scene.link_radius_m + scene.margin_m
    reasons = []
    for body in obstacle_bodies(scene):
        distance = _point_distance(body, shoulder)
        if distance < keep - CLEARANCE_TOL_M:
            where = (f"contains the shoulder ({-distance:.3g} m deep)" if distance < 0
                     else f"is {distance:.3g} m from the shoulder")
            reasons.append(f"obstacle {body.name!r} {where}, which never moves (joint 1); the first link must keep "
                           f"scene.link_radius_m + scene.margin_m = {keep:.3g} m from it there: no motion keeps "
                           f"the clearance")
    return reasons


def _too_close(checker: CoalScene, q, scene, target: str | None) -> tuple[float, str, float] | None:
    """The pair furthest below the clearance it must keep at ``q`` (``geometry.required_clearance``:
    the margin, or contact where the hat rests on its target), or None when every pair keeps it."""
    if not checker.pairs:
        return None
    distances = checker.distances(q)
    required = np.array([required_clearance(*name.split("/", 1), scene, target) for name in checker.pairs])
    k = int(np.argmin(distances - required))
    return (float(distances[k]), checker.pairs[k], float(required[k])) \
        if distances[k] < required[k] - CLEARANCE_TOL_M else None


def _words(distance: float, pair: str, required: float) -> str:
    apart = f"overlap by {-distance * 1000:.1f} mm" if distance < 0 else f"are {distance * 1000:.1f} mm apart"
    keep = "of scene.margin_m" if required > 0 else "allowed there"
    return f"{pair.replace('/', ' and ')} {apart}, below the {required * 1000:g} mm {keep}"


def scene_reasons(task, solutions) -> list[str]:
    """Why the task's obstacles make it impossible (empty when they do not): the shoulder, the
    start, every goal configuration in ``solutions`` (IK solutions within the limits)."""
    scene = task.scene
    if scene is None or not scene.obstacles:
        return []
    fixed = fixed_part_reasons(task.model, scene)
    if fixed:
        return fixed
    checker = CoalScene(task.model, scene, task.hat)
    reasons = []
    start = _too_close(checker, task.q_start, scene, task.place_on)
    if start is not None:
        reasons.append(f"at the start, {_words(*start)}: every plan starts there")
    ends = [(s, _too_close(checker, s.q, scene, task.place_on)) for s in solutions]
    if ends and all(close is not None for _, close in ends):
        detail = "; ".join(f"{s.branch}: {_words(*close)}" for s, close in ends)
        reasons.append(f"at the goal, every configuration of the goal pose is too close to an obstacle ({detail})")
    return reasons
