"""Shared fixtures: shipped problems solved once per test session."""

from __future__ import annotations

import os

# one BLAS thread per process: on this 2-core machine OpenBLAS's spinning threads made small
# matrix products 7x slower (docs/body-collision.md); set before numpy is imported
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import subprocess  # noqa: E402
import sys
from pathlib import Path

import pytest
import yaml

from hatopt.checks.diagnose import precheck
from hatopt.pipeline import plan
from hatopt.problem import load_problem
from hatopt.task import resolve

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems").glob("*.yaml"))
# humanoids' arms in 3-D with their bodies (example-robot-data arms): minutes a solve (`pytest -m slow`)
SPATIAL = {p.stem for p in PROBLEMS if (yaml.safe_load(p.read_text()).get("robot") or {}).get("type") == "example-robot-data"}


class Solved:
    """A problem with its model, both plans and both verdicts (the pipeline's, without files)."""

    def __init__(self, problem):
        self.problem = problem
        self.task = resolve(problem)
        self.model = self.task.model
        plans = plan(self.task, precheck(self.task))
        self.baseline, self.result = plans.baseline, plans.result
        self.baseline_verdict, self.verdict = plans.baseline_verdict, plans.verdict
        self.extra = plans.extra


_cache: dict = {}

# problems whose full solve takes a minute here and which several fast tests solve: the tests of
# one run on one xdist worker (`--dist loadgroup` in pyproject's addopts), so `solved` solves it
# once per run instead of once per worker that happens to get one of them
SHARED_SOLVES = ("hat_3r", "hat_3r_head", "hat_3r_weak_shoulder", "talos_hat", "g1_hat")


def shares_solve(item) -> str | None:
    """The shared problem an item solves: its `path`/`name` parameter, or a `solves` marker."""
    marker = item.get_closest_marker("solves")
    if marker is not None:
        return marker.args[0]
    params = getattr(item, "callspec", None)
    for key in ("path", "name"):
        value = params.params.get(key) if params else None
        stem = Path(value).stem if isinstance(value, (str, Path)) else None
        if stem in SHARED_SOLVES:
            return stem
    return None


def pytest_collection_modifyitems(config, items):
    for item in items:
        stem = shares_solve(item)
        if stem is not None:
            item.add_marker(pytest.mark.xdist_group(stem))


def solved(path: Path, **updates) -> Solved:
    """Solve ``path`` (with top-level field ``updates`` such as a transcription), cached."""
    key = (str(path), repr(sorted(updates.items())))
    if key not in _cache:
        problem = load_problem(path)
        if updates:
            problem = problem.model_copy(update=updates)
        _cache[key] = Solved(problem)
    return _cache[key]


def signal_at_line(command: list, pattern: str, signum: int, env: dict | None = None,
                   drop: tuple = ()) -> tuple[int, list[str], str]:
    """Start ``command`` (this environment plus ``env``, without the variables in ``drop``), send
    ``signum`` at the first stderr line matching the regular expression ``pattern`` (a stage the
    run announces, not a guessed sleep); return (exit code, stderr lines without their newlines,
    stdout)."""
    import re
    import threading

    environment = {k: v for k, v in {**os.environ, **(env or {})}.items() if k not in drop}
    process = subprocess.Popen([str(c) for c in command], stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                               env=environment)
    lines: list[str] = []
    seen = threading.Event()

    def read():
        for line in process.stderr:
            lines.append(line.rstrip("\n"))
            if re.search(pattern, line):
                seen.set()

    reader = threading.Thread(target=read, daemon=True)
    reader.start()
    try:
        assert seen.wait(timeout=300), "\n".join(lines)
        process.send_signal(signum)
        process.wait(timeout=120)
    finally:
        if process.poll() is None:
            process.kill()
            process.wait()
    reader.join(timeout=10)
    return process.returncode, lines, process.stdout.read()


def run_cli(*args, cwd=None, timeout: float = 600):
    """Run ``python -m hatopt ARGS`` as a user would; return the CompletedProcess."""
    return subprocess.run([sys.executable, "-m", "hatopt", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=timeout)


@pytest.fixture(scope="session")
def hat_3r() -> Solved:
    return solved(ROOT / "problems" / "tutorial_bare_arm.yaml")
