"""Capsule proxies: they contain every collision mesh, and their smooth distance is a lower bound
of coal's distance between the meshes, close to the exact capsule distance."""

from __future__ import annotations

import casadi
import coal
import numpy as np
import pinocchio as pin
import pytest

from hatopt.body.capsules import Capsule, capsule_distance, fit_capsule, segment_pair_distances, smooth_distance
from hatopt.body.collision import body_collision
from hatopt.body.meshes import is_mesh, mesh_arrays
from hatopt.body.proxies import clearance_function, fit_proxies

TALOS_ARM = [f"arm_left_{i}_joint" for i in range(1, 8)]
G1_ARM = ["left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint", "left_elbow_joint",
          "left_wrist_roll_joint", "left_wrist_pitch_joint", "left_wrist_yaw_joint"]


@pytest.fixture(scope="module", params=["talos", "g1"])
def fitted(request):
    joints = TALOS_ARM if request.param == "talos" else G1_ARM
    return fit_proxies(body_collision(request.param, joints))


def _surface_points(shape) -> tuple[np.ndarray, np.ndarray | None]:
    """Vertices and triangles of a mesh; for a primitive, dense points of its surface (coal's own
    dimensions, not the fit's enclosing points)."""
    if is_mesh(shape):
        return mesh_arrays(shape)
    rng = np.random.default_rng(0)
    if isinstance(shape, coal.Box):
        return rng.uniform(-1, 1, (4000, 3)) * np.asarray(shape.halfSide), None
    if isinstance(shape, coal.Cylinder):
        angle = rng.uniform(0, 2 * np.pi, 4000)
        z = rng.uniform(-shape.halfLength, shape.halfLength, 4000)
        rim = np.column_stack([shape.radius * np.cos(angle), shape.radius * np.sin(angle), z])
        return rim, None
    if isinstance(shape, coal.Sphere):
        d = rng.normal(size=(4000, 3))
        return shape.radius * d / np.linalg.norm(d, axis=1, keepdims=True), None
    raise NotImplementedError(type(shape).__name__)


def _segment_distance(points, c: Capsule):
    d = c.b - c.a
    L2 = float(d @ d)
    t = np.zeros(len(points)) if L2 == 0 else np.clip((points - c.a) @ d / L2, 0, 1)
    return np.linalg.norm(points - (c.a + t[:, None] * d), axis=1)


def test_every_mesh_vertex_and_surface_point_is_inside_its_bodys_capsules(fitted):
    """World placements from Pinocchio (oMg for the pieces, oMi for the capsules' joints) at a
    random configuration: every vertex, and random points on every triangle, in some capsule."""
    body = fitted.collision
    rng = np.random.default_rng(1)
    q = rng.uniform(body.model.lowerPositionLimit, body.model.upperPositionLimit)
    data, geom_data = body.model.createData(), body.geometry.createData()
    pin.updateGeometryPlacements(body.model, data, body.geometry, geom_data, q)
    world = fitted.placed(q)
    checked = 0
    for fit in fitted.bodies.values():
        capsules = [world[i] for i in fit.proxies]
        for name in fit.pieces:
            index = body.geometry.getGeometryId(name)
            M = geom_data.oMg[index]
            points, triangles = _surface_points(body.geometry.geometryObjects[index].geometry)
            if triangles is not None:  # 3 random points per triangle
                w = rng.dirichlet(np.ones(3), (len(triangles), 3))
                points = np.concatenate([points, np.einsum("tkv,tvd->tkd", w, points[triangles]).reshape(-1, 3)])
            points = points @ M.rotation.T + M.translation
            inside = np.any([_segment_distance(points, c) <= c.radius + 1e-9 for c in capsules], axis=0)
            assert inside.all(), f"{name}: {np.sum(~inside)} of {len(points)} points outside"
            checked += len(points)
    assert checked > (40000 if body.robot == "talos" else 250000)


