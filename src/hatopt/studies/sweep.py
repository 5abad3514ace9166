"""The sweep engine: every variant solved as ``hatopt solve`` solves it, on Dask distributed.

The client (``hatopt sweep``) checks the sweep file, makes the variants, drops those whose
result is already in ``OUT/variants/`` (a rerun resumes), groups the rest by NLP structure
(:func:`structure_key`) and submits one task per chunk of a group. A worker solves its chunk's
variants one after the other (:func:`solve_chunk`): precheck, both planners, both verified,
no plots, no files. The solvers a worker builds stay in its process (``planners.backends``
keeps them by the NLP's hash, and the problem's data are NLP parameters), so the variants of a
group after the first skip the derivatives' build. The client writes each result atomically
as it arrives (``as_completed``), once per hash; a worker that dies loses only the chunk it
was solving, which the scheduler gives to another worker.

Only problem mappings go to the workers and only results (report figures, no trajectories)
come back: workers need hatopt installed, not the sweep's files or a shared disk.
"""

from __future__ import annotations

import contextlib
import hashlib
import logging
import math
import os
import random
import socket
import sys
import threading
import time
import uuid
from collections import Counter
from dataclasses import dataclass, field
from pathlib import Path

from hatopt.studies.axes import Sweep, Variant, canonical_json, problem_hash
from hatopt.studies.store import ResultStore, rows, write_table

MAX_CHUNK = 8  # variants per task at most: a lost worker loses little, progress stays live
DEFAULT_WORKERS = 2


# ------------------------------------------------------------------------------------ the worker


def solve_variant(key: str, data: dict, source: str = "<sweep>") -> dict:
    """Solve one variant (its problem as ``model_dump(mode="json")``) as ``hatopt solve`` does,
    without plots or files; return its result record (status ok, impossible or error)."""
    from hatopt.api import solve
    from hatopt.planners import backends
    from hatopt.problem import Problem

    started, cpu = time.perf_counter(), time.process_time()
    cached = set(backends._SOLVERS)  # read only: which solvers this process had before (the grouping's gain)
    record = {"hash": key, "status": "error", "error": None, "report": None}
    try:
        problem = Problem.model_validate(data)
        if problem_hash(problem) != key:
            raise ValueError("the problem changed on its way to the worker (its hash differs); are the client's "
                             "and the worker's hatopt the same version?")
        result = solve(problem, source=source)  # both planners, both verified, as `hatopt solve`
        report = result.report
        for name, times in result.timings.get("planners", {}).items():  # the table shows solve times too
            report["planners"][name].update(times)
        if result.impossible:
            record.update(status="impossible", error="; ".join(result.reasons), report=report)
        else:
            record.update(status="ok", report=report)
    except KeyboardInterrupt:
        raise
    except Exception as exc:  # noqa: BLE001 - one variant's crash is that variant's row, not the sweep's end
        record.update(status="error", error=f"{type(exc).__name__}: {' '.join(str(exc).split())}"[:2000])
    record.update(worker=_worker_name(), elapsed_s=time.perf_counter() - started, cpu_s=time.process_time() - cpu,
                  solvers_built=len(set(backends._SOLVERS) - cached))
    return record


_ONE_AT_A_TIME = threading.Lock()


def solve_chunk(items: list[tuple[str, dict]], source: str = "<sweep>") -> list[dict]:
    """One task: a chunk of variants of one NLP structure, solved in turn by this worker.

    The solvers a process keeps are shared and not thread-safe (their iteration callback, their
    statistics), so a worker started with several threads solves one chunk at a time: start
    workers with ``--nthreads 1`` (and ``--nworkers`` for more processes) to use every core."""
    with _ONE_AT_A_TIME:
        return [solve_variant(key, data, source) for key, data in items]


def warm_up() -> float:
    """Import the pipeline (casadi, pinocchio, coal) in a worker before the first task; seconds taken."""
    started = time.perf_counter()
    import hatopt.pipeline  # noqa: F401

    return time.perf_counter() - started


