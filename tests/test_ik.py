"""Closed-form planar IK, checked against Pinocchio forward kinematics."""

from __future__ import annotations

import math

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from hatopt.planners.ik import (
    IKSolution,
    JointLimitError,
    UnreachableGoalError,
    planar_ik,
    reach_annulus,
    select_branch,
)
from hatopt.model.robots import planar_arm, tutorial_arm

TOL = 1e-9


def fk_pose(model, q):
    """(x, y, phi) of the gripper by Pinocchio FK."""
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    oMf = data.oMf[model.getFrameId("gripper")]
    R = oMf.rotation
    return oMf.translation[0], oMf.translation[1], math.atan2(R[1, 0], R[0, 0])


def wrapped(a):
    return (a + math.pi) % (2 * math.pi) - math.pi


def assert_reproduces(model, sol, x, y, phi=None):
    fx, fy, fphi = fk_pose(model, sol.q)
    assert math.hypot(fx - x, fy - y) <= TOL
    if phi is not None:
        assert abs(wrapped(fphi - phi)) <= TOL
    assert np.all(sol.q >= model.lowerPositionLimit) and np.all(sol.q <= model.upperPositionLimit)


def contains_mod_2pi(solutions, q, tol=1e-7):
    return any(np.max(np.abs([wrapped(d) for d in s.q - q])) <= tol for s in solutions)


TUTORIAL_3R = tutorial_arm("3r")
OTHER_3R = planar_arm(
    [0.5, 0.35, 0.15],
    lower=[0.0, -2.5, -1.0],
    upper=[2 * math.pi, 2.5, 4.0],
)
TUTORIAL_2R = tutorial_arm("2r")


def random_q(model, rng):
    return rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)


@pytest.mark.parametrize("model", [TUTORIAL_3R, OTHER_3R], ids=["tutorial-3r", "other-3r"])
def test_random_3r_poses_round_trip(model):
    rng = np.random.default_rng(1)
    for _ in range(300):
        q = random_q(model, rng)
        x, y, phi = fk_pose(model, q)
        sols = planar_ik(model, (x, y), phi)
        assert 1 <= len(sols) <= 2
        assert len({s.branch for s in sols}) == len(sols)
        for s in sols:
            assert_reproduces(model, s, x, y, phi)
        assert contains_mod_2pi(sols, q)
        # the original's branch is the one named by the sign of q2
        want = "elbow-up" if math.sin(q[1]) < 0 else "elbow-down"
        assert any(s.branch == want and abs(wrapped(s.q[1] - q[1])) < 1e-7 for s in sols)


def test_random_2r_positions_round_trip():
    rng = np.random.default_rng(2)
    for _ in range(300):
        q = random_q(TUTORIAL_2R, rng)
        x, y, _ = fk_pose(TUTORIAL_2R, q)
        sols = planar_ik(TUTORIAL_2R, (x, y))
        assert len(sols) == 2
        for s in sols:
            assert_reproduces(TUTORIAL_2R, s, x, y)
        assert contains_mod_2pi(sols, q)


def test_joint_limits_shift_by_2pi():
    # OTHER_3R's joint 1 lives in [0, 2 pi]: a goal below the x axis needs q1 > pi
    q = np.array([4.0, 1.0, 0.5])
    x, y, phi = fk_pose(OTHER_3R, q)
    sols = planar_ik(OTHER_3R, (x, y), phi)
    down = select_branch(sols, q, "elbow-down")
    np.testing.assert_allclose(down.q, q, atol=1e-9)  # 4.0, not 4.0 - 2 pi
    assert all(0.0 <= s.q[0] <= 2 * math.pi for s in sols)


