"""The mesh gate on the shipped Talos problem: it finds the known collisions, and its per-pair
minima equal coal's over every sample."""

from __future__ import annotations

from pathlib import Path

import coal
import numpy as np
import pinocchio as pin
import pytest

from hatopt.planners.baseline import plan_baseline
from hatopt.body.collision import body_collision
from hatopt.body.mesh_clearance import MeshGate, clearance_verdicts
from hatopt.body.meshes import mesh_arrays, solid
from hatopt.checks.diagnose import precheck
from hatopt.problem import load_problem
from hatopt.task import resolve

PROBLEM = Path(__file__).resolve().parents[1] / "problems" / "talos_hat.yaml"
HAND = ("arm_left_7_link", "wrist_left", "gripper_left")


@pytest.fixture(scope="module")
def talos():
    problem = load_problem(PROBLEM)
    task = resolve(problem)
    model = task.model
    goal = precheck(task)
    body = body_collision("talos", problem.robot.joints, model)
    return task, model, goal, MeshGate(body)


@pytest.fixture(scope="module")
def baseline(talos):
    task, model, goal, gate = talos
    trajectory = plan_baseline(task, goal).trajectory
    return trajectory, gate.along(trajectory)


def _coal_placements(gate, q):
    data, geom_data = gate.model.createData(), gate.body.geometry.createData()
    pin.updateGeometryPlacements(gate.model, data, gate.body.geometry, geom_data, np.asarray(q, float))
    return [coal.Transform3s(M.rotation, M.translation) for M in geom_data.oMg]


def _inside_by_parity(points: np.ndarray, vertices: np.ndarray, triangles: np.ndarray) -> np.ndarray:
    """Points inside a closed mesh: odd number of crossings of a ray along +x (own implementation)."""
    tri = vertices[triangles]
    inside = np.zeros(len(points), bool)
    for k, p in enumerate(points):
        a, b, c = tri[:, 0] - p, tri[:, 1] - p, tri[:, 2] - p
        # the ray (t, 0, 0), t > 0, meets the triangle iff the origin of the (y, z) plane is inside
        # its projection (signed areas of one sign) and the crossing point has x > 0
        s1 = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
        s2 = b[:, 1] * c[:, 2] - b[:, 2] * c[:, 1]
        s3 = c[:, 1] * a[:, 2] - c[:, 2] * a[:, 1]
        hit = ((s1 > 0) & (s2 > 0) & (s3 > 0)) | ((s1 < 0) & (s2 < 0) & (s3 < 0))
        total = s1 + s2 + s3
        x = (s2 * a[:, 0] + s3 * b[:, 0] + s1 * c[:, 0]) / np.where(hit, total, 1.0)
        inside[k] = np.count_nonzero(hit & (x > 0)) % 2 == 1
    return inside