def _worker_name() -> str:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return f"{socket.gethostname()}:{os.getpid()} (in-process)"


# ------------------------------------------------------------------------------------ grouping


# fields that are the NLP's data (parameters and bounds), not its structure: variants that
# differ only in them share one solver (see Transcription._declare_parameters)
_DATA_FIELDS = {
    (): ("name", "description", "start", "duration_bounds_s", "verify"),
    ("goal",): ("position_m", "orientation_deg", "rpy_deg", "ik_branch"),
    ("robot",): ("joint_limits",),
}


def structure_key(problem) -> str:
    """What decides a variant's NLP (and so its solver): the model (robot, hat), the transcription,
    the solver and its options, the scene, fixed or free duration, which cost terms are on."""
    data = problem.model_dump(mode="json")
    for section, names in _DATA_FIELDS.items():
        target = data
        for part in section:
            target = target.get(part) or {}
        for name in names:
            target.pop(name, None)
    if data["duration_s"] != "free":
        data["duration_s"] = "fixed"
    data["objective"] = {name: bool(weight) for name, weight in data["objective"].items()}
    return hashlib.sha256(canonical_json(data).encode()).hexdigest()[:16]


def make_chunks(variants: list[Variant], workers: int, group: bool = True, chunk: int | None = None,
                seed: int = 0) -> list[list[Variant]]:
    """Tasks: with ``group``, each group of one NLP structure cut into chunks (of ``chunk``, or
    shrinking ones, :func:`tapered`), the groups one after the other; without,
    one variant per task in a shuffled order (the comparison that measures the grouping)."""
    if not group:
        shuffled = list(variants)
        random.Random(seed).shuffle(shuffled)
        return [[v] for v in shuffled]
    groups: dict[str, list[Variant]] = {}
    for variant in variants:
        groups.setdefault(structure_key(variant.problem), []).append(variant)
    chunks = []
    for members in groups.values():
        if chunk:
            chunks += [members[i : i + chunk] for i in range(0, len(members), chunk)]
        else:
            chunks += tapered(members, workers)
    return chunks


def tapered(members: list, workers: int) -> list[list]:
    """One group's variants cut into chunks that shrink towards its end: each takes about a quarter
    of what is left per worker (at most MAX_CHUNK), down to single variants. A worker's queue ends
    with a group's last chunks, so the workers finish within about one variant of each other instead
    of one waiting for the other's last full chunk (measured: ~30 s idle per worker with 5-variant
    chunks at the end, docs/sweeps.md)."""
    out, i, per = [], 0, 2 * max(workers, 1)
    while i < len(members):
        size = max(1, min(MAX_CHUNK, math.ceil((len(members) - i) / per)))
        out.append(members[i : i + size])
        i += size
    return out


def assign_workers(chunks: list[list[Variant]], workers: list[str]) -> list[str | None]:
    """A preferred worker for each chunk, so that a group (one NLP structure) stays on as few workers
    as the balance allows: groups largest first, each given to the least loaded worker up to an
    equal share of the variants, the rest of it to the next. Submitted as loose restrictions: the
    scheduler still moves a chunk elsewhere when its worker dies or another one idles (stealing)."""
    if len(workers) <= 1:
        return [None] * len(chunks)
    by_group: dict[str, list[int]] = {}
    for i, members in enumerate(chunks):
        by_group.setdefault(structure_key(members[0].problem), []).append(i)
    share = math.ceil(sum(map(len, chunks)) / len(workers))
    load = dict.fromkeys(workers, 0)
    chosen: list[str | None] = [None] * len(chunks)
    for indices in sorted(by_group.values(), key=lambda idx: -sum(len(chunks[i]) for i in idx)):
        while indices:
            worker = min(load, key=load.get)
            room = max(share - load[worker], len(chunks[indices[0]]))
            while indices and len(chunks[indices[0]]) <= room:
                i = indices.pop(0)
                chosen[i], room = worker, room - len(chunks[i])
                load[worker] += len(chunks[i])
    return chosen


