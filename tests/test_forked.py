"""Jobs side by side in forked workers (hatopt.forked): the same results as one after the other."""

from __future__ import annotations

import contextvars
import multiprocessing
import os
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from hatopt import forked

BIG = np.arange(200_000.0)  # built before the fork: a worker starts with it


def _jobs():
    return {"sum": lambda: (float(BIG.sum()), os.getpid()), "square": lambda: (7 * 7, os.getpid()),
            "slice": lambda: (float(BIG[-1]), os.getpid())}


@pytest.mark.skipif(forked.worker_count(2) < 2, reason="one usable core: the jobs run in this process")
def test_jobs_run_in_workers_and_give_what_they_give_here(monkeypatch):
    started = []
    side_by_side = forked.run_jobs(_jobs(), started.append)
    monkeypatch.setenv("HATOPT_WORKERS", "1")
    here = forked.run_jobs(_jobs())
    assert list(side_by_side) == list(here) == ["sum", "square", "slice"] and started == list(here)
    assert [value for (value, _), _ in side_by_side.values()] == [value for (value, _), _ in here.values()]
    assert {pid for (_, pid), _ in side_by_side.values()} - {os.getpid()}  # some ran in a worker
    assert {pid for (_, pid), _ in here.values()} == {os.getpid()}
    assert all(seconds >= 0 for _, seconds in side_by_side.values())


@pytest.mark.parametrize("workers", ["1", "2"])
def test_a_failing_job_raises_its_own_error_and_stops_the_rest(monkeypatch, tmp_path, workers):
    monkeypatch.setenv("HATOPT_WORKERS", workers)
    target = tmp_path / "never"

    def fail():
        raise PermissionError(13, "Permission denied", str(tmp_path / "figure.png"))

    with pytest.raises(PermissionError, match="Permission denied"):
        forked.run_jobs({"fail": fail, "busy": lambda: time.sleep(0.3), "later": lambda: target.write_text("x")})
    assert not target.exists()  # still waiting for a worker when the failure came: never started


def test_worker_count_follows_the_setting_and_the_jobs(monkeypatch):
    monkeypatch.setenv("HATOPT_WORKERS", "1")
    assert forked.worker_count(5) == 1
    monkeypatch.setenv("HATOPT_WORKERS", "8")
    assert forked.worker_count(3) in (3, 1)  # 1 only where fork is unavailable
    monkeypatch.setenv("HATOPT_WORKERS", "not a number")
    assert 1 <= forked.worker_count(4) <= 4


class _UnpicklableError(Exception):
    """An exception pickle cannot carry (it holds a lock), however the process pickles exceptions
    (distributed, loaded by the sweep tests, installs tblib's pickling, which rebuilds most)."""

    def __init__(self, folder, source):
        super().__init__(f"{folder} holds the results of {source}")
        self.lock = threading.Lock()


@pytest.mark.parametrize("workers", ["1", "2"])
def test_jobs_see_none_of_the_callers_context_and_are_announced_here(monkeypatch, workers):
    monkeypatch.setenv("HATOPT_WORKERS", workers)
    progress = contextvars.ContextVar("progress", default=None)
    progress.set("the caller's")
    announced = []
    seen = forked.run_jobs({"a": lambda: progress.get(), "b": lambda: progress.get()}, announced.append)
    assert [value for value, _ in seen.values()] == [None, None] and announced == ["a", "b"]
    assert progress.get() == "the caller's"


@pytest.mark.skipif(forked.worker_count(2) < 2, reason="one usable core: the jobs run in this process")
def test_an_error_pickle_cannot_carry_still_comes_back_in_words_and_no_worker_is_left():
    def fail():
        raise _UnpicklableError("results/hat_3r", "problems/other.yaml")

    with pytest.raises(RuntimeError, match="figure.png: .*_UnpicklableError: results/hat_3r holds the results of"):
        forked.run_jobs({"figure.png": fail, "other": lambda: 1})
    assert not multiprocessing.active_children()


def _count_in_a_daemon(_):
    return forked.worker_count(4)


def test_a_daemonic_process_runs_its_jobs_itself():
    with multiprocessing.get_context("fork").Pool(1) as pool:  # its workers are daemonic
        assert pool.map(_count_in_a_daemon, [0]) == [1]


@pytest.mark.skipif(forked.worker_count(2) < 2, reason="one usable core: the jobs run in this process")
def test_workers_die_with_a_killed_parent(tmp_path):
    """A parent killed outright (SIGKILL: no handler runs) takes its workers with it; otherwise
    they live on, holding its stdout open (a caller reading it to the end waits for ever)."""
    script = tmp_path / "parent.py"
    script.write_text(
        "import os, time\n"
        "from hatopt import forked\n"
        "def job():\n"
        "    os.write(1, f'{os.getpid()}\\n'.encode())  # one write: the two workers' lines never interleave\n"
        "    time.sleep(60)\n"
        "forked.run_jobs({'a': job, 'b': job})\n")
    parent = subprocess.Popen([sys.executable, str(script)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                              text=True, env={**os.environ, "HATOPT_WORKERS": "2"})
    lines = [parent.stdout.readline() for _ in range(2)]
    if not all(line.strip().isdigit() for line in lines):
        parent.kill()
        pytest.fail(f"the workers did not start: {lines}, stderr: {parent.communicate()[1][-2000:]}")
    workers = [int(line) for line in lines]
    parent.kill()
    parent.wait(timeout=10)
    deadline = time.monotonic() + 10
    while time.monotonic() < deadline and any(_alive(pid) for pid in workers):
        time.sleep(0.05)
    assert not any(_alive(pid) for pid in workers)
    assert parent.stdout.read() == ""  # end of file: nobody holds the pipe any more


def _alive(pid: int) -> bool:
    try:
        with open(f"/proc/{pid}/stat") as stat:
            return stat.read().split(")")[-1].split()[0] != "Z"  # a zombie has ended
    except FileNotFoundError:
        return False


@pytest.mark.skipif(forked.worker_count(2) < 2, reason="one usable core: the jobs run in this process")
def test_at_the_deadline_running_jobs_are_stopped_and_waiting_ones_never_start(tmp_path):
    target = tmp_path / "never"
    done = []
    began = time.monotonic()
    results = forked.run_jobs({"quick": lambda: 1, "slow": lambda: time.sleep(30), "slower": lambda: time.sleep(30),
                               "later": lambda: target.write_text("x")},
                              on_done=lambda name, value: done.append((name, value[0])), workers=2,
                              deadline=time.monotonic() + 1.0)
    assert time.monotonic() - began < 10  # not the 30 s the running jobs would take
    assert list(results) == ["quick"] and results["quick"][0] == 1 and done == [("quick", 1)]
    assert not target.exists()


def test_past_the_deadline_nothing_starts_here_either(monkeypatch):
    monkeypatch.setenv("HATOPT_WORKERS", "1")
    assert forked.run_jobs({"a": lambda: 1}, deadline=time.monotonic() - 1.0) == {}
