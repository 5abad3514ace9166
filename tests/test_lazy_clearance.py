"""Clearance rows imposed lazily (planners/lazy.py) give the full problem's answer.

On hat_3r_head (the arm and hat around a head and torso) the lazy NLP imposes a small part of
the 54 x 101 clearance rows; its plan must satisfy every row at every node, and it must reach
an optimum as good as the NLP with every row (local optima of the two may differ by the
solver's path; measured 0.6341 vs 0.6346).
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
from hatopt.planners.schemes import make_scheme
from hatopt.problem import load_problem
from hatopt.task import resolve


@pytest.fixture(scope="module")
def head():
    problem = load_problem(ROOT / "problems" / "hat_3r_head.yaml").model_copy(
        update={"multistart": None, "refine": None})
    task = resolve(problem)
    baseline = plan_baseline(task, precheck(task))
    return task, baseline, path_constraint(task)


def test_the_lazy_plan_keeps_every_row_at_every_node_with_a_fraction_of_them(head):
    task, baseline, constraint = head
    result = transcribe_and_solve(task, baseline.trajectory, path_constraint=constraint)
    assert result.success, result.status
    rows = result.clearance_rows
    assert rows["imposed"] < 0.2 * rows["total"]  # measured 307 of 5454
    times = mesh_node_times(make_scheme("hermite-simpson", 3), np.full(50, 1 / 50), result.trajectory.duration)
    values = constraint.values(result.trajectory.sample(times)["q"].T)  # every row, every node, from scratch
    assert values.shape == (len(constraint.names), len(times))
    assert values.min() >= constraint.lower - 1e-6


def test_the_lazy_optimum_is_as_good_as_the_full_one(head):
    task, baseline, constraint = head
    lazy_result = transcribe_and_solve(task, baseline.trajectory, path_constraint=constraint)
    full = transcribe_and_solve(task, baseline.trajectory, path_constraint=replace(constraint, lazy=False))
    assert full.success and lazy_result.success
    assert full.clearance_rows["imposed"] == full.clearance_rows["total"]
    assert lazy_result.objective <= full.objective * (1 + 2e-3)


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
