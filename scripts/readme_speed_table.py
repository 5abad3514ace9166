"""The README's speed table, from a ``hatopt bench`` run's JSON (the numbers of one run only).

    python scripts/readme_speed_table.py [results/bench.json]

One row per (problem, intervals) of the solve cases: each path's median solve time and
iterations, the reference transcription's, and the main paths' ratios to it (solve time and
time per iteration, medians of the same run), with the optima's relative difference.
"""

import json
import sys
from collections import defaultdict


def _time(seconds: float) -> str:
    return f"{seconds * 1000:.0f} ms" if seconds < 1 else f"{seconds:.1f} s"


def _cell(case: dict | None) -> str:
    if case is None:
        return "—"
    cell = f"{_time(case['solve_time_s']['median'])}, {case['iterations']['median']:.0f} it."
    return cell if case["success"] else cell + " (failed)"


def table(results: dict) -> str:
    cases = defaultdict(dict)
    for case in results["cases"]:
        if case.get("kind") == "collocation":
            cases[(case["problem"], case["intervals"])][case["path"]] = case
    ratios = {r["case"]: r for r in results["reference_ratios"]}
    lines = ["| case, intervals | Ipopt (main path) | Fatrop | reference | Ipopt / reference: solve, per iteration "
             "| Fatrop / reference: solve, per iteration | optima, Ipopt vs reference |",
             "|---|---|---|---|---|---|---|"]
    for (problem, intervals), paths in cases.items():
        def ratio(path: str) -> str:
            r = ratios.get(f"{problem}/N={intervals}/{path}")
            return "—" if r is None else f"{r['solve_time']:.2f}×, {r['time_per_iteration']:.2f}×"
        r = ratios.get(f"{problem}/N={intervals}/ipopt")
        optima = "—" if r is None else f"{r['optimum']:.5g} vs {r['reference_optimum']:.5g} ({r['optimum_rel_diff']:+.2%})"
        lines.append(f"| {problem}, {intervals} | {_cell(paths.get('ipopt'))} | {_cell(paths.get('fatrop'))} | "
                     f"{_cell(paths.get('reference'))} | {ratio('ipopt')} | {ratio('fatrop')} | {optima} |")
    for case in results["cases"]:
        if case.get("kind") == "cli":
            lines.append(f"| `{case['command'].replace('python -m ', '')}`, cold process | {_time(case['wall_time_s']['median'])} | | | | | |")
    return "\n".join(lines)


if __name__ == "__main__":
    with open(sys.argv[1] if len(sys.argv) > 1 else "results/bench.json") as file:
        print(table(json.load(file)))
