"""The ``hatopt`` command line: solve, compare, export, view, pareto, sweep, workspace, validate, eom, bench.

Exit codes: 0 solved and feasible; 1 solved but not feasible,
the goal impossible, or the solver failed (the report still says why); 2 bad input (a file,
an option, an output folder that cannot be written); 130 interrupted (Ctrl-C), 143 terminated
(SIGTERM). Errors are one line on stderr, never a traceback. A result folder is replaced as one
set (``outputs.publish``): the interruption's line says whether it holds the earlier or the new set.

Progress (each stage, each solver iteration) shows as a live status line on a terminal and as
plain timestamped lines on stderr otherwise (pipes, CI logs); ``HATOPT_PROGRESS_LINES=1`` forces
the lines on a terminal too, ``=0`` turns them off. They start once the problem has loaded, so a
bad file still gets exactly one line.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import sys
import time
from pathlib import Path

import click
from rich.console import Console
from rich.markup import escape
from rich.table import Table
from rich.text import Text

from hatopt.planners.ik import JointLimitError, UnreachableGoalError
from hatopt.planners.backends import BACKENDS
from hatopt.problem import FixedDuration, ProblemError, load_problem
from hatopt.problem.budget import DEFAULT_BUDGET, MAX_BYTES, MAX_SECONDS, BudgetError, check_budget
from hatopt.pareto import DEFAULT_FACTOR, DEFAULT_POINTS
from hatopt import signals
from hatopt.outputs import publish
from hatopt.outputs.report import OutputCollision, check_destination, duration_text, mesh_intervals, peak_torque_ratio

DEFAULT_OUT = Path("results")
EXIT_FEASIBLE, EXIT_INFEASIBLE, EXIT_BAD_INPUT = 0, 1, 2

MAX_VIOLATIONS_SHOWN = 5  # per planner on the terminal; report.md lists them all

# markup off: messages carry user text (file names, keys) that may contain [brackets]
err = Console(stderr=True, highlight=False, markup=False)
out = Console(highlight=False, markup=False)
if not out.is_terminal and "COLUMNS" not in os.environ:
    out.width = 120  # pipes and CI logs: keep long violation lines unwrapped (the table fits 80)


def _progress_lines() -> bool:
    """Plain progress lines on stderr: forced by HATOPT_PROGRESS_LINES=1 (=0: never), else
    whenever stderr is not a terminal, where the live status shows nothing."""
    flag = os.environ.get("HATOPT_PROGRESS_LINES")
    if flag in ("0", "1"):
        return flag == "1"
    return not err.is_terminal


def _progress_line(text: str) -> None:
    """One timestamped progress line on stderr, when :func:`_progress_lines` says so."""
    if _progress_lines():
        err.print(f"{time.strftime('%H:%M:%S')} {text}", soft_wrap=True)


class _Progress:
    """A problem's stages and solver iterations: the live status on a terminal, and timestamped
    lines ("12:00:01 hat_3r: Ipopt iteration 1") on stderr when :func:`_progress_lines`.

    The lines begin once the input is known to be good: the solver checks its options (the
    file's solver.ipopt / solver.fatrop) only when it starts, so the first lines (building the
    NLP) are held, with their times, until the first iteration or the next stage; a refused
    option is then still the one line on stderr."""

    def __init__(self, name: str, solver_label: str):
        self.name, self.label, self.lines = name, solver_label, _progress_lines()
        self.round, self.last = 1, 0
        self._status = None
        self._held: list[str] | None = []  # None once the lines flow

    def __enter__(self):
        self._context = err.status(f"{self.name}: starting…")
        self._status = self._context.__enter__()
        return self

    def __exit__(self, *exc):
        self._flush()
        return self._context.__exit__(*exc)

    def _flush(self) -> None:
        for line in self._held or []:
            err.print(line, soft_wrap=True)
        self._held = None

    def discard(self) -> None:
        """Forget the held lines (the input was refused: its error is the only line)."""
        self._held = None if self._held is None else []

    def stage(self, text: str, hold: bool = False) -> None:
        if self._status is not None:
            self._status.update(f"{self.name}: {text}…")
        if not self.lines:
            return
        line = f"{time.strftime('%H:%M:%S')} {self.name}: {text}"
        if hold and self._held is not None:
            self._held.append(line)
            return
        self._flush()
        err.print(line, soft_wrap=True)

    def building(self, text: str) -> None:
        """A stage before the solver has accepted its options (see the class)."""
        self.stage(text, hold=self.last == 0)

    def iteration(self, k: int, objective: float | None = None, violation: float | None = None) -> None:
        """Solver iteration ``k``, with the iterate's (scaled) objective and largest constraint
        violation when the solver gives them."""
        if k <= self.last:  # the count starts again: another solve (a warm start, a lazy round, a mesh round)
            self.round += 1
        self.last = k
        figures = ""
        if objective is not None and violation is not None and math.isfinite(violation):
            figures = f": scaled objective {objective:.4g}, constraint violation {violation:.1e}"
        self.stage(f"{self.label} iteration {k}" + (f" (solve {self.round})" if self.round > 1 else "")
                   + figures)


def _warning(text: str) -> None:
    """One warning line on stderr (a plausibility hint: the input is valid but probably a slip)."""
    err.print(f"[bold yellow]warning:[/] {escape(text)}", markup=True, soft_wrap=True)


def _error(text: str) -> None:
    """One error line on stderr."""
    err.print(f"[bold red]error:[/] {escape(text)}", markup=True, soft_wrap=True)


def _refuse_collision(exc: OutputCollision, path) -> None:
    _error(f"{exc.folder}/ holds the results of {exc.previous}, not of {path}; nothing written: "
           f"write elsewhere with --out DIR, or give the problem another name (name: in {path})")


def _out_dir(value: str) -> Path:
    """The --out folder, refused with one line (exit 2) when it is empty: an empty path would
    mean the current folder, which is never what was meant."""
    if not value.strip():
        _error("--out: an empty path; give a folder (--out results, or --out . for the current folder)")
        sys.exit(EXIT_BAD_INPUT)
    return Path(value)


def _budget_option(command):
    """``--budget F``: allow F times the default budget of time and memory (``problem.budget``)."""
    return click.option("--budget", "budget", default=DEFAULT_BUDGET, show_default=True,
                        type=click.FloatRange(0, None, min_open=True),
                        help=f"Refuse problems estimated (before any work) to need more than F x "
                             f"{MAX_SECONDS:g} s or F x {MAX_BYTES / 2**30:g} GiB on this machine.")(command)


def _load(path: str, backend: str | None = None, compile: bool | None = None, budget: float | None = None):
    """The problem in ``path``, with the command line's solver choices applied over the file's;
    with ``budget``, refused (exit 2, one line) when its estimated cost is beyond it."""
    try:
        problem = load_problem(path)
        if budget is not None:
            check_budget(problem, path, budget)
    except (ProblemError, BudgetError) as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", markup=True, soft_wrap=True)
        sys.exit(EXIT_BAD_INPUT)
    update = {}
    if backend is not None and backend != problem.solver.backend:
        # the file's options belong to its own backend; the other one starts from its defaults
        update.update(backend=backend, **{name: {} for name in BACKENDS})
    if compile is not None:
        update["compile"] = compile
    return problem.model_copy(update={"solver": problem.solver.model_copy(update=update)}) if update else problem


def _summary(report: dict, timings: dict | None = None) -> Table:
    """The terminal's table (at most 80 columns); the solve time comes from the run, not the report."""
    times = (timings or {}).get("planners", {})
    table = Table(title=f"{report['problem']}: {duration_text(report)}, {mesh_intervals(report)} intervals")
    for column in ("planner", "feasible", "effort N²m²s", "|τ|/limit", "solve s", "iter", "viol."):
        table.add_column(column, justify="right" if column not in ("planner", "feasible") else "left", no_wrap=True)
    for name, p in report["planners"].items():
        ratio = peak_torque_ratio(p)
        solve_time = times.get(name, {}).get("solve_time_s")
        table.add_row(
            name, Text("yes", "green") if p["feasible"] else Text("no", "red"), f"{p['effort']:.4g}", f"{ratio:.2f}",
            "—" if solve_time is None else f"{solve_time:.3f}",
            "—" if p.get("iterations") is None else str(p["iterations"]), str(len(p["violations"])),
        )
    return table


