"""The fast paths give the plain path's answer: Fatrop on the stagewise layout, compiled code.

The plain path is Ipopt on the plain layout with CasADi's interpreted SX functions. Every
other path solves the same NLP (the stagewise layout only duplicates each interval's right
knot, tied to the next stage's state by the gap-closing constraint), so the optimum must be
the same within the solvers' tolerance (tol 1e-8), and the plan must pass the same
independent verification.
"""

from __future__ import annotations

import json

import casadi as ca
import numpy as np
import pytest

from conftest import ROOT, run_cli, solved
from hatopt.planners import compiled
from hatopt.planners import backends as solvers
from hatopt.planners.baseline import plan_baseline
from hatopt.planners.collocation import Transcription
from hatopt.checks.diagnose import precheck
from hatopt.pipeline import baseline_duration
from hatopt.planners.layouts import LAYOUTS
from hatopt.problem import Discretisation as Mesh, Objective, Solver, load_problem
from hatopt.task import resolve
from hatopt.planners.schemes import make_scheme
from hatopt.planners.backends import solve_nlp

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"
# Backends are compared on one NLP (no refinement: each backend would refine its own way) that
# is well conditioned: with a jerk term. Without it, minimum time is singular along the arcs
# where no limit is active, and Fatrop needs ~3000 iterations where Ipopt needs 28
# (docs/objective.md); fixed-duration plans agree to 8e-6 without it.
SAME_NLP = {"objective": Objective(jerk=1e-4), "refine": None}


def _knot_gap(a, b) -> float:
    """Largest difference of q, v, tau between two plans, sampled at a's knots."""
    x, y = a.sample(a.knots), b.sample(a.knots)
    return max(float(np.max(np.abs(x[key] - y[key]))) for key in ("q", "v", "tau"))


def test_fatrop_finds_ipopts_optimum_on_the_hat_problem():
    hat_3r = solved(HAT, **SAME_NLP)
    fast = solved(HAT, solver=Solver(backend="fatrop"), **SAME_NLP)
    assert fast.result.success and fast.verdict.feasible, fast.verdict.violations
    assert fast.result.objective == pytest.approx(hat_3r.result.objective, rel=1e-5)
    assert _knot_gap(fast.result.trajectory, hat_3r.result.trajectory) < 1e-3


@pytest.mark.parametrize("method,degree", [("trapezoidal", 3), ("radau", 3)])
def test_fatrop_solves_every_scheme_to_the_same_optimum(method, degree):
    mesh = Mesh(method=method, degree=degree, intervals=20)
    plain = solved(HAT, transcription=mesh, **SAME_NLP)
    fast = solved(HAT, transcription=mesh, solver=Solver(backend="fatrop"), **SAME_NLP)
    assert plain.result.success and fast.result.success
    assert fast.result.objective == pytest.approx(plain.result.objective, rel=1e-5)
    # the same plan, so the verifier finds the same accuracy (trapezoidal at 20 intervals fails it alike)
    assert fast.verdict.feasible == plain.verdict.feasible
    assert fast.verdict.max_interval_defect_v_rad_s == pytest.approx(plain.verdict.max_interval_defect_v_rad_s, rel=1e-3)


def test_fatrop_minimum_time_matches_ipopt():
    mesh = Mesh(intervals=30)
    path = ROOT / "problems" / "hat_3r_min_time.yaml"
    objective = Objective(jerk=1e-4, free_time_regulariser=0.1)  # well conditioned, see SAME_NLP
    plain = solved(path, transcription=mesh, objective=objective, refine=None)
    fast = solved(path, transcription=mesh, solver=Solver(backend="fatrop"), objective=objective, refine=None)
    assert plain.result.success and fast.result.success
    assert fast.result.duration_s == pytest.approx(plain.result.duration_s, rel=1e-5)


def _nlp(stagewise: bool, intervals: int = 10, goal=None, duration=None):
    problem = load_problem(HAT).model_copy(update={"transcription": Mesh(intervals=intervals)})
    if goal is not None:
        problem = problem.model_copy(update={"goal": problem.goal.model_copy(update={"position_m": goal}),
                                             "duration_s": duration})
    task = resolve(problem)
    goal = precheck(task)
    baseline = plan_baseline(task, goal, baseline_duration(task, goal)[0])
    scheme = make_scheme("hermite-simpson")
    return Transcription(task, scheme, np.full(intervals, 1 / intervals), baseline.trajectory,
                         layout=LAYOUTS["stagewise" if stagewise else "plain"])


