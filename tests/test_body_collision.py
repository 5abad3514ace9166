"""The reduced collision geometry of a cut-out arm and its pairs, against coal and the URDF tree."""

from __future__ import annotations

import coal
import numpy as np
import pinocchio as pin
import pytest

from hatopt.body.collision import body_collision
from hatopt.model.robots import _example_robot, loaded_arm

TALOS_ARM = [f"arm_left_{i}_joint" for i in range(1, 8)]
G1_ARM = ["left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint", "left_elbow_joint",
          "left_wrist_roll_joint", "left_wrist_pitch_joint", "left_wrist_yaw_joint"]


@pytest.fixture(scope="module")
def talos():
    return body_collision("talos", TALOS_ARM, loaded_arm("talos", TALOS_ARM, "gripper_left_base_link"))


@pytest.fixture(scope="module")
def g1():
    return body_collision("g1", G1_ARM)


def _placements(body, q):
    data, geom_data = body.model.createData(), body.geometry.createData()
    pin.updateGeometryPlacements(body.model, data, body.geometry, geom_data, np.asarray(q, float))
    return [coal.Transform3s(M.rotation, M.translation) for M in geom_data.oMg]


def _collide(body, a, b, tfs) -> bool:
    g = body.geometry.geometryObjects
    return coal.collide(g[a].geometry, tfs[a], g[b].geometry, tfs[b], coal.CollisionRequest(), coal.CollisionResult())


def test_talos_pieces_are_the_full_robots_tagged_by_the_joint_that_carries_them(talos):
    full = _example_robot("talos").collision_model
    assert talos.geometry.ngeoms == full.ngeoms == 52
    assert talos.model.existFrame("gripper")  # loaded_arm's model, with its extra frames, is accepted
    moving = {g.name for g, m in zip(talos.geometry.geometryObjects, talos.moving) if m}
    # the 7 arm links, the wrist's two sensor cylinders and the 8 gripper pieces (its joint is locked)
    assert len(moving) == 17 and {"arm_left_1_link_0", "gripper_left_motor_double_link_0"} <= moving
    assert "arm_right_7_link_0" not in moving and "head_2_link_0" not in moving


def test_adjacent_pairs_are_excluded_by_the_urdf_tree(talos):
    names = {p.names for p in talos.pairs}
    for i in range(1, 7):  # parent/child links of the arm
        assert (f"arm_left_{i}_link_0", f"arm_left_{i + 1}_link_0") not in names
    assert ("arm_left_1_link_0", "torso_2_link_0") not in names  # the shoulder on the torso it is mounted on
    assert ("arm_left_6_link_0", "gripper_left_base_link_0") not in names  # the gripper rides on link 7
    assert ("arm_left_1_link_0", "head_1_link_0") in names  # not adjacent: kept
    assert all(talos.moving[p.first] for p in talos.pairs)
    assert len(talos.pairs) == len(talos.geometry.collisionPairs)


def test_pairs_touching_at_rest_are_reported_and_do_touch(talos, g1):
    tfs = _placements(talos, talos.q_ref)
    assert [p.label for p in talos.in_contact] == ["arm_left_5_link vs arm_left_7_link"]  # the wrist's meshes
    assert all(_collide(talos, p.first, p.second, tfs) for p in talos.in_contact)
    assert g1.in_contact == []


def test_reference_pose_is_collision_free_for_the_pairs_kept(talos, g1):
    for body in (talos, g1):
        data, geom_data = body.model.createData(), body.geometry.createData()
        assert not pin.computeCollisions(body.model, data, body.geometry, geom_data, body.q_ref, False)
        tfs = _placements(body, body.q_ref)
        assert not any(_collide(body, p.first, p.second, tfs) for p in body.pairs)
        assert min(p.rest_distance for p in body.pairs) > 0


def test_out_of_reach_pairs_stay_apart_at_random_configurations(talos):
    rng = np.random.default_rng(3)
    index = {g.name: i for i, g in enumerate(talos.geometry.geometryObjects)}
    pairs = [(index[a], index[b]) for a, b in talos.out_of_reach]
    lo, hi = talos.model.lowerPositionLimit, talos.model.upperPositionLimit
    request = coal.DistanceRequest()
    g = talos.geometry.geometryObjects
    worst = np.inf
    for q in rng.uniform(lo, hi, (25, talos.model.nq)):
        tfs = _placements(talos, q)
        for a, b in pairs[::3]:
            worst = min(worst, coal.distance(g[a].geometry, tfs[a], g[b].geometry, tfs[b], request,
                                             coal.DistanceResult()))
    assert worst > 0.05  # the reach bound keeps them at least reach_slack_m apart


def test_a_model_that_is_not_the_cut_out_arm_is_refused():
    with pytest.raises(ValueError, match="not the arm cut out"):
        body_collision("talos", TALOS_ARM, loaded_arm("talos", TALOS_ARM[:6], "arm_left_6_link"))
