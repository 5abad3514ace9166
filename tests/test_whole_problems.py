"""Whole problems drawn at random, valid and near-valid, through ``hatopt solve``.

Every drawn problem is a planar arm with its limits, start, goal, duration, mesh, hat and
sometimes an obstacle; a near-valid one has one thing broken the way a user would break it
(a link count the IK does not cover, a length in the wrong unit, a hat no rigid body is, an
obstacle on the shoulder, an absurd duration, a start outside its limits). Whatever is drawn:

* the exit code is 0, 1 or 2 and nothing is raised (no traceback);
* each run ends within a bounded time;
* the result folder is a consistent set: exit 2 wrote nothing; otherwise the folder holds
  exactly the files of one run (the impossible problem's three, or the seven of a plan),
  report.json reads back, and nothing is left beside it.
"""

from __future__ import annotations

import contextlib
import io
import json
import math
import os
import tempfile
import time
from pathlib import Path

import numpy as np
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from hatopt import cli

PLAN_FILES = {"report.json", "report.md", "problem.json", "plans.npz", "timings.json", "trajectory_baseline.csv",
              "trajectory_collocation.csv"}
IMPOSSIBLE_FILES = {"report.json", "report.md", "problem.json"}
MAX_SECONDS_PER_RUN = 60

unit = st.floats(0.0, 1.0)


@st.composite
def planar_problem(draw) -> dict:
    """A planar problem of 2 or 3 links, drawn so that it is often solvable: the goal is the
    gripper's pose at a configuration within the limits, the motors can hold the arm, and the
    duration leaves the joints time; sometimes an obstacle somewhere. (Solvable or not, each
    drawn value is within its physical range; near-valid ones come from :func:`_break`.)"""
    n = draw(st.sampled_from([2, 3]))
    lengths = [round(draw(st.floats(0.05, 0.6)), 3) for _ in range(n)]
    masses = [round(draw(st.floats(0.05, 2.0)), 3) for _ in range(n)]
    hat = round(draw(st.floats(0.0, 0.5)), 3)
    lower = [round(draw(st.floats(-175, -60)), 1) for _ in range(n)]
    upper = [round(draw(st.floats(60, 175)), 1) for _ in range(n)]
    start = [round(lo + draw(st.floats(0.1, 0.9)) * (hi - lo), 1) for lo, hi in zip(lower, upper)]
    end = [round(lo + draw(st.floats(0.1, 0.9)) * (hi - lo), 1) for lo, hi in zip(lower, upper)]
    angles = np.cumsum(np.radians(end))
    tip = [float(np.sum(np.array(lengths) * np.cos(angles))), float(np.sum(np.array(lengths) * np.sin(angles)))]
    holding = 9.81 * (sum(masses) + hat) * sum(lengths)  # more than gravity can ask of any joint
    velocity = round(draw(st.floats(1.0, 10.0)), 2)
    travel = max(abs(a - b) for a, b in zip(start, end)) * math.pi / 180 / velocity
    problem = {
        "name": "drawn",
        "robot": {
            "link_lengths_m": lengths,
            "link_masses_kg": masses,
            "joint_limits": {"lower_deg": lower, "upper_deg": upper, "velocity_rad_s": velocity,
                             "torque_Nm": [round(holding * draw(st.floats(1.2, 4.0)), 2) for _ in range(n)]},
        },
        "hat": {"mass_kg": hat},
        "start": {"q_deg": start},
        "goal": {"position_m": [round(tip[0], 6), round(tip[1], 6)],
                 "orientation_deg": round(math.degrees(float(angles[-1])), 4)},  # (a 2-link arm ignores it)
        "duration_s": round(max(0.5, travel * draw(st.floats(1.5, 4.0))), 2),
        "transcription": {"intervals": draw(st.integers(5, 25))},
        "solver": {"max_iter": 150},
    }
    if draw(st.booleans()):
        problem["scene"] = {"obstacles": {"ball": {"type": "circle",
                                                   "center_m": [round(draw(st.floats(-1, 1)), 2),
                                                                round(draw(st.floats(-1, 1)), 2)],
                                                   "radius_m": round(draw(st.floats(0.02, 0.3)), 3)}}}
    return problem


