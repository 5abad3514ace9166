"""The benchmark: where the time of a solve goes, how it grows with N, and what each fast path buys.

Every solve case runs along one or more *paths*: ``ipopt`` — the plain path and the
reference: Ipopt on the plain layout, CasADi's interpreted SX functions, hatopt's default
options; ``fatrop`` — the same NLP in the stagewise layout, solved by Fatrop; and (full mode,
N = 50) ``ipopt+compiled`` / ``fatrop+compiled`` — the NLP's functions generated as C,
compiled once (the first run, reported separately, with a fresh cache) and loaded from the
cache for the timed runs. Each path is printed as a ratio to the plain path measured in the
same run (absolute times drift between machines), with the optimum's relative difference.

Cases (each timed over ``repeats`` runs; the median and the spread are reported):

* **hat_3r** (the 3R arm) at N = 25, 50, 100, 200, 400 intervals (short mode: 25 and 50),
  solved as :func:`hatopt.pipeline.solve_problem` does it — model, baseline,
  :func:`~hatopt.collocation.transcribe_and_solve` — without plots or verification in the
  timed part. Per solve: NLP build time (as in a fresh process; once more with the solver kept,
  as in a sweep over variants), solve time, iterations, time per iteration, and the
  split of the solver's wall time (``t_wall_total`` of ``solver.stats()``, recorded because
  the solver is created with ``record_time``) between CasADi function evaluations (the sum
  of the ``t_wall_nlp_*`` entries: f, g, grad_f, jac_g, hess_l, grad) and the rest, "solver +
  linear algebra" (Ipopt's iteration with MUMPS, or Fatrop's Riccati recursion).
* **arm_2r** at N = 50, a 2-link arm built in code.
* **talos_hat** at N = 50: the 7-joint left arm cut out of Talos (``problems/talos_hat.yaml``)
  without its body's clearance rows (short mode: the plain path only); full mode also
  **talos_hat+body**, once, with them (the lazy rounds: minutes).
* **hat_3r_min_time** (full mode): minimum-time placement, ``duration_s: free``, on its file's
  mesh, warm-started from the shortest feasible time-scaled quintic.
* **cli**: ``python -m hatopt solve problems/tutorial_bare_arm.yaml --out TMP`` as a subprocess, cold
  start, with plots (and once more with ``--no-plots`` to show what the plots cost); full mode
  also ``problems/hat_3r.yaml``, the README's main job.
* **verify** of the N = 50 plan (Python RK4 over ``pin.aba``).

Then least-squares fits on log-log over the hat cases, per path, give the exponents p of
time-per-iteration ∝ N^p and solve time ∝ N^p (and of the build time and of both parts of
the split). The figures are compared with the project's speed targets (``TARGETS``) as
ratios (≤ 1 meets it); nothing here asserts on a timing.

Results are printed as tables and written atomically to ``results/bench.json``; each solve case
also goes to ``results/bench.partial.json`` as it finishes (removed at the end), so a run that
fails late keeps what it measured.
``hatopt bench [--short] [--repeats K] [--out PATH]``; exit code 0 when every timed run
succeeded, 1 when a solve did not converge or a CLI run failed (the JSON and the tables say
which), 2 for bad arguments.
"""

from __future__ import annotations

import datetime as _dt
import gc
import json
import math
import os
import platform
import subprocess
import sys

from hatopt.planners.backends import BACKENDS, FUNCTION_EVAL_KEYS, function_eval_keys, time_split
import tempfile
import time
from pathlib import Path

import numpy as np

from hatopt.outputs.files import write_text

DEFAULT_OUT = Path("results") / "bench.json"
HAT_FILE = Path("problems") / "tutorial_bare_arm.yaml"  # the bare 3R arm; its cases are named hat_3r
FULL_INTERVALS = (25, 50, 100, 200, 400)
SHORT_INTERVALS = (25, 50)
DEFAULT_REPEATS = {"full": 5, "short": 2}
ARM_2R_INTERVALS = 50
VERIFY_INTERVALS = 50
CLI_TIMEOUT_S = 600


# the project's speed targets, for context only: printed as ratios, never asserted
TARGETS = {
    "solve_time_s_N50": 0.150,
    "solve_time_s_N400": 1.2,
    "fatrop_solve_time_s_N50": 0.030,
    "fatrop_solve_time_s_N400": 0.250,
    "iterations": 45,
    "time_per_iteration_exponent": 1.1,
    "arm_7dof_solve_time_s_N50": 1.0,
    "arm_7dof_body_solve_time_s_N50": 10.0,  # with the body's clearance rows (issue 12)
}
ARM_7DOF_FILE = Path("problems") / "talos_hat.yaml"
ARM_7DOF_INTERVALS = 50

PLAIN_PATH = "ipopt"  # SX functions, interpreted, Ipopt with hatopt's default options: the reference
# the solver paths timed on every hat case, and (full mode) the compiled ones at N = 50
PATHS = tuple(BACKENDS)  # every registered solver backend
COMPILED_PATHS = tuple(f"{name}+compiled" for name in BACKENDS)
COMPILED_INTERVALS = 50
# the plainest correct transcription of the same problem (benchmarks/reference.py), timed in the
# same process on the cases below; every row reports its ratio to it and both optima
REFERENCE_PATH = "reference"
HARD_INTERVALS = {"full": (50, 200, 400), "short": (50,)}
HARD_LIMITS = {"velocity_rad_s": 10.0, "torque_Nm": [6.0, 4.0, 1.5]}  # the quintic needs 8.3 N·m at the shoulder


# --------------------------------------------------------------------------------------------
# statistics


