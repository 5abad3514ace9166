"""Clearance: coal against hand-computed distances, the smooth bound against coal, closest approach in time."""

from __future__ import annotations

import math
import time

import casadi
import numpy as np
import pytest
from pydantic import ValidationError

from hatopt.checks.geometry import (
    CoalScene,
    clearance_constraints,
    clearance_function,
    coal_clearance,
    interior_samples,
    min_clearance_along,
    moving_bodies,
    pair_of,
    sd_exact,
    sd_lower_bound,
    smooth_pair_clearance,
)
from hatopt.planners.ik import planar_ik
from hatopt.problem.obstacles import Box, Capsule, Circle, Scene
from hatopt.problem import Hat
from hatopt.model.robots import Payload, tutorial_arm
from hatopt.model.symbolic import SymbolicModel
from hatopt.trajectory import QuinticTrajectory

HAT = Hat()  # brim 0.3 m, crown 0.16 x 0.1 m
RHO = 0.025  # default link radius
HEAD = Circle(center_m=(-0.15, 0.38), radius_m=0.09)  # top at 0.47: 2.5 cm under the brim at the goal
TORSO = Box(center_m=(-0.2, -0.25), size_m=(0.24, 0.5))  # x -0.32..-0.08, y -0.5..0
BODY = Scene(obstacles={"head": HEAD, "torso": TORSO})


@pytest.fixture(scope="module")
def arm():
    return tutorial_arm("3r", payload=Payload(0.2, (0.15, -0.03, 0.0), np.diag([2e-4, 8e-4, 8e-4])))


def _pairs(arm, scene, q):
    checker = CoalScene(arm, scene, HAT)
    return dict(zip(checker.pairs, checker.distances(q)))


# ----------------------------------------------------------------------------- schema


def test_scene_schema_refuses_unknown_keys_and_reads_tagged_shapes():
    scene = Scene.model_validate({"obstacles": {"head": {"type": "circle", "center_m": [0, 1], "radius_m": 0.1},
                                                "bar": {"type": "capsule", "a_m": [0, 0], "b_m": [1, 0],
                                                        "radius_m": 0.02}}})
    assert isinstance(scene.obstacles["head"], Circle) and isinstance(scene.obstacles["bar"], Capsule)
    assert (scene.margin_m, scene.link_radius_m, scene.brim_thickness_m) == (0.02, 0.025, None)
    assert HAT.section(scene.brim_thickness_m).brim_thickness == 0.01
    bad = [
        {"obstacles": {"head": {"type": "circle", "center_m": [0, 1], "radius_m": 0.1, "colour": "red"}}},
        {"obstacles": {"head": {"type": "circle", "center_m": [0, 1], "radius_m": 0.0}}},
        {"obstacles": {"head": {"type": "sphere", "center_m": [0, 1], "radius_m": 0.1}}},
        {"obstacles": {"box": {"type": "box", "center_m": [0, 1], "size_m": [0.1, -1]}}},
        {"obstacles": {"a/b": {"type": "circle", "center_m": [0, 1], "radius_m": 0.1}}},
        {"margin_m": -0.01},
        {"margin": 0.01},
    ]
    for data in bad:
        with pytest.raises(ValidationError):
            Scene.model_validate(data)


# ----------------------------------------------------------------------------- (a) coal = hand computation


