"""Sweep files: a base problem, axes over its fields, a design; the variants they make.

A sweep file (``hatopt sweep SWEEP.yaml``)::

    base: ../hat_3r.yaml            # a problem file (relative to this file) or an inline mapping
    name: hat_mass_vs_height        # optional; default: this file's stem
    seed: 1                         # required with random draws (uniform, latin-hypercube)
    design: grid                    # grid (default: every combination) or latin-hypercube
    samples: 50                     # latin-hypercube only: how many variants
    out: ../../results/sweeps/x     # optional (relative to this file); --out wins
    set:                            # optional: fields set in every variant
      transcription.intervals: 20
    axes:                           # field path -> values
      hat.mass_kg: {from: 0.1, to: 0.6, count: 11}
      robot.joint_limits.torque_Nm[0]: [4, 6, 8, 12]
      goal.position_m[1]: {uniform: [0.4, 0.6], count: 5}

A path is the field's place in the problem file, dotted, with ``[i]`` for the i-th value of a
list (from 0). Indexing a per-joint field given as one number (``torque_Nm: 10``) broadcasts it
to one value per joint first, so ``torque_Nm[0]`` varies the shoulder only. Every path is
checked against the base problem before anything runs (unknown field, index out of range).

Each variant is the base file's YAML mapping with the ``set:`` fields and the axes' values put
in by path, validated by the problem schema with the problem files' own messages: a variant the
schema refuses becomes a row with that message (status ``invalid``), not a failed sweep. A
sweep file the checks refuse raises :class:`SweepError`, one line naming file, field and reason.
"""

from __future__ import annotations

import copy
import hashlib
import itertools
import json
import math
import re
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
from pydantic import BaseModel, ValidationError

from hatopt.problem.load import read_bounded
from hatopt.problem import Problem, ProblemError, load_problem
from hatopt.problem.messages import SchemaView, closest, describe_errors
from hatopt.problem.schema import _robot_kind
from hatopt.problem.yaml_reader import Where, joined, one_line, read_yaml, shown

MAX_VARIANTS = 100_000  # a sweep of more is a typo in a count (and a week of machine time)
MAX_AXIS_VALUES = 10_000
DESIGNS = ("grid", "latin-hypercube")
TOP_KEYS = ("base", "name", "description", "seed", "design", "samples", "out", "set", "axes")
SIGNIFICANT_DIGITS = 12  # generated numbers are rounded to this: stable hashes, readable tables

_NAME = r"[A-Za-z_][A-Za-z0-9_-]*"
_PATH = re.compile(rf"^{_NAME}(\[\d+\])*(\.{_NAME}(\[\d+\])*)*$")
_PART = re.compile(rf"({_NAME})|\[(\d+)\]")


class SweepError(ValueError):
    """A sweep file that cannot be used; the message is one line: file, field (line), reason."""


