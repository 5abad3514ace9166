"""Independent feasibility checks of any plan, with Pinocchio only.

Nothing here uses the CasADi expressions that produced a plan: the forward dynamics are
``pin.aba``, the kinematics ``pin.framesForwardKinematics``. Every planner's
:class:`~hatopt.trajectory.Trajectory` goes through the same checks:

* **per-interval re-integration** — the feasibility gate for the dynamics: from the plan's
  state at each knot, integrate the interval with ``pin.aba`` and a fine RK4 step under the
  plan's own torque interpolation, and compare with the plan's next knot;
* **open-loop drift** — the same from the start over the whole motion; reported, not gated,
  since an open-loop arm ending near upright diverges for any plan, exact ones included;
* **limits** sampled densely (``samples_per_interval`` per interval, at least 10) — joint
  positions, velocities and torques, within a relative tolerance;
* **boundary conditions** — start state, rest at the end, final gripper pose;
* **clearance** — with a scene, coal on the extruded shapes; for an arm cut out of a humanoid,
  coal on the robot's own collision meshes (every pair that matters, ``body``); both at
  :data:`CLEARANCE_RATE_HZ`;
* **the solver's outcome** (for an optimiser's plan) — a failed solve is never feasible.

The verdict, built once and frozen, is ``feasible`` plus a list of named violations, e.g.
"torque joint 1 exceeds its limit 6.0 N·m by 3.3 N·m over 0.62–1.28 s".
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field

import numpy as np
import pinocchio as pin

from hatopt.problem.budget import replay_step  # the step rule, shared with the budget's estimate
from hatopt.checks.geometry import min_clearance_along, required_clearance
from hatopt.task import Task
from hatopt.trajectory import Trajectory

CLEARANCE_RATE_HZ = 1000.0  # coal checks the clearance at this rate over the whole motion
CLEARANCE_TOL_M = 1e-6


@dataclass(frozen=True)
class SolverOutcome:
    """How the solve that produced a plan ended, in words (the baseline has none)."""

    success: bool
    summary: str  # e.g. "Ipopt stopped with Maximum_Iterations_Exceeded (stopped at the iteration cap ...)"
    last_iterate: list[str] = field(default_factory=list)  # the last iterate's violated constraints


@dataclass(frozen=True)
class Verdict:
    """Result of :func:`verify`: the verdict, the named violations and the measured figures."""

    feasible: bool
    violations: list[str]
    duration_s: float
    effort: float
    peak_torque: list[float]
    torque_limit: list[float]
    peak_velocity: list[float]
    velocity_limit: list[float]
    final_position_error_m: float
    final_orientation_error_rad: float
    resim_final_position_error_m: float
    max_interval_defect_q_rad: float
    max_interval_defect_v_rad_s: float
    interval_defects: list[float] = field(repr=False)
    max_dynamics_residual_Nm: float = 0.0
    dynamics_residuals_Nm: list[float] = field(default_factory=list, repr=False)
    min_clearance_m: float | None = None
    # an arm in 3-D: the closest pairs of the robot's own bodies (coal on the meshes), closest first
    body_clearance: list[dict] = field(default_factory=list)
    body_pairs_checked: int = 0
    # goal.place_on: the resting condition and the final descent, measured (checks.resting)
    placement: dict | None = None
    rk4_step_s: float = 0.0  # the re-integration step used (verify.rk4_step_s unless replay_step raised it)

    def to_dict(self) -> dict:
        return asdict(self)


def _rk4(model: pin.Model, data, q, v, taus: np.ndarray, dt: float):
    """Integrate q' = v, v' = aba(q, v, tau) with classical RK4.

    ``taus`` holds the torque at every half step (2·steps + 1 rows): the plan's own torque
    interpolation sampled at each RK4 stage time.
    """
    for i in range((len(taus) - 1) // 2):
        tau0, tau_half, tau1 = taus[2 * i], taus[2 * i + 1], taus[2 * i + 2]
        k1v = pin.aba(model, data, q, v, tau0)
        k1q = v
        k2q = v + dt / 2 * k1v
        k2v = pin.aba(model, data, q + dt / 2 * k1q, k2q, tau_half)
        k3q = v + dt / 2 * k2v
        k3v = pin.aba(model, data, q + dt / 2 * k2q, k3q, tau_half)
        k4q = v + dt * k3v
        k4v = pin.aba(model, data, q + dt * k3q, k4q, tau1)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        v = v + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    return q, v


def _integrate_interval(model, data, trajectory: Trajectory, k: int, q, v, rk4_step: float, min_steps: int):
    """Integrate interval ``k`` from (q, v) under the plan's own torque on that interval."""
    t0, t1 = trajectory.knots[k], trajectory.knots[k + 1]
    steps = max(min_steps, math.ceil((t1 - t0) / rk4_step))
    dt = (t1 - t0) / steps
    taus = trajectory.sample_interval(k, t0 + dt / 2 * np.arange(2 * steps + 1))["tau"]
    return _rk4(model, data, q, v, taus, dt)


