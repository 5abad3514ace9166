"""Shared fixtures: shipped problems solved once per test session."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from hatopt.baseline import plan_baseline
from hatopt.collocation import transcribe_and_solve
from hatopt.problem import load_problem
from hatopt.verify import verify

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = sorted((ROOT / "problems").glob("*.yaml"))


class Solved:
    """A problem with its model, both plans and both verdicts."""

    def __init__(self, problem):
        self.problem = problem
        self.model = problem.build_model()
        self.baseline = plan_baseline(problem, self.model)
        self.result = transcribe_and_solve(problem, self.model, self.baseline.goal_solution.q,
                                           self.baseline.trajectory)
        self.baseline_verdict = verify(problem, self.model, self.baseline.trajectory)
        self.verdict = verify(problem, self.model, self.result.trajectory)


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
    return solved(ROOT / "problems" / "hat_3r.yaml")
