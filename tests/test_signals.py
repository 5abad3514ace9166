"""SIGINT and SIGTERM at any moment: one line, exit code 130 or 143, no traceback, nothing written.

Each signal goes at a moment the process announces on stderr, never after a guessed sleep:
while Python still imports (``-X importtime`` prints a line as each module finishes; the
signal goes once ``click`` has, well before CasADi and Pinocchio have), and while the solver
iterates (the progress line of an iteration).
"""

from __future__ import annotations

import re
import signal
import sys

import pytest

from conftest import ROOT, signal_at_line

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"
EXIT = {signal.SIGINT: 130, signal.SIGTERM: 143}


def _signalled(command: list, pattern: str, signum: int, env=None) -> tuple[int, list[str], str]:
    """Start ``command``, send ``signum`` at the first stderr line matching ``pattern``; return
    (exit code, stderr lines, stdout)."""
    return signal_at_line(command, pattern, signum, env)


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_while_python_imports_is_one_line(signum):
    code, lines, stdout = _signalled([sys.executable, "-X", "importtime", "-m", "hatopt", "validate", HAT],
                                     r"\|\s+click$", signum)
    ours = [line for line in lines if not line.startswith("import time:")]
    assert code == EXIT[signum], lines[-5:]
    word = "interrupted" if signum == signal.SIGINT else "terminated (SIGTERM)"
    assert ours == [f"{word} while starting: nothing written"], ours
    assert not any("Traceback" in line or "KeyboardInterrupt" in line for line in lines)
    assert "ok" not in stdout  # it was still starting: validate never ran
    assert not any(re.search(r"\|\s+casadi$", line) for line in lines)  # the heavy imports had not finished


def test_sigterm_while_the_solver_iterates_exits_143_and_writes_nothing(tmp_path):
    """hat_3r at 200 intervals: built in ~2 s, ~30 iterations of ~25 ms, so the solve is still
    running when the signal lands on the first iteration's line (had it finished: exit 0)."""
    path = tmp_path / "hat.yaml"
    path.write_text(HAT.read_text().replace("intervals: 50", "intervals: 200"))
    out = tmp_path / "out"
    code, lines, stdout = _signalled([sys.executable, "-m", "hatopt", "solve", path, "--out", out, "--no-plots"],
                                     r" iteration 1(:|$)", signal.SIGTERM, env={"HATOPT_PROGRESS_LINES": "1"})
    assert code == 143, lines
    progress = re.compile(r"^\d\d:\d\d:\d\d tutorial_bare_arm: ")
    others = [line for line in lines if not progress.match(line)]
    assert others == ["terminated (SIGTERM): the problem being solved wrote nothing; earlier results are intact"], \
        lines
    assert stdout == "" and not out.exists()


@pytest.mark.parametrize("signum", [signal.SIGINT, signal.SIGTERM])
def test_a_signal_in_a_command_without_its_own_handling_is_one_line(signum, tmp_path):
    """`hatopt view` serves until stopped: SIGINT ends it with 130 (as before), SIGTERM with 143."""
    folder = tmp_path / "r"
    folder.mkdir()
    (folder / "animation.html").write_text("<html></html>")
    code, lines, _ = _signalled([sys.executable, "-m", "hatopt", "view", folder, "--port", "0"],
                                r"^serving ", signum)
    assert code == EXIT[signum], lines
    assert not any("Traceback" in line for line in lines)
