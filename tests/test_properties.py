"""Property tests of the problem reader: whatever the text, ProblemError or a Problem, nothing else.

(1) random YAML documents and random mutations of ``problems/tutorial_bare_arm.yaml`` never raise
anything from ``parse_problem`` but :class:`ProblemError`, always as one line naming the
source; (2) a random value in any numeric field either validates or is refused with a
message naming that field.
"""

from __future__ import annotations

import math
import re

import numpy as np
import pinocchio as pin
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from conftest import ROOT
from hatopt.problem import FreeDuration, Problem, ProblemError, parse_problem
from hatopt.model.robots import Payload, planar_arm
from hatopt.model.symbolic import SymbolicModel

HAT_TEXT = (ROOT / "problems" / "tutorial_bare_arm.yaml").read_text()
HAT_DATA = yaml.safe_load(HAT_TEXT)
SOURCE = "problems/random.yaml"

FAST = settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])


def _parse(text) -> Problem | None:
    """parse_problem, asserting that a refusal is one ProblemError line naming the source."""
    try:
        return parse_problem(text, SOURCE)
    except ProblemError as exc:
        message = str(exc)
        assert message.startswith(f"{SOURCE}: "), message
        assert "\n" not in message and "Traceback" not in message, message
        assert "message formatting failed" not in message, message
        return None


# --- (1) random documents ------------------------------------------------------------------

scalars = (st.none() | st.booleans() | st.integers(-10**30, 10**30) | st.floats(allow_nan=True, allow_infinity=True)
           | st.text(max_size=20) | st.sampled_from(["free", "gripper", "hermite-simpson", "closest", "2.0", "yes"]))
keys = st.sampled_from(sorted({*HAT_DATA, *HAT_DATA["robot"], *HAT_DATA["robot"]["joint_limits"], "torqe_Nm",
                               "duration", "q_deg", "intervals"})) | st.text(max_size=12) | st.integers(-5, 5)
documents = st.recursive(scalars, lambda children: st.lists(children, max_size=5)
                         | st.dictionaries(keys, children, max_size=6), max_leaves=30)


@FAST
@given(documents)
def test_random_yaml_documents_give_a_problem_or_a_problem_error(document):
    _parse(yaml.safe_dump(document, allow_unicode=True))


@FAST
@given(st.text(max_size=200))
def test_random_text_gives_a_problem_or_a_problem_error(text):
    _parse(text)


@FAST
@given(st.binary(max_size=200))
def test_random_bytes_give_a_problem_or_a_problem_error(data):
    _parse(data)


NUMBER = re.compile(r"(?<![\w.])-?\d+(?:\.\d+)?(?:e-?\d+)?(?![\w.])")
NASTY = ["-1", "0", "-0.0", ".nan", ".NaN", ".inf", "-.inf", "1e400", "-1e400", "9" * 400, "9" * 5000, '"2.0"',
         "'2'", "true", "no", "on", "null", "~", "", "[]", "{}", "[1, 2]", "{a: 1}", "abc", "1e-3", "0x1F", "0o17",
         "1_000", "1:30", "2024-01-01", "2024-13-45", "!!str 2", "!!float 2", "!!binary aGk=", "!!set {a}",
         "!!python/name:os.system", "!custom 1", "&a 1", "*a", "*nope", "[*a]", "|\n  text", "'unclosed", "[", "{",
         "- 1", "? x", "<<: {a: 1}", "\t1", "\x07", "1e", "1.5e+3", "+.5", "12345678901234567890.5"]
values = st.sampled_from(NASTY) | st.floats(allow_nan=True, allow_infinity=True).map(repr) \
    | st.integers(-10**20, 10**20).map(str)


@st.composite
def mutated_hat(draw):
    lines = HAT_TEXT.splitlines()
    kind = draw(st.sampled_from(["delete", "duplicate", "number", "number", "insert", "tab", "indent"]))
    if kind == "number":
        spans = [m.span() for m in NUMBER.finditer(HAT_TEXT)]
        start, end = draw(st.sampled_from(spans))
        return HAT_TEXT[:start] + draw(values) + HAT_TEXT[end:]
    if kind == "insert":
        at = draw(st.integers(0, len(HAT_TEXT)))
        return HAT_TEXT[:at] + draw(st.text(max_size=5) | values) + HAT_TEXT[at:]
    i = draw(st.integers(0, len(lines) - 1))
    if kind == "delete":
        del lines[i]
    elif kind == "duplicate":
        lines.insert(i, lines[i])
    elif kind == "tab":
        lines[i] = lines[i].replace("  ", "\t", 1)
    else:
        lines[i] = " " * draw(st.integers(0, 6)) + lines[i].lstrip()
    return "\n".join(lines) + "\n"


