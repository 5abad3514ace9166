"""planners.mesh_duals: a solution's multipliers carried onto a refined mesh.

On the same mesh they come back unchanged; on a mesh with intervals split (the tutorial's bare arm
on its 50 intervals, those the gate rejects split as ``refine`` does) they are, in the median, the
refined optimum's own, and start Ipopt next to it: the same optimum as the primal warm start
alone, in fewer iterations."""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from hatopt.checks.diagnose import precheck
from hatopt.checks.verify import replay_step, worst_interval_gaps
from hatopt.planners import collocation, mesh_duals
from hatopt.planners.baseline import plan_baseline
from hatopt.planners.collocation import Transcription, transcribe_and_solve
from hatopt.planners.schemes import make_scheme
from hatopt.problem import load_problem
from hatopt.task import resolve

INTERVALS = 50  # the file's own mesh


@pytest.fixture(scope="module")
def coarse():
    problem = load_problem(ROOT / "problems" / "tutorial_bare_arm.yaml")
    problem = problem.model_copy(update={"multistart": None, "transcription":
                                         problem.transcription.model_copy(update={"intervals": INTERVALS})})
    task = resolve(problem)
    result = transcribe_and_solve(task, plan_baseline(task, precheck(task)).trajectory)
    assert result.success and result.duals is not None
    return task, result


def test_on_the_same_mesh_the_multipliers_come_back(coarse):
    task, result = coarse
    nlp = Transcription(task, make_scheme("hermite-simpson"), np.full(INTERVALS, 1 / INTERVALS), result.trajectory,
                        scales=result.scales)
    lam_x, lam_g = mesh_duals.carried(result.duals, nlp)
    np.testing.assert_array_equal(lam_x, result.solution.lam_x)
    np.testing.assert_array_equal(lam_g, result.solution.lam_g)


def test_node_weights_integrate_exactly():
    """Simpson's weights over the nodes integrate a cubic in time exactly on any mesh."""
    class Mesh:
        scheme = make_scheme("hermite-simpson")
        knots = np.array([0.0, 0.1, 0.15, 0.2, 0.6, 1.0])
        nodes = 2 * (len(knots) - 1) + 1

        def knot_times(self, duration):
            return self.knots * duration

    weights = mesh_duals.node_weights(Mesh())
    times = np.sort(np.concatenate([Mesh.knots, (Mesh.knots[1:] + Mesh.knots[:-1]) / 2]))
    assert weights.sum() == pytest.approx(1.0, abs=1e-15)
    assert weights @ (times ** 3 - times) == pytest.approx(1 / 4 - 1 / 2, abs=1e-14)


def test_a_refined_mesh_warm_started_with_them_reaches_the_same_optimum_in_fewer_iterations(coarse, monkeypatch):
    task, result = coarse
    gaps = worst_interval_gaps(task.model, result.trajectory, replay_step(result.trajectory.duration, task.problem.verify))
    split = gaps > task.problem.refine.tolerance
    assert 0 < split.sum() < INTERVALS / 2
    fractions = np.concatenate([[f / 2, f / 2] if s else [f] for f, s in zip(np.full(INTERVALS, 1 / INTERVALS), split)])
    warm = transcribe_and_solve(task, result.trajectory, fractions=fractions, scales=result.scales, refined=True,
                                duals=result.duals)
    monkeypatch.setattr(collocation, "MESH_WARM_START", {})  # the primal point alone
    cold = transcribe_and_solve(task, result.trajectory, fractions=fractions, scales=result.scales, refined=True,
                                duals=result.duals)
    assert warm.success and cold.success
    assert warm.objective == pytest.approx(cold.objective, rel=1e-9)
    times = warm.trajectory.dense_times(5)
    for key, tolerance in (("q", 1e-6), ("tau", 1e-3)):  # rad; N·m, of torques up to ~200 N·m
        np.testing.assert_allclose(warm.trajectory.sample(times)[key], cold.trajectory.sample(times)[key],
                                   atol=tolerance)
    assert warm.iterations < cold.iterations


def test_on_split_intervals_the_carried_multipliers_are_the_refined_optimums(coarse, monkeypatch):
    """Each defect's multipliers on the split intervals (and the inverse dynamics' at every node)
    equal the refined optimum's own in the median to 25 %: the midpoint interpolation's halve with
    h, Simpson's quadrature's (costates) do not (measured 0.97-1.004; scaling the wrong rows gives
    ~2 and ~0.5)."""
    task, result = coarse
    gaps = worst_interval_gaps(task.model, result.trajectory, replay_step(result.trajectory.duration, task.problem.verify))
    split = gaps > task.problem.refine.tolerance
    fractions = np.concatenate([[f / 2, f / 2] if s else [f] for f, s in zip(np.full(INTERVALS, 1 / INTERVALS), split)])
    monkeypatch.setattr(collocation, "MESH_WARM_START", {})
    refined = transcribe_and_solve(task, result.trajectory, fractions=fractions, scales=result.scales, refined=True)
    nlp = Transcription(task, make_scheme("hermite-simpson"), fractions, result.trajectory, scales=result.scales)
    _, carried = mesh_duals.carried(result.duals, nlp)
    own = dict(zip(refined.duals.keys, refined.duals.lam_g))
    inside = np.concatenate([[s, s] if s else [s] for s in split])  # the new intervals of split old ones
    for name in ("collocation 1", "collocation 2", "collocation 3", "collocation 4", "inverse dynamics"):
        ratios = [value / own[key] for key, value in zip(nlp.constraint_keys(), carried)
                  if key[0] == ("block", name, 0) and abs(own.get(key, 0.0)) > 1e-6
                  and (name == "inverse dynamics" or inside[key[2]])]
        assert len(ratios) > 20, name
        assert 0.8 < np.median(ratios) < 1.25, (name, np.median(ratios))
