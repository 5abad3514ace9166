"""Hat placement as a direct-collocation optimal control problem (solved by ``backends``).

Transcription (:class:`Transcription`): a scheme from ``schemes`` (Hermite–Simpson by
default, trapezoidal, Radau) on a mesh of N intervals whose lengths are fractions of the
duration T (uniform unless ``refine`` split some; T itself a variable when the duration is
free). The decision variables are q, v, a and the torques tau at every node (knots and the
scheme's interior points), in one of two layouts of the same NLP (see :class:`Transcription`),
tied by inverse dynamics, tau - RNEA(q, v, a) = 0 at every node, with the CasADi model of
``symbolic`` (O(n), no mass-matrix inverse); ``transcription.torques: expressions``
substitutes tau = RNEA(q, v, a) instead. For Hermite–Simpson the collocation conditions per
interval are

    q_m = (q_k + q_k+1) / 2 + h/8 (v_k - v_k+1)       v_m = (v_k + v_k+1) / 2 + h/8 (a_k - a_k+1)
    q_k+1 - q_k = h/6 (v_k + 4 v_m + v_k+1)           v_k+1 - v_k = h/6 (a_k + 4 a_m + a_k+1)

Limits are hard: at the nodes, joint positions, velocities and (as variables) torques as
variable bounds (substituted torques: rows), and between the nodes the Bernstein coefficients
of each interpolant (see ``_limit_blocks``). The start state is fixed; at the end the arm is at
rest (v = a = 0) with the gripper at the goal pose (planar: position and, with 3 joints or
more, the angle; in 3-D: position and rotation).
Obstacle clearance, when the problem has a scene, is a path constraint at every node.

The objective is the weighted sum of the named terms the file asks for, integrated exactly
on the plan's own polynomials (effort ∫Στ², power ∫Σ(τv)², jerk ∫Σ(da/dt)², time T), each
divided by its value on the baseline so that weights are dimensionless; no term is added
behind the file's back. Minimum time is T plus a bounded regulariser whose scales come from
the limits (see ``Transcription._objective`` and ``docs/objective.md``). The goal pose, a
fixed duration, the weights and the scales are NLP parameters (see ``_declare_parameters``).
The solver is warm-started from the baseline (or, when refining, from the previous mesh's plan
and its multipliers, ``planners.mesh_duals``).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from hatopt import forked
from hatopt.planners import mesh_duals, race
from hatopt.planners.backends import (BACKENDS, NlpSolution, evaluates_kernel_values, solve_nlp, summed_splits,
                                      time_split)
from hatopt.planners.layouts import LAYOUTS, Plain
from hatopt.model.symbolic import SymbolicModel
from hatopt.planners.node_derivatives import NodeRows, inverse_dynamics_functions
from hatopt.planners.row_kernels import KernelRows
from hatopt.planners.schemes import Scheme, bernstein_from_monomial, local_polynomials, local_slices, make_scheme
from hatopt.task import Task
from hatopt.trajectory import PolynomialTrajectory, Trajectory

# With torques as variables, their limits at the nodes are the variables' bounds (no rows, no
# slacks in Ipopt's KKT system) rather than one inequality row per joint and node
TORQUE_BOUNDS = True

@dataclass(frozen=True)
class PathConstraint:
    """Constraints g(q) >= lower at every node (obstacle clearance): a CasADi function of q, its
    rows' names, and the lower bound (which carries a guard for what happens between the nodes):
    one number, or one per row.

    ``windows`` (one ``(start, end)`` per row, fractions of the duration) imposes a row only at the
    nodes whose time lies in its window (at least the first node at or after ``start``): e.g. the
    hat's final descent along its crown's axis. None: every row at every node.

    ``active`` (rows x nodes, bool) imposes only those (row, node) pairs; None with ``lazy``
    chooses them lazily (``planners.lazy``: the answer is the full problem's), ``lazy`` False
    imposes every allowed pair."""

    function: object
    names: list[str]
    lower: float | np.ndarray
    windows: tuple | None = None
    active: np.ndarray | None = None
    lazy: bool = True
    lazy_windows: bool = False  # rows whose window starts at 0 are imposed lazily too (see windowed)
    kernels: object = None  # planners.row_kernels.RowKernels of the first rows, when they are kernels

    @property
    def lower_per_row(self) -> np.ndarray:
        return np.broadcast_to(np.asarray(self.lower, float), (len(self.names),)).copy()

    @property
    def windowed(self) -> np.ndarray:
        """Rows always imposed inside their window, never lazily: every row with a window, or with
        ``lazy_windows`` only those whose window starts after t = 0 (the descent), a row whose
        window only ends early (the hat clear of the head until the descent) being a clearance row
        like the others, imposed lazily within it. The body's rows use that (G1: 35 000 rows
        imposed in the first round without it, 3300 with it); the planar scenes do not (with it
        hat_3r_min_time's refined solve hit the iteration cap, 2026-12-22)."""
        if self.windows is None:
            return np.zeros(len(self.names), bool)
        if self.lazy_windows:
            return np.array([window[0] > 0.0 for window in self.windows])
        return np.array([tuple(window) != (0.0, 1.0) for window in self.windows])

    def allowed(self, times: np.ndarray) -> np.ndarray:
        """(rows x nodes): the pairs each row's window allows, for node ``times`` in fractions of T."""
        if self.windows is None:
            return np.ones((len(self.names), len(times)), bool)
        out = np.zeros((len(self.names), len(times)), bool)
        for row, (start, end) in enumerate(self.windows):
            inside = (times >= start - 1e-9) & (times <= end + 1e-9)
            if not inside.any():
                inside[np.flatnonzero(times >= start - 1e-9)[:1]] = True
            out[row] = inside
        return out

    def values(self, Q: np.ndarray) -> np.ndarray:
        """g at the configurations ``Q`` (n x k): (rows x k), on the free cores' threads (Talos's
        4586 rows at 121 nodes, 700 k interpreted instructions a node: 0.35 s on one, 0.19 s on two;
        each lazy round evaluates them once)."""
        Q = np.atleast_2d(np.asarray(Q, float))
        threads = _free_threads(Q.shape[1])
        mapped = self.function.map(Q.shape[1], "thread", threads) if threads > 1 else self.function.map(Q.shape[1])
        return np.asarray(mapped(Q)).reshape(len(self.names), Q.shape[1])


def _free_threads(columns: int) -> int:
    """Threads for evaluating ``columns`` independent columns here: ``forked.usable_cores``."""
    return max(1, min(forked.usable_cores(), columns))


MAX_KEPT_SUBSETS = 2  # RowSubsets.of keeps this many functions' subsets (most recent last)
MAX_KEPT_SUBSET_FUNCTIONS = 2000  # and each at most this many subsets' functions
_ROW_SUBSETS: list = []


def forget_row_subsets() -> None:
    """Drop the kept row subsets (:meth:`RowSubsets.of`; ``backends.forget_solvers`` calls it)."""
    _ROW_SUBSETS.clear()


class RowSubsets:
    """Functions of q giving only some rows of an SX path-constraint function, one per row subset.

    A lazy round imposes a few rows at most nodes; calling the whole function on a node's
    symbolic q inlines every row there (G1's body: 1851 capsule pairs x 61 nodes, 8 GB and
    minutes of graph building before the unused rows are dropped). Here the function is
    inlined once on a symbol and each subset's Function keeps only the graph its rows need."""

    def __init__(self, function):
        self._q = ca.SX.sym("q", function.size1_in(0))
        self._rows = ca.vertsplit(function(self._q))
        self._by_subset: dict = {}

    @classmethod
    def of(cls, function) -> "RowSubsets":
        """The subsets of ``function``, built once for the last few functions: a path constraint's
        lazy rounds and refined meshes share its function (Talos: 0.2 s to inline its rows, and
        each node's subset function, per round otherwise)."""
        for index, (known, subsets) in enumerate(_ROW_SUBSETS):
            if known is function:
                _ROW_SUBSETS.append(_ROW_SUBSETS.pop(index))
                return subsets
        _ROW_SUBSETS.append((function, cls(function)))
        del _ROW_SUBSETS[:-MAX_KEPT_SUBSETS]
        return _ROW_SUBSETS[-1][1]

    def __call__(self, rows: tuple[int, ...]):
        if rows not in self._by_subset and len(self._by_subset) >= MAX_KEPT_SUBSET_FUNCTIONS:
            self._by_subset.clear()  # kept across rounds, not without bound (G1: thousands of nodes' subsets)
        if rows not in self._by_subset:
            self._by_subset[rows] = ca.Function("rows", [self._q], [ca.vertcat(*[self._rows[r] for r in rows])])
        return self._by_subset[rows]


@dataclass
class CollocationResult:
    """What the solve produced, also when it failed: the last iterate is kept."""

    trajectory: PolynomialTrajectory
    solution: NlpSolution
    backend: str
    build_time_s: float  # the transcription and the solver's build
    constraint_violations: list[str] = field(default_factory=list)
    scales: dict = field(default_factory=dict)  # the cost terms' normalisers (see Transcription._objective)
    terms: dict = field(default_factory=dict)  # per cost term at the plan: value, weight, scale, share (term_values)
    clearance_rows: dict | None = None  # lazy clearance: rows imposed, rows in all, solves (planners.lazy)
    limit_rows: dict | None = None  # lazy between-node limits: intervals imposed, in all, solves (planners.lazy_limits)
    duals: object = None  # planners.mesh_duals.DualPoint: the multipliers, to warm-start a refined mesh
    # every NLP solve that led to this result, in order (lazy rounds; refined meshes after the first,
    # added by planners.refine): intervals, round, constraints, iterations, seconds, time split
    solves: list[dict] = field(default_factory=list)

    success = property(lambda self: self.solution.success)
    status = property(lambda self: self.solution.status)
    iterations = property(lambda self: self.solution.iterations)
    solve_time_s = property(lambda self: self.solution.solve_time_s)
    objective = property(lambda self: self.solution.objective)
    stats = property(lambda self: self.solution.stats)
    compiled = property(lambda self: self.solution.compiled)  # the compiled-code record when solver.compile is set

    @property
    def duration_s(self) -> float:
        return self.trajectory.duration

    @property
    def total_iterations(self) -> int:
        """The iterations of every solve that led to this result (:attr:`solves`)."""
        return sum(record["iterations"] for record in self.solves) if self.solves else self.iterations

    @property
    def total_solve_time_s(self) -> float:
        """The seconds of every solve that led to this result (a race: its wall time)."""
        return sum(record["solve_s"] for record in self.solves) if self.solves else self.solve_time_s

    @property
    def total_split(self) -> dict:
        """``backends.time_split`` summed over every solve that led to this result."""
        return summed_splits([record["split"] for record in self.solves]) if self.solves else time_split(self.stats)


def solve_record(nlp, sol: NlpSolution, round_: int, solve_s: float, raced: bool = False) -> dict:
    """One solve's entry in :attr:`CollocationResult.solves`: a solve retried with the monotone
    barrier counts both attempts (iterations, seconds, split); a raced round, the race's wall
    time and the winner's iterations and split (the loser's work is the race's cost)."""
    stats = sol.stats or {}
    split = time_split(stats)
    if stats.get("retried_split"):
        split = summed_splits([split, stats["retried_split"]])
    return {"intervals": int(nlp.N), "round": round_, "constraints": int(np.size(sol.g)),
            "iterations": int(sol.iterations), "solve_s": float(solve_s), "raced": raced, "split": split}


def pose_error(sym: SymbolicModel, frame: str, q, position, rotation, oriented: bool, planar: bool):
    """Final-pose residual: the position's components, and the orientation's when it is imposed:
    for planar arms sin of the angle error about z, in 3-D the vee of the skew part of
    R_goal^T R (sin of the angle times the axis; zero at the goal, warm-started next to it)."""
    p, R = sym.frame_placement(frame)(q)
    rows = [p[i] - position[i] for i in range(position.shape[0])]
    if oriented:
        error = rotation.T @ R
        skew = [(error[2, 1] - error[1, 2]) / 2, (error[0, 2] - error[2, 0]) / 2, (error[1, 0] - error[0, 1]) / 2]
        rows += skew[2:] if planar else skew
    return ca.vertcat(*rows)


@dataclass
class _Block:
    """A named group of constraints (rows: joints or components, columns: nodes or intervals)."""

    name: str
    expr: object  # CasADi (rows x cols)
    lower: np.ndarray  # per row
    upper: np.ndarray
    unit: str
    columns: str  # "node" or "interval"
    column_numbers: np.ndarray | None = None  # global node/interval index of each column, if not 0, 1, ...
    row_names: list[str] | None = None  # what each row is, where "joint i" is not (path constraints)

    @property
    def size(self) -> int:
        return self.expr.numel()


def joint_limits(model) -> dict:
    """{kind: (interpolant, lower, upper, unit)} of the limits that hold between the nodes too."""
    v_max = np.asarray(model.velocityLimit, float)
    tau_max = np.asarray(model.effortLimit, float)
    return {"position": ("q", np.asarray(model.lowerPositionLimit, float), np.asarray(model.upperPositionLimit, float),
                         "rad"),
            "velocity": ("v", -v_max, v_max, "rad/s"), "torque": ("tau", -tau_max, tau_max, "N·m")}


def hull_rows(scheme: Scheme, key: str, degree: int) -> range:
    """The Bernstein coefficients bounded between the nodes (the others are node values, bounded
    at the nodes): all but the last (s = 1), and the first too unless it is the torque of a
    scheme with no dynamics at the interval's start (Radau: tau there is not a node's)."""
    first = 0 if (key == "tau" and not scheme.dynamic[0]) else 1
    return range(first, degree)


class Transcription:
    """The NLP of one task on one mesh with one scheme: variables, constraints, objective.

    ``layout`` (``layouts.Plain`` or ``layouts.Stagewise``) decides where the variables sit; the
    constraints and cost terms are written once from per-interval local values. Interval
    lengths are T · fractions.
    """

    def __init__(self, task: Task, scheme: Scheme, fractions: np.ndarray, warm_start: Trajectory,
                 path_constraint: PathConstraint | None = None, scales: dict | None = None, layout=LAYOUTS["plain"],
                 limit_mask: dict | None = None, kernel_values: bool = False):
        self.task, self.problem, self.model, self.scheme = task, task.problem, task.model, scheme
        # the kernel rows' values left to their kernels (zeros in the expressions here): only for a
        # solver built with the split derivatives, which evaluates them (backends._derivatives)
        self.kernel_values = kernel_values and isinstance(layout, Plain) and path_constraint is not None \
            and path_constraint.kernels is not None
        self.limit_mask = limit_mask  # {kind: (N,) bool}: intervals whose between-node rows are imposed; None: all
        model = self.model
        self.fractions = np.asarray(fractions, float) / np.sum(fractions)
        n, N, m = model.nv, len(self.fractions), len(scheme.points)
        self.n, self.N, self.m = n, N, m
        self.nodes = N * (m - 1) + 1
        self.layout = layout
        self.sym = SymbolicModel(model)
        self.free_time = task.free_time
        self.local = local_slices(m, N)
        self._declare_parameters()
        self.torque_variables = task.problem.transcription.torques == "variables"
        self.per_node = (4 if self.torque_variables else 3) * n  # rows of W: q, v, a[, tau]
        self.torque_bounds = self.torque_variables and TORQUE_BOUNDS  # their limits as bounds, not rows
        layout.declare(self)
        self.H = ca.repmat(ca.DM(self.fractions).T, n, 1) * ca.repmat(self.T_row, n, 1)  # one column each
        local = layout.local_values(self)
        rows = (slice(0, n), slice(n, 2 * n), slice(2 * n, 3 * n))
        self.q, self.v, self.a = ([w[r, :] for w in local] for r in rows)
        self.Q, self.V, self.A = self.W[:n, :], self.W[n : 2 * n, :], self.W[2 * n : 3 * n, :]
        rnea = self.sym.rnea()
        if self.torque_variables:
            # The torques are variables, tied to the motion by inverse dynamics at every node: the
            # objective's Hessian is then a constant on them and the RNEA's curvature stays per node
            # (substituting tau = RNEA(q, v, a) into the exact effort integral coupled the nodes of an
            # interval and made the Hessian 3.5x dearer: docs/reference-transcription.md)
            self.local_tau = [w[3 * n : 4 * n, :] for w in local]
            self.tau = self.W[3 * n : 4 * n, :]
        else:  # torques as expressions of the motion
            self.tau = rnea.map(self.nodes)(self.Q, self.V, self.A)  # at every node
            self.local_tau = [self.tau[:, sl] for sl in self.local]
            self.local_tau[-1] = layout.right_knot_torque(self, rnea)
        self.polys = local_polynomials(scheme, self.q, self.v, self.a, self.local_tau, self.H)  # between nodes
        self.blocks: list[_Block] = list(layout.linking_blocks(self))
        if self.torque_variables:
            self.blocks.append(_Block("inverse dynamics", self.tau - rnea.map(self.nodes)(self.Q, self.V, self.A),
                                      np.zeros(n), np.zeros(n), "N·m", "node"))
        self._dynamics_blocks()
        self._limit_blocks()
        pose = pose_error(self.sym, task.goal.frame, self.Q[:, -1], self.P["goal position"],
                          self.P["goal rotation"], task.goal.oriented, task.planar)
        self.blocks.append(_Block("final pose", pose, np.zeros(pose.shape[0]), np.zeros(pose.shape[0]),
                                  "(m, or sin of the angle error)", "node", np.array([self.nodes - 1])))
        if path_constraint is not None:
            self.first_path_row = sum(block.size for block in self.blocks)  # path rows come last
            self._path_blocks(path_constraint)
        self._bounds()
        self._warm_start(warm_start)
        self._objective(scales)

    def _declare_parameters(self):
        """The problem's numbers that vary between variants of one problem (goal pose, fixed
        duration, objective weights and scales) are NLP parameters, not constants: the NLP, its
        derivatives and any compiled code then depend only on the model, the mesh and the
        scheme, and one solver serves a whole sweep (see ``solvers``). Bounds (start, limits)
        are the solver's inputs anyway."""
        position, rotation = self.task.goal.position, self.task.goal.rotation
        self.P = {"goal position": ca.SX.sym("goal_position", position.size), "goal rotation": ca.SX.sym("goal_rotation", 3, 3)}
        self.P_value = {"goal position": position, "goal rotation": rotation}
        if not self.free_time:
            self.P["duration"], self.P_value["duration"] = ca.SX.sym("duration"), self.task.duration.seconds

    def parameters(self):
        """The NLP's parameters as one vector (symbols), in the order of :meth:`parameter_values`."""
        return ca.vertcat(*[ca.vec(value) for value in self.P.values()])

    def parameter_values(self) -> np.ndarray:
        return np.concatenate([np.ravel(value, order="F") for value in self.P_value.values()])

    def arrange(self, nodes: np.ndarray, duration: float, copies: float | None = None) -> np.ndarray:
        """A numeric (per_node x nodes) array (and a duration when it is free) as the variable vector."""
        return self.layout.arrange(self, nodes, duration, copies)

    def block(self, *args) -> _Block:
        """A named group of constraints (see :class:`_Block`)."""
        return _Block(*args)

    def _dynamics_blocks(self):
        q, v, a, H = self.q, self.v, self.a, self.H
        for i, defect in enumerate(self.scheme.defects(q, v, a, H)):
            self.blocks.append(_Block(f"collocation {i + 1}", defect, np.zeros(self.n), np.zeros(self.n),
                                      "rad or rad/s", "interval"))
        if not self.scheme.dynamic[0] and self.N > 1:
            # Radau's accelerations (and torques) are polynomials per interval that may jump at the
            # knots; keeping them continuous makes the jerk term mean the same for every scheme: the
            # start of each interval's polynomial equals the knot's acceleration, the previous
            # interval's end value (its last collocation point is the knot)
            start = self.polys["a"][0]
            self.blocks.append(_Block("acceleration continuity", start[:, 1:] - a[0][:, 1:], np.zeros(self.n),
                                      np.zeros(self.n), "rad/s²", "interval", np.arange(1, self.N)))
        if self.torque_bounds:
            return  # the torques are variables: their limits are bounds (``_bounds``)
        dynamic_nodes = self.dynamic_nodes()
        tau_max = np.asarray(self.model.effortLimit, float)
        self.blocks.append(_Block("torque", self.tau[:, dynamic_nodes], -tau_max, tau_max, "N·m", "node",
                                  np.asarray(dynamic_nodes)))

    def _path_blocks(self, constraint: PathConstraint):
        """Path constraints g(q) >= lower at every node (the lower bound carries a guard for what
        happens between the nodes, which the verifier checks densely)."""
        names = constraint.names
        self.path_constraint_names = names
        lower = constraint.lower_per_row
        active = constraint.active
        self.path_kernels = constraint.kernels
        if active is None and constraint.windows is None:
            self.kernel_values = False  # every row's expression, here at once
            self.blocks.append(_Block("clearance", constraint.function.map(self.nodes)(self.Q), lower,
                                      np.full(len(names), np.inf), "m", "node", row_names=list(names)))
            self.path_instances = (np.tile(np.arange(len(names)), self.nodes), np.repeat(np.arange(self.nodes), len(names)))
            return
        if active is None:
            active = constraint.allowed(self.node_times(1.0))
        at_node = {}  # per node that carries imposed rows: row -> g_row there, only the imposed rows
        symbolic = active.copy()
        # the kernel rows (the first ones) are evaluated by their kernels; with none imposed there
        # is nothing to leave out (and no kernel rows for the solve to evaluate)
        self.kernel_values = self.kernel_values and bool(active[: constraint.kernels.rows].any())
        if self.kernel_values:
            symbolic[: constraint.kernels.rows] = False
        if symbolic.any():
            subsets = RowSubsets.of(constraint.function)
            for k in np.flatnonzero(symbolic.any(axis=0)):
                rows = tuple(int(r) for r in np.flatnonzero(symbolic[:, k]))
                at_node[int(k)] = dict(zip(rows, ca.vertsplit(subsets(rows)(self.Q[:, int(k)]))))
        instances = ([], [])  # (row, node) of every path constraint, in constraint order
        for row in np.flatnonzero(active.any(axis=1)):
            nodes = np.flatnonzero(active[row])
            instances[0].append(np.full(len(nodes), row))
            instances[1].append(nodes)
            expr = ca.SX.zeros(1, len(nodes)) if not symbolic[row].any() \
                else ca.horzcat(*[at_node[int(k)][int(row)] for k in nodes])
            name = "descent" if names[row].startswith("descent/") else "clearance"
            self.blocks.append(_Block(name, expr, lower[[row]], np.array([np.inf]), "m", "node", nodes,
                                      row_names=[names[row]]))
        self.path_instances = tuple(np.concatenate(part).astype(int) if part else np.zeros(0, int) for part in instances)

    def kernel_rows(self, compile: bool = True):
        """The path rows that are kernels (``planners.row_kernels.KernelRows``: the first ones of
        the path rows, in constraint order; with a planar scene's kernels all of them, in
        whatever order the rows are imposed), or None: no kernels, kernel rows not first, or a
        layout whose solver reorders the rows."""
        kernels = getattr(self, "path_kernels", None)
        if kernels is None or not isinstance(self.layout, Plain):
            return None
        rows, nodes = self.path_instances
        is_kernel = rows < kernels.rows
        count = int(is_kernel.sum())
        if not count or not is_kernel[:count].all():
            return None
        return KernelRows(kernels, rows[:count], nodes[:count], np.arange(self.nodes) * self.per_node,
                          compile and any(kernels.compiled_kinds()))

    def inverse_dynamics_rows(self, compile: bool = True):
        """The inverse-dynamics rows as :class:`~hatopt.planners.node_derivatives.NodeRows` (their
        derivatives node by node), or None when they cannot be: torques as expressions (no such
        rows), or a layout whose solver reorders the rows (the stagewise one)."""
        if not self.torque_variables or not isinstance(self.layout, Plain):
            return None
        first = 0
        for block in self.blocks:
            if block.name == "inverse dynamics":
                break
            first += block.size
        jacobian, hessian, record = inverse_dynamics_functions(self.sym.rnea(), self.per_node, compile)
        return NodeRows(jacobian, hessian, np.arange(self.nodes) * self.per_node, first, record)

    def dynamic_nodes(self) -> list[int]:
        """Global node indices that carry an acceleration and a torque."""
        nodes = {k * (self.m - 1) + i for k in range(self.N) for i in range(self.m) if self.scheme.dynamic[i]}
        return sorted(nodes)

    def _limit_blocks(self):
        # Limits hold between the nodes too: each interpolant is a polynomial, and a polynomial on
        # [0, 1] stays within the convex hull of its Bernstein (Bezier) coefficients, so bounding
        # those (linear in q, v, a and tau) bounds the whole curve. It also removes the ringing of
        # accelerations (Hermite–Simpson's a_k = c, a_m = -c/2) along arcs where a bound is active.
        polys = self.polys
        for kind, (key, lower, upper, unit) in joint_limits(self.model).items():
            coefs = polys[key]
            degree = len(coefs) - 1
            bernstein = bernstein_from_monomial(degree)
            columns = None if self.limit_mask is None else np.flatnonzero(self.limit_mask[kind])
            if columns is not None and not columns.size:
                continue
            for j in hull_rows(self.scheme, key, degree):
                point = sum(bernstein[j, p] * coefs[p] for p in range(degree + 1) if bernstein[j, p] != 0)
                if columns is not None:
                    point = point[:, columns.tolist()]
                self.blocks.append(_Block(f"{kind} between nodes", point, np.asarray(lower), np.asarray(upper),
                                          unit, "interval", columns))

    def _bounds(self):
        n, model = self.n, self.model
        v_max = np.asarray(model.velocityLimit, float)
        lbx = np.empty((self.per_node, self.nodes))
        ubx = np.empty((self.per_node, self.nodes))
        lbx[:n], ubx[:n] = model.lowerPositionLimit[:, None], model.upperPositionLimit[:, None]
        lbx[n : 2 * n], ubx[n : 2 * n] = -v_max[:, None], v_max[:, None]
        lbx[2 * n :], ubx[2 * n :] = -np.inf, np.inf  # accelerations (and torques: below, or the torque rows)
        if self.torque_bounds:
            tau_max = np.asarray(model.effortLimit, float)[:, None]
            nodes = self.dynamic_nodes()
            lbx[3 * n :, nodes], ubx[3 * n :, nodes] = -tau_max, tau_max
        lbx[:n, 0] = ubx[:n, 0] = self.task.q_start
        lbx[n : 2 * n, 0] = ubx[n : 2 * n, 0] = 0.0  # start at rest
        lbx[n : 3 * n, -1] = ubx[n : 3 * n, -1] = 0.0  # end at rest: v = a = 0
        if not self.scheme.dynamic[0]:
            lbx[2 * n : 3 * n, 0] = ubx[2 * n : 3 * n, 0] = 0.0  # no acceleration lives at t = 0 in this scheme
        low, high = self.task.duration.bounds_s if self.free_time else (0.0, 0.0)
        self.lbx, self.ubx = self.arrange(lbx, low, -np.inf), self.arrange(ubx, high, np.inf)
        self.node_lbx, self.node_ubx = lbx, ubx

    def knot_times(self, duration: float) -> np.ndarray:
        """Times of the mesh's knots for a given duration."""
        return _knots(self.fractions, duration)

    def node_times(self, duration: float) -> np.ndarray:
        """Times of every node for a given duration."""
        return mesh_node_times(self.scheme, self.fractions, duration)

    def _warm_start(self, warm_start: Trajectory):
        guess = warm_start.sample(self.node_times(warm_start.duration))
        motion = np.clip(np.vstack([guess["q"].T, guess["v"].T, guess["a"].T]), self.node_lbx[: 3 * self.n],
                         self.node_ubx[: 3 * self.n])
        n = self.n
        if self.torque_variables:
            tau = np.array(self.sym.rnea().map(self.nodes)(motion[:n], motion[n : 2 * n], motion[2 * n :]))
            motion = np.vstack([motion, tau])
        self.x0 = self.arrange(motion, warm_start.duration)

    def variables(self):
        """The decision variables as one vector, in the layout's order."""
        return self.vector

    def _objective(self, scales: dict | None):
        """The objective the file states, and nothing else (see ``docs/objective.md``).

        Fixed duration: Σ weight · term / scale, each term divided by its value on the baseline
        (the first warm start; later solves of the same problem, mesh refinement, reuse those
        scales). With one term, the scale is a constant factor and leaves the argmin alone;
        with several, the weights compare terms in proportion to the textbook motion.

        Free duration (minimum time): T + ε Σ weight · term / scale with ε =
        ``free_time_regulariser`` and scales from the limits, not from a baseline: effort by
        Σ τmax², power by Σ (τmax vmax)². The limits hold everywhere on the interpolants (the
        Bernstein bounds), so each of these integrals is at most T, the objective lies in
        [T, T (1 + ε (w_effort + w_power))], and the minimiser's T exceeds the pure minimum time
        T* by at most that factor (0.1 % with the defaults) whatever the baseline, the duration
        bounds or the units. Jerk has no such bound; a positive jerk weight with a free duration
        keeps the baseline's scale and is a real trade-off (report.json gives its share). The
        whole objective is divided by the warm start's duration, a constant (conditioning only).
        """
        terms = self.cost_terms()
        weights = self.problem.objective.model_dump()
        regulariser = weights.pop("free_time_regulariser")
        if scales is None:
            at_guess = ca.Function("terms", [self.variables(), self.parameters()], list(terms.values()))(
                self.initial_guess(), self.parameter_values())
            scales = {name: max(float(value), 1e-12) for name, value in zip(terms, at_guess)}
            if self.free_time:
                scales.update(self._limit_scales(scales["time"]))
        if self.free_time:
            weights = {name: value * regulariser for name, value in weights.items()}
            weights["time"] = 1.0
        self.scales, self.weights = scales, weights
        present = [name for name in terms if weights.get(name)]  # which terms exist is structure; their weights are data
        self.P["weights"], self.P_value["weights"] = ca.SX.sym("weights", len(present)), [weights[k] for k in present]
        self.P["scales"], self.P_value["scales"] = ca.SX.sym("scales", len(present)), [scales[k] for k in present]
        self.terms = terms
        self.objective = sum(self.P["weights"][i] * terms[name] / self.P["scales"][i] for i, name in enumerate(present))

    def _limit_scales(self, duration: float) -> dict:
        """Minimum-time scales of effort and power: their largest possible value per second under
        the limits, times a constant duration (see :meth:`_objective`). A joint without a finite
        limit leaves the baseline's scale in place."""
        tau_max = np.asarray(self.model.effortLimit, float)
        v_max = np.asarray(self.model.velocityLimit, float)
        bounds = {"effort": np.sum(tau_max**2), "power": np.sum((tau_max * v_max) ** 2)}
        return {name: duration * float(bound) for name, bound in bounds.items() if np.isfinite(bound) and bound > 0}

    def term_values(self, x: np.ndarray) -> dict:
        """Each cost term at a point: its value (in its own units), weight, scale, its part of
        the objective (weight · value / scale) and that part's share of the objective."""
        values = ca.Function("terms", [self.variables(), self.parameters()], list(self.terms.values()))(
            x, self.parameter_values())
        out = {}
        for name, value in zip(self.terms, values):
            weight = float(self.weights.get(name, 0.0))
            if weight:
                out[name] = {"value": float(value), "weight": weight, "scale": float(self.scales[name]),
                             "contribution": weight * float(value) / float(self.scales[name])}
        total = sum(term["contribution"] for term in out.values())
        for term in out.values():
            term["share"] = term["contribution"] / total if total else 0.0
        return out

    def initial_guess(self) -> np.ndarray:
        return self.x0

    def cost_terms(self) -> dict:
        """The named integrals, each exact on the plan's own polynomials (the curves the verifier
        integrates and reports): effort ∫Στ², power ∫Σ(τv)², jerk ∫Σ(da/dt)², and time T.

        By Gauss–Legendre with enough points for the integrand's degree (for Hermite–Simpson τ is
        quadratic, τ² quartic: 3 points). The scheme's own quadrature (Simpson) is exact only to
        degree 3; on τ² it reads (τ_k - 2 τ_m + τ_k+1)² h / 30 more than the plan's effort, so its
        minimiser is not quite the stated optimum (0.05 % on hat_3r at 50 intervals).
        """
        polys = self.polys
        a_coefs = polys["a"]
        slope = [p * a_coefs[p] for p in range(1, len(a_coefs))]  # da/ds; jerk = (da/ds) / h
        power = _product(polys["tau"], polys["v"])
        return {"effort": self._integral(polys["tau"]), "power": self._integral(power),
                "jerk": self._integral(slope, power_of_h=-1) if slope else ca.DM(0),
                "time": self.T if self.free_time else ca.DM(0)}

    def _integral(self, coefs: list, power_of_h: int = 1):
        """Σ over intervals of h^power_of_h ∫_0^1 Σ_joints p(s)² ds, exactly (Gauss–Legendre), for
        the polynomial p with monomial coefficients ``coefs`` ((n x N) each)."""
        points = len(coefs)  # p² has degree 2 (len - 1); Gauss with `points` nodes is exact to 2 points - 1
        nodes, weights = np.polynomial.legendre.leggauss(points)
        h_row = self.H[0, :] ** power_of_h
        total = 0
        for s, w in zip((nodes + 1) / 2, weights / 2):
            value = sum(c * s**p for p, c in enumerate(coefs))
            total += w * ca.sum2(h_row * ca.sum1(value**2))
        return total

    def constraints(self):
        g = ca.vertcat(*[ca.vec(b.expr) for b in self.blocks])
        lbg = np.concatenate([np.repeat(b.lower[:, None], b.expr.shape[1], 1).ravel("F") for b in self.blocks])
        ubg = np.concatenate([np.repeat(b.upper[:, None], b.expr.shape[1], 1).ravel("F") for b in self.blocks])
        return g, lbg, ubg

    def constraint_keys(self) -> list[tuple]:
        """One key per entry of :meth:`constraints`, the same for the same constraint in another
        transcription of the task on the same mesh (a lazy round that imposes more rows): the
        block's position (path rows: their name) and the entry's row and column numbers."""
        keys, seen = [], {}
        for block in self.blocks:
            rows, cols = block.expr.shape
            seen[block.name] = seen.get(block.name, -1) + 1  # the k-th block of that name: a kind's
            # between-node rows are all there or none (planners.lazy_limits), so k is stable
            ident = ("path", block.row_names[0]) if block.name in ("clearance", "descent") and block.row_names \
                and rows == 1 else ("block", block.name, seen[block.name])
            columns = block.column_numbers if block.column_numbers is not None else np.arange(cols)
            keys += [(ident, r, int(columns[c])) for c in range(cols) for r in range(rows)]
        return keys

    def constraint_columns(self) -> list[str]:
        """Per entry of :meth:`constraint_keys`, whether its column is a node or an interval."""
        return [block.columns for block in self.blocks for _ in range(block.size)]

    def stage_form(self):
        """The stagewise NLP as Fatrop needs it (see ``layouts.Stagewise.stage_form``)."""
        if isinstance(self.layout, Plain):
            raise ValueError("the stage structure exists for the stagewise layout only")
        return self.layout.stage_form(self)

    def violations(self, g_value: np.ndarray, tol: float, x: np.ndarray | None = None) -> list[str]:
        """Constraints violated at a point, grouped by name, row and node/interval span; with the
        point ``x``, also its torque variables beyond their bounds (the limits of torques as
        variables are bounds, not rows; a solver that failed may leave them broken)."""
        messages = self._constraint_violations(g_value, tol)
        if x is not None and self.torque_bounds:
            x = np.asarray(x, float).ravel()
            excess = np.maximum(x - np.asarray(self.ubx, float), np.asarray(self.lbx, float) - x)
            for j in range(self.n):
                marked = np.zeros((self.per_node, self.nodes))
                marked[3 * self.n + j] = 1.0
                joint = self.arrange(marked, 0.0, 0.0) > 0.5  # joint j's torque variables, in solver order
                worst = excess[joint].max(initial=0.0)
                if worst > tol:
                    messages.append(f"torque joint {j + 1} beyond its limit at some nodes by up to {worst:.3g} N·m")
        return messages

    def _constraint_violations(self, g_value: np.ndarray, tol: float) -> list[str]:
        messages, offset = [], 0
        for block in self.blocks:
            rows, cols = block.expr.shape
            values = np.asarray(g_value[offset : offset + rows * cols]).reshape((rows, cols), order="F")
            offset += rows * cols
            excess = np.maximum(values - block.upper[:, None], block.lower[:, None] - values)
            for r in range(rows):
                bad = np.flatnonzero(excess[r] > tol)
                if block.column_numbers is not None:
                    bad = block.column_numbers[bad]
                if bad.size:
                    label = self._component_name(block, r) if block.name == "final pose" or block.row_names \
                        else f"joint {r + 1}"
                    span = f"{bad[0] + 1}" if bad.size == 1 else f"{bad[0] + 1}–{bad[-1] + 1}"
                    where = f", {block.columns}s {span}," if cols > 1 else ""
                    worst = excess[r][excess[r] > tol].max()
                    messages.append(f"{block.name} {label}{where} by up to {worst:.3g} {block.unit}")
        return messages

    def _component_name(self, block, row):
        if block.row_names is not None:
            return block.row_names[row]
        return (("x", "y", "orientation") if block.size <= 3 else ("x", "y", "z", "rx", "ry", "rz"))[row]

    def trajectory(self, x: np.ndarray) -> PolynomialTrajectory:
        """The plan at a point of the NLP, as the polynomials the scheme implies."""
        n = self.n
        W, T = ca.Function("nodes", [self.vector, self.parameters()], [self.W, self.T])(x, self.parameter_values())
        W, duration = np.array(W), float(T)
        Q, V, A = W[:n], W[n : 2 * n], W[2 * n : 3 * n]
        tau = np.array(self.sym.rnea().map(self.nodes)(Q, V, A))  # the motion's own (= the variables at a solution)
        knots = self.knot_times(duration)
        return PolynomialTrajectory.from_nodes(self.scheme, knots, Q, V, A, tau)


def _knots(fractions: np.ndarray, duration: float) -> np.ndarray:
    """Knot times from interval fractions (summing to 1), the last exactly ``duration`` (the
    cumulative sum of a refined mesh's fractions can end a rounding error off 1)."""
    knots = np.concatenate([[0.0], np.cumsum(fractions)]) * duration
    knots[-1] = duration
    return knots


def mesh_node_times(scheme: Scheme, fractions: np.ndarray, duration: float) -> np.ndarray:
    """Times of every node of a mesh (interval ``fractions`` of ``duration``) for ``scheme``."""
    fractions = np.asarray(fractions, float) / np.sum(fractions)
    knots = _knots(fractions, duration)
    h = np.diff(knots)
    inner = (knots[:-1, None] + h[:, None] * scheme.points[None, :-1]).ravel()
    return np.concatenate([inner, knots[-1:]])


def _product(a: list, b: list) -> list:
    """Monomial coefficients of the product of two polynomials given by their coefficients."""
    out = [0] * (len(a) + len(b) - 1)
    for i, x in enumerate(a):
        for j, y in enumerate(b):
            out[i + j] = out[i + j] + x * y
    return out


# Ipopt's options for a lazy round after the first (planners.lazy): it starts from the previous
# round's optimum and multipliers (the new rows' multipliers zero), pushed off its bounds as
# little as may be. mu_init is read only by the monotone barrier update (a file's choice): with it
# from 0.1 that walked away from the point and back (measured: docs/body-collision.md); the
# adaptive update, the default, chooses its own barrier from the point.
LAZY_WARM_START = {
    "warm_start_init_point": "yes",
    "mu_init": 1e-6,
    "warm_start_bound_push": 1e-9,
    "warm_start_bound_frac": 1e-9,
    "warm_start_slack_bound_push": 1e-9,
    "warm_start_slack_bound_frac": 1e-9,
    "warm_start_mult_bound_push": 1e-9,
}


# a refined mesh's first round starts from the coarser mesh's multipliers (planners.mesh_duals),
# the slacks and multipliers kept 1e-5 off their bounds: with LAZY_WARM_START's 1e-9 hat_3r_head's
# refined mesh took 47 iterations to another local optimum (19 cold), with 1e-5 12 to the same one
# (hat_3r 41 -> 13 over two meshes, talos_hat 22 -> 7, hat_3r_min_time 60 -> 60; docs/measurements.md)
MESH_WARM_START = {**LAZY_WARM_START, **{option: 1e-5 for option in (
    "warm_start_bound_push", "warm_start_bound_frac", "warm_start_slack_bound_push", "warm_start_slack_bound_frac",
    "warm_start_mult_bound_push")}}


def carried_multipliers(old: "Transcription", solution: NlpSolution, new: "Transcription") -> tuple:
    """``(lam_x0, lam_g0)`` for ``new`` from ``old``'s solution: the same variables, and each
    constraint's multiplier where ``old`` had that constraint (zero for rows added since)."""
    lam_g = dict(zip(old.constraint_keys(), solution.lam_g))
    lam_g0 = np.array([lam_g.get(key, 0.0) for key in new.constraint_keys()])
    return solution.lam_x, lam_g0


def _prepare_round(task: Task, scheme: Scheme, fractions: np.ndarray, mask, backend, options: dict, solver,
                   lazy: bool, duals, constraint, warm_start: Trajectory, scales, previous):
    """One round's NLP and the call that solves it (``solve(on_iteration)``): warm-started from
    ``previous`` (the last round's NLP and solution) with its multipliers when the rows are lazy,
    or, in a round that starts from the first warm start (the first, or a restart), from ``duals``
    (the multipliers at that warm start, another mesh's solution: ``planners.mesh_duals``)."""
    # the warm starts' options below never choose the Hessian: the file's options decide (the file's win)
    nlp = Transcription(task, scheme, fractions, warm_start, constraint, scales, backend.layout, mask,
                        kernel_values=evaluates_kernel_values(backend, options, solver.compile))
    multipliers, round_options = None, options
    if previous is not None and backend.name == "ipopt" and lazy and LAZY_WARM_START:
        multipliers = carried_multipliers(*previous, nlp)
        round_options = {**LAZY_WARM_START, **options}  # the file's own options win
    elif previous is None and duals is not None and backend.name == "ipopt" and isinstance(nlp.layout, Plain) \
            and MESH_WARM_START:
        multipliers = mesh_duals.carried(duals, nlp)
        round_options = {**MESH_WARM_START, **options}
    # lazy limits alone: each re-solve starts from the defaults (the adaptive barrier); the small
    # barrier of LAZY_WARM_START stopped short of the optimum on the harder 3R variant (0.9 %
    # above it, tests/test_lazy_limits.py)

    def solve(on_iteration):
        return solve_nlp(nlp, backend, solver.max_iter, round_options, on_iteration, solver.compile, multipliers)
    return nlp, solve


def _race(prepared: list, round_: int, restarts: list[bool]) -> tuple[int, NlpSolution, dict]:
    """Solve the round's candidates (``planners.race``; ``restarts``: which of them restart from
    the first warm start): the winner's index and solution (the first candidate's when none
    converged; its exception if it raised), and what the race did, for
    ``CollocationResult.clearance_rows`` (the loser's iterations: those it used before it was
    stopped, which depend on timing). No iteration is reported to the caller's callback meanwhile."""
    from hatopt.pipeline import stage

    stage(f"lazy round {round_}: restarting and continuing side by side" if race.side_by_side()
          else f"lazy round {round_}: restarting, then continuing")
    began = time.perf_counter()
    outcome = race.run([solve for _, solve in prepared])
    index = outcome.winner if outcome.winner is not None else 0
    solution = outcome.solutions[index]
    if isinstance(solution, Exception):
        raise solution
    names = ["restarted" if restart else "continued" for restart in restarts]
    record = {"round": round_, "kept": names[index], "iterations": dict(zip(names, outcome.iterations)),
              "wall_s": time.perf_counter() - began}
    return index, solution, record


def transcribe_and_solve(
    task: Task,
    warm_start: Trajectory,
    on_iteration=None,
    fractions: np.ndarray | None = None,
    path_constraint: PathConstraint | None = None,
    scales: dict | None = None,
    refined: bool = False,
    duals=None,
    racing: bool | None = None,
) -> CollocationResult:
    """Build the collocation NLP of ``task`` (scheme, mesh and solver from its file) and solve it.

    ``refined``: the warm start is the optimum of a coarser mesh, so fewer lazy rows are imposed
    at first (those within ``lazy.REFINED_ACTIVATION_M`` of binding there), its rounds never race
    (they start next to the optimum), and ``duals`` (``planners.mesh_duals.DualPoint``, that
    optimum's multipliers) warm-start it. ``racing``: whether a round after a plan 2-5 cm through
    the body races restarting against continuing (``planners.race``) or restarts
    (``lazy.next_round``); None: for an arm in 3-D (lazy rounds of seconds; Talos's third round 24
    iterations continuing instead of 55 restarting), not for a planar arm, whose rounds take about
    a second, of which the race's own cost (a second NLP, the fork, both solves on the two cores)
    took more than it saved (hat_3r end to end, the restart winning: 8.5 s racing, 7.7 s not, medians
    of 3); False for the multi-start's further starts (a start's plan does not depend on its process)."""
    t_build = time.perf_counter()
    settings, solver = task.problem.transcription, task.problem.solver
    scheme = make_scheme(settings.method, settings.degree)
    if fractions is None:
        fractions = np.full(settings.intervals, 1.0 / settings.intervals)
    backend = BACKENDS[solver.backend]
    options = getattr(solver, backend.name)
    constraint = path_constraint
    lazy = constraint is not None and constraint.active is None and constraint.lazy
    if lazy:  # only the clearance rows that can bind (planners.lazy); more are added if violated
        from hatopt.planners import lazy as rows

        allowed = path_constraint.allowed(mesh_node_times(scheme, fractions, 1.0))
        constraint = rows.initial_rows(path_constraint, warm_start.sample(
            mesh_node_times(scheme, fractions, warm_start.duration))["q"].T, allowed,
            rows.REFINED_ACTIVATION_M if refined else rows.ACTIVATION_M)
    lazy_limits = settings.limits_between_nodes == "lazy"
    if lazy_limits:  # the between-node rows only where they can bind (planners.lazy_limits)
        from hatopt.planners import lazy_limits as hull

        mask = hull.initial_mask(task.model, warm_start, _knots(fractions / np.sum(fractions), warm_start.duration))
    else:
        mask = None
    build_s = 0.0
    first = (warm_start, scales)  # where a round restarts when the last one went through the body
    # the next round's candidates: (whether it restarts from ``first``, and its rows, warm start,
    # scales, the last round's NLP and solution whose multipliers warm-start it); two when a race
    # between restarting and continuing is run
    candidates = [(True, (constraint, warm_start, scales, None))]
    races, solves = [], []
    for round_ in range(1, 100):
        prepared = [_prepare_round(task, scheme, fractions, mask, backend, options, solver, lazy, duals, *candidate)
                    for _, candidate in candidates]
        build_s += time.perf_counter() - t_build
        if len(prepared) == 1:
            (nlp, solve), constraint = prepared[0], candidates[0][1][0]
            sol = solve(on_iteration)
            solves.append(solve_record(nlp, sol, round_, sol.solve_time_s))
        else:
            index, sol, record = _race(prepared, round_, [restart for restart, _ in candidates])
            races.append(record)
            nlp, constraint = prepared[index][0], candidates[index][1][0]
            # the race's wall time, not one entrant's
            solves.append(solve_record(nlp, sol, round_, record["wall_s"] - sol.build_time_s, raced=True))
        build_s += sol.build_time_s
        trajectory = nlp.trajectory(sol.x)
        if not (lazy or lazy_limits) or not sol.success:
            break
        # every row at every node of the plan, once (planners.lazy)
        values = constraint.values(trajectory.sample(nlp.node_times(trajectory.duration))["q"].T) if lazy else None
        missing = rows.missing_rows(constraint, values, allowed) if lazy else np.zeros(0, bool)
        broken = hull.hull_violations(task.model, scheme, trajectory) if lazy_limits else None
        if not missing.any() and not (lazy_limits and hull.missing(mask, broken)):
            break
        if lazy_limits:
            mask = hull.with_intervals(mask, broken, round_)
        t_build = time.perf_counter()
        # restart from the first round's warm start instead of this plan (planners.lazy), or race both
        # (not on a refined mesh: its rounds start next to the optimum)
        choices = rows.next_rounds(constraint, values, missing, round_, allowed,
                                   race=(not task.planar if racing is None else racing) and not refined) \
            if missing.any() else [(constraint, False)]
        candidates = [(restart, (rows_, *first, None) if restart else (rows_, trajectory, nlp.scales, (nlp, sol)))
                      for rows_, restart in choices]
    if round_ > 1:  # the effort of every round, not only the last
        sol = dataclasses.replace(sol, solve_time_s=sum(r["solve_s"] for r in solves),
                                  iterations=sum(r["iterations"] for r in solves))
    violations = [] if sol.success else nlp.violations(sol.g, 1e-6, sol.x)
    return CollocationResult(
        trajectory=trajectory,
        solution=sol,
        backend=backend.name,
        build_time_s=build_s,
        constraint_violations=violations,
        scales=nlp.scales,
        clearance_rows=None if constraint is None else {
            "imposed": int(constraint.active.sum()) if constraint.active is not None else len(constraint.names) * nlp.nodes,
            "total": len(constraint.names) * nlp.nodes, "solves": round_, **({"races": races} if races else {})},
        limit_rows=None if not lazy_limits else {**hull.counts(mask, nlp.N), "solves": round_},
        terms=nlp.term_values(sol.x),
        duals=mesh_duals.dual_point(nlp, sol) if task.problem.refine is not None and backend.name == "ipopt"
        and isinstance(nlp.layout, Plain) and sol.lam_x is not None else None,
        solves=solves,
    )