def test_hat_goal_both_branches():
    """The tutorial's brim goal, hand-computed: wrist (0.1, 0.5), cos q2 = 0.01 / 0.24."""
    sols = planar_ik(TUTORIAL_3R, (0.0, 0.5), math.pi)
    assert [s.branch for s in sols] == ["elbow-up", "elbow-down"]
    q2 = math.acos(0.01 / 0.24)  # 1.5291175...
    assert q2 == pytest.approx(1.5291175943723188, abs=1e-12)
    gamma = math.atan2(0.3 * math.sin(q2), 0.4 + 0.3 * math.cos(q2))
    base = math.atan2(0.5, 0.1)
    up, down = sols
    np.testing.assert_allclose(up.q, [base + gamma, -q2, math.pi - base - gamma + q2], atol=1e-12)
    np.testing.assert_allclose(down.q, [base - gamma, q2, math.pi - base + gamma - q2], atol=1e-12)
    np.testing.assert_allclose(up.q, [2.00178384, -1.52911759, 2.66892641], atol=1e-8)
    np.testing.assert_allclose(down.q, [0.7450177, 1.52911759, 0.86745736], atol=1e-8)
    # elbow-up: elbow to the left of the shoulder->wrist line (above it, the wrist is in front)
    for s, side in ((up, 1), (down, -1)):
        elbow = 0.4 * np.array([math.cos(s.q[0]), math.sin(s.q[0])])
        cross = 0.1 * elbow[1] - 0.5 * elbow[0]
        assert np.sign(cross) == side
        assert_reproduces(TUTORIAL_3R, s, 0.0, 0.5, math.pi)


def test_elbow_up_is_above_the_line_in_front():
    # wrist straight ahead at (0.5, 0): elbow-up has its elbow at y > 0
    sols = planar_ik(TUTORIAL_2R, (0.5, 0.0))
    up = select_branch(sols, [0, 0], "elbow-up")
    down = select_branch(sols, [0, 0], "elbow-down")
    assert up.q[1] < 0 < down.q[1]
    assert 0.4 * math.sin(up.q[0]) > 0 > 0.4 * math.sin(down.q[0])
    # 0.5 m with 0.4/0.3 links: a right angle at the elbow
    np.testing.assert_allclose(abs(up.q[1]), math.pi / 2, atol=1e-12)
    np.testing.assert_allclose(up.q[0], math.atan2(0.3, 0.4), atol=1e-12)


def test_straight_elbow_gives_one_solution():
    sols = planar_ik(TUTORIAL_3R, (0.8, 0.0), 0.0)
    assert len(sols) == 1 and sols[0].branch == "elbow-straight"
    np.testing.assert_allclose(sols[0].q, [0.0, 0.0, 0.0], atol=1e-12)
    # a straight arm produced by FK (with rounding) also gives a single solution
    q = np.array([0.7, 0.0, -0.4])
    x, y, phi = fk_pose(TUTORIAL_3R, q)
    sols = planar_ik(TUTORIAL_3R, (x, y), phi)
    assert len(sols) == 1
    assert_reproduces(TUTORIAL_3R, sols[0], x, y, phi)
    np.testing.assert_allclose(sols[0].q, q, atol=1e-6)
    # either branch name accepts it
    assert select_branch(sols, q, "elbow-up") is sols[0]
    assert select_branch(sols, q, "elbow-down") is sols[0]


def test_folded_elbow_gives_one_solution():
    q = np.array([0.3, math.pi, 0.0])  # wrist on the inner circle, r = 0.1
    x, y, phi = fk_pose(TUTORIAL_3R, q)
    sols = planar_ik(TUTORIAL_3R, (x, y), phi)
    assert len(sols) == 1 and sols[0].branch == "elbow-folded"
    assert_reproduces(TUTORIAL_3R, sols[0], x, y, phi)


def test_reach_annulus():
    assert reach_annulus(TUTORIAL_3R) == pytest.approx((0.1, 0.7), abs=1e-15)
    assert reach_annulus(OTHER_3R) == pytest.approx((0.15, 0.85), abs=1e-15)


def test_unreachable_too_far():
    # wrist = (0.9 + 0.1, 0.5): |w| = sqrt(1.25) = 1.1180, 0.7 reachable -> 0.4180 m outside
    with pytest.raises(UnreachableGoalError) as err:
        planar_ik(TUTORIAL_3R, (0.9, 0.5), math.pi)
    assert err.value.distance_m == pytest.approx(math.sqrt(1.25) - 0.7, abs=1e-12)
    assert err.value.distance_m == pytest.approx(0.41803398874989, abs=1e-12)
    msg = str(err.value)
    assert "0.418 m outside" in msg and "(1.00, 0.50)" in msg and "1.118 m" in msg and "0.100–0.700 m" in msg
    assert isinstance(err.value, ValueError)


