"""Independent jobs of one process (the figures of a solution, the checks of two plans) run side
by side in forked workers.

A forked worker starts with everything the parent has built (the model, the plans, matplotlib
already imported, Talos's decimated meshes), so a job needs no arguments and nothing is pickled
but its result. On one core, off Linux (macOS can fork but its system libraries are not safe to
use after it; Windows cannot), off the main thread (a Dask worker's thread), or with
``HATOPT_WORKERS=1``, the jobs run one after the other in this process, as before. A job must not
run a solver: Ipopt's MUMPS uses OpenMP, whose thread pool does not survive a fork (the
multi-start's workers are spawned for that reason); figures and checks (matplotlib, Pinocchio,
coal, NumPy) do not. Measured on 2 cores: ``hatopt solve problems/tutorial_bare_arm.yaml`` 5.3 s
end to end instead of 7.1 s (docs/measurements.md, "Figures and checks side by side").
"""

from __future__ import annotations

import multiprocessing
import os
import sys
import threading
import time
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Callable

_JOBS: dict = {}  # name -> job, read by the forked workers (set before they fork)


def worker_count(jobs: int) -> int:
    """How many workers to fork for ``jobs`` jobs: $HATOPT_WORKERS, else the usable cores (at most
    ``jobs``); 1 means no worker (this process runs them)."""
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    wanted = os.environ.get("HATOPT_WORKERS", "").strip()
    count = int(wanted) if wanted.isdigit() and int(wanted) > 0 else cores
    forkable = sys.platform.startswith("linux") and threading.current_thread() is threading.main_thread()
    return max(1, min(count, jobs)) if forkable else 1


def _run(name: str):
    """In a worker: the job ``name`` of :data:`_JOBS`, timed."""
    return _run_here(_JOBS[name])


def _run_here(job):
    started = time.perf_counter()
    return job(), time.perf_counter() - started


def run_jobs(jobs: dict[str, Callable[[], object]], on_start: Callable[[str], None] | None = None
             ) -> dict[str, tuple[object, float]]:
    """``{name: (result, seconds)}`` of every job (called with no arguments), in ``jobs``' order
    of submission (put the longest first). ``on_start(name)`` is told as each job is handed out. A
    job's exception is raised here, after the running ones finish; the others are not started."""
    count = worker_count(len(jobs))
    if count == 1:
        results = {}
        for name in jobs:
            if on_start is not None:
                on_start(name)
            results[name] = _run_here(jobs[name])
        return results
    _JOBS.clear()
    _JOBS.update(jobs)
    results, pending = {}, list(jobs)
    try:
        with ProcessPoolExecutor(count, mp_context=multiprocessing.get_context("fork")) as pool:
            running = {}
            while pending or running:
                while pending and len(running) < count:
                    name = pending.pop(0)
                    if on_start is not None:
                        on_start(name)
                    running[pool.submit(_run, name)] = name
                done, _ = wait(running, return_when=FIRST_COMPLETED)
                for future in done:
                    name = running.pop(future)
                    error = future.exception()
                    if error is not None:
                        pending.clear()
                        wait(running)
                        raise error
                    results[name] = future.result()
    finally:
        _JOBS.clear()
    return {name: results[name] for name in jobs}
