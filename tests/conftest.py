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

from hatopt.checks.diagnose import precheck
from hatopt.pipeline import plan
from hatopt.problem import load_problem
from hatopt.task import resolve

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems").glob("*.yaml"))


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


def solved(path: Path, **updates) -> Solved:
    """Solve ``path`` (with top-level field ``updates`` such as a transcription), cached."""
    key = (str(path), repr(sorted(updates.items())))
    if key not in _cache:
        problem = load_problem(path)
        if updates:
            problem = problem.model_copy(update=updates)
        _cache[key] = Solved(problem)
    return _cache[key]


def run_cli(*args, cwd=None):
    """Run ``python -m hatopt ARGS`` as a user would; return the CompletedProcess."""
    return subprocess.run([sys.executable, "-m", "hatopt", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=600)


@pytest.fixture(scope="session")
def hat_3r() -> Solved:
    return solved(ROOT / "problems" / "tutorial_bare_arm.yaml")