def canonical_json(value: Any) -> str:
    """JSON with sorted keys and no spaces: the same data always gives the same text."""
    return json.dumps(value, sort_keys=True, separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def problem_hash(problem: Problem) -> str:
    """sha256 of the resolved problem (every field, defaults included): a variant's identity."""
    return hashlib.sha256(canonical_json(problem.model_dump(mode="json")).encode()).hexdigest()


def parse_path(text: str) -> tuple:
    """``"robot.joint_limits.torque_Nm[0]"`` -> ``("robot", "joint_limits", "torque_Nm", 0)``."""
    if not isinstance(text, str) or not _PATH.match(text):
        raise ValueError("is not a field path (names joined by dots, [i] for the i-th value of a list, "
                         "like robot.joint_limits.torque_Nm[0])")
    return tuple(name if name else int(index) for name, index in _PART.findall(text))


def path_text(parts: tuple) -> str:
    return "".join(f"[{p}]" if isinstance(p, int) else (f".{p}" if i else p) for i, p in enumerate(parts))


def _rounded(value: float, integer: bool):
    if integer:
        return int(round(value))
    return float(f"{value:.{SIGNIFICANT_DIGITS}g}")


def _is_number(value: Any) -> bool:
    return isinstance(value, (int, float)) and not isinstance(value, bool) and math.isfinite(value)


def _per_joint(info) -> bool:
    """Whether a schema field is per-joint (one number for every joint, or a list of them)."""
    return info is not None and any(getattr(m, "custom_error_type", None) == "per_joint" for m in info.metadata)


@dataclass(frozen=True)
class Target:
    """What a path points at in the base problem: its value there, if it is a whole number, and
    whether the schema can say more below it (False past a free-form mapping such as solver.ipopt)."""

    value: Any
    integer: bool


def check_path(base: Problem, parts: tuple) -> Target:
    """Walk ``parts`` through the validated base problem; raise ValueError naming what is wrong."""
    view = SchemaView(Problem, base.robot.kind)
    obj: Any = base
    model: type[BaseModel] | None = Problem  # the section class when obj is an absent (None) section
    info = None
    for k, part in enumerate(parts):
        here = path_text(parts[:k]) or "the top level"
        if isinstance(part, str):
            if isinstance(obj, BaseModel) or (obj is None and model is not None):
                cls = type(obj) if obj is not None else model
                if part not in cls.model_fields:
                    close = closest(part, list(cls.model_fields))
                    raise ValueError(f"{here} has no field '{part}'" + (f"; did you mean '{close}'?" if close else
                                     f"; its fields are {', '.join(cls.model_fields)}"))
                info = cls.model_fields[part]
                obj = getattr(obj, part) if obj is not None else None
                model = view.submodel(info.annotation) if obj is None else None
            elif isinstance(obj, dict):
                if part not in obj:
                    close = closest(part, [str(key) for key in obj])
                    if obj or close:  # a named collection (scene.obstacles): the name must exist
                        raise ValueError(f"{here} has no entry '{part}'" + (f"; did you mean '{close}'?" if close
                                         else f"; it has {', '.join(map(str, obj))}"))
                    return Target(None, False)  # a free-form mapping (solver.ipopt): options are the solver's
                obj, info, model = obj[part], None, None
            elif obj is None:
                return Target(None, False)  # below an absent value the schema cannot say more
            else:
                raise ValueError(f"{here} is {shown(obj)}, not a section with fields")
        else:
            if isinstance(obj, (list, tuple)):
                size = len(obj)
            elif _is_number(obj) and _per_joint(info):
                size = base.robot.n_joints
            elif obj is None:
                raise ValueError(f"{here} is not given in the base problem (its default is worked out from other "
                                 f"fields); give the whole list as the axis instead of [{part}]")
            else:
                raise ValueError(f"{here} is {shown(obj)}, not a list; [{part}] cannot index it")
            if part >= size:
                raise ValueError(f"{here} has {size} value{'s' if size != 1 else ''}; index [{part}] is out of "
                                 f"range (indices start at 0)")
            obj = obj[part] if isinstance(obj, (list, tuple)) else obj
            info, model = None, None
    integer = isinstance(obj, int) and not isinstance(obj, bool)
    return Target(obj, integer)


def _value_at(data: Any, parts: tuple) -> Any:
    for part in parts:
        if isinstance(part, int):
            data = data[part] if isinstance(data, list) else data
        else:
            data = data.get(part) if isinstance(data, dict) else None
    return data


def set_path(raw: dict, parts: tuple, value: Any, base_dump: dict, n_joints: int) -> None:
    """Put ``value`` at ``parts`` in the problem mapping ``raw`` (in place), making the sections on
    the way, and broadcasting a per-joint number (or taking the default list) before indexing."""
    node: Any = raw
    for k, part in enumerate(parts[:-1]):
        following = parts[k + 1]
        child = node.get(part) if isinstance(node, dict) else node[part]
        if isinstance(following, int) and not isinstance(child, list):
            if child is None:
                child = _value_at(base_dump, parts[: k + 1])  # not in the file: the schema's default
            child = list(child) if isinstance(child, (list, tuple)) else [child] * n_joints
        elif isinstance(following, str) and not isinstance(child, dict):
            child = {}
        node[part] = child
        node = child
    node[parts[-1]] = value


@dataclass(frozen=True)
class Axis:
    """One axis: the field's path and the values it takes (a grid's) or the range it spans."""

    path: str
    parts: tuple
    kind: str  # "list", "range" or "uniform"
    values: tuple = ()  # for a grid: every value; for latin-hypercube: a list axis's choices
    low: float | None = None  # range / uniform: the interval (latin-hypercube draws in it)
    high: float | None = None
    integer: bool = False
    count: int = 0  # a grid's uniform axis: how many draws


@dataclass(frozen=True)
class Variant:
    """One problem of the sweep: the axes' values, and the validated problem or why it is invalid."""

    index: int
    values: dict
    problem: Problem | None
    error: str | None
    hash: str | None  # of the resolved problem (problem_hash); None for an invalid variant


@dataclass
class Sweep:
    """A checked sweep file (see the module docstring); :meth:`variants` makes its problems."""

    source: Path
    name: str
    description: str
    base: Problem
    base_raw: dict
    axes: list[Axis]
    design: str = "grid"
    samples: int | None = None
    seed: int | None = None
    out: Path | None = None
    fixed: dict = field(default_factory=dict)  # the set: section, path -> value

    @property
    def count(self) -> int:
        """How many variants the design makes."""
        if self.design == "latin-hypercube":
            return int(self.samples)
        return math.prod(len(axis.values) for axis in self.axes)

    def variants(self) -> list[Variant]:
        """Every variant, in the design's order (a grid: the first axis slowest)."""
        combos = self._combinations()
        dump = self.base.model_dump(mode="json")
        start = copy.deepcopy(self.base_raw)
        start.setdefault("name", self.base.name)
        for path, value in self.fixed.items():
            set_path(start, parse_path(path), copy.deepcopy(value), dump, self.base.robot.n_joints)
        variants = []
        for index, combo in enumerate(combos):
            raw = copy.deepcopy(start)
            for axis, value in zip(self.axes, combo):
                set_path(raw, axis.parts, copy.deepcopy(value), dump, self.base.robot.n_joints)
            values = {axis.path: value for axis, value in zip(self.axes, combo)}
            try:
                problem = validate_variant(raw)
            except ProblemError as exc:
                variants.append(Variant(index, values, None, str(exc), None))
                continue
            variants.append(Variant(index, values, problem, None, problem_hash(problem)))
        return variants

    def _combinations(self) -> list[tuple]:
        if self.design == "grid":
            return list(itertools.product(*(axis.values for axis in self.axes)))
        rng = np.random.default_rng(self.seed)
        n = int(self.samples)
        columns = []
        for axis in self.axes:
            strata = (rng.permutation(n) + rng.random(n)) / n  # one draw in each of n equal strata
            if axis.kind == "list":
                picks = np.minimum((strata * len(axis.values)).astype(int), len(axis.values) - 1)
                columns.append([axis.values[i] for i in picks])
            else:
                columns.append([_rounded(axis.low + u * (axis.high - axis.low), axis.integer) for u in strata])
        return list(zip(*columns))


def validate_variant(raw: dict) -> Problem:
    """The schema's verdict on a variant's mapping; :class:`ProblemError` in the problem files' words."""
    view = SchemaView(Problem, _robot_kind(raw.get("robot"))[1:-1])
    try:
        return Problem.model_validate(raw)
    except ValidationError as exc:
        try:
            details = joined(describe_errors(view, exc.errors(), Where({}, {})))
        except Exception as bug:  # noqa: BLE001 - a bug in the wording must still give one line
            details = joined([f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors()])
            details += f" (message formatting failed: {type(bug).__name__})"
        raise ProblemError(one_line(details)) from None


# ------------------------------------------------------------------------------------------ reading


class _Reader:
    """Checks one sweep file's mapping, raising SweepError "file: field (line N): reason"."""

    def __init__(self, source: Path, where: Where):
        self.source, self.where = source, where

    def fail(self, loc: tuple, reason: str):
        field_name = ".".join(str(p) for p in loc) or "(top level)"
        line = self.where.lines.get(loc)
        located = f"{field_name} (line {line})" if line is not None else field_name
        raise SweepError(one_line(f"{self.source}: {located}: {reason}"))

    def integer(self, loc: tuple, value: Any, low: int, high: int) -> int:
        if isinstance(value, bool) or not isinstance(value, int):
            self.fail(loc, f"expected a whole number, got {shown(value)}")
        if not low <= value <= high:
            self.fail(loc, f"must be between {low} and {high} (got {value})")
        return value

    def number(self, loc: tuple, value: Any) -> float:
        if not _is_number(value):
            self.fail(loc, f"expected a finite number, got {shown(value)}")
        return value


def _read_text(path: Path) -> str:
    """The sweep file's text, read as boundedly as a problem file (``problem.load.read_bounded``)."""
    try:
        return read_bounded(path, "sweep")
    except ProblemError as exc:
        raise SweepError(str(exc)) from None


def load_sweep(path: str | Path) -> Sweep:
    """Read and check a sweep file (see the module docstring); raise :class:`SweepError`."""
    path = Path(path)
    text = _read_text(path)
    try:
        data, where = read_yaml(text)
    except ProblemError as exc:
        raise SweepError(one_line(f"{path}: {exc}")) from None
    reader = _Reader(path, where)
    if not isinstance(data, dict):
        reader.fail((), "the top level must be a mapping with base: and axes:")
    for key in data:
        if key not in TOP_KEYS:
            close = closest(str(key), list(TOP_KEYS))
            reader.fail((key,), f"unknown key; did you mean '{close}'?" if close
                        else f"unknown key; valid keys: {', '.join(TOP_KEYS)}")
    for key in ("base", "axes"):
        if key not in data:
            reader.fail((key,), "required field is missing")

    base, base_raw = _read_base(reader, data["base"], path)
    name = data.get("name", path.stem)
    if not isinstance(name, str) or not re.fullmatch(r"[A-Za-z0-9_][A-Za-z0-9_.-]{0,99}", name):
        reader.fail(("name",), f"must be a plain folder name (letters, digits, _ . -), got {shown(name)}")
    description = data.get("description", "")
    if not isinstance(description, str):
        reader.fail(("description",), f"expected text, got {shown(description)}")
    design = data.get("design", "grid")
    if design not in DESIGNS:
        close = closest(str(design), list(DESIGNS))
        reader.fail(("design",), f"must be one of {', '.join(DESIGNS)} (got {shown(design)})"
                    + (f"; did you mean '{close}'?" if close else ""))
    samples = None
    if design == "latin-hypercube":
        if "samples" not in data:
            reader.fail(("samples",), "required with design: latin-hypercube (how many variants to draw)")
        samples = reader.integer(("samples",), data["samples"], 1, MAX_VARIANTS)
    elif "samples" in data:
        reader.fail(("samples",), "is for design: latin-hypercube; a grid runs every combination of the axes")
    seed = None
    if "seed" in data:
        seed = reader.integer(("seed",), data["seed"], 0, 2**63 - 1)
    out = None
    if "out" in data:
        if not isinstance(data["out"], str) or not data["out"].strip():
            reader.fail(("out",), f"expected a folder path, got {shown(data['out'])}")
        out = path.parent / data["out"]

    fixed = data.get("set", {})
    if not isinstance(fixed, dict):
        reader.fail(("set",), "expected a mapping from field paths to values (like transcription.intervals: 20)")
    for key, value in fixed.items():
        _target(reader, base, ("set", key))

    axes_data = data["axes"]
    if not isinstance(axes_data, dict) or not axes_data:
        reader.fail(("axes",), "expected a mapping from field paths to values, with at least one axis "
                               "(like hat.mass_kg: [0.1, 0.2])")
    axes = [_read_axis(reader, base, key, value, design) for key, value in axes_data.items()]
    _no_overlap(reader, [("set", key) for key in fixed] + [("axes", axis.path) for axis in axes])
    random = design == "latin-hypercube" or any(axis.kind == "uniform" for axis in axes)
    if random and seed is None:
        reader.fail(("seed",), "required with random draws (uniform axes, latin-hypercube), so that the same "
                               "file makes the same variants (a rerun resumes)")
    if design == "grid" and any(axis.kind == "uniform" for axis in axes):
        rng = np.random.default_rng(seed)  # one stream, drawn in the file's order of axes
        axes = [Axis(a.path, a.parts, a.kind, tuple(_rounded(v, a.integer) for v in rng.uniform(a.low, a.high, a.count)),
                     a.low, a.high, a.integer, a.count) if a.kind == "uniform" else a for a in axes]
    sweep = Sweep(path, name, description, base, base_raw, axes, design, samples, seed, out, dict(fixed))
    if sweep.count > MAX_VARIANTS:
        reader.fail(("axes",), f"makes {sweep.count} variants; at most MAX_VARIANTS = {MAX_VARIANTS} are allowed")
    return sweep


def _read_base(reader: _Reader, base: Any, source: Path) -> tuple[Problem, dict]:
    if isinstance(base, str):
        file = source.parent / base
        try:
            problem = load_problem(file)
        except ProblemError as exc:
            reader.fail(("base",), f"the base problem is not valid: {exc}")
        raw, _ = read_yaml(file.read_text(encoding="utf-8-sig"))  # the file's own mapping (read just above)
        return problem, raw
    if not isinstance(base, dict):
        reader.fail(("base",), f"expected a problem file's path or a problem mapping, got {shown(base)}")
    view = SchemaView(Problem, _robot_kind(base.get("robot"))[1:-1])
    inside = Where({loc[1:]: line for loc, line in reader.where.lines.items() if loc[:1] == ("base",)}, {})
    try:
        problem = Problem.model_validate(base)
    except ValidationError as exc:
        reader.fail(("base",), f"the base problem is not valid: {joined(describe_errors(view, exc.errors(), inside))}"
                    .replace(" (line ", " (sweep file line "))
    if problem.name is None:
        problem = problem.model_copy(update={"name": source.stem})
    return problem, base


def _target(reader: _Reader, base: Problem, loc: tuple) -> tuple[tuple, Target]:
    try:
        parts = parse_path(loc[-1])
        return parts, check_path(base, parts)
    except ValueError as exc:
        reader.fail(loc, str(exc))


def _no_overlap(reader: _Reader, locs: list[tuple]) -> None:
    parts = [(loc, parse_path(loc[-1])) for loc in locs]
    for (loc_a, a), (loc_b, b) in itertools.combinations(parts, 2):
        short, long = (a, b) if len(a) <= len(b) else (b, a)
        if long[: len(short)] == short:
            reader.fail(loc_b, f"overlaps {'.'.join(loc_a)}: a field and a part of it cannot both be set")


def _read_axis(reader: _Reader, base: Problem, key: Any, spec: Any, design: str) -> Axis:
    loc = ("axes", key)
    parts, target = _target(reader, base, loc)
    lhs = design == "latin-hypercube"
    if isinstance(spec, list):
        if not spec:
            reader.fail(loc, "has no values")
        if len(spec) > MAX_AXIS_VALUES:
            reader.fail(loc, f"has {len(spec)} values; at most {MAX_AXIS_VALUES} are allowed")
        return Axis(key, parts, "list", tuple(spec))
    if not isinstance(spec, dict):
        reader.fail(loc, f"expected a list of values or a mapping ({{from: a, to: b, count: n}} or "
                         f"{{uniform: [a, b], count: n}}), got {shown(spec)}")
    kind = "uniform" if "uniform" in spec else "range"
    allowed = ({"uniform"} if kind == "uniform" else {"from", "to"}) | (set() if lhs else {"count"})
    for name in spec:
        if name not in allowed:
            if name == "count" and lhs:
                reader.fail(loc + (name,), "the latin-hypercube design draws `samples` values per axis; remove count")
            close = closest(str(name), sorted(allowed))
            reader.fail(loc + (name,), f"unknown key; did you mean '{close}'?" if close
                        else f"unknown key; valid keys here: {', '.join(sorted(allowed))}")
    for name in sorted(allowed):
        if name not in spec:
            reader.fail(loc + (name,), "required field is missing")
    if kind == "uniform":
        bounds = spec["uniform"]
        if not isinstance(bounds, list) or len(bounds) != 2:
            reader.fail(loc + ("uniform",), f"expected [low, high], got {shown(bounds)}")
        low, high = (reader.number(loc + ("uniform",), v) for v in bounds)
        if not low < high:
            reader.fail(loc + ("uniform",), f"low {low:g} is not below high {high:g}")
    else:
        low, high = reader.number(loc + ("from",), spec["from"]), reader.number(loc + ("to",), spec["to"])
        if low == high:
            reader.fail(loc + ("to",), f"equals from ({low:g}); for one value use a list or set:")
    if target.value is not None and not _is_number(target.value):
        reader.fail(loc, f"is {shown(target.value)} in the base problem, not a number; a range needs a number field")
    integer = target.integer
    if lhs:
        return Axis(key, parts, kind, (), low, high, integer)
    count = reader.integer(loc + ("count",), spec["count"], 2 if kind == "range" else 1, MAX_AXIS_VALUES)
    if kind == "range":
        points = np.linspace(low, high, count)
        if integer and not np.allclose(points, np.round(points), rtol=0, atol=1e-9):
            reader.fail(loc, f"the field takes whole numbers, but from {low:g} to {high:g} in {count} steps "
                             f"gives {points[1]:g}")
        values = tuple(_rounded(v, integer) for v in points)
        return Axis(key, parts, kind, values, low, high, integer)
    return Axis(key, parts, kind, (), low, high, integer, count)  # drawn in load_sweep, with the seed

