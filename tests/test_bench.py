"""The benchmark runs end to end and writes a complete results file; timings are never asserted."""

from __future__ import annotations

import json
import math

import pytest

from benchmarks import bench


def _positive(summary: dict) -> bool:
    return summary["n"] > 0 and all(v is not None and v > 0 for v in summary["values"])


@pytest.fixture(scope="module")
def short_run(tmp_path_factory):
    """One short benchmark run for the tests of this file: (what run returned, what it wrote)."""
    out = tmp_path_factory.mktemp("bench") / "bench.json"
    returned = bench.run(short=True, repeats=1, out=out, quiet=True)
    assert not (out.parent / "bench.partial.json").exists()  # a complete run leaves only OUT
    return returned, json.loads(out.read_text())


def test_short_benchmark_writes_every_case_with_positive_figures(short_run):
    returned, results = short_run
    assert results["mode"] == "short" and results["repeats"] == 1
    assert results["cases"] == json.loads(json.dumps(returned["cases"]))
    for key in ("platform", "python", "casadi", "cpu_count"):
        assert results["machine"][key], key

    by_kind: dict = {}
    for case in results["cases"]:
        by_kind.setdefault(case["kind"], []).append(case)

    hat = [c for c in by_kind["collocation"] if c["problem"] == "hat_3r"]
    for path in bench.PATHS:
        assert [c["intervals"] for c in hat if c["path"] == path] == list(bench.SHORT_INTERVALS), path
    for case in hat:
        assert case["success"], case["statuses"]
        for key in ("build_time_s", "solve_time_s", "time_per_iteration_s", "ipopt_t_wall_total_s",
                    "function_eval_s"):
            assert _positive(case[key]), (case["id"], key)
        assert case["iterations"]["min"] > 0
        assert case["function_eval_keys_missing"] == [], "casadi's stats lost a t_wall_nlp_* key"
        assert 0 < case["function_eval_fraction"]["median"] < 1

    (arm,) = [c for c in by_kind["collocation"] if c["problem"] == "arm_2r"]
    if arm.get("skipped"):
        assert "planar_ik" in arm["note"] and arm["note"] in results["notes"]
    else:
        assert _positive(arm["solve_time_s"]) and arm["iterations"]["min"] > 0

    (talos,) = [c for c in by_kind["collocation"] if c["problem"] == "talos_hat"]
    assert talos["joints"] == 7 and talos["intervals"] == 50 and talos["success"], talos["statuses"]
    assert any(t["target"].startswith("7-joint arm N=50") for t in results["targets"])

    (verify_case,) = by_kind["verify"]
    assert verify_case["intervals"] == 50 and _positive(verify_case["time_s"])
    assert {c["plots"] for c in by_kind["cli"]} == {True, False}
    for case in by_kind["cli"]:
        assert case["runs"] == 1 and _positive(case["wall_time_s"])
        assert all(isinstance(code, int) for code in case["returncodes"])

    for path in bench.PATHS:
        exponents = results["fitted_exponents"][path]
        assert exponents["intervals"] == list(bench.SHORT_INTERVALS)
        for key in ("time_per_iteration", "solve_time"):
            assert isinstance(exponents[key], float) and math.isfinite(exponents[key]), key
    assert any("time/iteration" in t["target"] for t in results["targets"])
    assert any("fatrop solve time" in t["target"] for t in results["targets"])
    # every fast path is compared with the plain one measured in the same run, and finds its optimum
    ratios = {r["case"]: r for r in results["plain_path_ratios"]}
    for n in bench.SHORT_INTERVALS:
        row = ratios[f"hat_3r/N={n}/fatrop"]
        assert row["plain"] == f"hat_3r/N={n}/ipopt" and row["solve_time"] > 0
        assert row["objective_rel_diff"] < 1e-4


def test_fit_exponent_recovers_a_power_law():
    sizes = [25, 50, 100, 200, 400]
    assert bench.fit_exponent(sizes, [3e-4 * n**1.3 for n in sizes]) == pytest.approx(1.3)
    assert bench.fit_exponent([50, 50], [1.0, 2.0]) is None


def test_bad_repeats_is_a_usage_error(tmp_path, capsys):
    assert bench.main(["--repeats", "0", "--out", str(tmp_path / "bench.json")]) == 2
    assert "Invalid value for '--repeats': 0 is not in the range x>=1" in capsys.readouterr().err
    assert not (tmp_path / "bench.json").exists()


def test_every_path_is_compared_with_the_reference_transcription(short_run):
    """The harder variant runs on every path and on the reference in the same process; each row
    carries the time ratios and both optima, measured alike on the plans (effort ∫Στ² dt)."""
    _, results = short_run
    rows = {r["case"]: r for r in results["reference_ratios"]}
    for path in bench.PATHS:
        row = rows[f"hat_3r_hard/N=50/{path}"]
        assert row["reference"] == "hat_3r_hard/N=50/reference" and row["both_converged"]
        assert row["solve_time"] > 0 and row["time_per_iteration"] > 0
        # both minimise the same effort; hatopt also bounds the limits between the nodes, so its
        # optimum is not lower, and at 50 intervals the two meshes' optima are within 2 %
        assert -1e-4 < row["optimum_rel_diff"] < 0.02, row


def test_a_run_that_fails_late_keeps_its_finished_cases_and_the_last_complete_run(tmp_path, monkeypatch):
    """The full benchmark takes about an hour: one that crashes (here: after the hat cases, in the
    2R arm's) leaves every finished solve case in OUT's .partial.json and OUT itself as it was."""
    out = tmp_path / "bench.json"
    out.write_text('{"the": "last complete run"}\n')

    def crash(*args, **kwargs):
        raise RuntimeError("a case that fails")

    monkeypatch.setattr(bench, "SHORT_INTERVALS", (25,))
    monkeypatch.setattr(bench, "_arm_2r_case", crash)
    monkeypatch.setattr(bench, "_checkpoint", None)  # restored after the test: the crashed run leaves its own
    with pytest.raises(RuntimeError):
        bench.run(short=True, repeats=1, out=out, quiet=True)
    assert json.loads(out.read_text()) == {"the": "last complete run"}
    partial = json.loads((tmp_path / "bench.partial.json").read_text())
    assert partial["partial"] and [c["id"] for c in partial["cases"]] == [f"hat_3r/N=25/{p}" for p in bench.PATHS]
    assert all(c["success"] and c["solve_time_s"]["median"] > 0 for c in partial["cases"])