def test_unreachable_too_close():
    # wrist = (0.15 - 0.1, 0) is 0.05 m from the shoulder; the links cannot fold nearer than 0.1 m
    with pytest.raises(UnreachableGoalError) as err:
        planar_ik(TUTORIAL_3R, (0.15, 0.0), 0.0)
    assert err.value.distance_m == pytest.approx(0.05, abs=1e-12)
    # 2R: the goal itself is the wrist point
    with pytest.raises(UnreachableGoalError) as err:
        planar_ik(TUTORIAL_2R, (0.03, 0.04))
    assert err.value.distance_m == pytest.approx(0.1 - 0.05, abs=1e-12)
    assert "0.050 m from the shoulder" in str(err.value)


def test_just_beyond_the_boundary():
    with pytest.raises(UnreachableGoalError) as err:
        planar_ik(TUTORIAL_2R, (0.7 + 1e-6, 0.0))
    assert err.value.distance_m == pytest.approx(1e-6, rel=1e-6)
    # and on it (within rounding): one straight solution
    assert len(planar_ik(TUTORIAL_2R, (0.7, 0.0))) == 1


def test_every_branch_outside_limits():
    model = tutorial_arm("3r", lower=[-3.0, -0.5, -3.0], upper=[3.0, 0.5, 3.0])
    with pytest.raises(JointLimitError) as err:
        planar_ik(model, (0.0, 0.5), math.pi)  # needs |q2| = 1.529
    msg = str(err.value)
    assert "elbow-up: joint 2 = -1.53 rad below its lower limit -0.50 rad by 1.03 rad" in msg
    assert "elbow-down: joint 2 = 1.53 rad above its upper limit 0.50 rad by 1.03 rad" in msg
    assert [(b, j) for b, j, *_ in err.value.violations] == [("elbow-up", 2), ("elbow-down", 2)]
    assert err.value.violations[1][4] == pytest.approx(1.5291175943723188 - 0.5, abs=1e-12)


def test_joint_limit_at_zero_is_enforced():
    # a limit equal to 0.0 must still count (regression: 0.0 is falsy)
    model = tutorial_arm("2r", lower=[-math.pi, 0.0], upper=[math.pi, 0.0 + 0.2])
    with pytest.raises(JointLimitError) as err:
        planar_ik(model, (0.5, 0.0))
    assert "joint 2" in str(err.value)


def test_one_branch_outside_limits_returns_the_other():
    model = tutorial_arm("3r", upper=[math.pi, 0.0, math.pi])  # q2 <= 0: elbow-up only
    sols = planar_ik(model, (0.0, 0.5), math.pi)
    assert [s.branch for s in sols] == ["elbow-up"]
    np.testing.assert_allclose(sols[0].q, [2.00178384, -1.52911759, 2.66892641], atol=1e-8)
    # joint 3 limited so the elbow-up's q3 = 2.67 is out of reach
    model = tutorial_arm("3r", lower=[-math.pi, -math.pi, -2.0], upper=[math.pi, math.pi, 2.0])
    sols = planar_ik(model, (0.0, 0.5), math.pi)
    assert [s.branch for s in sols] == ["elbow-down"]
    with pytest.raises(ValueError, match=r"no elbow-up solution.*\['elbow-down'\]"):
        select_branch(sols, [0, 0, 0], "elbow-up")


def test_select_branch_closest():
    sols = planar_ik(TUTORIAL_3R, (0.0, 0.5), math.pi)
    up, down = sols
    assert select_branch(sols, [0.7, 1.5, 0.9]).branch == "elbow-down"
    assert select_branch(sols, [2.0, -1.5, 2.7]).branch == "elbow-up"
    # from rest (q = 0): |down| = 1.909 < |up| = 3.670
    assert np.linalg.norm(down.q) == pytest.approx(1.9094, abs=1e-4)
    assert np.linalg.norm(up.q) == pytest.approx(3.6699, abs=1e-4)
    assert select_branch(sols, np.zeros(3)) is down
    assert select_branch(sols, np.zeros(3), "elbow-up") is up


