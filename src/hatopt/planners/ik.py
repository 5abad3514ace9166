"""Closed-form inverse kinematics of planar 2R and 3R arms.

The arm is read from a ``pinocchio.Model`` built like :func:`hatopt.robots.planar_arm`:
joint 1 at the origin (the shoulder), every joint about z, link i along the x axis of
joint i, the IK frame (``gripper``) at the tip of the last link with its x axis along
that link. The goal is a position ``(x, y)`` of that frame in the world xy-plane and,
for a 3R arm, the angle ``phi`` of its x axis from world x (``phi = q1 + q2 + q3``).

For a 3R arm the wrist point (joint 3) is ``w = p - L3 (cos phi, sin phi)``; for a 2R arm
the wrist point is the goal itself. The first two links put the wrist anywhere in the
annulus ``|L1 - L2| <= |w| <= L1 + L2`` (:func:`reach_annulus`), and

    cos q2 = (|w|^2 - L1^2 - L2^2) / (2 L1 L2),
    q1 = atan2(w_y, w_x) - atan2(L2 sin q2, L1 + L2 cos q2),
    q3 = phi - q1 - q2.

Branches (sign of ``sin q2``; the elbow is the point ``L1 (cos q1, sin q1)``):

* ``"elbow-up"``: ``q2`` in ``(-pi, 0)`` modulo 2 pi. The elbow lies on the left of the
  directed line from the shoulder to the wrist point (counter-clockwise from it). For a
  wrist in front of the shoulder (``w_x > 0``) of an arm whose gravity is -y, that is
  *above* the shoulder-wrist line.
* ``"elbow-down"``: ``q2`` in ``(0, pi)``; the elbow on the right of that line (below it
  when ``w_x > 0``).
* ``"elbow-straight"`` (``q2 = 0``, wrist on the outer circle) and ``"elbow-folded"``
  (``q2 = pi``, wrist on the inner circle): the two branches coincide and a single
  solution is returned. They are the common limit of both branches, so
  :func:`select_branch` accepts them for either branch name.

The labels follow the sign of ``q2``, not the world vertical: when the wrist point is
behind the shoulder (``w_x < 0``) an "elbow-up" solution has its elbow geometrically below
the shoulder-wrist line. This keeps a label attached to one connected set of
configurations; it changes only by passing through a straight or folded elbow.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Sequence

import numpy as np
import pinocchio as pin

from hatopt.model.robots import GRIPPER_FRAME, is_planar_z, link_lengths

ELBOW_UP = "elbow-up"
ELBOW_DOWN = "elbow-down"
ELBOW_STRAIGHT = "elbow-straight"
ELBOW_FOLDED = "elbow-folded"
BRANCHES = (ELBOW_UP, ELBOW_DOWN)
_SINGULAR = (ELBOW_STRAIGHT, ELBOW_FOLDED)

COS_TOL = 1e-12  # |cos q2| may exceed 1 by this much (rounding) before a goal is unreachable
LIMIT_TOL = 1e-12  # rad: a joint this close outside a limit is clipped onto it
_GEOM_TOL = 1e-12  # m / unitless: tolerance of the model-shape checks

TWO_PI = 2.0 * math.pi


class UnreachableGoalError(ValueError):
    """The goal lies outside the arm's workspace; ``distance_m`` says by how much (metres)."""

    def __init__(self, message: str, distance_m: float):
        super().__init__(message)
        self.distance_m = float(distance_m)


class JointLimitError(ValueError):
    """The goal is reachable but every IK branch violates a joint limit.

    ``violations`` lists ``(branch, joint_number, value, limit, excess)`` with 1-based joint
    numbers, the value being the 2 pi-shift of the joint angle nearest to its limits.
    """

    def __init__(self, message: str, violations: list[tuple[str, int, float, float, float]]):
        super().__init__(message)
        self.violations = violations


@dataclass(frozen=True)
class IKSolution:
    q: np.ndarray
    branch: str  # "elbow-up" / "elbow-down" ("elbow-straight" / "elbow-folded" when they coincide)