def summary(values) -> dict:
    """Median and spread (min, max, quartiles) of a list of numbers, plus the values themselves."""
    a = np.asarray([float(v) for v in values], float)
    if a.size == 0:
        return {"n": 0, "median": None, "min": None, "max": None, "q1": None, "q3": None, "values": []}
    q1, med, q3 = np.percentile(a, [25, 50, 75])
    return {"n": int(a.size), "median": float(med), "min": float(a.min()), "max": float(a.max()),
            "q1": float(q1), "q3": float(q3), "values": a.tolist()}


def fit_exponent(sizes, values) -> float | None:
    """Least-squares slope p of log(value) = p log(size) + c; None without two distinct sizes."""
    x = np.asarray(sizes, float)
    y = np.asarray(values, float)
    keep = np.isfinite(x) & np.isfinite(y) & (x > 0) & (y > 0)
    x, y = x[keep], y[keep]
    if np.unique(x).size < 2:
        return None
    slope, _ = np.polyfit(np.log(x), np.log(y), 1)
    return float(slope)


# --------------------------------------------------------------------------------------------
# machine


def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown"


def machine_info() -> dict:
    import casadi
    import pinocchio

    from hatopt.planners.allocator import keep_freed_memory, settings as malloc_settings

    from hatopt import __version__

    try:
        usable = len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        usable = os.cpu_count()
    return {
        "platform": platform.platform(),
        "machine": platform.machine(),
        "cpu": _cpu_model(),
        "cpu_count": os.cpu_count(),
        "cpu_usable": usable,
        "python": platform.python_version(),
        "python_implementation": platform.python_implementation(),
        "casadi": casadi.__version__,
        "pinocchio": pinocchio.__version__,
        "freed_memory_kept": keep_freed_memory(),  # every path and the reference alike (planners.allocator)
        "malloc_settings": malloc_settings(),
        "numpy": np.__version__,
        "hatopt": __version__,
        "omp_num_threads": os.environ.get("OMP_NUM_THREADS"),
    }


# --------------------------------------------------------------------------------------------
# timed pieces


def _find_hat_file() -> Path:
    """problems/tutorial_bare_arm.yaml from the working directory, else from the source checkout."""
    for root in (Path.cwd(), Path(__file__).resolve().parents[1]):
        if (root / HAT_FILE).is_file():
            return (root / HAT_FILE).resolve()
    raise FileNotFoundError(f"{HAT_FILE} not found in {Path.cwd()} nor in the source checkout; "
                            "run the benchmark from the project root")


def _split(stats: dict) -> dict:
    """The solver's wall time split into CasADi function evaluations and the rest."""
    return time_split(stats)


def with_path(problem, path: str):
    """``problem`` solved along a path: "ipopt" or "fatrop", "+compiled" for compiled functions."""
    backend, _, compiled = path.partition("+")
    return problem.model_copy(update={"solver": problem.solver.model_copy(
        update={"backend": backend, "compile": bool(compiled), **{name: {} for name in BACKENDS}})})


def solve_once(problem, fresh: bool = True, body: bool = True) -> dict:
    """One solve as ``pipeline.solve_problem`` does it (no verify, no plots), with its timings.

    ``fresh``: forget the solvers this process built, as a new ``hatopt solve`` would (compiled
    code is then loaded from the disk cache); otherwise the solver of the last run is reused,
    as in a sweep over variants of one problem.
    """
    from hatopt.planners.baseline import plan_baseline
    from hatopt.planners.collocation import transcribe_and_solve
    from hatopt.checks.diagnose import precheck
    from hatopt.pipeline import baseline_duration, path_constraint
    from hatopt.planners.backends import forget_solvers
    from hatopt.task import resolve

    if fresh:
        forget_solvers()
    gc.collect()
    t0 = time.perf_counter()
    task = resolve(problem)
    model = task.model
    goal = precheck(task)
    baseline = plan_baseline(task, goal, baseline_duration(task, goal)[0])
    prep = time.perf_counter() - t0
    constraint = path_constraint(task) if body or task.scene is not None else None  # body: a humanoid's own
    result = transcribe_and_solve(task, baseline.trajectory, path_constraint=constraint)
    compiled = result.compiled or {}
    return _run_record(prep, result, plan_optimum(problem, result.trajectory), model,
                       compiled_now=bool(compiled.get("compiled_now")), compile_note=compiled.get("note"))


def _run_record(prep: float, result, optimum: float, model, compiled_now: bool = False,
                compile_note: str | None = None) -> dict:
    """One timed solve, the same for every path: times, iterations, outcome, the optimum, the split."""
    iterations = int(result.iterations)
    return {
        "model_and_baseline_s": prep,
        "build_time_s": float(result.build_time_s),
        "solve_time_s": float(result.solve_time_s),
        "iterations": iterations,
        "time_per_iteration_s": float(result.solve_time_s) / iterations if iterations > 0 else float("nan"),
        "success": bool(result.success),
        "status": result.status,
        "objective": float(result.objective),
        "compiled_now": compiled_now,
        "compile_note": compile_note,
        "optimum": optimum,
        # every lazy round's split, not only the last one's (a reference result has no rounds)
        "split": result.total_split if hasattr(result, "total_split") else _split(result.stats),
        "_result": result,
        "_model": model,
    }


def plan_optimum(problem, trajectory) -> float:
    """The optimum as the file states it, measured the same way on every path's plan: T for a
    free duration, else the effort ∫Στ² dt on a dense resample (20 samples per interval)."""
    if problem.duration_s == "free":
        return float(trajectory.duration)
    times = trajectory.dense_times(20)
    power = np.sum(trajectory.sample(times)["tau"] ** 2, axis=1)
    return float(np.sum(np.diff(times) * (power[1:] + power[:-1]) / 2))