def test_coal_matches_hand_computed_distances_with_the_arm_straight_along_x(arm):
    # q = 0: links on [0, 0.4], [0.4, 0.7], [0.7, 0.8] of the x axis; brim x 0.8..1.1, y -0.005..0.005;
    # crown x 0.87..1.03, y -0.1..0 (the gripper's -y side)
    q = np.zeros(3)
    scene = Scene(obstacles={
        "ball": Circle(center_m=(0.5, 0.3), radius_m=0.1),
        "block": Box(center_m=(0.95, -0.3), size_m=(0.2, 0.2)),  # top face y = -0.2 under the crown
        "diamond": Box(center_m=(0.5, -0.3), size_m=(0.1, 0.1), angle_deg=45),  # top vertex y = -0.3 + 0.05 sqrt 2
        "bar": Capsule(a_m=(0.2, 0.2), b_m=(0.6, 0.2), radius_m=0.03),
    })
    d = _pairs(arm, scene, q)
    expected = {
        "link1/ball": math.hypot(0.1, 0.3) - 0.1 - RHO,  # nearest point: link 1's tip (0.4, 0)
        "link2/ball": 0.3 - 0.1 - RHO,
        "link3/ball": math.hypot(0.2, 0.3) - 0.1 - RHO,
        "brim/ball": math.hypot(0.3, 0.295) - 0.1,  # the brim's corner (0.8, 0.005)
        "crown/ball": math.hypot(0.37, 0.3) - 0.1,  # the crown's corner (0.87, 0)
        "crown/block": 0.1,
        "brim/block": 0.195,
        "link3/block": math.hypot(0.05, 0.2) - RHO,  # block corner (0.85, -0.2) to link 3's tip
        "link2/diamond": 0.3 - 0.05 * math.sqrt(2) - RHO,
        "link1/bar": 0.2 - 0.03 - RHO,
        "link2/bar": 0.2 - 0.03 - RHO,
    }
    for pair, value in expected.items():
        assert d[pair] == pytest.approx(value, abs=1e-6), pair
    assert coal_clearance(arm, scene, HAT, q) == (pytest.approx(0.1, abs=1e-6), "crown/block")


def test_crown_is_on_the_gripper_minus_y_side(arm):
    # arm straight up: gripper at (0, 0.8), its x axis = world +y, its -y axis = world +x, so the
    # crown spans x 0..0.1, y 0.87..1.03 and a ball to the right faces its side
    q = np.array([math.pi / 2, 0.0, 0.0])
    scene = Scene(obstacles={"ball": Circle(center_m=(0.3, 0.95), radius_m=0.1)})
    d = _pairs(arm, scene, q)
    assert d["crown/ball"] == pytest.approx(0.1, abs=1e-6)
    assert d["brim/ball"] == pytest.approx(0.3 - 0.005 - 0.1, abs=1e-6)


def test_hat_on_the_head_at_the_goal(arm):
    # the goal (gripper at (0, 0.5), brim pointing -x): brim underside 0.495 over the head's top 0.47;
    # the crown (y 0.5..0.6 above the brim) is 0.12 - 0.09 above the head
    for solution in planar_ik(arm, (0.0, 0.5), math.pi):
        d = _pairs(arm, BODY, solution.q)
        assert d["brim/head"] == pytest.approx(0.025, abs=1e-6)
        assert d["crown/head"] == pytest.approx(0.03, abs=1e-6)
        smooth = smooth_pair_clearance(arm, BODY, HAT, solution.q)
        assert 0 <= d["brim/head"] - smooth["brim/head"] < 1e-6  # exact where the hat rests


# ----------------------------------------------------------------------------- (b) smooth bound vs coal

RANDOM_SCENE = Scene(obstacles={
    "head": HEAD,
    "torso": TORSO,
    "tilted": Box(center_m=(0.35, 0.3), size_m=(0.12, 0.2), angle_deg=30),
    "pole": Capsule(a_m=(0.5, -0.4), b_m=(0.7, -0.1), radius_m=0.03),
})


def test_smooth_bound_is_a_tight_lower_bound_of_coal_and_g_nonnegative_implies_the_margin(arm):
    scene, m = RANDOM_SCENE, RANDOM_SCENE.margin_m
    rng = np.random.default_rng(7)
    qs = rng.uniform(-math.pi, math.pi, (400, 3))
    checker = CoalScene(arm, scene, HAT)
    coal_d = np.array([checker.distances(q) for q in qs])  # (400, pairs)
    smooth = smooth_pair_clearance(arm, scene, HAT, qs)
    f, names = clearance_function(arm, scene, HAT)
    g = np.asarray(f.map(len(qs))(qs.T))  # (rows, 400)
    apart_total = 0
    for k, pair in enumerate(checker.pairs):
        d, s = coal_d[:, k], smooth[pair]
        circle = isinstance(scene.obstacles[pair.split("/")[1]], Circle)
        checked = np.ones_like(d, bool) if circle else d >= 0  # a circle's bound holds in penetration too
        assert np.all(s[checked] <= d[checked] + 1e-6), pair
        apart = d >= 0
        apart_total += apart.sum()
        assert np.all(d[apart] - s[apart] <= 1e-4), pair  # conservative by < 0.1 mm
    assert apart_total > 2000
    # the guarantee, on the actual rows of g: any configuration closer than the margin has a g < 0
    for name in scene.obstacles:
        rows = [i for i, n in enumerate(names) if pair_of(n).endswith("/" + name)]
        cols = [k for k, p in enumerate(checker.pairs) if p.endswith("/" + name)]
        too_close = coal_d[:, cols].min(axis=1) < m - 1e-9
        assert too_close.sum() > 20 and (~too_close).sum() > 20
        assert np.all(g[rows][:, too_close].min(axis=0) < 0), name


