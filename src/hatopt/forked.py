"""Independent jobs of one process (the figures of a solution, the checks of two plans, the
multi-start's further starts and the first start's refinement beside them, the two entrants of a
lazy round's race) run side by side in forked workers.

A forked worker starts with everything the parent has built (the model, the plans, matplotlib
already imported, Talos's decimated meshes), so a job needs no arguments and nothing is pickled
but its result. On one core, off Linux (macOS can fork but its system libraries are not safe to
use after it; Windows cannot), off the main thread (a Dask worker's thread), or with
``HATOPT_WORKERS=1``, the jobs run one after the other in this process, as before. Figures, checks
(matplotlib, Pinocchio, coal, NumPy) and Ipopt solves (the multi-start's further starts) run in
them: the casadi wheel's Ipopt factorises with MUMPS on its own OpenBLAS, built with pthreads,
which re-creates its threads after a fork (only the Uno plugin links OpenMP, whose pool would
not survive one); tests/test_multistart.py checks that forked starts give the serial optima.
Measured on 2 cores: ``hatopt solve problems/tutorial_bare_arm.yaml`` 5.3 s end to end instead of
7.1 s (docs/measurements.md, "Figures and checks side by side").
"""

from __future__ import annotations

import contextlib
import contextvars
import ctypes
import multiprocessing
import os
import pickle
import signal
import sys
import threading
import time
import traceback
from concurrent.futures import FIRST_COMPLETED, ProcessPoolExecutor, wait
from typing import Callable

_JOBS: dict = {}  # name -> job, read by the forked workers (set before they fork)
_IN_WORKER = False  # set in each forked worker (see in_worker)


def forkable() -> bool:
    """Whether this process may fork workers: on Linux, on the main thread, not daemonic."""
    return (sys.platform.startswith("linux") and threading.current_thread() is threading.main_thread()
            and not multiprocessing.current_process().daemon)


def in_worker() -> bool:
    """Whether this process is one of :func:`run_jobs`' forked workers (whose siblings have the
    other cores: it forks no workers of its own for work that only pays on a free core)."""
    return _IN_WORKER


def worker_count(jobs: int, most: int | None = None) -> int:
    """How many workers to fork for ``jobs`` jobs: $HATOPT_WORKERS, else the usable cores (at most
    ``jobs``, and ``most``); 1 means no worker (this process runs them): off Linux, off the main
    thread, or in a daemonic process (a multiprocessing pool's worker, which may not have children)."""
    return max(1, min(usable_cores(), jobs, most or jobs)) if forkable() else 1


def usable_cores() -> int:
    """The cores this process may use: $HATOPT_WORKERS, else its CPU affinity (the machine's
    count off Linux); 1 inside a forked worker of :func:`run_jobs` (its siblings have the others)
    and in a daemonic process (a pool's worker, such as a Dask worker of ``hatopt sweep``)."""
    if _IN_WORKER or multiprocessing.current_process().daemon:
        return 1
    try:
        cores = len(os.sched_getaffinity(0))
    except AttributeError:  # not Linux
        cores = os.cpu_count() or 1
    wanted = os.environ.get("HATOPT_WORKERS", "").strip()
    return int(wanted) if wanted.isdigit() and int(wanted) > 0 else cores


def _timed(job):
    """``(job(), seconds)``, run in an empty context, here or in a worker alike: the parent's
    progress callbacks (``pipeline.stages``) are announced by the parent, never by a job (a worker
    printing through its copy of a live console could wait for ever on a lock held at the fork)."""
    started = time.perf_counter()
    return contextvars.Context().run(job), time.perf_counter() - started


_PR_SET_PDEATHSIG = 1  # prctl(2): the signal a process gets when the thread that forked it ends