def _profile(timings: dict) -> list[Table]:
    """Where the optimiser's solves went (each NLP function's evaluations, and the rest, summed
    over every solve that led to the plan), each of those solves, and the run's phases."""
    record = timings["planners"]["collocation"]
    split = record["split"]
    solves = record.get("solves") or []
    count = f", {len(solves)} solves" if len(solves) > 1 else ""
    table = Table(title=f"where the solves' {split['t_wall_total']:.3f} s went{count} (build "
                        f"{record['build_time_s']:.3f} s of the last mesh before it)")
    for column in ("part", "s", "share", "calls"):
        table.add_column(column, justify="left" if column == "part" else "right", no_wrap=True)
    total = split["t_wall_total"] or float("nan")
    for name, seconds in split["parts"].items():
        table.add_row(f"evaluations: {name}", f"{seconds:.3f}", f"{seconds / total:.0%}", str(split["calls"].get(name, "")))
    table.add_row("solver + linear algebra (KKT factorisation)", f"{split['ipopt_s']:.3f}",
                  f"{split['ipopt_s'] / total:.0%}", "")
    tables = [table]
    if len(solves) > 1:
        each = Table(title="the solves that led to the plan (lazy clearance rounds, refined meshes)")
        for column in ("intervals", "round", "constraints", "iterations", "s", "ms/iteration"):
            each.add_column(column, justify="right", no_wrap=True)
        for s in solves:
            each.add_row(str(s["intervals"]), f"{s['round']}{' raced' if s.get('raced') else ''}",
                         str(s["constraints"]), str(s["iterations"]), f"{s['solve_s']:.3f}",
                         f"{1000 * s['solve_s'] / max(s['iterations'], 1):.1f}")
        tables.append(each)
    if timings.get("phases_s"):
        phases = Table(title=f"the run's phases (wall time {timings.get('wall_time_s', float('nan')):.1f} s "
                             "before the files)")
        for column in ("phase", "s"):
            phases.add_column(column, justify="left" if column == "phase" else "right", no_wrap=True)
        for name, seconds in timings["phases_s"].items():
            phases.add_row(name, f"{seconds:.2f}")
        tables.append(phases)
    return tables


