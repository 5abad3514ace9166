"""The tutorial's method: closed-form IK of the goal, then a quintic rest-to-rest motion.

The quintic 10s^3 - 15s^4 + 6s^5 (s = t / T) starts and ends with zero velocity and
acceleration in every joint; torques follow by inverse dynamics. It ignores the torque
and velocity limits entirely, which is why the same checks as for the optimiser judge it.
"""

from __future__ import annotations

from dataclasses import dataclass

import pinocchio as pin

from .ik import IKSolution, planar_ik, select_branch
from .problem import Problem
from .trajectory import QuinticTrajectory


@dataclass(frozen=True)
class BaselinePlan:
    trajectory: QuinticTrajectory
    goal_solution: IKSolution
    ik_solutions: list[IKSolution]


def goal_configurations(problem: Problem, model: pin.Model) -> tuple[IKSolution, list[IKSolution]]:
    """Every IK branch of the goal within the joint limits, and the one the problem's rule picks."""
    solutions = planar_ik(model, problem.goal.position_m, problem.goal_angle_rad, frame=problem.goal.frame)
    chosen = select_branch(solutions, problem.q_start, rule=problem.goal.ik_branch)
    return chosen, solutions


def plan_baseline(problem: Problem, model: pin.Model, goal=None) -> BaselinePlan:
    """IK of the goal (branch by ``goal.ik_branch``) + quintic interpolation over the duration.

    ``goal`` is an already computed ``goal_configurations(problem, model)``, if any.
    """
    chosen, solutions = goal if goal is not None else goal_configurations(problem, model)
    trajectory = QuinticTrajectory(
        model, problem.q_start, chosen.q, problem.duration_s, intervals=problem.transcription.intervals
    )
    return BaselinePlan(trajectory, chosen, solutions)
