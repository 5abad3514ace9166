"""Unit slips that pass the schema get a hint naming the field (problem.plausibility), and no
step after the solve grows with the duration without bound (the replay, the GIF, the HTML page)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from conftest import PROBLEMS, ROOT, run_cli
from hatopt.checks import verify as verify_module
from hatopt.checks.diagnose import precheck
from hatopt.checks.verify import replay_step, verify
from hatopt.planners.baseline import plan_baseline
from hatopt.problem import Verify, load_problem
from hatopt.problem import budget
from hatopt.problem.budget import MAX_REPLAY_STEPS
from hatopt.problem.plausibility import duration_hint, unit_hints
from hatopt.task import resolve

BARE = ROOT / "problems" / "tutorial_bare_arm.yaml"


def _bare(**changes):
    problem = load_problem(BARE)
    return problem.model_copy(update=changes)


def _with_start(q_deg):
    problem = load_problem(BARE)
    return problem.model_copy(update={"start": problem.start.model_copy(update={"q_deg": q_deg})})


@pytest.mark.parametrize("path", PROBLEMS, ids=[p.stem for p in PROBLEMS])
def test_no_shipped_problem_gets_a_hint(path):
    assert unit_hints(load_problem(path)) == []


@pytest.mark.parametrize("q_deg", [[-90, 0, 0], [0, 0, 0], [10, 20, 30], [-90, 12.5, 45], [3, -2, 5]])
def test_degrees_get_no_radians_hint(q_deg):
    assert unit_hints(_with_start(q_deg)) == []


@pytest.mark.parametrize("q_deg, degrees", [([-1.5708, 0, 0], "-90°"), ([-math.pi / 2, 0.3, 0.7], "-90°"),
                                            ([1.2, 0.35, -0.8], "68.75°")])
def test_radians_in_q_deg_are_named_with_their_degrees(q_deg, degrees):
    (hint,) = unit_hints(_with_start(q_deg))
    assert hint.startswith("start.q_deg: ") and "look like radians" in hint and degrees in hint, hint


def test_radians_in_the_goal_orientation_and_in_the_limits():
    problem = load_problem(BARE)
    goal = problem.goal.model_copy(update={"orientation_deg": 3.14159})
    (hint,) = unit_hints(problem.model_copy(update={"goal": goal}))
    assert hint.startswith("goal.orientation_deg: 3.14159 look like radians (180°") and "takes degrees" in hint
    limits = problem.robot.joint_limits.model_copy(update={"lower_deg": [-2.0, -2.5, -2.5],
                                                           "upper_deg": [3.0, 2.5, 2.5]})
    robot = problem.robot.model_copy(update={"joint_limits": limits})
    (hint,) = unit_hints(problem.model_copy(update={"robot": robot}))
    assert hint.startswith("robot.joint_limits: lower_deg -2, -2.5, -2.5 and upper_deg 3, 2.5, 2.5 look like radians") \
        and "at most 5°" in hint, hint


def test_gravity_perpendicular_to_a_planar_arm_is_named():
    problem = load_problem(BARE)
    for gravity, hinted in (((0.0, 0.0, -9.81), True), ((0.0, -9.81, 0.0), False), ((9.81, 0.0, 0.0), False),
                            ((0.0, 0.0, 0.0), False), ((0.05, 0.0, -9.81), True)):
        robot = problem.robot.model_copy(update={"gravity_m_s2": gravity})
        hints = unit_hints(problem.model_copy(update={"robot": robot}))
        assert bool(hints) == hinted, (gravity, hints)
        if hinted:
            assert hints[0].startswith("robot.gravity_m_s2: ") and "feels no gravity" in hints[0]


def test_a_duration_far_beyond_the_need_is_named_and_a_leisurely_one_is_not():
    task = resolve(load_problem(BARE))
    goal, _ = precheck(task)
    # the quintic at its velocity limit: 1.875 max|dq|/v_max, by hand from the IK goal
    need = 1.875 * np.max(np.abs(goal.q - task.q_start) / np.asarray(task.model.velocityLimit))
    for duration, hinted in ((2.0, False), (25.0, False), (100 * need + 31, True), (1500.0, True)):
        hints = duration_hint(_bare(duration_s=duration), task.model, task.q_start, goal.q)
        assert bool(hints) == hinted, (duration, hints)
        if hinted:
            assert hints[0].startswith(f"duration_s: {duration:g} s is ") and f"the {need:.3g} s" in hints[0]


def test_the_hint_reaches_the_console_and_the_report_of_an_impossible_problem(tmp_path):
    # the case: -1.5708 "degrees" leaves the arm almost horizontal, too heavy to hold for a 9 N·m shoulder
    path = tmp_path / "radians.yaml"
    path.write_text(BARE.read_text().replace("q_deg: [-90, 0, 0]", "q_deg: [-1.5708, 0, 0]")
                    .replace("torque_Nm: [12.0, 6.0, 2.0]", "torque_Nm: [9.0, 6.0, 2.0]"))
    result = run_cli("solve", path, "--out", tmp_path, "--no-plots")
    assert result.returncode == 1, result.stderr
    lines = " ".join(result.stderr.split())
    assert f"warning: {path}: start.q_deg: -1.5708, 0, 0 look like radians (-90°, 0°, 0°)" in lines, lines
    assert "impossible:" in lines and "Traceback" not in lines
    report = json.loads((tmp_path / "tutorial_bare_arm" / "report.json").read_text())
    assert report["impossible"] and report["warnings"][0].startswith("start.q_deg: ")
    assert "**Warnings**" in (tmp_path / "tutorial_bare_arm" / "report.md").read_text()


def test_the_replay_of_a_long_plan_takes_a_bounded_number_of_steps(monkeypatch):
    default, asked = Verify(), Verify(rk4_step_s=1e-3)
    assert replay_step(3.0, default) == 1e-3 and replay_step(100.0, default) == 1e-3
    assert replay_step(1500.0, default) == pytest.approx(1500.0 / MAX_REPLAY_STEPS)
    assert replay_step(1500.0, asked) == 1e-3  # a step the file asks for is kept (the budget judges its cost)
    task = resolve(_bare(duration_s=1500.0))
    baseline = plan_baseline(task)
    calls = {"aba": 0}
    aba = verify_module.pin.aba

    def counted(*args):
        calls["aba"] += 1
        return aba(*args)

    monkeypatch.setattr(verify_module.pin, "aba", counted)
    verdict = verify(task, baseline.trajectory)
    intervals = len(baseline.trajectory.knots) - 1
    # 4 evaluations per RK4 step; the per-interval pass, then the open loop (at least 32 steps an interval)
    assert calls["aba"] <= 4 * (2 * MAX_REPLAY_STEPS + 2 * 32 * intervals), calls
    assert verdict.rk4_step_s == pytest.approx(1500.0 / MAX_REPLAY_STEPS)
    # 30 s intervals ending upright (unstable open loop): the re-integration diverges, and a
    # diverged (NaN) gap is a violation, not a pass
    if not np.all(np.isfinite(verdict.interval_defects)):
        assert not verdict.feasible and any("not finite" in v for v in verdict.violations), verdict.violations


def test_a_raised_replay_step_keeps_the_gates_verdict(monkeypatch):
    monkeypatch.setattr(budget, "MAX_REPLAY_STEPS", 40_000)  # a 100 s plan then gets 2.5 ms, not 1 ms
    task = resolve(_bare(duration_s=100.0))  # 2 s intervals
    trajectory = plan_baseline(task).trajectory
    step = replay_step(trajectory.duration, task.problem.verify)
    assert step == pytest.approx(2.5e-3)
    fine = np.maximum(*verify_module.interval_defects(task.model, trajectory, 1e-3))
    raised = np.maximum(*verify_module.interval_defects(task.model, trajectory, step))
    # an exact plan (the quintic's torques by RNEA) passes at both steps; the raised one is
    # less accurate near the upright end (unstable open loop), as RK4's h^4 says (2.5^4 = 39)
    tol = task.problem.verify.defect_tol
    assert np.max(fine) < tol / 10 and np.max(raised) < tol, (np.max(fine), np.max(raised))
