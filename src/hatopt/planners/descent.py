"""The hat's final descent onto the head, as path constraints for the optimiser.

With ``goal: {place_on: ...}`` the crown must slide over the head, not sweep through it: over the
last ``descent_time_fraction`` of the motion the crown's axis point (at the opening,
``placement.axis_point``) stays within ``lateral_tol_m`` of the resting axis and the brim within
:data:`LEVEL_TOL_DEG` of level, and that stretch starts at least ``descent_m`` above the resting
height. ``checks.verify`` measures the same thing independently, from Pinocchio's kinematics
of the plan (the last ``descent_m`` of the approach, sampled densely).

Rows are ``c(q) >= lower`` so that they join the clearance rows in one
:class:`~hatopt.planners.collocation.PathConstraint`; each carries a guard for what happens
between the nodes.
"""

from __future__ import annotations

import math

import casadi
import numpy as np

from hatopt.checks.geometry import pair_of
from hatopt.model.robots import GRIPPER_FRAME
from hatopt.model.symbolic import SymbolicModel
from hatopt.planners.collocation import PathConstraint
from hatopt.problem.hat import CONTACT_PARTS, HULL_PARTS

LEVEL_TOL_DEG = 1.0  # the brim's tilt during the descent
LATERAL_GUARD_M = 5e-4  # kept at the nodes beyond the tolerance, for the motion between them
HEIGHT_GUARD_M = 1e-3
# Against the head the hat is put on, the hat rests millimetres from it (brim, the crown's outside:
# >= 0 required) or touches it (the crown's inside: >= -1 mm): smaller clearance guards there.
TARGET_GUARD_M = 1e-3
CONTACT_GUARD_M = 5e-4
WINDOW_GAP = 1e-6  # the hull's rows stop just before the descent's first node


def descent_rows(task, sym):
    """``(function q -> rows, names, lower, windows)`` of the descent constraints of ``task``
    (``task.placement`` set), for :func:`hatopt.pipeline.path_constraint`."""
    if not task.planar:
        return _spatial_descent_rows(task, sym)
    goal, rest = task.problem.goal, task.placement
    section = task.problem.hat_section()
    q = casadi.SX.sym("q", task.model.nq)
    p, R = sym.frame_placement(GRIPPER_FRAME)(q)
    lx, ly = section.axis_x, section.brim_thickness / 2
    x = p[0] + R[0, 0] * lx + R[0, 1] * ly
    y = p[1] + R[1, 0] * lx + R[1, 1] * ly
    # the gripper's x axis is (-1, 0) when level at rest (180 deg): sin of the tilt is its y component
    tilt = R[1, 0]
    lateral = x - rest.axis_x_m
    tol = goal.lateral_tol_m - LATERAL_GUARD_M
    level = math.sin(math.radians(LEVEL_TOL_DEG))
    rows = casadi.vertcat(tol - lateral, tol + lateral, level - tilt, level + tilt,
                          y - rest.opening_y_m - goal.descent_m - HEIGHT_GUARD_M)
    names = ["descent/lateral+", "descent/lateral-", "descent/level+", "descent/level-", "descent/start height"]
    start = 1.0 - goal.descent_time_fraction
    windows = ((start, 1.0),) * 4 + ((start, start),)
    return casadi.Function("descent", [q], [rows], ["q"], ["c"]), names, [0.0] * 5, windows


def with_descent(task, clearance, names: list[str], guard: float) -> PathConstraint:
    """The clearance rows (``clearance``: q -> g, with their ``names``; ``guard`` beyond each pair's
    required clearance, smaller against the head the hat goes on) and the descent rows, as one
    :class:`PathConstraint` (the descent rows in their time windows)."""
    target = task.place_on
    start = 1.0 - task.problem.goal.descent_time_fraction
    lower, clearance_windows = [], []
    for name in names:
        body, obstacle = pair_of(name).split("/")
        if obstacle != target or body.startswith("link"):
            lower.append(guard)
            clearance_windows.append((0.0, 1.0))
        elif body in HULL_PARTS:  # the whole hat (its hull) keeps the margin from the head until the descent
            lower.append(guard)
            clearance_windows.append((0.0, start - WINDOW_GAP))
        else:  # during the descent each part against the head: its own required clearance
            lower.append(CONTACT_GUARD_M if body in CONTACT_PARTS else TARGET_GUARD_M)
            clearance_windows.append((start, 1.0))
    descent, descent_names, descent_lower, windows = descent_rows(task, SymbolicModel(task.model))
    q = casadi.SX.sym("q", task.model.nq)
    both = casadi.Function("path", [q], [casadi.vertcat(clearance(q), descent(q))], ["q"], ["g"])
    return PathConstraint(both, names + descent_names, np.array(lower + descent_lower),
                          tuple(clearance_windows) + windows)