def _solve_one(path: str, out_dir: Path, plots: bool, backend=None, compile=None,
               profile: bool = False, check: bool = False,
               budget: float = DEFAULT_BUDGET) -> tuple[int, dict | None]:
    """Solve one problem file with live progress; return (exit code, report)."""
    from hatopt.pipeline import solve_problem
    from hatopt.planners.backends import SolverOptionError

    problem = _load(path, backend, compile, budget)
    folder = out_dir / problem.name
    try:  # before any progress line: a refusal is one line
        publish.check_writable(folder)
        check_destination(folder, path)
    except publish.OutputError as exc:
        _error(f"{exc}; nothing written")
        return EXIT_BAD_INPUT, None
    except OutputCollision as exc:
        _refuse_collision(exc, path)
        return EXIT_BAD_INPUT, None
    publish.state = publish.PublishState()
    with _Progress(problem.name, BACKENDS[problem.solver.backend].label) as progress:
        try:
            outcome = solve_problem(problem, path, out_dir, on_iteration=progress.iteration, plots=plots,
                                    on_stage=progress.building, check=check,
                                    on_warning=lambda text: _warning(f"{path}: {text}"))
        except SolverOptionError as exc:
            progress.discard()
            err.print(f"[bold red]error:[/] {escape(f'{path}: {exc}')}", markup=True, soft_wrap=True)
            return EXIT_BAD_INPUT, None
        except OutputCollision as exc:
            _refuse_collision(exc, path)
            return EXIT_BAD_INPUT, None
        except OSError as exc:
            if publish.state.folder != folder:  # not while writing the results: not ours to word
                raise
            _error(f"cannot write {folder}/: {exc.strerror or exc}; {_which_set()}")
            return EXIT_BAD_INPUT, None
    if outcome.report.get("impossible"):
        for reason in outcome.report["reasons"]:
            err.print(f"[bold red]impossible:[/] {escape(f'{path}: {reason}')}", markup=True, soft_wrap=True)
        err.print(f"wrote the reasons to {outcome.folder}/report.json", soft_wrap=True)
        return EXIT_INFEASIBLE, outcome.report
    for planner, entry in outcome.report["planners"].items():
        violations = entry["violations"]
        for violation in violations[:MAX_VIOLATIONS_SHOWN]:
            err.print(f"  {planner}: {violation}", soft_wrap=True)
        if len(violations) > MAX_VIOLATIONS_SHOWN:
            err.print(f"  {planner}: … and {len(violations) - MAX_VIOLATIONS_SHOWN} more in report.md")
    refinement = outcome.report.get("refinement", {})
    if refinement and not refinement["converged"]:
        err.print(f"  mesh refinement stopped: {refinement['stopped']}", soft_wrap=True)
    compiled = outcome.report["planners"]["collocation"].get("compiled_code")
    if compiled and compiled.get("note"):
        err.print(f"note: {compiled['note']}", soft_wrap=True)
    out.print(_summary(outcome.report, outcome.timings))
    if profile:
        for table in _profile(outcome.timings):
            out.print(table)
    out.print(f"wrote {len(outcome.files)} files to {outcome.folder}/")
    return (EXIT_FEASIBLE if outcome.feasible else EXIT_INFEASIBLE), outcome.report


