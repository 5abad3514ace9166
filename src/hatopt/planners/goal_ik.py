"""The goal's joint configurations: every IK solution within the limits, and the one the file's rule picks.

Closed form for planar arms (``ik``), numerical from several starts in 3-D (``spatial_ik``).
Used by the pre-solve diagnosis and by the baseline planner alike.
"""

from __future__ import annotations

from hatopt.planners.ik import IKSolution, planar_ik, select_branch
from hatopt.planners.spatial_ik import spatial_ik
from hatopt.task import Task


def goal_configurations(task: Task) -> tuple[IKSolution, list[IKSolution]]:
    """Every IK solution of the goal within the joint limits, and the one the problem's rule picks:
    closed form for planar arms, numerical (several starts) for arms in 3-D."""
    goal, model = task.goal, task.model
    if task.planar:
        solutions = planar_ik(model, goal.position, goal.angle_rad if goal.oriented else None, frame=goal.frame)
    else:
        solutions = spatial_ik(model, goal.frame, goal.position, goal.rotation if goal.oriented else None,
                               task.q_start)
    chosen = select_branch(solutions, task.q_start, rule=goal.ik_branch)
    return chosen, solutions
