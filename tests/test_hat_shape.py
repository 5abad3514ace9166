"""The hat as a shape, its mass properties, the resting pose on a head, the descent, and the
contact the clearance gate allows (issue #12, planar part)."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
import yaml

from conftest import ROOT, solved
from hatopt.checks.verify import clearance_violations
from hatopt.placement import resting_pose
from hatopt.problem import Hat, ProblemError, parse_problem
from hatopt.problem.hat import HatSection, shell_mass_properties
from hatopt.problem.obstacles import Box, Circle
from hatopt.task import resolve
from hatopt.trajectory import QuinticTrajectory

HEAD_FILE = ROOT / "problems" / "hat_3r_head.yaml"
BODY_PROBLEMS = ["hat_3r", "hat_3r_min_time", "hat_3r_weak_shoulder", "hat_3r_head"]


def _text(**changes) -> str:
    data = yaml.safe_load(HEAD_FILE.read_text())
    for dotted, value in changes.items():
        target = data
        *path, last = dotted.split(".")
        for part in path:
            target = target[part]
        if value is None:
            del target[last]
        else:
            target[last] = value
    return yaml.safe_dump(data, sort_keys=False)


# ----------------------------------------------------------------------------- shape and mass


def _numerical_shell(section: HatSection, density: float, n: int = 400):
    """Mass, COM and inertia about the COM of the thin shells by midpoint quadrature over each
    surface, summed point by point in 3-D (no closed form used)."""
    R, w = section.brim_radius, section.wall
    a, top = section.crown_radius + w / 2, section.crown_height - w / 2
    theta = (np.arange(n) + 0.5) * 2 * np.pi / n
    points, areas = [], []

    def ring(radius, u, dr, d_area):
        for t in theta:
            points.append((radius * math.cos(t), u, radius * math.sin(t)))
            areas.append(d_area)

    for r in a + (np.arange(n) + 0.5) * (R - a) / n:  # brim annulus
        ring(r, 0.0, None, r * (R - a) / n * 2 * np.pi / n)
    for u in (np.arange(n) + 0.5) * top / n:  # crown wall
        ring(a, u, None, a * top / n * 2 * np.pi / n)
    for r in (np.arange(n) + 0.5) * a / n:  # crown top
        ring(r, top, None, r * a / n * 2 * np.pi / n)
    p, dA = np.array(points), np.array(areas) * density
    # hat frame (x, u, z) -> gripper frame: axis at x = R, up = -y
    g = np.column_stack([R + p[:, 0], -p[:, 1], p[:, 2]])
    mass = dA.sum()
    com = (g * dA[:, None]).sum(0) / mass
    d = g - com
    inertia = np.einsum("k,kij->ij", dA, (d**2).sum(1)[:, None, None] * np.eye(3) - d[:, :, None] * d[:, None, :])
    return mass, com, inertia


def test_shell_mass_properties_match_a_numerical_integration_of_the_surfaces():
    section = Hat(brim={"radius_m": 0.15, "thickness_m": 0.01},
                  crown={"radius_m": 0.075, "height_m": 0.1, "wall_m": 0.005}).section()
    mass, com, inertia = shell_mass_properties(section, 1.6)
    m_num, c_num, i_num = _numerical_shell(section, 1.6)
    assert mass == pytest.approx(m_num, rel=1e-4)
    np.testing.assert_allclose(com, c_num, atol=1e-6)
    np.testing.assert_allclose(inertia, i_num, rtol=1e-3, atol=1e-9)
    # and by hand: the brim alone is an annulus, m (R^2 + a^2) / 2 about the axis
    a = 0.0775
    assert math.pi * 1.6 * (0.15**2 - a**2) * (0.15**2 + a**2) / 2 < inertia[1, 1]


def test_derived_mass_goes_into_the_model():
    problem = parse_problem(HEAD_FILE.read_text(), "hat_3r_head.yaml")
    mass, com, inertia = problem.hat.mass_properties()
    assert 0.15 < mass < 0.25 and com[0] == pytest.approx(0.15) and com[1] < 0  # the crown is on -y
    model = problem.build_model()
    hat = [i for i, name in enumerate(model.names) if name]  # the payload is merged into the last link
    assert model.inertias[len(hat) - 1].mass > mass


def test_older_flat_keys_are_a_solid_crown_and_the_two_spellings_do_not_mix():
    old = Hat(brim_width_m=0.3, crown_width_m=0.16, crown_height_m=0.1).section()
    assert (old.brim_radius, old.outer_half_width, old.crown_height, old.hollow) == (0.15, 0.08, 0.1, False)
    assert [p.name for p in old.parts()] == ["brim", "crown"]
    hollow = Hat(crown={"radius_m": 0.075, "height_m": 0.1}).section()
    assert hollow.hollow and len(hollow.parts()) == 8
    with pytest.raises(ProblemError, match=r"hat\.brim_width_m \(line \d+\): the brim is given twice"):
        parse_problem(_text(**{"hat.brim_width_m": 0.3}), "x.yaml")
    with pytest.raises(ProblemError, match=r"hat\.mass_kg.*areal_density_kg_m2"):
        parse_problem(_text(**{"hat.mass_kg": 0.2}), "x.yaml")
    with pytest.raises(ProblemError, match=r"hat\.crown\.radius_m.*does not fit on a brim"):
        parse_problem(_text(**{"hat.crown": {"radius_m": 0.15, "height_m": 0.1}}), "x.yaml")
    with pytest.raises(ProblemError, match=r"hat\.mass_kg.*null"):
        parse_problem(_text(**{"hat.areal_density_kg_m2": None}).replace("hat:\n", "hat:\n  mass_kg: null\n"),
                      "x.yaml")


# ----------------------------------------------------------------------------- resting pose


SECTION = HatSection(brim_radius=0.15, brim_thickness=0.01, crown_radius=0.075, crown_height=0.1, wall=0.005)


def test_resting_pose_on_a_circle_by_hand():
    rest = resting_pose(SECTION, "head", Circle(center_m=(-0.15, 0.445), radius_m=0.09))
    # the opening's edges (x = -0.15 +- 0.075) on the circle: y = 0.445 + sqrt(0.09^2 - 0.075^2)
    assert rest.opening_y_m == pytest.approx(0.445 + math.sqrt(0.09**2 - 0.075**2), abs=1e-12)
    assert rest.opening_y_m == pytest.approx(0.494749, abs=1e-6)
    assert rest.axis_x_m == -0.15 and rest.gripper_orientation_deg == 180
    # the gripper: the brim's edge 0.15 m from the axis, on the brim's mid-plane 5 mm above the opening
    assert rest.gripper_position_m == pytest.approx((0.0, rest.opening_y_m + 0.005))
    assert rest.depth_m == pytest.approx(0.535 - rest.opening_y_m)
    # a crown too shallow for that: the inside of its top rests on the head's top
    shallow = HatSection(0.15, 0.01, 0.075, 0.03, 0.005)  # inside height 0.03 - 0.005 + 0.005
    rest = resting_pose(shallow, "head", Circle(center_m=(0.0, 0.0), radius_m=0.09))
    assert rest.opening_y_m == pytest.approx(0.09 - 0.03) and "top" in rest.contact
    # an opening wider than the head falls until the top touches
    rest = resting_pose(SECTION, "head", Circle(center_m=(0.0, 0.0), radius_m=0.06))
    assert rest.opening_y_m == pytest.approx(0.06 - 0.1)


def test_resting_pose_on_a_box_by_hand():
    narrow = resting_pose(SECTION, "head", Box(center_m=(0.0, 0.4), size_m=(0.2, 0.1)))
    assert narrow.opening_y_m == pytest.approx(0.45)  # wider than the opening: on its top
    wide = resting_pose(SECTION, "head", Box(center_m=(0.0, 0.4), size_m=(0.12, 0.1)))
    assert wide.opening_y_m == pytest.approx(0.45 - 0.1)  # over it, the crown's top on the box


def test_place_on_errors_name_the_field():
    with pytest.raises(ProblemError, match=r"goal\.place_on \(line \d+\): names no obstacle.*did you mean 'head'"):
        parse_problem(_text(**{"goal.place_on": "haed"}), "x.yaml")
    solid = _text(**{"hat.crown": None, "hat.brim": None, "hat.areal_density_kg_m2": None})
    with pytest.raises(ProblemError, match=r"goal\.place_on.*solid crown"):
        parse_problem(solid, "x.yaml")


@pytest.mark.solves("hat_3r_head")
def test_the_report_carries_the_computed_resting_pose():
    run = solved(HEAD_FILE)
    from hatopt.outputs.report import build_report

    report = build_report(run.problem, "x", {})
    assert report["resting"]["opening_y_m"] == pytest.approx(0.494749, abs=1e-6)


# ----------------------------------------------------------------------------- descent and contact


def _axis_points(model, section, qs):
    """The crown's axis point at the opening, from Pinocchio's forward kinematics, by hand."""
    data = model.createData()
    fid = model.getFrameId("gripper")
    out = []
    for q in qs:
        pin.framesForwardKinematics(model, data, q)
        M = data.oMf[fid]
        out.append(M.translation[:2] + M.rotation[:2, :2] @ np.array([section.axis_x, section.brim_thickness / 2]))
    return np.array(out)


@pytest.mark.solves("hat_3r_head")
def test_the_optimum_descends_along_the_crowns_axis_and_rests_on_the_head():
    run = solved(HEAD_FILE)
    assert run.verdict.feasible, run.verdict.violations
    traj, section = run.result.trajectory, run.problem.hat_section()
    t = np.linspace(0.0, traj.duration, 4001)
    points = _axis_points(run.model, section, traj.sample(t)["q"])
    rest = resolve(run.problem).placement
    height = points[:, 1] - rest.opening_y_m
    start = np.flatnonzero(height >= 0.05)[-1]  # the last 5 cm of the approach
    assert np.max(np.abs(points[start:, 0] - (-0.15))) <= 0.002
    assert points[-1] == pytest.approx([-0.15, rest.opening_y_m], abs=1e-6)
    placement = run.verdict.placement
    assert abs(placement["crown_inside_distance_m"]) < 1e-6 and placement["descent"]["max_lateral_m"] <= 0.002


@pytest.mark.solves("hat_3r_head")
def test_the_gate_allows_the_crowns_inside_on_the_head_and_flags_brim_and_arm_contacts():
    run = solved(HEAD_FILE)
    task = run.task
    q_rest = run.result.trajectory.sample([run.result.trajectory.duration])["q"][0]
    at_rest = QuinticTrajectory(task.model, q_rest, q_rest, 0.1)  # held on the head: contact, no violation
    _, violations = clearance_violations(task, at_rest)
    assert violations == []
    # the same pose 3 mm lower: the crown's inside presses 1.7 mm into the head (its outside stays clear)
    lower = task.problem.goal.resting.gripper_position_m
    from hatopt.planners.ik import planar_ik

    q_low = min((s.q for s in planar_ik(task.model, (lower[0], lower[1] - 0.003), math.pi)),
                key=lambda q: np.linalg.norm(q - q_rest))
    _, violations = clearance_violations(task, QuinticTrajectory(task.model, q_low, q_low, 0.1))
    assert violations and all("crown_inside" in v and "deeper than the 1 mm" in v for v in violations)
    # the baseline sweeps the brim and the crown's outside through the head
    assert any(v.startswith("clearance: brim_far/head") for v in run.baseline_verdict.violations)
    assert any(v.startswith("clearance: crown_wall") for v in run.baseline_verdict.violations)
    # hat_3r's old optimum: shoulder at -120 deg, the elbow in the torso
    q_torso = np.radians([-120.0, 0.0, 0.0])
    _, violations = clearance_violations(task, QuinticTrajectory(task.model, q_torso, q_torso, 0.1))
    assert any(v.startswith("clearance: link1/torso") for v in violations)


def _point_box_distance(points, box: Box):
    (cx, cy), (w, h) = box.center_m, box.size_m
    d = np.abs(points - [cx, cy]) - [w / 2, h / 2]
    return np.hypot(*np.maximum(d, 0).T) + np.minimum(d.max(1), 0)


@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.slow] if n in ("hat_3r_min_time",
                                                                                 "hat_3r_weak_shoulder") else [])
                                  for n in BODY_PROBLEMS])  # the slow ones: `pytest -m slow`
def test_the_shipped_planar_plans_clear_the_torso(name):
    """Both plans, checked without coal: points every 2 mm along the links (capsules) and on the
    hat's parts' outlines, every 1 ms, against the torso box."""
    run = solved(ROOT / "problems" / f"{name}.yaml")
    scene, section = run.problem.scene, run.problem.hat_section()
    torso = scene.obstacles["torso"]
    model, data = run.model, run.model.createData()
    for traj, must in ((run.result.trajectory, True), (run.baseline.trajectory, False)):
        t = np.linspace(0.0, traj.duration, int(traj.duration * 1000) + 1) + traj.knots[0]
        worst = math.inf
        for q in traj.sample(t)["q"]:
            pin.framesForwardKinematics(model, data, q)
            joints = [data.oMi[j].translation[:2] for j in range(1, model.njoints)]
            grip = data.oMf[model.getFrameId("gripper")]
            ends = joints + [grip.translation[:2]]
            s = np.linspace(0, 1, 200)[:, None]
            link_points = np.vstack([a + s * (b - a) for a, b in zip(ends[:-1], ends[1:])])
            worst = min(worst, _point_box_distance(link_points, torso).min() - scene.link_radius_m)
            for part in section.parts():
                c = part.corners()
                outline = np.vstack([a + s * (b - a) for a, b in zip(c, np.roll(c, -1, 0))])
                world = grip.translation[:2] + outline @ grip.rotation[:2, :2].T
                worst = min(worst, _point_box_distance(world, torso).min())
        if must:
            assert worst >= scene.margin_m - 1e-4, (name, worst)
            assert run.verdict.feasible, run.verdict.violations
