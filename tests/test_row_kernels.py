"""The body's capsule rows as compiled kernels (``planners.row_kernels``).

References: the rows of ``body.proxies.clearance_function`` (the symbolic rows the optimiser
imposes) at random configurations, and CasADi's own Jacobian and Hessian of the same rows written
as one SX expression of a made-up NLP vector; on Talos's hat problem, the derivatives Ipopt gets
with and without the kernels (slow).
"""

from __future__ import annotations

from dataclasses import replace

import casadi as ca
import numpy as np
import pytest

from hatopt.body.collision import body_collision
from hatopt.body.proxies import clearance_function, clearance_kernels, fit_proxies
from hatopt.planners import row_kernels
from hatopt.planners.row_kernels import KernelRows, RowKernels, block_diagonal

TALOS_ARM = [f"arm_left_{i}_joint" for i in range(1, 8)]


@pytest.fixture(scope="module")
def talos_arm():
    proxies = fit_proxies(body_collision("talos", TALOS_ARM))
    function, _ = clearance_function(proxies)
    return proxies, function, clearance_kernels(proxies)


def test_kernels_are_the_clearance_functions_capsule_rows(talos_arm):
    proxies, function, kernels = talos_arm
    model = proxies.collision.model
    assert kernels.rows == len(proxies.pairs) > 100
    assert 5 <= len(kernels.functions) < kernels.rows  # a few kinds, each shared by many pairs
    rng = np.random.default_rng(2)
    for q in rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (4, model.nq)):
        rows = np.asarray(function(q)).ravel()[: kernels.rows]
        by_kernel = [float(kernels.functions[k](q, kernels.params[:, r])) for r, k in enumerate(kernels.kind)]
        assert np.allclose(by_kernel, rows, rtol=0, atol=1e-12)
        assert rows.min() < 0.05 < rows.max()  # near and far pairs both checked


def _made_up_nlp(kernels, function, nodes=4, padding=3, seed=0, used=None):
    """x = [q_0, pad, q_1, pad, ...]; instances (row, node) drawn at random (at the ``used``
    nodes only, if given), sorted by row as a transcription imposes them; the reference: the
    same rows as one SX vector of x."""
    rng = np.random.default_rng(seed)
    nq = kernels.functions[0].size1_in(0)
    per_node = nq + padding
    x = ca.SX.sym("x", per_node * nodes)
    at_nodes = rng.integers(0, nodes, 60) if used is None else rng.choice(used, 60)
    pairs = sorted({(int(r), int(k)) for r, k in zip(rng.integers(0, kernels.rows, 60), at_nodes)})
    rows, at = (np.array(v, int) for v in zip(*pairs))
    expression = ca.vertcat(*[function(x[k * per_node : k * per_node + nq])[int(r)] for r, k in zip(rows, at)])
    return x, expression, KernelRows(kernels, rows, at, np.arange(nodes) * per_node, compile=False), rng


@pytest.mark.parametrize("compiled", [False, True])
def test_kernel_rows_derivatives_are_casadis_of_the_same_rows(talos_arm, compiled):
    proxies, function, kernels = talos_arm
    if compiled:  # two kinds only: the same C path at a fraction of the compile time
        keep = np.flatnonzero(kernels.kind < 2)
        kernels = RowKernels(kernels.functions[:2], kernels.kind[keep], kernels.params[:, keep])
        function = ca.Function("two_kinds", [q := ca.SX.sym("q", proxies.collision.model.nq)],
                               [ca.vertcat(*[ca.vertsplit(function(q))[int(r)] for r in keep])])
    x, expression, rows, rng = _made_up_nlp(kernels, function)
    rows = replace(rows, compile=compiled)
    assert len(set(rows.nodes)) > 1 and len(set(rows.kernels.kind[rows.rows])) > 1
    _, _, record = row_kernels.kernel_derivatives(rows.kernels, compiled)
    assert (record["library"] is not None) == compiled
    _assert_derivatives_match(proxies, x, expression, rows, rng)


def test_nodes_without_kernel_rows_get_no_curvature(talos_arm):
    """A lazy round may impose kernel rows at some nodes only (rows near binding at the plan's
    end, say): the other nodes' blocks of the Hessian are zeros, not an assembly error (it was
    'Mismatching nonzero count' when a refined mesh started from a plan with few rows near)."""
    proxies, function, kernels = talos_arm
    x, expression, rows, rng = _made_up_nlp(kernels, function, nodes=5, used=[1, 3], seed=4)
    assert set(rows.nodes) == {1, 3}
    _assert_derivatives_match(proxies, x, expression, rows, rng)