def solve_reference_once(problem) -> dict:
    """One solve of ``problem`` by the reference transcription, with the same timings as :func:`solve_once`."""
    from benchmarks.reference import inputs_from_problem, solve_reference

    gc.collect()
    t0 = time.perf_counter()
    inputs = inputs_from_problem(problem)
    prep = time.perf_counter() - t0
    weights = {"effort": 0.0, "time": 1.0} if problem.duration_s == "free" else {"effort": 1.0, "time": 0.0}
    result = solve_reference(**inputs, weights=weights)
    return _run_record(prep, result, plan_optimum(problem, result.trajectory()), inputs["model"])


def solve_case(name: str, problem, repeats: int, progress, path: str = PLAIN_PATH, body: bool = True
               ) -> tuple[dict, list[dict]]:
    """``repeats`` solves of ``problem`` along ``path``: the case's summary and the raw runs.
    ``body`` False: an arm cut out of a humanoid without its body's clearance rows.

    With compiled code the first run compiles (or finds the library in the cache); it is
    reported as ``first_run`` and left out of the medians, which are then warm-cache figures.
    """
    solve = solve_reference_once if path == REFERENCE_PATH else (lambda p, **kw: solve_once(p, body=body, **kw))
    problem = problem if path == REFERENCE_PATH else with_path(problem, path)
    runs, first = [], None
    N = problem.transcription.intervals
    if problem.solver.compile:
        progress(f"{name} N={N} {path}: first run (compiles unless cached)")
        first = solve_once(problem, body=body)
    for k in range(repeats):
        progress(f"{name} N={N} {path}: solve {k + 1}/{repeats}")
        runs.append(solve(problem))
    progress(f"{name} N={N} {path}: once more with the solver kept (a sweep)")
    kept = solve(problem) if path == REFERENCE_PATH else solve_once(problem, fresh=False, body=body)
    split = [r["split"] for r in runs]
    keys = sorted({k for s in split for k in s["parts"]})
    case = {
        "id": f"{name}/N={N}/{path}",
        "kind": "collocation",
        "problem": name,
        "path": path,
        "intervals": N,
        "joints": problem.robot.n_joints,
        "runs": repeats,
        "success": all(r["success"] for r in runs),
        "statuses": sorted({r["status"] for r in runs}),
        "model_and_baseline_s": summary(r["model_and_baseline_s"] for r in runs),
        "build_time_s": summary(r["build_time_s"] for r in runs),
        "solve_time_s": summary(r["solve_time_s"] for r in runs),
        "iterations": summary(r["iterations"] for r in runs),
        "time_per_iteration_s": summary(r["time_per_iteration_s"] for r in runs),
        "ipopt_t_wall_total_s": summary(s["t_wall_total"] for s in split),
        "function_eval_s": summary(s["function_eval_s"] for s in split),
        "ipopt_and_linear_solver_s": summary(s["ipopt_s"] for s in split),
        "function_eval_fraction": summary(s["function_eval_s"] / s["t_wall_total"] for s in split
                                          if s["t_wall_total"] > 0),
        "function_eval_parts_s": {k: summary(s["parts"].get(k, 0.0) for s in split) for k in keys},
        "function_eval_calls": {k: int(np.median([s["calls"].get(k, 0) for s in split])) for k in keys},
        "function_eval_keys_missing": [f"t_wall_{k}" for k in (FUNCTION_EVAL_KEYS if path == REFERENCE_PATH
                                                               else function_eval_keys(problem.solver.backend))
                                       if k not in keys],
        "objective": summary(r["objective"] for r in runs),
        "optimum": summary(r["optimum"] for r in runs),
        "build_time_kept_solver_s": kept["build_time_s"],
    }
    if first is not None:
        case["first_run"] = {"build_time_s": first["build_time_s"], "solve_time_s": first["solve_time_s"],
                             "compiled_now": first["compiled_now"], "note": first["compile_note"]}
    if _checkpoint is not None:
        _checkpoint(case)
    return case, runs


_checkpoint = None  # set by run(): writes every finished solve case to OUT's .partial.json


def _partial_path(out: Path) -> Path:
    return out.with_name(out.stem + ".partial.json")


def _start_checkpoints(out: Path) -> None:
    """Every solve case, as it finishes, goes to ``OUT.partial.json`` (atomically), so that a run that
    fails or is stopped late keeps what it measured (the full run takes about an hour) and ``OUT``
    itself (the last complete run) is not touched until the end."""
    global _checkpoint
    done: list[dict] = []

    def checkpoint(case: dict) -> None:
        done.append(case)
        write_text(_partial_path(out), json.dumps(_jsonable({"schema": 2, "partial": True, "cases": done}), indent=2,
                                                  allow_nan=False) + "\n")

    _checkpoint = checkpoint


def _arm_2r_problem():
    """A 2R arm (L = 0.4, 0.3 m, no hat) moving from hanging down to a reachable point in 2 s.

    The schema requires ``goal.orientation_deg``; it is set to the link-2 angle of the IK
    solution closest to the start, so that the final-pose constraint of the collocation
    (position and orientation) is consistent with the 2 joints.
    """
    from hatopt.planners.ik import planar_ik, select_branch
    from hatopt.problem import Problem

    data = {
        "name": "arm_2r",
        "description": "benchmark: a 2R arm, hanging down to (0.3, 0.4) m in 2 s",
        "robot": {"link_lengths_m": [0.4, 0.3], "link_masses_kg": [1.0, 0.75]},
        "hat": None,
        "start": {"q_deg": [-90.0, 0.0]},
        "goal": {"position_m": [0.3, 0.4], "orientation_deg": 0.0},
        "duration_s": 2.0,
        "transcription": {"intervals": ARM_2R_INTERVALS},
        "solver": {"max_iter": 500},
    }
    problem = Problem.model_validate(data)
    model = problem.build_model()
    chosen = select_branch(planar_ik(model, problem.goal.position_m, None), problem.q_start)
    data["goal"]["orientation_deg"] = math.degrees(float(np.sum(chosen.q)))
    return Problem.model_validate(data)