def _meshes_collide(gate, pair, q) -> bool:
    """coal's collision test on the meshes, or one piece wholly inside the other (coal sees
    surfaces only: ray parity on the other's closed mesh)."""
    tfs = _coal_placements(gate, q)
    g = gate.body.geometry.geometryObjects
    if coal.collide(g[pair.first].geometry, tfs[pair.first], g[pair.second].geometry, tfs[pair.second],
                    coal.CollisionRequest(), coal.CollisionResult()):
        return True
    for inner, outer in ((pair.first, pair.second), (pair.second, pair.first)):
        if not hasattr(g[outer].geometry, "tri_indices"):
            continue
        vertices, triangles = mesh_arrays(g[outer].geometry)
        points = solid(g[inner].geometry).points
        Mi, Mo = tfs[inner], tfs[outer]
        world = points @ Mi.getRotation().T + Mi.getTranslation()
        local = (world - Mo.getTranslation()) @ Mo.getRotation()
        if _inside_by_parity(local[:: max(1, len(local) // 50)], vertices, triangles).any():
            return True
    return False


def test_the_whole_motion_is_sampled_at_1_khz(baseline):
    _, result = baseline
    assert result.rate_hz >= 1000 and result.samples == 3001
    assert len(result.per_pair) == 477
    assert 0.0 <= min(m.time_s for m in result.per_pair) and max(m.time_s for m in result.per_pair) <= 3.0


def test_the_shipped_baseline_touches_no_body_piece(baseline):
    """The shipped goal puts the hat on the head from behind-left with the hand clear of it; the
    quintic to its IK solution keeps every pair apart (it breaks joint 2's torque limit only)."""
    _, result = baseline
    assert result.minimum.distance_m > 0.005


@pytest.fixture(scope="module")
def previous_goal(talos):
    """A goal like the one talos_hat once had (the hand over the head's top), whose every IK
    solution puts the hand into the head: a collision the baseline is known to make."""
    from hatopt.problem.schema import SpatialGoal

    problem = load_problem(PROBLEM)
    goal = SpatialGoal(position_m=[0.0, 0.04, 1.64], rpy_deg=[-90.0, 0.0, -56.0])
    task = resolve(problem.model_copy(update={"goal": goal}))
    trajectory = plan_baseline(task, precheck(task)).trajectory
    return trajectory, talos[3].along(trajectory)


def test_baseline_ends_with_the_gripper_inside_the_head_as_coal_confirms(previous_goal, talos):
    trajectory, result = previous_goal
    gate = talos[3]
    worst = result.minimum
    assert worst.distance_m < -0.02 and worst.pair.links[1] == "head_2_link"
    assert worst.pair.links[0].startswith(HAND) and worst.time_s > 2.5
    inside = [m for m in result.per_pair if m.distance_m < 0]
    assert {m.pair.links[1] for m in inside} <= {"head_2_link", "rgbd_link"}  # the head and its camera
    for m in inside:
        assert _meshes_collide(gate, m.pair, trajectory.sample(np.array([m.time_s]))["q"][0]), m.label


def test_per_pair_minima_equal_coal_over_every_sample(talos):
    """A coarser gate (200 Hz) against coal's mesh distance at every one of its samples."""
    task, model, goal, gate = talos
    trajectory = plan_baseline(task, goal).trajectory
    result = gate.along(trajectory, rate_hz=200)
    times = np.linspace(0.0, trajectory.duration, result.samples)
    qs = trajectory.sample(times)["q"]
    apart = sorted((m for m in result.per_pair if m.distance_m > 0), key=lambda m: m.distance_m)
    chosen = apart[:12] + apart[12::40]
    g = gate.body.geometry.geometryObjects
    truth = np.full(len(chosen), np.inf)
    request = coal.DistanceRequest()
    for q in qs:
        tfs = _coal_placements(gate, q)
        for c, m in enumerate(chosen):
            p = m.pair
            d = coal.distance(g[p.first].geometry, tfs[p.first], g[p.second].geometry, tfs[p.second], request,
                              coal.DistanceResult())
            truth[c] = min(truth[c], d)
    found = np.array([m.distance_m for m in chosen])
    assert np.all(found >= truth - 1e-9)  # values of real samples
    assert np.all(found <= truth + 1e-5 + 0.01 * truth)  # the documented tolerance


def test_travel_bounds_every_vertexs_motion_relative_to_the_other_piece(baseline, talos):
    trajectory, _ = baseline
    gate = talos[3]
    times = np.linspace(0.0, trajectory.duration, 301)
    sampled = trajectory.sample(times)
    travel = gate._travel(times, sampled)
    data, geom_data = gate.model.createData(), gate.body.geometry.createData()
    placements = []
    for q in sampled["q"]:
        pin.updateGeometryPlacements(gate.model, data, gate.body.geometry, geom_data, q)
        placements.append([M.copy() for M in geom_data.oMg])
    g = gate.body.geometry.geometryObjects
    for pair in gate.body.pairs[::25]:
        C = travel(pair)
        # the bound is on the outer piece's points (the one further along the arm's chain) in the
        # inner one's frame; viewed the other way round, rotations far from the inner piece count
        first, second = pair.first, pair.second
        if g[second].parentJoint > g[first].parentJoint:
            first, second = second, first
        points = solid(g[first].geometry).points
        local = np.array([(points @ M[first].rotation.T + M[first].translation - M[second].translation)
                          @ M[second].rotation for M in placements])
        moved = np.linalg.norm(local - local[0], axis=2).max(axis=1)
        assert np.all(moved <= C - C[0] + 1e-12), pair.label


@pytest.mark.slow  # a Talos solve: minutes
def test_the_optimum_of_the_shipped_problem_keeps_every_body_pair_apart_on_the_meshes(talos):
    """The collocation plan with the body's capsules and joint ranges as constraints: the gate
    (coal on the meshes, 1 kHz) finds every one of the 477 pairs apart over the whole motion;
    the forearm and the wrist sensor, whose capsules overlap at rest, stay apart through the
    wrist joints' ranges (measured 3.4 mm at their closest)."""
    from hatopt.pipeline import plan

    task, model, goal, gate = talos
    trajectory = plan(task, goal, judge_baseline=False).result.trajectory
    result = gate.along(trajectory)
    assert len(result.per_pair) == 477 and result.minimum.distance_m > 0, result.minimum.label
    assert clearance_verdicts(result) == []


def test_raising_the_bounds_in_a_window_is_raising_them_everywhere():
    """The gate's search raises only a window of bounds (mesh_clearance.raise_bounds); on random
    travel (nondecreasing, with flat stretches) and bounds at or above the lowest candidate, the
    result equals raising every sample (the search then refines the same samples)."""
    from hatopt.body.mesh_clearance import raise_bounds

    rng = np.random.default_rng(7)
    for _ in range(300):
        n = int(rng.integers(2, 400))
        steps = rng.exponential(1e-3, n) * (rng.random(n) < 0.7)  # some samples do not move
        travel = np.cumsum(steps)
        lowest = rng.normal(0.05, 0.05)
        candidates = lowest + rng.exponential(0.02, n)
        candidates[rng.random(n) < 0.2] = np.inf  # known on the meshes
        candidates[rng.integers(n)] = lowest
        k = int(rng.integers(n))
        value = lowest + rng.normal(0.01, 0.03)
        everywhere = np.maximum(candidates, value - np.abs(travel - travel[k]))
        windowed = candidates.copy()
        raise_bounds(windowed, travel, k, value, lowest)
        assert np.array_equal(windowed, everywhere)
