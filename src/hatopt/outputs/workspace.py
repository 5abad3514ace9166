"""Where a planar arm's gripper can be: sampled reachable points, the region where it can
hold a given orientation, and every IK branch of the goal with the joints that exclude it.

Pure computation (numpy, closed-form kinematics, no matplotlib), kept out of the figures
so that it can be tested against Pinocchio and ``planar_ik`` on its own; the workspace
figure (:mod:`hatopt.outputs.plots.workspace`) draws from it.
"""

from __future__ import annotations

import math

import numpy as np

from hatopt.model.robots import link_lengths
from hatopt.planners.ik import JointLimitError, UnreachableGoalError, planar_ik

WORKSPACE_SAMPLES = 200_000


def reachable_points(model, n: int = WORKSPACE_SAMPLES, seed: int = 0) -> np.ndarray:
    """Gripper xy for ``n`` joint vectors drawn uniformly within the model's position limits.

    Closed-form planar forward kinematics (joint 1 at the origin, link i along joint i's x
    axis, as :func:`hatopt.model.robots.planar_arm` builds it); checked against Pinocchio
    in the tests.
    """
    rng = np.random.default_rng(seed)
    lo = np.asarray(model.lowerPositionLimit, float)
    hi = np.asarray(model.upperPositionLimit, float)
    return gripper_positions(model, rng.uniform(lo, hi, size=(n, lo.size)))


def gripper_positions(model, q: np.ndarray) -> np.ndarray:
    """Vectorised planar forward kinematics: gripper xy (m, k x 2) for joint vectors q (k x n)."""
    theta = np.cumsum(np.atleast_2d(q), axis=1)
    lengths = link_lengths(model)
    return np.stack([np.cos(theta) @ lengths, np.sin(theta) @ lengths], axis=1)


def _shift_feasible(a: np.ndarray, lo: float, hi: float, tol: float = 1e-12) -> np.ndarray:
    """True where some a + 2 pi k lies in [lo - tol, hi + tol] (ik._into_limits succeeds)."""
    two_pi = 2 * math.pi
    return np.floor((hi + tol - a) / two_pi) >= np.ceil((lo - tol - a) / two_pi)


def orientation_mask(model, xs, ys, angle: float | None, exact: bool = False):
    """Boolean grid (len(ys), len(xs)): can the gripper be at (x, y) with its x axis at ``angle``?

    True where :func:`hatopt.planners.ik.planar_ik` has a solution within the joint limits.
    With ``exact=True`` it calls ``planar_ik`` at every point (slow); otherwise the same
    closed form is evaluated vectorised (wrist point in the annulus, some branch's joint
    angles shiftable by 2 pi into the limits); the tests check the two agree. For a 2R arm
    pass ``angle=None`` (position only). Returns ``None`` for arms planar_ik does not solve
    (other than 2 or 3 joints). Timing of both: docs/measurements.md.
    """
    xs, ys = np.asarray(xs, float), np.asarray(ys, float)
    n = model.njoints - 1
    if n not in (2, 3):
        return None
    if (n == 3) != (angle is not None):
        raise ValueError("pass an angle for a 3R arm and angle=None for a 2R arm")
    if exact:
        mask = np.zeros((ys.size, xs.size), bool)
        for i, y in enumerate(ys):
            for j, x in enumerate(xs):
                try:
                    mask[i, j] = bool(planar_ik(model, (x, y), angle))
                except (UnreachableGoalError, JointLimitError):
                    pass
        return mask
    lengths = link_lengths(model)
    l1, l2 = lengths[0], lengths[1]
    X, Y = np.meshgrid(xs, ys)
    if n == 3:
        wx, wy = X - lengths[2] * math.cos(angle), Y - lengths[2] * math.sin(angle)
    else:
        wx, wy = X, Y
    c2 = (wx**2 + wy**2 - l1**2 - l2**2) / (2 * l1 * l2)
    reachable = np.abs(c2) <= 1 + 1e-12
    base = np.arccos(np.clip(c2, -1.0, 1.0))
    lo = np.asarray(model.lowerPositionLimit, float)
    hi = np.asarray(model.upperPositionLimit, float)
    ok = np.zeros_like(reachable)
    for q2 in (-base, base):
        q1 = np.arctan2(wy, wx) - np.arctan2(l2 * np.sin(q2), l1 + l2 * np.cos(q2))
        q1 = q1 - 2 * math.pi * np.round(q1 / (2 * math.pi))
        joints = [q1, q2] + ([] if n == 2 else [angle - q1 - q2])
        good = np.ones_like(reachable)
        for k, a in enumerate(joints):
            if k == 2:
                a = a - 2 * math.pi * np.round(a / (2 * math.pi))
            good &= _shift_feasible(a, lo[k], hi[k])
        ok |= good
    return reachable & ok


def fill_sampling_holes(counts: np.ndarray) -> np.ndarray:
    """Give empty histogram cells with at least 5 of 8 non-empty neighbours a count of 0.5.

    Where few joint configurations reach a cell, random sampling leaves isolated empty cells
    inside the reachable set; they are sampling noise, not holes in the workspace.
    """
    filled = counts > 0
    padded = np.pad(filled, 1)
    neighbours = sum(np.roll(np.roll(padded, di, 0), dj, 1)[1:-1, 1:-1]
                     for di in (-1, 0, 1) for dj in (-1, 0, 1) if (di, dj) != (0, 0))
    out = counts.astype(float).copy()
    out[(~filled) & (neighbours >= 5)] = 0.5
    return out


def goal_branches(problem, model):
    """Every IK branch of the goal ignoring joint limits: list of (branch, q, joints outside their limits)."""
    angle = math.radians(problem.goal.orientation_deg) if problem.robot.controls_orientation() else None
    wide = model.copy()
    wide.lowerPositionLimit = np.full(model.nq, -4 * math.pi)
    wide.upperPositionLimit = np.full(model.nq, 4 * math.pi)
    try:
        raw = planar_ik(wide, problem.goal.position_m, angle, frame=problem.goal.frame)
    except (ValueError, UnreachableGoalError):
        return []
    lo, hi = np.asarray(model.lowerPositionLimit), np.asarray(model.upperPositionLimit)
    out = []
    for s in raw:
        q = np.array([(a + math.pi) % (2 * math.pi) - math.pi for a in s.q])
        bad = [i for i in range(q.size) if not _shift_feasible(np.array(q[i]), lo[i], hi[i])]
        out.append((s.branch, q, bad))
    return out