def _arm_2r_case(repeats: int, progress) -> dict:
    """The 2R case through the pipeline, or a skip note saying why it cannot go through."""
    from hatopt.planners.baseline import plan_baseline
    from hatopt.task import resolve

    problem = _arm_2r_problem()
    try:
        plan_baseline(resolve(problem))
    except ValueError as exc:
        note = (f"skipped: the pipeline cannot plan a 2-joint arm as-is. baseline.goal_configurations "
                f"passes goal.orientation_deg (required by the schema) to ik.planar_ik, which refuses an "
                f"angle for 2 joints: \"{exc}\". Fixing it belongs in baseline.py (pass None for 2 joints).")
        progress(f"arm_2r: {note}")
        return {"id": f"arm_2r/N={ARM_2R_INTERVALS}", "kind": "collocation", "problem": "arm_2r",
                "intervals": ARM_2R_INTERVALS, "joints": 2, "skipped": True, "note": note}
    case, _ = solve_case("arm_2r", problem, repeats, progress)
    return case


def _arm_7dof_cases(hat_file: Path, repeats: int, paths, progress, with_body: bool = False) -> list[dict]:
    """Talos's 7-joint left arm (problems/talos_hat.yaml) at N = 50, on each of ``paths``, without
    its body's clearance rows (the solver paths compared on one NLP, as before the body); with
    ``with_body`` also once with them on the plain path (``talos_hat+body``: its lazy rounds take
    minutes, docs/body-collision.md), and once more on the file's own mesh (60 intervals: the
    issue's "default mesh")."""
    from hatopt.problem import Discretisation as Transcription, load_problem

    as_filed = load_problem(hat_file.parents[1] / ARM_7DOF_FILE)
    problem = as_filed.model_copy(update={"transcription": Transcription(intervals=ARM_7DOF_INTERVALS)})
    cases = [solve_case(problem.name, problem, repeats, progress, path, body=False)[0] for path in paths]
    if with_body:
        cases.append(solve_case(f"{problem.name}+body", problem, 1, progress, PLAIN_PATH)[0])
        if as_filed.transcription.intervals != ARM_7DOF_INTERVALS:
            cases.append(solve_case(f"{problem.name}+body", as_filed, 1, progress, PLAIN_PATH)[0])
    return cases


def _verify_case(problem, model, trajectory, repeats: int, progress) -> dict:
    from hatopt.checks.verify import verify
    from hatopt.task import resolve

    times, feasible = [], None
    for k in range(repeats):
        progress(f"verify N={problem.transcription.intervals}: run {k + 1}/{repeats}")
        gc.collect()
        t0 = time.perf_counter()
        verdict = verify(resolve(problem, model), trajectory)
        times.append(time.perf_counter() - t0)
        feasible = bool(verdict.feasible)
    return {"id": f"verify/{problem.name}/N={problem.transcription.intervals}", "kind": "verify",
            "problem": problem.name, "intervals": problem.transcription.intervals, "runs": repeats,
            "feasible": feasible, "rk4_step_s": problem.verify.rk4_step_s, "time_s": summary(times)}


def _cli_case(hat_file: Path, runs: int, plots: bool, progress) -> dict:
    """``python -m hatopt solve FILE --out TMP`` in a fresh interpreter, timed from outside."""
    times, codes, errors = [], [], []
    command = [sys.executable, "-m", "hatopt", "solve", str(hat_file)] + ([] if plots else ["--no-plots"])
    for k in range(runs):
        progress(f"cli {hat_file.name} {'with' if plots else 'without'} plots: run {k + 1}/{runs}")
        with tempfile.TemporaryDirectory(prefix="hatopt-bench-") as tmp:
            t0 = time.perf_counter()
            done = subprocess.run(command + ["--out", tmp], capture_output=True, text=True,
                                  cwd=hat_file.parents[1], timeout=CLI_TIMEOUT_S)
            times.append(time.perf_counter() - t0)
        codes.append(done.returncode)
        if done.returncode != 0:
            tail = [line for line in done.stderr.strip().splitlines() if line.strip()]
            errors.append(tail[-1] if tail else f"exit code {done.returncode}")
    shown = Path("problems") / hat_file.name
    return {"id": f"cli/{hat_file.stem}/solve{'' if plots else ' --no-plots'}", "kind": "cli", "plots": plots,
            "problem": hat_file.stem,
            "command": " ".join(["python", "-m", "hatopt", "solve", str(shown), "--out", "TMP"]
                                + ([] if plots else ["--no-plots"])),
            "runs": runs, "returncodes": codes, "success": all(c == 0 for c in codes),
            "errors": sorted(set(errors)), "wall_time_s": summary(times)}


# --------------------------------------------------------------------------------------------
# the benchmark


def _exponents(hat_cases: list[dict]) -> dict:
    """Fitted growth exponents, per solver path."""
    return {path: _path_exponents([c for c in hat_cases if c["path"] == path])
            for path in dict.fromkeys(c["path"] for c in hat_cases)}


