"""A solution's multipliers carried onto a refined mesh of the same problem.

A refinement round (``planners.refine``) solves the problem again on a mesh whose intervals are
the coarser mesh's, some split in two, warm-started at the coarser optimum. With the primal point
alone Ipopt starts its barrier afresh (hat_3r: 20 and 21 iterations for two refined meshes that
move the optimum by 3e-4 relative); with the multipliers too it starts next to the solution (9
and 4; ``collocation.MESH_WARM_START`` says how far from the bounds).

A warm start, not an identity: each constraint and bound of the new mesh takes the multiplier of
the same constraint at the coarse node nearest in time, or of the coarse interval that contains
its interval, scaled by the ratio of the nodes' quadrature weights (a node's share of the
integral objective, and so of its rows' multipliers) or of the intervals' lengths, except for the
rows whose multipliers are costates (each scheme's integrating defects, ``Scheme.
integrating_defects``: Hermite–Simpson's quadrature, not its midpoint interpolation; continuity;
the final pose; the fixed start and end states' bounds), which keep their values; the first and
last nodes map onto themselves only. On a mesh that splits nothing it gives the multipliers back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

# rows whose multipliers do not scale with the local mesh width (besides each scheme's integrating
# defects, ``Scheme.integrating_defects``)
UNSCALED = ("acceleration continuity", "final pose")


@dataclass(frozen=True)
class DualPoint:
    """What maps a solution's multipliers onto another mesh: the constraints' keys
    (``Transcription.constraint_keys``) and kinds, their multipliers, the bounds' multipliers
    per node (per_node x nodes; the duration's last, when free), node and knot times (fractions)
    and the nodes' quadrature weights."""

    keys: list
    columns: list  # "node" or "interval", per key
    lam_g: np.ndarray
    lam_x_nodes: np.ndarray
    lam_duration: float | None
    node_times: np.ndarray
    knot_times: np.ndarray
    node_weights: np.ndarray  # node_weights of the mesh


def dual_point(nlp, solution) -> DualPoint:
    """The :class:`DualPoint` of ``solution`` (a plain-layout transcription's)."""
    nodes = nlp.per_node * nlp.nodes
    lam_x = np.asarray(solution.lam_x, float)
    return DualPoint(nlp.constraint_keys(), nlp.constraint_columns(), np.asarray(solution.lam_g, float),
                     lam_x[:nodes].reshape(nlp.per_node, nlp.nodes, order="F"),
                     float(lam_x[nodes]) if lam_x.size > nodes else None,
                     nlp.node_times(1.0), nlp.knot_times(1.0), node_weights(nlp))


def node_weights(nlp) -> np.ndarray:
    """Per node of ``nlp``, its weight in the scheme's quadrature of an integral over the motion
    (fractions of T): what a node's share of the effort, and so of its rows' multipliers, is."""
    scheme, knots = nlp.scheme, nlp.knot_times(1.0)
    m = len(scheme.weights)
    weights = np.zeros(nlp.nodes)
    for i, h in enumerate(np.diff(knots)):
        weights[i * (m - 1): i * (m - 1) + m] += h * np.asarray(scheme.weights, float)
    return weights


def _node_map(old_times: np.ndarray, new_times: np.ndarray) -> np.ndarray:
    """Per new node, the old node nearest in time; the first and last nodes (the fixed start and
    end states) onto themselves only, and an interior node onto an interior one (a Hermite–Simpson
    node at h/4 of a split first interval is as near the start as the old midpoint)."""
    mapped = np.empty(len(new_times), int)
    mapped[0], mapped[-1] = 0, len(old_times) - 1
    interior = old_times[1:-1]
    if len(interior) and len(new_times) > 2:
        mapped[1:-1] = 1 + np.abs(new_times[1:-1, None] - interior[None, :]).argmin(axis=1)
    elif len(new_times) > 2:
        mapped[1:-1] = 0
    return mapped


def carried(point: DualPoint, new) -> tuple[np.ndarray, np.ndarray]:
    """``(lam_x0, lam_g0)`` for transcription ``new`` from ``point`` (see the module)."""
    t_new, k_new = new.node_times(1.0), new.knot_times(1.0)
    node_map = _node_map(point.node_times, t_new)
    new_weights, old_weights = node_weights(new), point.node_weights[node_map]
    node_ratio = np.divide(new_weights, old_weights, out=np.ones_like(new_weights), where=old_weights > 0)
    node_ratio[[0, -1]] = 1.0  # the fixed start and end states' multipliers are costates
    middles = (k_new[:-1] + k_new[1:]) / 2
    interval_map = np.clip(np.searchsorted(point.knot_times, middles) - 1, 0, len(point.knot_times) - 2)
    interval_ratio = np.diff(k_new) / np.diff(point.knot_times)[interval_map]
    # per knot of the new mesh that was one of the old mesh's, that old knot (a new knot, inside an
    # old interval, has none)
    same = np.isclose(k_new[:, None], point.knot_times[None, :], rtol=0, atol=1e-12)
    old_knot = {int(j): int(np.argmax(same[j])) for j in np.flatnonzero(same.any(axis=1))}
    lam_nodes = point.lam_x_nodes[:, node_map] * node_ratio[None, :]
    lam_x = lam_nodes.ravel("F")
    if point.lam_duration is not None:
        lam_x = np.concatenate([lam_x, [point.lam_duration]])
    integrating = {f"collocation {i}" for i in new.scheme.integrating_defects()}
    old = dict(zip(point.keys, point.lam_g))
    keys = new.constraint_keys()
    lam_g = np.zeros(len(keys))
    for i, (key, kind) in enumerate(zip(keys, new.constraint_columns())):
        ident, row, column = key
        name = ident[1] if ident[0] == "block" else ""
        if name == "acceleration continuity":  # per knot (Radau): a new knot has no old row
            if column not in old_knot:
                continue
            mapped, ratio = old_knot[column], 1.0
        elif kind == "node":
            mapped, ratio = int(node_map[column]), node_ratio[column]
        else:
            mapped, ratio = int(interval_map[column]), interval_ratio[column]
        value = old.get((ident, row, mapped), 0.0)
        lam_g[i] = value if (name in integrating or name in UNSCALED) else value * ratio
    return lam_x, lam_g
