"""NLP solver backends behind one call: Ipopt (the reference, the default) and Fatrop.

Both solve the same NLP of :class:`hatopt.planners.collocation.Transcription`; what differs is its
layout. Ipopt takes the plain layout (knots shared between intervals) and a general sparse
linear solver (MUMPS). Fatrop takes the stagewise layout, told its stage sizes N, nx, nu, ng
("manual" structure, so nothing is left to detection), and factorises each Newton system by
a Riccati recursion over the stages, linear in N. Its gap-closing constraints must read
x_k+1 - F(x_k, u_k) = 0 (coefficient +1 on x_k+1; Fatrop refuses -1: docs/measurements.md).

:func:`solve_nlp` returns what both have in common: the point, the constraint values in the
transcription's own block order, success, a status code and its meaning, iterations and
CasADi's timing statistics. Solvers are kept per process by the hash of their NLP: the
problem's data (goal, duration, weights) are NLP parameters, so a sweep over variants of a
problem builds the derivatives, or loads compiled code, once.
"""

from __future__ import annotations

import contextlib
import hashlib
import inspect
import itertools
import json
import re
import signal
import threading
import time
from collections import OrderedDict
from dataclasses import dataclass

import casadi as ca
import numpy as np

from hatopt.planners.allocator import keep_freed_memory, release_freed_memory
from hatopt.planners.compiled import compiled_nlpsol, library_key, nlp_function
from hatopt.planners.layouts import LAYOUTS

# Tolerances tight enough for the verifier's 1e-6 pose check; the adaptive barrier update
# (its quality-function oracle): with the monotone one from mu_init 0.1 the barrier
# fell to 1e-5.7 within six iterations on the harder 3R variant, and the iterates then crept along
# the bounds with steps of 1-10 % (158 iterations at 200 intervals, 47 adaptive); it also starts a
# warm start (a refined mesh, a re-solve) where it is instead of walking away from it (mu_init,
# which only the monotone update reads, is then unused). MUMPS, several times faster than SPRAL
# here. Measured over the bench's problems: docs/measurements.md ("Ipopt options").
DEFAULT_IPOPT_OPTIONS = {
    "tol": 1e-8,
    "constr_viol_tol": 1e-9,
    "mu_strategy": "adaptive",
    "print_level": 0,
    "sb": "yes",
}

# Fatrop's options have Ipopt's names (tol, constr_viol_tol, mu_init, bound_push, ...). Its
# tolerance is unscaled, so tol 1e-8 can stall (minimum time); tol 1e-7 with mu_init 1e-2 took
# the fewest iterations over the shipped problems, to Ipopt's optimum. Measured:
# docs/measurements.md.
DEFAULT_FATROP_OPTIONS = {
    "tol": 1e-7,
    "constr_viol_tol": 1e-9,
    "mu_init": 1e-2,
    "print_level": 0,
}

IPOPT_STATUS_WORDS = {  # Ipopt's return status, said in words for reports
    "Solve_Succeeded": "converged to an optimum",
    "Solved_To_Acceptable_Level": "converged to the acceptable (looser) tolerance only",
    "Infeasible_Problem_Detected": "locally infeasible: Ipopt found no motion that meets every constraint",
    "Maximum_Iterations_Exceeded": "stopped at the iteration cap (solver.max_iter)",
    "Maximum_CpuTime_Exceeded": "stopped at the time cap",
    "Restoration_Failed": "the restoration phase failed to find a feasible point",
    "Search_Direction_Becomes_Too_Small": "stalled: the search direction became too small",
    "Error_In_Step_Computation": "failed: error in the step computation",
    "User_Requested_Stop": "interrupted by the user",
    "Invalid_Number_Detected": "failed: NaN or infinity in a function evaluation",
}
FATROP_STATUS_WORDS = {
    "SOLVER_RET_SUCCESS": "converged to an optimum",
    "SOLVER_RET_LIMITED": "stopped at the iteration cap (solver.max_iter)",
    "SOLVER_RET_INFEASIBLE": "locally infeasible: Fatrop found no motion that meets every constraint",
    "SOLVER_RET_NAN": "failed: NaN or infinity in a function evaluation",
    "SOLVER_RET_UNKNOWN": "failed: Fatrop stopped without converging",
}


_OPTION_NAME = re.compile(r"^[a-z][a-z0-9_]*$")
_POSITIVE = ("tol", "constr_viol_tol", "dual_inf_tol", "compl_inf_tol", "acceptable_tol", "acceptable_constr_viol_tol",
             "mu_init", "bound_push", "bound_frac", "max_cpu_time", "max_wall_time")