def _assert_derivatives_match(proxies, x, expression, rows, rng):
    """The Jacobian and Hessian of the kernel rows equal CasADi's of ``expression``, at random q."""
    lam = ca.SX.sym("lam", rows.size)
    X, LAM = ca.MX.sym("x", x.shape[0]), ca.MX.sym("lam", rows.size)
    ours = ca.Function("ours", [X, LAM], list(rows.jacobian_and_hessian(X, LAM)))
    reference = ca.Function("reference", [x, lam], [ca.jacobian(expression, x),
                                                     ca.triu(ca.hessian(ca.dot(lam, expression), x)[0])])
    model = proxies.collision.model
    for _ in range(3):
        q = rng.uniform(model.lowerPositionLimit, model.upperPositionLimit, (x.shape[0] // model.nq + 1, model.nq))
        xv, lv = rng.normal(0, 1, x.shape[0]), rng.normal(0, 1, rows.size)
        for k in range(len(rows.q_offsets)):
            xv[rows.q_offsets[k] : rows.q_offsets[k] + model.nq] = q[k]
        jac, hess = (np.array(m.full()) for m in ours(xv, lv))
        jac_ref, hess_ref = (np.array(m.full()) for m in reference(xv, lv))
        assert np.abs(hess_ref).max() > 1e-3  # curvature there to compare
        assert np.allclose(jac, jac_ref, rtol=1e-10, atol=1e-12)
        assert np.allclose(hess, hess_ref, rtol=1e-10, atol=1e-11)


def test_block_diagonal_refuses_overlapping_blocks():
    block = ca.Sparsity.dense(3, 3)
    assert block_diagonal(block, np.array([0, 3]), np.array([0, 3]), 6, 6).nnz() == 18
    with pytest.raises(ValueError, match="overlap"):
        block_diagonal(block, np.array([0, 2]), np.array([0, 2]), 6, 6)


def _lazy_round(name: str, intervals: int, share: float, seed: int):
    """``problems/NAME.yaml`` on ``intervals`` intervals with ``share`` of its allowed path rows
    imposed at random (as a lazy round would): (transcription, constraint, its kernel rows, rng)."""
    from hatopt.checks.diagnose import precheck
    from hatopt.pipeline import baseline_duration, path_constraint
    from hatopt.planners.baseline import plan_baseline
    from hatopt.planners.collocation import Transcription
    from hatopt.planners.schemes import make_scheme
    from hatopt.problem import Discretisation as Mesh, load_problem
    from hatopt.task import resolve

    from conftest import ROOT

    problem = load_problem(ROOT / "problems" / f"{name}.yaml").model_copy(update={
        "transcription": Mesh(intervals=intervals, method="hermite-simpson"), "refine": None, "multistart": None})
    task = resolve(problem)
    goal = precheck(task)
    warm = plan_baseline(task, goal, baseline_duration(task, goal)[0]).trajectory
    constraint = path_constraint(task)
    scheme, fractions = make_scheme("hermite-simpson"), np.full(intervals, 1 / intervals)
    allowed = constraint.allowed(Transcription(task, scheme, fractions, warm).node_times(1.0))
    rng = np.random.default_rng(seed)
    constraint = replace(constraint, active=allowed & (rng.random(allowed.shape) < share))
    nlp = Transcription(task, scheme, fractions, warm, path_constraint=constraint)
    # the same round with the kernel rows' values left to the kernels (as Ipopt's rounds are built)
    deferred = Transcription(task, scheme, fractions, warm, path_constraint=constraint, kernel_values=True)
    return nlp, constraint, nlp.kernel_rows(), rng, deferred


def _assert_split_derivatives_are_the_symbolic_ones(nlp, kernels, rng, deferred):
    """Ipopt's jac_g and hess_lag with ``kernels`` equal those differentiated symbolically, value
    for value at perturbed iterates, and the Jacobian's structure too (structural zeros left out:
    MUMPS sees the same KKT pattern; a denser one took hat_3r_min_time to the iteration cap). The
    ``deferred`` transcription (kernel rows as placeholders, their values from the kernels) gives
    the same constraint values, Jacobian and Hessian, and its expressions really lack those rows."""
    from hatopt.planners.backends import _derivatives

    x, p = nlp.variables(), nlp.parameters()
    g, _, _ = nlp.constraints()
    nodes = nlp.inverse_dynamics_rows()
    ours = _derivatives(x, p, nlp.objective, g, nlp.first_path_row, nodes, kernels)
    symbolic = _derivatives(x, p, nlp.objective, g, nlp.first_path_row, nodes, None)
    assert deferred.kernel_values and not nlp.kernel_values
    xd, g_placeholders = deferred.variables(), deferred.constraints()[0]
    left_out = _derivatives(xd, deferred.parameters(), deferred.objective, g_placeholders, deferred.first_path_row,
                            deferred.inverse_dynamics_rows(), deferred.kernel_rows(), kernel_values=True)
    kernel_slice = slice(nlp.first_path_row, nlp.first_path_row + kernels.size)
    for _ in range(2):
        xv = nlp.initial_guess() + rng.normal(0, 0.1, x.shape[0])
        pv, lf, lg = nlp.parameter_values(), rng.normal(), rng.normal(0, 1, g.shape[0])
        jac, jac_ref = (d["jac_g"](xv, pv)[1] for d in (ours, symbolic))
        assert jac.sparsity() == jac_ref.sparsity()
        jac, jac_ref = np.array(jac.full()), np.array(jac_ref.full())
        hess, hess_ref = (np.array(d["hess_lag"](xv, pv, lf, lg).full()) for d in (ours, symbolic))
        assert np.abs(jac_ref[nlp.first_path_row :]).max() > 0.1  # the path rows compared, not only zeros
        assert np.allclose(jac, jac_ref, rtol=1e-10, atol=1e-12)
        assert np.abs(hess_ref).max() > 1.0 and np.allclose(hess, hess_ref, rtol=1e-10, atol=1e-11)
        g_ref = np.array(ca.Function("g", [x, p], [g])(xv, pv)).ravel()
        g_ours, jac_ours = left_out["jac_g"](xv, pv)
        placeholders = np.array(ca.Function("g", [xd, deferred.parameters()], [g_placeholders])(xv, pv))[kernel_slice]
        assert np.all(placeholders == 0.0) and np.abs(g_ref[kernel_slice]).min() > 0  # the kernels fill them in
        assert np.allclose(np.array(g_ours).ravel(), g_ref, rtol=1e-12, atol=1e-13)
        problem = left_out["problem"]  # the g that Ipopt evaluates alone (nlp_g)
        g_alone = ca.Function("nlp_g", [problem["x"], problem["p"]], [problem["g"]])(xv, pv)
        assert np.allclose(np.array(g_alone).ravel(), g_ref, rtol=1e-12, atol=1e-13)
        assert np.allclose(np.array(jac_ours.full()), jac_ref, rtol=1e-10, atol=1e-12)
        assert np.allclose(np.array(left_out["hess_lag"](xv, pv, lf, lg).full()), hess_ref, rtol=1e-10, atol=1e-11)


@pytest.mark.slow
def test_talos_hat_derivatives_with_kernels_are_the_symbolic_ones():
    """Talos's hat problem on 4 intervals, 5 % of its clearance rows imposed at random: the
    capsule kernels give the symbolic derivatives (the descent rows stay symbolic)."""
    nlp, constraint, kernels, rng, deferred = _lazy_round("talos_hat", 4, 0.05, 1)
    assert kernels is not None and 500 < kernels.size < int(constraint.active.sum())
    _assert_split_derivatives_are_the_symbolic_ones(nlp, kernels, rng, deferred)


def test_planar_scene_rows_are_kernels_with_the_symbolic_derivatives():
    """hat_3r on 6 intervals, a third of its clearance and descent rows imposed at random: every
    imposed path row is a kernel (``planners.planar_kernels``: the clearance rows by kind,
    compiled; the descent's row by row, interpreted), with the symbolic derivatives."""
    nlp, constraint, kernels, rng, deferred = _lazy_round("hat_3r", 6, 0.33, 3)
    assert constraint.kernels.rows == len(constraint.names)
    assert kernels is not None and kernels.size == int(constraint.active.sum()) > 50
    worth = constraint.kernels.compiled_kinds()
    descent = [name.startswith("descent/") for name in constraint.names]
    assert [worth[k] for k in constraint.kernels.kind] == [not d for d in descent]
    _assert_split_derivatives_are_the_symbolic_ones(nlp, kernels, rng, deferred)
    from hatopt.planners.compiled import find_compiler

    _, _, record = row_kernels.kernel_derivatives(constraint.kernels)
    assert (record["library"] is not None) == (find_compiler() is not None), record  # compiled where it can be


def test_a_round_without_kernel_rows_leaves_nothing_out_and_solves():
    """Kernel values asked for, but no kernel row imposed (a lazy round far from every obstacle):
    nothing is left to the kernels, and the solve, which then has no kernel rows, runs (it raised
    before: the hypothesis search of tests/test_whole_problems.py found it)."""
    from hatopt.planners.backends import solve_nlp

    _, constraint, kernels, _, deferred = _lazy_round("hat_3r", 4, 0.0, 1)
    assert not constraint.active.any() and kernels is None and not deferred.kernel_values
    assert solve_nlp(deferred, "ipopt", 3, {"mu_strategy": "adaptive"}).iterations == 3  # (no monotone retry)


def test_kernel_rows_identity_tells_their_rows_and_nodes_apart():
    """The kept solver's key for transcriptions that leave their kernel rows to the kernels
    (backends._cached_solver): the same count of rows at other nodes, or other rows, is another NLP."""
    _, constraint, kernels, _, _ = _lazy_round("hat_3r", 6, 0.33, 3)
    moved = replace(kernels, nodes=np.roll(kernels.nodes, 1))
    swapped = replace(kernels, rows=np.roll(kernels.rows, 1))
    assert len({kernels.identity(), moved.identity(), swapped.identity()}) == 3
    assert replace(kernels).identity() == kernels.identity()


def test_a_solve_that_cannot_evaluate_left_out_rows_refuses():
    """A transcription that left its kernel rows to the kernels, given to a solve without the
    split derivatives (a limited-memory Hessian here), raises instead of solving with zeros there."""
    from hatopt.planners.backends import solve_nlp

    _, _, _, _, deferred = _lazy_round("hat_3r", 6, 0.33, 3)
    with pytest.raises(ValueError, match="kernel rows' values"):
        solve_nlp(deferred, "ipopt", 3, {"hessian_approximation": "limited-memory"})
