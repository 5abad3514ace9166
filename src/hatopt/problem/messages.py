"""Validation messages in the words of a YAML author: "file: field (line N): reason".

Pydantic's errors are turned into one line per problem, with the line of the field in the
file, "did you mean" suggestions from the schema, and hints for the usual YAML surprises
(quoted numbers, yes/no read as booleans). The schema is an argument (:class:`SchemaView`):
the same messages serve every robot type, and nothing here is global state.
"""

from __future__ import annotations

import difflib
import re
from dataclasses import dataclass
from typing import Annotated, Any, Union, get_args, get_origin

from pydantic import BaseModel

from hatopt.problem.types import MAX_INTERVALS, MAX_LINKS
from hatopt.problem.yaml_reader import Where, dotted, one_line, short, shown



@dataclass(frozen=True)
class SchemaView:
    """The schema as one file sees it: the root model, and which member of each tagged union
    (robot, goal) applies, chosen by the file's robot type (``"planar"`` or ``"spatial"``)."""

    root: type[BaseModel]
    kind: str = "planar"

    def submodel(self, annotation) -> type[BaseModel] | None:
        """The section model an annotation holds; of a union's members, the one of this file's kind."""
        members = [get_args(c)[0] if get_origin(c) is Annotated else c
                   for c in (annotation, *getattr(annotation, "__args__", ()))]
        candidates = [c for c in members if isinstance(c, type) and issubclass(c, BaseModel)]
        for candidate in candidates:
            if getattr(candidate, "kind", None) == self.kind:
                return candidate
        return candidates[0] if candidates else None


@dataclass(frozen=True)
class Issue:
    """One cross-field problem found by :meth:`Problem._consistent`, located in the file by ``loc``."""

    loc: tuple
    message: str
    see: tuple = ()  # other fields the message refers to; their lines are added to the message
    line_last: bool = False  # "field: message (line N)" instead of "field (line N): message"

    def __str__(self) -> str:
        return f"{dotted(self.loc)}: {self.message}"


class Issues(ValueError):
    """Every cross-field problem at once; ``str`` is readable without the YAML line map."""

    def __init__(self, issues: list[Issue]):
        super().__init__("; ".join(map(str, issues)))
        self.issues = issues



def _kind(value: Any) -> str:
    """A value as the YAML author would name it."""
    if value is None:
        return "null (an empty value)"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {shown(value)}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    return shown(value)




def _quoted_number(value: Any) -> bool:
    if not isinstance(value, str):
        return False
    try:
        float(value.replace("_", ""))
    except ValueError:
        return value.strip().lower() in {".nan", ".inf", "-.inf", "+.inf"}
    return True


def _type_hint(value: Any) -> str:
    if isinstance(value, bool):
        return " (YAML reads true/false/yes/no/on/off as booleans)"
    if _quoted_number(value):
        return "; write the number without quotes"
    return ""


def _sections(view: SchemaView) -> dict[str, list[str]]:
    """Every field name of the schema -> the dotted sections it belongs to, for "belongs under" hints."""
    found: dict[str, list[str]] = {}
    todo: list[tuple[str, type[BaseModel]]] = [("", view.root)]
    while todo:
        prefix, model = todo.pop()
        for name, info in model.model_fields.items():
            found.setdefault(name, []).append(prefix.rstrip(".") or "the top level")
            sub = view.submodel(info.annotation)
            if sub is not None:
                todo.append((f"{prefix}{name}.", sub))
    return found


def _allowed_keys(view: SchemaView, loc: tuple) -> list[str]:
    """Field names valid at a location of the schema, for "did you mean" suggestions."""
    model: type[BaseModel] | None = view.root
    for part in loc[:-1]:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return []
        model = view.submodel(model.model_fields[part].annotation)
    return list(model.model_fields) if model is not None else []


def closest(word: str, options: list[str]) -> str | None:
    lowered = {o.lower(): o for o in options}
    close = difflib.get_close_matches(short(word, 60).lower(), list(lowered), n=1)
    return lowered[close[0]] if close else None


