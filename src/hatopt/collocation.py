"""Hat placement as a direct-collocation optimal control problem, solved by Ipopt.

Transcription: separated Hermite–Simpson on N intervals of equal length h = T / N. The
decision variables are q, v and a at the 2N + 1 nodes (knots and interval midpoints),
stored node by node (stage order). The torques are *expressions*, tau = RNEA(q, v, a),
evaluated by the CasADi model of ``symbolic`` mapped over all nodes: inverse dynamics is
O(n) and needs no mass-matrix inverse, so the dynamics never appear as an ODE right-hand
side. The collocation conditions per interval are

    q_m = (q_k + q_k+1) / 2 + h/8 (v_k - v_k+1)       v_m = (v_k + v_k+1) / 2 + h/8 (a_k - a_k+1)
    q_k+1 - q_k = h/6 (v_k + 4 v_m + v_k+1)           v_k+1 - v_k = h/6 (a_k + 4 a_m + a_k+1)

Limits are hard: joint positions and velocities as variable bounds, torques as
constraints on the RNEA expressions, at every node. The start state is fixed; at the end
the arm is at rest (v = a = 0) with the gripper at the goal position and orientation.

Torques as expressions or as variables, measured on hat_3r (median of 3 solves, this
machine): with tau = RNEA(q, v, a) as expressions, 29 iterations / 116 ms at N = 50 and
26 / 495 ms at N = 200; with tau as extra variables and RNEA(q, v, a) = tau as equality
constraints, 32 / 122 ms and 28 / 511 ms, to the same optimum (effort equal to 1e-5).
Solve times tie; the expression form has a third fewer variables, so it is the one kept.

The objective is a weighted sum of named terms integrated by Simpson's rule (effort
∫Στ², power ∫Σ(τv)², jerk ∫Σ(da/dt)²), each divided by its value on the baseline so that
weights are dimensionless. Ipopt is warm-started from the baseline.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

from .problem import Problem
from .robots import is_planar_z
from .symbolic import SymbolicModel
from .trajectory import HermiteSimpsonTrajectory, Trajectory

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

    trajectory: HermiteSimpsonTrajectory
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    objective: float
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
    return ca.vertcat(p[0] - position[0], p[1] - position[1], sin_error)


def transcribe_and_solve(
    problem: Problem,
    model: pin.Model,
    q_goal_guess: np.ndarray,
    warm_start: Trajectory,
    on_iteration=None,
) -> CollocationResult:
    """Build the Hermite–Simpson NLP of ``problem`` and solve it with Ipopt."""
    t_build = time.perf_counter()
    n = model.nv
    N = problem.transcription.intervals
    T = problem.duration_s
    h = T / N
    nodes = 2 * N + 1
    sym = SymbolicModel(model)

    w = ca.SX.sym("w", 3 * n, nodes)
    Q, V, A = w[:n, :], w[n : 2 * n, :], w[2 * n :, :]
    tau = sym.rnea().map(nodes)(Q, V, A)

    lo, mid, hi = slice(0, nodes - 1, 2), slice(1, nodes, 2), slice(2, nodes, 2)
    defects = [
        Q[:, mid] - (Q[:, lo] + Q[:, hi]) / 2 - h / 8 * (V[:, lo] - V[:, hi]),
        V[:, mid] - (V[:, lo] + V[:, hi]) / 2 - h / 8 * (A[:, lo] - A[:, hi]),
        Q[:, hi] - Q[:, lo] - h / 6 * (V[:, lo] + 4 * V[:, mid] + V[:, hi]),
        V[:, hi] - V[:, lo] - h / 6 * (A[:, lo] + 4 * A[:, mid] + A[:, hi]),
    ]
    tau_max = np.asarray(model.effortLimit, float)
    v_max = np.asarray(model.velocityLimit, float)
    g_parts = [ca.vec(d) for d in defects] + [ca.vec(tau)]
    g_lb = [np.zeros(4 * n * N), -np.tile(tau_max, nodes)]
    g_ub = [np.zeros(4 * n * N), np.tile(tau_max, nodes)]
    # Limits hold between the nodes too: the interpolants the plan implies (trajectory.py) are
    # polynomials, and a polynomial stays within the convex hull of its Bezier control points,
    # so bounding those (linear in q, v, a and tau) bounds the whole curve. This also removes
    # Hermite–Simpson's ringing (a_k = c, a_m = -c/2) along arcs where a velocity bound is active.
    bezier = {
        "position": (Q[:, lo] + h / 3 * V[:, lo], Q[:, hi] - h / 3 * V[:, hi]),
        "velocity": (V[:, lo] + h / 3 * A[:, lo], V[:, hi] - h / 3 * A[:, hi]),
        "torque": (2 * tau[:, mid] - (tau[:, lo] + tau[:, hi]) / 2,),
    }
    bounds = {
        "position": (model.lowerPositionLimit, model.upperPositionLimit),
        "velocity": (-v_max, v_max),
        "torque": (-tau_max, tau_max),
    }
    for kind, points in bezier.items():
        for point in points:
            g_parts.append(ca.vec(point))
            g_lb.append(np.tile(bounds[kind][0], N))
            g_ub.append(np.tile(bounds[kind][1], N))
    pose = pose_error(model, sym, problem.goal.frame, Q[:, -1], problem.goal.position_m, problem.goal_angle_rad)
    g_parts.append(pose)
    g_lb.append(np.zeros(pose.shape[0]))
    g_ub.append(np.zeros(pose.shape[0]))


    lbx = np.empty((3 * n, nodes))
    ubx = np.empty((3 * n, nodes))
    lbx[:n], ubx[:n] = model.lowerPositionLimit[:, None], model.upperPositionLimit[:, None]
    lbx[n : 2 * n], ubx[n : 2 * n] = -v_max[:, None], v_max[:, None]
    lbx[2 * n :], ubx[2 * n :] = -np.inf, np.inf
    lbx[:n, 0] = ubx[:n, 0] = problem.q_start
    lbx[n:, 0] = -np.inf
    ubx[n:, 0] = np.inf
    lbx[n : 2 * n, 0] = ubx[n : 2 * n, 0] = 0.0  # start at rest
    lbx[n:, -1] = ubx[n:, -1] = 0.0  # end at rest: v = a = 0

    node_times = np.linspace(0.0, T, nodes)
    guess = warm_start.sample(node_times)
    x0 = np.vstack([guess["q"].T, guess["v"].T, guess["a"].T])
    x0 = np.clip(x0, lbx, ubx)

    # each cost term is divided by its value on the warm start (the baseline), so the weights
    # compare terms in proportion to the textbook motion whatever the units and limits
    terms = cost_terms(tau, V, A, h)
    weights = problem.objective.model_dump()
    at_guess = ca.Function("terms", [w], list(terms.values()))(x0)
    objective = 0
    for (name, term), value in zip(terms.items(), at_guess):
        if weights[name]:
            objective += weights[name] * term / max(float(value), 1e-12)

    g = ca.vertcat(*g_parts)
    options = {**DEFAULT_IPOPT_OPTIONS, "max_iter": problem.solver.max_iter, **problem.solver.ipopt}
    nlp_options = {"ipopt": options, "print_time": False, "record_time": True}
    if on_iteration is not None:
        counter = _IterationCounter(w.numel(), g.shape[0], on_iteration)
        nlp_options["iteration_callback"] = counter
    solver = ca.nlpsol("hat_placement", "ipopt", {"x": ca.vec(w), "f": objective, "g": g}, nlp_options)
    build_time = time.perf_counter() - t_build

    t_solve = time.perf_counter()
    sol = solver(x0=ca.vec(x0), lbx=ca.vec(lbx), ubx=ca.vec(ubx),
                 lbg=np.concatenate(g_lb), ubg=np.concatenate(g_ub))
    solve_time = time.perf_counter() - t_solve
    stats = solver.stats()

    x = np.array(sol["x"]).reshape((3 * n, nodes), order="F")
    tau_value = np.array(sym.rnea().map(nodes)(x[:n], x[n : 2 * n], x[2 * n :]))
    trajectory = HermiteSimpsonTrajectory(
        knots=np.linspace(0.0, T, N + 1), q=x[:n].T, v=x[n : 2 * n].T, a=x[2 * n :].T, tau=tau_value.T
    )
    return CollocationResult(
        trajectory=trajectory,
        success=bool(stats.get("success", False)),
        status=str(stats.get("return_status", "unknown")),
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=solve_time,
        build_time_s=build_time,
        objective=float(sol["f"]),
        stats=stats,
    )


def _simpson(values, h):
    """Simpson's rule of a (rows x 2N+1) node sequence over all intervals, summed over rows."""
    squares = ca.sum1(values**2)
    return h / 6 * (ca.sum2(squares[:, 0:-1:2]) + 4 * ca.sum2(squares[:, 1::2]) + ca.sum2(squares[:, 2::2]))


def cost_terms(tau, V, A, h) -> dict:
    """The named cost integrals: effort ∫Στ², power ∫Σ(τv)², jerk ∫Σ(da/dt)²."""
    a_lo, a_mid, a_hi = A[:, 0:-1:2], A[:, 1::2], A[:, 2::2]
    # a(t) is quadratic per interval, so the jerk is linear: Simpson on its end and mid values is exact
    jerk_lo, jerk_mid, jerk_hi = (-3 * a_lo + 4 * a_mid - a_hi) / h, (a_hi - a_lo) / h, (a_lo - 4 * a_mid + 3 * a_hi) / h
    jerk = h / 6 * (ca.sum2(ca.sum1(jerk_lo**2)) + 4 * ca.sum2(ca.sum1(jerk_mid**2)) + ca.sum2(ca.sum1(jerk_hi**2)))
    return {"effort": _simpson(tau, h), "power": _simpson(tau * V, h), "jerk": jerk}