def test_the_stagewise_layout_is_the_same_nlp():
    plain, stagewise = _nlp(False), _nlp(True)
    # the same warm start gives the same plan and the same cost terms
    assert _knot_gap(plain.trajectory(plain.initial_guess()), stagewise.trajectory(stagewise.initial_guess())) < 1e-12
    assert stagewise.scales == pytest.approx(plain.scales, rel=1e-12)
    a, b = solve_nlp(plain, "ipopt", 200, {}), solve_nlp(stagewise, "ipopt", 200, {})
    assert a.success and b.success
    assert b.objective == pytest.approx(a.objective, rel=1e-7)
    form = stagewise.stage_form()
    sizes = form.structure
    assert sizes["N"] == 10 and sizes["nx"] == [12] * 11 and sizes["nu"] == [24] * 10 + [0]  # (q, v, a, tau)
    # every constraint row is in exactly one stage: gap-closing rows plus the stages' own rows
    assert sum(sizes["ng"]) + sum(sizes["nx"][1:]) == form.g.shape[0]
    # constraint values come back in block order, so violations are reported as on the plain path
    x = stagewise.initial_guess() + np.random.default_rng(0).normal(0, 0.01, stagewise.initial_guess().shape)
    p = stagewise.parameter_values()
    in_blocks = np.array(ca.Function("g", [stagewise.variables(), stagewise.parameters()],
                                     [stagewise.constraints()[0]])(x, p)).ravel()
    in_stages = np.array(ca.Function("g", [stagewise.variables(), stagewise.parameters()], [form.g])(x, p)).ravel()
    assert np.array_equal(form.block_values(in_stages), in_blocks)


@pytest.mark.parametrize("backend", ["ipopt", "fatrop"])
def test_compiled_code_is_cached_and_gives_the_same_optimum(tmp_path, monkeypatch, backend):
    monkeypatch.setenv("HATOPT_CACHE_DIR", str(tmp_path))
    nlp = _nlp(backend == "fatrop", intervals=3)
    plain = solve_nlp(nlp, backend, 200, {})
    solvers.forget_solvers()
    first = solve_nlp(nlp, backend, 200, {}, compile=True)
    assert first.compiled["compiled_now"] and "note" not in first.compiled
    library = tmp_path / first.compiled["library"].split("/")[-1]
    assert library.exists()  # and nothing half-written left behind (the plain path's node library aside)
    assert [p for p in tmp_path.iterdir() if not p.name.startswith("node_")] == [library]
    solvers.forget_solvers()  # as a new process: only the disk cache is left
    second = solve_nlp(nlp, backend, 200, {}, compile=True)
    assert not second.compiled["compiled_now"] and second.compiled["library"] == first.compiled["library"]
    for run in (first, second):
        assert run.success and run.iterations == plain.iterations
        assert run.objective == pytest.approx(plain.objective, rel=1e-10)
        assert np.allclose(run.x, plain.x, atol=1e-9)


def test_a_machine_without_a_c_compiler_still_solves_with_a_note(tmp_path, monkeypatch):
    solvers.forget_solvers()
    monkeypatch.setenv("HATOPT_CACHE_DIR", str(tmp_path))
    monkeypatch.setenv("CC", "no-such-compiler-hatopt")
    nlp = _nlp(False, intervals=3)
    run = solve_nlp(nlp, "ipopt", 200, {}, compile=True)
    assert run.success and run.compiled["library"] is None
    assert "no C compiler" in run.compiled["note"]
    assert not any(tmp_path.iterdir())


def _key(nlp) -> str:
    return compiled.library_key("ipopt", {"x": nlp.variables(), "p": nlp.parameters(), "f": nlp.objective,
                                          "g": nlp.constraints()[0]}, {})


def test_a_different_mesh_gets_a_different_library_but_not_a_different_goal():
    assert _key(_nlp(False, 3)) != _key(_nlp(False, 4))
    assert _key(_nlp(False, 3)) == _key(_nlp(False, 3))
    moved = _nlp(False, 3, goal=(0.05, 0.45), duration=2.5)
    assert _key(moved) == _key(_nlp(False, 3))  # problem data are parameters, not code