EXIT_INTERRUPTED = 130  # the shell's convention for Ctrl-C (SIGTERM: 143, see hatopt.signals)


def _which_set() -> str:
    """Which result set the folder being written holds now (see ``outputs.publish``)."""
    state = publish.state
    if state.phase == "published":
        return f"{state.folder}/ holds the new results, complete"
    if state.phase == "preparing":
        return f"{state.folder}/ holds its earlier results, unchanged (the unfinished new set was discarded)"
    return "the problem being solved wrote nothing; earlier results are intact"


@contextlib.contextmanager
def _interruptible():
    """Ctrl-C ends the run with one line and exit code 130, SIGTERM with 143. A problem's files
    replace the folder's as one set, only once all are written, so the folder holds either its
    earlier set or the new one; the line says which."""
    try:
        yield
    except KeyboardInterrupt as interruption:
        err.print(f"{signals.what(interruption)}: {_which_set()}", soft_wrap=True)
        sys.exit(signals.exit_code(interruption))


def run(args=None) -> None:
    """The console script: :func:`main` with click's own Ctrl-C handling ("Aborted!", exit 1)
    replaced by one line and exit code 130 (SIGTERM: 143), wherever the interruption arrives."""
    try:
        code = main.main(args=args, prog_name="hatopt", standalone_mode=False)
    except click.exceptions.Abort as exc:  # click wraps KeyboardInterrupt (and EOF) in Abort
        cause = exc.__cause__ or exc.__context__
        if isinstance(cause, KeyboardInterrupt):
            err.print(f"{signals.what(cause)}: stopped; files are only ever replaced complete", soft_wrap=True)
            sys.exit(signals.exit_code(cause))
        err.print("aborted")
        sys.exit(1)
    except click.exceptions.UsageError as exc:  # one line, not click's usage block
        command = exc.ctx.command_path if exc.ctx is not None else "hatopt"
        _error(f"{command}: {exc.format_message()} (see {command} --help)")
        sys.exit(exc.exit_code)
    except click.exceptions.ClickException as exc:
        exc.show()
        sys.exit(exc.exit_code)
    except KeyboardInterrupt as interruption:  # while click parsed the command line
        err.print(f"{signals.what(interruption)}: stopped before starting; nothing written", soft_wrap=True)
        sys.exit(signals.exit_code(interruption))
    sys.exit(code if isinstance(code, int) else 0)


@click.group(context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="hatopt")
def main():
    """Plan a robot arm's hat placement: IK + quintic baseline vs direct-collocation optimum."""


def _duration_words(problem) -> str:
    duration = problem.duration
    return f"{duration.seconds:g} s" if isinstance(duration, FixedDuration) else "free"


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", default=str(DEFAULT_OUT), show_default=True, type=click.Path(file_okay=False),
              help="Write results into OUT/NAME/.")
