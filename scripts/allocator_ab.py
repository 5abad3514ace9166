"""A/B of planners.allocator: the same solves with glibc's defaults and with freed memory kept.

    OPENBLAS_NUM_THREADS=1 .venv/bin/python scripts/allocator_ab.py [--pairs 2] [--runs 4] [--cases hard200,talos50]

Each (case, setting) runs in a fresh interpreter (the setting is process-wide), alternating
off/on; in each, ``runs`` single solves as the bench does them (``bench.solve_once``: no
multi-start, no verify), the first not counted. Prints the medians of the solve's wall time and
of the process's user and system CPU over each run (the NLP's build included), and the peak RSS.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

CHILD = """
import json, os, resource, sys
import numpy as np
sys.path[:0] = [{root!r}, {benchmarks!r}]
from benchmarks.bench import hard_variant, solve_once
from hatopt.problem import Discretisation, load_problem

case = {case!r}
if case.startswith("hard"):
    problem = hard_variant(load_problem({hat!r}))
    problem = problem.model_copy(update={{"transcription": Discretisation(intervals=int(case[4:]))}})
    body = True
else:
    problem = load_problem({talos!r})
    problem = problem.model_copy(update={{"transcription": Discretisation(intervals=int(case[5:]))}})
    body = False
rows = []
for k in range({runs}):
    t0 = os.times()
    run = solve_once(problem, body=body)
    t1 = os.times()
    rows.append((run["solve_time_s"], t1.user - t0.user, t1.system - t0.system, run["iterations"]))
solve, user, system, iterations = np.median(np.array(rows[1:]), axis=0)
print(json.dumps({{"solve_s": solve, "user_s": user, "system_s": system, "iterations": iterations,
                  "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}}))
"""


def run_child(case: str, keep: bool, runs: int) -> dict:
    code = CHILD.format(root=str(ROOT), benchmarks=str(ROOT / "benchmarks"), case=case, runs=runs,
                        hat=str(ROOT / "problems/tutorial_bare_arm.yaml"), talos=str(ROOT / "problems/talos_hat.yaml"))
    env = {**os.environ, "HATOPT_KEEP_FREED_MEMORY": "1" if keep else "0", "OPENBLAS_NUM_THREADS": "1"}
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--pairs", type=int, default=2)
    parser.add_argument("--runs", type=int, default=4)
    parser.add_argument("--cases", default="hard200,talos50")
    args = parser.parse_args(argv)
    print("| case | freed memory | solve s | user s (build + solve) | system s (build + solve) | iterations | peak RSS MB |")
    print("|---|---|---|---|---|---|---|")
    for case in args.cases.split(","):
        for _ in range(args.pairs):
            for keep in (False, True):
                r = run_child(case, keep, args.runs)
                print(f"| {case} | {'kept' if keep else 'returned (glibc default)'} | {r['solve_s']:.2f} "
                      f"| {r['user_s']:.2f} | {r['system_s']:.2f} | {r['iterations']:.0f} | {r['peak_rss_mb']:.0f} |",
                      flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
