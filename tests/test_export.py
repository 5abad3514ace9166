"""`hatopt export` and `hatopt view`: a solved plan sampled for a controller, the folder served."""

from __future__ import annotations

import json
import signal
import socket
import subprocess
import sys
import urllib.request

import numpy as np
import pytest

import hatopt
from conftest import ROOT, run_cli
from hatopt.outputs.export import uniform_times

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"
RATE = 250.0


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """hat_3r on a small mesh, solved and saved (no figures) as `hatopt solve` would."""
    result = hatopt.solve(hatopt.load(HAT, transcription={"intervals": 12}))
    target = tmp_path_factory.mktemp("export") / "tutorial_bare_arm"
    result.save(target, plots=False)
    return target, result


def test_uniform_times_end_exactly_at_the_duration():
    assert np.array_equal(uniform_times(2.0, 250.0), np.arange(501) / 250.0)
    t = uniform_times(0.855, 100.0)
    assert len(t) == 87 and t[-1] == 0.855 and np.allclose(np.diff(t[:-1]), 0.01) and t[-2] == 0.85


@pytest.mark.parametrize("planner", ["collocation", "baseline"])
def test_csv_export_is_the_plan_sampled_at_the_rate(folder, tmp_path, planner):
    path, result = folder
    out = tmp_path / f"{planner}.csv"
    run = run_cli("export", path, "--planner", planner, "--rate", RATE, "--out", out)
    assert run.returncode == 0, run.stderr
    lines = out.read_text().splitlines()
    names = ["joint1", "joint2", "joint3"]  # model.names[1:] of the planar arm
    assert lines[0].split(",") == (["time_s"] + [f"{j}_pos_rad" for j in names] + [f"{j}_vel_rad_s" for j in names]
                                   + [f"{j}_acc_rad_s2" for j in names] + [f"{j}_effort_Nm" for j in names])
    table = np.array([[float(x) for x in line.split(",")] for line in lines[1:]])
    trajectory = result.trajectories[planner]
    assert table.shape == (round(trajectory.duration * RATE) + 1, 13)
    assert np.array_equal(table[:, 0], np.arange(len(table)) / RATE) and table[-1, 0] == trajectory.duration
    expected = trajectory.sample(table[:, 0])
    for k, key in enumerate(("q", "v", "a", "tau")):
        assert np.max(np.abs(table[:, 1 + 3 * k:4 + 3 * k] - expected[key])) <= 1e-12, key


def test_json_export_is_a_ros_joint_trajectory(folder):
    path, result = folder
    run = run_cli("export", path, "--rate", RATE, "--format", "json", "--out", "-")
    assert run.returncode == 0, run.stderr
    message = json.loads(run.stdout)
    assert set(message) == {"header", "joint_names", "points"}
    assert message["joint_names"] == ["joint1", "joint2", "joint3"]
    points = message["points"]
    times = np.array([p["time_from_start"]["sec"] + 1e-9 * p["time_from_start"]["nanosec"] for p in points])
    assert points[-1]["time_from_start"] == {"sec": 2, "nanosec": 0} and points[1]["time_from_start"] == {
        "sec": 0, "nanosec": 4_000_000}
    assert np.allclose(times, np.arange(len(points)) / RATE, atol=1e-9, rtol=0)
    expected = result.optimum.trajectory.sample(np.arange(len(points)) / RATE)
    for field, key in (("positions", "q"), ("velocities", "v"), ("accelerations", "a"), ("effort", "tau")):
        assert np.max(np.abs(np.array([p[field] for p in points]) - expected[key])) <= 1e-12, field


@pytest.mark.parametrize("args, fragment", [
    (["--rate", "0"], "--rate: must be a positive number of Hz, got 0"),
    (["--rate", "fast"], "--rate: expected a number of samples a second (Hz), got 'fast'"),
    (["--rate", "nan"], "--rate: must be a positive number of Hz"),
    (["--rate", "1e9"], "Hz is above the"),
])
def test_a_bad_rate_is_one_line_and_exit_2(folder, tmp_path, args, fragment):
    run = run_cli("export", folder[0], *args, "--out", tmp_path / "x.csv")
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and fragment in run.stderr, run.stderr
    assert not (tmp_path / "x.csv").exists()


def test_a_missing_or_incomplete_folder_is_one_line_and_exit_2(tmp_path):
    run = run_cli("export", tmp_path / "nowhere", "--rate", "100")
    assert run.returncode == 2 and run.stderr.strip() == f"error: {tmp_path / 'nowhere'}: no such result folder"
    run = run_cli("export", tmp_path, "--rate", "100")
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "has no report.json" in run.stderr
    assert "Traceback" not in run.stderr


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def test_view_serves_the_folder_until_ctrl_c(folder):
    path = folder[0]
    (path / "animation.html").write_text("<!doctype html><title>hatopt</title>page")  # the page is not drawn here
    port = _free_port()
    process = subprocess.Popen([sys.executable, "-m", "hatopt", "view", str(path), "--port", str(port)],
                               stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    try:
        url = process.stdout.readline().strip()
        assert url == f"http://127.0.0.1:{port}/animation.html", process.stderr.read() if process.poll() else url
        with urllib.request.urlopen(url, timeout=30) as response:
            assert response.status == 200 and response.read() == b"<!doctype html><title>hatopt</title>page"
        with urllib.request.urlopen(f"http://127.0.0.1:{port}/report.json", timeout=30) as response:
            assert json.loads(response.read())["problem"] == "tutorial_bare_arm"
        process.send_signal(signal.SIGINT)
        process.wait(timeout=30)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    stderr = process.stderr.read()
    assert process.returncode == 130, stderr
    assert "Traceback" not in stderr and stderr.strip() == f"serving {path}/ (Ctrl-C stops)"


def test_view_refuses_a_folder_without_a_page(tmp_path):
    run = run_cli("view", tmp_path)
    assert run.returncode == 2 and run.stderr.count("\n") == 1 and "has no animation.html" in run.stderr