def _break(problem: dict, how: str) -> dict:
    robot = problem["robot"]
    if how == "four_links":
        n = 4
        robot["link_lengths_m"] = robot["link_lengths_m"][:1] * n
        robot["link_masses_kg"] = robot["link_masses_kg"][:1] * n
        robot["joint_limits"].update(lower_deg=-180, upper_deg=180, torque_Nm=10.0)
        problem["start"]["q_deg"] = [0.0] * n
    elif how == "millimetres":
        robot["link_lengths_m"] = [1000 * x for x in robot["link_lengths_m"]]
    elif how == "hat_inertia":
        problem["hat"]["inertia_kg_m2"] = [1.0, 1e-6, 1e-6]
    elif how == "shoulder_obstacle":
        problem["scene"] = {"obstacles": {"wall": {"type": "box", "center_m": [0.0, 0.0], "size_m": [0.2, 0.2]}}}
    elif how == "long":
        problem["duration_s"] = 1.0e7
    elif how == "start_outside":
        problem["start"]["q_deg"][0] = robot["joint_limits"]["lower_deg"][0] - 10
    elif how == "zero_torque":
        robot["joint_limits"]["torque_Nm"][0] = 0
    return problem


BREAKS = ["four_links", "millimetres", "hat_inertia", "shoulder_obstacle", "long", "start_outside", "zero_torque"]


def _solve(problem: dict, folder: Path) -> tuple[int, str, float]:
    path = folder / "drawn.yaml"
    path.write_text(yaml.safe_dump(problem, sort_keys=False))
    stderr, stdout = io.StringIO(), io.StringIO()
    started = time.perf_counter()
    code = 0
    with contextlib.redirect_stderr(stderr), contextlib.redirect_stdout(stdout):
        try:
            cli.run(["solve", str(path), "--out", str(folder / "out"), "--no-plots"])
        except SystemExit as exited:
            code = 0 if exited.code is None else exited.code
    return code, stderr.getvalue() + stdout.getvalue(), time.perf_counter() - started


def _check(code: int, output: str, elapsed: float, out: Path) -> None:
    assert code in (0, 1, 2), output
    assert "Traceback" not in output, output
    assert elapsed < MAX_SECONDS_PER_RUN, elapsed
    if code == 2:
        assert not out.exists() or not any(out.iterdir()), output  # refused: nothing written
        return
    folder = out / "drawn"
    names = {p.name for p in folder.iterdir()}
    report = json.loads((folder / "report.json").read_text())
    assert names == (IMPOSSIBLE_FILES if report.get("impossible") else PLAN_FILES), names
    assert [p.name for p in out.iterdir()] == ["drawn"]  # no staging folder left beside it


@settings(max_examples=20, deadline=None, suppress_health_check=[HealthCheck.too_slow], derandomize=True)
@given(planar_problem(), st.sampled_from([None] * len(BREAKS) + BREAKS))  # half of them unbroken
def test_a_drawn_problem_ends_with_0_1_or_2_and_a_consistent_result_set(problem, broken):
    if broken is not None:
        problem = _break(problem, broken)
    previous = os.environ.get("HATOPT_PROGRESS_LINES")
    os.environ["HATOPT_PROGRESS_LINES"] = "0"
    try:
        with tempfile.TemporaryDirectory() as tmp:
            code, output, elapsed = _solve(problem, Path(tmp))
            _check(code, output, elapsed, Path(tmp) / "out")
    finally:
        if previous is None:
            os.environ.pop("HATOPT_PROGRESS_LINES", None)
        else:
            os.environ["HATOPT_PROGRESS_LINES"] = previous