_COUNTS = ("max_iter", "acceptable_iter", "max_soc")
# options that make the solver read or write a file: a problem file must not make hatopt do either
_FILE_OPTIONS = ("option_file_name", "output_file", "file_print_level", "file_append", "print_options_documentation")


def _common_option_issues(options: dict) -> list[tuple[str, str]]:
    """(option, reason) for options no backend takes as given: bad names, file access, values out of range."""
    issues = []
    for key, value in options.items():
        number = isinstance(value, (int, float)) and not isinstance(value, bool)
        if not _OPTION_NAME.match(key):
            issues.append((key, "is not an option name (lower-case letters, digits and '_')"))
        elif key in _FILE_OPTIONS:
            issues.append((key, "reads or writes a file; hatopt refuses solver options that touch files"))
        elif key in _POSITIVE and not (number and value > 0):
            issues.append((key, f"must be a positive number, got {value!r}"))
        elif key in _COUNTS and not (isinstance(value, int) and not isinstance(value, bool) and value >= 0):
            issues.append((key, f"must be a whole number >= 0, got {value!r}"))
        elif key == "print_level" and not (isinstance(value, int) and 0 <= value <= 5):
            issues.append((key, f"must be a whole number from 0 to 5 (higher levels flood the terminal with "
                                f"megabytes of iterates), got {value!r}"))
    return issues


class Backend:
    """One NLP solver: its name, the layout of the NLP it takes, its default options, how its
    options and status are read. A new backend is one subclass registered in :data:`BACKENDS`."""

    name: str
    layout = LAYOUTS["plain"]
    defaults: dict = {}
    status_key = "return_status"
    status_words: dict = {}
    choices: dict = {}  # text options and the values this build of the solver accepts

    def option_issues(self, options: dict) -> list[tuple[str, str]]:
        """(option, reason) for each option of the problem file's section this backend refuses,
        found before any solver is built (the solver itself would fail later, less clearly)."""
        issues = _common_option_issues(options)
        for key, allowed in self.choices.items():
            if key in options and options[key] not in allowed:
                issues.append((key, f"must be one of {', '.join(map(repr, allowed))} (what this installation "
                                    f"provides), got {options[key]!r}"))
        return issues

    @property
    def label(self) -> str:
        return self.name.capitalize()

    def nlp_options(self, max_iter: int, options: dict) -> dict:
        """CasADi's nlpsol options for this backend: its defaults, the iteration cap, the file's options."""
        return {self.name: {**self.defaults, "max_iter": max_iter, **options}}

    def describe(self, status: str) -> str:
        """A status code followed by what it means."""
        return f"{status} ({self.status_words[status]})" if status in self.status_words else status


class Ipopt(Backend):
    """Ipopt with MUMPS on the plain layout: the reference."""

    name = "ipopt"
    layout = LAYOUTS["plain"]
    defaults = DEFAULT_IPOPT_OPTIONS
    status_words = IPOPT_STATUS_WORDS
    # the linear solvers the casadi wheel's Ipopt is built with (HSL's ma27/ma57/... are not)
    choices = {"linear_solver": ("mumps", "spral"), "mu_strategy": ("monotone", "adaptive"),
               "hessian_approximation": ("exact", "limited-memory"), "sb": ("yes", "no")}


class Fatrop(Backend):
    """Fatrop on the stagewise layout, told its stage sizes ("manual" structure); it factorises
    each Newton system by a Riccati recursion over the stages, linear in N."""

    name = "fatrop"
    layout = LAYOUTS["stagewise"]
    defaults = DEFAULT_FATROP_OPTIONS
    status_key = "unified_return_status"
    status_words = FATROP_STATUS_WORDS


BACKENDS: dict[str, Backend] = {backend.name: backend for backend in (Ipopt(), Fatrop())}
STATUS_WORDS = {word: text for backend in BACKENDS.values() for word, text in backend.status_words.items()}


# solver.stats() entries (casadi 3.8) that time CasADi's own function evaluations; whatever of
# t_wall_total they do not account for is the solver's iteration with its linear algebra (the KKT
# factorisation: MUMPS for Ipopt, the Riccati recursion for Fatrop)
FUNCTION_EVAL_KEYS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l", "nlp_grad")