def test_sd_lower_bound_of_a_point_to_rounded_boxes():
    rng = np.random.default_rng(3)
    for hx, hy, rho in [(0.0, 0.0, 0.09), (0.2, 0.0, 0.025), (0.15, 0.005, 0.0), (0.08, 0.05, 0.0), (0.1, 0.03, 0.02)]:
        pts = rng.uniform(-0.4, 0.4, (2000, 2))
        x, y = casadi.SX.sym("x"), casadi.SX.sym("y")
        f = casadi.Function("f", [x, y], [sd_lower_bound(x, y, hx, hy, rho)]).map(len(pts))
        low = np.asarray(f(pts[:, 0], pts[:, 1])).ravel()
        exact = sd_exact(pts, hx, hy, rho)
        assert np.all(low <= exact + 1e-12)
        outside = exact + rho >= 0.01  # 1 cm or more from the core
        assert np.all(exact[outside] - low[outside] < 2e-6)  # ~1.5 eps^2 / d
        assert np.all(exact - low < 1e-4)  # anywhere, inside included


def test_interior_samples_cover_their_body():
    rng = np.random.default_rng(0)
    margin = 0.02
    for hx, hy, rho in [(0.2, 0.0, RHO), (0.15, 0.005, 0.0), (0.08, 0.05, 0.0)]:
        samples = interior_samples(hx, hy, rho, margin)
        discs = [((x, y), d + margin) for x, y, d in samples]
        if hy > 0:
            discs += [((sx * hx, sy * hy), margin) for sx in (-1, 1) for sy in (-1, 1)]
        pts = rng.uniform([-hx - rho, -hy - rho], [hx + rho, hy + rho], (20000, 2))
        pts = pts[sd_exact(pts, hx, hy, rho) <= 0]
        gap = np.min([np.hypot(*(pts - c).T) - r for c, r in discs], axis=0)
        assert gap.max() <= 0


def test_constraint_count_and_symbolic_inputs(arm):
    _, names = clearance_function(arm, BODY, HAT)
    assert len(names) == 54  # 5 against the head, 49 against the torso (3 links + brim + crown)
    assert sum(pair_of(n) == "brim/head" for n in names) == 1
    sym = SymbolicModel(arm)
    for kind in (casadi.SX, casadi.MX):
        g, _ = clearance_constraints(arm, sym, BODY, HAT, kind.sym("q", 3))
        assert isinstance(g, kind) and g.shape == (54, 1)
    g_num, _ = clearance_constraints(arm, sym, BODY, HAT, np.zeros(3))
    assert isinstance(g_num, casadi.DM)
    assert len(moving_bodies(arm, BODY, None)) == 3  # hat=None: the links only


def test_a_fixed_point_too_close_is_refused(arm):
    scene = Scene(obstacles={"torso": Box(center_m=(-0.2, -0.25), size_m=(0.36, 0.46))})  # corner (-0.02, -0.02)
    with pytest.raises(ValueError, match="never moves"):
        clearance_function(arm, scene, HAT)