def _path_exponents(hat_cases: list[dict]) -> dict:
    cases = [c for c in hat_cases if c.get("success")]
    sizes = [c["intervals"] for c in cases]

    def med(key):
        return [c[key]["median"] for c in cases]

    per_iter = lambda key: [c[key]["median"] / c["iterations"]["median"] for c in cases]  # noqa: E731
    fits = {
        "time_per_iteration": fit_exponent(sizes, med("time_per_iteration_s")),
        "solve_time": fit_exponent(sizes, med("solve_time_s")),
        "build_time": fit_exponent(sizes, med("build_time_s")),
        "function_eval_per_iteration": fit_exponent(sizes, per_iter("function_eval_s")),
        "ipopt_per_iteration": fit_exponent(sizes, per_iter("ipopt_and_linear_solver_s")),
    }
    local = []
    for a, b in zip(cases, cases[1:]):
        local.append({"from": a["intervals"], "to": b["intervals"],
                      "time_per_iteration": fit_exponent([a["intervals"], b["intervals"]],
                                                         [a["time_per_iteration_s"]["median"],
                                                          b["time_per_iteration_s"]["median"]])})
    return {"method": "least squares of log(median) on log(N) over the converged hat cases",
            "intervals": sizes, **fits, "local_time_per_iteration": local}


def _target(target: str, case: str, measured: float, limit: float) -> dict:
    """One target row: the measured value against its limit (ratio ≤ 1 meets it)."""
    return {"target": target, "case": case, "measured": measured, "limit": limit, "ratio": measured / limit}


def _target_ratios(hat_cases: list[dict], arm: dict, arm_7dof: list[dict], exponents: dict) -> list[dict]:
    """Each applicable target with the measured value and the ratio measured / target (≤ 1 meets)."""
    rows = []
    by_n = {(c["path"], c["intervals"]): c for c in hat_cases}
    for path, prefix in (("ipopt", ""), ("fatrop", "fatrop_")):
        for n in (50, 400):
            limit = TARGETS[f"{prefix}solve_time_s_N{n}"]
            if (path, n) in by_n:
                case = by_n[path, n]
                rows.append(_target(f"hat_3r N={n} {path} solve time ≤ {limit:g} s", case["id"],
                                    case["solve_time_s"]["median"], limit))
    for case in [c for c in hat_cases if c["path"] == PLAIN_PATH] + ([arm] if not arm.get("skipped") else []):
        limit = TARGETS["iterations"]
        rows.append(_target(f"{case['id']} iterations ≤ {limit}", case["id"], case["iterations"]["max"], limit))
    for path, fits in exponents.items():
        p = fits.get("time_per_iteration")
        if p is not None:
            limit = TARGETS["time_per_iteration_exponent"]
            rows.append(_target(f"{path} time/iteration growth ≤ N^{limit:g}", f"hat_3r fit {path}", p, limit))
    for case in arm_7dof:
        body = case["id"].split("/")[0].endswith("+body")
        limit = TARGETS["arm_7dof_body_solve_time_s_N50" if body else "arm_7dof_solve_time_s_N50"]
        rows.append(_target(f"7-joint arm{' with its body' if body else ''} N={case['intervals']} {case['path']} "
                            f"solve time ≤ {limit:g} s", case["id"], case["solve_time_s"]["median"], limit))
    return rows


def _paired(cases: list[dict], path: str):
    """(case, the case of ``path`` on the same problem and mesh) for every other solved collocation case."""
    solved = [c for c in cases if c["kind"] == "collocation" and not c.get("skipped")]
    by_mesh = {(c["problem"], c["intervals"]): c for c in solved if c["path"] == path}
    for case in solved:
        reference = by_mesh.get((case["problem"], case["intervals"]))
        if reference is not None and case is not reference:
            yield case, reference


def plain_path_ratios(cases: list[dict]) -> list[dict]:
    """Every solve case against the plain path on the same problem and mesh, measured in this run."""
    rows = []
    for case, reference in _paired(cases, PLAIN_PATH):
        if case["path"] == REFERENCE_PATH:  # another objective scaling: compared in reference_ratios
            continue
        ratio = lambda key: case[key]["median"] / reference[key]["median"]  # noqa: E731
        rows.append({"case": case["id"], "plain": reference["id"], "solve_time": ratio("solve_time_s"),
                     "iterations": ratio("iterations"), "time_per_iteration": ratio("time_per_iteration_s"),
                     "function_eval": ratio("function_eval_s"), "build_time": ratio("build_time_s"),
                     "objective_rel_diff": abs(case["objective"]["median"] / reference["objective"]["median"] - 1)})
    return rows


def reference_ratios(cases: list[dict]) -> list[dict]:
    """Every solve case against the reference transcription on the same problem and mesh, this run:
    time ratios and the relative difference of the optima (the file's objective, measured alike)."""
    rows = []
    for case, reference in _paired(cases, REFERENCE_PATH):
        ratio = lambda key: case[key]["median"] / reference[key]["median"]  # noqa: E731
        rows.append({"case": case["id"], "reference": reference["id"], "solve_time": ratio("solve_time_s"),
                     "iterations": ratio("iterations"), "time_per_iteration": ratio("time_per_iteration_s"),
                     "optimum": case["optimum"]["median"], "reference_optimum": reference["optimum"]["median"],
                     "optimum_rel_diff": case["optimum"]["median"] / reference["optimum"]["median"] - 1,
                     "both_converged": bool(case["success"] and reference["success"])})
    return rows


