"""A sweep's results on disk: one JSON per variant, then one table row per variant.

``OUT/variants/<hash>.json`` holds one variant's outcome, keyed by :func:`~hatopt.studies.axes.problem_hash`
of its resolved problem, written atomically by the client as results arrive: a sweep stopped
at any moment keeps every result it received, and a rerun skips the hashes already there
(:data:`FINAL`; a result with status ``error`` is tried again). A result depends only on the
problem, so sweeps that share ``OUT`` share results too.

``OUT/sweep.csv`` has one row per variant of the design (:data:`COLUMNS`), the axes' values first.
"""

from __future__ import annotations

import csv
import io
import json
from pathlib import Path

from hatopt.outputs.files import write_text
from hatopt.outputs.report import peak_torque_ratio
from hatopt.studies.axes import Sweep, Variant

STATUSES = ("ok", "impossible", "invalid", "error")
FINAL = ("ok", "impossible")  # a rerun skips these; "error" (a crash, a lost worker) is tried again
PLANNERS = ("baseline", "collocation")
PLANNER_COLUMNS = ("feasible", "effort", "duration_s", "peak_torque_ratio", "iterations", "solve_time_s",
                   "violations", "first_violation")
COLUMNS = ("variant", "hash", "status", *(f"{p}_{c}" for p in PLANNERS for c in PLANNER_COLUMNS),
           "collocation_solver_status", "error")


class ResultStore:
    """The ``variants/`` folder of one output folder."""

    def __init__(self, out: Path):
        self.out = Path(out)
        self.folder = self.out / "variants"

    def path(self, key: str) -> Path:
        return self.folder / f"{key}.json"

    def read(self, key: str) -> dict | None:
        """The stored result of ``key``, or None (absent, unreadable, or not this hash's)."""
        try:
            record = json.loads(self.path(key).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            return None
        return record if isinstance(record, dict) and record.get("hash") == key else None

    def finished(self, key: str) -> bool:
        record = self.read(key)
        return record is not None and record.get("status") in FINAL

    def write(self, record: dict) -> Path:
        return write_text(self.path(record["hash"]), json.dumps(record, indent=1, default=_plain) + "\n")


def _plain(value):
    if hasattr(value, "item"):  # numpy scalars
        return value.item()
    if hasattr(value, "tolist"):
        return value.tolist()
    raise TypeError(f"cannot write {type(value).__name__} to JSON")


def row(variant: Variant, record: dict | None) -> dict:
    """One table row: the variant's axes' values, status and each planner's figures."""
    values = {path: _cell(value) for path, value in variant.values.items()}
    base = {"variant": variant.index, "hash": variant.hash or ""}
    if variant.problem is None:
        return {**values, **base, "status": "invalid", "error": variant.error}
    if record is None:
        return {**values, **base, "status": "missing", "error": "no result (the sweep was stopped before it)"}
    out = {**values, **base, "status": record["status"], "error": record.get("error") or ""}
    planners = (record.get("report") or {}).get("planners", {})
    for name in PLANNERS:
        entry = planners.get(name)
        if entry is None:
            continue
        out.update({
            f"{name}_feasible": bool(entry["feasible"]),
            f"{name}_effort": entry["effort"],
            f"{name}_duration_s": entry["duration_s"],
            f"{name}_peak_torque_ratio": peak_torque_ratio(entry),
            f"{name}_iterations": entry.get("iterations"),
            f"{name}_solve_time_s": entry.get("solve_time_s"),
            f"{name}_violations": len(entry["violations"]),
            f"{name}_first_violation": entry["violations"][0] if entry["violations"] else "",
        })
        if name == "collocation":
            out["collocation_solver_status"] = entry.get("solver_status")
    return out


def _cell(value):
    """An axis value as a table cell: numbers and words as they are, lists and mappings as JSON."""
    return json.dumps(value) if isinstance(value, (list, dict, tuple)) else value


def rows(sweep: Sweep, variants: list[Variant], store: ResultStore) -> list[dict]:
    cache: dict = {}
    table = []
    for variant in variants:
        record = None
        if variant.hash is not None:
            if variant.hash not in cache:
                cache[variant.hash] = store.read(variant.hash)
            record = cache[variant.hash]
        table.append(row(variant, record))
    return table


def csv_text(sweep: Sweep, table: list[dict]) -> str:
    buffer = io.StringIO()
    writer = csv.DictWriter(buffer, fieldnames=[axis.path for axis in sweep.axes] + list(COLUMNS),
                            extrasaction="ignore", lineterminator="\n")
    writer.writeheader()
    for entry in table:
        writer.writerow({key: _csv_value(value) for key, value in entry.items()})
    return buffer.getvalue()


def _csv_value(value):
    if value is None:
        return ""
    if isinstance(value, bool):
        return int(value)
    if isinstance(value, float):
        return f"{value:.10g}"
    return value


def write_table(sweep: Sweep, table: list[dict], out: Path) -> Path:
    return write_text(Path(out) / "sweep.csv", csv_text(sweep, table))
