"""Clearance rows as a few compiled kernels: their derivatives without a per-round symbolic build.

A humanoid's clearance rows are thousands of capsule pairs, each the same smooth distance between
two capsules carried by two joints (or one joint and the fixed body); only the capsules' numbers
differ. Differentiating each lazy round's rows symbolically (CasADi's SX Jacobian and Hessian of
every imposed row, then building and interpreting those functions) took most of Talos's solve:
130 s of build over three rounds and most of the evaluations (README). Here each *kind* of row,
(joint a, joint b, which ends are spheres), is one function of (q, the pair's 14 numbers), whose
gradient and Hessian in q are generated as C once per robot and hat (cached on disk); a round maps
them over its imposed (row, node) pairs with the numbers as inputs, and places the results into
the NLP's Jacobian and Hessian (sums per node) by sparsity casts.

A planar scene's rows take the same path (``planners.planar_kernels``: a kind per frame and
shape, the obstacles' and the hat's sizes as parameters, so one library serves the scenes of an
arm with the same kinds); kinds marked not worth compiling (the descent's few rows) stay
interpreted.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import cached_property

import casadi as ca
import numpy as np

from hatopt.planners.compiled import cached_library


@dataclass(frozen=True)
class RowKernels:
    """Rows 0..K-1 of a path constraint as kernels: row r is ``functions[kind[r]](q, params[:, r])``."""

    functions: tuple  # SX Functions (q, p) -> a scalar
    kind: np.ndarray  # (K,) int
    params: np.ndarray  # (number of parameters, K)
    compile: bool | tuple = True  # worth compiling (capsule and planar kinds); False: small, interpreted; or per kind

    def compiled_kinds(self) -> tuple[bool, ...]:
        """Per kind, whether it is worth compiling."""
        if isinstance(self.compile, tuple):
            if len(self.compile) != len(self.functions):
                raise ValueError(f"{len(self.compile)} compile flags for {len(self.functions)} kernels")
            return self.compile
        return (bool(self.compile),) * len(self.functions)

    @property
    def rows(self) -> int:
        return len(self.kind)

    @cached_property
    def serialized(self) -> tuple[str, ...]:
        """The kernels' serialised forms, once (they key the compiled derivatives and the kept
        solvers: Talos's 31 kinds took 0.4 s a run to serialise at every solve)."""
        return tuple(f.serialize() for f in self.functions)


_DERIVATIVES: dict = {}  # per process: compiled (gradient, Hessian) functions by the kernels' serialised form


def kernel_derivatives(kernels: RowKernels, compile: bool = True) -> tuple[list, list, dict]:
    """Per kind, (q, p) -> (d, dd/dq) and (q, p, lam) -> triu(lam d²d/dq²) (dense upper triangle);
    compiled C from the cache when ``compile`` and a compiler allow it, else the SX functions."""
    key = (kernels.serialized, compile and kernels.compiled_kinds())
    if key in _DERIVATIVES:
        gradients, hessians, record = _DERIVATIVES[key]
        return gradients, hessians, {**record, "compiled_now": False}
    gradients, hessians = [], []
    for i, function in enumerate(kernels.functions):
        q, p, lam = ca.SX.sym("q", function.size1_in(0)), ca.SX.sym("p", function.size1_in(1)), ca.SX.sym("lam")
        d = function(q, p)
        hessian = ca.triu(ca.densify(ca.hessian(d, q)[0]))
        gradients.append(ca.Function(f"row_kernel_{i}_grad", [q, p], [d, ca.densify(ca.gradient(d, q))]))
        hessians.append(ca.Function(f"row_kernel_{i}_hess", [q, p, lam], [lam * hessian]))
    record = {"library": None, "compiled_now": False}  # uncompiled by choice: no note
    chosen = [i for i, worth in enumerate(kernels.compiled_kinds()) if worth] if compile else []
    if chosen:
        library, record = cached_library([gradients[i] for i in chosen] + [hessians[i] for i in chosen], "rows")
        if library is not None:
            for i in chosen:
                gradients[i] = ca.external(gradients[i].name(), str(library))
                hessians[i] = ca.external(hessians[i].name(), str(library))
    _DERIVATIVES[key] = (gradients, hessians, record)
    return gradients, hessians, record


