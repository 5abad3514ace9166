"""Reference transcription: the plainest correct direct collocation of hatopt's problem.

Written independently of hatopt's collocation, schemes and symbolic modules, as the yardstick
that hatopt's main solver path must match (same optimum) and is timed against.

Problem: a fixed-base arm of revolute joints (a ``pinocchio.Model`` carrying its limits and
gravity) starts at rest at q0 and ends at rest (v = a = 0) with a frame at a goal pose, in a
fixed duration T or a free one within bounds. Minimise w_effort ∫ Σ τ² dt + w_time T.

Transcription, textbook separated Hermite–Simpson on N uniform intervals of length h:
q, v, a are variables at the knots and the midpoints ("nodes", 2N + 1 of them, node 2k is knot
k), tau = RNEA(q, v, a) is an expression at every node, and each interval imposes

    q_m = (q_k + q_k+1) / 2 + h/8 (v_k - v_k+1)       v_m = (v_k + v_k+1) / 2 + h/8 (a_k - a_k+1)
    q_k+1 - q_k = h/6 (v_k + 4 v_m + v_k+1)           v_k+1 - v_k = h/6 (a_k + 4 a_m + a_k+1)

Limits only at the nodes: q and v as variable bounds, |tau| <= effortLimit as constraints.
Effort is Simpson's rule, h/6 (f_k + 4 f_m + f_k+1) with f = Σ τ². The goal-pose residual is
the position error and, when the orientation is imposed, the vee of the skew part of
R_goal^T R (3-D) or its z component, the sine of the angle error (planar, 2-D positions).
Obstacles: clearance rows g(q) >= lower at every node (or at the nodes a row's time window
allows), where g is the caller's CasADi function (the benchmark passes hatopt's clearance
function, and for a hat put on the head hatopt's rows with their windows: the same physics).
Ipopt with its defaults except tol = 1e-8, print_level = 0 and sb = yes (no banner).
The dynamics (RNEA) and kinematics are written here from the model's joint placements,
axes and inertias, and tested against pin.rnea and pin.framesForwardKinematics.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np
import pinocchio as pin

AXES = {"JointModelRX": [1.0, 0, 0], "JointModelRY": [0, 1.0, 0], "JointModelRZ": [0, 0, 1.0]}
TIMING_KEYS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l", "total")
IPOPT_OPTIONS = {"tol": 1e-8, "print_level": 0, "sb": "yes"}


def joint_axes(model: pin.Model) -> list[np.ndarray]:
    """The axis of every joint (all must be revolute about x, y or z)."""
    kinds = [model.joints[j].shortname() for j in range(1, model.njoints)]
    unknown = sorted(set(kinds) - set(AXES))
    if unknown or model.nq != model.nv:
        raise ValueError(f"the reference handles revolute joints about x, y or z only, not {unknown}")
    return [np.array(AXES[kind]) for kind in kinds]


def rotation(axis: np.ndarray, angle) -> ca.SX:
    """Rodrigues: exp(angle [axis]x)."""
    K = ca.DM([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def joint_transforms(model: pin.Model, q) -> list[tuple]:
    """(R, p): joint j's frame in its parent's frame, j = 1..n (index 0: the universe)."""
    out = [(ca.DM.eye(3), ca.DM.zeros(3))]
    for j, axis in enumerate(joint_axes(model), start=1):
        placement = model.jointPlacements[j]
        out.append((ca.DM(placement.rotation) @ rotation(axis, q[j - 1]), ca.DM(placement.translation)))
    return out


def rnea(model: pin.Model, q, v, a):
    """Inverse dynamics tau(q, v, a) with gravity, as CasADi expressions (= pin.rnea).

    Spatial vectors in each joint's own frame, (linear, angular) at the frame's origin; the
    base accelerates at -g; model.armature * a is added as pin.rnea does."""
    axes, X, parents = joint_axes(model), joint_transforms(model, q), model.parents
    zero = ca.DM.zeros(3)
    w, vl, dw, al = [zero], [zero], [zero], [-ca.DM(model.gravity.linear)]
    f_lin, f_ang = [zero], [zero]
    for j in range(1, model.njoints):  # forward: velocities, accelerations, body forces
        R, p, u, i = *X[j], ca.DM(axes[j - 1]), parents[j]
        s = u * v[j - 1]
        w.append(R.T @ w[i] + s)
        vl.append(R.T @ (vl[i] + ca.cross(w[i], p)))
        dw.append(R.T @ dw[i] + u * a[j - 1] + ca.cross(w[j], s))
        al.append(R.T @ (al[i] + ca.cross(dw[i], p)) + ca.cross(vl[j], s))
        body = model.inertias[j]
        m, c, Ic = body.mass, ca.DM(body.lever), ca.DM(body.inertia)
        hl = m * (vl[j] - ca.cross(c, w[j]))  # momentum I v
        ha = Ic @ w[j] + ca.cross(c, hl)
        lin = m * (al[j] - ca.cross(c, dw[j]))  # I a
        f_lin.append(lin + ca.cross(w[j], hl))
        f_ang.append(Ic @ dw[j] + ca.cross(c, lin) + ca.cross(w[j], ha) + ca.cross(vl[j], hl))
    tau = [None] * model.nv
    for j in range(model.njoints - 1, 0, -1):  # backward: project, pass the force to the parent
        R, p, i = *X[j], parents[j]
        tau[j - 1] = ca.dot(ca.DM(axes[j - 1]), f_ang[j]) + model.armature[j - 1] * a[j - 1]
        f_lin[i] = f_lin[i] + R @ f_lin[j]
        f_ang[i] = f_ang[i] + R @ f_ang[j] + ca.cross(p, R @ f_lin[j])
    return ca.vertcat(*tau)


def frame_pose(model: pin.Model, frame: str, q):
    """(R, p) of a frame in the world (= pin.framesForwardKinematics)."""
    X = joint_transforms(model, q)
    world = [X[0]]
    for j in range(1, model.njoints):
        (Rp, pp), (R, p) = world[model.parents[j]], X[j]
        world.append((Rp @ R, pp + Rp @ p))
    f = model.frames[model.getFrameId(frame)]
    Rj, pj = world[f.parentJoint]
    return Rj @ ca.DM(f.placement.rotation), pj + Rj @ ca.DM(f.placement.translation)


def pose_residual(model, frame, q, position, rotation_goal, oriented):
    R, p = frame_pose(model, frame, q)
    d = len(position)  # 2: planar arm (x, y and the angle about z), 3: in space
    rows = [p[i] - position[i] for i in range(d)]
    if oriented:
        E = ca.DM(rotation_goal).T @ R
        vee = [(E[2, 1] - E[1, 2]) / 2, (E[0, 2] - E[2, 0]) / 2, (E[1, 0] - E[0, 1]) / 2]
        rows += vee[2:] if d == 2 else vee
    return ca.vertcat(*rows)


@dataclass
class ReferenceResult:
    success: bool
    status: str
    objective: float  # the optimum: w_effort effort + w_time T
    effort: float  # Simpson's ∫ Σ τ² dt, N²m²s
    duration: float
    times: np.ndarray  # of the 2N + 1 nodes
    q: np.ndarray  # (n, 2N + 1), likewise v, a, tau
    v: np.ndarray
    a: np.ndarray
    tau: np.ndarray
    iterations: int
    build_time_s: float
    solve_time_s: float
    timing: dict  # Ipopt's t_wall_* for TIMING_KEYS, seconds
    sizes: dict  # variables, constraints, nonzeros of the constraint Jacobian and Lagrangian Hessian
    stats: dict = field(repr=False, default_factory=dict)

    def trajectory(self):
        """The plan as hatopt's PolynomialTrajectory (for hatopt.verify)."""
        from hatopt.planners.schemes import HermiteSimpson
        from hatopt.trajectory import PolynomialTrajectory

        return PolynomialTrajectory.from_nodes(HermiteSimpson(), self.times[::2], self.q, self.v, self.a,
                                               self.tau, planner="reference")


