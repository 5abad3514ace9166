"""Two solves of one problem side by side; the one that converges in fewer iterations is kept.

Used by the lazy clearance rounds (``planners.lazy.next_rounds``): a round whose plan went a few
centimetres through rows it did not impose can continue from that plan or restart from the first
round's warm start, and neither rule wins everywhere (measured: on talos_hat the continuation
converged in 22 iterations and the restart in 55, to the same optimum; on hat_3r the restart in
27 and the continuation in 51). Both run at once in forked workers (``hatopt.forked``); each
stops as soon as another has converged in fewer iterations than it has already used, so the
round costs about the faster one's wall time on two cores.

The winner is the entrant that converged in the fewest iterations (ties: the earlier entrant),
never the one that happened to finish first: the same problem gives the same answer on a loaded
machine and an idle one. An entrant is stopped only once it cannot win, so stopping changes
nothing but the time.
"""

from __future__ import annotations

import math
import multiprocessing
from dataclasses import dataclass
from typing import Callable

from hatopt import forked
from hatopt.planners.backends import NlpSolution


class _Lost(Exception):
    """Raised in an entrant's iteration callback once another entrant has won (stops its solver)."""


@dataclass
class Outcome:
    """The race's result: the winner's index and solution (None: no entrant converged, then
    ``solutions`` holds what each returned), every entrant's solution (None where stopped) and
    the iterations each used (a stopped one: those it had used when it stopped)."""

    winner: int | None
    solutions: list[NlpSolution | None]
    iterations: list[int]
    wall_s: float


def available() -> bool:
    """Whether two solves can run side by side here: two usable cores for forked workers, and this
    process not itself a worker (a multi-start's start races nothing: its siblings have the cores)."""
    return not forked.in_worker() and forked.worker_count(2) >= 2


def run(entrants: list[Callable[[Callable[[int], None]], NlpSolution]]) -> Outcome:
    """Race ``entrants``: each is called in its own forked worker with an iteration callback
    (``on_iteration(k)``, to pass to ``solve_nlp``) and returns its solution. See the module."""
    board = multiprocessing.get_context("fork").RawArray("d", [math.nan] * len(entrants))
    used = multiprocessing.get_context("fork").RawArray("d", [0.0] * len(entrants))

    def entrant_job(index: int, solve):
        def job():
            done = {"offset": 0, "last": 0}

            def on_iteration(k: int, *_) -> None:
                if k <= done["last"]:  # a second attempt (backends' monotone retry) counts on
                    done["offset"] += done["last"] - 1
                done["last"] = k
                iterations = done["offset"] + k - 1  # the callback is told at iteration 0 too
                used[index] = iterations
                rivals = [board[j] for j in range(len(entrants)) if j != index]
                if any(r < iterations for r in rivals if not math.isnan(r)):
                    raise _Lost

            try:
                solution = solve(on_iteration)
            except _Lost:
                board[index] = math.inf
                return None
            board[index] = solution.iterations if solution.success else math.inf
            return solution
        return job

    jobs = {str(i): entrant_job(i, solve) for i, solve in enumerate(entrants)}
    results = forked.run_jobs(jobs, workers=len(entrants))
    solutions = [results[str(i)][0] for i in range(len(entrants))]
    iterations = [s.iterations if s is not None else int(used[i]) for i, s in enumerate(solutions)]
    converged = [(s.iterations, i) for i, s in enumerate(solutions) if s is not None and s.success]
    winner = min(converged)[1] if converged else None
    wall = max(seconds for _, seconds in results.values())
    return Outcome(winner, solutions, iterations, wall)
