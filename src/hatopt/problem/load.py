"""Loading a problem file: bounded reading, YAML, the schema, and one clear line for anything wrong.

The reader is defensive (``yaml_reader``): files above :data:`MAX_FILE_BYTES` are refused by
size before being read, YAML bombs, deep nesting, tags and duplicate keys are refused before
anything is built. Every error is one :class:`ProblemError` naming the file, the field, the
YAML line and the reason, so the CLI can print it without a traceback (exit code 2)::

    problems/x.yaml: robot.link_lengths_m.1 (line 13): must be greater than 0 (got -0.3)

What counts as a value of each type is stricter than pydantic's lax mode, on purpose (see
``types``): a quoted number is a string, ``yes``/``no`` are booleans, ``.nan``/``.inf`` are refused.
"""

from __future__ import annotations

from pathlib import Path

from pydantic import ValidationError

from hatopt.problem.messages import SchemaView, describe_errors, toplevel_kind
from hatopt.problem.schema import Problem, _robot_kind
from hatopt.problem.yaml_reader import MAX_FILE_BYTES, ProblemError, decode_utf8, joined, one_line, read_yaml


def parse_problem(text: str | bytes, source: str = "<string>") -> Problem:
    """Validate the YAML text of a problem; raise :class:`ProblemError` naming what is wrong.

    Anything wrong with ``text`` raises :class:`ProblemError` and nothing else (see the
    module's docstring for what is refused and why).
    """
    if isinstance(text, (bytes, bytearray)):
        text = decode_utf8(bytes(text), source)
    if len(text) > MAX_FILE_BYTES:
        raise ProblemError(f"{source}: has {len(text)} characters; problem files are limited to "
                           f"{MAX_FILE_BYTES} bytes (MAX_FILE_BYTES)")
    try:
        data, where = read_yaml(text)
        if not isinstance(data, dict):
            raise ProblemError(f"the top level must be a mapping of keys (robot:, start:, goal:, ...), "
                               f"not {toplevel_kind(data)}")
        view = SchemaView(Problem, _robot_kind(data.get("robot"))[1:-1])
        try:
            problem = Problem.model_validate(data)
        except ValidationError as exc:
            try:
                details = joined(describe_errors(view, exc.errors(), where))
            except Exception as bug:  # noqa: BLE001 - a bug here must still give the user one line
                details = joined([f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors()])
                details += f" (message formatting failed: {type(bug).__name__})"
            raise ProblemError(details) from None
    except ProblemError as exc:
        raise ProblemError(one_line(f"{source}: {exc}")) from None
    except RecursionError:
        raise ProblemError(one_line(f"{source}: nested too deeply to read; refused")) from None
    if problem.name is None:
        stem = Path(source).stem if source != "<string>" else "problem"
        problem = problem.model_copy(update={"name": stem})
    return problem




def read_bounded(path: str | Path, kind: str = "problem") -> str:
    """The UTF-8 text of a ``kind`` file (problem, sweep, ...), refused by size before reading
    (:data:`MAX_FILE_BYTES`); reading stops after that many bytes whatever the file is (a
    device, a pipe), so memory stays bounded. Every failure is one :class:`ProblemError`."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ProblemError(f"{path}: is {size} bytes; {kind} files are limited to {MAX_FILE_BYTES} bytes "
                               f"(MAX_FILE_BYTES)")
        with path.open("rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
            while len(data) <= MAX_FILE_BYTES:  # a pipe may deliver its bytes in pieces
                piece = handle.read(MAX_FILE_BYTES + 1 - len(data))
                if not piece:
                    break
                data += piece
        if len(data) > MAX_FILE_BYTES:
            raise ProblemError(f"{path}: is larger than {MAX_FILE_BYTES} bytes; {kind} files are limited to "
                               f"{MAX_FILE_BYTES} bytes (MAX_FILE_BYTES)")
    except ProblemError:
        raise
    except FileNotFoundError:
        raise ProblemError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ProblemError(f"{path}: is a directory, not a {kind} file") from None
    except PermissionError:
        raise ProblemError(f"{path}: permission denied") from None
    except OSError as exc:
        raise ProblemError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    return decode_utf8(data, str(path))


def load_problem(path: str | Path) -> Problem:
    """Read and validate a problem file (see :func:`read_bounded` and :func:`parse_problem`)."""
    return parse_problem(read_bounded(path), str(Path(path)))