def function_eval_keys(backend: str) -> tuple[str, ...]:
    """The :data:`FUNCTION_EVAL_KEYS` a ``backend``'s solver has (Ipopt's has no nlp_grad: see
    :data:`NLPSOL_OPTIONS`)."""
    skip = {"nlp_grad"} if nlpsol_options(backend).get("no_nlp_grad") else set()
    return tuple(k for k in FUNCTION_EVAL_KEYS if k not in skip)


def time_split(stats: dict) -> dict:
    """Where a solve's wall time went: each NLP function's evaluations, and the rest (the solver
    with its linear algebra), from the solver's own ``stats()`` (``record_time`` is on)."""
    parts = {k: float(stats[f"t_wall_{k}"]) for k in FUNCTION_EVAL_KEYS if f"t_wall_{k}" in stats}
    total = float(stats.get("t_wall_total", float("nan")))
    evals = sum(parts.values())
    return {"t_wall_total": total, "function_eval_s": evals, "ipopt_s": total - evals, "parts": parts,
            "calls": {k: int(stats[f"n_call_{k}"]) for k in FUNCTION_EVAL_KEYS if f"n_call_{k}" in stats}}


def summed_splits(splits: list[dict]) -> dict:
    """:func:`time_split`'s record over several solves (a plan's lazy rounds and refined meshes)."""
    total = {"t_wall_total": 0.0, "function_eval_s": 0.0, "ipopt_s": 0.0, "parts": {}, "calls": {}}
    for split in splits:
        for key in ("t_wall_total", "function_eval_s", "ipopt_s"):
            total[key] += split.get(key, 0.0)
        for group in ("parts", "calls"):
            for name, value in split.get(group, {}).items():
                total[group][name] = total[group].get(name, 0) + value
    return total


def describe_status(status: str) -> str:
    """A solver's status code followed by what it means."""
    return f"{status} ({STATUS_WORDS[status]})" if status in STATUS_WORDS else status


class SolverOptionError(ValueError):
    """An option in solver.ipopt / solver.fatrop that the solver does not know."""


@dataclass
class NlpSolution:
    """What a backend returns, the same for every backend."""

    x: np.ndarray
    g: np.ndarray  # in the transcription's block order, whatever order the backend used
    objective: float
    success: bool
    status: str
    iterations: int
    solve_time_s: float
    build_time_s: float
    stats: dict
    compiled: dict | None = None  # see hatopt.compiled.compiled_nlpsol: library, compiled_now, note
    lam_x: np.ndarray | None = None  # the bounds' multipliers (the solver's variable order)
    lam_g: np.ndarray | None = None  # the constraints' multipliers, in the solver's constraint order


class _IterationCounter(ca.Callback):
    """Iteration callback that forwards the iteration number to ``target`` (set per solve:
    a solver, and its callback, outlive the solve that created them).

    CasADi swallows an exception raised in the callback (Ipopt then just stops with
    User_Requested_Stop), so a Ctrl-C during the iterations would become a failed solve whose
    results get written; the callback keeps the exception for ``solve_nlp`` to raise instead."""

    def __init__(self, nx: int, ng: int, np_: int):
        ca.Callback.__init__(self)
        self._nx, self._ng, self._np, self.target, self._count, self.error = nx, ng, np_, None, 0, None
        self.construct("iteration_counter", {})

    def start(self, target, bounds=None) -> None:
        """Forward this solve's iterations to ``target``: ``target(k)``, or, when it takes three
        arguments, ``target(k, objective, violation)`` with the iterate's objective and largest
        constraint violation (from ``bounds`` = (lbx, ubx, lbg, ubg); NaN without them)."""
        self.target, self._count, self.error = target, 0, None
        self._bounds = None if bounds is None else [np.asarray(b, float).ravel() for b in bounds]
        self._detailed = target is not None and _takes_three(target)

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        name = ca.nlpsol_out(i)
        sizes = {"f": 1, "x": self._nx, "lam_x": self._nx, "g": self._ng, "lam_g": self._ng, "p": self._np,
                 "lam_p": self._np}
        return ca.Sparsity.dense(sizes[name], 1)

    def eval(self, arg):
        if self.error is not None:  # a Ctrl-C arrived since the last iteration (see _ctrl_c_stops_the_solver)
            return [1]
        try:
            self._count += 1
            if self.target is not None and self._detailed:
                self.target(self._count, float(arg[ca.nlpsol_out().index("f")]), self._violation(arg))
            elif self.target is not None:
                self.target(self._count)
        except BaseException as error:  # noqa: BLE001 - Ctrl-C above all: stop now, raise after the solve
            self.error = error
            return [1]
        return [0]

    def _violation(self, arg) -> float:
        """The iterate's largest bound or constraint violation (the primal infeasibility)."""
        if self._bounds is None:
            return float("nan")
        names = ca.nlpsol_out()
        lbx, ubx, lbg, ubg = self._bounds
        x = np.asarray(arg[names.index("x")], float).ravel()
        g = np.asarray(arg[names.index("g")], float).ravel()
        worst = 0.0
        for value, lower, upper in ((x, lbx, ubx), (g, lbg, ubg)):
            if value.size:
                worst = max(worst, float(np.max(np.maximum(lower - value, value - upper), initial=0.0)))
        return worst