def interval_defects(model: pin.Model, trajectory: Trajectory, rk4_step: float, min_steps: int = 32):
    """Per-interval re-integration gaps (max |Δq|, max |Δv|) between integrated and planned knots."""
    data = model.createData()
    knots = trajectory.knots
    at_knots = trajectory.sample(knots)
    gaps_q, gaps_v = [], []
    for k in range(len(knots) - 1):
        q, v = _integrate_interval(model, data, trajectory, k, at_knots["q"][k], at_knots["v"][k], rk4_step,
                                   min_steps)
        gaps_q.append(np.max(np.abs(q - at_knots["q"][k + 1])))
        gaps_v.append(np.max(np.abs(v - at_knots["v"][k + 1])))
    return np.array(gaps_q), np.array(gaps_v)


def worst_interval_gaps(model: pin.Model, trajectory: Trajectory, rk4_step: float) -> np.ndarray:
    """Per interval, the larger of the position and velocity re-integration gaps."""
    return np.maximum(*interval_defects(model, trajectory, rk4_step))


def open_loop(model: pin.Model, trajectory: Trajectory, rk4_step: float):
    """Final state of the whole motion simulated open loop from the plan's start state."""
    data = model.createData()
    start = trajectory.sample([0.0])
    q, v = start["q"][0], start["v"][0]
    for k in range(len(trajectory.knots) - 1):
        q, v = _integrate_interval(model, data, trajectory, k, q, v, rk4_step, 1)
    return q, v


PROBE_POINTS = (0.125, 0.375, 0.625, 0.875)  # fractions of an interval, between the nodes of every scheme


def residual_estimate(model: pin.Model, trajectory: Trajectory) -> np.ndarray:
    """Per-interval error estimate: the largest |rnea(q, v, a) - tau| (N·m) inside each interval.

    At points between the nodes, where the collocation conditions say nothing, the plan's own
    interpolants q(t), v(t), a(t) need the torque ``pin.rnea(q, v, a)``; the plan commands
    tau(t). Their difference is how wrong the plan's dynamics are there, whatever the scheme.
    """
    data = model.createData()
    knots = trajectory.knots
    estimate = np.empty(len(knots) - 1)
    for k in range(len(knots) - 1):
        t = knots[k] + np.asarray(PROBE_POINTS) * (knots[k + 1] - knots[k])
        s = trajectory.sample_interval(k, t)
        residual = [pin.rnea(model, data, q, v, a) - tau for q, v, a, tau in zip(s["q"], s["v"], s["a"], s["tau"])]
        estimate[k] = np.max(np.abs(residual))
    return estimate


