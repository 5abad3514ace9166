"""The tutorial's method: IK of the goal (closed form for planar arms), then a quintic rest-to-rest motion.

The quintic 10s^3 - 15s^4 + 6s^5 (s = t / T) starts and ends with zero velocity and
acceleration in every joint; torques follow by inverse dynamics. It ignores the torque
and velocity limits entirely, which is why the same checks as for the optimiser judge it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hatopt.planners.goal_ik import goal_configurations
from hatopt.planners.ik import IKSolution
from hatopt.task import Task
from hatopt.trajectory import QuinticTrajectory


@dataclass(frozen=True)
class BaselinePlan:
    trajectory: QuinticTrajectory
    goal_solution: IKSolution
    ik_solutions: list[IKSolution]


def plan_baseline(task: Task, goal=None, duration: float | None = None) -> BaselinePlan:
    """IK of the goal (branch by ``goal.ik_branch``) + quintic interpolation over the duration.

    ``goal`` is an already computed ``goal_configurations(task)``, if any; ``duration``
    overrides the file's (needed when the file's duration is free).
    """
    chosen, solutions = goal if goal is not None else goal_configurations(task)
    duration = task.duration.seconds if duration is None else duration
    trajectory = QuinticTrajectory(task.model, task.q_start, chosen.q, duration,
                                   intervals=task.problem.transcription.intervals)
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
