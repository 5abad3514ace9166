"""Limits between the nodes imposed lazily: only on the intervals where they can bind.

Every interpolant (q, v, tau) stays within its limits on the whole interval when its
Bernstein coefficients do (``Transcription._limit_blocks``). Those rows, 4 per joint and
interval for Hermite–Simpson, are most of the NLP's inequality rows; measured on the harder
3R variant at 200 intervals (`docs/reference-transcription.md`) they made each Ipopt
iteration 1.9x dearer and took the iterations from 73 to 169. At the nodes the limits are
always imposed (bounds on q, v and the torque variables; torque rows when substituted), as in
any transcription.

Here the NLP carries the between-node rows only on the intervals where the warm start comes
within ``ACTIVATION`` (a share of the bound) of a limit, and their neighbours; after the solve
the plan's Bernstein coefficients are computed on every interval (numerically, from its own
polynomials), the intervals that break one get their rows, and the problem is re-solved warm,
until none does. The final plan then satisfies every row of the full problem, so it is a local
minimiser of it too (the argument of ``planners.lazy``: the lazy NLP's feasible set contains the
full one).
"""

from __future__ import annotations

import numpy as np

from hatopt.planners.collocation import hull_rows, joint_limits
from hatopt.planners.lazy import dilate
from hatopt.planners.schemes import bernstein_from_monomial

ACTIVATION = 0.15  # an interval whose warm start comes within 15 % of a bound gets the rows from the start
NEIGHBOURS = 1  # and the intervals this close to it
MAX_ROUNDS = 6  # after this many additions every interval gets the rows
REL_TOL = 1e-7  # a coefficient beyond its bound by more than this share of the bound's size breaks it
SAMPLES = 9  # per interval, to find the warm start's intervals near a bound
KINDS = ("position", "velocity", "torque")  # as collocation.joint_limits


def _closeness(values: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """How far into its range each value lies from the nearer bound, as a share of the range's
    half-width (0 at a bound, 1 in the middle; infinite bounds: never close)."""
    half = (upper - lower) / 2
    with np.errstate(invalid="ignore", divide="ignore"):
        share = np.minimum(values - lower, upper - values) / half
    return np.where(np.isfinite(half) & (half > 0), share, np.inf)


def initial_mask(model, warm_start, knots: np.ndarray) -> dict:
    """{kind: (N,) bool}: the intervals of the mesh with ``knots`` where ``warm_start`` comes
    within :data:`ACTIVATION` of a bound (a share of the half-range) without crossing it, with
    their neighbours. Where the warm start breaks a limit (the quintic often does: that is why
    it is not the answer) its rows wait for the first solve: imposed on an infeasible start they
    took Ipopt from 73 to 228 iterations (harder 3R variant, 200 intervals); the optimum of a
    refinement round, which keeps every limit, gets the rows of its active arcs at once."""
    N = len(knots) - 1
    s = np.linspace(0.0, 1.0, SAMPLES)
    times = (knots[:-1, None] + np.diff(knots)[:, None] * s[None, :]).ravel()
    samples = warm_start.sample(np.clip(times, 0.0, warm_start.duration))
    mask = {}
    for kind, (key, lower, upper, _) in joint_limits(model).items():
        share = _closeness(samples[key], lower, upper).reshape(N, SAMPLES, -1)  # of the half-range (vmax, tau_max)
        close = (share < ACTIVATION).any(axis=(1, 2))
        beyond = (share < -REL_TOL).any(axis=(1, 2))
        mask[kind] = dilate(close & ~beyond, NEIGHBOURS)
    return mask


def hull_violations(model, scheme, trajectory) -> dict:
    """{kind: (N,) bool}: the intervals where ``trajectory`` (a PolynomialTrajectory of
    ``scheme``) has a Bernstein coefficient of the rows beyond its bound."""
    out = {}
    for kind, (key, lower, upper, _) in joint_limits(model).items():
        coefs = trajectory.coefficients[key]  # (N, degree + 1, n), ascending powers of s
        degree = coefs.shape[1] - 1
        rows = list(hull_rows(scheme, key, degree))
        if not rows:
            out[kind] = np.zeros(coefs.shape[0], bool)
            continue
        bernstein = np.einsum("jp,kpn->kjn", bernstein_from_monomial(degree)[rows], coefs)
        size = np.where(np.isfinite(upper - lower), np.maximum(np.abs(lower), np.abs(upper)), 1.0)
        tol = REL_TOL * np.maximum(size, 1.0)
        out[kind] = ((bernstein < lower - tol) | (bernstein > upper + tol)).any(axis=(1, 2))
    return out


def with_intervals(mask: dict, broken: dict, round_: int) -> dict:
    """``mask`` with the ``broken`` intervals (and their neighbours) added; every interval after
    :data:`MAX_ROUNDS`."""
    if round_ >= MAX_ROUNDS:
        return {kind: np.ones_like(m) for kind, m in mask.items()}
    return {kind: m | dilate(broken[kind], NEIGHBOURS) for kind, m in mask.items()}


def missing(mask: dict, broken: dict) -> bool:
    """Whether some broken interval is not imposed yet."""
    return any((broken[kind] & ~mask[kind]).any() for kind in mask)


def counts(mask: dict | None, intervals: int) -> dict:
    """Rows' intervals imposed and in all (summed over the three kinds)."""
    total = len(KINDS) * intervals
    return {"imposed": total if mask is None else int(sum(m.sum() for m in mask.values())), "total": total}