def test_ipopt_pushes_random_configurations_out_to_the_margin(arm):
    sym = SymbolicModel(arm)
    q, target = casadi.SX.sym("q", 3), casadi.SX.sym("t", 3)
    g, _ = clearance_constraints(arm, sym, RANDOM_SCENE, HAT, q)
    solver = casadi.nlpsol("project", "ipopt", {"x": q, "p": target, "f": casadi.sumsqr(q - target), "g": g},
                           {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": False})
    checker = CoalScene(arm, RANDOM_SCENE, HAT)
    rng = np.random.default_rng(11)
    starts = rng.uniform(-math.pi, math.pi, (15, 3))
    assert sum(checker.clearance(s)[0] < 0 for s in starts) >= 10  # most start in collision
    solved = 0
    for start in starts:
        sol = solver(x0=start, p=start, lbg=0, ubg=np.inf)
        if solver.stats()["success"]:  # a link deep through a box can trap it (local infeasibility)
            solved += 1
            assert checker.clearance(np.asarray(sol["x"]).ravel())[0] >= RANDOM_SCENE.margin_m - 1e-6
    assert solved >= 13


# ----------------------------------------------------------------------------- (c) penetration


def test_penetration_is_negative_and_equals_the_planar_depth(arm):
    q = np.zeros(3)
    scene = Scene(obstacles={
        "ball": Circle(center_m=(0.2, 0.05), radius_m=0.05),  # 0.05 from link 1's axis: depth 0.025
        "slab": Box(center_m=(0.2, 0.0), size_m=(0.1, 0.3)),  # link 1 runs through it: depth 0.15 + rho
        "brick": Box(center_m=(0.95, -0.08), size_m=(0.04, 0.04)),  # inside the crown, on its bottom face
    })
    d = _pairs(arm, scene, q)
    assert d["link1/ball"] == pytest.approx(-0.025, abs=1e-6)
    assert d["link1/slab"] == pytest.approx(-(0.15 + RHO), abs=1e-6)
    # the brick (x 0.93..0.97, y -0.1..-0.06) sits in the crown (x 0.87..1.03, y -0.1..0): it leaves
    # through the crown's bottom face by moving down 0.04
    assert d["crown/brick"] == pytest.approx(-0.04, abs=1e-6)
    assert coal_clearance(arm, scene, HAT, q) == (pytest.approx(-0.175, abs=1e-6), "link1/slab")
    f, names = clearance_function(arm, scene, HAT)
    g = np.asarray(f(q)).ravel()
    for pair in ("link1/ball", "link1/slab", "crown/brick"):
        assert min(g[i] for i, n in enumerate(names) if pair_of(n) == pair) < -scene.margin_m


# ----------------------------------------------------------------------------- (d) along a trajectory


def test_min_clearance_along_finds_the_closest_approach(arm):
    # joint 1 sweeps 0 -> 90 deg with the arm straight; the farthest points, the brim's tip corners
    # (radius sqrt(1.1^2 + 0.005^2), angles +-alpha off the arm), pass a ball at radius 1.3 on the
    # 45 deg ray when theta(t) = 45 deg -+ alpha, i.e. just before and after t = T/2
    ball = Circle(center_m=(1.3 * math.cos(math.pi / 4), 1.3 * math.sin(math.pi / 4)), radius_m=0.05)
    scene = Scene(obstacles={"ball": ball})
    T = 2.0
    traj = QuinticTrajectory(arm, np.zeros(3), np.array([math.pi / 2, 0.0, 0.0]), T)
    start = time.perf_counter()
    out = min_clearance_along(arm, scene, HAT, traj, rate_hz=1000.0)
    elapsed = time.perf_counter() - start
    tip = math.hypot(1.1, 0.005)
    assert out["min_clearance_m"] == pytest.approx(1.3 - tip - 0.05, abs=2e-6)
    assert out["pair"] == "brim/ball"
    alpha = math.atan2(0.005, 1.1)
    s = np.linspace(0.45, 0.55, 100001)
    blend = 10 * s**3 - 15 * s**4 + 6 * s**5
    predicted = [T * s[np.argmin(abs(blend * math.pi / 2 - (math.pi / 4 + sign * alpha)))] for sign in (-1, 1)]
    assert min(abs(out["time_s"] - t) for t in predicted) <= 0.6e-3  # within the 1 ms sampling
    assert out["samples"] >= 2001
    assert set(out["per_pair_m"]) == {f"{b}/ball" for b in ("link1", "link2", "link3", "brim", "crown")}
    assert elapsed < 2.0  # 2 s at 1 kHz x 5 pairs


def test_min_clearance_along_a_hat_placing_motion_is_at_the_goal(arm):
    # arm hanging down to the goal on the elbow-down branch: the hat comes down onto the head last
    goal = next(s.q for s in planar_ik(arm, (0.0, 0.5), math.pi) if s.q[1] > 0)
    traj = QuinticTrajectory(arm, np.radians([-90.0, 0.0, 0.0]), goal, 2.0)
    start = time.perf_counter()
    out = min_clearance_along(arm, BODY, HAT, traj)
    elapsed = time.perf_counter() - start
    assert out["pair"] == "brim/head" and out["time_s"] == pytest.approx(2.0)
    assert out["min_clearance_m"] == pytest.approx(0.025, abs=1e-6)
    assert elapsed < 2.0  # 10 pairs
