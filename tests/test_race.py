"""planners.race: two solves side by side, the one converging in fewer iterations kept, whatever
the order in which they finish (fake solves that count iterations at chosen speeds)."""

from __future__ import annotations

import time

import numpy as np
import pytest

from hatopt.planners import race
from hatopt.planners.backends import NlpSolution

pytestmark = pytest.mark.skipif(not race.side_by_side(), reason="needs two cores and fork")


def fake(iterations: int, seconds_each: float, success: bool = True, retried_after: int | None = None):
    """A solve that takes ``iterations`` iterations of ``seconds_each`` (told at iteration 0 too,
    as Ipopt's callback is) and then returns; ``retried_after``: its first attempt stops after
    that many and a second one does the rest, counting from 0 again (backends' monotone retry)."""
    def solve(on_iteration):
        attempts = [iterations] if retried_after is None else [retried_after, iterations - retried_after]
        for count in attempts:
            for k in range(1, count + 2):
                on_iteration(k)
                time.sleep(seconds_each)
        return NlpSolution(x=np.zeros(1), g=np.zeros(0), objective=float(iterations), success=success,
                           status="Solve_Succeeded" if success else "Maximum_Iterations_Exceeded",
                           iterations=iterations, solve_time_s=iterations * seconds_each, build_time_s=0.0, stats={})
    return solve


def test_the_fewer_iterations_win_even_when_they_finish_later():
    outcome = race.run([fake(40, 0.002), fake(10, 0.03)])  # the first ends at ~0.08 s, the second at ~0.3 s
    assert outcome.winner == 1
    assert outcome.solutions[0] is not None and outcome.solutions[1].iterations == 10


def test_the_loser_stops_once_it_cannot_win():
    outcome = race.run([fake(200, 0.01), fake(5, 0.002)])
    assert outcome.winner == 1
    assert outcome.solutions[0] is None  # stopped, not run to its 200 iterations
    assert 5 < outcome.iterations[0] < 60
    assert outcome.wall_s < 1.5


def test_a_retried_solve_counts_both_attempts():
    """5 + 5 iterations (a retry) lose to 8 in one attempt: the retried entrant is stopped past 8."""
    outcome = race.run([fake(10, 0.02, retried_after=5), fake(8, 0.002)])  # the retried one the slower
    assert outcome.winner == 1 and outcome.solutions[0] is None and outcome.iterations[0] > 8
    alone = race.run([fake(10, 0.002, retried_after=5), fake(30, 0.01)])
    assert alone.winner == 0 and alone.iterations[0] == 10


def test_an_entrant_that_raises_does_not_converge_and_the_others_still_run():
    def broken(on_iteration):
        on_iteration(1)
        raise RuntimeError("the build failed")

    outcome = race.run([broken, fake(6, 0.002)])
    assert outcome.winner == 1 and isinstance(outcome.solutions[0], RuntimeError)
    none = race.run([broken, fake(4, 0.001, success=False)])
    assert none.winner is None and isinstance(none.solutions[0], RuntimeError)


def test_one_after_the_other_the_same_entrant_wins(monkeypatch):
    """Where two cannot run at once (one core, no fork) the entrants run in turn, with the same
    stop rule: the same winner, whichever finishes first when they run side by side."""
    monkeypatch.setattr(race, "side_by_side", lambda: False)
    outcome = race.run([fake(40, 0.001), fake(10, 0.003)])
    assert outcome.winner == 1 and outcome.solutions[0].iterations == 40  # ran first, to its end
    reverse = race.run([fake(10, 0.003), fake(40, 0.001)])
    assert reverse.winner == 0 and reverse.solutions[1] is None and reverse.iterations[1] == 10  # at best a tie, lost


def test_a_tie_goes_to_the_first_entrant_and_a_failed_solve_never_wins():
    assert race.run([fake(8, 0.01), fake(8, 0.001)]).winner == 0
    outcome = race.run([fake(3, 0.001, success=False), fake(12, 0.005)])
    assert outcome.winner == 1
    none = race.run([fake(3, 0.001, success=False), fake(4, 0.001, success=False)])
    assert none.winner is None and all(s is not None for s in none.solutions)


@pytest.fixture(scope="module")
def hat_3r_30():
    """hat_3r on 30 intervals, one start, no refinement: its first round's plan goes ~3 cm through
    rows it did not impose, inside the racing band (restarting wins there, 22 iterations to 23)."""
    from conftest import ROOT
    from hatopt.checks.diagnose import precheck
    from hatopt.pipeline import path_constraint
    from hatopt.planners.baseline import plan_baseline
    from hatopt.planners.multistart import placed
    from hatopt.problem import load_problem
    from hatopt.task import resolve

    problem = load_problem(ROOT / "problems" / "hat_3r.yaml")
    problem = problem.model_copy(update={"multistart": None, "refine": None,
                                         "transcription": problem.transcription.model_copy(update={"intervals": 30})})
    task = resolve(problem)
    return task, placed(task, plan_baseline(task, precheck(task)).trajectory), path_constraint(task)


def _solve(hat_3r_30):
    from hatopt.planners.collocation import transcribe_and_solve

    task, warm, constraint = hat_3r_30
    return transcribe_and_solve(task, warm, path_constraint=constraint, racing=True)  # a planar arm: asked


@pytest.mark.parametrize("order", ["restart first", "continuation first"])
def test_a_raced_round_gives_the_plan_of_its_winner_solved_alone(hat_3r_30, monkeypatch, order):
    """The race's plan is the one the winning choice gives without a race (here the restart, as
    ``lazy.next_round`` chose before racing existed), whichever place the winner has in the race."""
    from hatopt.planners import lazy

    raced_rounds = lazy.next_rounds
    if order == "continuation first":
        monkeypatch.setattr(lazy, "next_rounds", lambda *a, **k: raced_rounds(*a, **k)[::-1])
    raced = _solve(hat_3r_30)
    monkeypatch.setattr(lazy, "next_rounds", raced_rounds)
    monkeypatch.setattr(lazy, "RACE_DEPTH_M", lazy.RESTART_DEPTH_M)  # no band: restart alone
    alone = _solve(hat_3r_30)
    record = raced.clearance_rows["races"]
    assert len(record) == 1 and record[0]["kept"] == "restarted"
    assert record[0]["iterations"]["continued"] >= record[0]["iterations"]["restarted"]  # stopped once it lost
    assert raced.success and alone.success and "races" not in alone.clearance_rows
    from hatopt.planners.collocation import transcribe_and_solve

    monkeypatch.undo()  # the default for a planar arm: no race (its rounds take about a second)
    task, warm, constraint = hat_3r_30
    assert "races" not in transcribe_and_solve(task, warm, path_constraint=constraint).clearance_rows
    assert raced.iterations == alone.iterations
    assert raced.objective == pytest.approx(alone.objective, rel=1e-12)
    np.testing.assert_allclose(raced.solution.x, alone.solution.x, atol=1e-9)
