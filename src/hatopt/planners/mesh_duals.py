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
rows whose multipliers are costates (Hermite-Simpson's quadrature defect, continuity, the final
pose), which keep their values. On a mesh that splits nothing it gives the multipliers back.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

UNSCALED = ("collocation 1", "acceleration continuity", "final pose")  # costate-like multipliers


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


def carried(point: DualPoint, new) -> tuple[np.ndarray, np.ndarray]:
    """``(lam_x0, lam_g0)`` for transcription ``new`` from ``point`` (see the module)."""
    t_new, k_new = new.node_times(1.0), new.knot_times(1.0)
    node_map = np.abs(t_new[:, None] - point.node_times[None, :]).argmin(axis=1)
    new_weights, old_weights = node_weights(new), point.node_weights[node_map]
    node_ratio = np.divide(new_weights, old_weights, out=np.ones_like(new_weights), where=old_weights > 0)
    middles = (k_new[:-1] + k_new[1:]) / 2
    interval_map = np.clip(np.searchsorted(point.knot_times, middles) - 1, 0, len(point.knot_times) - 2)
    interval_ratio = np.diff(k_new) / np.diff(point.knot_times)[interval_map]
    lam_nodes = point.lam_x_nodes[:, node_map] * node_ratio[None, :]
    lam_x = lam_nodes.ravel("F")
    if point.lam_duration is not None:
        lam_x = np.concatenate([lam_x, [point.lam_duration]])
    old = dict(zip(point.keys, point.lam_g))
    lam_g = np.zeros(len(new.constraint_keys()))
    for i, (key, kind) in enumerate(zip(new.constraint_keys(), new.constraint_columns())):
        ident, row, column = key
        if kind == "node":
            mapped, ratio = int(node_map[column]), node_ratio[column]
        else:
            mapped, ratio = int(interval_map[column]), interval_ratio[column]
        value = old.get((ident, row, mapped), 0.0)
        name = ident[1] if ident[0] == "block" else ""
        lam_g[i] = value if name in UNSCALED else value * ratio
    return lam_x, lam_g
