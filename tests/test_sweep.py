"""`hatopt sweep` on a real Dask LocalCluster (2 worker processes, shared by the tests here):
the same figures as serial solves, resume, a worker killed mid-sweep, bad variants, bad files.

Small meshes (12 intervals) and a coarser verifier step keep each solve near 0.3 s.
"""

from __future__ import annotations

import csv
import json
import logging
import os
import signal

import numpy as np
import pytest

from conftest import ROOT, run_cli

distributed = pytest.importorskip("distributed")

from hatopt.checks.diagnose import precheck  # noqa: E402
from hatopt.pipeline import plan  # noqa: E402
from hatopt.studies.axes import SweepError, load_sweep, problem_hash  # noqa: E402
from hatopt.studies.store import ResultStore  # noqa: E402
from hatopt.studies.sweep import MAX_CHUNK, assign_workers, make_chunks, run_sweep, structure_key, tapered, warm_up  # noqa: E402
from hatopt.task import resolve  # noqa: E402

HAT = ROOT / "problems" / "tutorial_bare_arm.yaml"
FAST = """\
base: {base}
set:
  transcription.intervals: 12
  verify.rk4_step_s: 0.004
"""


def sweep_file(tmp_path, axes: str, name: str = "s", extra: str = "") -> str:
    path = tmp_path / f"{name}.yaml"
    path.write_text(FAST.format(base=HAT) + extra + "axes:\n" + axes)
    return path


@pytest.fixture(scope="module")
def client():
    from distributed import Client, LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=":0",
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as c:
        c.run(warm_up)
        yield c


def records(out) -> dict:
    return {p.stem: json.loads(p.read_text()) for p in (out / "variants").glob("*.json")}


def test_cluster_gives_the_serial_figures(tmp_path, client):
    sweep = load_sweep(sweep_file(tmp_path, "  goal.position_m[1]: [0.45, 0.5]\n  duration_s: [1.8, 2.4]\n"))
    result = run_sweep(sweep, tmp_path / "out", client, plots=False)
    assert sorted(result.solved) == sorted(v.hash for v in sweep.variants()) and result.statuses["ok"] == 4
    stored = records(tmp_path / "out")
    for variant in sweep.variants()[::3]:  # two of them, in this process with pipeline.plan
        task = resolve(variant.problem)
        serial = plan(task, precheck(task))
        report = stored[variant.hash]["report"]
        for name, verdict in (("baseline", serial.baseline_verdict), ("collocation", serial.verdict)):
            entry = report["planners"][name]
            ours = verdict.to_dict()
            for key in ("effort", "duration_s", "peak_torque", "final_position_error_m", "max_interval_defect_q_rad"):
                assert np.allclose(entry[key], ours[key], rtol=1e-9, atol=0), (name, key, entry[key], ours[key])
            assert entry["feasible"] == ours["feasible"] and entry["violations"] == ours["violations"]
        assert report["planners"]["collocation"]["iterations"] == serial.result.total_iterations  # every mesh's
    rows = list(csv.DictReader((tmp_path / "out" / "sweep.csv").open()))
    assert [r["goal.position_m[1]"] for r in rows] == ["0.45", "0.45", "0.5", "0.5"]
    assert {r["status"] for r in rows} == {"ok"} and all(float(r["collocation_effort"]) > 0 for r in rows)


def test_rerun_solves_only_the_missing_result(tmp_path, client):
    path = sweep_file(tmp_path, "  duration_s: [1.9, 2.0, 2.1]\n")
    sweep = load_sweep(path)
    first = run_sweep(sweep, tmp_path / "out", client, plots=False)
    assert len(first.solved) == 3 and first.skipped == 0
    gone = first.solved[1]
    (tmp_path / "out" / "variants" / f"{gone}.json").unlink()
    before = {k: v["elapsed_s"] for k, v in records(tmp_path / "out").items()}
    again = run_sweep(load_sweep(path), tmp_path / "out", client, plots=False)
    assert again.solved == [gone] and again.skipped == 2
    after = records(tmp_path / "out")
    assert sorted(after) == sorted(first.solved)
    assert all(after[k]["elapsed_s"] == t for k, t in before.items())  # the others were not rewritten
    rows = list(csv.DictReader((tmp_path / "out" / "sweep.csv").open()))
    assert len(rows) == 3 and len({r["hash"] for r in rows}) == 3 and {r["status"] for r in rows} == {"ok"}


