"""The Python API: the README's example runs as written; load, solve, save, reload; import stays light."""

from __future__ import annotations

import dataclasses
import json
import re
import subprocess
import sys

import numpy as np
import pytest

import hatopt
from conftest import ROOT
from hatopt.outputs.report import OutputCollision
from hatopt.problem import ProblemError

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"
SMALL_MESH = 10  # the README's example on a coarse mesh: the same calls, a faster solve


def _readme_example() -> str:
    text = (ROOT / "README.md").read_text(encoding="utf-8")
    found = re.search(r"<!-- api-example -->\s*```python\n(.*?)```", text, re.S)
    assert found, "README.md has no ```python block after <!-- api-example -->"
    return found.group(1)


def test_the_readme_example_runs_as_written(tmp_path, monkeypatch, capsys):
    """The block is exec'd unchanged in a folder holding problems/tutorial_bare_arm.yaml (on a coarse mesh);
    it asserts itself that the reloaded plan samples like the solved one."""
    (tmp_path / "problems").mkdir()
    text = HAT.read_text()
    assert "intervals: 50" in text
    (tmp_path / "problems" / "tutorial_bare_arm.yaml").write_text(text.replace("intervals: 50", f"intervals: {SMALL_MESH}"))
    monkeypatch.chdir(tmp_path)
    exec(compile(_readme_example(), "README.md:api-example", "exec"), {"__name__": "readme_example"})
    printed = capsys.readouterr().out
    assert "baseline: feasible True" in printed and "collocation: feasible" in printed
    folder = tmp_path / "results" / "tutorial_bare_arm"
    for name in ("report.json", "report.md", "problem.json", "plans.npz", "timings.json", "joints.png",
                 "snapshots.png", "animation.gif", "animation.html"):
        assert (folder / name).is_file(), name
    assert (tmp_path / "hat_3r_torques.png").stat().st_size > 20_000
    report = json.loads((folder / "report.json").read_text())
    assert report["source"] == "problems/tutorial_bare_arm.yaml" and report["transcription"]["intervals"] == SMALL_MESH


@pytest.fixture(scope="module")
def solved():
    return hatopt.solve(hatopt.load(HAT, transcription={"intervals": 20}))


def test_solve_gives_both_plans_judged_and_the_report(solved):
    assert not solved.impossible and solved.reasons == []
    assert solved.baseline.name == "baseline" and solved.optimum.name == "collocation"
    assert solved.baseline.verdict.feasible and solved.baseline.effort > solved.optimum.effort
    assert solved.report["planners"]["collocation"]["effort"] == solved.optimum.verdict.effort
    assert solved.report["source"] == str(HAT) and solved.report["transcription"]["intervals"] == 20
    assert solved.timings["planners"]["collocation"]["solve_time_s"] > 0
    assert "solve_time_s" not in json.dumps(solved.report)
    t = np.linspace(0.0, solved.optimum.trajectory.duration, 7)
    state = solved.optimum.trajectory.sample(t)
    assert {k: v.shape for k, v in state.items()} == {k: (7, 3) for k in ("q", "v", "a", "tau")}


def test_saved_plans_reload_exactly_and_a_foreign_folder_is_refused(solved, tmp_path):
    files = solved.save(tmp_path / "tutorial_bare_arm", plots=False)
    assert {f.name for f in files} == {"report.json", "report.md", "problem.json", "plans.npz", "timings.json",
                                       "trajectory_baseline.csv", "trajectory_collocation.csv"}
    saved = hatopt.load_plans(tmp_path / "tutorial_bare_arm")
    assert saved.problem == solved.problem
    t = np.concatenate([np.linspace(0.0, 2.0, 1001), solved.optimum.trajectory.knots])
    for name, trajectory in solved.trajectories.items():
        again, first = saved.trajectories[name].sample(t), trajectory.sample(t)
        for key in ("q", "v", "a", "tau"):
            assert np.array_equal(again[key], first[key]), (name, key)
    other = dataclasses.replace(solved, source=str(tmp_path / "elsewhere.yaml"))  # another file, same name:
    before = {p.name: p.read_bytes() for p in (tmp_path / "tutorial_bare_arm").iterdir()}
    with pytest.raises(OutputCollision, match="holds the results of"):
        other.save(tmp_path / "tutorial_bare_arm", plots=False)
    assert {p.name: p.read_bytes() for p in (tmp_path / "tutorial_bare_arm").iterdir()} == before


def test_an_impossible_problem_is_a_result_with_reasons(tmp_path):
    result = hatopt.solve(hatopt.load(HAT, goal={"position_m": [0.0, 0.9]}))
    assert result.impossible and result.optimum is None and not result.feasible
    assert any("outside the reachable set" in reason for reason in result.reasons)
    files = result.save(tmp_path / "far")
    assert {f.name for f in files} == {"report.json", "report.md", "problem.json"}


def test_load_changes_are_validated_like_the_file():
    assert hatopt.load(HAT, duration_s=3.0, transcription={"intervals": 12}).transcription.intervals == 12
    with pytest.raises(ProblemError) as caught:
        hatopt.load(HAT, transcription={"intervals": 1})
    assert str(caught.value).startswith(f"{HAT} (with transcription changed): transcription.intervals")
    with pytest.raises(ProblemError, match="no such field"):
        hatopt.load(HAT, durations=2.0)


def test_import_hatopt_stays_light():
    code = ("import sys, hatopt; heavy = [m for m in ('casadi', 'pinocchio', 'matplotlib', 'hatopt.api') "
            "if m in sys.modules]; print(heavy); assert callable(hatopt.solve) and 'casadi' in sys.modules")
    result = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert result.returncode == 0, result.stderr
    assert result.stdout.strip() == "[]"


def test_report_md_embeds_the_figures_and_names_the_mesh_used(solved):
    from hatopt.outputs.report import markdown

    report = {**solved.report, "refinement": {"converged": True, "tolerance": 1e-5, "rounds": [
        {"round": 1, "intervals": 20, "max_estimate": 1e-3, "solver_status": "Solve_Succeeded", "iterations": 20},
        {"round": 2, "intervals": 37, "max_estimate": 8e-6, "solver_status": "Solve_Succeeded", "iterations": 9}]}}
    text = markdown(report, ["joints.png", "animation.gif", "animation.html"])
    assert "hermite-simpson, 37 intervals (refined from 20)" in text
    assert "![joint angles and velocities](joints.png)" in text and "![animation](animation.gif)" in text
    assert "[animation.html](animation.html)" in text
    header = next(line for line in text.splitlines() if line.startswith("| planner |"))
    column = header.split(" | ").index("peak velocity (rad/s)")
    row = next(line for line in text.splitlines() if line.startswith("| collocation |"))
    peaks = solved.optimum.verdict.peak_velocity
    assert row.split(" | ")[column] == ", ".join(f"{v:.3g}" for v in peaks)
    assert "solve time" not in text
