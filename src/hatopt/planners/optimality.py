"""Evidence that the optimum is one: the same problem re-solved on twice the mesh with another
scheme (Legendre–Gauss–Radau of degree 3), warm-started from the plan, must agree.

Two transcriptions with different interpolants and quadratures converge to the same optimal
control; a plan that is an artefact of one mesh or scheme (ringing, a corner it cannot
resolve) moves when re-solved. Agreement within ``TOLERANCE`` (0.5 %) in the primary figure
(effort for a fixed duration, T* for a free one) is what ``optimality_check`` reports.
"""

from __future__ import annotations

from hatopt.planners.collocation import CollocationResult, PathConstraint, transcribe_and_solve
from hatopt.task import Task

TOLERANCE = 5e-3
SCHEME = {"method": "radau", "degree": 3}


def optimality_check(task: Task, result: CollocationResult, path_constraint: PathConstraint | None = None) -> dict:
    """Re-solve ``task`` on twice ``result``'s intervals (uniform) with Radau 3, same scales, and
    compare the stated objective (fixed duration) or the duration (free).

    The re-solve starts next to its optimum, which Ipopt's adaptive barrier (the default) takes
    as it is: on talos_hat the monotone one, from mu_init 0.1, walked away from the plan and did
    not come back within the file's 500 iterations; the adaptive one converged in 147, within
    0.07 % of the plan's objective (docs/body-collision.md)."""
    intervals = 2 * (len(result.trajectory.knots) - 1)
    mesh = task.problem.transcription.model_copy(update={**SCHEME, "intervals": intervals})  # the file's other choices
    problem = task.problem.model_copy(update={"transcription": mesh, "refine": None, "multistart": None})
    check = transcribe_and_solve(task.with_problem(problem), result.trajectory, path_constraint=path_constraint,
                                 scales=result.scales)
    figure, here, there = (("duration_s", result.trajectory.duration, check.trajectory.duration) if task.free_time
                           else ("objective", float(result.objective), float(check.objective)))
    difference = abs(there - here) / abs(here) if here else abs(there)
    return {"scheme": f"radau-{SCHEME['degree']}", "intervals": intervals, "status": check.status,
            "converged": check.success, "figure": figure, "plan": here, "check": there,
            "relative_difference": difference, "tolerance": TOLERANCE,
            "agrees": bool(check.success and difference <= TOLERANCE)}
