"""CasADi C code generation for the NLP's functions, compiled once and cached on disk.

The solver is first built as usual (SX functions evaluated by CasADi's virtual machine); then
the functions it calls every iteration (objective, constraints, their gradient, Jacobian and
the Hessian of the Lagrangian) are generated as C, compiled with the machine's C compiler
into a shared library, and the solver is rebuilt on that library. The library's file name is
a hash of everything the code depends on (CasADi version, backend, compiler flags and the
serialised NLP itself), so a second run of the same problem loads it without compiling, and
any change of model, mesh or scheme gives a new name. The goal, the duration and the
objective's weights are NLP parameters, so variants of one problem share one library. Libraries are written under a
temporary name and renamed into place, so concurrent runs never load a half-written file.

Nothing from the compiler or the cache is trusted: a new library is loaded once (``casadi.external``)
before it is renamed into the cache, so a compiler that exits 0 without output, or writes
something that is not a library, never leaves a file there; a cached library that does not load
(written by an older hatopt, damaged) is deleted and built again, once. Without a C compiler,
with a cache that is not a usable folder ($HATOPT_CACHE_DIR pointing at a file, say), or when
compiling fails, the plain solver is returned with a note saying so, in one line.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import shutil
import subprocess
import tempfile
from pathlib import Path

import casadi as ca

COMPILER_FLAGS = ("-O1", "-shared", "-fPIC")
# the functions an nlpsol calls; not every backend uses every one
SOLVER_FUNCTIONS = ("nlp_f", "nlp_g", "nlp_grad_f", "nlp_jac_g", "nlp_hess_l", "nlp_grad")


def cache_dir() -> Path:
    """Where compiled NLPs live: $HATOPT_CACHE_DIR, else $XDG_CACHE_HOME/hatopt, else ~/.cache/hatopt."""
    if os.environ.get("HATOPT_CACHE_DIR"):
        return Path(os.environ["HATOPT_CACHE_DIR"])
    return Path(os.environ.get("XDG_CACHE_HOME", Path.home() / ".cache")) / "hatopt"


def find_compiler() -> str | None:
    """The C compiler named by $CC (default gcc), or None when there is none."""
    return shutil.which(os.environ.get("CC", "gcc"))


def library_key(backend: str, nlp: dict, options: dict, oracle: ca.Function | None = None) -> str:
    """A hash of what the generated code depends on (``oracle``: :func:`nlp_function` of ``nlp``,
    when the caller has it already)."""
    digest = hashlib.sha256()
    structure = {k: v for k, v in options.items() if k in ("N", "nx", "nu", "ng", "structure_detection")}
    for part in (ca.__version__, backend, " ".join(COMPILER_FLAGS), repr(sorted(structure.items()))):
        digest.update(part.encode())
    digest.update((oracle or nlp_function(nlp)).serialize().encode())
    return digest.hexdigest()[:24]


def compiled_nlpsol(name: str, backend: str, nlp: dict, options: dict, folder: Path | None = None,
                    key: str | None = None):
    """An nlpsol whose functions are compiled C, from the cache when possible.

    Returns (solver, info): info says whether the library was compiled now, found in the
    cache, or unavailable (no compiler, or compilation failed: the plain solver then).
    ``key`` is :func:`library_key` of the same arguments, when the caller has it already.
    """
    folder = cache_dir() if folder is None else Path(folder)
    library = folder / f"nlp_{backend}_{key or library_key(backend, nlp, options)}.so"
    info = {"library": str(library), "compiled_now": False}
    if library.exists() and _load_error(library) is not None:  # damaged: never loaded by the solver
        with contextlib.suppress(OSError):
            library.unlink()
    if not library.exists():  # only then are the symbolic solver's derivatives built
        plain = ca.nlpsol(name, backend, nlp, options)
        unusable = _unusable_cache(folder)
        if unusable:
            return plain, {**info, "library": None, "note": f"the compile cache {unusable}: solved uncompiled"}
        compiler = find_compiler()
        if compiler is None:
            return plain, {**info, "library": None,
                           "note": "no C compiler found ($CC or gcc): solved with CasADi's interpreted functions, slower"}
        error = _compile(plain, nlp, compiler, library)
        if error:
            return plain, {**info, "library": None, "note": f"compilation failed, solved uncompiled: {error}"}
        info["compiled_now"] = True
    return ca.nlpsol(name, backend, str(library), options), info


def _unusable_cache(folder: Path) -> str | None:
    """Why ``folder`` cannot hold compiled libraries (in words), or None once it exists and is writable."""
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        return f"{folder} is a file, not a folder ($HATOPT_CACHE_DIR?)"
    except OSError as exc:
        return f"{folder} cannot be made: {exc.strerror or exc}"
    if not folder.is_dir():
        return f"{folder} is not a folder"
    if not os.access(folder, os.W_OK | os.X_OK):
        return f"{folder} is not writable"
    return None


def _load_error(library: Path, name: str = "nlp") -> str | None:
    """Why ``library`` is not a loadable library with the function ``name`` (one line), or None
    when it loads."""
    try:
        ca.external(name, str(library))
    except RuntimeError as exc:
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        reason = next((line for line in lines if "Cannot load" in line or "not found" in line), lines[0] if lines
                      else "does not load")
        return reason.split(": ", 1)[-1][:200]
    return None


def nlp_function(nlp: dict) -> ca.Function:
    """The NLP as nlpsol's oracle: (x, p) -> (f, g)."""
    p = nlp.get("p", ca.SX(0, 1))
    return ca.Function("nlp", {"x": nlp["x"], "p": p, "f": nlp["f"], "g": nlp["g"]}, ["x", "p"], ["f", "g"])


