"""Which limits the plan rides, and where: the active constraints in words.

Read from the plan itself on the verifier's dense grid (not from the solver's multipliers),
so the same function describes any planner's plan. A joint's limit is *active* where the
plan is within ``ACTIVE_FRACTION`` of it; consecutive samples form one arc.
"""

from __future__ import annotations

import numpy as np

from hatopt.task import Task
from hatopt.trajectory import Trajectory

ACTIVE_FRACTION = 1e-3  # within 0.1 % of the limit (of the range, for positions)


def _arcs(times: np.ndarray, mask: np.ndarray) -> list[tuple[float, float]]:
    """The [start, end] times of each run of True in ``mask``."""
    edges = np.flatnonzero(np.diff(np.concatenate([[0], mask.astype(int), [0]])))
    return [(float(times[a]), float(times[b - 1])) for a, b in zip(edges[::2], edges[1::2])]


def active_limits(task: Task, trajectory: Trajectory, samples_per_interval: int = 20) -> list[dict]:
    """Every arc where a position, velocity or torque limit is active: limit, joint (from 1),
    side, start and end time (s)."""
    model = task.model
    times = trajectory.dense_times(samples_per_interval)
    s = trajectory.sample(times)
    lower, upper = np.asarray(model.lowerPositionLimit, float), np.asarray(model.upperPositionLimit, float)
    span = np.where(np.isfinite(upper - lower), upper - lower, np.inf)
    checks = [("position", s["q"], lower, upper, ACTIVE_FRACTION * span),
              ("velocity", s["v"], -np.asarray(model.velocityLimit, float), np.asarray(model.velocityLimit, float),
               ACTIVE_FRACTION * np.asarray(model.velocityLimit, float)),
              ("torque", s["tau"], -np.asarray(model.effortLimit, float), np.asarray(model.effortLimit, float),
               ACTIVE_FRACTION * np.asarray(model.effortLimit, float))]
    found = []
    for name, values, low, high, slack in checks:
        for j in range(values.shape[1]):
            for side, mask in (("lower", values[:, j] <= low[j] + slack[j]), ("upper", values[:, j] >= high[j] - slack[j])):
                if not np.isfinite(slack[j]):
                    continue
                found += [{"limit": name, "joint": j + 1, "side": side, "from_s": a, "to_s": b}
                          for a, b in _arcs(times, mask)]
    return sorted(found, key=lambda row: (row["from_s"], row["limit"], row["joint"]))


def describe(rows: list[dict]) -> list[str]:
    """One sentence per active arc ("velocity limit of joint 3 (upper) from 0.02 s to 0.31 s")."""
    out = []
    for row in rows:
        when = (f"at {row['from_s']:.3f} s" if row["to_s"] - row["from_s"] < 1e-9
                else f"from {row['from_s']:.3f} s to {row['to_s']:.3f} s")
        out.append(f"{row['limit']} limit of joint {row['joint']} ({row['side']}) {when}")
    return out
