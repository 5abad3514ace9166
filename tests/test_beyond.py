"""Beyond the tutorial: every transcription agrees, minimum time, refinement, collision-free placement."""

from __future__ import annotations

import json

import numpy as np
import pytest

from conftest import ROOT, run_cli, solved
from hatopt.checks.diagnose import precheck
from hatopt.checks.geometry import min_clearance_along, required_clearance
from hatopt.pipeline import plan, solve_problem
from hatopt.problem import Discretisation as Transcription, Refine, load_problem
from hatopt.task import resolve

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"


def _variant(path=HAT, **updates):
    problem = load_problem(path)
    return problem.model_copy(update=updates)


def _solve(problem):
    task = resolve(problem)
    return plan(task, precheck(task))


def test_every_transcription_converges_to_the_same_optimal_effort():
    """rockit's practice: one problem, every scheme, refined meshes agree within their accuracy.

    A strongly smoothed hat_3r (jerk weight 0.1) has one smooth optimum, so the schemes must agree.
    """
    base = load_problem(HAT)
    objective = base.objective.model_copy(update={"jerk": 0.1})
    efforts = {}
    for method, degree in (("hermite-simpson", 3), ("radau", 3), ("radau", 2), ("trapezoidal", 3)):
        for n in (20, 80):
            run = _solve(base.model_copy(update={  # on the meshes asked for: no refinement
                "objective": objective, "transcription": Transcription(method=method, degree=degree, intervals=n),
                "refine": None}))
            assert run.result.success, (method, n, run.result.status)
            efforts[(method, degree, n)] = run.verdict.effort
    reference = efforts[("hermite-simpson", 3, 80)]
    for (method, degree, n), effort in efforts.items():
        # coarse meshes within their (scheme-dependent) accuracy, fine ones close to the reference
        tolerance = {"hermite-simpson": 1e-3, "radau": 2e-2, "trapezoidal": 3e-2}[method] if n == 20 else \
            {"hermite-simpson": 1e-6, "radau": 1e-3, "trapezoidal": 5e-3}[method]
        assert effort == pytest.approx(reference, rel=tolerance), (method, degree, n, effort, reference)
    for method, degree in (("radau", 2), ("trapezoidal", 3)):  # the error shrinks as the mesh is refined
        assert abs(efforts[(method, degree, 80)] - reference) < abs(efforts[(method, degree, 20)] - reference)


def _min_time(torque=(12.0, 6.0, 2.0), hat_mass=None):
    problem = load_problem(ROOT / "problems" / "hat_3r_min_time.yaml")
    limits = problem.robot.joint_limits.model_copy(update={"torque_Nm": list(torque)})
    hat = problem.hat  # its mass follows from its shape and areal density: scale the density
    if hat_mass is not None:
        hat = hat.model_copy(update={"areal_density_kg_m2": hat.areal_density_kg_m2 * hat_mass / hat.mass()})
    problem = problem.model_copy(update={
        "robot": problem.robot.model_copy(update={"joint_limits": limits}), "hat": hat})
    run = _solve(problem)
    assert run.result.success, run.result.status
    return problem, run


@pytest.mark.slow  # three minimum-time solves of the hat-on-head problem
def test_minimum_time_grows_with_the_hat_and_shrinks_with_stronger_motors():
    _, nominal = _min_time()
    _, strong = _min_time(torque=(18.0, 9.0, 3.0))
    _, heavy = _min_time(hat_mass=0.5)
    t_nominal, t_strong, t_heavy = (r.result.duration_s for r in (nominal, strong, heavy))
    assert t_strong < t_nominal < t_heavy, (t_strong, t_nominal, t_heavy)
    summary = nominal.extra["minimum_time"]
    assert summary["optimal_duration_s"] == pytest.approx(t_nominal)
    # the quintic, time-scaled uniformly, needs longer: its own limits check, independent of T*
    assert summary["baseline_min_duration_s"] > t_nominal
    assert "faster than the quintic baseline" in summary["verdict"]


@pytest.mark.slow  # three solves of the hat-on-head problem
def test_fixed_duration_around_the_minimum_time_is_feasible_above_and_infeasible_below(tmp_path):
    problem, run = _min_time()
    t_star = run.result.duration_s
    above = _solve(problem.model_copy(update={"duration_s": 1.05 * t_star}))
    assert above.verdict.feasible, above.verdict.violations
    # 0.9 T* is infeasible: caught before the solver (velocity limits) or by Ipopt; never a crash
    outcome = solve_problem(problem.model_copy(update={"duration_s": 0.9 * t_star}), "test", tmp_path, plots=False)
    assert not outcome.feasible
    report = outcome.report
    assert report.get("impossible") or report["planners"]["collocation"]["solver_status"] != "Solve_Succeeded"