def solve_reference(model, q0, goal: dict, intervals: int, warm_start, duration: float | None = None,
                    duration_bounds=None, weights=None, clearance=None, ipopt_options=None,
                    objective_scale: float | None = None) -> ReferenceResult:
    """Solve the problem. goal: {frame, position (2 or 3), rotation (3x3), oriented}; duration
    fixed, or None for a free one within duration_bounds; weights: {effort, time}, by default
    effort only (fixed T) or time only (free T); warm_start: anything with .duration and
    .sample(times) -> {q, v, a} (hatopt's baseline); clearance: (CasADi g(q), lower) or None, or
    (g, lower per row, allowed) with allowed (rows x nodes, bool) the rows imposed at each node.
    The objective is divided by objective_scale, by default its value at the warm start (a
    constant, so the optimum is the same; on the Talos arm, unscaled, Ipopt takes 862
    iterations instead of 71)."""
    t0 = time.perf_counter()
    n, N, nodes = model.nv, intervals, 2 * intervals + 1
    free = duration is None
    weights = weights or ({"time": 1.0} if free else {"effort": 1.0})
    qs, vs, as_ = ca.SX.sym("q", n), ca.SX.sym("v", n), ca.SX.sym("a", n)
    rnea_f = ca.Function("rnea", [qs, vs, as_], [rnea(model, qs, vs, as_)])
    W = ca.SX.sym("w", 3 * n, nodes)  # column j: (q, v, a) at node j
    T = ca.SX.sym("T") if free else duration
    h = T / N
    q, v, a = W[:n, :], W[n:2 * n, :], W[2 * n:, :]
    tau = [rnea_f(q[:, j], v[:, j], a[:, j]) for j in range(nodes)]
    g, lbg, ubg = [], [], []

    def rows(expr, low, high):
        g.append(expr), lbg.append(np.broadcast_to(low, expr.shape[0])), ubg.append(np.broadcast_to(high, expr.shape[0]))

    effort = 0
    for k in range(N):
        i, m, e = 2 * k, 2 * k + 1, 2 * k + 2
        rows(q[:, m] - (q[:, i] + q[:, e]) / 2 - h / 8 * (v[:, i] - v[:, e]), 0, 0)
        rows(v[:, m] - (v[:, i] + v[:, e]) / 2 - h / 8 * (a[:, i] - a[:, e]), 0, 0)
        rows(q[:, e] - q[:, i] - h / 6 * (v[:, i] + 4 * v[:, m] + v[:, e]), 0, 0)
        rows(v[:, e] - v[:, i] - h / 6 * (a[:, i] + 4 * a[:, m] + a[:, e]), 0, 0)
        effort += h / 6 * (ca.sumsqr(tau[i]) + 4 * ca.sumsqr(tau[m]) + ca.sumsqr(tau[e]))
    tau_max = np.asarray(model.effortLimit, float)
    for j in range(nodes):
        rows(tau[j], -tau_max, tau_max)
    rows(pose_residual(model, goal["frame"], q[:, -1], goal["position"], goal["rotation"], goal["oriented"]), 0, 0)
    if clearance is not None:  # (g, lower) or (g, lower per row, allowed: rows x nodes, which rows at which node)
        function, lower, allowed = (*clearance, None)[:3]
        lower = np.broadcast_to(np.asarray(lower, float), (function.size1_out(0),))
        for j in range(nodes):
            at = slice(None) if allowed is None else np.flatnonzero(allowed[:, j])
            rows(function(q[:, j])[at], lower[at], np.inf)

    v_max = np.asarray(model.velocityLimit, float)
    lbx = np.tile(np.concatenate([model.lowerPositionLimit, -v_max, np.full(n, -np.inf)])[:, None], nodes)
    ubx = np.tile(np.concatenate([model.upperPositionLimit, v_max, np.full(n, np.inf)])[:, None], nodes)
    lbx[:2 * n, 0] = ubx[:2 * n, 0] = np.concatenate([q0, np.zeros(n)])  # start at rest at q0
    lbx[n:, -1] = ubx[n:, -1] = 0.0  # end at rest: v = a = 0
    guess = warm_start.sample(np.linspace(0.0, warm_start.duration, nodes))
    x0 = np.vstack([guess["q"].T, guess["v"].T, guess["a"].T]).ravel("F")
    x, lbx, ubx = ca.vec(W), lbx.ravel("F"), ubx.ravel("F")
    if free:
        x, x0 = ca.vertcat(x, T), np.append(x0, warm_start.duration)
        lbx, ubx = np.append(lbx, duration_bounds[0]), np.append(ubx, duration_bounds[1])
    f = weights.get("effort", 0.0) * effort + weights.get("time", 0.0) * T
    if objective_scale is None:
        objective_scale = max(float(ca.Function("f", [x], [f])(x0)), 1e-12)
    solver = ca.nlpsol("reference", "ipopt", {"x": x, "f": f / objective_scale, "g": ca.vertcat(*g)},
                       {"print_time": False, "record_time": True, "ipopt": {**IPOPT_OPTIONS, **(ipopt_options or {})}})
    build = time.perf_counter() - t0

    t1 = time.perf_counter()
    sol = solver(x0=x0, lbx=lbx, ubx=ubx, lbg=np.concatenate(lbg), ubg=np.concatenate(ubg))
    solve = time.perf_counter() - t1
    stats = solver.stats()
    xs = np.array(sol["x"]).ravel()
    Tv = float(xs[-1]) if free else float(duration)
    Wv = xs[:3 * n * nodes].reshape((3 * n, nodes), order="F")
    tau_v = np.array(rnea_f.map(nodes)(Wv[:n], Wv[n:2 * n], Wv[2 * n:]))
    f_tau = np.sum(tau_v**2, axis=0)
    effort_v = Tv / N / 6 * float(np.sum(f_tau[0:-1:2] + 4 * f_tau[1::2] + f_tau[2::2]))
    sizes = {"variables": int(x.numel()), "constraints": int(sum(e.shape[0] for e in g)),
             "jac_g_nnz": solver.get_function("nlp_jac_g").sparsity_out(1).nnz(),
             "hess_l_nnz_triangle": ca.triu(solver.get_function("nlp_hess_l").sparsity_out(0)).nnz()}
    return ReferenceResult(
        success=bool(stats["success"]), status=str(stats["return_status"]), objective=float(sol["f"]) * objective_scale,
        effort=effort_v, duration=Tv, times=np.linspace(0.0, Tv, nodes), q=Wv[:n], v=Wv[n:2 * n], a=Wv[2 * n:],
        tau=tau_v, iterations=int(stats["iter_count"]), build_time_s=build, solve_time_s=solve,
        timing={k: float(stats.get(f"t_wall_{k}", np.nan)) for k in TIMING_KEYS}, sizes=sizes, stats=stats)