def _takes_three(target) -> bool:
    """Whether ``target`` accepts (k, objective, violation), not only k."""
    try:
        inspect.signature(target).bind(1, 0.0, 0.0)
    except (TypeError, ValueError):
        return False
    return True


@contextlib.contextmanager
def _ctrl_c_stops_the_solver(counter: _IterationCounter):
    """During a solve, Ctrl-C asks the solver to stop at its next iteration instead of raising
    inside CasADi (which turns it into a failed solve, "NonIpopt_Exception_Thrown", whose results
    would be written); ``solve_nlp`` raises KeyboardInterrupt (SIGTERM: ``signals.Terminated``)
    once the solver has returned.
    Only in the main thread, where Python delivers signals, and not where Ctrl-C is ignored (a
    forked worker of ``hatopt.forked``: its parent handles Ctrl-C and stops it)."""
    if threading.current_thread() is not threading.main_thread() or signal.getsignal(signal.SIGINT) is signal.SIG_IGN:
        yield
        return

    from hatopt.signals import interruption_for

    def request_stop(signum, frame):
        counter.error = interruption_for(signum)

    # SIGTERM too, when the program handles it (the command line: exit 143); a program that
    # leaves it at its default still dies by it
    handled = [signal.SIGINT] + ([signal.SIGTERM] if callable(signal.getsignal(signal.SIGTERM)) else [])
    previous = {signum: signal.signal(signum, request_stop) for signum in handled}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, handler)


# path rows (clearance) differentiated apart from the rest of the NLP (see _derivatives)
STRUCTURED = True
# the inverse-dynamics rows differentiated node by node, compiled once per model (see node_derivatives)
NODE_DERIVATIVES = True
# clearance rows that are kernels (the body's capsule pairs, a planar scene's rows) differentiated by them
# (see row_kernels)
ROW_KERNELS = True

# nlpsol builds "nlp_grad" (the Lagrangian's gradient in x and p, for the parameters'
# multipliers lam_p, which hatopt never reads) by reverse-mode AD of the whole NLP at set-up:
# 0.3-0.5 s of every hat_3r solver's 0.35-0.5 s set-up, eight solvers a run (measured 2026-12-22,
# docs/measurements.md, "The planar head problems end to end"). Ipopt's own multipliers (lam_x,
# lam_g) are unaffected. Ipopt only: Fatrop's interface calls nlp_grad after its solve.
NLPSOL_OPTIONS = {"calc_lam_p": False, "no_nlp_grad": True}


def nlpsol_options(backend: str) -> dict:
    """The :data:`NLPSOL_OPTIONS` a ``backend``'s solver is built with (Ipopt's only)."""
    return NLPSOL_OPTIONS if backend == "ipopt" else {}

# solvers built in this process (see _cached_solver): entry number -> _Kept
_SOLVERS: OrderedDict = OrderedDict()
MAX_CACHED_SOLVERS = 8
_PATH_ROW_SOLVERS: set = set()  # the entries of those with path rows (at most one kept)
_ENTRIES = itertools.count()


@dataclass
class _Kept:
    """A solver kept for reuse: its cheap key (sizes, options; equal for every NLP that might be
    the same), its oracle, and its exact key (a hash of the serialised oracle), computed only when
    another NLP with the same cheap key asks: serialising Talos's NLP with its body rows takes
    2 s, and a lazy round's NLP is rarely asked for again."""

    cheap: str
    oracle: object
    solver: object
    counter: object
    compiled: dict | None
    exact: str | None = None

    def exact_key(self, backend: str, nlp_options: dict) -> str:
        if self.exact is None:
            self.exact = library_key(backend, {}, nlp_options, self.oracle)  # the oracle is the NLP
        return self.exact


