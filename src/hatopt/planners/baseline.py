"""The tutorial's method: IK of the goal (closed form for planar arms), then a quintic rest-to-rest motion.

The quintic 10s^3 - 15s^4 + 6s^5 (s = t / T) starts and ends with zero velocity and
acceleration in every joint; torques follow by inverse dynamics. It ignores the torque
and velocity limits entirely, which is why the same checks as for the optimiser judge it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hatopt.planners.ik import IKSolution, planar_ik, select_branch
from hatopt.problem import Problem
from hatopt.model.robots import is_planar_z
from hatopt.planners.spatial_ik import spatial_ik
from hatopt.trajectory import QuinticTrajectory


@dataclass(frozen=True)
class BaselinePlan:
    trajectory: QuinticTrajectory
    goal_solution: IKSolution
    ik_solutions: list[IKSolution]


def controls_orientation(model: pin.Model) -> bool:
    """A planar arm sets the gripper's angle as well as its position only with three or more
    joints; an arm in 3-D needs six or more to set a full orientation."""
    return model.nv >= (3 if is_planar_z(model) else 6)


def goal_pose(problem: Problem, model: pin.Model) -> tuple[np.ndarray, np.ndarray, bool]:
    """The goal as (position, rotation, whether the orientation is imposed). Planar goals
    have an (x, y) position and a rotation about z; spatial goals a 3-D position and rotation."""
    if problem.spatial:
        return np.asarray(problem.goal.position_m, float), problem.goal_rotation, controls_orientation(model)
    return (np.asarray(problem.goal.position_m, float), pin.utils.rotate("z", problem.goal_angle_rad),
            controls_orientation(model))


def goal_configurations(problem: Problem, model: pin.Model) -> tuple[IKSolution, list[IKSolution]]:
    """Every IK solution of the goal within the joint limits, and the one the problem's rule picks:
    closed form for planar arms, numerical (several starts) for arms in 3-D."""
    if problem.spatial:
        position, rotation, oriented = goal_pose(problem, model)
        solutions = spatial_ik(model, problem.goal.frame, position, rotation if oriented else None, problem.q_start)
    else:
        angle = problem.goal_angle_rad if controls_orientation(model) else None
        solutions = planar_ik(model, problem.goal.position_m, angle, frame=problem.goal.frame)
    chosen = select_branch(solutions, problem.q_start, rule=problem.goal.ik_branch)
    return chosen, solutions


def plan_baseline(problem: Problem, model: pin.Model, goal=None, duration: float | None = None) -> BaselinePlan:
    """IK of the goal (branch by ``goal.ik_branch``) + quintic interpolation over the duration.

    ``goal`` is an already computed ``goal_configurations(problem, model)``, if any;
    ``duration`` overrides the file's (needed when the file's duration is free).
    """
    chosen, solutions = goal if goal is not None else goal_configurations(problem, model)
    duration = problem.duration_s if duration is None else duration
    trajectory = QuinticTrajectory(model, problem.q_start, chosen.q, duration, intervals=problem.transcription.intervals)
    return BaselinePlan(trajectory, chosen, solutions)


def within_limits(model: pin.Model, trajectory: QuinticTrajectory, samples: int = 400) -> bool:
    """True when the quintic's dense samples respect the velocity and torque limits."""
    s = trajectory.sample(np.linspace(0.0, trajectory.duration, samples + 1))
    return bool(np.all(np.abs(s["v"]) <= model.velocityLimit) and np.all(np.abs(s["tau"]) <= model.effortLimit))


def quintic_min_duration(model: pin.Model, q0, q1, bounds: tuple[float, float], tol: float = 1e-4) -> float | None:
    """Shortest duration (bisection) at which the uniformly time-scaled quintic keeps every limit.

    Velocities scale as 1/T and the inertial torques as 1/T², so past the shortest feasible T
    the quintic stays feasible as long as gravity alone is within the limits (checked at the
    upper bound); ``None`` when even the upper bound fails.
    """
    low, high = bounds
    if not within_limits(model, QuinticTrajectory(model, q0, q1, high)):
        return None
    while high - low > tol * high:
        middle = (low + high) / 2
        if within_limits(model, QuinticTrajectory(model, q0, q1, middle)):
            high = middle
        else:
            low = middle
    return high