# ------------------------------------------------------------------------------------ the client


@dataclass
class SweepResult:
    """What one run of a sweep did."""

    out: Path
    variants: int  # in the design
    invalid: int
    unique: int  # valid variants with distinct resolved problems
    skipped: int  # already in OUT/variants (resumed)
    solved: list[str] = field(default_factory=list)  # hashes written by this run, in arrival order
    statuses: Counter = field(default_factory=Counter)  # over every row of the table
    feasible: dict = field(default_factory=dict)  # planner -> rows with a feasible plan
    tasks: int = 0
    workers: int = 0
    solve_wall_s: float = 0.0  # from the first submit to the last result
    per_worker: Counter = field(default_factory=Counter)
    cpu_s: float = 0.0  # summed over the variants solved now, in the workers
    solvers_built: int = 0  # NLP solvers the workers built (not found in their process's cache)
    files: list[Path] = field(default_factory=list)
    table: list[dict] = field(default_factory=list)

    @property
    def rate(self) -> float:
        """Variants solved per second of wall time (this run's)."""
        return len(self.solved) / self.solve_wall_s if self.solve_wall_s > 0 else 0.0


def _error_record(variant: Variant, exc: BaseException) -> dict:
    name = type(exc).__name__
    if name == "KilledWorker":
        reason = "the workers solving it died repeatedly (the scheduler gave up on it; a crash in the solver?)"
    else:
        reason = " ".join(str(exc).split())[:2000]
    return {"hash": variant.hash, "status": "error", "error": f"{name}: {reason}", "report": None, "worker": None,
            "elapsed_s": None}


def plan_work(sweep: Sweep, store: ResultStore) -> tuple[list[Variant], list[Variant], int]:
    """(every variant, the distinct valid ones still to solve, how many distinct ones are done)."""
    variants = sweep.variants()
    todo, seen, skipped = [], set(), 0
    for variant in variants:
        if variant.hash is None or variant.hash in seen:
            continue
        seen.add(variant.hash)
        if store.finished(variant.hash):
            skipped += 1
        else:
            todo.append(variant)
    return variants, todo, skipped


def run_sweep(sweep: Sweep, out: Path, client, *, group: bool = True, chunk: int | None = None, progress=None,
              on_result=None, plots: bool = True) -> SweepResult:
    """Solve the sweep's unfinished variants on ``client``'s cluster, write OUT/variants/*.json as
    results arrive, then OUT/sweep.csv, the plots and OUT/summary.json.

    ``progress`` gets ``start(total, skipped)``, ``advance(record)`` and ``close()``; ``on_result``
    is called with each record after it is written (tests use it to kill a worker mid-sweep).
    On Ctrl-C the pending tasks are cancelled, the table is written with what arrived, and the
    KeyboardInterrupt goes on to the caller.
    """
    from distributed import as_completed

    out = Path(out)
    store = ResultStore(out)
    variants, todo, skipped = plan_work(sweep, store)
    threads = client.nthreads()
    workers = max(1, len(threads))  # processes: a process solves one chunk at a time (see solve_chunk)
    chunks = make_chunks(todo, workers, group, chunk, seed=sweep.seed or 0)
    preferred = assign_workers(chunks, sorted(threads)) if group else [None] * len(chunks)
    result = SweepResult(out, len(variants), sum(v.problem is None for v in variants),
                         len({v.hash for v in variants if v.hash}), skipped, tasks=len(chunks), workers=workers)
    if progress is not None:
        progress.start(len(todo), skipped)
    source = str(sweep.source)
    token = uuid.uuid4().hex[:8]
    started = time.perf_counter()
    pending: dict = {}
    for i, (members, worker) in enumerate(zip(chunks, preferred)):
        items = [(v.hash, v.problem.model_dump(mode="json")) for v in members]
        future = client.submit(solve_chunk, items, source, key=f"hatopt-sweep-{token}-{i:05d}", pure=False,
                               workers=None if worker is None else [worker], allow_other_workers=worker is not None)
        pending[future] = members
    written: set[str] = set()
    try:
        for future in as_completed(list(pending)):
            members = pending.pop(future)
            try:
                records = future.result()
            except Exception as exc:  # noqa: BLE001 - KilledWorker, a lost connection: those variants' rows
                records = [_error_record(v, exc) for v in members]
            future.release()
            by_hash = {v.hash: v for v in members}
            for record in records:
                key = record["hash"]
                if key in written or key not in by_hash:
                    continue  # each hash is written once, whatever the scheduler re-ran
                record["problem"] = by_hash[key].problem.model_dump(mode="json")
                store.write(record)
                written.add(key)
                result.solved.append(key)
                result.per_worker[record.get("worker") or "lost"] += 1
                result.cpu_s += record.get("cpu_s") or 0.0
                result.solvers_built += record.get("solvers_built") or 0
                if progress is not None:
                    progress.advance(record)
                if on_result is not None:
                    on_result(record)
    except KeyboardInterrupt:
        client.cancel(list(pending))
        _finish(sweep, variants, store, result, started, plots=False)
        raise
    finally:
        if progress is not None:
            progress.close()
    _finish(sweep, variants, store, result, started, plots)
    return result


