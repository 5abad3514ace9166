"""Clearance constraints imposed lazily: only the (pair, node) rows that can bind.

A scene gives one smooth clearance row per (body, obstacle feature) and node: on hat_3r_head
54 rows x 101 nodes, most of them metres from binding. Their Hessian is what makes that NLP
expensive (5 M instructions; a 14 s build, 60 ms an iteration). Here the NLP carries only
the rows within ``ACTIVATION_M`` of their bound at the warm start (and at the nodes next to
them); after the solve every row is evaluated at every node, and rows that the plan violates
are added and the problem re-solved (warm from the plan, or from the first warm start when the
plan went deep through rows it did not impose, or both side by side in between: ``next_rounds``,
``planners.race``), until none is violated.

Why the answer is the full problem's: the lazy NLP has fewer constraints, so its feasible set
contains the full one; a local minimiser of it that satisfies every row (checked at the end)
lies in the full feasible set, and it is a local minimiser there too (a neighbourhood of
better feasible points for the full problem would be one for the lazy problem as well).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hatopt.planners.collocation import PathConstraint

ACTIVATION_M = 0.05  # rows within 5 cm of their bound at the warm start are imposed from the start
# a refined mesh starts at the coarser mesh's optimum, which moves little: rows within 1 cm there
# (g1_hat's solves 135 -> 105 s, talos_hat's refined mesh 7228 -> 6152 rows; docs/body-collision.md)
REFINED_ACTIVATION_M = 0.01
NEIGHBOURS = 2  # and the same row at this many nodes either side of each such node
MAX_ROUNDS = 8  # after this many additions every row is imposed
VIOLATION_TOL_M = 1e-6  # a row counts as violated below lower - this
REACTIVATE = True  # a round that violates rows also imposes the rows near binding at its plan, unless the next restarts
# a round whose plan passes this deep through rows it did not impose (Talos's hand and hat 16 cm
# into its thigh, falling with gravity) is not a warm start: the next round starts from the first
# one's (or, up to RACE_DEPTH_M, races that restart against continuing from the plan)
RESTART_DEPTH_M = 0.02
# between RESTART_DEPTH_M and this neither rule wins everywhere (Talos's round from its crown 4.7
# cm into the torso: 22 iterations continuing, 55 restarting; hat_3r's first start 3-5 cm deep:
# 51 continuing, 27 restarting), so both are solved, side by side where two cores are free
# (planners.race: the one converging in fewer iterations is kept; an arm in 3-D only, see
# collocation.transcribe_and_solve's racing). Deeper, racing costs more than it saves (Talos
# 16 cm into its thigh: the restart won, 53 to 54 iterations, but the race lasted 12.2 s against
# 5-6 s for the restart alone: the loser runs until it passes the winner's count, and the
# continuation's iterations, with every row near its plan imposed, are the dearer ones)
RACE_DEPTH_M = 0.05
ALWAYS_PREFIX = "range:"  # rows imposed at every node from the start (body.proxies' joint ranges)


def dilate(mask: np.ndarray, width: int = NEIGHBOURS) -> np.ndarray:
    """``mask`` with each True spread to ``width`` places either side along its last axis (nodes;
    intervals for ``planners.lazy_limits``)."""
    out = mask.copy()
    for shift in range(1, width + 1):
        out[..., shift:] |= mask[..., :-shift]
        out[..., :-shift] |= mask[..., shift:]
    return out


def initial_rows(constraint: PathConstraint, Q: np.ndarray, allowed: np.ndarray,
                 activation: float = ACTIVATION_M) -> PathConstraint:
    """``constraint`` imposing, among the ``allowed`` (row, node) pairs, the windowed rows (the
    descent) everywhere and the others within ``activation`` of binding at the configurations
    ``Q`` (n x nodes)."""
    values = constraint.values(Q)
    near = dilate(values < constraint.lower_per_row[:, None] + activation)
    always = np.array([name.startswith(ALWAYS_PREFIX) for name in constraint.names])  # joint ranges: cheap
    active = allowed & (near | constraint.windowed[:, None] | always[:, None])
    return replace(constraint, active=active)


# The functions below take a plan's ``values``: every row at every node of the plan,
# ``constraint.values(Q)`` (rows x nodes), evaluated once a round by the caller (on Talos 0.4 s).


def deepest(constraint: PathConstraint, values: np.ndarray, missing: np.ndarray) -> float:
    """How far below its bound the worst of the ``missing`` rows is in the plan (0 if none)."""
    if not missing.any():
        return 0.0
    gap = constraint.lower_per_row[:, None] - values
    return float(np.max(gap[missing]))


def missing_rows(constraint: PathConstraint, values: np.ndarray, allowed: np.ndarray) -> np.ndarray:
    """The allowed (row, node) pairs the plan violates that ``constraint`` does not impose."""
    return (values < constraint.lower_per_row[:, None] - VIOLATION_TOL_M) & allowed & ~constraint.active


def next_round(constraint: PathConstraint, values: np.ndarray, missing: np.ndarray, round_: int,
               allowed: np.ndarray) -> tuple[PathConstraint, bool]:
    """The rows of the round after one whose plan (its rows' ``values``) violated the ``missing``
    rows, and whether that round restarts from the first round's warm start (True) or from the plan.

    A plan that passes more than :data:`RESTART_DEPTH_M` through rows it did not impose is no
    warm start (Talos's hand 16 cm into its thigh: the next round, started there, ended at the
    iteration cap). Restarting, only the violated rows are added (with their neighbours), not
    the rows near binding at the abandoned plan, which the next round does not start from (on
    talos_hat 5700 rows more, which doubled the cost of every later iteration; g1_hat's solves
    took 832 iterations, 210 s, with them and 717, 135 s without). Continuing from
    the plan, the rows near binding there are added too (:func:`with_rows`)."""
    return next_rounds(constraint, values, missing, round_, allowed)[0]


def next_rounds(constraint: PathConstraint, values: np.ndarray, missing: np.ndarray, round_: int,
                allowed: np.ndarray, race: bool = False) -> list[tuple[PathConstraint, bool]]:
    """:func:`next_round`'s choice as a list of ``(rows, restart)``; with ``race``, a plan between
    :data:`RESTART_DEPTH_M` and :data:`RACE_DEPTH_M` deep gives both: the restart first (it wins
    ties), then the continuation, to be solved side by side (``planners.race``)."""
    depth = deepest(constraint, values, missing)

    def carry_on():
        return with_rows(constraint, missing, round_, allowed, values if REACTIVATE else None), False

    if depth <= RESTART_DEPTH_M:
        return [carry_on()]
    restart = (with_rows(constraint, missing, round_, allowed, None), True)
    return [restart, carry_on()] if race and depth <= RACE_DEPTH_M else [restart]


def with_rows(constraint: PathConstraint, missing: np.ndarray, round_: int, allowed: np.ndarray | None = None,
              values: np.ndarray | None = None) -> PathConstraint:
    """``constraint`` imposing also ``missing`` (and their neighbours, where allowed) and, with
    the ``values`` of the plan that violated them, every row within ``ACTIVATION_M`` of binding
    there (so that the next round does not cross the body somewhere else nearby; :func:`next_round`
    gives no ``values`` when the next round restarts elsewhere); every allowed row after MAX_ROUNDS."""
    allowed = np.ones_like(constraint.active) if allowed is None else allowed
    if round_ >= MAX_ROUNDS:
        return replace(constraint, active=allowed.copy())
    added = missing if values is None else missing | (values < constraint.lower_per_row[:, None] + ACTIVATION_M)
    return replace(constraint, active=constraint.active | (dilate(added) & allowed))
