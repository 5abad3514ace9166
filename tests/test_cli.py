"""The command line as a user runs it: exit codes, messages without tracebacks, outputs."""

from __future__ import annotations

import json

import pytest

from conftest import ROOT, run_cli

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"


def _variant(tmp_path, name, old, new):
    text = HAT.read_text()
    assert old in text, old
    path = tmp_path / f"{name}.yaml"
    path.write_text(text.replace(old, new))
    return path


def test_solve_feasible_problem_exits_0_and_writes_the_contract_files(tmp_path):
    result = run_cli("solve", HAT, "--out", tmp_path, "--no-plots")
    assert result.returncode == 0, result.stderr
    folder = tmp_path / "tutorial_bare_arm"
    report = json.loads((folder / "report.json").read_text())
    for planner in ("baseline", "collocation"):
        entry = report["planners"][planner]
        for key in ("feasible", "violations", "duration_s", "effort", "peak_torque", "torque_limit",
                    "final_position_error_m", "final_orientation_error_rad", "resim_final_position_error_m",
                    "min_clearance_m", "iterations", "solver_status"):
            assert key in entry, (planner, key)
        assert "solve_time_s" not in entry and "build_time_s" not in entry  # the machine's: timings.json
        header = (folder / f"trajectory_{planner}.csv").read_text().splitlines()[0]
        assert header == "t,q1,q2,q3,v1,v2,v3,a1,a2,a3,tau1,tau2,tau3"
    assert report["planners"]["collocation"]["feasible"] is True
    timings = json.loads((folder / "timings.json").read_text())["planners"]["collocation"]
    assert timings["solve_time_s"] > 0 and timings["build_time_s"] > 0
    markdown = (folder / "report.md").read_text()
    assert "| collocation | yes |" in markdown and "solve time" not in markdown
    assert {"problem.json", "plans.npz"} <= {p.name for p in folder.iterdir()}
    assert "collocation" in result.stdout and f"{timings['solve_time_s']:.3f}" in result.stdout


@pytest.mark.parametrize("name, old, new, fragment", [
    ("unknown_key", "duration_s: 2.0", "duration: 2.0", "duration (line 46): unknown key; did you mean 'duration_s'?"),
    ("bad_length", "link_lengths_m: [0.4, 0.3, 0.1]", "link_lengths_m: [0.4, -0.3, 0.1]",
     "robot.link_lengths_m.1 (line"),
    ("short_list", "q_deg: [-90, 0, 0]", "q_deg: [-90, 0]", "start.q_deg: has 2 values but the arm has 3 joints"),
    ("limits_crossed", "lower_deg: [-120, -150, -150]", "lower_deg: [-120, 160, -150]",
     "joint 2 lower limit 160 deg is not below its upper limit 150 deg"),
    ("start_outside", "q_deg: [-90, 0, 0]", "q_deg: [-130, 0, 0]", "joint 1 starts at -130 deg, outside its limits"),
    ("syntax", "duration_s: 2.0", "duration_s: [2.0", "YAML syntax error (line"),
    ("nan_duration", "duration_s: 2.0", "duration_s: .nan", "duration_s (line"),
])
def test_bad_input_exits_2_with_a_named_field_and_no_traceback(tmp_path, name, old, new, fragment):
    path = _variant(tmp_path, name, old, new)
    result = run_cli("solve", path, "--out", tmp_path / "out", "--no-plots")
    assert result.returncode == 2, result.stdout + result.stderr
    assert fragment in " ".join(result.stderr.split()), result.stderr
    assert str(path) in " ".join(result.stderr.split())
    assert "Traceback" not in result.stderr
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("content, fragment", [("", "the file is empty"), ("- 1\n- 2\n", "must be a mapping")])
def test_empty_or_non_mapping_file_exits_2(tmp_path, content, fragment):
    path = tmp_path / "p.yaml"
    path.write_text(content)
    result = run_cli("validate", path)
    assert result.returncode == 2 and fragment in result.stderr and "Traceback" not in result.stderr


