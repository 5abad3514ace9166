"""Nothing lost, same numbers: atomic outputs, interrupted runs, reproducible reports."""

from __future__ import annotations

import json
import re
import signal
import sys

import pytest

from conftest import ROOT, signal_at_line
from hatopt.outputs import report as report_module
from hatopt.pipeline import solve_problem
from hatopt.problem import load_problem

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"
def test_two_runs_give_identical_reports(tmp_path):
    """Every file but timings.json is the same bytes (git status stays clean); the times are there."""
    problem = load_problem(HAT)
    first = solve_problem(problem, str(HAT), tmp_path / "a", plots=False)
    second = solve_problem(problem, str(HAT), tmp_path / "b", plots=False)
    assert first.report == second.report
    names = {p.name for p in (tmp_path / "a" / "tutorial_bare_arm").iterdir()}
    assert names == {"report.json", "report.md", "problem.json", "plans.npz", "timings.json",
                     "trajectory_baseline.csv", "trajectory_collocation.csv"}
    for name in sorted(names - {"timings.json"}):
        a, b = (tmp_path / x / "tutorial_bare_arm" / name for x in "ab")
        assert a.read_bytes() == b.read_bytes(), name
    assert "solve_time_s" not in (tmp_path / "a" / "tutorial_bare_arm" / "report.json").read_text()
    for outcome in (first, second):
        assert outcome.timings["planners"]["collocation"]["solve_time_s"] > 0


def test_a_folder_holding_another_files_results_is_refused(tmp_path):
    """OUT/NAME/ made from another file (same name:) is refused before solving: one line, exit 2,
    nothing written; the same file again, through another path to it, is not refused."""
    from conftest import run_cli

    copy = tmp_path / "other.yaml"  # name: hat_3r inside, so it would land in OUT/hat_3r/
    copy.write_text(HAT.read_text())
    out = tmp_path / "out"
    assert run_cli("solve", HAT, "--out", out, "--no-plots").returncode == 0
    before = {p.name: p.read_bytes() for p in (out / "tutorial_bare_arm").iterdir()}
    result = run_cli("solve", copy, "--out", out, "--no-plots")
    assert result.returncode == 2, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and "holds the results of" in lines[0] and "--out" in lines[0] and "name:" in lines[0], \
        result.stderr
    assert str(HAT) in lines[0] and str(copy) in lines[0]
    assert {p.name: p.read_bytes() for p in (out / "tutorial_bare_arm").iterdir()} == before
    relative = run_cli("solve", "problems/tutorial_bare_arm.yaml", "--out", out, "--no-plots", cwd=ROOT)
    assert relative.returncode == 0, relative.stderr


def test_a_failure_while_writing_leaves_the_previous_results_intact(tmp_path, monkeypatch):
    problem = load_problem(HAT)
    solve_problem(problem, str(HAT), tmp_path, plots=False)
    folder = tmp_path / "tutorial_bare_arm"
    before = {p.name: p.read_bytes() for p in folder.iterdir()}

    def broken_markdown(report, *args):  # the last text of the set fails after the others were made
        raise OSError("disk full (simulated)")

    monkeypatch.setattr(report_module, "markdown", broken_markdown)
    with pytest.raises(OSError, match="simulated"):
        solve_problem(problem.model_copy(update={"duration_s": 2.5}), str(HAT), tmp_path, plots=False)
    after = {p.name: p.read_bytes() for p in folder.iterdir()}
    assert after == before  # no file changed, none half-written, no temporary file left behind
    json.loads(after["report.json"])


def test_ctrl_c_during_a_solve_exits_130_and_writes_nothing(tmp_path):
    """SIGINT once Ipopt is iterating (not after a guessed sleep): with stderr a pipe, the CLI
    prints a plain timestamped line per stage and iteration there (the default when stderr is
    not a terminal); the signal goes on the first iteration's line. The head problem takes
    ~150 iterations, so the solve is still running (had it finished, the exit code would be
    0 or 1, not 130)."""
    out = tmp_path / "out"
    code, lines, stdout = signal_at_line([sys.executable, "-m", "hatopt", "solve", ROOT / "problems" / "hat_3r_head.yaml",
                                          "--out", out, "--no-plots"], " iteration ", signal.SIGINT,
                                         drop=("HATOPT_PROGRESS_LINES",))
    stderr = "\n".join(lines)
    assert code == 130, stderr
    progress = re.compile(r"^\d\d:\d\d:\d\d hat_3r_head: (building the NLP|Ipopt iteration \d+"
                          r"(: scaled objective \S+, constraint violation \S+)?)$")
    assert progress.match(lines[0]) and progress.match(lines[-2]), stderr  # stages, then iterations
    others = [line for line in lines if not progress.match(line)]
    assert len(others) == 1 and others[0].startswith("interrupted: "), stderr  # one line, no traceback
    assert "Traceback" not in stderr and stdout == ""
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
