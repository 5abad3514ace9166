"""The hat in 3-D (``body.hat_shape``): its revolved meshes are the section's solids, and the
optimiser's capsules contain them."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hatopt.body.capsules import segment_distance
from hatopt.body.hat_shape import hat_capsules, hat_meshes, rings, to_gripper
from hatopt.body.meshes import enclosed_volume, is_closed
from hatopt.problem.hat import Hat

HAT = Hat(brim={"radius_m": 0.23, "thickness_m": 0.01}, crown={"radius_m": 0.09, "height_m": 0.12, "wall_m": 0.005})


def random_points(ring, n, rng):
    """Uniform points of the solid of revolution ``ring`` (axis frame)."""
    rho = np.sqrt(rng.uniform(ring.r0**2, ring.r1**2, n))
    phi = rng.uniform(0, 2 * np.pi, n)
    return np.column_stack([rho * np.cos(phi), rho * np.sin(phi), rng.uniform(ring.u0, ring.u1, n)])


def test_meshes_are_closed_and_hold_the_volume_of_revolution():
    section = HAT.section()
    sides = 64
    polygon = sides / 2 * math.sin(2 * math.pi / sides) / math.pi  # inscribed polygon's area / circle's
    for ring, (name, _, vertices, triangles) in zip(rings(section), hat_meshes(section, sides)):
        assert name == "hat/" + ring.name and is_closed(vertices, triangles)
        exact = math.pi * (ring.r1**2 - ring.r0**2) * (ring.u1 - ring.u0) * polygon
        assert enclosed_volume(vertices, triangles) == pytest.approx(exact, rel=1e-9)  # outward normals: positive


def test_pieces_sit_where_the_section_says():
    """The crown's axis is x = brim radius in the gripper frame, the crown on -y, the brim's far edge
    at x = 2 R; the pieces together are the section's parts revolved (same extents)."""
    section = HAT.section()
    all_vertices = np.concatenate([v for _, _, v, _ in hat_meshes(section)])
    assert all_vertices[:, 0].min() == pytest.approx(0.0, abs=1e-12)
    assert all_vertices[:, 0].max() == pytest.approx(2 * 0.23)
    assert all_vertices[:, 1].min() == pytest.approx(-0.12) and all_vertices[:, 1].max() == pytest.approx(0.005)
    for part in section.parts():  # every planar part's centre lies in a 3-D piece at the same (x, y)
        x, y = part.centre
        rho, u = abs(x - section.axis_x), -y
        assert any(r.r0 - 1e-12 <= rho <= r.r1 + 1e-12 and r.u0 - 1e-12 <= u <= r.u1 + 1e-12 for r in rings(section))


def test_capsules_contain_every_point_of_the_hat():
    section = HAT.section()
    capsules = hat_capsules(section)
    rng = np.random.default_rng(3)
    by_ring = {r.name: r for r in rings(section)}
    for body, names in (("hat/brim", ["brim"]), ("hat/crown", ["crown_wall", "crown_top", "crown_inside",
                                                                "crown_inside_top"])):
        caps = capsules[body]
        for name in names:
            points = to_gripper(section, random_points(by_ring[name], 20000, rng))
            inside = np.zeros(len(points), bool)
            for c in caps:
                inside |= segment_distance(points, c.a, c.b) <= c.radius + 1e-12
            assert inside.all(), (body, name)
        # and the mesh vertices (the gate's hat) too
        for piece, _, vertices, _ in hat_meshes(section):
            if piece.removeprefix("hat/") in names:
                inside = np.zeros(len(vertices), bool)
                for c in caps:
                    inside |= segment_distance(vertices, c.a, c.b) <= c.radius + 1e-12
                assert inside.all()
    radii = sorted({round(c.radius, 6) for c in capsules["hat/brim"]})
    assert max(radii) < 0.05  # thin enough to pass beside a shoulder, not one fat ring


# ----------------------------------------------------------------------------- on Talos's body

TALOS_ARM = [f"arm_left_{i}_joint" for i in range(1, 8)]
ON_TALOS = Hat(brim={"radius_m": 0.2, "thickness_m": 0.01}, crown={"radius_m": 0.10, "height_m": 0.12, "wall_m": 0.005})


@pytest.fixture(scope="module")
def talos_with_hat():
    import pinocchio as pin

    from hatopt.body.collision import body_collision
    from hatopt.model.robots import loaded_arm

    grasp = pin.SE3(pin.rpy.rpyToMatrix(0, np.pi / 2, 0), np.array([0, 0, -0.135]))
    model = loaded_arm("talos", TALOS_ARM, "gripper_left_base_link", None, grasp)
    return body_collision("talos", TALOS_ARM, model, hat=ON_TALOS.section(), target="head_2_link")


