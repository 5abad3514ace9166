"""Values that are valid but probably not what was meant: a hint naming the field and the likely
mistake, shown before any solving and kept in the report.

The schema refuses what cannot be right (a negative mass, a lower limit above the upper one).
These are the usual unit slips that pass it and then fail late or, worse, succeed:

* radians in a ``_deg`` field (``q_deg: [-1.5708, 0, 0]``, ``orientation_deg: 3.14159``): the
  values are all within ±2π, and some are multiples of 15° written in radians or are not whole;
* a planar arm's gravity perpendicular to its plane (joints about z, gravity along z): the arm
  feels no gravity at all, which is a space arm, not the tutorial's;
* a duration far beyond what the velocity limits need (1500 s for a motion the joints could
  make in 0.5 s): seconds for milliseconds, or a slip of a few zeros (:func:`duration_hint`,
  which needs the goal configuration).

A hint is a warning, not an error: each of these could be meant.
"""

from __future__ import annotations

import math

import numpy as np

TWO_PI = 2 * math.pi
QUARTER_STEP = math.pi / 12  # 15 degrees, in radians
RADIAN_MATCH = 5e-4  # |x - k·π/12| below this, x not whole: a multiple of 15° written in radians
IN_PLANE_FRACTION = 0.01  # gravity's in-plane part below this share of |g|: perpendicular to the plane
SLOW_FACTOR = 100.0  # the duration is this many times what the velocity limits need
SLOW_MIN_S = 30.0  # and longer than this (a slow 10 s motion is a choice, not a slip)
QUINTIC_PEAK = 1.875  # the rest-to-rest quintic's peak velocity, in units of |Δq| / T


def _looks_like_radians(values) -> bool:
    """All within ±2π, something nonzero, and a multiple of 15° in radians or mostly not whole."""
    x = np.asarray(values, float).ravel()
    nonzero = x[np.abs(x) > 1e-12]
    if not nonzero.size or np.any(np.abs(x) > TWO_PI + 1e-6):
        return False
    fractional = np.abs(nonzero - np.round(nonzero)) > 1e-6
    steps = np.round(nonzero / QUARTER_STEP)
    radian_multiple = fractional & (steps != 0) & (np.abs(nonzero - steps * QUARTER_STEP) < RADIAN_MATCH)
    return bool(radian_multiple.any() or fractional.mean() > 0.5)


def _as_degrees(values) -> str:
    return ", ".join(f"{math.degrees(float(v)):.4g}°" for v in np.atleast_1d(values))


def _values(values) -> str:
    return ", ".join(f"{float(v):g}" for v in np.atleast_1d(values))


def _degree_fields(problem) -> list[tuple[str, object]]:
    """(dotted field, value) of every angle the file gives in degrees."""
    fields = [("start.q_deg", problem.start.q_deg)]
    goal = problem.goal
    if "orientation_deg" in type(goal).model_fields:
        fields.append(("goal.orientation_deg", goal.orientation_deg))
    if "rpy_deg" in type(goal).model_fields:
        fields.append(("goal.rpy_deg", goal.rpy_deg))
    return fields


def unit_hints(problem) -> list[str]:
    """Hints about ``problem`` (a validated :class:`~hatopt.problem.Problem`) read from the file
    alone: radians in degree fields, gravity out of a planar arm's plane."""
    hints = []
    for name, value in _degree_fields(problem):
        if _looks_like_radians(value):
            hints.append(f"{name}: {_values(value)} look like radians ({_as_degrees(value)}); "
                         f"this field takes degrees")
    limits = getattr(problem.robot, "joint_limits", None)
    if limits is not None:  # one hint for both bounds
        n = problem.robot.n_joints
        lower = np.broadcast_to(np.asarray(limits.lower_deg, float), (n,))
        upper = np.broadcast_to(np.asarray(limits.upper_deg, float), (n,))
        narrow = np.all(np.abs(np.concatenate([lower, upper])) <= TWO_PI + 1e-6)  # every range within ±2π "degrees"
        if narrow or _looks_like_radians(lower) or _looks_like_radians(upper):
            hints.append(f"robot.joint_limits: lower_deg {_values(lower)} and upper_deg {_values(upper)} look like "
                         f"radians ({_as_degrees(lower)} to {_as_degrees(upper)}); every joint would move through "
                         f"at most {float(np.max(upper - lower)):g}°; these fields take degrees")
    gravity = getattr(problem.robot, "gravity_m_s2", None)
    if gravity is not None and problem.robot.planar:
        g = np.asarray(gravity, float)
        if np.linalg.norm(g) > 0 and np.hypot(g[0], g[1]) < IN_PLANE_FRACTION * np.linalg.norm(g):
            hints.append(f"robot.gravity_m_s2: ({_values(g)}) is perpendicular to the arm's plane (xy; its "
                         f"joints turn about z), so the arm feels no gravity; an arm in a vertical plane, "
                         f"as the tutorial's, has gravity along -y: (0, -9.81, 0)")
    return hints


def duration_hint(problem, model, q_start, q_goal) -> list[str]:
    """A hint when a fixed ``duration_s`` is over :data:`SLOW_FACTOR` times what the velocity
    limits need (the rest-to-rest quintic at its velocity limit: 1.875 × max |Δq| / v_max)."""
    from hatopt.checks.diagnose import minimum_travel_time

    if problem.duration_s == "free":
        return []
    need = QUINTIC_PEAK * minimum_travel_time(model, q_start, q_goal)
    duration = float(problem.duration_s)
    if duration <= SLOW_MIN_S or duration <= SLOW_FACTOR * max(need, 0.01):
        return []
    return [f"duration_s: {duration:g} s is {duration / max(need, 0.01):.3g}× the {need:.3g} s the velocity "
            f"limits need for this motion; milliseconds or minutes written as seconds? (the plan will be "
            f"that slow, and every interval {duration / problem.transcription.intervals:.3g} s long)"]
