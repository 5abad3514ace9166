"""A result folder is replaced as a set: the old set or the new one, byte for byte, never a mix.

The new files are written into ``OUT/.NAME.new-PID`` and swapped in with one rename
(``outputs.publish``). Checked here: a write failing at each file of the set (a full disk), a
run killed (SIGINT, SIGTERM, SIGKILL) at a stage it announces on stderr (never after a guessed
sleep), the leftovers of a killed run removed by the next one, and files of the folder that a
solve does not write (pareto's, exports) kept.
"""

from __future__ import annotations

import dataclasses
import errno
import os
import re
import shutil
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from conftest import ROOT, run_cli, signal_at_line
from hatopt.outputs import publish
from hatopt.outputs import report as report_module

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"


def snapshot(folder: Path) -> dict[str, bytes]:
    """Every file of ``folder`` by name, with its bytes."""
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def leftovers(out: Path) -> list[str]:
    return sorted(p.name for p in out.iterdir() if p.name.startswith("."))


@pytest.fixture(scope="module")
def sets(tmp_path_factory):
    """One problem file, solved at 2 s (the old set) and at 2.5 s (the new set), without plots;
    the file ends with the 2.5 s text, so a run on it makes the new set."""
    base = tmp_path_factory.mktemp("sets")
    problem = base / "hat.yaml"
    problem.write_text(HAT.read_text())
    assert run_cli("solve", problem, "--out", base / "old", "--no-plots").returncode == 0
    problem.write_text(HAT.read_text().replace("duration_s: 2.0", "duration_s: 2.5"))
    assert run_cli("solve", problem, "--out", base / "new", "--no-plots").returncode == 0
    return problem, snapshot(base / "old" / "tutorial_bare_arm"), snapshot(base / "new" / "tutorial_bare_arm"), base / "old"


def _with_old_set(sets, tmp_path) -> Path:
    out = tmp_path / "out"
    shutil.copytree(sets[3], out)
    return out


def _same_set(got: dict, expected: dict) -> bool:
    """The same files with the same bytes (timings.json: the run's times, present but not compared)."""
    return got.keys() == expected.keys() and all(got[k] == expected[k] for k in got if k != "timings.json")


# --- in the process: the swap and a write failing at each file ----------------------------

def test_staged_replaces_the_set_and_keeps_the_files_it_does_not_own(tmp_path):
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "report.json").write_text("old")
    (folder / "stale.csv").write_text("an owned file the new set lacks")
    (folder / "pareto.json").write_text("another command's file")
    with publish.staged(folder, owned=lambda name: name != "pareto.json") as staging:
        assert staging.parent == folder.parent and staging.name == f".r.new-{os.getpid()}"
        (staging / "report.json").write_text("new")
        assert (folder / "report.json").read_text() == "old"  # nothing touched until the end
    assert snapshot(folder) == {"pareto.json": b"another command's file", "report.json": b"new"}
    assert leftovers(tmp_path) == [] and publish.state.phase == "published"


def test_an_error_inside_the_block_leaves_the_folder_as_it_was(tmp_path):
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "report.json").write_text("old")
    with pytest.raises(KeyboardInterrupt):
        with publish.staged(folder) as staging:
            (staging / "report.json").write_text("new")
            raise KeyboardInterrupt
    assert snapshot(folder) == {"report.json": b"old"} and leftovers(tmp_path) == []
    assert publish.state.phase == "preparing"


def test_the_fallback_of_two_renames_and_its_recovery(tmp_path, monkeypatch):
    """Without renameat2 the set goes aside and the new one in; a run killed in between (no
    NAME, an .old and a complete .new of a dead process) is finished by the next run."""
    monkeypatch.setattr(publish, "_exchange", lambda a, b: False)
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "report.json").write_text("old")
    with publish.staged(folder) as staging:
        (staging / "report.json").write_text("new")
    assert snapshot(folder) == {"report.json": b"new"} and leftovers(tmp_path) == []

    dead = subprocess.run([sys.executable, "-c", "import os; print(os.getpid())"], capture_output=True,
                          text=True).stdout.strip()  # a pid that no longer runs
    os.rename(folder, tmp_path / f".r.old-{dead}")
    (tmp_path / f".r.new-{dead}").mkdir()
    (tmp_path / f".r.new-{dead}" / "report.json").write_text("newest")
    publish.recover(folder)
    assert snapshot(folder) == {"report.json": b"newest"} and leftovers(tmp_path) == []


@pytest.fixture(scope="module")
def solved_hat():
    import hatopt

    return hatopt.solve(hatopt.load(HAT))