def _arm_lengths(model: pin.Model, frame: str) -> np.ndarray:
    """Link lengths for the IK, after checking the model has the shape the closed form assumes."""
    if not is_planar_z(model):
        raise ValueError("planar_ik needs a planar arm: every joint revolute about z (robots.is_planar_z is False)")
    n = model.njoints - 1
    if n not in (2, 3) or model.nq != n:
        raise ValueError(f"planar_ik solves planar arms with 2 or 3 joints in closed form, this model has {n}")
    if not model.existFrame(frame):
        raise ValueError(f"the model has no frame named {frame!r}")
    tip = model.frames[model.getFrameId(frame)]
    if tip.parentJoint != n:
        raise ValueError(f"frame {frame!r} is not attached to the last joint (joint {n})")
    if np.linalg.norm(model.jointPlacements[1].translation) > _GEOM_TOL:
        raise ValueError("planar_ik assumes joint 1 at the origin; its placement is offset by "
                         f"{model.jointPlacements[1].translation.tolist()} m")
    placements = [model.jointPlacements[j] for j in range(1, n + 1)] + [tip.placement]
    for k, placement in enumerate(placements):
        what = f"joint {k + 1}" if k < n else f"frame {frame!r}"
        t = placement.translation
        if not np.allclose(placement.rotation, np.eye(3), atol=1e-9) or abs(t[1]) > _GEOM_TOL or t[0] < -_GEOM_TOL:
            raise ValueError(f"planar_ik assumes each link along the previous joint's x axis (robots.planar_arm); "
                             f"the placement of {what} is rotated or off the x axis")
    lengths = link_lengths(model)[: n - 1].tolist() + [float(tip.placement.translation[0])]
    if min(lengths) <= 0:
        raise ValueError(f"link lengths must be positive, read {lengths}")
    return np.array(lengths)


def reach_annulus(model: pin.Model) -> tuple[float, float]:
    """``(r_min, r_max)``: distances from the shoulder the wrist point can reach, in metres.

    The wrist point is the tip of link 2 (joint 3 of a 3R arm, the gripper of a 2R arm);
    the first two links reach exactly the annulus ``|L1 - L2| <= r <= L1 + L2``.
    """
    l1, l2 = _arm_lengths(model, GRIPPER_FRAME)[:2]
    return abs(l1 - l2), l1 + l2


def _wrap(a: float) -> float:
    """Angle in [-pi, pi]."""
    return a - TWO_PI * round(a / TWO_PI)


def _into_limits(a: float, lo: float, hi: float) -> tuple[float, float | None]:
    """Shift ``a`` by a multiple of 2 pi into ``[lo, hi]``.

    Returns ``(value, None)`` on success, choosing the shift of smallest magnitude; otherwise
    ``(value, limit)`` with the shift nearest to the interval and the limit it violates.
    """
    if lo - LIMIT_TOL <= a <= hi + LIMIT_TOL:
        return min(max(a, lo), hi), None
    k_min = np.ceil((lo - LIMIT_TOL - a) / TWO_PI)
    k_max = np.floor((hi + LIMIT_TOL - a) / TWO_PI)
    if k_min <= k_max:
        k = min(max(0.0, k_min), k_max)
        return min(max(a + TWO_PI * k, lo), hi), None
    below, above = a + TWO_PI * k_max, a + TWO_PI * (k_max + 1)  # below < lo, above > hi
    return (below, lo) if lo - below <= above - hi else (above, hi)


def _fmt_goal(p: np.ndarray, angle: float | None) -> str:
    s = f"goal ({p[0]:.2f}, {p[1]:.2f}) m"
    return s if angle is None else f"{s} at {math.degrees(angle):.1f}°"


