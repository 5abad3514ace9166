"""The lazy rounds of a 3-D problem's first solve, one line each: rows, iterations, build and solve
time, how deep the plan goes through rows it did not impose, and the process's memory.

    python scripts/lazy_rounds.py problems/g1_hat.yaml            # docs/body-collision.md
    python scripts/lazy_rounds.py problems/g1_hat.yaml norestart  # no restart rule

The solve is ``collocation.transcribe_and_solve`` from the baseline's quintic, as ``hatopt solve``
starts it; the functions it calls are wrapped to print, nothing else changes.
"""

import resource
import sys
import time

from hatopt.checks.diagnose import precheck
from hatopt.pipeline import baseline_duration, path_constraint, plan_baseline
from hatopt.planners import collocation, lazy
from hatopt.planners.multistart import placed
from hatopt.problem import load_problem
from hatopt.task import resolve


def rss_gb() -> float:
    with open("/proc/self/statm") as statm:
        return int(statm.read().split()[1]) * 4096 / 1e9


path, variant = sys.argv[1], (sys.argv[2] if len(sys.argv) > 2 else "")
if variant == "norestart":
    lazy.RESTART_DEPTH_M = float("inf")
task = resolve(load_problem(path))
goal = precheck(task)
duration, _ = baseline_duration(task, goal)
warm = placed(task, plan_baseline(task, goal, duration).trajectory)
constraint = path_constraint(task)
started = time.perf_counter()
solve_nlp, deepest = collocation.solve_nlp, lazy.deepest


def logged_solve(nlp, *args, **kwargs):
    sol = solve_nlp(nlp, *args, **kwargs)
    print(f"[{time.perf_counter() - started:5.0f} s] {sol.g.size} rows: build {sol.build_time_s:.0f} s, "
          f"{sol.iterations} iterations in {sol.solve_time_s:.0f} s, {sol.status}, objective {sol.objective:.5g}, "
          f"RSS {rss_gb():.2f} GB", flush=True)
    return sol


def logged_deepest(constraint, values, missing):
    depth = deepest(constraint, values, missing)
    print(f"        through rows not imposed: {depth * 1000:.1f} mm deep, {int(missing.sum())} (row, node) pairs",
          flush=True)
    return depth


collocation.solve_nlp, lazy.deepest = logged_solve, logged_deepest
result = collocation.transcribe_and_solve(task, warm, None, path_constraint=constraint)
print(f"{result.status}, objective {result.objective:.6g}, rows {result.clearance_rows}, "
      f"{time.perf_counter() - started:.0f} s, peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1e6:.2f} GB")
