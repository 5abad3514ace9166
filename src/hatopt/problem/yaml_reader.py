"""Reading a problem file's YAML defensively: any file, however malformed or hostile, gives
one clear :class:`ProblemError` naming line and column, never a traceback, a hang or
unbounded memory (the rules are listed in :mod:`hatopt.problem`). What comes out is the
plain document plus a map from field locations to YAML lines, for the schema's messages.
"""

from __future__ import annotations

import datetime
import math
import re
from dataclasses import dataclass
from typing import Any

import yaml

MAX_FILE_BYTES = 1_000_000  # a problem file is a page of text; anything larger is refused unread
MAX_YAML_NODES = 20_000  # values after alias expansion: refuses alias bombs ("billion laughs")
MAX_YAML_DEPTH = 32  # nesting levels; the schema itself needs 4
MAX_ERRORS_SHOWN = 5  # per message; the rest are counted ("and N more")


class ProblemError(ValueError):
    """A problem file that cannot be used: the message names file, field, line and reason."""


def one_line(text: str) -> str:
    """``text`` without line breaks, tabs or other control characters (messages are one line)."""
    return "".join(c if c.isprintable() else " " for c in text)


def dotted(loc: tuple) -> str:
    """A field location as the file spells it: robot.joint_limits.torque_Nm.1."""
    return ".".join(one_line(short(str(p))) for p in loc) or "(top level)"


def joined(parts: list[str]) -> str:
    """Messages joined by "; ", at most MAX_ERRORS_SHOWN of them, then how many more."""
    first = parts[:MAX_ERRORS_SHOWN]
    more = len(parts) - len(first)
    return "; ".join(first) + (f"; and {more} more" if more > 0 else "")


def decode_utf8(data: bytes, source: str) -> str:
    try:
        return data.decode("utf-8-sig")
    except UnicodeDecodeError as exc:
        line = data.count(b"\n", 0, exc.start) + 1
        column = exc.start - (data.rfind(b"\n", 0, exc.start) + 1) + 1
        raise ProblemError(f"{source}: line {line}, column {column}: byte 0x{data[exc.start]:02x} is not UTF-8 text; "
                           f"save the file as UTF-8") from None


def shown(value: Any) -> str:
    """A short, one-line rendering of a value for "(got ...)"."""
    if isinstance(value, bool):
        return str(value).lower()
    if isinstance(value, float):
        return {math.inf: ".inf", -math.inf: "-.inf"}.get(value, ".nan" if math.isnan(value) else repr(value))
    if isinstance(value, int):
        digits = len(str(abs(value))) if abs(value) < 10 ** 30 else None
        return str(value) if digits else f"an integer of about {math.floor(math.log10(abs(value))) + 1} digits"
    if isinstance(value, str):
        return repr(short(value))
    if value is None:
        return "null"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, (datetime.date, datetime.datetime)):
        return f"a date ({value.isoformat()})"
    return f"a {short(type(value).__name__)}"


# ---------------------------------------------------------------------------------------
# Reading YAML defensively
# ---------------------------------------------------------------------------------------

_BaseLoader = getattr(yaml, "CSafeLoader", yaml.SafeLoader)  # libyaml when available: fast, same nodes


