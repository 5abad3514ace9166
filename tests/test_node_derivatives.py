"""The inverse-dynamics rows differentiated node by node (``planners.node_derivatives``).

References: the Jacobian and the Hessian of the Lagrangian CasADi builds for the whole NLP at
once (the path before this one), the residual against Pinocchio's RNEA, and the optimum of the
same NLP solved with CasADi's own derivatives.
"""

from __future__ import annotations

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

from conftest import ROOT
from hatopt.checks.diagnose import precheck
from hatopt.pipeline import baseline_duration
from hatopt.planners import backends, node_derivatives
from hatopt.planners.backends import _derivatives, solve_nlp
from hatopt.planners.baseline import plan_baseline
from hatopt.planners.collocation import Transcription
from hatopt.planners.layouts import LAYOUTS
from hatopt.planners.schemes import make_scheme
from hatopt.problem import Discretisation as Mesh, load_problem
from hatopt.task import resolve

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"


def _nlp(intervals: int = 4, method: str = "hermite-simpson", problem_file=HAT):
    problem = load_problem(problem_file).model_copy(update={
        "transcription": Mesh(intervals=intervals, method=method), "refine": None, "multistart": None})
    task = resolve(problem)
    goal = precheck(task)
    baseline = plan_baseline(task, goal, baseline_duration(task, goal)[0])
    return task, Transcription(task, make_scheme(method), np.full(intervals, 1 / intervals), baseline.trajectory,
                               layout=LAYOUTS["plain"])


@pytest.mark.parametrize("method", ["hermite-simpson", "radau"])
def test_node_by_node_derivatives_are_casadis_whole_nlp_derivatives(method):
    task, nlp = _nlp(method=method)
    rows = nlp.inverse_dynamics_rows()
    assert rows is not None and rows.first_row == 0 and rows.rows == 3 * nlp.nodes
    x, p = nlp.variables(), nlp.parameters()
    g, _, _ = nlp.constraints()
    built = _derivatives(x, p, nlp.objective, g, None, rows)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g.shape[0])
    whole_jac = ca.Function("J", [x, p], [ca.jacobian(g, x)])
    whole_hess = ca.Function("H", [x, p, lam_f, lam_g], [ca.triu(ca.hessian(lam_f * nlp.objective + ca.dot(lam_g, g), x)[0])])
    rng = np.random.default_rng(3)
    for _ in range(3):
        xv = nlp.initial_guess() + rng.normal(0, 0.3, x.shape[0])
        pv, lf, lg = nlp.parameter_values(), rng.normal(), rng.normal(0, 1, g.shape[0])
        g_value, jac = built["jac_g"](xv, pv)
        assert np.allclose(np.array(jac.full()), np.array(whole_jac(xv, pv).full()), rtol=1e-12, atol=1e-10)
        hess = np.array(built["hess_lag"](xv, pv, lf, lg).full())
        reference = np.array(whole_hess(xv, pv, lf, lg).full())
        assert np.abs(hess).max() > 1.0  # the dynamics' curvature is in there
        assert np.allclose(hess, reference, rtol=1e-12, atol=1e-10)
    # the rows are tau - RNEA at each node, RNEA as Pinocchio computes it
    model, data = task.model, task.model.createData()
    W = np.asarray(xv[: nlp.per_node * nlp.nodes]).reshape(nlp.nodes, nlp.per_node)
    r = np.array(g_value).ravel()[: rows.rows].reshape(nlp.nodes, 3)
    for k in (0, nlp.nodes // 2, nlp.nodes - 1):
        q, v, a, tau = np.split(W[k], 4)
        assert r[k] == pytest.approx(tau - pin.rnea(model, data, q, v, a), abs=1e-10)


def test_minimum_time_with_node_derivatives_has_the_whole_nlp_hessian():
    """With a free duration T couples every interval; the node rows still hold only the dynamics."""
    _, nlp = _nlp(intervals=3, problem_file=ROOT / "problems" / "hat_3r_min_time.yaml")  # its head left out
    assert nlp.free_time
    rows = nlp.inverse_dynamics_rows()
    x, p = nlp.variables(), nlp.parameters()
    g, _, _ = nlp.constraints()
    built = _derivatives(x, p, nlp.objective, g, None, rows)
    lam_g = ca.SX.sym("lam_g", g.shape[0])
    whole = ca.Function("H", [x, p, lam_g], [ca.triu(ca.hessian(nlp.objective + ca.dot(lam_g, g), x)[0])])
    rng = np.random.default_rng(5)
    xv, lg = nlp.initial_guess() + rng.normal(0, 0.2, x.shape[0]), rng.normal(0, 1, g.shape[0])
    assert np.allclose(np.array(built["hess_lag"](xv, nlp.parameter_values(), 1.0, lg).full()),
                       np.array(whole(xv, nlp.parameter_values(), lg).full()), rtol=1e-12, atol=1e-10)


def test_the_same_optimum_with_and_without_node_derivatives(tmp_path, monkeypatch):
    monkeypatch.setenv("HATOPT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(node_derivatives, "_FUNCTIONS", {})  # as in a new process with an empty cache
    _, nlp = _nlp(intervals=20)
    backends.forget_solvers()
    monkeypatch.setattr(backends, "NODE_DERIVATIVES", False)
    whole = solve_nlp(nlp, "ipopt", 300, {})
    monkeypatch.setattr(backends, "NODE_DERIVATIVES", True)
    backends.forget_solvers()
    by_node = solve_nlp(nlp, "ipopt", 300, {})
    assert whole.success and by_node.success
    assert by_node.objective == pytest.approx(whole.objective, rel=1e-9)
    assert np.allclose(by_node.x, whole.x, atol=1e-7)
    assert whole.compiled is None
    record = by_node.compiled
    assert record["scope"] == "inverse dynamics per node" and "note" not in record
    assert [p.name for p in tmp_path.iterdir()] == [record["library"].split("/")[-1]]  # one library, nothing partial


def test_one_library_serves_every_mesh_and_scheme(tmp_path, monkeypatch):
    monkeypatch.setenv("HATOPT_CACHE_DIR", str(tmp_path))
    monkeypatch.setattr(node_derivatives, "_FUNCTIONS", {})  # as in a new process: only the disk cache
    libraries = set()
    for intervals, method in ((4, "hermite-simpson"), (9, "hermite-simpson"), (5, "trapezoidal")):
        _, nlp = _nlp(intervals=intervals, method=method)
        libraries.add(nlp.inverse_dynamics_rows().compiled["library"])
    assert len(libraries) == 1 and len(list(tmp_path.iterdir())) == 1


def test_without_a_compiler_the_node_functions_are_interpreted_and_say_so(tmp_path, monkeypatch):
    monkeypatch.setenv("HATOPT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-hatopt")
    monkeypatch.setattr(node_derivatives, "_FUNCTIONS", {})
    _, nlp = _nlp(intervals=6)
    backends.forget_solvers()
    run = solve_nlp(nlp, "ipopt", 300, {})
    assert run.success and run.compiled["library"] is None and "no C compiler" in run.compiled["note"]
    assert not any(tmp_path.iterdir())
    monkeypatch.setattr(backends, "NODE_DERIVATIVES", False)
    backends.forget_solvers()
    assert solve_nlp(nlp, "ipopt", 300, {}).objective == pytest.approx(run.objective, rel=1e-9)
