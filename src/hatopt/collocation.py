"""Hat placement as a direct-collocation optimal control problem, solved by Ipopt.

Transcription (:class:`Transcription`): a scheme from ``schemes`` (Hermite–Simpson by
default, trapezoidal, Radau) on a mesh of N intervals whose lengths are fractions of the
duration T (uniform unless ``refine`` split some; T itself a variable when the duration is
free). The decision variables are q, v and a at every node (knots and the scheme's interior
points), stored node by node (stage order). The torques are *expressions*,
tau = RNEA(q, v, a), of the CasADi model of ``symbolic`` mapped over all nodes: inverse
dynamics is O(n) and needs no mass-matrix inverse. For Hermite–Simpson the collocation
conditions per interval are

    q_m = (q_k + q_k+1) / 2 + h/8 (v_k - v_k+1)       v_m = (v_k + v_k+1) / 2 + h/8 (a_k - a_k+1)
    q_k+1 - q_k = h/6 (v_k + 4 v_m + v_k+1)           v_k+1 - v_k = h/6 (a_k + 4 a_m + a_k+1)

Limits are hard: joint positions and velocities as variable bounds, torques as constraints
on the RNEA expressions, at every node and between the nodes (the Bernstein coefficients of
each interpolant, see ``_limit_blocks``). The start state is fixed; at the end the arm is at
rest (v = a = 0) with the gripper at the goal position (and orientation, 3 joints or more).
Obstacle clearance, when the problem has a scene, is a path constraint at every node.

Torques as expressions or as variables, measured on hat_3r (median of 3 solves, this
machine): with tau = RNEA(q, v, a) as expressions, 29 iterations / 116 ms at N = 50 and
26 / 495 ms at N = 200; with tau as extra variables and RNEA(q, v, a) = tau as equality
constraints, 32 / 122 ms and 28 / 511 ms, to the same optimum (effort equal to 1e-5).
Solve times tie; the expression form has a quarter fewer variables, so it is the one kept.

The objective is a weighted sum of named terms integrated by the scheme's quadrature
(effort ∫Στ², power ∫Σ(τv)², jerk ∫Σ(da/dt)², time T), each divided by its value on the
baseline so that weights are dimensionless. Ipopt is warm-started from the baseline (or,
when refining, from the previous mesh's plan).
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from .baseline import controls_orientation
from .problem import Problem
from .robots import is_planar_z
from .symbolic import SymbolicModel
from .schemes import Scheme, bernstein_from_monomial, interval_polynomials, local_slices, make_scheme
from .trajectory import PolynomialTrajectory, Trajectory

# Tolerances tight enough for the verifier's 1e-6 pose check; Ipopt's own defaults otherwise.
# Measured alternatives (iterations on hat_3r / weak_shoulder /
# min_time / head, and hat_3r at N = 400): default 26 / 23 / 31 / 235, 27; mu_init 1e-3
# 23 / 27 / 26 / 159, 33 (N = 400 solve 1.17 -> 1.45 s); mu_strategy adaptive 17 / 24 / 33 / 285.
# No option wins everywhere, so the default stays and hat_3r_head sets mu_init in its file.
DEFAULT_IPOPT_OPTIONS = {
    "tol": 1e-8,
    "constr_viol_tol": 1e-9,
    "print_level": 0,
    "sb": "yes",
}



STATUS_WORDS = {  # Ipopt's return status, said in words for reports
    "Solve_Succeeded": "converged to an optimum",
    "Solved_To_Acceptable_Level": "converged to the acceptable (looser) tolerance only",
    "Infeasible_Problem_Detected": "locally infeasible: Ipopt found no motion that meets every constraint",
    "Maximum_Iterations_Exceeded": "stopped at the iteration cap (solver.max_iter)",
    "Maximum_CpuTime_Exceeded": "stopped at the time cap",
    "Restoration_Failed": "the restoration phase failed to find a feasible point",
    "Search_Direction_Becomes_Too_Small": "stalled: the search direction became too small",
    "Error_In_Step_Computation": "failed: error in the step computation",
    "User_Requested_Stop": "interrupted by the user",
    "Invalid_Number_Detected": "failed: NaN or infinity in a function evaluation",
}


def describe_status(status: str) -> str:
    """Ipopt's status code followed by what it means."""
    return f"{status} ({STATUS_WORDS[status]})" if status in STATUS_WORDS else status


