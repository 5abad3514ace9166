"""Nothing lost, same numbers: atomic outputs, interrupted runs, reproducible reports."""

from __future__ import annotations

import json
import os
import re
import signal
import subprocess
import sys
import threading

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
    """SIGINT once Ipopt is iterating (not after a guessed sleep): HATOPT_PROGRESS_LINES=1 makes
    the CLI print a line per stage and iteration on stderr; the signal goes on the first
    iteration's line. The head problem takes ~150 iterations, so the solve is still running
    (had it finished, the exit code would be 0 or 1, not 130)."""
    out = tmp_path / "out"
    process = subprocess.Popen([sys.executable, "-m", "hatopt", "solve", str(ROOT / "problems" / "hat_3r_head.yaml"),
                                "--out", str(out), "--no-plots"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                               text=True, env={**os.environ, "HATOPT_PROGRESS_LINES": "1"})
    lines: list[str] = []
    iterating = threading.Event()

    def read_stderr():
        for line in process.stderr:
            lines.append(line)
            if " iteration " in line:
                iterating.set()

    reader = threading.Thread(target=read_stderr, daemon=True)
    reader.start()
    try:
        assert iterating.wait(timeout=300), "no solver iteration within 300 s:\n" + "".join(lines)
        process.send_signal(signal.SIGINT)
        process.wait(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    reader.join(timeout=10)
    stderr = "".join(lines)
    assert process.returncode == 130, stderr
    progress = re.compile(r"^\d\d:\d\d:\d\d hat_3r_head: (building the NLP|Ipopt iteration \d+)$")
    assert progress.match(lines[0]) and progress.match(lines[-2]), stderr  # stages, then iterations
    others = [line for line in lines if not progress.match(line.rstrip("\n"))]
    assert len(others) == 1 and others[0].startswith("interrupted: "), stderr  # one line, no traceback
    assert "Traceback" not in stderr and process.stdout.read() == ""
    assert not out.exists()


def test_an_interrupt_in_the_iteration_callback_is_raised_and_nothing_is_written(tmp_path):
    """CasADi swallows an exception raised in the iteration callback (Ipopt stops with
    User_Requested_Stop); the solver layer must raise it again, not report a failed solve."""
    def ctrl_c_at_iteration_3(k):
        if k == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        solve_problem(load_problem(HAT), str(HAT), tmp_path, on_iteration=ctrl_c_at_iteration_3, plots=False)
    assert not any(tmp_path.iterdir())