def hard_variant(hat):
    """hat_3r with fast joints (10 rad/s) and weak motors (6, 4, 1.5 N·m), jerk 0: both the main
    paths and the reference minimise the effort alone."""
    limits = hat.robot.joint_limits.model_copy(update=HARD_LIMITS)
    return hat.model_copy(update={
        "name": "hat_3r_hard", "robot": hat.robot.model_copy(update={"joint_limits": limits}),
        "objective": hat.objective.model_copy(update={"jerk": 0.0})})


def run(short: bool, repeats: int, out: Path, *, quiet: bool = False) -> dict:
    """Run the benchmark, write ``out`` (JSON, atomically) and return what it holds."""
    from hatopt.planners.allocator import keep_freed_memory
    from hatopt.problem import Discretisation as Transcription, load_problem

    if repeats < 1:
        raise ValueError(f"repeats must be at least 1, got {repeats}")
    started = time.perf_counter()

    def progress(message: str) -> None:
        if not quiet:
            print(f"[bench {time.perf_counter() - started:6.1f} s] {message}", file=sys.stderr, flush=True)

    global _checkpoint
    _start_checkpoints(Path(out))
    keep_freed_memory()  # before the first case: the same allocator for every path and the reference
    hat_file = _find_hat_file()
    hat = load_problem(hat_file).model_copy(update={"name": "hat_3r"})  # the bench's name for the bare 3R arm
    intervals = SHORT_INTERVALS if short else FULL_INTERVALS
    cli_runs = 1 if short else max(3, repeats)

    # the first solve in a process also loads the Ipopt plugin and warms caches: timed, not counted
    progress("warm-up solve (not counted)")
    warm = solve_once(hat.model_copy(update={"transcription": Transcription(intervals=min(intervals))}))

    hat_cases, plan_n50 = [], None
    for n in intervals:
        problem = hat.model_copy(update={"transcription": Transcription(intervals=n)})
        for path in PATHS:
            case, runs = solve_case(hat.name, problem, repeats, progress, path)
            hat_cases.append(case)
            if n == VERIFY_INTERVALS and path == PLAIN_PATH:
                plan_n50 = (problem, runs[0]["_model"], runs[0]["_result"].trajectory)
    compiled_cases = []
    if not short:  # compiled code, with a fresh cache so that the first run shows the compile time
        with tempfile.TemporaryDirectory(prefix="hatopt-bench-cache-") as cache:
            os.environ["HATOPT_CACHE_DIR"], saved = cache, os.environ.get("HATOPT_CACHE_DIR")
            try:
                problem = hat.model_copy(update={"transcription": Transcription(intervals=COMPILED_INTERVALS)})
                compiled_cases = [solve_case(hat.name, problem, repeats, progress, path)[0] for path in COMPILED_PATHS]
            finally:
                if saved is None:
                    os.environ.pop("HATOPT_CACHE_DIR")
                else:
                    os.environ["HATOPT_CACHE_DIR"] = saved

    arm = _arm_2r_case(repeats, progress)
    arm_7dof = _arm_7dof_cases(hat_file, repeats, (PLAIN_PATH,) if short else PATHS, progress, with_body=not short)
    # minimum time (duration free) on its own file's mesh; full mode only
    min_time = load_problem(hat_file.with_name("hat_3r_min_time.yaml"))
    extra_cases = [] if short else [solve_case("hat_3r_min_time", min_time, repeats, progress, path)[0]
                                    for path in PATHS]
    # the harder variant and the other problems on every path, the reference included
    hard = hard_variant(hat)
    hard_cases = [solve_case(hard.name, hard.model_copy(update={"transcription": Transcription(intervals=n)}),
                             repeats, progress, path)[0]
                  for n in HARD_INTERVALS["short" if short else "full"] for path in (*PATHS, REFERENCE_PATH)]
    reference_cases = [solve_case(hat.name, hat.model_copy(update={"transcription": Transcription(intervals=50)}),
                                  repeats, progress, REFERENCE_PATH)[0]]
    if not short:
        reference_cases.append(solve_case("hat_3r_min_time", min_time, repeats, progress, REFERENCE_PATH)[0])
        head = load_problem(hat_file.with_name("hat_3r_head.yaml"))
        reference_cases += [solve_case(head.name, head, repeats, progress, path)[0] for path in (*PATHS, REFERENCE_PATH)]
        talos = load_problem(hat_file.parents[1] / ARM_7DOF_FILE).model_copy(
            update={"transcription": Transcription(intervals=ARM_7DOF_INTERVALS)})
        reference_cases.append(solve_case(talos.name, talos, repeats, progress, REFERENCE_PATH)[0])
    verify_case = _verify_case(*plan_n50, repeats, progress) if plan_n50 else None
    # the bare arm, and (full runs) the README's main job: the hat on the humanoid's head, with its
    # three warm starts, lazy clearance rounds and mesh refinement
    cli_files = [hat_file] + ([] if short else [hat_file.with_name("hat_3r.yaml")])
    cli_cases = [_cli_case(f, cli_runs, plots, progress) for f in cli_files for plots in (True, False)]

    exponents = _exponents(hat_cases)
    cases = (hat_cases + compiled_cases + [arm] + arm_7dof + extra_cases + hard_cases + reference_cases
             + ([verify_case] if verify_case else []) + cli_cases)
    results = {
        "schema": 2,
        "created": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "mode": "short" if short else "full",
        "repeats": repeats,
        "machine": machine_info(),
        "solver": {"plain_path": PLAIN_PATH, "paths": list(PATHS) + ([] if short else list(COMPILED_PATHS)),
                   "ipopt_linear_solver": "mumps", "function_eval_keys": [f"t_wall_{k}" for k in FUNCTION_EVAL_KEYS]},
        "warmup": {"intervals": min(intervals), "build_time_s": warm["build_time_s"],
                   "solve_time_s": warm["solve_time_s"], "note": "first solve in the process, not counted"},
        "cases": cases,
        "fitted_exponents": exponents,
        "targets": _target_ratios(hat_cases, arm, arm_7dof, exponents),
        "plain_path_ratios": plain_path_ratios(cases),
        "reference_ratios": reference_ratios(cases),
        "notes": [arm["note"]] if arm.get("skipped") else [],
        "total_time_s": None,
    }
    results["total_time_s"] = time.perf_counter() - started
    write_text(out, json.dumps(_jsonable(results), indent=2, allow_nan=False) + "\n")
    _checkpoint = None
    _partial_path(Path(out)).unlink(missing_ok=True)
    progress(f"wrote {out}")
    return results