def forget_solvers() -> None:
    """Drop the solvers kept by this process (the next solve builds, or loads, its own), and the
    path constraints' row subsets (``collocation.RowSubsets.of``)."""
    from hatopt.planners.collocation import forget_row_subsets

    _SOLVERS.clear()
    _PATH_ROW_SOLVERS.clear()
    _BASE_DERIVATIVES.clear()
    forget_row_subsets()


# derivatives of the part of an NLP without path rows, by a hash of that part (see _derivatives)
_BASE_DERIVATIVES: OrderedDict = OrderedDict()
MAX_CACHED_BASES = 2


def _derivatives(x, p, f, g, first_path_row: int | None, node_rows=None, kernel_rows=None, oracle=None,
                 kernel_values: bool = False) -> dict:
    """Ipopt's ``jac_g`` and ``hess_lag`` for an NLP whose constraints from ``first_path_row`` on
    are path rows, each a function of one node's q only (clearance; ``Transcription``), and whose
    ``node_rows`` (``node_derivatives.NodeRows``, or None) are the same function of each node; the
    first path rows may be ``kernel_rows`` (``row_kernels.KernelRows``), differentiated by their
    kernels (compiled for the body's capsule kinds and a planar scene's kinds) rather than symbolically.

    CasADi would differentiate the whole NLP at once: the Hessian of the Lagrangian by colouring
    its ~60-wide bands, which the path rows then widen too (on talos_hat, 13 ms of build per
    clearance row, 22 s for 1174 rows, on top of 8 s for the rest). Here the node rows come from
    one compiled function of one node, mapped; the rest of the NLP (the limits, pose, objective:
    the same in every lazy round on one mesh) is differentiated once and kept, and the path rows
    apart, where each row's derivatives involve only its node's q. The sum is the same exact
    Hessian; only the build and the evaluations are cheaper. With ``kernel_values`` the kernel
    rows of ``g`` are placeholders (``Transcription(kernel_values=True)``) and their values come
    from the kernels too (Talos: 1.1 s a run of inlining their expressions saved).

    Returns nlpsol's options ``jac_g``, ``hess_lag`` and ``grad_f``, and ``problem``: the NLP
    over MX symbols calling an SX function of f and ``oracle`` (``compiled.nlp_function`` of the
    NLP, built here if not given) for g, so that nlpsol does not analyse the SX graph again and
    evaluating f does not evaluate g."""
    end = g.shape[0] if first_path_row is None else first_path_row
    node_span = (0, 0) if node_rows is None else (node_rows.first_row, node_rows.first_row + node_rows.rows)
    g_base = ca.vertcat(g[: node_span[0]], g[node_span[1] : end])
    g_path = g[end:]
    base = ca.Function("base", [x, p], [f, g_base])
    key = hashlib.sha256(base.serialize().encode()).hexdigest()
    if key in _BASE_DERIVATIVES:
        _BASE_DERIVATIVES.move_to_end(key)
        jac_base, hess_base = _BASE_DERIVATIVES[key]
    else:
        lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", g_base.shape[0])
        jac_base = ca.Function("jac_base", [x, p], [ca.jacobian(g_base, x)])
        hessian = ca.triu(ca.hessian(lam_f * f + ca.dot(lam_g, g_base), x)[0])
        hess_base = ca.Function("hess_base", [x, p, lam_f, lam_g], [hessian])
        _BASE_DERIVATIVES[key] = (jac_base, hess_base)
        if len(_BASE_DERIVATIVES) > MAX_CACHED_BASES:
            _BASE_DERIVATIVES.popitem(last=False)
    X, P = ca.MX.sym("x", x.shape[0]), ca.MX.sym("p", p.shape[0])
    oracle = oracle or nlp_function({"x": x, "p": p, "f": f, "g": g})
    f_value, g_value = ca.Function("f", [x, p], [f])(X, P), oracle(X, P)[1]
    LF, LG = ca.MX.sym("lam_f"), ca.MX.sym("lam_g", g.shape[0])
    jac_rows = jac_base(X, P)
    hessian = hess_base(X, P, LF, ca.vertcat(LG[: node_span[0]], LG[node_span[1] : end]))
    if node_rows is not None:
        _, jac_nodes = node_rows.values_and_jacobian(X)
        jac_rows = ca.vertcat(jac_rows[: node_span[0], :], jac_nodes, jac_rows[node_span[0] :, :])
        hessian = hessian + node_rows.hessian_of(X, LG[node_span[0] : node_span[1]])
    if kernel_rows is not None:
        values, jac_kernels, hess_kernels = kernel_rows.values_jacobian_and_hessian(X, LG[end : end + kernel_rows.size])
        if kernel_values:  # the transcription left these rows' values to their kernels
            g_value = ca.vertcat(g_value[:end], values, g_value[end + kernel_rows.size :])
        jac_rows = ca.vertcat(jac_rows, jac_kernels)
        hessian = hessian + hess_kernels
        end += kernel_rows.size
        g_path = g[end:]
    if g_path.shape[0]:
        lam_path = ca.SX.sym("lam_path", g_path.shape[0])
        jac_path = ca.Function("jac_path", [x, p], [ca.jacobian(g_path, x)])
        hess_path = ca.Function("hess_path", [x, p, lam_path], [ca.triu(ca.hessian(ca.dot(lam_path, g_path), x)[0])])
        jac_rows = ca.vertcat(jac_rows, jac_path(X, P))
        hessian = hessian + hess_path(X, P, LG[end:])
    jac_g = ca.Function("nlp_jac_g", [X, P], [g_value, jac_rows], ["x", "p"], ["g", "jac_g_x"])
    hess_lag = ca.Function("nlp_hess_l", [X, P, LF, LG], [hessian], ["x", "p", "lam_f", "lam_g"], ["hess_gamma_x_x"])
    grad_f = ca.Function("nlp_grad_f", [x, p], [f, ca.gradient(f, x)], ["x", "p"], ["f", "grad_f_x"])
    return {"jac_g": jac_g, "hess_lag": hess_lag, "grad_f": grad_f, "problem": {"x": X, "p": P, "f": f_value, "g": g_value}}