def _unknown_key(view: SchemaView, loc: tuple) -> str:
    key = str(loc[-1])
    allowed = _allowed_keys(view, loc)
    close = closest(key, allowed)
    if close:
        return f"unknown key; did you mean '{close}'?"
    elsewhere = [s for s in _sections(view).get(key, []) if s != dotted(loc[:-1])]
    if elsewhere:
        return f"unknown key here; '{one_line(key)}' belongs under {' or '.join(elsewhere)}"
    return f"unknown key; valid keys: {', '.join(allowed)}" if allowed else "unknown key"


_PHYSICAL_UNITS = ("_m", "_kg", "_kg_m2", "_m_s2")  # fields whose upper bounds are physical ranges (types)


def _range_hint(kind: str, loc: tuple, ctx: dict) -> str:
    """Why a length, mass, inertia or gravity has a bound beyond the sign: a physical range."""
    names = [part for part in loc if isinstance(part, str)]
    bound = ctx.get("le", ctx.get("ge"))
    if kind in ("less_than_equal", "greater_than_equal") and names and names[-1].endswith(_PHYSICAL_UNITS) \
            and bound not in (0, None):
        return "; beyond it no arm or hat is physically meaningful (a unit slip?)"
    return ""


def _reason(view: SchemaView, error: dict, loc: tuple) -> str:
    """The reason part of one pydantic error, in the words of a YAML author."""
    kind, value, ctx = error["type"], error.get("input"), error.get("ctx") or {}
    got = f" (got {shown(value)})"
    if kind == "extra_forbidden":
        return _unknown_key(view, loc)
    if kind == "missing":
        return "required field is missing"
    if kind == "invalid_key":
        return f"keys must be names (strings), got {_kind(value)}"
    if kind in ("float_type", "float_parsing"):
        if isinstance(value, int) and not isinstance(value, bool):
            return f"expected a number, got {shown(value)} (too large)"
        return f"expected a number, got {_kind(value)}{_type_hint(value)}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected a whole number (like 50), got {_kind(value)}{_type_hint(value)}"
    if kind in ("string_type", "str_type"):
        hint = "; quote it" if isinstance(value, (bool, int, float)) else ""
        return f"expected text, got {_kind(value)}{hint}"
    if kind in ("list_type", "tuple_type"):
        return f"expected a list (like [1, 2] or '- ' lines), got {_kind(value)}"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping (key: value lines), got {_kind(value)}"
    if kind in ("per_joint", "ipopt_value", "duration"):
        case = "; write free in lower case" if isinstance(value, str) and value.strip().lower() == "free" else ""
        return f"{error['msg']}, got {_kind(value)}{_type_hint(value)}{case}"
    if kind == "finite_number":
        return f"must be a finite number{got}"
    if kind in ("too_long", "too_short"):
        count = ctx.get("actual_length", len(value) if hasattr(value, "__len__") else "?")
        if kind == "too_long":
            if loc == ("robot", "link_lengths_m"):
                return f"has {count} links; at most MAX_LINKS = {MAX_LINKS} are allowed"
            return f"has {count} items; at most {ctx.get('max_length')} are allowed"
        return f"has {count} item{'s' if count != 1 else ''}; at least {ctx.get('min_length')} are needed"
    if kind == "literal_error":
        options = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        close = closest(str(value), options) if isinstance(value, str) else None
        return (f"must be one of {', '.join(repr(o) for o in options)}{got}"
                + (f"; did you mean '{close}'?" if close else ""))
    if kind == "less_than_equal" and loc == ("transcription", "intervals"):
        return f"must be at most MAX_INTERVALS = {MAX_INTERVALS}{got}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal", "multiple_of"):
        return error["msg"].replace("Input should be", "must be") + got + _range_hint(kind, loc, ctx)
    return " ".join(error["msg"].removeprefix("Value error, ").split())


def _locate(loc: tuple, where: Where, exact: bool = False) -> int | None:
    """The line of ``loc``, or of its nearest ancestor written in the file (not the top level unless asked)."""
    for cut in range(len(loc), -1 if not loc else 0, -1):
        for candidate in (loc[:cut], tuple(str(p) for p in loc[:cut])):
            if candidate in where.lines:
                return where.lines[candidate]
        if exact:
            return None
    return None


_UNION_TAGS = {"<number>", "<list>", "<integer>", "<string>", "<free>", "<planar>", "<spatial>", "<place_on>"}


