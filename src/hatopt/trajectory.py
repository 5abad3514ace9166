"""One trajectory type for every planner, so that one verifier judges them all alike.

A trajectory is a function of time giving joint positions q, velocities v, accelerations a
and torques tau, plus the knot times that split it into intervals (the verifier
re-integrates each interval on its own). Two kinds exist:

* :class:`QuinticTrajectory` — the baseline: a quintic rest-to-rest polynomial per joint,
  torques by exact inverse dynamics (``pin.rnea``) at any time;
* :class:`PolynomialTrajectory` — a direct-collocation plan: per interval, the polynomials
  the transcription implies (for Hermite–Simpson q and v cubic Hermite, a and tau
  quadratic through knot, midpoint and knot).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hatopt.planners.schemes import interval_polynomials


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

    def sample_interval(self, k: int, t) -> dict[str, np.ndarray]:
        """Like :meth:`sample`, with every time taken in interval ``k`` (its own ends included).

        At a knot a plan's torque may jump (Radau's controls are polynomials per interval);
        integrating interval k needs its own side of the jump.
        """
        return self.sample(t)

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


def add_bump(out: dict, t, duration: float, offset: np.ndarray, model: pin.Model, data) -> dict:
    """``out`` (a sample at times ``t``) plus the bump 64 s³(1 − s)³ · offset, s = t / duration
    (clipped to [0, 1]): zero change of position, velocity and acceleration at both ends, so a
    rest-to-rest motion stays one; torques recomputed (``pin.rnea``). The multi-start's perturbed
    warm starts (``planners.multistart``, ``planners.approach``)."""
    s = np.clip(np.atleast_1d(np.asarray(t, float)) / duration, 0.0, 1.0)
    bump = 64 * s**3 * (1 - s) ** 3
    d1 = 64 * (3 * s**2 * (1 - s) ** 3 - 3 * s**3 * (1 - s) ** 2)
    d2 = 64 * (6 * s * (1 - s) ** 3 - 18 * s**2 * (1 - s) ** 2 + 6 * s**3 * (1 - s))
    q = out["q"] + bump[:, None] * offset
    v = out["v"] + (d1 / duration)[:, None] * offset
    a = out["a"] + (d2 / duration**2)[:, None] * offset
    tau = np.array([pin.rnea(model, data, qi, vi, ai) for qi, vi, ai in zip(q, v, a)])
    return {**out, "q": q, "v": v, "a": a, "tau": tau}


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
class PolynomialTrajectory(Trajectory):
    """A collocation plan: per interval, polynomials in s = (t - t_k) / h_k for q, v, a and tau.

    ``coefficients[name]`` has shape (N, degree + 1, n): ascending powers of s. They are the
    interpolation the transcription implies (see ``schemes``), e.g. for Hermite–Simpson q and
    v cubic Hermite, a and tau quadratic through knot, midpoint and knot.
    """

    knots: np.ndarray
    coefficients: dict
    planner: str = "collocation"

    @classmethod
    def from_nodes(cls, scheme, knots, Q, V, A, tau, planner: str = "collocation") -> "PolynomialTrajectory":
        """The plan a scheme implies from values at its nodes ((n x nodes) arrays)."""
        n, N = Q.shape[0], len(knots) - 1
        H = np.tile(np.diff(knots), (n, 1))
        polys = interval_polynomials(scheme, Q, V, A, tau, H)
        coefficients = {name: np.stack([np.broadcast_to(np.asarray(c, float), (n, N)) for c in coefs])
                        .transpose(2, 0, 1) for name, coefs in polys.items()}
        return cls(knots=np.asarray(knots, float), coefficients=coefficients, planner=planner)

    def sample(self, t) -> dict[str, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        k, s, _ = _locate(self.knots, t)
        return self._evaluate(k, s)

    def sample_interval(self, k: int, t) -> dict[str, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        h = self.knots[k + 1] - self.knots[k]
        return self._evaluate(np.full(t.shape, k), (t - self.knots[k]) / h)

    def _evaluate(self, k: np.ndarray, s: np.ndarray) -> dict[str, np.ndarray]:
        out = {}
        for name, coef in self.coefficients.items():
            value = coef[k, -1]
            for power in range(coef.shape[1] - 2, -1, -1):
                value = value * s[:, None] + coef[k, power]
            out[name] = value
        return out