def test_a_worker_killed_mid_sweep_loses_nothing(tmp_path, client):
    sweep = load_sweep(sweep_file(tmp_path, "  duration_s: {from: 1.7, to: 2.4, count: 8}\n"))
    pids = client.run(os.getpid)  # worker address -> its process
    killed = []

    def kill_one(record):
        if not killed:  # the worker that just answered has its next task under way: SIGKILL it
            killed.append(record["worker"])
            os.kill(pids[record["worker"]], signal.SIGKILL)

    written = []
    result = run_sweep(sweep, tmp_path / "out", client, chunk=1, plots=False,
                       on_result=lambda r: (written.append(r["hash"]), kill_one(r)))
    hashes = [v.hash for v in sweep.variants()]
    assert sorted(written) == sorted(hashes) and len(set(written)) == 8  # every variant, each once
    assert result.statuses == {"ok": 8}
    log = client.run_on_scheduler(lambda dask_scheduler: [(str(t[0]), t[1], t[2]) for t in dask_scheduler.transition_log])
    rerun = {key for key, start, finish in log if key.startswith("hatopt-sweep") and (start, finish) ==
             ("processing", "released")}
    assert rerun  # the dead worker's task(s) were taken back by the scheduler and solved elsewhere
    assert sorted(records(tmp_path / "out")) == sorted(hashes)
    client.wait_for_workers(2, timeout=60)  # the nanny restarted it: a new process, a new address
    assert killed[0] not in client.nthreads()


def test_bad_variants_are_rows_with_their_reason(tmp_path, client):
    path = sweep_file(tmp_path, "  robot.joint_limits.torque_Nm[0]: [12, 0.5, -1]\n")
    result = run_cli("sweep", path, "--scheduler", client.scheduler.address, "--out", tmp_path / "out",
                     "--no-plots")
    assert result.returncode == 0, result.stderr
    rows = {r["robot.joint_limits.torque_Nm[0]"]: r for r in csv.DictReader((tmp_path / "out" / "sweep.csv").open())}
    assert rows["12"]["status"] == "ok" and rows["12"]["baseline_feasible"] == "1"
    assert rows["0.5"]["status"] == "impossible" and "limit is 0.5 N·m" in rows["0.5"]["error"]
    assert rows["-1"]["status"] == "invalid" and rows["-1"]["error"] == \
        "robot.joint_limits.torque_Nm.0: must be greater than 0 (got -1)"
    assert "Dask dashboard: http" in result.stderr and "status invalid" in result.stdout


@pytest.mark.parametrize("body, fragment", [
    ("axes:\n  hat.mas_kg: [0.1]\n", "axes.hat.mas_kg (line 6): hat has no field 'mas_kg'; did you mean 'mass_kg'?"),
    ("axes:\n  robot.joint_limits.torque_Nm[3]: [1]\n", "torque_Nm has 3 values; index [3] is out of range"),
    ("axes:\n  hat.mass_kg: {from: 0.1, to: 0.5, count: two}\n", "axes.hat.mass_kg.count (line 6): expected a whole "
                                                                   "number, got 'two'"),
    ("axes:\n  hat.mass_kg: {uniform: [0.1, 0.5], count: 3}\n", "seed: required with random draws"),
    ("design: latin-hypercube\naxes:\n  hat.mass_kg: [0.1]\n", "samples: required with design: latin-hypercube"),
    ("axes:\n  verify.samples_per_interval: {from: 10, to: 20, count: 4}\n", "takes whole numbers"),
    ("axis:\n  hat.mass_kg: [0.1]\n", "axis (line 5): unknown key; did you mean 'axes'?"),
    ("axes:\n  goal.position_m: [[0, 0.5]]\n  goal.position_m[1]: [0.5]\n", "overlaps axes.goal.position_m"),
])
def test_bad_sweep_files_are_one_line(tmp_path, body, fragment):
    path = tmp_path / "bad.yaml"
    path.write_text(FAST.format(base=HAT) + body)
    with pytest.raises(SweepError) as caught:
        load_sweep(path)
    assert fragment in str(caught.value) and str(caught.value).startswith(str(path)) and "\n" not in str(caught.value)