def _compiled_record(parts: list) -> dict | None:
    """One record of the compiled libraries the split derivatives use: ``parts`` (rows, scope),
    rows ``NodeRows`` / ``KernelRows`` or None; the libraries, whether any was compiled now, the
    scopes of those that are compiled, the first note of those that are not."""
    records = [(rows.compiled, scope) for rows, scope in parts if rows is not None]
    if not records:
        return None
    libraries = [record.get("library") for record, _ in records]
    notes = [record["note"] for record, _ in records if record.get("note")]
    return {"library": next((lib for lib in libraries if lib), None), "libraries": libraries,
            "compiled_now": any(record.get("compiled_now") for record, _ in records),
            "scope": ", ".join(scope for (record, scope) in records if record.get("library")) or None,
            **({"note": notes[0]} if notes else {})}


def evaluates_kernel_values(backend: "Backend", options: dict, compile: bool) -> bool:
    """Whether a solve with these settings evaluates a transcription's kernel rows from their kernels
    (the split derivatives with row kernels), so that the transcription may leave them out
    (``Transcription(kernel_values=True)``)."""
    return ROW_KERNELS and STRUCTURED and _exact_ipopt(backend.name, backend.nlp_options(0, options), compile)


def _exact_ipopt(backend: str, nlp_options: dict, compile: bool) -> bool:
    """Whether the solver takes the split derivatives (:func:`_derivatives`): Ipopt, uncompiled,
    with the exact Hessian."""
    return backend == "ipopt" and not compile \
        and nlp_options.get("ipopt", {}).get("hessian_approximation", "exact") == "exact"