def _finish(sweep: Sweep, variants: list[Variant], store: ResultStore, result: SweepResult, started: float,
            plots: bool) -> None:
    import json

    from hatopt.outputs.files import write_text

    result.solve_wall_s = time.perf_counter() - started
    table = rows(sweep, variants, store)
    result.table = table
    result.statuses = Counter(entry["status"] for entry in table)
    result.feasible = {planner: sum(bool(entry.get(f"{planner}_feasible")) for entry in table)
                       for planner in ("baseline", "collocation")}
    result.files = [write_table(sweep, table, result.out)]
    if plots:
        from hatopt.studies.sweep_plots import plot_sweep

        result.files += plot_sweep(sweep, table, result.out)
    summary = {
        "sweep": sweep.name, "description": sweep.description, "source": str(sweep.source), "design": sweep.design,
        "axes": {axis.path: list(axis.values) if axis.values else [axis.low, axis.high] for axis in sweep.axes},
        "variants": result.variants, "invalid": result.invalid, "unique_problems": result.unique,
        "skipped_already_solved": result.skipped, "solved_now": len(result.solved),
        "statuses": dict(result.statuses), "feasible": result.feasible, "tasks": result.tasks,
        "workers": result.workers, "solve_wall_s": result.solve_wall_s, "variants_per_s": result.rate,
        "per_worker": dict(result.per_worker), "worker_cpu_s": result.cpu_s, "solvers_built": result.solvers_built,
    }
    result.files.append(write_text(result.out / "summary.json", json.dumps(summary, indent=2) + "\n"))


# ------------------------------------------------------------------------------------ the cluster


@contextlib.contextmanager
def connect(workers: int = DEFAULT_WORKERS, scheduler: str | None = None):
    """A Dask client: of a running cluster at ``scheduler``, else of an embedded LocalCluster with
    ``workers`` single-threaded worker processes (closed on exit)."""
    from distributed import Client, LocalCluster

    if scheduler is not None:
        try:
            client = Client(scheduler, timeout="20s")
        except (OSError, TimeoutError, ValueError) as exc:
            raise ClusterError(f"cannot reach the Dask scheduler at {scheduler}: {' '.join(str(exc).split())}") from None
        with client:
            yield client
        return
    try:
        cluster = LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=":0",
                               silence_logs=logging.ERROR)
    except (OSError, TimeoutError) as exc:
        raise ClusterError(f"cannot start {workers} local Dask workers: {' '.join(str(exc).split())}") from None
    with cluster, Client(cluster) as client:
        yield client


# ------------------------------------------------------------------------------------ progress


