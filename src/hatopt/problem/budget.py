"""What a problem will cost before any work starts: its size, and a budget it must fit.

Every figure comes from the file alone (no model is built): the NLP's variables and
constraints from the mesh (the file's; with ``refine.max_intervals`` given in the file, that
cap, the worst case of refinement), the scheme and the joints; the verifier's RK4 steps from the
duration, the mesh and ``verify.rk4_step_s``; its dense samples; the coal distance
evaluations from the duration and the (body, obstacle) pairs. Time and memory follow from
them by rates measured on this project's 2-core machine (hat_3r, Hermite–Simpson: 11 s to
build and 0.9 GB at 1000 intervals; the verifier's Python RK4 at ~25 µs a step):

* building the NLP ≈ :data:`BUILD_S_PER_UNIT` s and :data:`MEMORY_B_PER_UNIT` bytes per
  collocation node and joint² (the Hessian's blocks), ×3 for an arm cut out of a robot of
  example-robot-data (its CasADi model is heavier);
* each clearance constraint row (a body against an obstacle at a knot) ≈
  :data:`CLEARANCE_S_PER_ROW` s to build and solve and :data:`CLEARANCE_B_PER_ROW` bytes
  (hat_3r_head: 3.3k rows, 12 s to build, 8 s to solve; with 30 more circles, 10.7k rows,
  41 s + 34 s and 2.4 GB);
* verifying both plans ≈ :data:`RK4_S_PER_STEP` s per RK4 step and
  :data:`COAL_S_PER_DISTANCE` s per coal distance.

The default budget (:data:`DEFAULT_BUDGET`) is :data:`MAX_SECONDS` s and :data:`MAX_BYTES`
bytes (a few minutes, a few GiB: what a solve may take on a small machine); ``--budget F``
multiplies both. Beyond it the command line refuses the problem (exit 2, nothing written)
with the estimate and the field to change. The estimate is a guide, within a factor of ~3;
it is meant to refuse the absurd (``intervals: 5000`` on a 7-joint arm, ``duration_s: 1e5`` with obstacles,
``rk4_step_s: 1e-9``), not to predict.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

BUILD_S_PER_UNIT = 6e-4  # per node x joints^2: hat_3r, 2001 nodes, 11 s
MEMORY_B_PER_UNIT = 5e4  # per node x joints^2: hat_3r, 2001 nodes, 0.9 GB
LOADED_ARM_FACTOR = 3.0  # the Talos arm: 9.3 s for 101 nodes of 7 joints
CLEARANCE_S_PER_ROW = 7e-3
CLEARANCE_B_PER_ROW = 2e5
BASE_BYTES = 3e8  # the process before any NLP: Python, CasADi, Pinocchio
RK4_S_PER_STEP = 2.5e-5
COAL_S_PER_DISTANCE = 5e-6
MIN_RK4_STEPS = 32  # per interval, as checks.verify
MAX_REPLAY_STEPS = 100_000  # RK4 steps per pass over a plan (~2.5 s of Python): see replay_step
CLEARANCE_RATE_HZ = 1000.0  # as checks.verify
MAX_SECONDS = 300.0  # five minutes: the shipped hat problems estimate 48-71 s (the hollow hat, the descent, 100-150 intervals)
MAX_BYTES = 4 * 2**30
DEFAULT_BUDGET = 1.0
LONG_DURATION_S = 100.0  # a clearance cost this long a plan incurs is the duration's, not the obstacles'


def replay_step(duration: float, settings) -> float:
    """The RK4 step the verifier uses (``checks.verify``) and this estimate counts:
    ``verify.rk4_step_s``, raised, when the file does not set it, so that one pass over the plan
    takes at most :data:`MAX_REPLAY_STEPS` steps. A plan of up to 100 s keeps the default 1 ms; a
    1500 s one is replayed at 15 ms instead of running for minutes after the solve (a plan that
    long moves slowly; report.md says when the step was raised). A step the file asks for is
    kept: its cost is the budget's."""
    if "rk4_step_s" in settings.model_fields_set:
        return float(settings.rk4_step_s)
    return max(float(settings.rk4_step_s), float(duration) / MAX_REPLAY_STEPS)


def _longest_duration(problem) -> float:
    """The fixed duration, or the upper bound of a free one."""
    return problem.duration_bounds_s[1] if problem.duration_s == "free" else float(problem.duration_s)


class BudgetError(ValueError):
    """The problem's estimated cost is beyond the budget; the message names the field to change."""


@dataclass(frozen=True)
class Estimate:
    """A problem's size and expected cost (see the module's docstring)."""

    nodes: int
    variables: int
    constraints: int
    rk4_steps: int  # both plans: per-interval re-integration and the open-loop replay
    dense_samples: int  # both plans
    obstacle_pairs: int
    coal_distances: int  # both plans
    build_s: float
    verify_s: float
    memory_bytes: float

    @property
    def seconds(self) -> float:
        return self.build_s + self.verify_s

    def words(self) -> str:
        return (f"{self.variables} variables, {self.constraints} constraints, {self.rk4_steps} RK4 steps and "
                f"{self.coal_distances} clearance evaluations to verify: about {self.seconds:.3g} s and "
                f"{self.memory_bytes / 2**30:.2g} GiB")