def _cached_solver(backend: str, problem: dict, nlp_options: dict, compile: bool, first_path_row: int | None = None,
                   node_rows=None, kernel_rows=None, kernel_values: bool = False):
    """The solver of this NLP structure and these options, built once per process.

    The NLP's problem data are parameters (see ``Transcription``), so variants of a problem
    (another goal, duration or weighting: a sweep, mesh refinement excepted) share one solver
    and skip building the derivatives, the bulk of the build (0.4 s for the hat problem at 50
    intervals, 5 s for the 7-joint arm). Two NLPs are the same when their serialised oracles hash
    alike; that hash (0.15-0.25 s for the hat problem, 2 s for Talos with its body rows) is taken
    only when a kept solver has the same sizes, options and instruction count (``_Kept``), or
    when compiled code needs it for its file name. Returns (solver, iteration counter, compiled
    record).
    """
    oracle = nlp_function(problem)
    split = _exact_ipopt(backend, nlp_options, compile) and (first_path_row is not None or node_rows is not None)
    cheap = json.dumps({"backend": backend, "options": nlp_options, "compile": compile, "split": split,
                        "nodes": None if node_rows is None else node_rows.first_row,
                        "kernels": None if kernel_rows is None else kernel_rows.size,
                        # placeholders in the oracle: which rows they stand for is not in its hash
                        "kernel_values": kernel_rows.identity() if kernel_values else None,
                        "sizes": [problem["x"].numel(), problem["g"].shape[0], problem["p"].numel()],
                        "instructions": oracle.n_instructions()}, sort_keys=True)
    exact = library_key(backend, problem, nlp_options, oracle) if compile else None
    for entry, kept in reversed(_SOLVERS.items()):
        if kept.cheap != cheap:
            continue
        exact = exact or library_key(backend, problem, nlp_options, oracle)
        if kept.exact_key(backend, nlp_options) == exact:
            _SOLVERS.move_to_end(entry)
            return kept.solver, kept.counter, (None if kept.compiled is None else {**kept.compiled, "compiled_now": False})
    counter = _IterationCounter(problem["x"].numel(), problem["g"].shape[0], problem["p"].numel())
    options = {**nlp_options, "iteration_callback": counter}
    compiled = None
    if split:
        derivatives = _derivatives(problem["x"], problem["p"], problem["f"], problem["g"], first_path_row, node_rows,
                                   kernel_rows, oracle, kernel_values)
        split_problem = derivatives.pop("problem")
        solver = ca.nlpsol("hat_placement", backend, split_problem, {**options, **derivatives})
        compiled = _compiled_record([(node_rows, "inverse dynamics per node"),
                                     (kernel_rows, "the clearance rows per kind")])
    elif compile:
        solver, compiled = compiled_nlpsol("hat_placement", backend, problem, options, key=exact)
    else:
        solver = ca.nlpsol("hat_placement", backend, problem, options)
    entry = next(_ENTRIES)
    if first_path_row is not None:  # a lazy round's solver is rarely asked for again: keep only the last (memory)
        for old in [k for k in _SOLVERS if k in _PATH_ROW_SOLVERS]:
            del _SOLVERS[old]
        _PATH_ROW_SOLVERS.clear()
        _PATH_ROW_SOLVERS.add(entry)
    _SOLVERS[entry] = _Kept(cheap, oracle, solver, counter, compiled, exact)
    if len(_SOLVERS) > MAX_CACHED_SOLVERS:
        _SOLVERS.popitem(last=False)
    return solver, counter, compiled


# how CasADi words a rejected option (casadi 3.8), with the option's name last
_OPTION_ERRORS = re.compile(r"(?:No such IPOPT option|Fatrop option not supported|Invalid option value[^:]*):\s*(\S+)")


@contextlib.contextmanager
def _option_errors(backend: str):
    """Turn CasADi's error for an unknown or ill-typed solver option into a SolverOptionError."""
    try:
        yield
    except RuntimeError as error:
        found = _OPTION_ERRORS.search(str(error))
        if found is None and "type mismatch" in str(error):
            raise SolverOptionError(f"solver.{backend}: an option's value has the wrong type "
                                    "(a number where the solver wants text, or the other way round)") from None
        if found is None:
            raise
        raise SolverOptionError(f"solver.{backend}.{found.group(1)}: {backend.capitalize()} has no such option "
                                f"(or not with this value); see its documentation for the names") from None


# Ipopt's ends that the other barrier update may not share: when the default (adaptive) one ends
# so, the same start is solved again with the monotone one (which the file did not rule out by
# choosing a strategy). Measured: a minimum-time variant of hat_3r_min_time with 1.5x the motors
# (tests/test_beyond.py) stopped at the 500-iteration cap in a refinement round with the
# adaptive update alone.
RETRY_MONOTONE = ("Maximum_Iterations_Exceeded", "Restoration_Failed", "Error_In_Step_Computation",
                  "Maximum_CpuTime_Exceeded")


def solve_nlp(nlp, backend: Backend | str, max_iter: int, options: dict, on_iteration=None,
              compile: bool = False, multipliers: tuple | None = None) -> NlpSolution:
    """Solve a :class:`~hatopt.planners.collocation.Transcription` (built in the backend's layout),
    with its functions compiled to C and cached on disk when ``compile`` is set; ``multipliers``
    ``(lam_x0, lam_g0)``: initial multipliers (a warm start, with the options that tell the
    solver to use them). An Ipopt solve with the default barrier update that ends in
    :data:`RETRY_MONOTONE` is solved again with the monotone one; the solution says so
    (``stats["retried_monotone"]``: the first attempt's status and iterations, both counted)."""
    backend = BACKENDS[backend] if isinstance(backend, str) else backend
    keep_freed_memory()  # MUMPS's per-factorisation workspace reused, not re-faulted (planners.allocator)
    try:
        return _solve_with_retry(nlp, backend, max_iter, options, on_iteration, compile, multipliers)
    finally:
        release_freed_memory()  # the solve's free memory back to the kernel, once