def test_bad_sweep_file_exits_2_with_one_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(f"base: {HAT}\naxes:\n  hat.mass_kg: {{from: 0.1, to: 0.5, count: 0}}\n")
    result = run_cli("sweep", path, "--out", tmp_path / "out")
    assert result.returncode == 2
    assert result.stderr.strip() == f"error: {path}: axes.hat.mass_kg.count (line 3): must be between 2 and " \
                                    f"10000 (got 0)"
    assert not (tmp_path / "out").exists()


def test_variants_broadcast_per_joint_values_and_draw_reproducibly(tmp_path):
    path = sweep_file(tmp_path, "  robot.joint_limits.velocity_rad_s[2]: {uniform: [1, 2], count: 2}\n"
                                "  goal.position_m[1]: [0.5]\n", extra="seed: 7\n")
    first, again = load_sweep(path).variants(), load_sweep(path).variants()
    assert [v.hash for v in first] == [v.hash for v in again]
    limits = first[0].problem.robot.joint_limits
    assert limits.velocity_rad_s[:2] == [3.0, 3.0] and 1 <= limits.velocity_rad_s[2] <= 2
    assert first[0].hash == problem_hash(first[0].problem) and first[0].hash != first[1].hash
    lhs = tmp_path / "lhs.yaml"
    lhs.write_text(FAST.format(base=HAT) + "seed: 1\ndesign: latin-hypercube\nsamples: 10\naxes:\n"
                   "  duration_s: {from: 1.5, to: 2.5}\n  transcription.method: [hermite-simpson, trapezoidal]\n")
    variants = load_sweep(lhs).variants()
    durations = sorted(v.values["duration_s"] for v in variants)
    assert [int((d - 1.5) / 0.1) for d in durations] == list(range(10))  # one draw in each tenth
    methods = [v.values["transcription.method"] for v in variants]
    assert methods.count("trapezoidal") == 5
    # two schemes: two NLP structures; grouped, a structure's variants share tasks
    assert len({structure_key(v.problem) for v in variants}) == 2
    chunks = make_chunks(variants, workers=2)
    assert all(len({structure_key(v.problem) for v in c}) == 1 for c in chunks)
    preferred = assign_workers(chunks, ["tcp://a", "tcp://b"])  # one structure per worker: each built once
    assert {structure_key(c[0].problem): w for c, w in zip(chunks, preferred)} != {} and len(set(preferred)) == 2
    assert all(len({w for c, w in zip(chunks, preferred) if structure_key(c[0].problem) == key}) == 1
               for key in {structure_key(v.problem) for v in variants})
    assert ResultStore(tmp_path).read("0" * 64) is None


@pytest.mark.parametrize("count, workers", [(20, 2), (20, 1), (7, 2), (1000, 3)])
def test_a_groups_chunks_shrink_to_single_variants_at_its_end(count, workers):
    """Every variant once, in order; no chunk above MAX_CHUNK or above a quarter of what is left per
    worker (rounded up); the group ends with a single variant, so no worker waits long on another."""
    members = list(range(count))
    chunks = tapered(members, workers)
    assert [m for c in chunks for m in c] == members
    sizes = [len(c) for c in chunks]
    left = [count - sum(sizes[:i]) for i in range(len(sizes))]
    assert all(1 <= s <= min(MAX_CHUNK, -(-n // (2 * workers))) for s, n in zip(sizes, left))
    assert sizes[-1] == 1 and sizes == sorted(sizes, reverse=True)


def test_pareto_on_the_cluster_gives_the_serial_points(client):
    from hatopt.pareto import sweep as pareto_sweep
    from hatopt.problem import load_problem

    problem = load_problem(HAT)
    problem = problem.model_copy(update={"transcription": problem.transcription.model_copy(update={"intervals": 12}),
                                         "verify": problem.verify.model_copy(update={"rk4_step_s": 0.004})})
    assert pareto_sweep(problem, points=2, client=client) == pareto_sweep(problem, points=2)


@pytest.mark.parametrize("path", sorted((ROOT / "problems" / "sweeps").glob("*.yaml")), ids=lambda p: p.name)
def test_shipped_sweep_files_make_only_valid_variants(path):
    """A shipped sweep whose base problem changed under it (hat_3r's goal became place_on, its hat a
    shape with a derived mass) must fail here, not in a user's hands."""
    variants = load_sweep(path).variants()
    assert variants and [v.error for v in variants if v.error] == []
    assert len({v.hash for v in variants}) == len(variants)