@click.option("--plots/--no-plots", default=True, show_default=True, help="Write the PNG plots and GIF.")
@click.option("--backend", type=click.Choice(list(BACKENDS)), default=None,
              help="NLP solver, over the file's solver.backend (default: the file's, else ipopt).")
@click.option("--compile/--no-compile", "compile_", default=None,
              help="Compile the NLP's functions to C (cached on disk), over the file's solver.compile.")
@click.option("--profile", is_flag=True, help="Print where the optimiser's solve time went (function by function, "
              "over every solve that led to the plan), each of those solves, and the run's phases.")
@click.option("--check", is_flag=True,
              help="Re-solve the optimum on twice its mesh with Radau 3; report.json's optimality_check.")
@_budget_option
def solve(files, out_dir, plots, backend, compile_, profile, check, budget):
    """Solve problem FILES with both planners, verify, and write reports and plots."""
    with _interruptible():
        codes = [_solve_one(f, _out_dir(out_dir), plots, backend, compile_, profile, check, budget)[0] for f in files]
    sys.exit(max(codes))


def _duration_words(problem) -> str:
    duration = problem.duration
    return f"{duration.seconds:g} s" if isinstance(duration, FixedDuration) else "free"


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", default=str(DEFAULT_OUT), show_default=True, type=click.Path(file_okay=False))
@click.option("--plots/--no-plots", default=False, show_default=True)
@click.option("--backend", type=click.Choice(list(BACKENDS)), default=None,
              help="NLP solver, over the file's solver.backend (default: the file's, else ipopt).")
@click.option("--compile/--no-compile", "compile_", default=None,
              help="Compile the NLP's functions to C (cached on disk), over the file's solver.compile.")
@_budget_option
def compare(files, out_dir, plots, backend, compile_, budget):
    """Solve every problem in FILES and write OUT/comparison.md across problems and planners."""
    from hatopt.outputs.files import write_text
    from hatopt.outputs.report import comparison_markdown

    out_dir = _out_dir(out_dir)
    table = out_dir / "comparison.md"
    try:  # before solving anything: a table that cannot be written is one line
        publish.check_writable(table, file=True)
    except publish.OutputError as exc:
        _error(f"{exc}; nothing written")
        sys.exit(EXIT_BAD_INPUT)
    reports, codes = [], []
    with _interruptible():
        for f in files:
            code, report = _solve_one(f, out_dir, plots, backend, compile_, budget=budget)
            codes.append(code)
            if report is not None:
                reports.append(report)
    try:
        target = write_text(table, comparison_markdown(reports))
    except OSError as exc:
        _error(f"cannot write {table}: {exc.strerror or exc}")
        sys.exit(EXIT_BAD_INPUT)
    out.print(f"wrote {target}")
    sys.exit(max(codes))


@main.command("export")
@click.argument("result_dir")
@click.option("--planner", type=click.Choice(["collocation", "baseline"]), default="collocation", show_default=True,
              help="Which plan: the optimiser's or the IK + quintic baseline.")
@click.option("--rate", "rate", required=True, metavar="HZ", help="Samples a second; the last sample is at the end.")
@click.option("--format", "fmt", type=click.Choice(["csv", "json"]), default="csv", show_default=True,
              help="csv: a column per joint and quantity, units in the header; json: a ROS JointTrajectory.")
@click.option("--out", "out_file", default=None, metavar="FILE",
              help="Where to write ('-': standard output). Default: RESULT_DIR/export_PLANNER_RATEHz.FORMAT.")
def export_command(result_dir, planner, rate, fmt, out_file):
    """Sample a solved plan on a uniform time grid for a controller: q, v, a and torque per joint."""
    from hatopt.outputs.export import ResultsError, export

    try:
        target, text, samples = export(result_dir, planner, rate, fmt, out_file)
    except (ResultsError, ValueError) as exc:
        _error(str(exc))
        sys.exit(EXIT_BAD_INPUT)
    if target is None:
        sys.stdout.write(text)
        return
    out.print(f"wrote {target}: {samples} samples of the {planner} plan at {float(rate):g} Hz", soft_wrap=True)


@main.command()
@click.argument("result_dir")
@click.option("--port", default=8000, show_default=True, type=click.IntRange(0, 65535),
              help="Port on 127.0.0.1 (0: any free one).")
