"""The measurements behind docs/objective.md: regularised and unregularised formulations.

``python benchmarks/objective_study.py [--quick]`` prints the tables (Markdown). Formulations
other than the shipped one are set up here by patching ``Transcription`` (the package has no
switch for them):

* ``old``     — the previous default: Simpson effort + jerk 1e-4 (baseline-normalised);
* ``simpson`` — Simpson effort, nothing else;
* ``exact``   — the shipped objective: effort integrated exactly on the plan's polynomials;
* ``jump``    — exact effort + the jumps of da/dt at the knots, Σ h (Δ da/dt)², weighted 1e-4
  against the baseline's jerk (O(h⁴) on smooth plans, large on a_k = c, a_m = -c/2);
* ``c1``      — exact effort + da/dt continuous at the knots as a constraint (no ringing mode).

Minimum time: ``old`` is T / T_baseline + 1e-2 (effort / effort_baseline + 1e-4 jerk /
jerk_baseline); ``pure`` is T alone; ``shipped`` is T + 1e-3 effort / Σ τmax².
"""

from __future__ import annotations

import argparse
import contextlib
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from hatopt.checks.diagnose import precheck  # noqa: E402
from hatopt.pipeline import baseline_duration, plan  # noqa: E402
from hatopt.planners import collocation  # noqa: E402
from hatopt.planners.collocation import Transcription, _Block  # noqa: E402
from hatopt.problem import Refine, load_problem  # noqa: E402
from hatopt.task import resolve  # noqa: E402

ORIGINAL = {name: getattr(Transcription, name) for name in ("cost_terms", "_objective", "_limit_scales", "__init__")}


def _simpson_terms(self):
    terms = ORIGINAL["cost_terms"](self)
    h_row, weights = self.H[0, :], self.scheme.weights
    terms["effort"] = sum(weights[i] * ca.sum2(h_row * ca.sum1(t**2)) for i, t in enumerate(self.local_tau) if weights[i])
    return terms


def _jerk_jumps(self):
    a = self.polys["a"]
    start = a[1] / self.H  # da/dt at s = 0 of each interval
    end = sum(p * a[p] for p in range(1, len(a))) / self.H  # at s = 1
    jump = start[:, 1:] - end[:, :-1]
    return jump, (self.H[0, 1:] + self.H[0, :-1]) / 2


def _jump_objective(weight):
    def objective(self, scales):
        ORIGINAL["_objective"](self, scales)
        jump, h = _jerk_jumps(self)
        penalty = ca.sum2(h * ca.sum1(jump**2))
        jerk = ORIGINAL["cost_terms"](self)["jerk"]
        reference = float(ca.Function("j", [self.variables(), self.parameters()], [jerk])(
            self.initial_guess(), self.parameter_values()))
        self.objective = self.objective + weight * penalty / max(reference, 1e-12)
    return objective


def _c1_init(self, *args, **kwargs):
    ORIGINAL["__init__"](self, *args, **kwargs)
    jump, _ = _jerk_jumps(self)
    zero = np.zeros(self.n)
    self.blocks.append(_Block("jerk continuity", jump, zero, zero, "rad/s³", "interval", np.arange(1, self.N)))


@contextlib.contextmanager
def formulation(name: str):
    """Patch Transcription into one of the formulations of the module docstring."""
    patches = {"old": {"cost_terms": _simpson_terms, "_limit_scales": lambda self, d: {}},
               "simpson": {"cost_terms": _simpson_terms},
               "exact": {}, "shipped": {}, "pure": {},
               "jump": {"_objective": _jump_objective(1e-4)},
               "c1": {"__init__": _c1_init}}[name]
    try:
        for attr, value in patches.items():
            setattr(Transcription, attr, value)
        yield
    finally:
        for attr, value in ORIGINAL.items():
            setattr(Transcription, attr, value)
    assert collocation.Transcription is Transcription


def variant(name="hat_3r", intervals=50, velocity=None, torque=None, objective=None, **updates):
    problem = load_problem(ROOT / "problems" / f"{name}.yaml")
    limits = problem.robot.joint_limits
    changed = {}
    if velocity is not None:
        changed["velocity_rad_s"] = [velocity] * problem.robot.n_joints
    if torque is not None:
        changed["torque_Nm"] = list(torque)
    robot = problem.robot.model_copy(update={"joint_limits": limits.model_copy(update=changed)})
    problem = problem.model_copy(update={
        "robot": robot, "transcription": problem.transcription.model_copy(update={"intervals": intervals}), **updates})
    if objective:
        problem = problem.model_copy(update={"objective": problem.objective.model_copy(update=objective)})
    return problem


