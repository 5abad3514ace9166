"""Jobs side by side in forked workers (hatopt.forked): the same results as one after the other."""

from __future__ import annotations

import os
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