def view(result_dir, port):
    """Serve RESULT_DIR on 127.0.0.1 and print the address of its animation.html (Ctrl-C stops)."""
    import functools
    import http.server

    folder = Path(result_dir)
    if not folder.is_dir():
        _error(f"{folder}: no such result folder")
        sys.exit(EXIT_BAD_INPUT)
    if not (folder / "animation.html").is_file():
        _error(f"{folder}: has no animation.html (solve the problem with plots: hatopt solve FILE)")
        sys.exit(EXIT_BAD_INPUT)

    class QuietHandler(http.server.SimpleHTTPRequestHandler):
        def log_message(self, format, *args):  # noqa: A002 - the base class's name
            pass

    try:
        server = http.server.ThreadingHTTPServer(("127.0.0.1", port),
                                                 functools.partial(QuietHandler, directory=str(folder)))
    except OSError as exc:
        _error(f"cannot serve on 127.0.0.1:{port}: {exc.strerror or exc}; choose another --port")
        sys.exit(EXIT_BAD_INPUT)
    with server:
        print(f"http://127.0.0.1:{server.server_address[1]}/animation.html", flush=True)
        err.print(f"serving {folder}/ (Ctrl-C stops)", soft_wrap=True)
        try:
            server.serve_forever()
        except KeyboardInterrupt as interruption:
            sys.exit(signals.exit_code(interruption))


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", default=str(DEFAULT_OUT), show_default=True, type=click.Path(file_okay=False))
@click.option("--points", default=DEFAULT_POINTS, show_default=True, type=click.IntRange(2, 100),
              help="Durations in the sweep.")
@click.option("--factor", default=DEFAULT_FACTOR, show_default=True, type=click.FloatRange(1.05, 20.0),
              help="The sweep goes from T* to FACTOR x T*.")
@click.option("--workers", default=0, show_default=True, type=click.IntRange(0, 512),
              help="Solve the durations on N local Dask workers (0: in this process).")
@click.option("--scheduler", default=None, metavar="ADDRESS", help="... or on a running Dask scheduler.")
@_budget_option
def pareto(file, out_dir, points, factor, workers, scheduler, budget):
    """Minimum time T*, then minimum effort at durations from T* to FACTOR x T*: OUT/NAME/pareto.*"""
    from rich.progress import Progress

    from hatopt.checks.diagnose import ImpossibleProblem
    from hatopt.pareto import sweep, write_sweep
    from hatopt.studies import sweep as engine

    out_dir = _out_dir(out_dir)
    problem = _load(file, budget=budget)
    try:
        publish.check_writable(out_dir / problem.name)
    except publish.OutputError as exc:
        _error(f"{exc}; nothing written")
        sys.exit(EXIT_BAD_INPUT)
    cluster = engine.connect(workers, scheduler) if workers or scheduler else contextlib.nullcontext()
    try:
        with _interruptible(), cluster as client, Progress(console=err, transient=True) as progress:
            task = progress.add_task(f"{problem.name}: minimum time, then {points} durations", total=points)
            try:
                def on_point(i: int, n: int) -> None:
                    progress.update(task, completed=i)
                    _progress_line(f"{problem.name}: {i} of {n} durations solved")

                data = sweep(problem, points, factor, on_point=on_point, client=client)
            except (ImpossibleProblem, RuntimeError) as exc:
                err.print(f"impossible: {file}: {exc}", soft_wrap=True)
                sys.exit(EXIT_INFEASIBLE)
    except engine.ClusterError as exc:
        err.print(f"error: {exc}", soft_wrap=True)
        sys.exit(EXIT_BAD_INPUT)
    folder = out_dir / problem.name
    try:
        files = write_sweep(folder, data)
    except OSError as exc:
        _error(f"cannot write {folder}/: {exc.strerror or exc}; its earlier pareto.* files are unchanged")
        sys.exit(EXIT_BAD_INPUT)
    table = Table(title=f"{problem.name}: T* = {data['minimum_time_s']:.3f} s")
    for column in ("duration s", "optimum N²m²s", "feasible", "iter", "baseline N²m²s", "feasible"):
        table.add_column(column, justify="right")
    for row in data["points"]:
        table.add_row(f"{row['duration_s']:.3f}", f"{row['effort']:.4g}", "yes" if row["feasible"] else "no",
                      str(row["iterations"]), f"{row['baseline_effort']:.4g}",
                      "yes" if row["baseline_feasible"] else "no")
    out.print(table)
    for row in data["points"]:  # why a point is not feasible, in words
        for planner, key in (("optimum", "reason"), ("baseline", "baseline_reason")):
            if row[key]:
                err.print(f"  {row['duration_s']:.3f} s, {planner}: {row[key]}", soft_wrap=True)
    out.print(f"wrote {len(files)} files to {folder}/")