def test_select_branch_errors():
    sols = planar_ik(TUTORIAL_3R, (0.0, 0.5), math.pi)
    with pytest.raises(ValueError, match="unknown rule"):
        select_branch(sols, np.zeros(3), "elbow-sideways")
    with pytest.raises(ValueError, match="2 joints"):
        select_branch(sols, np.zeros(2))
    with pytest.raises(ValueError, match="no IK solutions"):
        select_branch([], np.zeros(3))
    only_down = [IKSolution(q=sols[1].q, branch="elbow-down")]
    with pytest.raises(ValueError, match=r"available: \['elbow-down'\]"):
        select_branch(only_down, np.zeros(3), "elbow-up")


def test_bad_inputs():
    with pytest.raises(ValueError, match="angle=None"):
        planar_ik(TUTORIAL_2R, (0.5, 0.0), 0.0)
    with pytest.raises(ValueError, match="needs a finite goal angle"):
        planar_ik(TUTORIAL_3R, (0.5, 0.0))
    with pytest.raises(ValueError, match="finite"):
        planar_ik(TUTORIAL_3R, (float("nan"), 0.0), 0.0)
    with pytest.raises(ValueError, match="2 or 3 joints"):
        planar_ik(planar_arm([0.3, 0.3, 0.2, 0.1]), (0.5, 0.0), 0.0)
    with pytest.raises(ValueError, match="no frame"):
        planar_ik(TUTORIAL_3R, (0.5, 0.0), 0.0, frame="hand")
    # a 3-vector position in the plane is fine, out of it is not
    assert len(planar_ik(TUTORIAL_3R, (0.5, 0.1, 0.0), 0.0)) == 2
    with pytest.raises(ValueError, match="plane"):
        planar_ik(TUTORIAL_3R, (0.5, 0.1, 0.2), 0.0)


def test_non_planar_model_rejected():
    model = pin.Model()
    j1 = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "joint1")
    j2 = model.addJoint(j1, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.4, 0, 0])), "joint2")
    model.addFrame(pin.Frame("gripper", j2, pin.SE3(np.eye(3), np.array([0.3, 0, 0])), pin.FrameType.OP_FRAME))
    with pytest.raises(ValueError, match="planar"):
        planar_ik(model, (0.5, 0.0))
    # planar, but the shoulder is not at the origin
    model = tutorial_arm("2r")
    model.jointPlacements[1] = pin.SE3(np.eye(3), np.array([0.0, 1.0, 0.0]))
    with pytest.raises(ValueError, match="joint 1 at the origin"):
        planar_ik(model, (0.5, 0.0))


ARMS = {
    "tutorial-3r": TUTORIAL_3R,
    "other-3r": OTHER_3R,
    "tutorial-2r": TUTORIAL_2R,
}


@st.composite
def arm_and_q(draw):
    name = draw(st.sampled_from(sorted(ARMS)))
    model = ARMS[name]
    q = [
        draw(st.floats(float(lo), float(hi), allow_nan=False, allow_infinity=False))
        for lo, hi in zip(model.lowerPositionLimit, model.upperPositionLimit)
    ]
    return model, np.array(q)


@settings(max_examples=200, deadline=None)
@given(arm_and_q())
def test_property_fk_ik_round_trip(case):
    model, q = case
    x, y, phi = fk_pose(model, q)
    goal_angle = phi if model.nq == 3 else None
    sols = planar_ik(model, (x, y), goal_angle)
    assert sols
    for s in sols:
        assert_reproduces(model, s, x, y, goal_angle)
    # near a straight/folded elbow the two branches merge (|q2| < ~1.5e-6 rad snaps to 0)
    assert contains_mod_2pi(sols, q, tol=1e-5)