class _Loader(_BaseLoader):
    """The safe loader, plus YAML 1.2 floats without a dot (``1e-3``), which YAML 1.1 reads as strings."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float", re.compile(r"^[-+]?[0-9][0-9_]*(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"), list("-+0123456789")
)

_CORE = "tag:yaml.org,2002:"
_PLAIN_TAGS = {_CORE + t for t in ("null", "bool", "int", "float", "str", "seq", "map", "timestamp")}
_MERGE, _VALUE = _CORE + "merge", _CORE + "value"
_NON_PRINTABLE = re.compile("[^\x09\x0A\x0D\x20-\x7E\x85\xA0-\uD7FF\uE000-\uFFFD\U00010000-\U0010ffff]")


def _line_col(text: str, index: int) -> tuple[int, int]:
    line_start = text.rfind("\n", 0, index) + 1
    return text.count("\n", 0, index) + 1, index - line_start + 1


def short(text: str, limit: int = 40) -> str:
    return text if len(text) <= limit else text[: limit - 1] + "…"


def _tag_name(tag: str) -> str:
    return "!!" + tag[len(_CORE):] if tag.startswith(_CORE) else tag


def _syntax_error(exc: yaml.YAMLError, text: str) -> str:
    """One line for a PyYAML/libyaml error: where, what, and while doing what."""
    mark = getattr(exc, "problem_mark", None) or getattr(exc, "context_mark", None)
    where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
    problem, context = getattr(exc, "problem", None), getattr(exc, "context", None)
    context_mark = getattr(exc, "context_mark", None)
    if problem and "nesting depth" in problem:
        return f"line {mark.line + 1 if mark is not None else '?'}: nested more than {MAX_YAML_DEPTH} levels deep; refused"
    reason = problem or context or str(exc)
    if context and problem:
        on = f" on line {context_mark.line + 1}" if context_mark is not None else ""
        reason = f"{problem} ({context}{on})" if context.startswith("while") else f"{context}{on}, {problem}"
    if mark is not None and "\t" in (text.splitlines()[mark.line:mark.line + 1] or [""])[0]:
        reason += "; indent with spaces: YAML does not allow tabs"
    return f"YAML syntax error{where}: {' '.join(reason.split())}"


class _Open:
    """A collection still open in the event stream: its anchor, expanded size, children so far, last key."""

    __slots__ = ("anchor", "size", "is_map", "count", "key")

    def __init__(self, anchor, is_map):
        self.anchor, self.size, self.is_map, self.count, self.key = anchor, 1, is_map, 0, None


def _event_path(stack: list[_Open]) -> tuple:
    """The key path of the event about to be counted in the innermost open collection."""
    parts: list = []
    for depth, entry in enumerate(stack):
        index = entry.count if depth == len(stack) - 1 else entry.count - 1
        if entry.is_map:
            if index % 2 == 0:  # at a key: report the mapping itself
                break
            parts.append(entry.key)
        else:
            parts.append(index)
    return tuple(parts)


def _scan_events(text: str) -> bool:
    """Walk the YAML event stream (nothing is built) and refuse bombs, deep nesting and self-containing aliases.

    Counts every value as it will be once aliases are expanded, so that "billion laughs"
    stops after :data:`MAX_YAML_NODES` values instead of after 10⁹. Returns whether the
    stream holds any node at all (an empty file or one holding only comments holds none).
    """
    loader = _Loader(text)

    def refuse(event, stack, reason):
        path, line = _event_path(stack), event.start_mark.line + 1
        path = path if len(path) <= 4 else path[:3] + ("…",)
        raise ProblemError(f"{dotted(path)} (line {line}): {reason}" if path else f"line {line}: {reason}")

    try:
        stack: list[_Open] = []
        sizes: dict[str, int] = {}  # anchor -> expanded size of its closed node
        total, any_node = 0, False
        while loader.check_event():
            event = loader.get_event()
            if isinstance(event, yaml.CollectionEndEvent):
                closed = stack.pop()
                if closed.anchor is not None:
                    sizes[closed.anchor] = closed.size
                if stack:
                    stack[-1].size += closed.size
                continue
            if not isinstance(event, yaml.NodeEvent):
                continue  # stream and document boundaries
            any_node = True
            if isinstance(event, yaml.AliasEvent):
                if any(entry.anchor == event.anchor for entry in stack):
                    refuse(event, stack, f"alias *{short(str(event.anchor))} refers to a list or mapping that "
                                         f"contains it (a recursive structure); refused")
                size = sizes.get(event.anchor, 1)  # an undefined alias is reported by the composer
            elif isinstance(event, yaml.CollectionStartEvent) and len(stack) >= MAX_YAML_DEPTH:
                refuse(event, stack, f"nested more than {MAX_YAML_DEPTH} levels deep; refused")
            else:
                size = 1
            total += size
            if total > MAX_YAML_NODES:
                if sizes or isinstance(event, yaml.AliasEvent):
                    refuse(event, stack, f"more than {MAX_YAML_NODES} values once YAML aliases are expanded "
                                         f"(an alias bomb?); refused")
                refuse(event, stack, f"more than {MAX_YAML_NODES} values (MAX_YAML_NODES); a problem file holds "
                                     f"about a hundred; refused")
            if stack:
                parent = stack[-1]
                if parent.is_map and parent.count % 2 == 0:
                    parent.key = event.value if isinstance(event, yaml.ScalarEvent) else "?"
                parent.count += 1
            if isinstance(event, yaml.CollectionStartEvent):
                stack.append(_Open(event.anchor, isinstance(event, yaml.MappingStartEvent)))
                continue
            if isinstance(event, yaml.ScalarEvent) and event.anchor is not None:
                sizes[event.anchor] = 1
            if stack:
                stack[-1].size += size
        return any_node
    finally:
        loader.dispose()


@dataclass
class Where:
    """What the composed YAML tree says about each key path: its line and its node."""

    lines: dict
    nodes: dict


_CHECKED_SCALARS = {_CORE + "int", _CORE + "float", _CORE + "timestamp"}


def _unreadable_scalar(node: yaml.ScalarNode) -> str | None:
    """Why a number or date cannot be constructed (a 5000-digit integer, month 13), or None."""
    digits = sum(c.isdigit() for c in node.value)
    if node.tag == _CORE + "int" and digits > 1000:
        return f"an integer of {digits} digits is too long to read"
    try:
        yaml.constructor.SafeConstructor().construct_object(node)
    except (yaml.YAMLError, ValueError, TypeError, OverflowError, ArithmeticError) as exc:
        return f"cannot read {shown(node.value)}: {short(' '.join(str(exc).split()), 80)}"
    return None


def _check_tree(root: yaml.Node) -> tuple[Where, list[str]]:
    """Map key paths to lines and nodes; list duplicate keys, non-scalar keys and foreign tags.

    Iterative (no recursion) and visiting each node once: aliases share their node, so an
    aliased subtree keeps the lines of its anchor and is checked once.
    """
    lines: dict = {(): root.start_mark.line + 1}
    nodes: dict = {(): root}
    problems: list[str] = []
    seen: set[int] = set()
    todo: list[tuple[yaml.Node, tuple, bool]] = [(root, (), True)]
    while todo:
        node, path, record = todo.pop()
        if id(node) in seen:
            continue
        seen.add(id(node))
        line = node.start_mark.line + 1
        if node.tag not in _PLAIN_TAGS and not (isinstance(node, yaml.ScalarNode) and node.tag == _VALUE):
            where = f"{dotted(path)} (line {line})" if path else f"line {line}"
            problems.append(f"{where}: the YAML tag '{short(_tag_name(node.tag))}' is not allowed; problem files "
                            f"hold plain numbers, strings, lists and mappings only")
            continue
        if isinstance(node, yaml.ScalarNode) and node.tag in _CHECKED_SCALARS:
            problem = _unreadable_scalar(node)
            if problem:
                where = f"{dotted(path)} (line {line})" if path else f"line {line}"
                problems.append(f"{where}: {problem}")
        elif isinstance(node, yaml.SequenceNode):
            for i, item in enumerate(node.value):
                if record:
                    lines.setdefault(path + (i,), item.start_mark.line + 1)
                    nodes.setdefault(path + (i,), item)
                todo.append((item, path + (i,), record))
        elif isinstance(node, yaml.MappingNode):
            first: dict = {}
            for key, value in node.value:
                key_line = key.start_mark.line + 1
                if key.tag == _MERGE:  # "<<: *defaults": merged keys sit at this level, lines unknown
                    todo.append((value, path, False))
                    continue
                if not isinstance(key, yaml.ScalarNode):
                    where = f"{dotted(path)} (line {key_line})" if path else f"line {key_line}"
                    problems.append(f"{where}: keys must be plain names, not a "
                                    f"{'list' if isinstance(key, yaml.SequenceNode) else 'mapping'}")
                    continue
                child = path + (key.value,)
                if (key.tag, key.value) in first:
                    problems.append(f"{dotted(child)} (line {key_line}): duplicate key, first given on line "
                                    f"{first[(key.tag, key.value)]}; give each key once (YAML would silently "
                                    f"keep the last)")
                    continue
                first[(key.tag, key.value)] = key_line
                if record:
                    lines.setdefault(child, key_line)
                    nodes.setdefault(child, value)
                todo.append((key, child, False))
                todo.append((value, child, record))
    return Where(lines, nodes), problems


def read_yaml(text: str) -> tuple[Any, Where]:
    """The constructed document and its line map; raises ProblemError (message without the source)."""
    found = _NON_PRINTABLE.search(text)
    if found:
        line, column = _line_col(text, found.start())
        raise ProblemError(f"line {line}, column {column}: character U+{ord(found.group()):04X} is not allowed in a "
                           f"YAML file (control characters cannot be read)")
    try:
        if not _scan_events(text):
            raise ProblemError("the file is empty; a problem needs at least robot, start, goal, duration_s")
        loader = _Loader(text)
        try:
            root = loader.get_single_node()
            where, problems = _check_tree(root)
            if problems:
                raise ProblemError(joined(problems))
            try:
                data = loader.construct_document(root)
            except yaml.YAMLError as exc:
                raise ProblemError(_syntax_error(exc, text).replace("YAML syntax error", "YAML value cannot be read", 1))
            except (ValueError, TypeError, OverflowError) as exc:  # e.g. a date 2024-13-45, a 5000-digit integer
                raise ProblemError(f"a YAML value cannot be read: {short(' '.join(str(exc).split()), 120)}")
        finally:
            loader.dispose()
    except yaml.YAMLError as exc:
        raise ProblemError(_syntax_error(exc, text)) from None
    return data, where