def test_variants_of_a_problem_share_one_solver_and_get_the_fresh_answer(monkeypatch):
    """A sweep: after the first variant no solver (and none of its derivatives) is built again,
    and every variant gets exactly what a fresh solver gives it."""
    variants = [dict(goal=(0.0, 0.5), duration=2.0), dict(goal=(0.05, 0.45), duration=2.5),
                dict(goal=(-0.05, 0.5), duration=1.8)]
    solvers.forget_solvers()
    built, nlpsol = [], solvers.ca.nlpsol
    monkeypatch.setattr(solvers.ca, "nlpsol", lambda *args, **kw: built.append(args[0]) or nlpsol(*args, **kw))
    shared = [solve_nlp(_nlp(False, 20, **v), "ipopt", 300, {}) for v in variants]
    monkeypatch.setattr(solvers.ca, "nlpsol", nlpsol)
    assert len(solvers._SOLVERS) == 1 and len(built) == 1
    for variant, run in zip(variants, shared):
        solvers.forget_solvers()
        fresh = solve_nlp(_nlp(False, 20, **variant), "ipopt", 300, {})
        assert run.success and run.iterations == fresh.iterations
        assert np.array_equal(run.x, fresh.x)


def test_a_kept_solver_serves_only_the_same_nlp_not_another_of_the_same_size():
    """The kept solvers are found by sizes, options and instruction count first; two NLPs alike in
    all of those but a constant are told apart by the exact hash, and each solves to its own optimum."""
    solvers.forget_solvers()
    x, p = ca.SX.sym("x", 2), ca.SX.sym("p", 1)
    options = {"ipopt": {"print_level": 0, "sb": "yes"}, "print_time": False}

    def problem(c):
        return {"x": x, "p": p, "f": ca.sumsqr(x - c), "g": x[0] + p}

    first = solvers._cached_solver("ipopt", problem(1.0), options, False)[0]
    other = solvers._cached_solver("ipopt", problem(2.0), options, False)[0]
    kept = list(solvers._SOLVERS.values())
    assert len(kept) == 2 and kept[0].cheap == kept[1].cheap  # only the exact key tells them apart
    assert solvers._cached_solver("ipopt", problem(1.0), options, False)[0] is first
    assert other is not first
    for solver, c in ((first, 1.0), (other, 2.0)):
        solution = solver(x0=[0, 0], p=[0.5], lbg=-10, ubg=10)
        assert np.allclose(np.array(solution["x"]).ravel(), [c, c], atol=1e-7)