@main.command(name="sweep")
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--workers", default=2, show_default=True, type=click.IntRange(1, 512),
              help="Worker processes of the embedded Dask LocalCluster (one thread each).")
@click.option("--scheduler", default=None, metavar="ADDRESS",
              help="Send the work to a running Dask scheduler (tcp://HOST:8786) instead.")
@click.option("--out", "out_dir", default=None, type=click.Path(file_okay=False),
              help="Output folder [default: the file's out:, else results/sweeps/NAME].")
@click.option("--chunk", default=None, type=click.IntRange(1, 1000),
              help="Variants per task [default: a group's share per worker, at most 8].")
@click.option("--group/--no-group", default=True, show_default=True,
              help="Group variants by NLP structure; --no-group: one variant per task, shuffled (to measure).")
@click.option("--plots/--no-plots", default=True, show_default=True)
@click.option("--dry-run", is_flag=True, help="Check the file, count variants and tasks, solve nothing.")
def sweep_command(file, workers, scheduler, out_dir, chunk, group, plots, dry_run):
    """Solve every variant of sweep FILE on Dask: OUT/variants/*.json, OUT/sweep.csv, plots.

    Exit codes: 0 every variant has its answer (feasible or not, impossible, invalid);
    1 some variants failed (solver error, workers lost); 2 bad input; 130 interrupted
    (rerun the same command to resume)."""
    from hatopt.studies import sweep as engine
    from hatopt.studies.axes import SweepError, load_sweep

    try:
        spec = load_sweep(file)
    except SweepError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", markup=True, soft_wrap=True)
        sys.exit(EXIT_BAD_INPUT)
    out_dir = Path(out_dir) if out_dir else (spec.out or DEFAULT_OUT / "sweeps" / spec.name)
    if dry_run:
        variants, todo, skipped = engine.plan_work(spec, engine.ResultStore(out_dir))
        chunks = engine.make_chunks(todo, workers, group, chunk)
        out.print(f"{file}: {len(variants)} variants ({sum(v.problem is None for v in variants)} invalid), "
                  f"{len(todo)} to solve, {skipped} done before, "
                  f"{len({engine.structure_key(v.problem) for v in todo})} NLP structures, {len(chunks)} tasks")
        return
    progress = engine.RichProgress(spec.name, err) if err.is_terminal else engine.LineProgress(spec.name)
    try:
        with engine.connect(workers, scheduler) as client:
            err.print(f"Dask dashboard: {client.dashboard_link}", soft_wrap=True)
            if engine.threads_note(client):
                err.print(engine.threads_note(client), soft_wrap=True)
            client.run(engine.warm_up)
            result = engine.run_sweep(spec, out_dir, client, group=group, chunk=chunk, progress=progress,
                                      plots=plots)
    except engine.ClusterError as exc:
        err.print(f"[bold red]error:[/] {escape(str(exc))}", markup=True, soft_wrap=True)
        sys.exit(EXIT_BAD_INPUT)
    except KeyboardInterrupt as interruption:
        err.print(f"{signals.what(interruption)}: every result received is in {out_dir}/variants/; run the same command to resume",
                  soft_wrap=True)
        sys.exit(signals.exit_code(interruption))
    out.print(engine.summary_table(spec, result))
    out.print(f"wrote {out_dir}/sweep.csv, {len(result.files) - 1} more files and "
              f"{len(result.solved)} results in {out_dir}/variants/")
    sys.exit(EXIT_INFEASIBLE if result.statuses.get("error") else EXIT_FEASIBLE)