def test_the_hat_pairs_with_the_body_and_only_its_inside_may_touch_the_head(talos_with_hat):
    body = talos_with_hat
    names = [body.geometry.geometryObjects[i].name for i in body.hat]
    assert names == ["hat/brim", "hat/crown_wall", "hat/crown_top", "hat/crown_inside", "hat/crown_inside_top"]
    hat_pairs = [p for p in body.pairs if p.first in body.hat]
    partners = {p.links[1] for p in hat_pairs}
    assert {"head_2_link", "torso_2_link", "arm_left_4_link", "arm_right_1_link"} <= partners
    assert not partners & {"arm_left_7_link", "gripper_left_fingertip_1_link"}  # the hand holding it
    assert all(p.second not in body.hat for p in body.pairs)  # the hat's piece always first
    allowed = {(p.names[0], p.links[1]) for p in body.pairs if p.required_m < 0}
    assert allowed == {("hat/crown_inside", "head_2_link"), ("hat/crown_inside_top", "head_2_link")}
    # the hand's distances to the hat, measured by coal directly: the brim sits between open fingertips
    piece, hand, d = min(body.in_hand, key=lambda item: item[2])
    assert piece == "hat/brim" and hand.startswith("gripper_left_fingertip") and 0.03 < d < 0.05


ON_G1 = Hat(brim={"radius_m": 0.12, "thickness_m": 0.008}, crown={"radius_m": 0.08, "height_m": 0.09, "wall_m": 0.004})
RESTING_CASES = [  # robot, head link, hat, grasp yaw, how deep the head reaches into the crown, first contact
    pytest.param("talos", "head_2_link", ON_TALOS, -15.0, (0.03, 0.08), "hat/crown_inside", id="talos"),
    pytest.param("g1", "head_link", ON_G1, -60.0, (0.08, 0.09), "hat/crown_inside_top", id="g1"),  # on its top
]


@pytest.mark.parametrize("robot_name, link, hat, yaw, depth, contact", RESTING_CASES)
def test_resting_height_is_where_the_crown_first_touches_the_head_mesh(robot_name, link, hat, yaw, depth, contact):
    """Independently of the bisection: at the computed height coal finds the crown's inside within
    0.02 mm of the head mesh and no piece of the hat inside it; 0.1 mm lower it collides; the axis
    passes through the highest vertex of the head's mesh, read here from example-robot-data.
    Talos's head fills the 0.10 m opening 55 mm below its top; G1's head is narrower than its
    0.08 m opening, so the crown's inner top rests on it."""
    import coal
    import example_robot_data
    import pinocchio as pin

    from hatopt.body.resting import resting_on

    rest = resting_on(hat.section(), robot_name, link, yaw)
    robot = example_robot_data.load(robot_name)
    geom = robot.collision_model
    index = [g.name for g in geom.geometryObjects].index(f"{link}_0")
    data, gdata = robot.model.createData(), geom.createData()
    pin.updateGeometryPlacements(robot.model, data, geom, gdata, robot.q0)
    M_head = gdata.oMg[index]
    vertices = np.asarray(geom.geometryObjects[index].geometry.vertices()) @ M_head.rotation.T + M_head.translation
    top = vertices[np.argmax(vertices[:, 2])]
    assert rest.axis_xy_m == pytest.approx(top[:2], abs=1e-9) and rest.head_top_z_m == pytest.approx(top[2])
    assert depth[0] < rest.depth_m < depth[1]  # the head reaches centimetres into the crown

    R = pin.rpy.rpyToMatrix(*np.radians(rest.gripper_rpy_deg))
    assert R[:, 1] == pytest.approx([0, 0, -1], abs=1e-12)  # the crown upright
    head = (geom.geometryObjects[index].geometry, coal.Transform3s(M_head.rotation, M_head.translation))

    def distances(dz):
        M = coal.Transform3s(R, np.asarray(rest.gripper_position_m) + [0, 0, dz])
        out = {}
        for name, mesh, _, _ in hat_meshes(hat.section()):
            result = coal.DistanceResult()
            out[name] = coal.distance(mesh, M, head[0], head[1], coal.DistanceRequest(), result)
        return out

    at_rest = distances(0.0)
    assert min(at_rest.values()) == pytest.approx(0.0, abs=2e-5)
    assert min(at_rest, key=at_rest.get) == rest.contact.split(",")[0] == contact
    lower = distances(-1e-4)
    assert min(lower.values()) <= 0.0