def _union_site(view: SchemaView, prefix: tuple) -> bool:
    """Whether pydantic puts a union member's tag after ``prefix`` in an error location."""
    if len(prefix) == 3 and prefix[:2] in (("solver", "ipopt"), ("solver", "fatrop")):
        return True
    annotation = _annotation(view, prefix)
    return get_origin(annotation) is Union and type(None) not in get_args(annotation)


def _clean_loc(view: SchemaView, loc) -> tuple:
    """A pydantic location without the tags of union members (``<number>``, ``<list>``, ``<planar>``)."""
    cleaned: list = []
    for i, part in enumerate(tuple(loc)):
        if not (i > 0 and part in _UNION_TAGS and _union_site(view, tuple(cleaned))):
            cleaned.append(part)
    return tuple(cleaned)


def _annotation(view: SchemaView, loc: tuple):
    """The schema's annotation at a field location (through nested sections), or None."""
    model: type[BaseModel] | None = view.root
    annotation = None
    for part in loc:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return None
        annotation = model.model_fields[part].annotation
        model = view.submodel(annotation)
    return annotation


def _describe(view: SchemaView, error: dict, where: Where) -> list[tuple[int | None, str]]:
    """One pydantic error as message parts ``(line, "field (line N): reason")``."""
    loc = _clean_loc(view, error["loc"])
    cause = (error.get("ctx") or {}).get("error")
    if error["type"] == "value_error" and isinstance(cause, Issues):
        return [_describe_issue(issue, where) for issue in cause.issues]
    field = dotted(loc)
    line = _locate(loc, where)
    if error["type"] == "missing":
        parent = loc[:-1]
        annotation = _annotation(view, parent)
        if loc and isinstance(loc[-1], int) and get_origin(annotation) is tuple:
            expected = len(get_args(annotation))
            return [(line, f"{dotted(parent)} (line {line}): has {loc[-1]} value{'s' if loc[-1] != 1 else ''}; "
                           f"expected {expected}")]
        inside = f" (in {dotted(parent)}, line {where.lines[parent]})" if parent and parent in where.lines else ""
        return [(None, f"{field}: required field is missing{inside}")]
    located = f"{field} (line {line})" if line is not None else field
    return [(line, f"{located}: {_reason(view, error, loc)}")]


def _describe_all(view: SchemaView, errors: list[dict], where: Where) -> list[str]:
    """Every error in file order; a missing field is not reported when a misspelling of it was."""
    suggested = set()
    for e in errors:
        loc = _clean_loc(view, e["loc"])
        if e["type"] == "extra_forbidden" and loc:
            close = closest(str(loc[-1]), _allowed_keys(view, loc))
            if close:
                suggested.add(loc[:-1] + (close,))
    parts = [part for e in errors if not (e["type"] == "missing" and _clean_loc(view, e["loc"]) in suggested)
             for part in _describe(view, e, where)]
    parts.sort(key=lambda p: (p[0] is None, p[0] or 0))  # stable: pydantic's order within a line
    return [text for _, text in parts]


def _describe_issue(issue: Issue, where: Where) -> tuple[int | None, str]:
    field, line = dotted(issue.loc), _locate(issue.loc, where)
    refs = []
    for loc in issue.see:
        ref_line = _locate(loc, where, exact=True)
        refs.append(f"{dotted(loc)}, line {ref_line}" if ref_line is not None else f"{dotted(loc)}: not in the "
                                                                                     f"file, the default")
    if issue.line_last:
        extra = [f"line {line}"] if line is not None else []
        return line, f"{field}: {issue.message}" + (f" ({'; '.join(extra + refs)})" if extra or refs else "")
    located = f"{field} (line {line})" if line is not None else field
    return line, f"{located}: {issue.message}" + (f" (see {'; '.join(refs)})" if refs else "")




def _toplevel_kind(data: Any) -> str:
    if isinstance(data, list):
        return "a list"
    if isinstance(data, str):
        return "a single string"
    if data is None:
        return "null"
    return _kind(data)




def describe_errors(view: SchemaView, errors: list[dict], where: Where) -> list[str]:
    """Every pydantic error of one file as message lines, in file order (see the module docstring)."""
    return _describe_all(view, errors, where)


def toplevel_kind(data: Any) -> str:
    """What a file holds at the top level when it is not a mapping, as its author would name it."""
    return _toplevel_kind(data)