def test_unreachable_goal_exits_1_with_the_distance(tmp_path):
    path = _variant(tmp_path, "far", "position_m: [0.0, 0.5]", "position_m: [0.0, 0.9]")
    result = run_cli("solve", path, "--out", tmp_path / "out", "--no-plots")
    assert result.returncode == 1
    message = " ".join(result.stderr.split())
    # wrist (0.1, 0.9) is sqrt(0.82) = 0.9055 m from the shoulder; links 1+2 reach 0.7 m
    assert "0.206 m outside the reachable set" in message, message
    assert "Traceback" not in result.stderr


def test_solver_failure_exits_1(tmp_path):
    # 0.8 s passes the velocity-limit precheck (0.772 s) but no motion meets the torque limits
    path = _variant(tmp_path, "too_fast", "duration_s: 2.0", "duration_s: 0.8")  # keeps name: hat_3r
    result = run_cli("solve", path, "--out", tmp_path, "--no-plots")
    assert result.returncode == 1, result.stdout + result.stderr
    report = json.loads((tmp_path / "tutorial_bare_arm" / "report.json").read_text())
    assert report["planners"]["collocation"]["feasible"] is False
    assert report["planners"]["collocation"]["solver_status"] == "Infeasible_Problem_Detected"
    assert "locally infeasible" in " ".join(result.stderr.split())
    # the constraints violated at the last iterate, grouped by name, joint or component and node span
    violations = report["planners"]["collocation"]["violations"]
    assert any(v.startswith("last iterate: ") and " by up to " in v for v in violations), violations


@pytest.mark.parametrize("old, new, fragment", [
    ("duration_s: 2.0", "duration_s: 0.5",
     "duration_s 0.5 s is shorter than the 0.772 s the joints need to reach the goal at their velocity limits"),
    ("torque_Nm: [12.0, 6.0, 2.0]", "torque_Nm: [12.0, 1.5, 2.0]",
     "holding the arm and hat still at the goal (elbow-down) needs 2.18 N·m at joint 2; its limit is 1.5 N·m"),
    ("ik_branch: best", "ik_branch: elbow-up",  # elbow-up needs q3 = 153 deg, beyond its 150 deg limit
     "no elbow-up solution"),
    # arm straight out: g (1.0·0.2 + 0.75·0.55 + 0.25·0.75 + 0.2·0.95) = 9.81 · 0.99 = 9.71 N·m at the shoulder
    ("q_deg: [-90, 0, 0]", "q_deg: [0, 0, 0]",
     "holding the arm and hat still at the start needs 9.71 N·m at joint 1; its limit is 9 N·m"),
])
def test_impossible_problems_are_diagnosed_before_the_solver(tmp_path, old, new, fragment):
    path = _variant(tmp_path, "impossible", old, new)
    if "start" in fragment:
        path.write_text(path.read_text().replace("torque_Nm: [12.0, 6.0, 2.0]", "torque_Nm: [9.0, 6.0, 2.0]"))
    result = run_cli("solve", path, "--out", tmp_path, "--no-plots")
    assert result.returncode == 1
    assert fragment in " ".join(result.stderr.split()), result.stderr
    report = json.loads((tmp_path / "tutorial_bare_arm" / "report.json").read_text())
    assert report["impossible"] is True and any(fragment in r for r in report["reasons"])


def test_validate_and_eom_commands():
    result = run_cli("validate", *sorted((ROOT / "problems").glob("*.yaml")))
    assert result.returncode == 0 and "tutorial_bare_arm.yaml: ok (3 joints" in result.stdout
    result = run_cli("eom", "--states", "3")
    assert result.returncode == 0
    assert "NEITHER" in result.stdout


def test_compare_writes_a_table_across_problems(tmp_path):
    bare = (ROOT / "problems" / "tutorial_bare_arm.yaml").read_text()
    slower = tmp_path / "bare_arm_3s.yaml"  # a second problem that solves in seconds: the bare arm in 3 s
    slower.write_text(bare.replace("name: tutorial_bare_arm", "name: bare_arm_3s").replace("duration_s: 2.0 ", "duration_s: 3.0 "))
    files = [ROOT / "problems" / "tutorial_bare_arm.yaml", slower]
    result = run_cli("compare", *files, "--out", tmp_path)
    assert result.returncode == 0, result.stderr
    table = (tmp_path / "comparison.md").read_text()
    for f in files:
        assert f"| {f.stem} | baseline |" in table and f"| {f.stem} | collocation | yes |" in table


