"""Hostile paths, environments and scenes: one line, the right exit code, nothing written.

The command line runs in this process (``cli.run``, as the console script calls it) so that
each case costs no interpreter start; what a user sees is the same: the exit code, stderr's
lines, and the files on disk before and after (byte for byte).

* output paths: ``--out ''``, a regular file on the way, ``OUT/NAME`` a file, a folder that
  cannot be written, ``comparison.md`` a folder → exit 2, one line naming the path;
* options: ``eom --seed -1`` → exit 2, one line (click's usage block is one line too);
* the compile cache: ``HATOPT_CACHE_DIR`` a file, a ``CC`` that exits 0 without output or
  writes garbage, a damaged library in the cache → a one-line note, the plain solver, and
  nothing broken left in (or loaded from) the cache;
* scenes no motion can clear: an obstacle on the shoulder, around the start, over the goal,
  ``margin_m: 1e308``, ``link_radius_m: 1e9`` → exit 1, ``impossible: true`` and the reason
  in report.json, diagnosed before any solver ran.
"""

from __future__ import annotations

import json
import os
import stat
from pathlib import Path

import casadi as ca
import pytest

from conftest import ROOT
from hatopt import cli
from hatopt.planners import compiled

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"
HEAD = ROOT / "problems" / "hat_3r_head.yaml"
TORSO = "torso: {type: box, center_m: [-0.2, -0.25], size_m: [0.24, 0.5]}"


@pytest.fixture(autouse=True)
def _quiet(monkeypatch):
    monkeypatch.setenv("HATOPT_PROGRESS_LINES", "0")


def hatopt(capsys, *args) -> tuple[int, list[str], str]:
    """Run the command line in this process: (exit code, non-empty stderr lines, stdout)."""
    with pytest.raises(SystemExit) as exited:
        cli.run([str(a) for a in args])
    captured = capsys.readouterr()
    code = exited.value.code
    return (0 if code is None else code), [line for line in captured.err.splitlines() if line.strip()], \
        captured.out


def tree(folder: Path) -> dict[str, bytes]:
    """Every file under ``folder`` (relative name → bytes); folders as None."""
    return {str(p.relative_to(folder)): (p.read_bytes() if p.is_file() else None)
            for p in sorted(folder.rglob("*"))}


def refused(code, lines, fragment) -> None:
    assert code == 2, lines
    assert len(lines) == 1 and lines[0].startswith("error: ") and fragment in lines[0], lines
    assert "Traceback" not in lines[0]


# --- output paths ----------------------------------------------------------------------------

