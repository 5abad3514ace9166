"""Clearance rows imposed lazily (planners/lazy.py) give the full problem's answer.

On hat_3r_head (the arm and the hollow hat around a head and torso, the hat put on the head)
the lazy NLP imposes a part of the clearance rows; its plan must satisfy every row at every
node where the row applies, and reach an optimum within 0.5 % of the NLP with every row (two local optima of one problem).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from conftest import ROOT
from hatopt.checks.diagnose import precheck
from hatopt.pipeline import path_constraint
from hatopt.planners import lazy
from hatopt.planners.baseline import plan_baseline
from hatopt.planners.collocation import mesh_node_times, transcribe_and_solve
from hatopt.planners.multistart import placed
from hatopt.planners.schemes import make_scheme
from hatopt.problem import load_problem
from hatopt.task import resolve


@pytest.fixture(scope="module")
def head():
    problem = load_problem(ROOT / "problems" / "hat_3r_head.yaml").model_copy(
        update={"multistart": None, "refine": None})
    task = resolve(problem)
    baseline = plan_baseline(task, precheck(task))
    warm = placed(task, baseline.trajectory)  # from above the head
    return task, warm, path_constraint(task)


def test_the_lazy_plan_keeps_every_row_at_every_node_with_a_fraction_of_them(head):
    task, warm, constraint = head
    result = transcribe_and_solve(task, warm, path_constraint=constraint)
    assert result.success, result.status
    rows = result.clearance_rows
    assert rows["imposed"] < 0.3 * rows["total"]
    intervals = task.problem.transcription.intervals
    fractions = mesh_node_times(make_scheme("hermite-simpson", 3), np.full(intervals, 1 / intervals), 1.0)
    times = fractions * result.trajectory.duration
    values = constraint.values(result.trajectory.sample(times)["q"].T)  # every row, every node, from scratch
    assert values.shape == (len(constraint.names), len(times))
    allowed = constraint.allowed(fractions)  # the descent's rows hold over the last part only
    excess = values - constraint.lower_per_row[:, None]
    assert excess[allowed].min() >= -1e-6


@pytest.mark.slow  # the NLP with every row: a minute
def test_the_lazy_optimum_is_as_good_as_the_full_one(head):
    task, warm, constraint = head
    lazy_result = transcribe_and_solve(task, warm, path_constraint=constraint)
    full = transcribe_and_solve(task, warm, path_constraint=replace(constraint, lazy=False))
    assert full.success and lazy_result.success
    # both are local optima of the same problem (the lazy plan keeps every row, see above); Ipopt's
    # path differs, so they need not coincide: measured 0.8406 vs 0.8386 (0.24 %) on this problem,
    # 0.6341 vs 0.6346 on the previous hat_3r_head (the lazy one better)
    assert abs(lazy_result.objective / full.objective - 1) <= 5e-3
    assert lazy_result.clearance_rows["imposed"] < full.clearance_rows["imposed"] / 5


def test_a_violated_row_is_added_with_its_neighbours():
    active = np.zeros((3, 10), bool)
    missing = np.zeros((3, 10), bool)
    missing[1, 5] = True
    constraint = replace(_dummy(), active=active)
    grown = lazy.with_rows(constraint, missing, 1).active
    assert grown[1, 3:8].all() and grown.sum() == 2 * lazy.NEIGHBOURS + 1
    assert lazy.with_rows(constraint, missing, lazy.MAX_ROUNDS).active.all()  # the last resort: every row


def _dummy():
    from hatopt.planners.collocation import PathConstraint

    return PathConstraint(function=None, names=["a", "b", "c"], lower=0.0)