@dataclass
class CollocationResult:
    """What the solve produced, also when it failed: the last iterate is kept."""

    trajectory: PolynomialTrajectory
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    objective: float
    duration_s: float
    constraint_violations: list[str] = field(default_factory=list)
    scales: dict = field(default_factory=dict)  # the cost terms' normalisers (see Transcription._objective)
    stats: dict = field(default_factory=dict, repr=False)


class _IterationCounter(ca.Callback):
    """Ipopt iteration callback that forwards the iteration number to ``on_iteration``."""

    def __init__(self, nx: int, ng: int, on_iteration):
        ca.Callback.__init__(self)
        self._nx, self._ng, self._on_iteration, self._count = nx, ng, on_iteration, 0
        self.construct("iteration_counter", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        sizes = {"f": 1, "x": self._nx, "lam_x": self._nx, "g": self._ng, "lam_g": self._ng, "p": 0, "lam_p": 0}
        return ca.Sparsity.dense(sizes[name], 1)

    def eval(self, arg):
        self._count += 1
        self._on_iteration(self._count)
        return [0]


def pose_error(model: pin.Model, sym: SymbolicModel, frame: str, q, position, angle):
    """Final-pose residual: position in the plane and sin of the angle error about z (planar arms)."""
    if not is_planar_z(model):
        raise NotImplementedError("goal poses are planar for now: the arm must turn about z")
    p, rotation = sym.frame_placement(frame)(q)
    c, s = np.cos(angle), np.sin(angle)
    # z component of the vee of the skew part of R_goal^T R: sin(theta - angle) for planar rotations
    sin_error = c * rotation[1, 0] - s * rotation[0, 0]
    position_error = [p[0] - position[0], p[1] - position[1]]
    return ca.vertcat(*position_error, sin_error) if controls_orientation(model) else ca.vertcat(*position_error)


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

    @property
    def size(self) -> int:
        return self.expr.numel()


class Transcription:
    """The NLP of one problem on one mesh with one scheme: variables, constraints, objective.

    Decision variables are q, v, a at every node (knots and the scheme's interior points), in
    stage order, plus the duration T when it is free. Interval lengths are T · fractions.
    """

    def __init__(self, problem: Problem, model: pin.Model, scheme: Scheme, fractions: np.ndarray,
                 warm_start: Trajectory, path_constraints=None, scales: dict | None = None):
        self.problem, self.model, self.scheme = problem, model, scheme
        self.fractions = np.asarray(fractions, float) / np.sum(fractions)
        n, N, m = model.nv, len(self.fractions), len(scheme.points)
        self.n, self.N, self.m = n, N, m
        self.nodes = N * (m - 1) + 1
        self.sym = SymbolicModel(model)
        self.free_time = problem.duration_free
        self.w = ca.SX.sym("w", 3 * n, self.nodes)
        self.T = ca.SX.sym("T") if self.free_time else problem.duration_s
        Q, V, A = self.w[:n, :], self.w[n : 2 * n, :], self.w[2 * n :, :]
        self.Q, self.V, self.A = Q, V, A
        self.tau = self.sym.rnea().map(self.nodes)(Q, V, A)
        H = ca.repmat(ca.DM(self.fractions).T, n, 1) * self.T  # interval lengths, one column each
        self.H = H
        local = local_slices(m, N)
        self.local = local
        self.polys = interval_polynomials(scheme, Q, V, A, self.tau, H)  # the plan between the nodes
        self.blocks: list[_Block] = []
        self._dynamics_blocks(Q, V, A, H, local)
        self._limit_blocks(Q, V, A, H)
        pose = pose_error(model, self.sym, problem.goal.frame, Q[:, -1], problem.goal.position_m,
                          problem.goal_angle_rad)
        self.blocks.append(_Block("final pose", pose, np.zeros(pose.shape[0]), np.zeros(pose.shape[0]),
                                  "(m, or sin of the angle error)", "node"))
        if path_constraints is not None:
            self._path_blocks(*path_constraints)
        self._bounds()
        self._warm_start(warm_start)
        self._objective(scales)

    def _dynamics_blocks(self, Q, V, A, H, local):
        q = [Q[:, sl] for sl in local]
        v = [V[:, sl] for sl in local]
        a = [A[:, sl] for sl in local]
        for i, defect in enumerate(self.scheme.defects(q, v, a, H)):
            self.blocks.append(_Block(f"collocation {i + 1}", defect, np.zeros(self.n), np.zeros(self.n),
                                      "rad or rad/s", "interval"))
        if not self.scheme.dynamic[0] and self.N > 1:
            # Radau's accelerations (and torques) are polynomials per interval that may jump at the
            # knots; keeping them continuous makes the jerk term mean the same for every scheme
            a_coefs = [sum(self.scheme.control[i, p] * a[i] for i in range(1, self.m)) for p in
                       range(self.scheme.control.shape[1])]
            start, end = a_coefs[0][:, 1:], sum(a_coefs)[:, :-1]
            self.blocks.append(_Block("acceleration continuity", start - end, np.zeros(self.n), np.zeros(self.n),
                                      "rad/s²", "interval"))
        dynamic_nodes = self.dynamic_nodes()
        tau_max = np.asarray(self.model.effortLimit, float)
        self.blocks.append(_Block("torque", self.tau[:, dynamic_nodes], -tau_max, tau_max, "N·m", "node",
                                  np.asarray(dynamic_nodes)))

    def _path_blocks(self, function, names, lower: float):
        """Path constraints g(q) >= lower at every node (the caller's lower bound carries a guard
        for what happens between the nodes, which the verifier checks densely)."""
        self.path_constraint_names = names
        bound = (np.full(len(names), lower), np.full(len(names), np.inf))
        self.blocks.append(_Block("clearance", function.map(self.nodes)(self.Q), *bound, "m", "node"))

    def dynamic_nodes(self) -> list[int]:
        """Global node indices that carry an acceleration and a torque."""
        nodes = {k * (self.m - 1) + i for k in range(self.N) for i in range(self.m) if self.scheme.dynamic[i]}
        return sorted(nodes)

    def _limit_blocks(self, Q, V, A, H):
        # Limits hold between the nodes too: each interpolant is a polynomial, and a polynomial on
        # [0, 1] stays within the convex hull of its Bernstein (Bezier) coefficients, so bounding
        # those (linear in q, v, a and tau) bounds the whole curve. It also removes the ringing of
        # accelerations (Hermite–Simpson's a_k = c, a_m = -c/2) along arcs where a bound is active.
        model = self.model
        v_max = np.asarray(model.velocityLimit, float)
        tau_max = np.asarray(model.effortLimit, float)
        polys = self.polys
        limits = {"position": ("q", model.lowerPositionLimit, model.upperPositionLimit, "rad"),
                  "velocity": ("v", -v_max, v_max, "rad/s"), "torque": ("tau", -tau_max, tau_max, "N·m")}
        for kind, (key, lower, upper, unit) in limits.items():
            coefs = polys[key]
            degree = len(coefs) - 1
            bernstein = bernstein_from_monomial(degree)
            first = 0 if (key == "tau" and not self.scheme.dynamic[0]) else 1
            for j in range(first, degree):  # the last coefficient is the node value at s = 1
                point = sum(bernstein[j, p] * coefs[p] for p in range(degree + 1) if bernstein[j, p] != 0)
                self.blocks.append(_Block(f"{kind} between nodes", point, np.asarray(lower), np.asarray(upper),
                                          unit, "interval"))

    def _bounds(self):
        n, model, problem = self.n, self.model, self.problem
        v_max = np.asarray(model.velocityLimit, float)
        lbx = np.empty((3 * n, self.nodes))
        ubx = np.empty((3 * n, self.nodes))
        lbx[:n], ubx[:n] = model.lowerPositionLimit[:, None], model.upperPositionLimit[:, None]
        lbx[n : 2 * n], ubx[n : 2 * n] = -v_max[:, None], v_max[:, None]
        lbx[2 * n :], ubx[2 * n :] = -np.inf, np.inf
        lbx[:n, 0] = ubx[:n, 0] = problem.q_start
        lbx[n : 2 * n, 0] = ubx[n : 2 * n, 0] = 0.0  # start at rest
        lbx[n:, -1] = ubx[n:, -1] = 0.0  # end at rest: v = a = 0
        if not self.scheme.dynamic[0]:
            lbx[2 * n :, 0] = ubx[2 * n :, 0] = 0.0  # no acceleration lives at t = 0 in this scheme
        self.lbx, self.ubx = lbx, ubx

    def knot_times(self, duration: float) -> np.ndarray:
        """Times of the mesh's knots for a given duration."""
        return np.concatenate([[0.0], np.cumsum(self.fractions)]) * duration

    def node_times(self, duration: float) -> np.ndarray:
        """Times of every node for a given duration."""
        knots = self.knot_times(duration)
        h = np.diff(knots)
        inner = (knots[:-1, None] + h[:, None] * self.scheme.points[None, :-1]).ravel()
        return np.concatenate([inner, knots[-1:]])

    def _warm_start(self, warm_start: Trajectory):
        guess = warm_start.sample(self.node_times(warm_start.duration))
        x0 = np.vstack([guess["q"].T, guess["v"].T, guess["a"].T])
        self.x0 = np.clip(x0, self.lbx, self.ubx)
        self.T0 = warm_start.duration

    def variables(self):
        x = ca.vec(self.w)
        return ca.vertcat(x, self.T) if self.free_time else x

    def _objective(self, scales: dict | None):
        # each cost term is divided by its value on the baseline (the first warm start), so the
        # weights compare terms in proportion to the textbook motion whatever the units and
        # limits; later solves of the same problem (mesh refinement) reuse those scales
        terms = self.cost_terms()
        weights = self.problem.objective.model_dump()
        if self.free_time:  # minimum time: T, plus the other terms scaled down as a regulariser
            weights = {name: value * weights["free_time_regulariser"] for name, value in weights.items()}
            weights["time"] = 1.0
        if scales is None:
            at_guess = ca.Function("terms", [self.variables()], list(terms.values()))(self.initial_guess())
            scales = {name: max(float(value), 1e-12) for name, value in zip(terms, at_guess)}
        self.scales = scales
        self.objective = sum(weights[name] * term / scales[name] for name, term in terms.items()
                             if weights.get(name))

    def initial_guess(self):
        x0 = ca.vec(self.x0)
        return ca.vertcat(x0, self.T0) if self.free_time else x0

    def cost_terms(self) -> dict:
        """The named integrals by the scheme's quadrature: effort ∫Στ², power ∫Σ(τv)², jerk ∫Σ(da/dt)², time T."""
        weights = self.scheme.weights
        h_row = self.H[0, :]

        def quadrature(values):
            squares = ca.sum1(values**2)
            return sum(weights[i] * ca.sum2(h_row * squares[:, sl]) for i, sl in enumerate(self.local) if weights[i])

        a_coefs = self.polys["a"]
        # jerk = (da/ds) / h; ∫ jerk² dt = Σ_k ∫_0^1 (da/ds)² ds / h_k, exact by Gauss–Legendre
        degree = len(a_coefs) - 1
        jerk = 0
        if degree >= 1:
            nodes, gauss_w = np.polynomial.legendre.leggauss(degree)
            for s, wg in zip((nodes + 1) / 2, gauss_w / 2):
                slope = sum(p * a_coefs[p] * s ** (p - 1) for p in range(1, degree + 1))
                jerk += wg * ca.sum2(ca.sum1(slope**2) / h_row)
        return {"effort": quadrature(self.tau), "power": quadrature(self.tau * self.V), "jerk": jerk,
                "time": self.T if self.free_time else ca.DM(0)}

    def constraints(self):
        g = ca.vertcat(*[ca.vec(b.expr) for b in self.blocks])
        lbg = np.concatenate([np.repeat(b.lower[:, None], b.expr.shape[1], 1).ravel("F") for b in self.blocks])
        ubg = np.concatenate([np.repeat(b.upper[:, None], b.expr.shape[1], 1).ravel("F") for b in self.blocks])
        return g, lbg, ubg

    def violations(self, g_value: np.ndarray, tol: float) -> list[str]:
        """Constraints violated at a point, grouped by name, row and node/interval span."""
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
                    label = self._component_name(block, r) if block.name in ("final pose", "clearance") \
                        else f"joint {r + 1}"
                    span = f"{bad[0] + 1}" if bad.size == 1 else f"{bad[0] + 1}–{bad[-1] + 1}"
                    where = f", {block.columns}s {span}," if cols > 1 else ""
                    worst = excess[r][excess[r] > tol].max()
                    messages.append(f"{block.name} {label}{where} by up to {worst:.3g} {block.unit}")
        return messages

    def _component_name(self, block, row):
        if block.name == "final pose":
            return ("x", "y", "orientation")[row]
        return self.path_constraint_names[row]

    def trajectory(self, x: np.ndarray) -> PolynomialTrajectory:
        """The plan at a point of the NLP, as the polynomials the scheme implies."""
        n = self.n
        duration = float(x[-1]) if self.free_time else float(self.problem.duration_s)
        w = np.asarray(x[: 3 * n * self.nodes]).reshape((3 * n, self.nodes), order="F")
        Q, V, A = w[:n], w[n : 2 * n], w[2 * n :]
        tau = np.array(self.sym.rnea().map(self.nodes)(Q, V, A))
        knots = self.knot_times(duration)
        return PolynomialTrajectory.from_nodes(self.scheme, knots, Q, V, A, tau)


def transcribe_and_solve(
    problem: Problem,
    model: pin.Model,
    warm_start: Trajectory,
    on_iteration=None,
    fractions: np.ndarray | None = None,
    path_constraints=None,
    scales: dict | None = None,
) -> CollocationResult:
    """Build the collocation NLP of ``problem`` (scheme and mesh from the file) and solve it with Ipopt."""
    t_build = time.perf_counter()
    settings = problem.transcription
    scheme = make_scheme(settings.method, settings.degree)
    if fractions is None:
        fractions = np.full(settings.intervals, 1.0 / settings.intervals)
    nlp = Transcription(problem, model, scheme, fractions, warm_start, path_constraints, scales)
    g, lbg, ubg = nlp.constraints()
    x = nlp.variables()
    lbx, ubx = ca.vec(nlp.lbx), ca.vec(nlp.ubx)
    if nlp.free_time:
        low, high = problem.duration_bounds_s
        lbx, ubx = ca.vertcat(lbx, low), ca.vertcat(ubx, high)
    options = {**DEFAULT_IPOPT_OPTIONS, "max_iter": problem.solver.max_iter, **problem.solver.ipopt}
    nlp_options = {"ipopt": options, "print_time": False, "record_time": True}
    if on_iteration is not None:
        nlp_options["iteration_callback"] = _IterationCounter(x.numel(), g.shape[0], on_iteration)
    solver = ca.nlpsol("hat_placement", "ipopt", {"x": x, "f": nlp.objective, "g": g}, nlp_options)
    build_time = time.perf_counter() - t_build

    t_solve = time.perf_counter()
    sol = solver(x0=nlp.initial_guess(), lbx=lbx, ubx=ubx, lbg=lbg, ubg=ubg)
    solve_time = time.perf_counter() - t_solve
    stats = solver.stats()
    x_value = np.array(sol["x"]).ravel()
    success = bool(stats.get("success", False))
    violations = [] if success else nlp.violations(np.array(sol["g"]).ravel(), 1e-6)
    trajectory = nlp.trajectory(x_value)
    return CollocationResult(
        trajectory=trajectory,
        success=success,
        status=str(stats.get("return_status", "unknown")),
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=solve_time,
        build_time_s=build_time,
        objective=float(sol["f"]),
        duration_s=trajectory.duration,
        constraint_violations=violations,
        scales=nlp.scales,
        stats=stats,
    )
