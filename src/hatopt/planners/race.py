"""Two solves of one problem; the one that converges in fewer iterations is kept.

Used by the lazy clearance rounds of an arm in 3-D (``planners.lazy.next_rounds``; a planar arm's
rounds take about a second, less than the race's own cost): a round whose plan went a few
centimetres through rows it did not impose can continue from that plan or restart from the first
round's warm start, and neither rule wins everywhere (measured: on talos_hat the continuation
converged in 22 iterations and the restart in 55, to the same optimum; on hat_3r the restart in
27 and the continuation in 51). Both are solved, side by side in forked workers where this
process can fork two (else one after the other here: the same answer, at the cost of both);
each stops as soon as another has converged in fewer iterations than it has used, so a loser
costs at most the winner's iteration count (plus one), on the other core.

The winner is the entrant that converged in the fewest iterations (ties: the earlier entrant),
never the one that happened to finish first: the same problem gives the same answer on a loaded
machine and an idle one, on two cores and on one. An entrant is stopped only once it cannot win,
so stopping changes nothing but the time. An entrant that raises counts as not converged; if
none converges, the first entrant's solution (or exception) is the answer, as without a race.
"""

from __future__ import annotations

import math
import multiprocessing
import time
from concurrent.futures.process import BrokenProcessPool
from dataclasses import dataclass
from typing import Callable

from hatopt import forked
from hatopt.planners.backends import NlpSolution


class _Lost(Exception):
    """Raised in an entrant's iteration callback once another entrant has won (stops its solver)."""


@dataclass
class Outcome:
    """The race's result: the winner's index (None: no entrant converged), every entrant's
    solution (None where stopped; the exception where it raised), the iterations each used (a
    stopped one: those it had used when it stopped, which depends on timing) and the wall time."""

    winner: int | None
    solutions: list
    iterations: list[int]
    wall_s: float


def side_by_side() -> bool:
    """Whether the entrants run at once here: two usable cores for forked workers, and this
    process not itself a worker (whose siblings have the cores)."""
    return not forked.in_worker() and forked.worker_count(2) >= 2


def run(entrants: list[Callable[[Callable[[int], None]], NlpSolution]]) -> Outcome:
    """Race ``entrants``: each is called (in its own forked worker when :func:`side_by_side`)
    with an iteration callback ``on_iteration(k)`` to pass to ``solve_nlp``, and returns its
    solution. See the module."""
    parallel = side_by_side()
    try:
        return _run(entrants, parallel)
    except BrokenProcessPool:  # a worker died (out of memory, killed): the same race, here, in turn
        return _run(entrants, False)


def _run(entrants, parallel: bool) -> Outcome:
    context = multiprocessing.get_context("fork") if parallel else None
    board = (context.RawArray("d", [math.nan] * len(entrants)) if parallel else [math.nan] * len(entrants))
    used = (context.RawArray("d", [0.0] * len(entrants)) if parallel else [0.0] * len(entrants))

    def entrant_job(index: int, solve):
        def job():
            done = {"offset": 0, "last": 0}

            def on_iteration(k: int) -> None:
                if k <= done["last"]:  # a second attempt (backends' monotone retry) counts on
                    done["offset"] += done["last"] - 1
                done["last"] = k
                iterations = done["offset"] + k - 1  # the callback is told at iteration 0 too
                used[index] = iterations
                for j in range(len(entrants)):
                    rival = board[j]
                    if j != index and not math.isnan(rival) and (rival < iterations or (rival == iterations and j < index)):
                        raise _Lost  # it converged in fewer (or as many, and wins ties): this one cannot win

            try:
                solution = solve(on_iteration)
            except _Lost:
                board[index] = math.inf
                return None
            except Exception as error:  # noqa: BLE001 - an entrant that fails is one that did not converge
                board[index] = math.inf
                return error
            board[index] = solution.iterations if solution.success else math.inf
            return solution
        return job

    began = time.perf_counter()
    jobs = {str(i): entrant_job(i, solve) for i, solve in enumerate(entrants)}
    results = forked.run_jobs(jobs, parallel=parallel, workers=len(entrants))
    solutions = [results[str(i)][0] for i in range(len(entrants))]
    iterations = [s.iterations if isinstance(s, NlpSolution) else int(used[i]) for i, s in enumerate(solutions)]
    converged = [(s.iterations, i) for i, s in enumerate(solutions) if isinstance(s, NlpSolution) and s.success]
    winner = min(converged)[1] if converged else None
    return Outcome(winner, solutions, iterations, time.perf_counter() - began)
