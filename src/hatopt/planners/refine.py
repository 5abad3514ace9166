"""Accuracy you can dial in: a per-interval error estimate and mesh refinement.

The estimate is the per-interval re-integration gap (``verify.worst_interval_gaps``): from the
plan's state at a knot, integrate the interval with ``pin.aba`` under the plan's torques and
compare with the next knot, in rad and rad/s — the quantity the feasibility gate checks, so a
refined plan passes the gate whenever ``refine.tolerance`` ≤ ``verify.defect_tol``. (The dynamics residual between the nodes, in
N·m, is cheaper but a poor proxy on light distal links: a wrist of 0.01 kg·m² turns a 1e-3 N·m
residual into a 0.1 rad/s² error.)

:func:`solve_refined` splits every interval whose estimate exceeds the tolerance in two and
solves again, warm-started from the previous plan, until all estimates are below the
tolerance or a cap (rounds, intervals) is reached.
"""

from __future__ import annotations

from dataclasses import dataclass, field, replace

import numpy as np

from hatopt.planners.collocation import CollocationResult, PathConstraint, transcribe_and_solve
from hatopt.task import Task
from hatopt.trajectory import Trajectory
from hatopt.checks.verify import replay_step, worst_interval_gaps

@dataclass
class Refinement:
    """The final solve and the history of meshes: intervals and worst estimate per round."""

    result: CollocationResult
    fractions: np.ndarray
    estimate: np.ndarray
    converged: bool
    history: list[dict] = field(default_factory=list)
    stopped: str = ""  # why it stopped, in words, when it did not converge


def solve_refined(task: Task, warm_start: Trajectory, tolerance: float, max_rounds: int, max_intervals: int,
                  on_iteration=None, path_constraint: PathConstraint | None = None,
                  first: CollocationResult | None = None) -> Refinement:
    """Solve, estimate, split the intervals above ``tolerance``, repeat (see the module docstring).

    ``first``: the solve on the file's uniform mesh when the caller already has it (the
    multi-start's best); round 0 then only estimates it, and later rounds keep its scales."""
    n, model = task.problem.transcription.intervals, task.model
    fractions = np.full(n, 1.0 / n)
    history = []
    guess, scales = warm_start, (first.scales if first is not None else None)
    duals = None
    solves = []  # every mesh's solves, in order: the refined result carries them all
    for round_ in range(max_rounds + 1):
        # later rounds start next to their optimum, which Ipopt's adaptive barrier update (the
        # default) takes as it is; the monotone one begins at mu_init 0.1 and wanders off it (on
        # hat_3r_head 939 iterations instead of 13 for the first refined mesh, docs/objective.md)
        if round_ == 0 and first is not None:
            result = first
        else:
            result = transcribe_and_solve(task, guess, on_iteration, fractions, path_constraint, scales,
                                          refined=round_ > 0, duals=duals)
        solves += result.solves
        result = replace(result, solves=list(solves))
        scales = result.scales  # every round minimises the same objective, scaled by the baseline
        duals = result.duals  # and starts from the last mesh's multipliers (planners.mesh_duals)
        estimate = worst_interval_gaps(model, result.trajectory,
                                       replay_step(result.trajectory.duration, task.problem.verify))
        history.append({"round": round_, "intervals": len(fractions), "max_estimate": float(estimate.max()),
                        "solver_status": result.status, "iterations": result.iterations})
        too_large = ~(estimate <= tolerance)  # a diverged (NaN) estimate is too large too
        if not too_large.any():
            return Refinement(result, fractions, estimate, True, history)
        stopped = ("the optimiser failed on this mesh" if not result.success
                   else f"refine.max_rounds ({max_rounds}) used up" if round_ == max_rounds
                   else f"refine.max_intervals ({max_intervals}) would be exceeded"
                   if len(fractions) + int(too_large.sum()) > max_intervals else "")
        if stopped:
            break
        fractions = np.concatenate([[f / 2, f / 2] if bad else [f] for f, bad in zip(fractions, too_large)])
        guess = result.trajectory
    return Refinement(result, fractions, estimate, False, history,
                      f"{stopped}: {int(too_large.sum())} of {len(fractions)} intervals still re-integrate "
                      f"{float(estimate.max()):.2g} apart (tolerance {tolerance:g})")
