"""Reference transcription vs hatopt's main path (pipeline.plan, Ipopt), interleaved A/B runs.

    PYTHONPATH=src python benchmarks/compare_reference.py [--repeats 3] [--cases hard50,hard200,...]
        [--out results/reference-transcription.json]
    PYTHONPATH=src python benchmarks/compare_reference.py --table   # the tables of that JSON

Each repeat solves the case with the reference, then with hatopt (jerk 0, so both minimise
the same effort, or T alone for free time); medians over the repeats. A separate, untimed
run of each with Ipopt's file_print_level 5 reads the NLP's sizes as Ipopt counts them.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
import reference  # noqa: E402

from hatopt.checks.diagnose import precheck  # noqa: E402
from hatopt.pipeline import plan  # noqa: E402
from hatopt.problem import Objective, load_problem  # noqa: E402
from hatopt.checks.verify import verify
from hatopt.task import resolve  # noqa: E402

ROOT = Path(__file__).resolve().parents[1]
KEYS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l")


def hard_variant(N: int):
    """hat_3r with 10 rad/s joints and weak motors (6 / 4 / 1.5 N·m; the quintic needs 8.3 at the shoulder)."""
    p = load_problem(ROOT / "problems/tutorial_bare_arm.yaml")
    limits = p.robot.joint_limits.model_copy(update={"velocity_rad_s": 10.0, "torque_Nm": [6.0, 4.0, 1.5]})
    return with_mesh(p.model_copy(update={"robot": p.robot.model_copy(update={"joint_limits": limits})}), N)


def with_mesh(p, N: int):
    """jerk 0, no free-time regulariser, no refinement: the objective is effort (fixed T) or T alone, on N intervals."""
    return p.model_copy(update={"objective": Objective(effort=1.0, jerk=0.0, free_time_regulariser=0.0), "refine": None,
                                "transcription": p.transcription.model_copy(update={"intervals": N})})


CASES = {
    "hard50": lambda: hard_variant(50), "hard200": lambda: hard_variant(200), "hard400": lambda: hard_variant(400),
    "min_time50": lambda: with_mesh(load_problem(ROOT / "problems/hat_3r_min_time.yaml"), 50),
    "head50": lambda: with_mesh(load_problem(ROOT / "problems/hat_3r_head.yaml"), 50),
    "talos50": lambda: with_mesh(load_problem(ROOT / "problems/talos_hat.yaml"), 50),
}


def optimum(problem, duration, effort):
    return duration if problem.duration_s == "free" else effort


def timings(stats) -> dict:
    """Ipopt's wall and CPU (process) times per function and in total; the CPU times suffer less
    from other processes on a shared machine."""
    return {f"{clock}_{k}": float(stats.get(f"t_{clock}_{k}", np.nan)) for clock in ("wall", "proc")
            for k in (*KEYS, "total")}


def run_reference(problem, model, ipopt_options=None):
    r = reference.solve_reference(**reference.inputs_from_problem(problem, model), ipopt_options=ipopt_options)
    return r, {"time": r.solve_time_s, "build": r.build_time_s, "iterations": r.iterations, "success": r.success,
               "optimum": optimum(problem, r.duration, r.effort), "timing": timings(r.stats),
               "calls": {k: int(r.stats.get(f"n_call_{k}", 0)) for k in KEYS}}


def run_hatopt(problem, model):
    task = resolve(problem, model)
    plans = plan(task, precheck(task), judge_baseline=False)
    res = plans.result
    effort = res.objective * res.scales.get("effort", np.nan) if not problem.duration_s == "free" else np.nan
    return plans, {"time": res.solve_time_s, "build": res.build_time_s, "iterations": res.iterations,
                   "success": res.success, "optimum": optimum(problem, res.duration_s, effort), "timing": timings(res.stats),
                   "calls": {k: int(res.stats.get(f"n_call_{k}", 0)) for k in KEYS}}


SIZE_LINES = {"variables": r"Total number of variables\.*:\s*(\d+)",
              "equality constraints": r"Total number of equality constraints\.*:\s*(\d+)",
              "inequality constraints": r"Total number of inequality constraints\.*:\s*(\d+)",
              "jac_eq_nnz": r"Number of nonzeros in equality constraint Jacobian\.*:\s*(\d+)",
              "jac_ineq_nnz": r"Number of nonzeros in inequality constraint Jacobian\.*:\s*(\d+)",
              "hess_nnz": r"Number of nonzeros in Lagrangian Hessian\.*:\s*(\d+)"}


def ipopt_sizes(path: Path) -> dict:
    text = path.read_text()
    return {k: int(m.group(1)) for k, pattern in SIZE_LINES.items() if (m := re.search(pattern, text))}


def sizes(problem, model) -> dict:
    """The NLP sizes Ipopt reports (after removing fixed variables), for both, in one untimed run each."""
    out = {}
    with tempfile.TemporaryDirectory() as tmp:
        log = {"output_file": str(Path(tmp) / "ref.txt"), "file_print_level": 5}
        run_reference(problem, model, log)
        out["reference"] = ipopt_sizes(Path(log["output_file"]))
        hat_log = Path(tmp) / "hatopt.txt"
        options = {**problem.solver.ipopt, "output_file": str(hat_log), "file_print_level": 5}
        run_hatopt(problem.model_copy(update={"solver": problem.solver.model_copy(update={"ipopt": options})}), model)
        out["hatopt"] = ipopt_sizes(hat_log)
    return out


def median(runs, key):
    return float(np.median([r[key] for r in runs]))


def summarise(runs):
    s = {k: median(runs, k) for k in ("time", "build", "iterations", "optimum")}
    s["per_iteration"] = float(np.median([r["time"] / r["iterations"] for r in runs]))
    s["success"] = all(r["success"] for r in runs)
    s["timing"] = {k: float(np.median([r["timing"][k] for r in runs])) for k in runs[0]["timing"]}
    s["calls"] = runs[0]["calls"]
    return s


def render(results: dict) -> str:
    """Markdown tables from the JSON: per case the medians, then where the time per iteration goes."""
    lines = ["| case | N | ref it | ref solve s | ref ms/it | hatopt it | hatopt solve s | hatopt ms/it | ms/it ratio "
             "| solve ratio | ref optimum | hatopt optimum | rel diff | verify ref / hatopt |", "|" + "---|" * 14]
    split = ["| case | who | variables | eq / ineq rows | jac nnz (eq + ineq) | hess nnz | ms/it CPU: hess_l | jac_g "
             "| f, g, grad_f | Ipopt + MUMPS | total |", "|" + "---|" * 11]
    for name, c in results.items():
        N = int("".join(ch for ch in name if ch.isdigit()))
        r, h = c["reference"], c["hatopt"]
        ms = {who: 1e3 * c[who]["timing"]["proc_total"] / c[who]["iterations"] for who in ("reference", "hatopt")}
        lines.append(f"| {name.rstrip('0123456789')} | {N} | {r['iterations']:.0f} | {r['time']:.2f} | {ms['reference']:.1f} "
                     f"| {h['iterations']:.0f} | {h['time']:.2f} | {ms['hatopt']:.1f} | {ms['hatopt'] / ms['reference']:.2f} "
                     f"| {h['time'] / r['time']:.2f} | {r['optimum']:.5g} | {h['optimum']:.5g} "
                     f"| {100 * c['optimum_rel_diff']:+.3f} % | {'pass' if c['verify']['reference'] else 'fail'} / "
                     f"{'pass' if c['verify']['hatopt'] else 'fail'} |")
        for who in ("reference", "hatopt"):
            t, it, z = c[who]["timing"], c[who]["iterations"], c["sizes"][who]
            per = {k: 1e3 * t[f"proc_{k}"] / it for k in (*KEYS, "total")}
            rest = per["total"] - sum(per[k] for k in KEYS)
            split.append(f"| {name} | {who} | {z['variables']} | {z['equality constraints']} / {z['inequality constraints']} "
                         f"| {z['jac_eq_nnz']} + {z['jac_ineq_nnz']} | {z['hess_nnz']} | {per['nlp_hess_l']:.2f} "
                         f"| {per['nlp_jac_g']:.2f} | {per['nlp_f'] + per['nlp_g'] + per['nlp_grad_f']:.2f} | {rest:.2f} "
                         f"| {per['total']:.2f} |")
    return "\n".join(lines + [""] + split)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser()
    parser.add_argument("--repeats", type=int, default=3)
    parser.add_argument("--cases", default=",".join(CASES))
    parser.add_argument("--out", default=str(ROOT / "results/reference-transcription.json"))
    parser.add_argument("--table", action="store_true", help="only print the tables of the JSON at --out")
    args = parser.parse_args(argv)
    if args.table:
        print(render(json.loads(Path(args.out).read_text())))
        return 0
    results = {}
    for name in args.cases.split(","):
        problem = CASES[name]()
        model = problem.build_model()
        ref_runs, hat_runs = [], []
        for k in range(args.repeats):  # interleaved
            r, ref_run = run_reference(problem, model)
            plans, hat_run = run_hatopt(problem, model)
            ref_runs.append(ref_run), hat_runs.append(hat_run)
            print(f"{name} {k + 1}/{args.repeats}: ref {ref_run['time']:.3f} s {ref_run['iterations']} it, "
                  f"hatopt {hat_run['time']:.3f} s {hat_run['iterations']} it", flush=True)
        ref_verdict, hat_verdict = verify(resolve(problem, model), r.trajectory()), plans.verdict
        case = {"reference": summarise(ref_runs), "hatopt": summarise(hat_runs), "sizes": sizes(problem, model),
                "verify": {"reference": ref_verdict.feasible, "reference_violations": ref_verdict.violations[:6],
                           "hatopt": hat_verdict.feasible, "hatopt_violations": hat_verdict.violations[:6]}}
        a, b = case["reference"]["optimum"], case["hatopt"]["optimum"]
        case["optimum_rel_diff"] = (b - a) / a
        case["time_ratio"] = case["hatopt"]["time"] / case["reference"]["time"]
        case["per_iteration_ratio"] = case["hatopt"]["per_iteration"] / case["reference"]["per_iteration"]
        results[name] = case
        print(json.dumps({name: {k: case[k] for k in ("optimum_rel_diff", "time_ratio", "per_iteration_ratio")}}))
        Path(args.out).parent.mkdir(parents=True, exist_ok=True)
        Path(args.out).write_text(json.dumps(results, indent=1))
    return 0


if __name__ == "__main__":
    sys.exit(main())