def test_cli_backend_option_solves_with_fatrop(tmp_path):
    result = run_cli("solve", HAT, "--backend", "fatrop", "--no-plots", "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    report = json.loads((tmp_path / "tutorial_bare_arm" / "report.json").read_text())
    entry = report["planners"]["collocation"]
    assert entry["solver_backend"] == "fatrop" and entry["solver_status"] == "SOLVER_RET_SUCCESS"
    assert entry["feasible"]


def test_the_iteration_callback_gets_the_iterates_objective_and_violation():
    """A three-argument callback gets (k, objective, largest violation); the last iterate's are the
    solution's, the violation measured here from the constraint values and bounds independently."""
    nlp = _nlp(False)
    seen = []
    solution = solve_nlp(nlp, "ipopt", 200, {}, lambda k, objective, violation: seen.append((k, objective, violation)))
    assert solution.success and [k for k, _, _ in seen] == list(range(1, len(seen) + 1))
    assert seen[-1][1] == pytest.approx(solution.objective, rel=1e-12)
    g, lbg, ubg = nlp.constraints()
    g_value = np.array(ca.Function("g", [nlp.variables(), nlp.parameters()], [g])(
        solution.x, nlp.parameter_values())).ravel()
    worst = max(np.max(np.maximum(np.asarray(lbg, float) - g_value, g_value - np.asarray(ubg, float))),
                np.max(np.maximum(np.asarray(nlp.lbx) - solution.x, solution.x - np.asarray(nlp.ubx))), 0.0)
    assert seen[-1][2] == pytest.approx(worst, abs=1e-12) and worst < 1e-6
    counted = []
    solve_nlp(nlp, "ipopt", 200, {}, counted.append)  # a one-argument callback still gets k alone
    assert counted == [k for k, _, _ in seen]


@pytest.mark.parametrize("backend", ["ipopt", "fatrop"])
def test_torques_as_variables_or_as_expressions_are_the_same_nlp(backend):
    """transcription.torques: the inverse-dynamics rows (variables) or RNEA substituted
    (expressions) give the same optimum on both layouts; only the variable count differs."""
    results = {}
    for torques in ("variables", "expressions"):
        problem = load_problem(HAT).model_copy(update={
            "transcription": Mesh(intervals=12, torques=torques), "refine": None, "multistart": None,
            "solver": Solver(backend=backend)})
        task = resolve(problem)
        goal = precheck(task)
        baseline = plan_baseline(task, goal, baseline_duration(task, goal)[0])
        nlp = Transcription(task, make_scheme("hermite-simpson"), np.full(12, 1 / 12), baseline.trajectory,
                            layout=LAYOUTS["stagewise" if backend == "fatrop" else "plain"])
        solution = solve_nlp(nlp, backend, 300, {})
        assert solution.success, (torques, solution.status)
        results[torques] = (nlp, solution)
    (lifted, a), (substituted, b) = results["variables"], results["expressions"]
    assert a.objective == pytest.approx(b.objective, rel=1e-6)
    assert _knot_gap(lifted.trajectory(a.x), substituted.trajectory(b.x)) < 1e-3  # rad, rad/s, N·m: solver tolerances
    n, nodes = 3, lifted.nodes
    assert lifted.variables().numel() - substituted.variables().numel() == n * (nodes if backend == "ipopt" else nodes + 12)


def test_torque_limits_are_bounds_on_the_torque_variables_and_bind_as_the_rows_do():
    """With torques as variables their limits at the nodes are the variables' bounds (no torque
    rows); on the harder variant (6 / 4 / 1.5 N·m, the quintic needs 8.3) they bind, and the
    optimum is the one the torque rows of the substituted form give."""
    from benchmarks.bench import hard_variant

    tau_max = np.array([6.0, 4.0, 1.5])
    results = {}
    for torques in ("variables", "expressions"):
        problem = hard_variant(load_problem(HAT)).model_copy(update={
            "transcription": Mesh(intervals=16, torques=torques), "refine": None, "multistart": None})
        task = resolve(problem)
        goal = precheck(task)
        baseline = plan_baseline(task, goal, baseline_duration(task, goal)[0])
        nlp = Transcription(task, make_scheme("hermite-simpson"), np.full(16, 1 / 16), baseline.trajectory)
        solution = solve_nlp(nlp, "ipopt", 500, {})
        assert solution.success, (torques, solution.status)
        tau = nlp.trajectory(solution.x).sample(nlp.node_times(problem.duration_s))["tau"]
        results[torques] = (nlp, solution, np.max(np.abs(tau), axis=0))
    (lifted, a, peak_a), (substituted, b, peak_b) = results["variables"], results["expressions"]
    names = [block.name for block in lifted.blocks]
    assert "torque" not in names and "torque" in [block.name for block in substituted.blocks]
    bounds = np.reshape(lifted.ubx, (-1, lifted.nodes), order="F")[9:12]
    assert np.array_equal(bounds, np.repeat(tau_max[:, None], lifted.nodes, axis=1))
    assert np.max(peak_a / tau_max) == pytest.approx(1.0, abs=1e-6)  # a torque limit binds
    assert np.all(peak_a <= tau_max * (1 + 1e-7)) and np.all(peak_b <= tau_max * (1 + 1e-7))
    assert a.objective == pytest.approx(b.objective, rel=1e-6)


def test_a_failed_solve_reports_torques_beyond_their_bounds():
    """The torque variables' limits are bounds: a point that breaks one is named like a row's
    violation, joint by joint, and a point within them is not."""
    nlp = _nlp(False, intervals=4)
    x = np.clip(np.asarray(nlp.initial_guess(), float), nlp.lbx, nlp.ubx)
    g = np.zeros(nlp.constraints()[0].shape[0])
    assert not [m for m in nlp.violations(g, 1e-6, x) if m.startswith("torque joint")]
    marked = np.zeros((nlp.per_node, nlp.nodes))
    marked[3 * nlp.n + 1, 2] = 1.0  # joint 2's torque at node 3
    where = nlp.arrange(marked, 0.0, 0.0) > 0.5
    x[where] = nlp.ubx[where] + 0.5
    broken = [m for m in nlp.violations(g, 1e-6, x) if m.startswith("torque joint")]
    assert broken == ["torque joint 2 beyond its limit at some nodes by up to 0.5 N·m"]


def test_a_failed_default_barrier_is_solved_again_with_the_monotone_one():
    """Ipopt's adaptive update (the default) ending at the iteration cap gets a second solve with
    the monotone one, from the same start; both attempts are counted and the solution says so.
    A file that chose a strategy gets exactly the one it chose."""
    nlp = _nlp(False, intervals=6)
    retried = solve_nlp(nlp, "ipopt", 3, {})
    assert not retried.success and retried.status == "Maximum_Iterations_Exceeded"
    assert retried.stats["retried_monotone"] == {"status": "Maximum_Iterations_Exceeded", "iterations": 3}
    assert retried.iterations == 6
    from hatopt.planners.collocation import solve_record

    # the plan's accounting counts both attempts: one exact Hessian per iteration of either
    assert solve_record(nlp, retried, 1, retried.solve_time_s)["split"]["calls"]["nlp_hess_l"] == 6
    chosen = solve_nlp(nlp, "ipopt", 3, {"mu_strategy": "adaptive"})
    assert "retried_monotone" not in chosen.stats and chosen.iterations == 3
    monotone = solve_nlp(nlp, "ipopt", 3, {"mu_strategy": "monotone"})
    assert np.allclose(retried.x, monotone.x, atol=1e-12)  # the second attempt is the monotone solve
    assert solve_nlp(nlp, "ipopt", 300, {}).stats.get("retried_monotone") is None  # a converged solve: once


def test_the_solver_builds_no_parameter_gradient_and_keeps_its_multipliers(monkeypatch):
    """nlpsol is told not to build nlp_grad (reverse-mode AD of the whole NLP, for the parameters'
    multipliers, which nothing reads: most of a planar solver's set-up); the solution and Ipopt's
    multipliers are those of a solver built with CasADi's defaults."""
    nlp = _nlp(False, intervals=10)
    solvers.forget_solvers()
    ours = solve_nlp(nlp, "ipopt", 300, {})
    solver = list(solvers._SOLVERS.values())[-1].solver
    assert not solver.has_function("nlp_grad")
    solvers.forget_solvers()
    monkeypatch.setattr(solvers, "NLPSOL_OPTIONS", {})
    default = solve_nlp(nlp, "ipopt", 300, {})
    assert list(solvers._SOLVERS.values())[-1].solver.has_function("nlp_grad")
    solvers.forget_solvers()
    assert ours.success and default.success and ours.iterations == default.iterations
    assert np.array_equal(ours.x, default.x)
    assert np.abs(default.lam_g).max() > 1e-3  # multipliers there to compare
    np.testing.assert_allclose(ours.lam_g, default.lam_g, rtol=0, atol=1e-12)
    np.testing.assert_allclose(ours.lam_x, default.lam_x, rtol=0, atol=1e-12)


def test_a_retried_solve_is_said_in_the_report(tmp_path):
    """The monotone retry of the last solve shows in report.json (optimum.retried_monotone) and in
    report.md, in words; a solve that needed none says nothing of it."""
    text = HAT.read_text().replace("  max_iter: 500", "  max_iter: 3").replace("name: tutorial_bare_arm", "name: capped")
    problem = tmp_path / "capped.yaml"
    problem.write_text(text + "\nmultistart: false\nrefine: false\n")
    result = run_cli("solve", problem, "--no-plots", "--out", tmp_path / "out")
    assert result.returncode != 0  # three iterations do not solve it: the verdict says so
    report = json.loads((tmp_path / "out" / "capped" / "report.json").read_text())
    assert report["optimum"]["retried_monotone"] == {"status": "Maximum_Iterations_Exceeded", "iterations": 3}
    markdown = (tmp_path / "out" / "capped" / "report.md").read_text()
    assert "ended at Maximum_Iterations_Exceeded after 3 iterations; it was solved again" in markdown
    shipped = json.loads((ROOT / "results" / "tutorial_bare_arm" / "report.json").read_text())
    assert "retried_monotone" not in shipped["optimum"]