def shortest_quintic(problem, model, goal, tol=1e-4) -> float:
    """Shortest duration at which hatopt's quintic baseline keeps the velocity and torque limits
    (bisection within duration_bounds_s): the warm start's duration for a free-time problem."""
    from hatopt.planners.baseline import plan_baseline
    from hatopt.task import resolve

    def ok(T):
        s = plan_baseline(resolve(problem, model), goal, T).trajectory.sample(np.linspace(0.0, T, 401))
        return np.all(np.abs(s["v"]) <= model.velocityLimit) and np.all(np.abs(s["tau"]) <= model.effortLimit)

    low, high = problem.duration_bounds_s
    while high - low > tol * high:
        low, high = (low, (low + high) / 2) if ok((low + high) / 2) else ((low + high) / 2, high)
    return high


def inputs_from_problem(problem, model=None, clearance_lower: float = 2e-3) -> dict:
    """solve_reference's arguments for a hatopt Problem: its goal pose, limits, mesh size, and
    hatopt's baseline (IK goal + quintic) as the warm start; clearance rows from
    hatopt.geometry.clearance_function with hatopt's 2 mm guard above the margin."""
    from hatopt.planners.baseline import plan_baseline
    from hatopt.checks.diagnose import precheck
    from hatopt.checks.geometry import clearance_function
    from hatopt.task import resolve

    model = problem.build_model() if model is None else model
    task = resolve(problem, model)
    ik = precheck(task)
    # the pose as hatopt resolves it: a place_on goal states no pose in the file (in 3-D, no rpy_deg)
    position, R, oriented = task.goal.position, task.goal.rotation, task.goal.oriented
    free = problem.duration_s == "free"
    warm = plan_baseline(task, ik, shortest_quintic(problem, model, ik) if free else problem.duration_s)
    clearance = None
    if problem.scene is not None and task.place_on is not None:
        # the hat put on the head: hatopt's rows (the hat against the head until the descent, then
        # each part's own contact bound, the descent along the crown's axis) at every node their
        # window allows, none lazily; the guard is hatopt's
        from hatopt.pipeline import path_constraint

        rows = path_constraint(task)
        nodes = np.linspace(0.0, 1.0, 2 * problem.transcription.intervals + 1)
        clearance = (rows.function, rows.lower_per_row, rows.allowed(nodes))
    elif problem.scene is not None:
        clearance = (clearance_function(model, problem.scene, problem.hat)[0], clearance_lower)
    return {"model": model, "q0": problem.q_start, "intervals": problem.transcription.intervals,
            "goal": {"frame": task.goal.frame, "position": np.asarray(position, float), "rotation": R,
                     "oriented": oriented},
            "warm_start": warm.trajectory, "duration": None if free else float(problem.duration_s),
            "duration_bounds": problem.duration_bounds_s, "clearance": clearance}