def test_fit_capsule_contains_random_balls_and_is_tight_for_a_capsule_shaped_cloud():
    for seed in range(150):  # clouds of every shape, flat ones (qhull's degenerate case) included
        rng = np.random.default_rng(seed)
        centres = rng.normal(size=(60, 3)) * rng.uniform(0.005, 0.3, 3)
        if seed % 3 == 0:
            centres[:, 2] = 0.01
        radii = rng.uniform(0, 0.01, 60) if seed % 2 else np.zeros(60)
        c = fit_capsule(centres, radii)
        assert np.all(_segment_distance(centres, c) + radii <= c.radius), seed
    rng = np.random.default_rng(2)
    # points on a known capsule (axis along y, length 0.3, radius 0.05): the fit finds its volume
    d = rng.normal(size=(3000, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    axis = rng.uniform(0, 0.3, 3000)
    surface = np.column_stack([0.05 * d[:, 0], axis, 0.05 * d[:, 2]])
    surface[:, 1] += 0.05 * d[:, 1] * ((axis < 0.02) | (axis > 0.28))
    truth = Capsule(np.zeros(3), np.array([0, 0.3, 0]), 0.05)
    assert fit_capsule(surface).volume == pytest.approx(truth.volume, rel=0.03)


def test_smooth_distance_is_below_coals_capsule_distance_and_close_when_apart():
    rng = np.random.default_rng(4)
    gaps = []
    for k in range(1500):
        c1 = Capsule(rng.normal(size=3) * 0.15, rng.normal(size=3) * 0.15, 0.05)  # links of ~0.2 m
        a = rng.normal(size=3) * 0.15
        c2 = Capsule(a, a.copy(), 0.04) if k % 4 == 0 else Capsule(a, rng.normal(size=3) * 0.15, 0.03)
        if k % 5 == 0:  # parallel, side by side: many closest pairs
            c2 = Capsule(c1.a + [0.1, 0.05, 0.0], c1.b + [0.1, 0.05, 0.0], 0.03)
        exact = capsule_distance(c1, c2)
        smooth = smooth_distance(c1.a, c1.b, c1.radius, c2.a, c2.b, c2.radius, False, c2.length == 0)
        assert smooth <= exact + 1e-12
        if exact > 0:
            gaps.append(exact - smooth)
    assert np.median(gaps) < 1.5e-4 and max(gaps) < 5e-4


def test_segment_pair_distances_are_coals_capsule_distances():
    """The vectorised distances (the pairs overlapping at rest are found with them) against coal
    one pair at a time: crossing, parallel, collinear and point-like segments included."""
    rng = np.random.default_rng(11)
    first, second = [], []
    for k in range(600):
        c1 = Capsule(rng.normal(size=3) * 0.15, rng.normal(size=3) * 0.15, 0.05)
        a = rng.normal(size=3) * 0.15
        c2 = Capsule(a, rng.normal(size=3) * 0.15, 0.03)
        if k % 4 == 0:
            c2 = Capsule(a, a.copy(), 0.04)  # a sphere
        if k % 5 == 0:  # parallel, side by side or in line
            c2 = Capsule(c1.a + [0.1, 0.05, 0.0] if k % 10 else 2.5 * c1.b - 1.5 * c1.a,
                         c1.b + [0.1, 0.05, 0.0] if k % 10 else 3.5 * c1.b - 2.5 * c1.a, 0.03)
        if k % 7 == 0:
            c1 = Capsule(c1.a, c1.a.copy(), 0.02)  # a sphere on the first side
        first.append(c1)
        second.append(c2)
    ends = [np.array([getattr(c, end) for c in side]) for side in (first, second) for end in ("a", "b")]
    radii = np.array([c.radius for c in first]) + np.array([c.radius for c in second])
    ours = segment_pair_distances(*ends) - radii
    reference = np.array([capsule_distance(c1, c2) for c1, c2 in zip(first, second)])
    assert (ours < 0).sum() > 50 and (ours > 0.05).sum() > 50  # overlapping and apart both checked
    np.testing.assert_allclose(ours, reference, rtol=0, atol=1e-9)


def test_clearance_function_is_below_coals_mesh_distance_at_random_configurations(fitted):
    """Per body pair of the collision pairs: the smallest smooth capsule distance over the
    capsules of the two bodies <= coal's distance between any two of their meshes."""
    body = fitted.collision
    f, names = clearance_function(fitted)
    assert f.size1_out(0) == len(names) == len(fitted.pairs) + 2 * len(fitted.joint_ranges)
    assert len(set(names)) == len(names)
    body_of = {name: fit for fit in fitted.bodies.values() for name in fit.pieces}
    rng = np.random.default_rng(5)
    geometry = body.geometry.geometryObjects
    request = coal.DistanceRequest()
    gaps, checked = [], 0
    for q in rng.uniform(body.model.lowerPositionLimit, body.model.upperPositionLimit, (12, body.model.nq)):
        rows = np.asarray(f(q)).ravel()[:len(fitted.pairs)]
        exact = fitted.exact(q)
        assert np.all(rows <= exact + 1e-12)
        gaps += list((exact - rows)[exact > 0.01])
        world = fitted.placed(q)
        data, geom_data = body.model.createData(), body.geometry.createData()
        pin.updateGeometryPlacements(body.model, data, body.geometry, geom_data, q)
        for p in body.pairs[::2]:
            A, B = body_of[p.names[0]], body_of[p.names[1]]
            smooth = min(smooth_distance(world[a].a, world[a].b, world[a].radius, world[b].a, world[b].b,
                                         world[b].radius, world[a].length == 0, world[b].length == 0)
                         for a in A.proxies for b in B.proxies)
            tfs = [coal.Transform3s(geom_data.oMg[i].rotation, geom_data.oMg[i].translation)
                   for i in (p.first, p.second)]
            mesh = coal.distance(geometry[p.first].geometry, tfs[0], geometry[p.second].geometry, tfs[1], request,
                                 coal.DistanceResult())
            assert smooth <= max(mesh, 0.0) + 1e-9, p.label
            checked += 1
    assert checked > 100
    assert np.median(gaps) < 1e-4 and max(gaps) < 1e-3  # close to the exact capsule distance


def test_clearance_function_is_smooth_where_it_matters(fitted):
    f, _ = clearance_function(fitted)
    q = casadi.SX.sym("q", fitted.collision.model.nq)
    jac = casadi.Function("jacobian_d", [q], [casadi.jacobian(f(q), q)])
    hess = casadi.Function("hessian_d", [q], [casadi.hessian(casadi.sum1(f(q)), q)[0]])
    rng = np.random.default_rng(6)
    for x in rng.uniform(fitted.collision.model.lowerPositionLimit, fitted.collision.model.upperPositionLimit,
                         (5, fitted.collision.model.nq)):
        assert np.all(np.isfinite(np.asarray(jac(x)))) and np.all(np.isfinite(np.asarray(hess(x))))


def test_capsule_pairs_overlapping_at_rest_are_left_out_and_the_rest_are_apart(fitted):
    rest = fitted.exact(fitted.collision.q_ref)
    assert np.all(rest > 0) and np.allclose(rest, fitted.rest_distance)
    assert all(d <= 0 for _, d in fitted.overlapping_at_rest)


def test_joint_ranges_keep_the_pairs_the_capsules_leave_uncovered_apart(fitted):
    """Talos's forearm and wrist sensor (whose capsules overlap at rest) are kept apart by the two
    wrist joints' box, its elbow pair by the elbow's range: coal on the meshes at random
    configurations within the ranges (every other joint anywhere) finds them apart; the reference
    pose is inside every range, and the rows are the ranges' two sides."""
    body = fitted.collision
    if body.robot == "talos":
        assert {"arm_left_6_joint", "arm_left_7_joint", "arm_left_4_joint"} <= {r.name for r in fitted.joint_ranges}
        assert any("wrist_left_ft_link" in pair for r in fitted.joint_ranges for pair in r.pairs)
        assert fitted.uncovered == ["arm_left_2_link vs torso_2_link"]  # moving/fixed: the gate's alone
    lower, upper = body.model.lowerPositionLimit.copy(), body.model.upperPositionLimit.copy()
    for r in fitted.joint_ranges:
        assert r.lower <= body.q_ref[r.joint] <= r.upper
        lower[r.joint], upper[r.joint] = r.lower, r.upper
    labels = {pair for r in fitted.joint_ranges for pair in r.pairs}
    pairs = [p for p in body.pairs if p.label in labels]
    geometry, request = body.geometry.geometryObjects, coal.DistanceRequest()
    data, geom_data = body.model.createData(), body.geometry.createData()
    rng = np.random.default_rng(8)
    closest = np.inf
    for q in rng.uniform(lower, upper, (150, body.model.nq)):
        pin.updateGeometryPlacements(body.model, data, body.geometry, geom_data, q)
        for p in pairs:
            tfs = [coal.Transform3s(geom_data.oMg[i].rotation, geom_data.oMg[i].translation) for i in (p.first, p.second)]
            closest = min(closest, coal.distance(geometry[p.first].geometry, tfs[0], geometry[p.second].geometry, tfs[1],
                                                 request, coal.DistanceResult()))
    assert closest > 0 or not pairs
    f, names = clearance_function(fitted)
    q = body.q_ref.copy()
    rows = np.asarray(f(q)).ravel()[len(fitted.pairs):]
    expected = [v for r in fitted.joint_ranges for v in (q[r.joint] - r.lower, r.upper - q[r.joint])]
    np.testing.assert_allclose(rows, expected)
    assert all(n.startswith("range:") for n in names[len(fitted.pairs):])


def test_capsule_fits_read_back_from_the_cache_are_the_fits(tmp_path, monkeypatch):
    """G1's arm: fitted into an empty cache, read back, and refitted over a damaged file: the same
    capsules to the bit (the fit is cached by its inputs and code, JSON keeps every float)."""
    monkeypatch.setenv("HATOPT_CACHE_DIR", str(tmp_path))
    collision = body_collision("g1", G1_ARM)

    def capsules():
        return [(p.name, p.capsule.a.tobytes(), p.capsule.b.tobytes(), p.capsule.radius)
                for p in fit_proxies(collision).proxies]

    fitted_now = capsules()
    files = sorted(tmp_path.glob("capsules_*.json"))
    assert len(files) >= len({name.split(".")[0] for name, *_ in fitted_now}) - 2  # one per body (the hat's not)
    import hatopt.body.proxies as proxies

    fit = proxies._capsules_for
    monkeypatch.setattr(proxies, "_capsules_for", lambda *args: pytest.fail("refitted with the fits in the cache"))
    assert capsules() == fitted_now
    monkeypatch.setattr(proxies, "_capsules_for", fit)
    files[0].write_text("{not json")
    assert capsules() == fitted_now
