"""Golden results: the committed reports in results/ still match a fresh solve (Crocoddyl's practice)."""

from __future__ import annotations

import json

import pytest

from conftest import PROBLEMS, ROOT, SPATIAL, solved


SLOW = {"hat_3r_head", "hat_3r_min_time", "hat_3r_weak_shoulder", *SPATIAL}  # a minute or more each: `pytest -m slow`


@pytest.mark.parametrize("path", [pytest.param(p, id=p.stem, marks=[pytest.mark.slow] if p.stem in SLOW else [])
                                  for p in PROBLEMS])
def test_committed_report_matches_a_fresh_solve(path):
    committed = json.loads((ROOT / "results" / path.stem / "report.json").read_text())
    run = solved(path)
    fresh = {"baseline": run.baseline_verdict, "collocation": run.verdict}
    for planner, verdict in fresh.items():
        entry = committed["planners"][planner]
        assert entry["feasible"] == verdict.feasible, planner
        assert entry["effort"] == pytest.approx(verdict.effort, rel=1e-5), planner
        assert entry["peak_torque"] == pytest.approx(verdict.peak_torque, rel=1e-5), planner
        assert len(entry["violations"]) == len(verdict.violations), planner