def _points_per_interval(transcription) -> int:
    return {"hermite-simpson": 2, "trapezoidal": 1}.get(transcription.method, transcription.degree)


def estimate(problem) -> Estimate:
    """The size and cost of ``problem`` (a validated :class:`~hatopt.problem.Problem`)."""
    n = problem.robot.n_joints
    intervals = problem.transcription.intervals
    refine = problem.refine
    if refine is not None and "max_intervals" in refine.model_fields_set:  # a cap the file chose: its worst case
        intervals = max(intervals, refine.max_intervals)
    nodes = intervals * _points_per_interval(problem.transcription) + 1
    free = problem.duration_s == "free"
    duration = _longest_duration(problem)
    variables = 4 * n * nodes + int(free)  # q, v, a and tau at every node
    pairs = 0
    clearance_rows = 0
    if problem.scene is not None:
        bodies = n + (2 if problem.hat is not None else 0)
        pairs = bodies * len(problem.scene.obstacles)
        per_pair = [1 if shape.type == "circle" else 12 for shape in problem.scene.obstacles.values()]
        clearance_rows = bodies * sum(per_pair) * (intervals + 1)
    # defects (q, v) at every point, inverse dynamics at every node, limits on the interpolants
    # (q, v, tau: Bernstein coefficients)
    constraints = 2 * n * (nodes - 1) + n * nodes + 3 * n * (nodes + intervals) + clearance_rows
    step = replay_step(duration, problem.verify)
    per_interval = max(MIN_RK4_STEPS, math.ceil(duration / intervals / step))
    rk4_steps = 2 * (intervals * per_interval + math.ceil(duration / step))
    dense = 2 * intervals * problem.verify.samples_per_interval
    coal = 2 * math.ceil(duration * CLEARANCE_RATE_HZ + 1) * pairs
    factor = 1.0 if problem.robot.planar else LOADED_ARM_FACTOR
    units = nodes * n * n * factor
    return Estimate(nodes, variables, constraints, rk4_steps, dense, pairs, coal,
                    build_s=BUILD_S_PER_UNIT * units + CLEARANCE_S_PER_ROW * clearance_rows,
                    verify_s=RK4_S_PER_STEP * rk4_steps + COAL_S_PER_DISTANCE * coal,
                    memory_bytes=(BASE_BYTES + MEMORY_B_PER_UNIT * units + CLEARANCE_B_PER_ROW * clearance_rows
                                  + 8.0 * 4 * n * dense))


def _culprit(problem, cost: Estimate) -> str:
    """The field whose value drives the larger part of the cost."""
    refine = problem.refine
    clearance_s = COAL_S_PER_DISTANCE * cost.coal_distances
    rk4_s = RK4_S_PER_STEP * cost.rk4_steps
    if problem.scene is not None and cost.constraints > 2 * cost.variables * 3 and cost.build_s > rk4_s:
        return "scene.obstacles"  # the clearance rows outnumber the rest
    if cost.build_s >= max(rk4_s, clearance_s) or cost.memory_bytes > MAX_BYTES:
        if refine is not None and "max_intervals" in refine.model_fields_set \
                and refine.max_intervals > problem.transcription.intervals:
            return "refine.max_intervals"
        return "transcription.intervals"
    if clearance_s > rk4_s:  # coal at 1 kHz: the pairs times the duration; name the unusual one
        return "duration_s" if _longest_duration(problem) > LONG_DURATION_S else "scene.obstacles"
    small_step = problem.verify.rk4_step_s < 1e-4
    return "verify.rk4_step_s" if small_step else "duration_s"


def check_budget(problem, source: str, budget: float = DEFAULT_BUDGET) -> Estimate:
    """The estimate of ``problem``; raise :class:`BudgetError` (one line naming ``source``, the
    field and the factor ``--budget`` would need) when it is beyond ``budget`` times the default."""
    cost = estimate(problem)
    seconds, memory = MAX_SECONDS * budget, MAX_BYTES * budget
    if cost.seconds <= seconds and cost.memory_bytes <= memory:
        return cost
    needed = max(cost.seconds / MAX_SECONDS, cost.memory_bytes / MAX_BYTES)
    raise BudgetError(f"{source}: {_culprit(problem, cost)}: the problem is too large for the budget of "
                      f"{seconds:.3g} s and {memory / 2**30:.3g} GiB ({cost.words()}, estimated before any work); "
                      f"make it smaller, or allow it with --budget {math.ceil(needed * 10) / 10:g}")