def _worker_start(parent: int) -> None:
    """In each worker: it dies with the parent (killed, say by SIGKILL, the parent cannot stop its
    workers, and they would live on holding its stdout and its half-written folder: the kernel
    sends them SIGKILL); Ctrl-C is the parent's to handle (it stops the workers); SIGTERM ends a
    worker as it would any process, not through the parent's handler."""
    global _IN_WORKER
    _IN_WORKER = True
    with contextlib.suppress(OSError, AttributeError):
        ctypes.CDLL(None, use_errno=True).prctl(_PR_SET_PDEATHSIG, signal.SIGKILL)
    if os.getppid() != parent:  # the parent died before prctl took effect
        os._exit(1)
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _run(name: str):
    """In a worker: the job ``name`` of :data:`_JOBS`, :func:`_timed`. ``(True, (result, seconds))``,
    or ``(False, error)``: the job's exception, or a RuntimeError with its words where it would not
    survive pickling (an exception whose constructor takes other arguments)."""
    try:
        return True, _timed(_JOBS[name])
    except Exception as error:
        try:
            pickle.loads(pickle.dumps(error))
            return False, error
        except Exception:
            text = "".join(traceback.format_exception_only(type(error), error)).strip()
            return False, RuntimeError(f"{name}: {text}")


def run_jobs(jobs: dict[str, Callable[[], object]], on_start: Callable[[str], None] | None = None,
             parallel: bool = True, workers: int | None = None,
             on_done: Callable[[str, tuple], None] | None = None,
             deadline: float | None = None,
             stop_when: Callable[[dict], bool] | None = None) -> dict[str, tuple[object, float]]:
    """``{name: (result, seconds)}`` of every job (called with no arguments), in ``jobs``' order
    of submission (put the longest first). ``on_start(name)`` is told, in this process, as each job
    is handed out, ``on_done(name, (result, seconds))`` as each one's result arrives. A job's
    exception is raised here, after the running ones finish; the others are not started. An
    interruption here (Ctrl-C, SIGTERM) stops the workers at once. ``parallel`` false: one after
    the other here, whatever the machine; ``workers``: at most that many. ``deadline``
    (``time.monotonic()``): jobs not begun by then are not started and, in workers, running ones
    are stopped; the answer then holds only the jobs that finished. ``stop_when(results)``, asked
    after each job ends: True stops the rest the same way (jobs still wanted must not be left)."""
    count = worker_count(len(jobs), workers) if parallel else 1
    late = (lambda: False) if deadline is None else (lambda: time.monotonic() > deadline)
    if count == 1:
        results = {}
        for name in jobs:
            if late():
                break
            if on_start is not None:
                on_start(name)
            results[name] = _timed(jobs[name])
            if on_done is not None:
                on_done(name, results[name])
            if stop_when is not None and stop_when(results):
                break
        return results
    _JOBS.clear()
    _JOBS.update(jobs)
    results, pending = {}, list(jobs)
    pool = ProcessPoolExecutor(count, mp_context=multiprocessing.get_context("fork"), initializer=_worker_start,
                               initargs=(os.getpid(),))
    try:
        running = {}
        while (pending and not late()) or running:
            while pending and len(running) < count and not late():
                name = pending.pop(0)
                if on_start is not None:
                    on_start(name)
                running[pool.submit(_run, name)] = name
            timeout = None if deadline is None else max(0.0, deadline - time.monotonic())
            done, _ = wait(running, timeout=timeout, return_when=FIRST_COMPLETED)
            if not done and late():  # past the deadline: the running jobs are abandoned
                _stop(pool)
                return {name: results[name] for name in jobs if name in results}
            for future in done:
                name = running.pop(future)
                ok, value = future.result()
                if not ok:
                    pending.clear()
                    wait(running)
                    raise value
                results[name] = value
                if on_done is not None:
                    on_done(name, value)
            if stop_when is not None and running and stop_when(results):
                _stop(pool)
                return {name: results[name] for name in jobs if name in results}
    except BaseException:
        _stop(pool)
        raise
    finally:
        _JOBS.clear()
    pool.shutdown(wait=True)
    return {name: results[name] for name in jobs if name in results}


def _stop(pool: ProcessPoolExecutor) -> None:
    """Terminate the pool's workers and shut it down, running jobs abandoned."""
    for process in list(getattr(pool, "_processes", {}).values()):
        process.terminate()
    pool.shutdown(wait=True, cancel_futures=True)