@main.command()
@click.argument("file", type=click.Path(dir_okay=False))
@click.option("--out", "out_dir", default=str(DEFAULT_OUT), show_default=True, type=click.Path(file_okay=False))
def workspace(file, out_dir):
    """Plot the valid workspace of FILE's arm: reachable set, brim-horizontal region, goal."""
    from hatopt.outputs.plots import plot_workspace
    from hatopt.planners.goal_ik import goal_configurations
    from hatopt.task import resolve

    out_dir = _out_dir(out_dir)
    problem = _load(file)
    try:
        publish.check_writable(out_dir / problem.name)
    except publish.OutputError as exc:
        _error(f"{exc}; nothing written")
        sys.exit(EXIT_BAD_INPUT)
    if not problem.robot.planar:
        err.print(f"error: {file}: the workspace plot is drawn for planar arms; for an arm in 3-D, "
                  "`hatopt solve` draws the gripper's path (path3d.png)", soft_wrap=True)
        sys.exit(EXIT_BAD_INPUT)
    task = resolve(problem)
    try:
        _, solutions = goal_configurations(task)
    except (UnreachableGoalError, JointLimitError) as exc:
        err.print(f"note: {exc}", soft_wrap=True)
        solutions = []
    path = plot_workspace(task, Path(out_dir) / problem.name / "workspace.png", solutions)
    out.print(f"wrote {path}")


def _duration_words(problem) -> str:
    duration = problem.duration
    return f"{duration.seconds:g} s" if isinstance(duration, FixedDuration) else "free"


@main.command()
@click.argument("files", nargs=-1, required=True, type=click.Path(dir_okay=False))
@click.option("--json", "as_json", is_flag=True, help="Print the validated problem with defaults filled in.")
@_budget_option
def validate(files, as_json, budget):
    """Check problem FILES against the schema and the budget (problem.budget) without solving."""
    for f in files:
        problem = _load(f, budget=budget)
        if as_json:
            out.print_json(json.dumps(problem.model_dump(mode="json")))
        else:
            out.print(f"{f}: ok ({problem.robot.n_joints} joints, {problem.transcription.intervals} intervals, "
                      f"duration {_duration_words(problem)})")


@main.command()
@click.option("--seed", default=0, show_default=True, type=click.IntRange(0, 2**32 - 1),
              help="Seed of the random states compared (0 to 2^32 - 1).")
@click.option("--states", default=5, show_default=True, type=click.IntRange(1, 10_000))
def eom(seed, states):
    """The tutorial's 2R equations of motion vs a consistent closed form vs Pinocchio."""
    from hatopt.tutorial.eom import report

    click.echo(report(seed=seed, n_states=states))


def _bench_module():
    """benchmarks/bench.py: beside the library in the project's checkout, not in the package."""
    try:
        from benchmarks import bench as module
    except ImportError:
        if not (Path.cwd() / "benchmarks" / "bench.py").is_file():
            _error("hatopt bench runs from the project's checkout (its benchmarks/ folder); cd there first")
            sys.exit(EXIT_BAD_INPUT)
        sys.path.insert(0, str(Path.cwd()))
        from benchmarks import bench as module
    return module


@main.command()
@click.option("--short", is_flag=True, help="Quick run (< 60 s): the small meshes, fewer solves per case, 1 CLI run.")
@click.option("--repeats", default=None, type=click.IntRange(min=1), metavar="K",
              help="Solves per case (default 5, 2 with --short); medians are reported.")
@click.option("--out", "out_path", default="results/bench.json", show_default=True, type=click.Path(dir_okay=False),
              help="Where to write the JSON.")
def bench(short, repeats, out_path):
    """Benchmark build and solve times of every path against the reference transcription
    (ratios measured in one run); writes OUT and prints the tables (see benchmarks/bench.py)."""
    module = _bench_module()
    repeats = repeats if repeats is not None else module.DEFAULT_REPEATS["short" if short else "full"]
    try:
        results = module.run(short, repeats, Path(out_path))
    except FileNotFoundError as exc:
        _error(str(exc))
        sys.exit(EXIT_BAD_INPUT)
    module.render(results)
    sys.exit(1 if module.failures(results) else 0)


if __name__ == "__main__":
    main()
