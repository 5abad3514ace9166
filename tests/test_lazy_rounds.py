"""What makes the lazy clearance rounds cheap (planners/lazy.py, collocation, backends):

* the path rows are differentiated apart from the rest of the NLP, and that rest once per mesh
  (``backends._derivatives``): the Jacobian and the Hessian of the Lagrangian must be CasADi's own;
* a round after the first starts from the previous round's multipliers, matched constraint by
  constraint (``collocation.carried_multipliers``);
* a round that violated rows also imposes every row near binding at its plan (``lazy.with_rows``).
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from conftest import ROOT
from hatopt.checks.diagnose import precheck
from hatopt.pipeline import path_constraint
from hatopt.planners import lazy
from hatopt.planners.backends import NlpSolution, _derivatives
from hatopt.planners.baseline import plan_baseline
from hatopt.planners.collocation import PathConstraint, Transcription, carried_multipliers, mesh_node_times
from hatopt.planners.multistart import placed
from hatopt.planners.schemes import make_scheme
from hatopt.problem import load_problem
from hatopt.task import resolve

INTERVALS = 8


@pytest.fixture(scope="module")
def head():
    problem = load_problem(ROOT / "problems" / "hat_3r_head.yaml")
    problem = problem.model_copy(update={"multistart": None, "refine": None, "transcription": problem.transcription.model_copy(
        update={"intervals": INTERVALS})})
    task = resolve(problem)
    warm = placed(task, plan_baseline(task, precheck(task)).trajectory)
    constraint = path_constraint(task)
    scheme = make_scheme(problem.transcription.method, problem.transcription.degree)
    fractions = np.full(INTERVALS, 1 / INTERVALS)
    times = mesh_node_times(scheme, fractions, 1.0)
    first = lazy.initial_rows(constraint, warm.sample(times * warm.duration)["q"].T, constraint.allowed(times))
    return task, warm, constraint, scheme, fractions, first


def _transcription(head, active):
    task, warm, constraint, scheme, fractions, _ = head
    return Transcription(task, scheme, fractions, warm, replace(constraint, active=active))


def test_the_path_rows_derivatives_are_casadis_own(head):
    nlp = _transcription(head, head[-1].active)
    x, p, f = nlp.variables(), nlp.parameters(), nlp.objective
    g = nlp.constraints()[0]
    assert nlp.first_path_row < g.shape[0]  # there are path rows, last
    functions = _derivatives(x, p, f, g, nlp.first_path_row)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.shape[0])
    jacobian = ca.Function("J", [x, p], [ca.jacobian(g, x)])
    hessian = ca.Function("H", [x, p, lam_f, lam_g], [ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g), x)[0])])
    rng = np.random.default_rng(0)
    x0 = nlp.initial_guess() + 0.01 * rng.standard_normal(x.shape[0])
    p0, lg = nlp.parameter_values(), rng.standard_normal(g.shape[0])
    g_value, J = functions["jac_g"](x0, p0)
    np.testing.assert_allclose(np.asarray(g_value).ravel(), np.asarray(ca.Function("g", [x, p], [g])(x0, p0)).ravel(),
                               rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(J.full(), jacobian(x0, p0).full(), rtol=1e-9, atol=1e-9)
    np.testing.assert_allclose(functions["hess_lag"](x0, p0, 0.7, lg).full(), hessian(x0, p0, 0.7, lg).full(),
                               rtol=1e-9, atol=1e-8)
    f_value, gradient = functions["grad_f"](x0, p0)
    assert float(f_value) == pytest.approx(float(ca.Function("f", [x, p], [f])(x0, p0)), rel=1e-14)
    np.testing.assert_allclose(gradient.full(), ca.Function("df", [x, p], [ca.gradient(f, x)])(x0, p0).full(),
                               rtol=1e-12, atol=1e-12)
    problem = functions["problem"]  # the same NLP over MX symbols, as nlpsol gets it
    f_mx, g_mx = ca.Function("fg", [problem["x"], problem["p"]], [problem["f"], problem["g"]])(x0, p0)
    assert float(f_mx) == float(f_value) and np.array_equal(np.asarray(g_mx), np.asarray(g_value))


def test_multipliers_carry_over_constraint_by_constraint(head):
    first = head[-1].active
    old = _transcription(head, first)
    grown = first.copy()
    row, node = np.argwhere(~first)[0]
    grown[row, node] = True
    new = _transcription(head, grown)
    ng_old, ng_new = len(old.constraint_keys()), len(new.constraint_keys())
    assert ng_new == ng_old + 1
    lam_g = np.arange(1.0, ng_old + 1)
    solution = NlpSolution(x=np.zeros(1), g=np.zeros(ng_old), objective=0.0, success=True, status="", iterations=0,
                           solve_time_s=0.0, build_time_s=0.0, stats={}, lam_x=np.full(3, 2.0), lam_g=lam_g)
    lam_x0, lam_g0 = carried_multipliers(old, solution, new)
    assert np.array_equal(lam_x0, solution.lam_x)
    by_key = dict(zip(new.constraint_keys(), lam_g0))
    assert [by_key[k] for k in old.constraint_keys()] == list(lam_g)  # every old row keeps its own
    added = [k for k in new.constraint_keys() if k not in set(old.constraint_keys())]
    assert len(added) == 1 and by_key[added[0]] == 0.0 and added[0][0] == ("path", head[2].names[row])


def test_a_round_that_violates_rows_also_imposes_the_rows_near_binding_at_its_plan():
    q = ca.SX.sym("q", 1)
    function = ca.Function("d", [q], [ca.vertcat(q, 1 - q, 10 + q)])
    constraint = PathConstraint(function, ["a", "b", "c"], 0.0, active=np.zeros((3, 9), bool))
    Q = np.linspace(-0.01, 0.5, 9)[None, :]  # row a violated at node 0; b near binding nowhere
    missing = lazy.missing_rows(constraint, constraint.values(Q), np.ones((3, 9), bool))
    assert missing[0, 0] and missing.sum() == 1
    plain = lazy.with_rows(constraint, missing, 1).active
    near = lazy.with_rows(constraint, missing, 1, values=constraint.values(Q)).active
    assert plain.sum() == lazy.NEIGHBOURS + 1
    within = Q[0] < lazy.ACTIVATION_M  # row a within the activation distance at these nodes
    assert near[0].sum() >= within.sum() and not near[2].any()
    assert (near | plain).sum() == near.sum()


def test_a_round_deep_through_the_body_restarts_without_the_rows_near_its_plan():
    """The round after a plan that went deeper than RESTART_DEPTH_M through a missed row starts
    from the first warm start again: it gets the violated rows (and neighbours) but not the rows
    near binding at the abandoned plan; a shallow miss continues from the plan, and then the
    rows near binding there are added too."""
    q = ca.SX.sym("q", 1)
    function = ca.Function("d", [q], [ca.vertcat(q, q + 0.01, 10 + q)])
    constraint = PathConstraint(function, ["a", "b", "c"], 0.0, active=np.zeros((3, 12), bool))
    allowed = np.ones((3, 12), bool)
    for depth, restarts in ((2 * lazy.RESTART_DEPTH_M, True), (0.5 * lazy.RESTART_DEPTH_M, False)):
        Q = np.full((1, 12), 1.0)
        Q[0, 0] = -depth  # a violated at node 0 (b too when deeper than 1 cm); c never near
        Q[0, 6] = 0.02  # a and b near binding at node 6, not violated
        missing = lazy.missing_rows(constraint, constraint.values(Q), allowed)
        nearby = function(ca.DM(Q)).full() < lazy.ACTIVATION_M
        nxt, restart = lazy.next_round(constraint, constraint.values(Q), missing, 1, allowed)
        assert restart == restarts
        assert (nxt.active == lazy.dilate(missing if restarts else missing | nearby)).all()
        assert bool(nxt.active[:2, 6].all()) == (not restarts)  # the rows near binding at the plan: unless restarting
        assert not nxt.active[2].any()
    assert lazy.next_round(constraint, constraint.values(Q), missing, lazy.MAX_ROUNDS, allowed)[0].active.all()  # then every row


def test_a_plan_between_the_restart_and_race_depths_gives_both_rounds_when_racing():
    """Shallower than RESTART_DEPTH_M: continue; between it and RACE_DEPTH_M, with ``race``, the
    restart (first: it wins ties) and the continuation, whose rows are next_round's for each;
    deeper, or without ``race``, the restart alone."""
    q = ca.SX.sym("q", 1)
    function = ca.Function("d", [q], [ca.vertcat(q, 10 + q)])
    constraint = PathConstraint(function, ["a", "c"], 0.0, active=np.zeros((2, 12), bool))
    allowed = np.ones((2, 12), bool)
    between = (lazy.RESTART_DEPTH_M + lazy.RACE_DEPTH_M) / 2
    for depth, racing, expected in ((0.5 * lazy.RESTART_DEPTH_M, True, [False]), (between, True, [True, False]),
                                    (between, False, [True]), (2 * lazy.RACE_DEPTH_M, True, [True])):
        Q = np.full((1, 12), 1.0)
        Q[0, 0], Q[0, 6] = -depth, 0.02  # row a violated at node 0, near binding at node 6
        values = constraint.values(Q)
        missing = lazy.missing_rows(constraint, values, allowed)
        rounds = lazy.next_rounds(constraint, values, missing, 1, allowed, race=racing)
        assert [restart for _, restart in rounds] == expected, (depth, racing)
        for rows, restart in rounds:  # the rows near binding at the plan only when continuing from it
            assert bool(rows.active[0, 6]) == (not restart)
            assert rows.active[0, 0] and not rows.active[1].any()


def test_joint_ranges_are_imposed_from_the_start_and_a_deep_round_is_measured():
    """Rows named ``range:`` (body.proxies' joint ranges, linear and cheap) are imposed at every
    node however far from binding; ``deepest`` is the worst gap of the rows a round missed (what
    decides a restart from the first warm start instead of that round's plan)."""
    q = ca.SX.sym("q", 2)
    function = ca.Function("g", [q], [ca.vertcat(q[0], q[1])])
    constraint = PathConstraint(function, ["hat_brim/torso", "range:joint:lower"], 0.0)
    Q = np.array([[1.0, 1.0, 1.0, -0.5], [1.0, 1.0, 1.0, 1.0]])  # rows x nodes: far from binding but the last
    allowed = np.ones((2, 4), bool)
    first = lazy.initial_rows(constraint, Q, allowed)
    assert first.active[1].all()  # the range everywhere
    assert first.active[0].tolist() == [False, True, True, True]  # the clearance near binding (+2 neighbours)
    missing = np.zeros((2, 4), bool)
    missing[0, 3] = True
    assert lazy.deepest(first, first.values(Q), missing) == pytest.approx(0.5)
    assert lazy.deepest(first, first.values(Q), np.zeros((2, 4), bool)) == 0.0


def test_a_row_whose_window_starts_later_is_forced_one_that_ends_early_is_lazy():
    """The descent's rows (window from 0.7 on) are imposed at every node of their window from the
    start; with ``lazy_windows`` (the body's rows) a clearance row switched off before the end
    (the hat clear of the head until the descent) is imposed only where it is near binding,
    inside its window."""
    q = ca.SX.sym("q", 1)
    function = ca.Function("g", [q], [ca.vertcat(q[0], q[0], q[0])])
    constraint = PathConstraint(function, ["hat_crown/head", "descent/x+", "hat_brim/torso"], 0.0,
                                windows=((0.0, 0.5), (0.7, 1.0), (0.0, 1.0)), lazy_windows=True)
    times = np.linspace(0.0, 1.0, 11)
    Q = np.full((1, 11), 1.0)  # far from binding everywhere but at t = 0.2
    Q[0, 2] = 0.01
    allowed = constraint.allowed(times)
    first = lazy.initial_rows(constraint, Q, allowed)
    assert constraint.windowed.tolist() == [False, True, False]
    assert np.flatnonzero(first.active[0]).tolist() == [0, 1, 2, 3, 4]  # near t = 0.2 (+2), within [0, 0.5]
    assert np.flatnonzero(first.active[1]).tolist() == [7, 8, 9, 10]  # the descent: all of its window
    assert np.flatnonzero(first.active[2]).tolist() == [0, 1, 2, 3, 4]
    # the planar scenes' rule: every row with a window imposed all through it
    forced = lazy.initial_rows(replace(constraint, lazy_windows=False), Q, allowed)
    assert np.flatnonzero(forced.active[0]).tolist() == [0, 1, 2, 3, 4, 5] and (forced.active[1] == first.active[1]).all()


def test_the_rows_imposed_at_a_node_are_the_whole_functions_rows():
    """``RowSubsets``: a node's imposed rows, built from a Function of only those rows, equal the
    same rows of the whole path function (values and Jacobian) at random configurations."""
    from hatopt.planners.collocation import RowSubsets

    q = ca.SX.sym("q", 3)
    whole = ca.Function("g", [q], [ca.vertcat(ca.sin(q[0]) * q[1], q[2] ** 2, ca.cos(q[1] + q[2]), q[0] * q[2])])
    subsets = RowSubsets(whole)
    y = ca.SX.sym("y", 3)
    rng = np.random.default_rng(3)
    for rows in [(0,), (1, 3), (0, 2, 3), (0, 1, 2, 3)]:
        part = subsets(rows)(y)
        check = ca.Function("c", [y], [part, ca.jacobian(part, y), whole(y)[list(rows)], ca.jacobian(whole(y)[list(rows)], y)])
        for _ in range(3):
            a, J, b, K = (np.asarray(v) for v in check(rng.normal(size=3)))
            assert np.array_equal(a, b) and np.array_equal(J, K)
    assert subsets((1, 3)) is subsets((1, 3))  # built once per subset