def _solve_with_retry(nlp, backend: Backend, max_iter: int, options: dict, on_iteration, compile: bool,
                      multipliers) -> NlpSolution:
    """:func:`solve_nlp`'s solve, again with the monotone barrier when the adaptive one failed."""
    first = _solve_nlp_once(nlp, backend, max_iter, options, on_iteration, compile, multipliers)
    if first.success or backend.name != "ipopt" or "mu_strategy" in options or first.status not in RETRY_MONOTONE:
        return first
    again = _solve_nlp_once(nlp, backend, max_iter, {**options, "mu_strategy": "monotone"}, on_iteration, compile,
                            multipliers)
    # the first attempt's time split beside (not in the report's record: it is the machine's)
    again.stats = {**again.stats, "retried_monotone": {"status": first.status, "iterations": first.iterations},
                   "retried_split": time_split(first.stats)}
    again.iterations += first.iterations
    again.solve_time_s += first.solve_time_s
    again.build_time_s += first.build_time_s
    return again


def _solve_nlp_once(nlp, backend: Backend, max_iter: int, options: dict, on_iteration=None,
                    compile: bool = False, multipliers: tuple | None = None) -> NlpSolution:
    """One solve of :func:`solve_nlp`."""
    t_build = time.perf_counter()
    x = nlp.variables()
    g, lbg, ubg, to_blocks, structure = backend.layout.solver_constraints(nlp)
    nlp_options = {"print_time": False, "record_time": True, **nlpsol_options(backend.name), **structure,
                   **backend.nlp_options(max_iter, options)}
    problem = {"x": x, "p": nlp.parameters(), "f": nlp.objective, "g": g}
    with _option_errors(backend.name):
        split = _exact_ipopt(backend.name, nlp_options, compile)
        node_rows = nlp.inverse_dynamics_rows() if NODE_DERIVATIVES and split \
            and hasattr(nlp, "inverse_dynamics_rows") else None
        first_path_row = getattr(nlp, "first_path_row", None) if STRUCTURED else None
        kernel_rows = nlp.kernel_rows() if ROW_KERNELS and split and first_path_row is not None \
            and hasattr(nlp, "kernel_rows") else None
        kernel_values = getattr(nlp, "kernel_values", False)
        if kernel_values and (kernel_rows is None or not split):
            raise ValueError("this transcription leaves its kernel rows' values to the split derivatives "
                             "(kernel_values=True), which this solve does not use")
        solver, counter, compiled = _cached_solver(backend.name, problem, nlp_options, compile, first_path_row,
                                                   node_rows, kernel_rows, kernel_values)
    build_time = time.perf_counter() - t_build

    t_solve = time.perf_counter()
    counter.start(on_iteration, (nlp.lbx, nlp.ubx, lbg, ubg))
    try:
        with _option_errors(backend.name), _ctrl_c_stops_the_solver(counter):  # Fatrop reads options at start
            initial = {} if multipliers is None else {"lam_x0": multipliers[0], "lam_g0": multipliers[1]}
            sol = solver(x0=nlp.initial_guess(), p=nlp.parameter_values(), lbx=nlp.lbx, ubx=nlp.ubx, lbg=lbg, ubg=ubg,
                         **initial)
        error = counter.error
    finally:
        counter.start(None)
    solve_time = time.perf_counter() - t_solve
    stats = solver.stats()
    if error is not None:
        raise error
    if stats.get("return_status") == "User_Requested_Stop":  # a Ctrl-C that reached CasADi, not our callback
        raise KeyboardInterrupt
    g_value = np.array(sol["g"]).ravel()
    if to_blocks is not None:
        g_value = to_blocks(g_value)
    return NlpSolution(
        x=np.array(sol["x"]).ravel(),
        g=g_value,
        objective=float(sol["f"]),
        success=bool(stats.get("success", False)),
        status=str(stats.get(backend.status_key, "unknown")),
        iterations=int(stats.get("iter_count", -1)),
        solve_time_s=solve_time,
        build_time_s=build_time,
        stats=stats,
        compiled=compiled,
        lam_x=np.array(sol["lam_x"]).ravel(),
        lam_g=np.array(sol["lam_g"]).ravel(),
    )
