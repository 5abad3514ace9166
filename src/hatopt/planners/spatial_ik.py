"""Numerical inverse kinematics of fixed-base serial arms in 3-D (position or full pose).

Method: Levenberg–Marquardt on the frame error, from several starts. For a 6-D task
(``rotation`` given) the error is ``e = log6(oMgoal^-1 oMf)``, the twist taking the goal
pose to the current one expressed in the frame itself, and its Jacobian is
``Jlog6(oMgoal^-1 oMf) @ J_LOCAL``; for a 3-D task (``rotation=None``) it is the world
position error ``p - p_goal`` with the linear rows of the ``LOCAL_WORLD_ALIGNED`` Jacobian.
The step ``dq = -J^T (J J^T + lambda I)^-1 e`` uses the damping ``lambda = |e|^2 + 1e-12``
(Sugihara's choice): large steps are tamed far from the goal, and the iteration becomes
Gauss–Newton, converging quadratically, as ``e -> 0``. Joint limits are enforced by clipping
``q`` onto ``[lowerPositionLimit, upperPositionLimit]`` after every step (``nq == nv``, so a
step is a plain addition).

Starts, for determinism: ``q_start`` (clipped into the limits), the midpoint of the limits,
then ``seeds - 2`` configurations drawn uniformly within the limits by
``np.random.default_rng(rng_seed)``. A limit that is infinite (or beyond 1e6) counts as
``-pi`` / ``pi`` for the midpoint and the draws.

Errors: when no start converges, the starts are solved again without the limits. If one of
those converges, its revolute joints are shifted by multiples of 2 pi towards the limits;
a result inside them is a valid solution and is returned, otherwise the limits are what
stopped these starts and :class:`~hatopt.ik.JointLimitError` lists the violations of the
least violating unlimited solution. If nothing converges even without limits,
:class:`~hatopt.ik.UnreachableGoalError` reports the smallest position error reached within
the limits (metres) as ``distance_m``. Both verdicts are about the starts tried, as for any
local method: more ``seeds`` may still find a solution (the default 16 missed none of 150
random reachable poses, 3-D or 6-D, on the 7-DOF Talos and Panda arms; one seed often does).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hatopt.planners.ik import IKSolution, JointLimitError, UnreachableGoalError

SAME_Q = 1e-6  # rad: solutions closer than this (max |dq|) are one solution
_UNBOUNDED = 1e6  # rad: a limit beyond this is no limit when seeding
_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
TWO_PI = 2.0 * np.pi


def _starts(q_start, lo, hi, seeds: int, rng_seed: int) -> list[np.ndarray]:
    """``q_start``, the middle of the limits, then uniform draws within them (all clipped into the limits)."""
    lo_s = np.where(np.abs(lo) < _UNBOUNDED, lo, -np.pi)
    hi_s = np.where(np.abs(hi) < _UNBOUNDED, hi, np.pi)
    rng = np.random.default_rng(rng_seed)
    starts = [q_start, 0.5 * (lo_s + hi_s)] + [rng.uniform(lo_s, hi_s) for _ in range(seeds - 2)]
    return [np.clip(s, lo, hi) for s in starts[:seeds]]


class _Task:
    """The frame error of one goal and its Jacobian (see the module docstring)."""

    def __init__(self, model: pin.Model, frame: str, goal: pin.SE3, full: bool):
        self.model, self.data, self.fid = model, model.createData(), model.getFrameId(frame)
        self.goal, self.full = goal, full

    def error(self, q: np.ndarray) -> tuple[np.ndarray, float, float]:
        """``(e, position error in m, orientation error in rad)`` at ``q``."""
        pin.framesForwardKinematics(self.model, self.data, q)
        oMf = self.data.oMf[self.fid]
        dp = oMf.translation - self.goal.translation
        dr = float(np.linalg.norm(pin.log3(self.goal.rotation.T @ oMf.rotation)))
        e = pin.log6(self.goal.actInv(oMf)).vector if self.full else dp
        return e, float(np.linalg.norm(dp)), dr

    def solve(self, q: np.ndarray, lo, hi, tol: float, max_iter: int) -> tuple[np.ndarray, float, float, float]:
        """Iterate from ``q``; return ``(q, |e|, position error, orientation error)`` of the last iterate."""
        for it in range(max_iter + 1):
            e, dp, dr = self.error(q)
            if np.linalg.norm(e) < tol or it == max_iter:
                return q, float(np.linalg.norm(e)), dp, dr
            if self.full:
                J = pin.Jlog6(self.goal.actInv(self.data.oMf[self.fid])) @ pin.computeFrameJacobian(
                    self.model, self.data, q, self.fid, pin.LOCAL)
            else:
                J = pin.computeFrameJacobian(self.model, self.data, q, self.fid, pin.LOCAL_WORLD_ALIGNED)[:3]
            damping = (e @ e + 1e-12) * np.eye(J.shape[0])
            dq = -J.T @ np.linalg.solve(J @ J.T + damping, e)
            blocked = ((q <= lo) & (dq < 0)) | ((q >= hi) & (dq > 0))
            if blocked.any():  # joints pushed into their limits: solve with the others only
                J = J * ~blocked
                dq = -J.T @ np.linalg.solve(J @ J.T + damping, e)
            q = np.clip(q + dq, lo, hi)


def spatial_ik(model: pin.Model, frame: str, position, rotation: np.ndarray | None, q_start,
               seeds: int = 16, tol: float = 1e-10, max_iter: int = 200, rng_seed: int = 0) -> list[IKSolution]:
    """Joint configurations putting ``frame`` at world ``position`` (m) and, unless ``None``, ``rotation``.

    Returns the distinct solutions (max |dq| >= 1e-6 apart) found from the ``seeds`` starts
    of the module docstring, nearest to ``q_start`` first (``||q - q_start||``), each named
    ``"seed-k"`` after the first start that reached it. Every ``q`` is within the limits and
    has a residual below ``tol`` (metres, radians; the norm of the 3- or 6-vector error).
    Raises ``ValueError`` for a model with ``nq != nv``, an unknown frame or a bad goal,
    :class:`JointLimitError` / :class:`UnreachableGoalError` when no start converges.
    """
    if model.nq != model.nv or not model.existFrame(frame) or seeds < 1:
        raise ValueError(f"spatial_ik needs nq == nv (got {model.nq}, {model.nv}), an existing frame "
                         f"(got {frame!r}) and seeds >= 1 (got {seeds})")
    p, full = np.asarray(position, dtype=float).reshape(3), rotation is not None
    R = np.asarray(rotation, dtype=float).reshape(3, 3) if full else np.eye(3)
    if not (np.all(np.isfinite(p)) and np.allclose(R.T @ R, np.eye(3), atol=1e-9) and np.linalg.det(R) > 0):
        raise ValueError(f"position must be finite and rotation a rotation matrix, got {p.tolist()}, {R.tolist()}")
    task = _Task(model, frame, pin.SE3(R, p), full)
    lo, hi = model.lowerPositionLimit.copy(), model.upperPositionLimit.copy()
    q0 = np.asarray(q_start, dtype=float).reshape(model.nq)
    starts = _starts(q0, lo, hi, seeds, rng_seed)
    runs = [task.solve(s, lo, hi, tol, max_iter) for s in starts]
    found = [(k, q) for k, (q, res, _, _) in enumerate(runs) if res < tol]
    if not found:
        found = _outside_limits(task, model, f"{_goal(p, full)} for frame {frame!r}", starts, lo, hi, tol, max_iter)
    if not found:
        _, _, dp, dr = min(runs, key=lambda r: r[2])  # the start ending nearest the goal position
        raise UnreachableGoalError(f"{_goal(p, full)} not reached by frame {frame!r}: the closest of {seeds} starts "
                                   f"stays {dp:.3g} m away" + (f" (orientation error {dr:.3g} rad)" if full else ""), dp)
    unique: list[IKSolution] = []
    for k, q in found:
        if all(np.max(np.abs(q - s.q)) >= SAME_Q for s in unique):
            unique.append(IKSolution(q=q, branch=f"seed-{k}"))
    return sorted(unique, key=lambda s: float(np.linalg.norm(s.q - q0)))


def _goal(p: np.ndarray, full: bool) -> str:
    x, y, z = np.round(p, 3) + 0.0  # + 0.0 turns -0.0 into 0.0
    return f"goal position ({x:.3f}, {y:.3f}, {z:.3f}) m" + (" and orientation" if full else "")


def _outside_limits(task: _Task, model: pin.Model, goal: str, starts, lo, hi, tol, max_iter):
    """Solutions found by solving without limits and shifting revolute joints by 2 pi into them.

    Returns ``[(start index, q)]`` (empty when nothing converges without limits either);
    raises :class:`JointLimitError` when solutions exist but none fits in the limits.
    """
    revolute, names = np.zeros(model.nq, dtype=bool), [""] * model.nq  # per coordinate of q
    for j in range(1, model.njoints):
        idx, nq = model.joints[j].idx_q, model.joints[j].nq
        revolute[idx:idx + nq] = model.joints[j].shortname() in _REVOLUTE
        names[idx:idx + nq] = [model.names[j]] * nq
    shift = revolute & np.isfinite(lo)
    base = np.where(shift, lo, 0.0)  # finite lower limits of the revolute joints, where the shifts start
    inf = np.full(model.nq, np.inf)
    free = []
    for k, s in enumerate(starts):
        q, res, _, _ = task.solve(s, -inf, inf, tol, max_iter)
        if res < tol:
            v = base + np.mod(q - base, TWO_PI)  # in [lo, lo + 2 pi); one turn lower if nearer the limits
            v = np.where((v > hi) & (lo - (v - TWO_PI) < v - hi), v - TWO_PI, v)
            free.append((k, np.where(shift, v, q)))
    fits = [(k, q) for k, q in free if np.all((q >= lo) & (q <= hi)) and np.linalg.norm(task.error(q)[0]) < tol]
    if fits or not free:
        return fits
    excess = [np.maximum(lo - q, 0) + np.maximum(q - hi, 0) for _, q in free]
    best = int(np.argmin([e.sum() for e in excess]))
    k, q = free[best]
    violations = [(f"seed-{k}", j + 1, float(q[j]), float(lo[j] if q[j] < lo[j] else hi[j]), float(excess[best][j]))
                  for j in np.flatnonzero(excess[best])]
    raise JointLimitError(
        f"{goal}: no start converges within the joint limits, without them start {k} converges with the least "
        "violation: "
        + "; ".join(f"joint {j} ({names[j - 1]}) = {v:.3f} {'above its upper' if v > lim else 'below its lower'} "
                    f"limit {lim:.3f} by {e:.3g} (rad)" for _, j, v, lim, e in violations), violations)