@pytest.mark.parametrize("name, expected", [("talos_hat", {"head_2_link", "rgbd_link"}), ("g1_hat", {"head_link"})])
def test_the_hat_leaves_only_the_head_it_goes_over_during_the_descent(name, expected):
    """Talos's head camera is fixed to the head and reaches within the hat capsules' reach below
    the crown's opening; G1 has no neck joint, so its torso and chest logo are fixed to the head
    too, but they stay far below: the hat's rows against them stay on throughout the motion."""
    from conftest import ROOT
    from hatopt.planners.descent import descent_heads, head_bodies
    from hatopt.problem import load_problem
    from hatopt.task import resolve

    folder = ROOT / "problems"
    task = resolve(load_problem(folder / f"{name}.yaml"))
    fixed = head_bodies(task.body, task.place_on)
    assert descent_heads(task) == expected
    assert (fixed - expected) == ({"torso_link", "logo_link"} if name == "g1_hat" else set())


def test_spatial_descent_rows_match_the_kinematics():
    """The 3-D descent rows at random configurations, against Pinocchio's frame placement."""
    import pinocchio as pin

    from hatopt.planners.descent import descent_rows
    from hatopt.problem import load_problem
    from hatopt.model.symbolic import SymbolicModel
    from hatopt.task import resolve
    from conftest import ROOT

    task = resolve(load_problem(ROOT / "problems" / "talos_hat.yaml"))
    function, names, lower, windows = descent_rows(task, SymbolicModel(task.model))
    assert len(names) == len(lower) == len(windows) == 10
    # the crown never below its resting height during the descent, up to the node before the goal
    assert names[9] == "descent/not below rest" and windows[9] == (windows[0][0], pytest.approx(1.0, abs=1e-5))
    times = np.linspace(0.0, 1.0, 121)
    from hatopt.planners.collocation import PathConstraint
    allowed = PathConstraint(function, names, np.array(lower), windows).allowed(times)[9]
    assert not allowed[-1] and allowed[-2] and allowed[times >= windows[0][0]][:-1].all()
    goal, rest, section = task.problem.goal, task.placement, task.problem.hat_section()
    data, fid = task.model.createData(), task.model.getFrameId("gripper")
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = rng.uniform(task.model.lowerPositionLimit, task.model.upperPositionLimit)
        rows = np.asarray(function(q)).ravel()
        pin.framesForwardKinematics(task.model, data, q)
        M = data.oMf[fid]
        point = M.act(np.array([section.axis_x, section.brim_thickness / 2, 0.0]))
        tol = (goal.lateral_tol_m - 5e-4) / math.sqrt(2)
        assert rows[0] == pytest.approx(tol - (point[0] - rest.axis_xy_m[0]))
        assert rows[3] == pytest.approx(tol + (point[1] - rest.axis_xy_m[1]))
        assert rows[5] == pytest.approx(math.sin(math.radians(1)) / math.sqrt(2) + M.rotation[0, 1])
        assert rows[8] == pytest.approx(point[2] - rest.opening_z_m - goal.descent_m - 1e-3)
        assert rows[9] == pytest.approx(point[2] - rest.opening_z_m)


def test_the_baseline_comes_in_sideways_and_presses_the_crown_into_the_head():
    """The quintic to the IK of Talos's resting pose, judged in 3-D (``checks.resting`` and the
    mesh gate with the hat): it ends resting (axis through the head's top, brim level, the crown's
    inside on the mesh) but comes in 50 mm off the head's axis and presses the crown's inside
    deeper than the 1 mm allowed: the collision the baseline is known to make."""
    from conftest import ROOT
    from hatopt.checks.diagnose import precheck
    from hatopt.checks.resting import check_placement
    from hatopt.checks.verify import body_clearance
    from hatopt.planners.baseline import plan_baseline
    from hatopt.problem import load_problem
    from hatopt.task import resolve

    task = resolve(load_problem(ROOT / "problems" / "talos_hat.yaml"))
    trajectory = plan_baseline(task, precheck(task)).trajectory
    figures, violations = check_placement(task, trajectory)
    assert figures["axis_offset_m"] < 1e-9 and figures["brim_tilt_deg"] < 1e-9
    assert 0 <= figures["crown_inside_distance_m"] < 1e-5  # resting on the mesh, at the computed height
    assert figures["descent"]["max_lateral_m"] == pytest.approx(0.0504, abs=5e-4)
    assert [v.split(":")[0] for v in violations] == ["descent"]
    _, pairs, checked, inside = body_clearance(task, trajectory)
    assert checked == 682 and pairs[0]["pair"] == "hat/crown_wall vs head_2_link"
    assert len(inside) == 1 and inside[0].startswith("clearance: hat/crown_inside vs head_2_link")
    assert "deeper than the 1 mm allowed" in inside[0]
