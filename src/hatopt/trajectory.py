"""One trajectory type for every planner, so that one verifier judges them all alike.

A trajectory is a function of time giving joint positions q, velocities v, accelerations a
and torques tau, plus the knot times that split it into intervals (the verifier
re-integrates each interval on its own). Two kinds exist:

* :class:`QuinticTrajectory` — the baseline: a quintic rest-to-rest polynomial per joint,
  torques by exact inverse dynamics (``pin.rnea``) at any time;
* :class:`HermiteSimpsonTrajectory` — a direct-collocation plan: values at knots and interval
  midpoints, interpolated the way Hermite–Simpson implies (q and v cubic Hermite, a and tau
  quadratic through knot, midpoint, knot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


class Trajectory:
    """Time-parametrised joint motion on ``[0, duration]``; arrays are (len(t), n)."""

    planner: str
    knots: np.ndarray

    @property
    def duration(self) -> float:
        return float(self.knots[-1] - self.knots[0])

    def sample(self, t) -> dict[str, np.ndarray]:
        """q, v, a, tau at the times ``t`` (a 1-D array)."""
        raise NotImplementedError

    def dense_times(self, per_interval: int) -> np.ndarray:
        """``per_interval`` uniform samples in every interval plus the final time."""
        s = np.arange(per_interval) / per_interval
        h = np.diff(self.knots)
        return np.concatenate([(self.knots[:-1, None] + h[:, None] * s).ravel(), self.knots[-1:]])


def quintic_blend(s: np.ndarray):
    """Rest-to-rest quintic 10s^3 - 15s^4 + 6s^5 and its first two derivatives in s."""
    return (
        10 * s**3 - 15 * s**4 + 6 * s**5,
        30 * s**2 - 60 * s**3 + 30 * s**4,
        60 * s - 180 * s**2 + 120 * s**3,
    )


@dataclass
class QuinticTrajectory(Trajectory):
    """Rest-to-rest quintic in joint space from ``q0`` to ``q1`` over ``duration`` seconds."""

    model: pin.Model
    q0: np.ndarray
    q1: np.ndarray
    total_time: float
    intervals: int = 50
    planner: str = "baseline"

    def __post_init__(self):
        self.knots = np.linspace(0.0, self.total_time, self.intervals + 1)
        self._data = self.model.createData()

    def sample(self, t) -> dict[str, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        s = np.clip(t / self.total_time, 0.0, 1.0)
        b, db, ddb = quintic_blend(s)
        dq = self.q1 - self.q0
        q = self.q0 + b[:, None] * dq
        v = (db / self.total_time)[:, None] * dq
        a = (ddb / self.total_time**2)[:, None] * dq
        tau = np.array([pin.rnea(self.model, self._data, qi, vi, ai) for qi, vi, ai in zip(q, v, a)])
        return {"q": q, "v": v, "a": a, "tau": tau}


def _locate(knots: np.ndarray, t: np.ndarray):
    """Interval index and normalised time s in [0, 1] of each time in ``t``."""
    k = np.clip(np.searchsorted(knots, t, side="right") - 1, 0, len(knots) - 2)
    h = knots[k + 1] - knots[k]
    return k, np.clip((t - knots[k]) / h, 0.0, 1.0), h


@dataclass
class HermiteSimpsonTrajectory(Trajectory):
    """A Hermite–Simpson collocation plan: arrays of shape (2N+1, n) at knots and midpoints.

    Row 2k is knot k, row 2k+1 the midpoint of interval k. Between knots, q(t) is the cubic
    Hermite through (q, v) at both knots, v(t) the cubic Hermite through (v, a), and a(t) and
    tau(t) the quadratics through knot, midpoint and knot — the interpolation the
    transcription's constraints imply.
    """

    knots: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    planner: str = "collocation"

    def sample(self, t) -> dict[str, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        k, s, h = _locate(self.knots, t)
        s, h = s[:, None], h[:, None]
        lo, mid, hi = 2 * k, 2 * k + 1, 2 * k + 2

        def hermite(x, dx):
            h00 = 2 * s**3 - 3 * s**2 + 1
            h10 = s**3 - 2 * s**2 + s
            h01 = -2 * s**3 + 3 * s**2
            h11 = s**3 - s**2
            return h00 * x[lo] + h10 * h * dx[lo] + h01 * x[hi] + h11 * h * dx[hi]

        def quadratic(y):
            return 2 * (s - 0.5) * (s - 1) * y[lo] - 4 * s * (s - 1) * y[mid] + 2 * s * (s - 0.5) * y[hi]

        return {"q": hermite(self.q, self.v), "v": hermite(self.v, self.a), "a": quadratic(self.a),
                "tau": quadratic(self.tau)}
