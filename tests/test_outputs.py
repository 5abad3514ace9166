"""Nothing lost, same numbers: atomic outputs, interrupted runs, reproducible reports."""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import pytest

from conftest import ROOT
from hatopt.outputs import report as report_module
from hatopt.pipeline import solve_problem
from hatopt.problem import load_problem

HAT = ROOT / "problems" / "hat_3r.yaml"
TIMINGS = ("solve_time_s", "build_time_s")


def _without_timings(report: dict) -> dict:
    for entry in report["planners"].values():
        for key in TIMINGS:
            entry.pop(key, None)
    return report


def test_two_runs_give_identical_reports(tmp_path):
    problem = load_problem(HAT)
    first = solve_problem(problem, str(HAT), tmp_path / "a", plots=False)
    second = solve_problem(problem, str(HAT), tmp_path / "b", plots=False)
    assert _without_timings(first.report) == _without_timings(second.report)
    for name in ("trajectory_baseline.csv", "trajectory_collocation.csv", "report.md"):
        a, b = (tmp_path / x / "hat_3r" / name for x in "ab")
        if name == "report.md":  # the table carries the solve time
            continue
        assert a.read_bytes() == b.read_bytes(), name


def test_a_failure_while_writing_leaves_the_previous_results_intact(tmp_path, monkeypatch):
    problem = load_problem(HAT)
    solve_problem(problem, str(HAT), tmp_path, plots=False)
    folder = tmp_path / "hat_3r"
    before = {p.name: p.read_bytes() for p in folder.iterdir()}

    def broken_markdown(report):  # the last text of the set fails after the others were made
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(report_module, "markdown", broken_markdown)
    with pytest.raises(OSError, match="simulated"):
        solve_problem(problem.model_copy(update={"duration_s": 2.5}), str(HAT), tmp_path, plots=False)
    after = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert after == before  # no file changed, none half-written, no temporary file left behind
    json.loads(after["report.json"])


def test_ctrl_c_during_a_solve_exits_130_and_writes_nothing(tmp_path):
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "hatopt", "solve", str(ROOT / "problems" / "hat_3r_head.yaml"),
                                "--out", str(out), "--no-plots"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True)
    time.sleep(4.0)  # imports, build, and into Ipopt's iterations (the head problem takes ~15 s)
    process.send_signal(signal.SIGINT)
    _, stderr = process.communicate(timeout=120)
    assert process.returncode == 130, stderr
    assert "interrupted" in stderr and "Traceback" not in stderr
    assert not out.exists()