def _compile(solver, nlp: dict, compiler: str, library: Path) -> str | None:
    """Generate and compile the solver's functions into ``library``; an error message or None."""
    functions = [nlp_function(nlp)] + [solver.get_function(name) for name in SOLVER_FUNCTIONS
                                        if solver.has_function(name)]
    return compile_functions(functions, compiler, library)


def compile_functions(functions: list, compiler: str, library: Path) -> str | None:
    """Generate C for ``functions`` and compile it into ``library``, loaded once (by the first
    function's name) before it is renamed into place; an error message, or None when it worked."""
    with tempfile.TemporaryDirectory(dir=library.parent) as tmp:
        source = "functions.c"
        generator = ca.CodeGenerator(source, {"with_header": False})
        for function in functions:
            generator.add(function)
        generator.generate(tmp + os.sep)
        partial = Path(tmp) / library.name
        run = subprocess.run([compiler, *COMPILER_FLAGS, str(Path(tmp) / source), "-o", str(partial)],
                             capture_output=True, text=True)
        if run.returncode != 0:
            return (run.stderr.strip().splitlines() or ["exit code " + str(run.returncode)])[-1]
        if not partial.is_file() or partial.stat().st_size == 0:
            return f"{compiler} exited 0 but wrote no library"
        broken = _load_error(partial, functions[0].name())
        if broken is not None:
            return f"{compiler} wrote a file that does not load as a library ({broken})"
        os.replace(partial, library)
    return None


def cached_library(functions: list, prefix: str, folder: Path | None = None) -> tuple[Path | None, dict]:
    """The library of ``functions`` compiled into the cache (its name a hash of their serialised
    form, CasADi's version and the flags), compiled now unless it is there already.

    Returns (library or None, info): info as for :func:`compiled_nlpsol` (``compiled_now``, and a
    ``note`` when there is no library: no compiler, an unusable cache, a failed compile)."""
    folder = cache_dir() if folder is None else Path(folder)
    digest = hashlib.sha256()
    for part in (ca.__version__, " ".join(COMPILER_FLAGS), *(f.serialize() for f in functions)):
        digest.update(part.encode())
    library = folder / f"{prefix}_{digest.hexdigest()[:24]}.so"
    info = {"library": str(library), "compiled_now": False}
    if library.exists() and _load_error(library, functions[0].name()) is not None:
        with contextlib.suppress(OSError):
            library.unlink()
    if library.exists():
        return library, info
    unusable = _unusable_cache(folder)
    if unusable:
        return None, {**info, "library": None, "note": f"the compile cache {unusable}: uncompiled"}
    compiler = find_compiler()
    if compiler is None:
        return None, {**info, "library": None, "note": "no C compiler found ($CC or gcc): uncompiled, slower"}
    error = compile_functions(functions, compiler, library)
    if error:
        return None, {**info, "library": None, "note": f"compilation failed, uncompiled: {error}"}
    return library, {**info, "compiled_now": True}