def test_refinement_reaches_the_requested_tolerance():
    problem = _variant(transcription=Transcription(intervals=20), refine=Refine(tolerance=1e-5, max_rounds=8))
    run = _solve(problem)
    refinement = run.extra["refinement"]
    assert refinement["converged"]
    rounds = refinement["rounds"]
    assert rounds[0]["intervals"] == 20 and rounds[-1]["intervals"] > 20
    assert rounds[-1]["max_estimate"] < 1e-5
    # the estimate is the verifier's own re-integration gap, measured again on the final plan
    assert max(run.verdict.max_interval_defect_q_rad, run.verdict.max_interval_defect_v_rad_s) < 1e-5
    assert run.verdict.feasible, run.verdict.violations


@pytest.mark.solves("hat_3r_head")
def test_head_problem_baseline_hits_the_head_and_the_optimum_keeps_every_required_clearance():
    run = solved(ROOT / "problems" / "hat_3r_head.yaml")
    problem, model = run.problem, run.model
    assert run.baseline_verdict.min_clearance_m < 0
    assert any(v.startswith("clearance: brim_far/head") for v in run.baseline_verdict.violations)
    assert run.verdict.feasible, run.verdict.violations
    # coal, at 2 kHz (twice the verifier's rate), over the whole motion: every pair keeps what it must
    # (the margin; against the head the hat rests on: >= 0, the crown's inside >= -1 mm)
    found = min_clearance_along(model, problem.scene, problem.hat, run.result.trajectory, rate_hz=2000.0)
    required = {pair: required_clearance(*pair.split("/"), problem.scene, "head") for pair in found["per_pair_m"]}
    for pair, distance in found["per_pair_m"].items():
        assert distance >= required[pair] - 1e-6, (pair, distance)
    clearing = min(d for pair, d in found["per_pair_m"].items() if required[pair] >= 0)
    assert np.isclose(clearing, run.verdict.min_clearance_m, atol=1e-3)
    assert min(found["per_pair_m"][f"link{i}/{o}"] for i in (1, 2, 3) for o in ("head", "torso")) >= \
        problem.scene.margin_m - 1e-6


def test_pareto_sweep_from_the_minimum_time(tmp_path):
    result = run_cli("pareto", HAT, "--points", "3", "--factor", "2.5", "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    data = json.loads((tmp_path / "tutorial_bare_arm" / "pareto.json").read_text())
    durations = [p["duration_s"] for p in data["points"]]
    efforts = [p["effort"] for p in data["points"]]
    assert durations[0] > data["minimum_time_s"] and durations[-1] == pytest.approx(2.5 * data["minimum_time_s"])
    assert efforts[0] > efforts[-1]  # more time, less effort
    assert (tmp_path / "tutorial_bare_arm" / "pareto.png").stat().st_size > 10_000
    # the baseline at each duration: the quintic to the goal, its effort and velocity peak by hand
    from hatopt.trajectory import QuinticTrajectory

    task = resolve(load_problem(HAT))
    goal, _ = precheck(task)
    v_max = np.asarray(task.model.velocityLimit)
    for point in data["points"]:
        T = point["duration_s"]
        quintic = QuinticTrajectory(task.model, task.q_start, goal.q, T)
        t = np.linspace(0.0, T, 4001)
        effort = np.trapezoid(np.sum(quintic.sample(t)["tau"] ** 2, axis=1), t)
        assert point["baseline_effort"] == pytest.approx(effort, rel=1e-4)
        too_fast = np.abs(1.875 * (goal.q - task.q_start) / T) > v_max  # the quintic's peak velocity, 15/8 dq/T
        assert point["baseline_feasible"] == (not too_fast.any()), point
        if too_fast.any():  # the reason names the joint that is too fast
            assert point["baseline_reason"].startswith(f"velocity joint {np.argmax(too_fast) + 1} exceeds"), point
        assert bool(point["reason"]) == (not point["feasible"])  # a reason exactly where the point is infeasible
    assert any(not p["baseline_feasible"] for p in data["points"])  # just above T* the quintic is too fast


def test_an_exhausted_refinement_budget_is_said_in_words(tmp_path):
    """Exit 1 names the budget that ran out and how far the plan is from the gate."""
    text = (ROOT / "problems" / "tutorial_bare_arm.yaml").read_text()
    path = tmp_path / "tight.yaml"
    path.write_text(text.replace("name: tutorial_bare_arm", "name: tight") + "\nrefine: {tolerance: 1.0e-9, max_rounds: 1}\n"
                    "multistart: false\nverify: {defect_tol: 1.0e-9}\n")
    result = run_cli("solve", path, "--out", tmp_path / "out", "--no-plots")
    assert result.returncode == 1, result.stderr
    assert "mesh refinement stopped: refine.max_rounds (1) used up" in result.stderr
    report = json.loads((tmp_path / "out" / "tight" / "report.json").read_text())
    assert not report["refinement"]["converged"] and len(report["refinement"]["rounds"]) == 2