@pytest.mark.slow
def test_compare_on_every_shipped_problem(tmp_path):
    files = sorted((ROOT / "problems").glob("*.yaml"))
    # 3 min 13 s alone (G1 2 min of it); beside the other slow tests on two cores it passed 600 s
    result = run_cli("compare", *files, "--out", tmp_path, timeout=1800)
    # every optimum feasible, talos_hat's too (tests/test_spatial.py)
    assert result.returncode == 0, result.stderr
    table = (tmp_path / "comparison.md").read_text()
    for f in files:
        assert f"| {f.stem} | baseline |" in table and f"| {f.stem} | collocation | yes |" in table


def test_profile_prints_where_the_solve_time_went(tmp_path):
    result = run_cli("solve", ROOT / "problems" / "tutorial_bare_arm.yaml", "--out", tmp_path, "--no-plots", "--profile")
    assert result.returncode == 0, result.stderr
    assert "evaluations: nlp_hess_l" in result.stdout and "solver + linear algebra" in result.stdout
    timings = json.loads((tmp_path / "tutorial_bare_arm" / "timings.json").read_text())["planners"]["collocation"]
    report = json.loads((tmp_path / "tutorial_bare_arm" / "report.json").read_text())["planners"]["collocation"]
    split = timings["split"]
    # the bare arm's plan comes from three meshes (refinement): the report counts every solve's
    # iterations, as the refinement's own history does (another path through the code)
    rounds = json.loads((tmp_path / "tutorial_bare_arm" / "report.json").read_text())["refinement"]["rounds"]
    assert len(report["solves"]) == len(rounds) >= 2
    assert report["iterations"] == sum(r["iterations"] for r in rounds) == sum(s["iterations"] for s in report["solves"])
    # Ipopt evaluates the exact Hessian once per iteration: the split sums those very solves
    assert split["calls"]["nlp_hess_l"] == report["iterations"]
    assert 0 < split["function_eval_s"] < split["t_wall_total"] <= timings["solve_time_s"]
    assert timings["solve_time_s"] == pytest.approx(sum(s["solve_s"] for s in timings["solves"]))
    assert "the solves that led to the plan" in result.stdout and "the run's phases" in result.stdout
    phases = json.loads((tmp_path / "tutorial_bare_arm" / "timings.json").read_text())["phases_s"]
    assert any(name.startswith("mesh refinement") for name in phases) and all(s >= 0 for s in phases.values())


def test_the_command_line_and_a_solve_without_plots_do_not_load_matplotlib():
    """matplotlib costs ~0.5 s of a cold `hatopt` (the pareto module's plot at import time; the
    figure names a `--no-plots` solve needs to keep earlier figures): it is loaded only to draw."""
    import subprocess
    import sys

    code = ("import sys, hatopt.cli, hatopt.api\n"
            "owned = hatopt.api._owned_files(keep_figures=True)\n"
            "assert owned('report.md') and not owned('joints.png')\n"
            "print(sorted(m for m in sys.modules if m.split('.')[0] == 'matplotlib'))\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_the_command_line_gives_openblas_one_thread_unless_told_otherwise():
    """hatopt's own processes run side by side; OpenBLAS threads on top spin on the same cores
    (hatopt.entry): the command line sets one thread per process before CasADi loads (OpenBLAS
    reads it then), and keeps a value the user set."""
    import os
    import subprocess
    import sys

    code = ("import importlib.abc, os, sys\n"
            "class Watch(importlib.abc.MetaPathFinder):\n"
            "    def find_spec(self, name, path, target=None):\n"
            "        if name == 'casadi':\n"
            "            print('casadi loads with', os.environ.get('OPENBLAS_NUM_THREADS'))\n"
            "sys.meta_path.insert(0, Watch())\n"
            "sys.argv = ['hatopt', '--help']\n"
            "from hatopt.entry import main\n"
            "main()\n")
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    for given, expected in ((None, "1"), ("2", "2")):
        run_env = env if given is None else {**env, "OPENBLAS_NUM_THREADS": given}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env=run_env).stdout
        assert f"casadi loads with {expected}" in out, out