class LineProgress:
    """Plain timestamped lines (for pipes and logs): at most one every ``every`` seconds, and the last."""

    def __init__(self, name: str, stream=None, every: float = 2.0):
        self.name, self.stream, self.every = name, stream or sys.stderr, every
        self.total = self.done = self.failed = 0
        self.last = 0.0

    def start(self, total: int, skipped: int) -> None:
        self.total, self.started = total, time.perf_counter()
        self._line(f"{total} variants to solve" + (f", {skipped} already solved (skipped)" if skipped else ""))

    def advance(self, record: dict) -> None:
        self.done += 1
        self.failed += record["status"] == "error"
        now = time.perf_counter()
        if now - self.last >= self.every or self.done == self.total:
            self.last = now
            elapsed = now - self.started
            left = self.total - self.done
            eta = elapsed / self.done * left
            self._line(f"{self.done}/{self.total} done, {self.failed} failed, {left} left, "
                       f"{self.done / elapsed:.2f} variants/s, ETA {_duration(eta)}")

    def close(self) -> None:
        pass

    def _line(self, text: str) -> None:
        print(f"{time.strftime('%H:%M:%S')} sweep {self.name}: {text}", file=self.stream, flush=True)


class RichProgress:
    """A live bar on a terminal: done / failed / remaining, rate and ETA."""

    def __init__(self, name: str, console):
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn, \
            TimeRemainingColumn

        self.name = name
        self.bar = Progress(TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(),
                            TextColumn("[red]{task.fields[failed]} failed[/] · {task.fields[left]} left"),
                            TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(), console=console,
                            transient=False)
        self.failed = 0

    def start(self, total: int, skipped: int) -> None:
        self.bar.start()
        label = f"{self.name}" + (f" ({skipped} done before)" if skipped else "")
        self.task = self.bar.add_task(label, total=total, failed=0, left=total)

    def advance(self, record: dict) -> None:
        self.failed += record["status"] == "error"
        self.bar.advance(self.task)
        remaining = self.bar.tasks[0].remaining
        self.bar.update(self.task, failed=self.failed, left=int(remaining or 0))

    def close(self) -> None:
        self.bar.stop()


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    return f"{seconds // 60}m{seconds % 60:02d}s" if seconds >= 60 else f"{seconds}s"


def threads_note(client) -> str | None:
    """A warning when workers have several threads (they solve one chunk at a time anyway)."""
    many = {address: n for address, n in client.nthreads().items() if n > 1}
    if not many:
        return None
    return (f"note: {len(many)} worker(s) have several threads ({max(many.values())}); hatopt's solvers are kept "
            f"per process and solve one at a time: start workers with --nthreads 1 --nworkers N to use every core")


class ClusterError(RuntimeError):
    """The scheduler cannot be reached, or the embedded cluster cannot start (one line)."""


def summary_table(sweep: Sweep, result: SweepResult):
    """The end-of-sweep summary as a rich Table: rows by status, feasible plans by planner, speed."""
    from rich.table import Table

    table = Table(title=f"{sweep.name}: {result.variants} variants ({sweep.design}, "
                        f"{len(sweep.axes)} ax{'is' if len(sweep.axes) == 1 else 'es'})")
    table.add_column("", no_wrap=True)
    table.add_column("variants", justify="right")
    for status in ("ok", "impossible", "invalid", "error", "missing"):
        if result.statuses.get(status):
            table.add_row(f"status {status}", str(result.statuses[status]))
    for planner, count in result.feasible.items():
        table.add_row(f"{planner} feasible", str(count))
    table.add_row("solved now / skipped (done before)", f"{len(result.solved)} / {result.skipped}")
    if result.solved:
        table.add_row(f"speed ({result.workers} worker{'s' if result.workers != 1 else ''}, {result.tasks} tasks)",
                      f"{result.rate:.2f}/s")
        table.add_row("worker CPU per variant / solvers built",
                      f"{result.cpu_s / len(result.solved):.2f} s / {result.solvers_built}")
    return table
