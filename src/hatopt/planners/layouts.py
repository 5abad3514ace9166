"""Two layouts of one collocation NLP: where the decision variables sit, and in what order.

The transcription (``collocation``) writes every constraint and cost term from per-interval
local values; a layout decides what those local values are made of:

* :class:`Plain` (for Ipopt): q, v, a, tau at every node, knots shared by neighbouring intervals,
  node by node, then the duration T when it is free;
* :class:`Stagewise` (for Fatrop, which needs an optimal-control structure): stage k holds the
  state x_k = (q, v, a, tau[, T]) at knot k and the controls u_k = (q, v, a, tau) at interval k's other
  local points, its right knot included; the gap-closing constraint x_k+1 - (right knot of
  u_k[, T_k]) = 0 links the stages, and every other constraint and cost term of interval k
  depends on (x_k, u_k) only. Variables and constraints are ordered stage by stage.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np


@dataclass
class StageForm:
    """The stagewise NLP's constraints in Fatrop's order (see :meth:`Stagewise.stage_form`)."""

    g: object
    lbg: np.ndarray
    ubg: np.ndarray
    structure: dict  # N, nx, nu, ng
    order: np.ndarray  # row i of g is row order[i] of the blocks' constraints

    def block_values(self, g_value: np.ndarray) -> np.ndarray:
        """Constraint values in the transcription's block order, from values in stage order."""
        values = np.empty_like(g_value)
        values[self.order] = g_value
        return values


class Plain:
    """Knots shared between intervals; the duration (when free) is one variable at the end."""

    name = "plain"

    def declare(self, tr) -> None:
        """The decision variables, W = (q; v; a; tau) at every node in time order, and T."""
        N = tr.N
        tr.W = ca.SX.sym("w", tr.per_node, tr.nodes)
        tr.T = ca.SX.sym("T") if tr.free_time else tr.P["duration"]
        tr.T_row = ca.repmat(tr.T, 1, N)
        tr.vector = ca.vertcat(ca.vec(tr.W), tr.T) if tr.free_time else ca.vec(tr.W)

    def local_values(self, tr) -> list:
        """(q; v; a[; tau]) at every local point of every interval (a list of (per_node x N) arrays)."""
        return [tr.W[:, sl] for sl in tr.local]

    def right_knot_torque(self, tr, rnea):
        """With torques as expressions: the torque at each interval's right knot, the shared knot's."""
        return tr.local_tau[-1]

    def linking_blocks(self, tr) -> list:
        return []

    def arrange(self, tr, nodes: np.ndarray, duration: float, copies: float | None = None) -> np.ndarray:
        """A numeric (per_node x nodes) array (and a duration when it is free) as the variable vector."""
        x = nodes.ravel("F")
        return np.concatenate([x, [duration]]) if tr.free_time else x

    def solver_constraints(self, tr):
        """(g, lbg, ubg, map back to block order or None) as the solver takes them."""
        g, lbg, ubg = tr.constraints()
        return g, lbg, ubg, None, {}


class Stagewise:
    """Stage k = (state at knot k, controls at interval k's other points), linked by gap closing."""

    name = "stagewise"

    def declare(self, tr) -> None:
        N, m = tr.N, tr.m
        rows = tr.per_node
        tr.nx = rows + (1 if tr.free_time else 0)
        tr.nu = rows * (m - 1)  # controls of stage k: (q, v, a[, tau]) at its other local points
        tr.X = ca.SX.sym("x", tr.nx, N + 1)
        tr.U = ca.SX.sym("u", tr.nu, N)
        tr.T = tr.X[-1, 0] if tr.free_time else tr.P["duration"]
        tr.T_row = tr.X[-1, :N] if tr.free_time else ca.repmat(tr.T, 1, N)
        tr.vector = ca.vertcat(*[ca.vertcat(tr.X[:, k], tr.U[:, k]) for k in range(N)], tr.X[:, N])

    def local_values(self, tr) -> list:
        N, m = tr.N, tr.m
        rows = tr.per_node
        local = [tr.X[:rows, :N]] + [tr.U[rows * i : rows * (i + 1), :] for i in range(m - 1)]
        tr.W = ca.horzcat(*[local[i][:, k] for k in range(N) for i in range(m - 1)], tr.X[:rows, N])
        return local  # interval k's right end is its own copy of knot k+1 (torque included), in stage k

    def right_knot_torque(self, tr, rnea):
        """With torques as expressions: interval k's right end is its own copy of knot k+1, so
        that it stays in stage k."""
        return rnea.map(tr.N)(tr.q[-1], tr.v[-1], tr.a[-1])

    def linking_blocks(self, tr) -> list:
        right = ca.vertcat(tr.q[-1], tr.v[-1], tr.a[-1], *([tr.local_tau[-1]] if tr.torque_variables else []))
        if tr.free_time:
            right = ca.vertcat(right, tr.X[-1, :-1])
        zero = np.zeros(tr.nx)
        return [tr.block("stage continuity", tr.X[:, 1:] - right, zero, zero, "rad, rad/s, rad/s² or s", "interval")]

    def arrange(self, tr, nodes: np.ndarray, duration: float, copies: float | None = None) -> np.ndarray:
        """As :meth:`Plain.arrange`; each interval's right knot is also a control (a copy of the next
        state), and ``copies`` replaces the copies' values (bounds: ±inf, since a bound imposed twice
        makes the constraints linearly dependent, and Fatrop then stalls; so do a copy's torque and
        its own inverse-dynamics row, which is why the copies have none)."""
        parts, m, extra = [], tr.m, ([duration] if tr.free_time else [])
        for k in range(tr.N):
            start = k * (m - 1)
            local = nodes[:, start + 1 : start + m].copy()
            if copies is not None:
                local[:, -1] = copies
            parts += [nodes[:, start], extra, local.ravel("F")]
        parts += [nodes[:, -1], extra]
        return np.concatenate(parts)

    def stage_form(self, tr) -> StageForm:
        """Constraints in stage order (each stage's gap-closing rows first, then its path
        constraints) and the sizes N, nx, nu, ng."""
        g, lbg, ubg = tr.constraints()
        stages, gap = [], []
        for block in tr.blocks:
            rows, cols = block.expr.shape
            numbers = block.column_numbers if block.column_numbers is not None else np.arange(cols)
            stage = numbers if block.columns == "interval" else np.minimum(numbers // (tr.m - 1), tr.N)
            stages.append(np.repeat(stage, rows))
            gap.append(np.full(rows * cols, block.name == "stage continuity"))
        stages, gap = np.concatenate(stages), np.concatenate(gap)
        order = np.lexsort((np.arange(stages.size), ~gap, stages))
        ng = [int(np.sum((stages == k) & ~gap)) for k in range(tr.N + 1)]
        structure = {"N": tr.N, "nx": [tr.nx] * (tr.N + 1), "nu": [tr.nu] * tr.N + [0], "ng": ng}
        return StageForm(g[order.tolist()], lbg[order], ubg[order], structure, order)

    def solver_constraints(self, tr):
        form = self.stage_form(tr)
        return form.g, form.lbg, form.ubg, form.block_values, {"structure_detection": "manual", **form.structure}


LAYOUTS = {"plain": Plain(), "stagewise": Stagewise()}