@FAST
@given(mutated_hat())
def test_mutations_of_hat_3r_give_a_problem_or_a_problem_error(text):
    _parse(text)


# --- (2) one numeric field at a time -------------------------------------------------------

NUMERIC_FIELDS = [
    ("robot", "link_lengths_m", 0), ("robot", "link_lengths_m", 2), ("robot", "link_masses_kg", 1),
    ("robot", "com_fraction"), ("robot", "gravity_m_s2", 1),
    ("robot", "joint_limits", "lower_deg", 0), ("robot", "joint_limits", "upper_deg", 1),
    ("robot", "joint_limits", "velocity_rad_s", 2), ("robot", "joint_limits", "torque_Nm", 0),
    ("hat", "mass_kg"), ("hat", "com_m", 0), ("hat", "inertia_kg_m2", 2), ("hat", "brim_width_m"),
    ("start", "q_deg", 1), ("goal", "position_m", 1), ("goal", "orientation_deg"),
    ("duration_s",), ("transcription", "intervals"), ("objective", "effort"), ("solver", "max_iter"),
]
field_values = (st.floats(allow_nan=True, allow_infinity=True) | st.integers(-10**400, 10**400)
                | st.integers(-10, 10_000) | st.booleans() | st.none() | st.text(max_size=8)
                | st.sampled_from(["2.0", "-1", "nan", "free"]) | st.lists(st.floats(), max_size=3)
                | st.dictionaries(st.text(max_size=3), st.integers(), max_size=2))


def _with(path: tuple, value):
    data = yaml.safe_load(HAT_TEXT)  # a fresh copy
    target = data
    for part in path[:-1]:
        target = target[part]
    target[path[-1]] = value
    return data


def _get(problem: Problem, path: tuple):
    value = problem
    for part in path:
        value = value[part] if isinstance(part, int) else getattr(value, part)
    return value


@settings(max_examples=400, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.sampled_from(NUMERIC_FIELDS), field_values)
def test_a_numeric_field_validates_or_is_named_in_the_refusal(path, value):
    text = yaml.safe_dump(_with(path, value), allow_unicode=True, sort_keys=False)
    field = ".".join(map(str, path))
    try:
        problem = parse_problem(text, SOURCE)
    except ProblemError as exc:
        message = str(exc)
        assert message.startswith(f"{SOURCE}: ") and "\n" not in message, message
        assert "message formatting failed" not in message, message
        # the field itself, or (for a per-joint value given as a list) the field with the index
        assert re.search(rf"(^|[ (]){re.escape(field)}([ .:,)]|$)", message), (field, value, message)
        return
    got = _get(problem, path)
    if path == ("duration_s",) and value == "free":  # the one word a numeric field takes
        assert got == "free" and isinstance(problem.duration, FreeDuration)
        return
    if isinstance(value, str):  # dumped unquoted when PyYAML sees no number (e.g. 1E0); hatopt reads it as one
        assert got == float(value), (field, value, got)
        return
    numbers = value if isinstance(value, list) else [value]  # com_fraction takes a list per joint too
    assert all(isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v) for v in numbers), \
        (field, value, got)
    assert (list(got) if isinstance(value, list) else [got]) == [float(v) if isinstance(got, float) else v
                                                                  for v in numbers], (field, value, got)


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(st.integers(1, 5).flatmap(lambda n: st.tuples(
    st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n),  # lengths
    st.lists(st.floats(0.01, 5.0), min_size=n, max_size=n),  # masses
    st.lists(st.floats(0.0, 1.0), min_size=n, max_size=n),  # centre-of-mass fractions
    st.floats(0.0, 2.0),  # hat mass
    st.integers(0, 2**31 - 1),  # seed of the states
)))
def test_random_planar_models_keep_the_casadi_pinocchio_agreement(case):
    lengths, masses, fractions, hat_mass, seed = case
    payload = Payload(hat_mass, (0.1, -0.02, 0.0), np.diag([1e-4, 2e-4, 3e-4])) if hat_mass > 0 else None
    model = planar_arm(lengths, masses=masses, com_fractions=fractions, payload=payload)
    data = model.createData()
    rnea = SymbolicModel(model).rnea()
    rng = np.random.default_rng(seed)
    for _ in range(5):
        q, v, a = (rng.uniform(-3, 3, model.nv) for _ in range(3))
        np.testing.assert_allclose(np.array(rnea(q, v, a)).ravel(), pin.rnea(model, data, q, v, a), atol=1e-10,
                                   rtol=1e-12)
