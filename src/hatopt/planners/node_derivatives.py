"""The inverse-dynamics rows' derivatives, node by node, as one compiled C function for every mesh.

With the torques as variables, node k of the NLP carries the rows r_k = tau_k - RNEA(q_k, v_k, a_k),
which depend on that node's w_k = (q, v, a, tau) alone and hold the NLP's curvature (the rest is
linear or quadratic). CasADi would differentiate them as part of the whole NLP, building (and then
interpreting) an SX Hessian whose size grows with the mesh: 13 s of build for Talos's arm at 50
intervals, and the largest function evaluation of every iteration.

Here one function of one node, w -> (r, dr/dw, the upper triangle of d²(λᵀr)/dw²), is generated
as C and compiled once per robot model (cached on disk, the file's name a hash of the function:
every mesh size, scheme and variant of the model share it), then mapped over the nodes. Its
outputs are the Jacobian's and Hessian's blocks; each is placed at its node's rows and columns
by a sparsity cast, no copy: the nodes' variables are consecutive and in time order, so the
nonzeros of the mapped blocks, side by side, are already those of the block-diagonal matrix in
CasADi's column-major order. Without a C compiler the same function is interpreted, still built
once per node rather than once per mesh.
"""

from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from hatopt.planners.compiled import cached_library
from hatopt.planners.row_kernels import block_diagonal


@dataclass
class NodeRows:
    """Rows of the NLP that are the same function of each node's variables.

    ``jacobian``: w -> (r, dr/dw) and ``hessian``: (w, lam) -> triu d²(lamᵀr)/dw², for one node;
    ``offsets``: where each node's w starts in the NLP's variable vector (increasing, each w
    consecutive); ``first_row``: where the rows of node 0 start in the constraint vector (node
    k's follow, ``size`` each); ``compiled``: the record of their library (see ``compiled``)."""

    jacobian: ca.Function
    hessian: ca.Function
    offsets: np.ndarray
    first_row: int
    compiled: dict

    @property
    def size(self) -> int:
        return self.jacobian.size1_out(0)

    @property
    def width(self) -> int:
        return self.jacobian.size1_in(0)

    @property
    def rows(self) -> int:
        return self.size * len(self.offsets)

    def node_values(self, x: ca.MX) -> ca.MX:
        """The nodes' w as the columns of a (width x nodes) matrix."""
        index = (self.offsets[:, None] + np.arange(self.width)[None, :]).ravel()
        return ca.reshape(x[index.tolist()], self.width, len(self.offsets))

    def values_and_jacobian(self, x: ca.MX) -> tuple[ca.MX, ca.MX]:
        """(r, dr/dx) over every node, for the NLP's variables ``x``."""
        r, jac = self.jacobian.map(len(self.offsets))(self.node_values(x))
        return ca.vec(r), ca.sparsity_cast(jac, self._placed(self.jacobian.sparsity_out(1), self.size, x.shape[0]))

    def hessian_of(self, x: ca.MX, lam: ca.MX) -> ca.MX:
        """The upper triangle of d²(lamᵀr)/dx² over every node, ``lam`` the rows' multipliers."""
        nodes = len(self.offsets)
        hess = self.hessian.map(nodes)(self.node_values(x), ca.reshape(lam, self.size, nodes))
        return ca.sparsity_cast(hess, self._placed(self.hessian.sparsity_out(0), None, x.shape[0]))

    def _placed(self, block: ca.Sparsity, row_step: int | None, nx: int) -> ca.Sparsity:
        """The block's sparsity repeated along the diagonal: node k's columns at offsets[k], its
        rows at k·row_step (the Jacobian) or at offsets[k] too (the Hessian)."""
        nodes = len(self.offsets)
        row_offsets = self.offsets if row_step is None else np.arange(nodes) * row_step
        return block_diagonal(block, row_offsets, self.offsets, nx if row_step is None else row_step * nodes, nx)


_FUNCTIONS: dict = {}  # per process: node functions by the serialised RNEA they differentiate


def inverse_dynamics_functions(rnea: ca.Function, per_node: int, compile: bool = True) -> tuple:
    """(jacobian, hessian, record) of one node's inverse-dynamics rows r = tau - RNEA(q, v, a),
    w = (q, v, a, tau[, ...]) its ``per_node`` variables (see :class:`NodeRows`); compiled C from
    the cache when ``compile`` and a compiler allow it (the record says which), else the SX
    functions themselves."""
    key = (rnea.serialize(), per_node, compile)
    if key in _FUNCTIONS:
        jacobian, hessian, record = _FUNCTIONS[key]
        return jacobian, hessian, {**record, "compiled_now": False}
    n = rnea.size1_in(0)
    w, lam = ca.SX.sym("w", per_node), ca.SX.sym("lam", n)
    r = w[3 * n : 4 * n] - rnea(w[:n], w[n : 2 * n], w[2 * n : 3 * n])
    jacobian = ca.Function("inverse_dynamics_jac", [w], [r, ca.jacobian(r, w)], ["w"], ["r", "jac"])
    hessian = ca.Function("inverse_dynamics_hess", [w, lam], [ca.triu(ca.hessian(ca.dot(lam, r), w)[0])],
                          ["w", "lam"], ["hess"])
    record = {"library": None, "compiled_now": False, "note": "not compiled"}
    if compile:
        library, record = cached_library([jacobian, hessian], "node")
        if library is not None:
            jacobian, hessian = (ca.external(f.name(), str(library)) for f in (jacobian, hessian))
    _FUNCTIONS[key] = (jacobian, hessian, record)
    return jacobian, hessian, record