def _jsonable(value):
    """Plain JSON values; NaN and infinities (a failed split, say) become null."""
    if isinstance(value, dict):
        return {str(k): _jsonable(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_jsonable(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, np.integer):
        return int(value)
    return value


def failures(results: dict) -> list[str]:
    """What did not succeed among the timed runs (non-converged solves, failed CLI runs)."""
    bad = []
    for case in results["cases"]:
        if case.get("skipped"):
            continue
        if case["kind"] == "collocation" and not case["success"]:
            bad.append(f"{case['id']}: the solver returned {', '.join(case['statuses'])}")
        if case["kind"] == "cli" and not case["success"]:
            bad.append(f"{case['id']}: exit codes {case['returncodes']}: {'; '.join(case['errors'])}")
    return bad


# --------------------------------------------------------------------------------------------
# printing


def _ms(x) -> str:
    return "—" if x is None else f"{1e3 * x:.1f}"


def _spread_ms(s: dict) -> str:
    if s["n"] == 0:
        return "—"
    if s["n"] == 1:
        return _ms(s["median"])
    return f"{_ms(s['median'])} ({_ms(s['min'])}–{_ms(s['max'])})"


def render(results: dict, console=None) -> None:
    """Print the benchmark's tables (rich) to ``console`` (stdout by default)."""
    from rich import box
    from rich.console import Console
    from rich.markup import escape
    from rich.table import Table

    if console is None:
        console = Console(highlight=False)
        if not console.is_terminal:
            console.width = 150
    m = results["machine"]
    console.print(f"hatopt bench ({results['mode']}, {results['repeats']} runs per case): {m['cpu']}, "
                  f"{m['cpu_usable']}/{m['cpu_count']} CPUs, Python {m['python']}, CasADi {m['casadi']}, "
                  f"Pinocchio {m['pinocchio']}, {m['platform']}", soft_wrap=True)
    ratio_of = {r["case"]: r for r in results["targets"] if "solve time" in r["target"]}
    iter_ratio = {r["case"]: r for r in results["targets"] if "iterations" in r["target"]}

    table = Table(title=f"Collocation solves, {results['repeats']} per case: median (min–max), times in ms; "
                        "NLP build in a fresh process, 'kept': with the solver of the previous variant kept (a "
                        "sweep); f-evals + solver+LS = the solver's t_wall_total", box=box.SIMPLE_HEAD)
    for column in ("case", "N", "path", "NLP build", "kept", "solve", "iter", "ms/iter", "f-evals", "solver+LS",
                   "evals", "vs target"):
        table.add_column(column, justify="left" if column in ("case", "vs target") else "right",
                         no_wrap=column not in ("NLP build", "solve", "vs target"))
    for case in results["cases"]:
        if case["kind"] != "collocation":
            continue
        if case.get("skipped"):
            table.add_row(case["problem"], str(case["intervals"]), *["—"] * 9, "[yellow]skipped (see note)[/]")
            continue
        it = case["iterations"]
        targets = []
        if case["id"] in ratio_of:
            targets.append(f"solve {ratio_of[case['id']]['ratio']:.2f}×")
        if case["id"] in iter_ratio:
            targets.append(f"iter {iter_ratio[case['id']]['ratio']:.2f}×")
        status = "" if case["success"] else " [red]" + escape(",".join(case["statuses"])) + "[/]"
        if "first_run" in case:
            first = case["first_run"]
            targets.append(f"first run: build {first['build_time_s']:.1f} s"
                           + (" (compiled)" if first["compiled_now"] else "") + (" " + first["note"] if first["note"] else ""))
        table.add_row(
            case["problem"] + status, str(case["intervals"]), case["path"], _spread_ms(case["build_time_s"]),
            _ms(case["build_time_kept_solver_s"]),
            _spread_ms(case["solve_time_s"]),
            f"{it['median']:g}" if it["min"] == it["max"] else f"{it['median']:g} ({it['min']:g}–{it['max']:g})",
            f"{1e3 * case['time_per_iteration_s']['median']:.2f}",
            _ms(case["function_eval_s"]["median"]), _ms(case["ipopt_and_linear_solver_s"]["median"]),
            f"{100 * case['function_eval_fraction']['median']:.0f} %", ", ".join(targets),
        )
    console.print(table)
    preps = [(c["intervals"], c["model_and_baseline_s"]["median"]) for c in results["cases"]
             if c["kind"] == "collocation" and not c.get("skipped")]
    if preps:
        console.print("  not in the table: model + baseline (Pinocchio model, IK, quintic) before the build, "
                      "median " + ", ".join(f"{_ms(t)} ms at N={n}" for n, t in preps), soft_wrap=True)

    parts = Table(title="CasADi function evaluations per solve: median ms (calls)", box=box.SIMPLE_HEAD)
    keys = [k for k in FUNCTION_EVAL_KEYS]
    parts.add_column("case", no_wrap=True)
    for k in keys:
        parts.add_column(k.removeprefix("nlp_"), justify="right", no_wrap=True)
    parts.add_column("solver+LS", justify="right", no_wrap=True)
    parts.add_column("t_wall_total", justify="right", no_wrap=True)
    for case in results["cases"]:
        if case["kind"] != "collocation" or case.get("skipped"):
            continue
        cells = []
        for k in keys:
            s = case["function_eval_parts_s"].get(k)
            cells.append("—" if s is None else f"{_ms(s['median'])} ({case['function_eval_calls'].get(k, 0)})")
        parts.add_row(case["id"], *cells, _ms(case["ipopt_and_linear_solver_s"]["median"]),
                      _ms(case["ipopt_t_wall_total_s"]["median"]))
    console.print(parts)

    other = Table(title="Other timings: median (min–max) ms", box=box.SIMPLE_HEAD)
    for column in ("case", "runs", "time", "result"):
        other.add_column(column, justify="right" if column in ("runs", "time") else "left", no_wrap=True)
    for case in results["cases"]:
        if case["kind"] == "verify":
            other.add_row(f"verify N={case['intervals']} (RK4 step {case['rk4_step_s']:g} s, pin.aba)",
                          str(case["runs"]), _spread_ms(case["time_s"]),
                          "feasible" if case["feasible"] else "[red]not feasible[/]")
        elif case["kind"] == "cli":
            result = ("exit 0" if case["success"]
                      else f"[red]exit {escape(str(case['returncodes']))}: {escape('; '.join(case['errors']))}[/]")
            other.add_row(case["command"], str(case["runs"]), _spread_ms(case["wall_time_s"]), result)
    w = results["warmup"]
    other.add_row(f"warm-up solve N={w['intervals']} (first in process, not counted)", "1",
                  _ms(w["build_time_s"] + w["solve_time_s"]), f"build {_ms(w['build_time_s'])} + solve "
                  f"{_ms(w['solve_time_s'])}")
    console.print(other)

    ratios = Table(title="Against the plain path (Ipopt, interpreted SX functions) on the same problem and mesh, "
                         "this run: ratio of medians (< 1 is faster)", box=box.SIMPLE_HEAD)
    for column in ("case", "solve", "iterations", "time/iter", "f-evals", "NLP build", "optimum rel. diff"):
        ratios.add_column(column, justify="left" if column == "case" else "right", no_wrap=True)
    for r in results["plain_path_ratios"]:
        ratios.add_row(r["case"], f"{r['solve_time']:.2f}", f"{r['iterations']:.2f}", f"{r['time_per_iteration']:.2f}",
                       f"{r['function_eval']:.2f}", f"{r['build_time']:.2f}", f"{r['objective_rel_diff']:.1e}")
    console.print(ratios)

    against = Table(title="Against the reference transcription (benchmarks/reference.py: textbook Hermite–Simpson, "
                          "limits at the nodes only, default Ipopt) on the same problem and mesh, this run: ratio "
                          "of medians (< 1 is faster) and the optima (effort N²m²s, or T* s)", box=box.SIMPLE_HEAD)
    for column in ("case", "solve", "iterations", "time/iter", "optimum", "reference", "rel. diff"):
        against.add_column(column, justify="left" if column == "case" else "right", no_wrap=True)
    for r in results.get("reference_ratios", []):
        against.add_row(r["case"], f"{r['solve_time']:.2f}", f"{r['iterations']:.2f}", f"{r['time_per_iteration']:.2f}",
                        f"{r['optimum']:.5g}", f"{r['reference_optimum']:.5g}", f"{r['optimum_rel_diff']:+.2%}")
    console.print(against)

    def fmt(p):
        return "—" if p is None else f"{p:.2f}"

    for path, e in results["fitted_exponents"].items():
        console.print(f"Fitted exponents, {path}, over N = {e['intervals']} (time ∝ N^p): time/iteration p = "
                      f"{fmt(e['time_per_iteration'])}, solve time p = {fmt(e['solve_time'])}, NLP build p = "
                      f"{fmt(e['build_time'])}; per iteration: function evaluations p = "
                      f"{fmt(e['function_eval_per_iteration'])}, solver + linear algebra p = "
                      f"{fmt(e['ipopt_per_iteration'])}", soft_wrap=True)
        if e["local_time_per_iteration"]:
            console.print("  local time/iteration exponents: " + ", ".join(
                f"{x['from']}→{x['to']}: {fmt(x['time_per_iteration'])}" for x in e["local_time_per_iteration"]))
    console.print("Targets (for context; ratio = measured / target, ≤ 1 meets it):")
    for r in results["targets"]:
        mark = "[green]meets[/]" if r["ratio"] <= 1 else "[red]misses[/]"
        console.print(f"  {r['target']}: measured {r['measured']:.4g}, ratio {r['ratio']:.2f} {mark}")
    for note in results["notes"]:
        console.print(f"[yellow]note:[/] arm_2r {escape(note)}", soft_wrap=True)
    for bad in failures(results):
        console.print(f"[red]failed:[/] {escape(bad)}", soft_wrap=True)
    console.print(f"total {results['total_time_s']:.1f} s")


# --------------------------------------------------------------------------------------------
# command line


def main(argv=None) -> int:
    """``python benchmarks/bench.py [--short] [--repeats K] [--out PATH]``: ``hatopt bench``
    (its options are the command line's, click like every other command); returns the exit code."""
    from hatopt.cli import run

    try:
        run(["bench", *(sys.argv[1:] if argv is None else argv)])
    except SystemExit as exc:
        return int(exc.code or 0)
    return 0


if __name__ == "__main__":
    sys.exit(main())
