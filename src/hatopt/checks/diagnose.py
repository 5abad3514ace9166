"""Cheap checks that a problem is physically possible, run before any solver.

Each check returns reasons in words ("holding the hat at the goal needs 13.2 N·m at
joint 1; its limit is 12 N·m") so that an impossible problem ends with a clear answer
and a report, not with an Ipopt failure to interpret:

* the goal is inside the workspace and reachable within the joint limits (``ik``);
* the motors can hold the arm and hat still at the start and at the goal (gravity torque
  by ``pin.computeGeneralizedGravity`` against the torque limits);
* the duration is long enough for the joints to travel at their velocity limits;
* no obstacle blocks the shoulder, the start or every goal configuration (``scene_check``).
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from hatopt.checks.scene_check import fixed_part_reasons, scene_reasons
from hatopt.planners.goal_ik import goal_configurations
from hatopt.planners.ik import IKSolution
from hatopt.task import Task


class ImpossibleProblem(Exception):
    """The problem cannot be solved by any planner; ``reasons`` says why, in words."""

    def __init__(self, reasons: list[str]):
        super().__init__("; ".join(reasons))
        self.reasons = reasons


def holding_shortfall(model: pin.Model, q: np.ndarray, where: str) -> list[str]:
    """Reasons the motors cannot hold the arm still at ``q`` against gravity (empty if they can)."""
    gravity = pin.computeGeneralizedGravity(model, model.createData(), np.asarray(q, float))
    limit = np.asarray(model.effortLimit, float)
    return [
        f"holding the arm and hat still {where} needs {abs(gravity[j]):.3g} N·m at joint {j + 1}; "
        f"its limit is {limit[j]:.3g} N·m"
        for j in range(model.nv) if abs(gravity[j]) > limit[j]
    ]


def minimum_travel_time(model: pin.Model, q_from: np.ndarray, q_to: np.ndarray) -> float:
    """Shortest time any motion from ``q_from`` to ``q_to`` can take within the velocity limits."""
    return float(np.max(np.abs(np.asarray(q_to) - np.asarray(q_from)) / np.asarray(model.velocityLimit)))


def precheck(task: Task) -> tuple[IKSolution, list[IKSolution]]:
    """Return the goal configuration (and every IK branch) or raise :class:`ImpossibleProblem`."""
    model = task.model
    try:
        chosen, solutions = goal_configurations(task)
    except ValueError as exc:  # UnreachableGoalError, JointLimitError, a named branch out of limits, ...
        blocked = fixed_part_reasons(model, task.scene) if task.scene is not None else []
        raise ImpossibleProblem([str(exc)] + blocked) from None
    reasons = holding_shortfall(model, task.q_start, "at the start")
    holdable = [s for s in solutions if not holding_shortfall(model, s.q, "at the goal")]
    if not holdable:
        reasons += holding_shortfall(model, chosen.q, f"at the goal ({chosen.branch})")
    fastest = min(minimum_travel_time(model, task.q_start, s.q) for s in solutions)
    longest, field = ((task.duration.bounds_s[1], "duration_bounds_s upper bound") if task.free_time
                      else (task.duration.seconds, "duration_s"))
    if longest < fastest:
        reasons.append(
            f"{field} {longest:g} s is shorter than the {fastest:.3g} s the joints need to reach "
            f"the goal at their velocity limits"
        )
    reasons += scene_reasons(task, solutions)
    if reasons:
        raise ImpossibleProblem(reasons)
    return chosen, solutions