def test_a_full_disk_at_any_file_of_the_set_leaves_the_previous_set(tmp_path, monkeypatch, solved_hat):
    """The k-th file written fails with ENOSPC, for every k: the folder keeps its previous set,
    byte for byte, and no temporary folder or file is left."""
    folder = tmp_path / "tutorial_bare_arm"
    solved_hat.save(folder, plots=False)
    before = snapshot(folder)
    newer = dataclasses.replace(solved_hat, report={**solved_hat.report, "description": "a newer run"})
    real = {"write_text": report_module.write_text, "write_bytes": report_module.write_bytes}
    files = 7  # report.json/md, problem.json, plans.npz, the 2 CSVs, timings.json
    for k in range(files):
        calls = []

        def failing(name):
            def write(target, data):
                calls.append(target)
                if len(calls) == k + 1:
                    raise OSError(errno.ENOSPC, "No space left on device (simulated)")
                return real[name](target, data)
            return write

        for name in real:
            monkeypatch.setattr(report_module, name, failing(name))
        with pytest.raises(OSError, match="simulated"):
            newer.save(folder, plots=False)
        assert snapshot(folder) == before, k
        assert leftovers(tmp_path) == [], k
    monkeypatch.undo()
    newer.save(folder, plots=False)
    assert "a newer run" in (folder / "report.md").read_text() and len(snapshot(folder)) == files


def test_a_full_disk_through_the_command_line_is_one_line_and_exit_2(tmp_path, monkeypatch, capsys):
    from hatopt import cli

    monkeypatch.setenv("HATOPT_PROGRESS_LINES", "0")
    out = tmp_path / "out"
    assert run_cli("solve", HAT, "--out", out, "--no-plots").returncode == 0
    before = snapshot(out / "tutorial_bare_arm")

    def full(target, data):
        raise OSError(errno.ENOSPC, "No space left on device")

    monkeypatch.setattr(report_module, "write_text", full)
    with pytest.raises(SystemExit) as exited:
        cli.run(["solve", str(HAT), "--out", str(out), "--no-plots"])
    assert exited.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if line.strip()]
    assert lines == [f"error: cannot write {out}/tutorial_bare_arm/: No space left on device; {out}/tutorial_bare_arm/ holds its "
                     f"earlier results, unchanged (the unfinished new set was discarded)"], lines
    assert snapshot(out / "tutorial_bare_arm") == before and leftovers(out) == []


# --- killed at a stage: a process of its own -------------------------------------------------

def _run_until(args, stage: str, signum: int) -> tuple[int, list[str]]:
    """Run ``hatopt ARGS`` with progress lines, send ``signum`` once a stderr line contains
    ``stage``; return (exit code, stderr lines)."""
    code, lines, _ = signal_at_line([sys.executable, "-m", "hatopt", *args], re.escape(stage), signum,
                                    {"HATOPT_PROGRESS_LINES": "1"})
    return code, lines


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM, signal.SIGKILL])
def test_killed_while_writing_leaves_the_old_set_or_the_new_one(tmp_path, sets, signum):
    problem, old, new, _ = sets
    out = _with_old_set(sets, tmp_path)
    code, lines = _run_until(["solve", problem, "--out", out, "--no-plots"], "writing", signum)
    got = snapshot(out / "tutorial_bare_arm")
    assert got == old or _same_set(got, new), sorted(got)
    if signum == signal.SIGKILL:
        assert code == -signal.SIGKILL
    else:
        assert code in ((130 if signum == signal.SIGINT else 143), 0), lines
        assert not any("Traceback" in line for line in lines)
        if code != 0:  # (had the run finished before the signal, it exits 0)
            said = lines[-1]
            assert said.startswith("interrupted: " if signum == signal.SIGINT else "terminated (SIGTERM): "), lines
            assert ("holds the new results, complete" in said) == (got != old), said
    # the next run finds whatever the killed one left beside the folder, and removes it
    assert run_cli("solve", problem, "--out", out, "--no-plots").returncode == 0
    assert leftovers(out) == [] and _same_set(snapshot(out / "tutorial_bare_arm"), new)


def test_interrupted_while_drawing_keeps_the_old_set_and_says_so(tmp_path, sets):
    """The run of the issue: Ctrl-C during plotting used to leave new reports beside old PNGs."""
    problem, old, _, _ = sets
    out = _with_old_set(sets, tmp_path)
    code, lines = _run_until(["solve", problem, "--out", out], "drawing torques.png", signal.SIGINT)
    assert code == 130, lines
    assert lines[-1] == f"interrupted: {out}/tutorial_bare_arm/ holds its earlier results, unchanged (the unfinished new " \
                        f"set was discarded)", lines
    assert snapshot(out / "tutorial_bare_arm") == old and leftovers(out) == []


def test_sigkill_while_drawing_leaves_a_stale_folder_that_the_next_run_removes(tmp_path, sets):
    problem, old, new, _ = sets
    out = _with_old_set(sets, tmp_path)
    code, lines = _run_until(["solve", problem, "--out", out], "drawing joints.png", signal.SIGKILL)
    assert code == -signal.SIGKILL
    assert snapshot(out / "tutorial_bare_arm") == old
    assert [name.split("-")[0] for name in leftovers(out)] == [".tutorial_bare_arm.new"]  # what SIGKILL leaves
    assert run_cli("solve", problem, "--out", out, "--no-plots").returncode == 0
    assert leftovers(out) == []
    got = snapshot(out / "tutorial_bare_arm")
    assert _same_set(got, new)