def _spatial_descent_rows(task, sym):
    """The descent in 3-D: the axis point's horizontal offset from the resting axis within a
    square inscribed in the ``lateral_tol_m`` circle, the crown's axis (gripper -y) within
    :data:`LEVEL_TOL_DEG` of vertical (its horizontal components within a square inscribed in
    that cone), the stretch starting ``descent_m`` above the resting height and never going below
    it before the end."""
    goal, rest = task.problem.goal, task.placement
    section = task.problem.hat_section()
    q = casadi.SX.sym("q", task.model.nq)
    p, R = sym.frame_placement(GRIPPER_FRAME)(q)
    local = casadi.DM([section.axis_x, section.brim_thickness / 2, 0.0])
    point = p + casadi.mtimes(R, local)
    tol = (goal.lateral_tol_m - LATERAL_GUARD_M) / math.sqrt(2)
    level = math.sin(math.radians(LEVEL_TOL_DEG)) / math.sqrt(2)
    dx, dy = point[0] - rest.axis_xy_m[0], point[1] - rest.axis_xy_m[1]
    tx, ty = R[0, 1], R[1, 1]  # the gripper's y axis, horizontal part (0 when the crown is upright)
    height = point[2] - rest.opening_z_m
    rows = casadi.vertcat(tol - dx, tol + dx, tol - dy, tol + dy, level - tx, level + tx, level - ty, level + ty,
                          height - goal.descent_m - HEIGHT_GUARD_M, height)
    names = ["descent/x+", "descent/x-", "descent/y+", "descent/y-", "descent/level x+", "descent/level x-",
             "descent/level y+", "descent/level y-", "descent/start height", "descent/not below rest"]
    start = 1.0 - goal.descent_time_fraction
    # not below rest: the hat's rows against the head are off during the descent (above), so without
    # it the crown could pass down through the head and come back up to the goal (G1's round-one
    # optimum did, 12 cm into its torso, 2026-12-22); up to the last node but one (the last is the
    # goal, an equality: the same row there would be degenerate)
    windows = ((start, 1.0),) * 8 + ((start, start), (start, 1.0 - WINDOW_GAP))
    return casadi.Function("descent", [q], [rows], ["q"], ["c"]), names, [0.0] * 10, windows


def head_bodies(body, target: str, above_z: float | None = None) -> set[str]:
    """The links rigidly fixed to ``target`` in the full robot (Talos's head camera ``rgbd_link`` on
    ``head_2_link``): the head the hat comes down over, whose capsules a brim cannot clear there.
    With ``above_z``, only those whose mesh reaches above it (the lowest the hat's capsules come
    at rest): G1's head has no neck joint, so its torso and chest logo are fixed to it too, but
    they stay 8 cm and more below the crown's opening (their rows stay on throughout)."""
    from hatopt.body.resting import head_pieces, head_top

    objects = body.geometry.geometryObjects
    joint = {body.rigid_body[i] for i, g in enumerate(objects) if not body.moving[i] and body.link(i) == target}
    fixed = {body.link(i) for i in range(len(objects)) if not body.moving[i] and body.rigid_body[i] in joint}
    if above_z is None:
        return fixed
    return {link for link in fixed if link == target or head_top(head_pieces(body.robot, link))[2] > above_z}


def descent_heads(task) -> set[str]:
    """The bodies whose rows against the hat's capsules end when the descent starts: the links fixed
    to the head (:func:`head_bodies`) whose mesh reaches above the crown's opening at rest less
    the hat capsules' largest diameter, taken as how far they bulge below the hat's own mesh:
    Talos's camera (17 mm below the opening) is in reach, G1's torso (85 mm) is not."""
    bulge = 2 * max((p.capsule.radius for p in task.body_proxies.proxies if p.body.startswith("hat_")), default=0.0)
    return head_bodies(task.body, task.place_on, task.placement.opening_z_m - bulge)


def body_with_descent(task, clearance, names: list[str], guard: float, kernels=None) -> PathConstraint:
    """The body's capsule rows (``clearance``, ``names`` as ``body.proxies``) and the descent rows:
    the hat's capsules against the head it goes on (and what is fixed to it, :func:`head_bodies`)
    only until the descent starts (then the descent rows keep the crown on the head's axis and
    the gate judges the meshes), every other row throughout."""
    start = 1.0 - task.problem.goal.descent_time_fraction
    proxies = {p.name: p for p in task.body_proxies.proxies}
    head = descent_heads(task)
    windows = []
    for name in names:
        parts = name.split("/")
        bodies = {proxies[part].body for part in parts if part in proxies}
        on_head = len(parts) == 2 and bool(bodies & head) and any(b.startswith("hat_") for b in bodies)
        windows.append((0.0, start - WINDOW_GAP) if on_head else (0.0, 1.0))
    descent, descent_names, descent_lower, descent_windows = descent_rows(task, SymbolicModel(task.model))
    q = casadi.SX.sym("q", task.model.nq)
    both = casadi.Function("path", [q], [casadi.vertcat(clearance(q), descent(q))], ["q"], ["g"])
    return PathConstraint(both, names + descent_names, np.array([guard] * len(names) + descent_lower),
                          tuple(windows) + descent_windows, lazy_windows=True, kernels=kernels)