OBJECTIVES = {"old": {"jerk": 1e-4, "free_time_regulariser": 1e-2}, "pure": {"free_time_regulariser": 0.0}}


def solve(problem, name: str) -> dict:
    problem = problem.model_copy(update={"objective": problem.objective.model_copy(update=OBJECTIVES.get(name, {}))})
    task = resolve(problem)
    goal = precheck(task)
    start = time.perf_counter()
    with formulation(name):
        plans = plan(task, goal, judge_baseline=False)
    verdict, result = plans.verdict, plans.result
    rounds = plans.extra.get("refinement", {}).get("rounds")
    return {"effort": verdict.effort, "gap": max(verdict.max_interval_defect_q_rad, verdict.max_interval_defect_v_rad_s),
            "iterations": sum(r["iterations"] for r in rounds) if rounds else result.iterations,
            "intervals": rounds[-1]["intervals"] if rounds else problem.transcription.intervals,
            "duration": result.duration_s, "success": result.success, "feasible": verdict.feasible,
            "wall": time.perf_counter() - start, "fallback": baseline_duration(task, goal)[1] is None}


PROBLEMS = {"hat_3r": {}, "hat_3r, v ≤ 10, τ ≤ (6, 6, 2)": {"velocity": 10.0, "torque": (6.0, 6.0, 2.0)}}


def effort_table(meshes, names, refine: bool):
    print("| problem | mesh | formulation | effort | vs exact | gate gap | iterations | wall (s) |")
    print("|---|---|---|---|---|---|---|---|")
    for label, limits in PROBLEMS.items():
        for intervals in meshes:
            rows = {}
            for name in names:
                updates = {"refine": Refine(tolerance=1e-4) if refine else None}
                rows[name] = solve(variant(intervals=intervals, **limits, **updates), name)
            reference = rows["exact"]["effort"]
            for name, r in rows.items():
                mesh = f"{intervals} → {r['intervals']}" if refine else f"{intervals}"
                print(f"| {label} | {mesh} | {name} | {r['effort']:.5g} | {100 * (r['effort'] / reference - 1):+.2f} % "
                      f"| {r['gap']:.1e}{'' if r['gap'] <= 1e-4 else ' ✗'} | {r['iterations']} | {r['wall']:.1f} |",
                      flush=True)


def min_time_table(refine: bool):
    print("| problem | upper bound (s) | formulation | T* (s) | vs pure | gate gap | iterations |")
    print("|---|---|---|---|---|---|---|")
    for label, name, intervals in (("hat_3r_min_time", "hat_3r_min_time", 100),
                                   ("weak shoulder, free time (no feasible quintic)", "hat_3r_weak_shoulder", 100)):
        rows = {}
        for upper in (10.0, 2.0):
            for formulation_name in ("old", "pure", "shipped"):
                problem = variant(name, intervals, duration_s="free", duration_bounds_s=(0.3, upper),
                                  refine=Refine(tolerance=1e-4) if refine else None)
                rows[(upper, formulation_name)] = solve(problem, formulation_name)
        for (upper, formulation_name), r in rows.items():
            reference = rows[(upper, "pure")]["duration"]
            print(f"| {label}{' (fallback)' if r['fallback'] else ''} | {upper:g} | {formulation_name} "
                  f"| {r['duration']:.5f} | {100 * (r['duration'] / reference - 1):+.3f} % | {r['gap']:.1e} "
                  f"| {r['iterations']} |", flush=True)


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="50 intervals only, no refinement, no minimum time")
    args = parser.parse_args(argv)
    names = ["old", "simpson", "exact", "jump", "c1"]
    print("## Fixed duration, uniform mesh\n")
    effort_table([50] if args.quick else [50, 200], names, refine=False)
    if args.quick:
        return 0
    print("\n## Fixed duration, refined until the gate passes (refine.tolerance 1e-4)\n")
    effort_table([50], names, refine=True)
    print("\n## Minimum time, 100 intervals\n")
    min_time_table(refine=False)
    print("\n## Minimum time, refined (refine.tolerance 1e-4)\n")
    min_time_table(refine=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