@dataclass
class KernelRows:
    """The kernel rows a transcription imposes, in its constraint order: instance i is row
    ``rows[i]`` at node ``nodes[i]``, whose q starts at ``q_offsets[nodes[i]]`` in the NLP's x."""

    kernels: RowKernels
    rows: np.ndarray
    nodes: np.ndarray
    q_offsets: np.ndarray
    compile: bool = True
    compiled: dict = field(default_factory=dict, init=False)  # the kernels' library record, once differentiated

    @property
    def size(self) -> int:
        return len(self.rows)

    def jacobian_and_hessian(self, x: ca.MX, lam: ca.MX) -> tuple[ca.MX, ca.MX]:
        """(d(rows)/dx, upper triangle of Σ lam_i d²(row_i)/dx²) for the NLP's x and the rows'
        multipliers ``lam`` (``size`` of them)."""
        return self.values_jacobian_and_hessian(x, lam)[1:]

    def values_jacobian_and_hessian(self, x: ca.MX, lam: ca.MX) -> tuple[ca.MX, ca.MX, ca.MX]:
        """The rows' values (``size`` x 1, in constraint order) with :meth:`jacobian_and_hessian`:
        the values come out of the gradient kernels' call, so a transcription need not carry the
        rows' expressions (``Transcription(kernel_values=True)``)."""
        gradients, hessians, self.compiled = kernel_derivatives(self.kernels, self.compile)
        n, nx = self.kernels.functions[0].size1_in(0), x.shape[0]
        # the Hessian gets a block at the nodes that carry rows only (a lazy round may impose rows
        # at some nodes alone)
        carrying, node_index = np.unique(self.nodes, return_inverse=True)
        kinds = self.kernels.kind[self.rows]
        parts, position = [], np.empty((self.size, n), int)
        row_values, value_at = [], np.empty(self.size, int)  # each kind's values, and where each instance's is
        used = np.zeros((self.size, n), bool)  # the q each instance depends on: the Jacobian's structure
        hessian_sum, start = 0, 0
        for kind in np.unique(kinds):
            chosen = np.flatnonzero(kinds == kind)
            count = len(chosen)
            used[chosen] = _depends_on(self.kernels.functions[kind])
            index = (self.q_offsets[self.nodes[chosen]][:, None] + np.arange(n)[None, :]).ravel()
            q = ca.reshape(x[index.tolist()], n, count)
            p = ca.DM(self.kernels.params[:, self.rows[chosen]])
            d, grad = gradients[kind].map(count)(q, p)
            parts.append(ca.vec(grad))
            value_at[chosen] = sum(part.numel() for part in row_values) + np.arange(count)
            row_values.append(ca.vec(d))
            position[chosen] = start + np.arange(count)[:, None] * n + np.arange(n)[None, :]
            start += count * n
            hess = hessians[kind].map(count)(q, p, ca.reshape(lam[chosen.tolist()], 1, count))
            triangle = hessians[kind].sparsity_out(0).nnz()
            per_pair = ca.reshape(ca.sparsity_cast(hess, ca.Sparsity.dense(triangle * count, 1)), triangle, count)
            to_nodes = ca.DM(ca.Sparsity.triplet(count, len(carrying), np.arange(count).tolist(),
                                                 node_index[chosen].tolist()), 1.0)
            hessian_sum = hessian_sum + ca.mtimes(per_pair, to_nodes)
        keep = used.ravel()  # structural zeros left out: the same structure as CasADi's own Jacobian
        rows = np.repeat(np.arange(self.size), n)[keep]
        cols = (self.q_offsets[self.nodes][:, None] + np.arange(n)[None, :]).ravel()[keep]
        order = np.lexsort((rows, cols))  # CasADi's column-major order of the nonzeros
        values = ca.vertcat(*parts)[position.ravel()[keep][order].tolist()]
        jacobian = ca.sparsity_cast(values, ca.Sparsity.triplet(self.size, nx, rows[order].tolist(), cols[order].tolist()))
        block = hessians[0].sparsity_out(0)
        offsets = self.q_offsets[carrying]
        hessian = ca.sparsity_cast(ca.vec(ca.densify(hessian_sum)), block_diagonal(block, offsets, offsets, nx, nx))
        return ca.vertcat(*row_values)[value_at.tolist()], jacobian, hessian

    def identity(self) -> str:
        """A digest of which rows at which nodes (and of which kernels' numbers) these are: two
        NLPs whose kernel rows' values are left to the kernels differ in nothing else."""
        digest = hashlib.sha256()
        for array in (self.rows, self.nodes, self.q_offsets, self.kernels.kind, self.kernels.params):
            array = np.ascontiguousarray(array)
            digest.update(f"{array.dtype.str}{array.shape}".encode())  # the bytes alone could read two ways
            digest.update(array.tobytes())
        for serialized in self.kernels.serialized:
            digest.update(serialized.encode())
        return digest.hexdigest()


def _depends_on(function: ca.Function) -> np.ndarray:
    """(n,) bool: the entries of q the kernel's value structurally depends on."""
    mask = np.zeros(function.size1_in(0), bool)
    mask[np.asarray(function.sparsity_jac(0, 0).get_col(), int)] = True
    return mask


def block_diagonal(block: ca.Sparsity, row_offsets: np.ndarray, col_offsets: np.ndarray, height: int,
                   width: int) -> ca.Sparsity:
    """``block`` repeated at (row_offsets[k], col_offsets[k]); the blocks' column ranges must be
    increasing and disjoint, so that the nonzeros of the blocks side by side (block 0's first, in
    CasADi's column-major order) are those of the result in its own order."""
    rows, cols = (np.asarray(v, int) for v in block.get_triplet())
    all_rows = (np.asarray(row_offsets)[:, None] + rows[None, :]).ravel()
    all_cols = (np.asarray(col_offsets)[:, None] + cols[None, :]).ravel()
    placed = ca.Sparsity.triplet(height, width, all_rows.tolist(), all_cols.tolist())
    if placed.nnz() != block.nnz() * len(row_offsets):
        raise ValueError("blocks overlap: the nodes' variables are not consecutive")
    return placed