def test_an_empty_out_is_refused(capsys, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    code, lines, _ = hatopt(capsys, "solve", HAT, "--out", "", "--no-plots")
    refused(code, lines, "--out: an empty path")
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("case", ["below_a_file", "name_is_a_file"])
def test_out_where_a_file_is_is_refused_and_nothing_changes(capsys, tmp_path, case):
    (tmp_path / "afile").write_text("x")
    out = tmp_path / "afile" / "sub" if case == "below_a_file" else tmp_path
    if case == "name_is_a_file":
        (tmp_path / "tutorial_bare_arm").write_text("a file where the result folder goes")
    before = tree(tmp_path)
    code, lines, _ = hatopt(capsys, "solve", HAT, "--out", out, "--no-plots")
    fragment = "afile is a file, not a folder" if case == "below_a_file" else "tutorial_bare_arm is a file, not a result folder"
    refused(code, lines, fragment)
    assert lines[0].endswith("nothing written")
    assert tree(tmp_path) == before


def test_an_out_that_cannot_be_written_is_refused_before_solving(capsys, tmp_path, monkeypatch):
    """A read-only folder (root writes anyway, so the permission check is what is tested as root)."""
    locked = tmp_path / "locked"
    locked.mkdir()
    locked.chmod(stat.S_IRUSR | stat.S_IXUSR)
    if os.geteuid() == 0:  # root ignores the mode: make the check see what a user would
        real = os.access
        monkeypatch.setattr(os, "access", lambda path, mode, **kw: (
            False if Path(path) == locked and mode & os.W_OK else real(path, mode)))
    try:
        code, lines, _ = hatopt(capsys, "solve", HAT, "--out", locked, "--no-plots")
        refused(code, lines, f"{locked} is not writable (permission denied)")
        assert list(locked.iterdir()) == []
    finally:
        locked.chmod(stat.S_IRWXU)


def test_a_permission_error_while_writing_is_one_line(capsys, tmp_path, monkeypatch):
    """Permissions that change between the check and the writing: still one line, exit 2."""
    from hatopt.outputs import report

    def denied(target, data):
        raise PermissionError(13, "Permission denied")

    monkeypatch.setattr(report, "write_text", denied)
    code, lines, _ = hatopt(capsys, "solve", HAT, "--out", tmp_path, "--no-plots")
    refused(code, lines, f"cannot write {tmp_path}/tutorial_bare_arm/: Permission denied; {tmp_path}/tutorial_bare_arm/ holds its earlier")
    assert list(tmp_path.iterdir()) == []


def test_compare_refuses_a_comparison_md_that_is_a_folder_before_solving(capsys, tmp_path):
    (tmp_path / "comparison.md").mkdir()
    code, lines, _ = hatopt(capsys, "compare", HAT, "--out", tmp_path)
    refused(code, lines, "comparison.md is a folder, not a file")
    assert tree(tmp_path) == {"comparison.md": None}


def test_a_seed_out_of_range_is_one_line(capsys):
    code, lines, _ = hatopt(capsys, "eom", "--seed", "-1")
    refused(code, lines, "Invalid value for '--seed': -1 is not in the range")


# --- the compile cache ------------------------------------------------------------------------

def _tiny_nlp():
    x = ca.SX.sym("x", 2)
    return {"x": x, "p": ca.SX(0, 1), "f": ca.sumsqr(x - 1), "g": x[0] + x[1]}


OPTIONS = {"print_time": False, "ipopt": {"print_level": 0}}


def _solves(solver) -> bool:
    return abs(float(solver(x0=[0, 0], lbg=-10, ubg=10)["f"])) < 1e-9


def _script(path: Path, text: str) -> str:
    path.write_text("#!/bin/sh\n" + text)
    path.chmod(0o755)
    return str(path)


@pytest.mark.parametrize("compiler,note", [
    ("exit 0\n", "exited 0 but wrote no library"),
    ('while [ $# -gt 0 ]; do if [ "$1" = -o ]; then shift; echo garbage > "$1"; fi; shift; done\n',
     "wrote a file that does not load as a library"),
])
def test_a_compiler_that_lies_leaves_nothing_in_the_cache(tmp_path, monkeypatch, compiler, note):
    monkeypatch.setenv("CC", _script(tmp_path / "cc", compiler))
    cache = tmp_path / "cache"
    solver, info = compiled.compiled_nlpsol("tiny", "ipopt", _tiny_nlp(), OPTIONS, folder=cache)
    assert info["library"] is None and note in info["note"] and "\n" not in info["note"]
    assert _solves(solver)  # the plain solver
    assert not any(cache.rglob("*.so"))


def test_a_damaged_library_in_the_cache_is_discarded_and_rebuilt(tmp_path):
    """A file under the library's name that does not load (half written by a killed older
    version, garbage from a lying compiler) is deleted, never given to the solver, and rebuilt.
    (Damaged before this process loads it: a library already loaded is not read again.)"""
    cache = tmp_path / "cache"
    cache.mkdir()
    nlp = _tiny_nlp()
    library = cache / f"nlp_ipopt_{compiled.library_key('ipopt', nlp, OPTIONS)}.so"
    library.write_bytes(b"garbage: half a library")
    solver, info = compiled.compiled_nlpsol("tiny", "ipopt", nlp, OPTIONS, folder=cache)
    assert info["compiled_now"] and info["library"] == str(library) and _solves(solver)
    assert library.read_bytes()[:4] == b"\x7fELF"
    assert sorted(p.name for p in cache.iterdir()) == [library.name]  # no temporary files left


def test_a_cache_dir_that_is_a_file_is_a_note(tmp_path, monkeypatch):
    cache = tmp_path / "cache"
    cache.write_text("not a folder")
    monkeypatch.setenv("HATOPT_CACHE_DIR", str(cache))
    solver, info = compiled.compiled_nlpsol("tiny", "ipopt", _tiny_nlp(), OPTIONS)
    assert info["library"] is None and f"the compile cache {cache} is a file, not a folder" in info["note"]
    assert _solves(solver) and cache.read_text() == "not a folder"


# --- scenes no motion can clear ------------------------------------------------------------

SCENES = {
    "shoulder": (TORSO, "torso: {type: box, center_m: [0.0, 0.0], size_m: [0.1, 0.1]}",
                 "obstacle 'torso' contains the shoulder (0.05 m deep), which never moves (joint 1)"),
    "start": (TORSO, "torso: {type: circle, center_m: [0.4, 0.0], radius_m: 0.05}",
              "at the start, link1 and torso overlap by"),
    "goal": (TORSO, "torso: {type: circle, center_m: [0.0, 0.5], radius_m: 0.05}",
             "at the goal, every configuration of the goal pose is too close to an obstacle (elbow-down: "),
    "margin": ("margin_m: 0.02 ", "margin_m: 1.0e308 ", "scene.link_radius_m + scene.margin_m = 1e+308 m from it "
                                                         "there: no motion keeps the clearance"),
    "link_radius": ("link_radius_m: 0.025 ", "link_radius_m: 1.0e9 ", "scene.link_radius_m + scene.margin_m = "
                                                                      "1e+09 m"),
}


@pytest.mark.parametrize("case", sorted(SCENES))
def test_a_scene_no_motion_can_clear_is_impossible_before_solving(capsys, tmp_path, monkeypatch, case):
    old, new, reason = SCENES[case]
    text = HEAD.read_text()
    assert old in text
    path = tmp_path / "scene.yaml"
    path.write_text(text.replace(old, new))

    def no_solver(*args, **kwargs):
        raise AssertionError("the solver ran")

    monkeypatch.setattr("hatopt.pipeline.plan", no_solver)
    code, lines, _ = hatopt(capsys, "solve", path, "--out", tmp_path / "out", "--no-plots")
    assert code == 1, lines
    assert lines[0].startswith(f"impossible: {path}: ") and reason in lines[0], lines
    assert lines[-1] == f"wrote the reasons to {tmp_path}/out/hat_3r_head/report.json"
    report = json.loads((tmp_path / "out" / "hat_3r_head" / "report.json").read_text())
    assert report["impossible"] is True and any(reason in r for r in report["reasons"]), report["reasons"]


def test_pareto_on_a_blocked_shoulder_is_impossible_in_one_line(capsys, tmp_path):
    path = tmp_path / "scene.yaml"
    old, new, reason = SCENES["shoulder"]
    path.write_text(HEAD.read_text().replace(old, new))
    code, lines, _ = hatopt(capsys, "pareto", path, "--out", tmp_path / "out", "--points", "2")
    assert code == 1 and len(lines) == 1 and lines[0].startswith(f"impossible: {path}: ") and reason in lines[0], \
        lines


# --- the budget: the cost is known before work starts ----------------------------------------

BUDGET_CASES = {
    "intervals": ("intervals: 50", "intervals: 5000", "transcription.intervals: the problem is too large"),
    "radau": ("method: hermite-simpson\n  intervals: 50", "method: radau\n  degree: 9\n  intervals: 1000",
              "transcription.intervals: the problem is too large"),
    # with obstacles: coal's clearance checks at 1 kHz over 10 000 s (the RK4 replay alone is bounded)
    "duration": ("duration_s: 2.0 ", "duration_s: 10000.0 ", "duration_s: the problem is too large"),
    "rk4_step": ("solver:\n", "verify: {rk4_step_s: 1.0e-9}\nsolver:\n", "verify.rk4_step_s: the problem is too large"),
    "refinement": ("solver:\n", "refine: {tolerance: 1.0e-300, max_intervals: 5000}\nsolver:\n",
                   "refine.max_intervals: the problem is too large"),
}


@pytest.mark.parametrize("case", sorted(BUDGET_CASES))
def test_a_problem_beyond_the_budget_is_refused_before_any_work(capsys, tmp_path, case):
    old, new, fragment = BUDGET_CASES[case]
    path = tmp_path / "big.yaml"
    text = (HEAD if case == "duration" else HAT).read_text()
    assert old in text
    path.write_text(text.replace(old, new, 1))
    code, lines, _ = hatopt(capsys, "validate", path)
    refused(code, lines, f"{path}: {fragment}")
    assert "estimated before any work" in lines[0] and "--budget " in lines[0]
    allowed = lines[0].rsplit("--budget ", 1)[1]
    code, lines, out = hatopt(capsys, "validate", path, "--budget", allowed)
    assert code == 0 and "ok (" in out, lines
    code, lines, _ = hatopt(capsys, "solve", path, "--out", tmp_path / "out")
    refused(code, lines, fragment)
    assert not (tmp_path / "out").exists()


def test_many_obstacles_are_refused_naming_the_scene(capsys, tmp_path):
    circles = "".join(f"    c{i}: {{type: circle, center_m: [{1.5 + 0.1 * (i % 10):.2f}, {-1 + 0.1 * (i // 10):.2f}], "
                      f"radius_m: 0.02}}\n" for i in range(40))
    path = tmp_path / "crowd.yaml"
    path.write_text(HEAD.read_text().replace(f"    {TORSO}", f"    {TORSO}\n{circles}", 1))
    code, lines, _ = hatopt(capsys, "validate", path)
    refused(code, lines, "scene.obstacles: the problem is too large")


def test_the_shipped_problems_fit_the_default_budget():
    from hatopt.problem import load_problem
    from hatopt.problem.budget import MAX_SECONDS, check_budget

    for path in sorted((ROOT / "problems").glob("*.yaml")):
        assert check_budget(load_problem(path), str(path)).seconds < MAX_SECONDS, path  # hat_3r: 48 s