def planar_ik(
    model: pin.Model,
    position: Sequence[float],
    angle: float | None = None,
    frame: str = GRIPPER_FRAME,
) -> list[IKSolution]:
    """All closed-form IK solutions putting ``frame`` at ``position`` (and, for 3R, at ``angle``).

    ``position`` is ``(x, y)`` in metres (a 3-vector is accepted if z = 0); ``angle`` in
    radians is required for a 3-joint arm and must be ``None`` for a 2-joint arm (which
    controls position only). The model must look like :func:`hatopt.robots.planar_arm`
    (see the module docstring), else ``ValueError``.

    Returns the branches (elbow-up first, then elbow-down; one solution when the elbow is
    straight or folded, see the module docstring for the definitions), each joint angle
    shifted by a multiple of 2 pi into ``[lowerPositionLimit, upperPositionLimit]`` (the
    shift of smallest magnitude from the value in [-pi, pi]). Branches that cannot be
    brought within the limits are dropped.

    Raises :class:`UnreachableGoalError` when the wrist point lies outside the annulus of
    :func:`reach_annulus` by more than the rounding tolerance (``|cos q2| > 1 + 1e-12``),
    and :class:`JointLimitError` when every branch violates a joint limit.
    """
    lengths = _arm_lengths(model, frame)
    n = lengths.size
    p = np.asarray(position, dtype=float).ravel()
    if p.size == 3 and abs(p[2]) <= 1e-9:
        p = p[:2]
    if p.size != 2 or not np.all(np.isfinite(p)):
        raise ValueError(f"position must be a finite (x, y) in the arm's plane, got {np.asarray(position).tolist()}")
    if n == 2:
        if angle is not None:
            raise ValueError("a 2-joint planar arm controls only the position; pass angle=None")
        wrist = p
    else:
        if angle is None or not math.isfinite(angle):
            raise ValueError("a 3-joint planar arm needs a finite goal angle (radians) for the last link")
        angle = float(angle)
        wrist = p - lengths[2] * np.array([math.cos(angle), math.sin(angle)])

    l1, l2 = lengths[0], lengths[1]
    r = math.hypot(wrist[0], wrist[1])
    c2 = (r * r - l1 * l1 - l2 * l2) / (2.0 * l1 * l2)
    if abs(c2) > 1.0 + COS_TOL:
        r_min, r_max = abs(l1 - l2), l1 + l2
        distance = r - r_max if r > r_max else r_min - r
        what = "it" if n == 2 else f"the wrist point ({wrist[0]:.2f}, {wrist[1]:.2f})"
        links = "the two links" if n == 2 else "the first two links"
        raise UnreachableGoalError(
            f"{_fmt_goal(p, angle)} is {distance:.3g} m outside the reachable set: {what} is {r:.3f} m "
            f"from the shoulder, {links} reach {r_min:.3f}–{r_max:.3f} m",
            distance,
        )

    if c2 >= 1.0 - COS_TOL:
        candidates = [(ELBOW_STRAIGHT, 0.0)]
    elif c2 <= -1.0 + COS_TOL:
        candidates = [(ELBOW_FOLDED, math.pi)]
    else:
        q2 = math.acos(c2)
        candidates = [(ELBOW_UP, -q2), (ELBOW_DOWN, q2)]

    lower = np.asarray(model.lowerPositionLimit, dtype=float)
    upper = np.asarray(model.upperPositionLimit, dtype=float)
    solutions: list[IKSolution] = []
    violations: list[tuple[str, int, float, float, float]] = []
    for branch, q2 in candidates:
        q1 = math.atan2(wrist[1], wrist[0]) - math.atan2(l2 * math.sin(q2), l1 + l2 * math.cos(q2))
        q = [_wrap(q1), q2] + ([] if n == 2 else [_wrap(angle - q1 - q2)])
        shifted, bad = [], []
        for j, a in enumerate(q):
            value, limit = _into_limits(a, lower[j], upper[j])
            shifted.append(value)
            if limit is not None:
                bad.append((branch, j + 1, value, limit, abs(value - limit)))
        if bad:
            violations.extend(bad)
        else:
            solutions.append(IKSolution(q=np.array(shifted), branch=branch))

    if not solutions:
        details = "; ".join(
            f"{b}: joint {j} = {v:.2f} rad {'above its upper' if v > lim else 'below its lower'} limit "
            f"{lim:.2f} rad by {e:.2f} rad"
            for b, j, v, lim, e in violations
        )
        raise JointLimitError(
            f"{_fmt_goal(p, angle)} is reachable but every IK branch violates the joint limits: {details}",
            violations,
        )
    return solutions


def select_branch(solutions: Sequence[IKSolution], q_start: Sequence[float], rule: str = "closest") -> IKSolution:
    """Pick one IK solution.

    ``rule="closest"`` (or ``"best"``, which the optimiser's multi-start reads as "all of them"): the solution with the smallest Euclidean joint-space distance
    ``||q - q_start||_2`` (raw difference, no 2 pi wrapping: the joints have to travel
    those angles within their limits); ties go to the earlier solution (elbow-up first).

    ``rule="elbow-up"`` / ``"elbow-down"``: the solution of that branch; a straight or folded
    elbow solution counts as either (it is the limit of both). ``ValueError`` if no
    solution matches, naming the branches that are available.
    """
    if not solutions:
        raise ValueError("no IK solutions to select from")
    if rule in ("closest", "best"):  # "best": the optimiser explores every branch, the baseline the closest
        q0 = np.asarray(q_start, dtype=float).ravel()
        if q0.shape != solutions[0].q.shape:
            raise ValueError(f"q_start has {q0.size} joints, the solutions have {solutions[0].q.size}")
        distances = [float(np.linalg.norm(s.q - q0)) for s in solutions]
        return solutions[int(np.argmin(distances))]
    if rule not in BRANCHES:
        raise ValueError(f"unknown rule {rule!r}; use 'closest', 'elbow-up' or 'elbow-down'")
    for s in solutions:
        if s.branch == rule or s.branch in _SINGULAR:
            return s
    raise ValueError(f"no {rule} solution for this goal (joint limits); available: {[s.branch for s in solutions]}")