def gripper_pose_error(model: pin.Model, frame: str, q, position, rotation) -> tuple[float, float]:
    """Position error (m; over the goal's 2 or 3 coordinates) and orientation error (rad) of ``frame`` at ``q``."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    placement = data.oMf[model.getFrameId(frame)]
    position = np.asarray(position, float)
    position_error = float(np.linalg.norm(placement.translation[: position.size] - position))
    orientation_error = float(np.linalg.norm(pin.log3(rotation.T @ placement.rotation)))
    return position_error, orientation_error


def _runs(mask: np.ndarray):
    """Start and end indices of the runs of True in a boolean array."""
    padded = np.concatenate([[False], mask, [False]]).astype(int)
    edges = np.flatnonzero(np.diff(padded))
    return list(zip(edges[::2], edges[1::2] - 1))


def limit_violations(kind: str, unit: str, times, values, lower, upper, rel_tol: float) -> list[str]:
    """Named violations of per-joint bounds on densely sampled values, grouped into time spans."""
    messages = []
    for j in range(values.shape[1]):
        for bound, sign, word in ((upper[j], 1, "exceeds its limit"), (lower[j], -1, "falls below its limit")):
            tolerance = rel_tol * max(abs(bound), 1.0)
            excess = sign * (values[:, j] - bound)
            for first, last in _runs(excess > tolerance):
                worst = float(np.max(excess[first : last + 1]))
                span = (f"at {times[first]:.3f} s" if first == last
                        else f"over {times[first]:.3f}–{times[last]:.3f} s")
                messages.append(f"{kind} joint {j + 1} {word} {bound:.4g} {unit} by {worst:.3g} {unit} {span}")
    return messages


def _effort(trajectory: Trajectory, times: np.ndarray) -> float:
    """∫ Σ τ² dt of the plan's own torque curve: 3-point Gauss–Legendre on every step of the
    dense grid: exact for torques polynomial of degree ≤ 2 on each step (Hermite–Simpson's),
    error O(step⁶) for smooth ones (the quintic's RNEA torque). The trapezoidal rule it
    replaces read the effort of a hard 3R plan 7e-5 high."""
    nodes, weights = np.polynomial.legendre.leggauss(3)
    steps = np.diff(times)
    keep = steps > 0
    left, steps = times[:-1][keep], steps[keep]
    points = (left[:, None] + steps[:, None] * (nodes + 1) / 2).ravel()
    tau = trajectory.sample(points)["tau"].reshape(len(steps), len(nodes), -1)
    return float(np.sum(steps[:, None] / 2 * weights * np.sum(tau**2, axis=2)))


def clearance_violations(task: Task, trajectory: Trajectory) -> tuple[float | None, list[str]]:
    """The smallest coal clearance along ``trajectory`` over the pairs that must clear (None without
    obstacles) and a violation for every pair below its required clearance: the scene's margin,
    or against the obstacle the hat is put on ``checks.geometry.required_clearance`` (the crown's
    inside may touch it, up to 1 mm deep; the hat's other parts must clear it)."""
    scene = task.scene
    if scene is None:
        return None, []
    found = min_clearance_along(task.model, scene, task.hat, trajectory, rate_hz=CLEARANCE_RATE_HZ)
    if not np.isfinite(found["min_clearance_m"]):  # a scene without obstacles: nothing to clear
        return None, []
    target = task.place_on
    clearing, messages = [], []
    for pair, distance in found["per_pair_m"].items():
        required = required_clearance(*pair.split("/"), scene, target)
        if required >= 0:
            clearing.append(distance)
        if distance < required - CLEARANCE_TOL_M:
            what = (f"below the {required * 1000:g} mm margin" if required > 0 else "overlapping" if required == 0
                    else f"deeper than the {-required * 1000:g} mm allowed")
            messages.append((distance - required, f"clearance: {pair} {distance * 1000:.1f} mm apart at "
                                                  f"{found['per_pair_time_s'][pair]:.3f} s, {what}"))
    clearance = min(clearing) if clearing else None
    return clearance, [m for _, m in sorted(messages, key=lambda item: item[0])]


BODY_PAIRS_REPORTED = 10  # the closest pairs of the robot's own bodies listed in a verdict


def body_clearance(task: Task, trajectory: Trajectory):
    """The robot's own bodies along ``trajectory`` (coal on the collision meshes at
    :data:`CLEARANCE_RATE_HZ`): (smallest clearance, the closest pairs, pairs checked, violations)."""
    from hatopt.body.mesh_clearance import clearance_verdicts

    found = task.body_gate.along(trajectory, rate_hz=CLEARANCE_RATE_HZ)
    clearing = [m for m in found.per_pair if m.pair.required_m >= 0]  # not the crown's inside on the head
    closest = sorted(clearing, key=lambda m: m.distance_m)[:BODY_PAIRS_REPORTED]
    pairs = [{"pair": m.label, "distance_m": m.distance_m, "time_s": m.time_s} for m in closest]
    minimum = min((m.distance_m for m in clearing), default=None)
    return minimum, pairs, len(found.per_pair), clearance_verdicts(found)


def verify(task: Task, trajectory: Trajectory, solver: SolverOutcome | None = None) -> Verdict:
    """Judge ``trajectory`` against ``task`` (see the module docstring); ``solver`` is how the solve
    that produced it ended, for an optimiser's plan."""
    problem, model = task.problem, task.model
    settings = problem.verify
    # one dense grid for the limits, the peaks and the effort, so a reported peak and the
    # violations never disagree
    times = trajectory.dense_times(settings.samples_per_interval)
    samples = trajectory.sample(times)
    tau_max = np.asarray(model.effortLimit, float)
    v_max = np.asarray(model.velocityLimit, float)
    tol = settings.limit_rel_tol
    violations = (
        limit_violations("position", "rad", times, samples["q"], model.lowerPositionLimit,
                         model.upperPositionLimit, tol)
        + limit_violations("velocity", "rad/s", times, samples["v"], -v_max, v_max, tol)
        + limit_violations("torque", "N·m", times, samples["tau"], -tau_max, tau_max, tol)
    )

    start = trajectory.sample([0.0])
    end = trajectory.sample([trajectory.duration])
    start_error = float(np.max(np.abs(start["q"][0] - task.q_start)))
    if start_error > settings.orientation_tol_rad:  # a joint angle: the angular tolerance
        violations.append(f"start: q(0) differs from start.q_deg by {start_error:.3g} rad")
    for name, value in (("start velocity", start["v"][0]), ("final velocity", end["v"][0])):
        worst = float(np.max(np.abs(value)))
        if worst > tol * max(float(np.max(v_max)), 1.0):
            violations.append(f"{name} is {worst:.3g} rad/s, not at rest")

    goal = task.goal
    position, rotation, oriented = goal.position, goal.rotation, goal.oriented
    position_error, orientation_error = gripper_pose_error(model, goal.frame, end["q"][0], position, rotation)
    if position_error > settings.position_tol_m:
        violations.append(f"final pose: gripper is {position_error:.3g} m from the goal position")
    if orientation_error > settings.orientation_tol_rad and oriented:
        violations.append(f"final pose: gripper orientation is off by {orientation_error:.3g} rad")

    step = replay_step(trajectory.duration, settings)
    gaps_q, gaps_v = interval_defects(model, trajectory, step)
    gaps = np.maximum(gaps_q, gaps_v)
    for first, last in _runs(~(gaps <= settings.defect_tol)):  # a diverged (NaN) gap fails too
        worst = float(np.max(gaps[first : last + 1]))
        gap = f"{worst:.3g}" if np.isfinite(worst) else "not finite (the re-integration diverged)"
        violations.append(
            f"dynamics: re-integration gap {gap} exceeds {settings.defect_tol:g} "
            f"on intervals {first + 1}–{last + 1}"
        )

    residuals = residual_estimate(model, trajectory)
    q_sim, _ = open_loop(model, trajectory, step)
    resim_error, _ = gripper_pose_error(model, goal.frame, q_sim, position, rotation)

    clearance, too_close = clearance_violations(task, trajectory)
    violations += too_close
    placement = None
    if task.placement is not None:
        from hatopt.checks.resting import check_placement

        placement, misplaced = check_placement(task, trajectory)
        violations += misplaced
    body_pairs, body_checked = [], 0
    if task.body_gate is not None:
        clearance, body_pairs, body_checked, inside = body_clearance(task, trajectory)
        violations += inside
    if solver is not None and not solver.success:
        violations[:0] = [f"solver: {solver.summary}"] + [f"last iterate: {v}" for v in solver.last_iterate]

    return Verdict(
        feasible=not violations,
        violations=violations,
        duration_s=trajectory.duration,
        effort=_effort(trajectory, times),
        peak_torque=np.max(np.abs(samples["tau"]), axis=0).tolist(),
        torque_limit=tau_max.tolist(),
        peak_velocity=np.max(np.abs(samples["v"]), axis=0).tolist(),
        velocity_limit=v_max.tolist(),
        final_position_error_m=position_error,
        final_orientation_error_rad=orientation_error,
        resim_final_position_error_m=resim_error,
        max_interval_defect_q_rad=float(np.max(gaps_q)),
        max_interval_defect_v_rad_s=float(np.max(gaps_v)),
        interval_defects=gaps.tolist(),
        max_dynamics_residual_Nm=float(np.max(residuals)),
        dynamics_residuals_Nm=residuals.tolist(),
        min_clearance_m=clearance,
        body_clearance=body_pairs,
        body_pairs_checked=body_checked,
        placement=placement,
        rk4_step_s=step,
    )
