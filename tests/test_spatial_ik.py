"""Numerical spatial IK, checked against Pinocchio forward kinematics on 7-DOF arms (Talos, Panda)."""

from __future__ import annotations

import functools

import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest

from hatopt.planners.ik import JointLimitError, UnreachableGoalError, select_branch
from hatopt.planners.spatial_ik import _outside_limits, _Task, spatial_ik

TOL = 1e-8  # m and rad: what FK must confirm


@functools.cache
def talos_arm() -> tuple[pin.Model, str]:
    """The left arm of Talos: every joint but arm_left_1..7 (root_joint included) locked at q0."""
    r = erd.load("talos")
    keep = {f"arm_left_{i}_joint" for i in range(1, 8)}
    lock = [j for j in range(1, r.model.njoints) if r.model.names[j] not in keep]
    return pin.buildReducedModel(r.model, lock, r.q0), "gripper_left_base_link"


@functools.cache
def panda_arm() -> tuple[pin.Model, str]:
    """The Panda arm with both finger joints locked."""
    r = erd.load("panda")
    lock = [r.model.getJointId(n) for n in ("panda_finger_joint1", "panda_finger_joint2")]
    return pin.buildReducedModel(r.model, lock, r.q0), "panda_hand_tcp"


ARMS = {"talos": talos_arm, "panda": panda_arm}


def fk(model, frame, q) -> pin.SE3:
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.asarray(q, float))
    return data.oMf[model.getFrameId(frame)].copy()


def random_q(model, rng):
    return rng.uniform(model.lowerPositionLimit, model.upperPositionLimit)


def reachable_goals(model, frame, seed: int, count: int):
    """``count`` (goal pose, start) pairs: the pose by FK of a random configuration, another random start."""
    rng = np.random.default_rng(seed)
    for _ in range(count):
        yield fk(model, frame, random_q(model, rng)), random_q(model, rng)


def assert_solution(model, frame, q, position, rotation=None):
    """FK of ``q`` reaches the goal and ``q`` is within the joint limits."""
    assert q.shape == (model.nq,)
    assert np.all(q >= model.lowerPositionLimit - 1e-12) and np.all(q <= model.upperPositionLimit + 1e-12)
    pose = fk(model, frame, q)
    assert np.linalg.norm(pose.translation - position) < TOL
    if rotation is not None:
        assert np.linalg.norm(pin.log3(rotation.T @ pose.rotation)) < TOL


@pytest.mark.parametrize("arm", ARMS)
def test_reaches_random_poses(arm):
    model, frame = ARMS[arm]()
    for goal, q_start in reachable_goals(model, frame, seed=7, count=5):
        solutions = spatial_ik(model, frame, goal.translation, goal.rotation, q_start)
        assert solutions
        for s in solutions:
            assert_solution(model, frame, s.q, goal.translation, goal.rotation)
            assert s.branch.startswith("seed-")
        gaps = [np.max(np.abs(a.q - b.q)) for i, a in enumerate(solutions) for b in solutions[:i]]
        assert min(gaps, default=1.0) >= 1e-6  # distinct
        distances = [np.linalg.norm(s.q - q_start) for s in solutions]
        assert distances == sorted(distances)


@pytest.mark.parametrize("arm", ARMS)
def test_position_only(arm):
    model, frame = ARMS[arm]()
    for goal, q_start in reachable_goals(model, frame, seed=3, count=3):
        solutions = spatial_ik(model, frame, goal.translation, None, q_start, seeds=4)
        assert solutions
        for s in solutions:
            assert_solution(model, frame, s.q, goal.translation)


def test_unreachable_goal_names_the_frame_and_distance():
    model, frame = talos_arm()
    shoulder = fk(model, "arm_left_1_link", pin.neutral(model)).translation
    far = shoulder + np.array([5.0, 0.0, 0.0])
    with pytest.raises(UnreachableGoalError, match=frame) as err:
        spatial_ik(model, frame, far, np.eye(3), pin.neutral(model), seeds=4, max_iter=50)
    assert err.value.distance_m > 4
    assert " m away" in str(err.value) and "\n" not in str(err.value)


def test_goal_only_outside_the_limits_is_a_joint_limit_error():
    """A box of +-0.05 rad around q0 cannot reach a pose that FK gives for a q far outside it."""
    model, frame = panda_arm()
    model = model.copy()
    q0 = pin.neutral(model) + np.array([0.0, 0.0, 0.0, -1.5, 0.0, 1.5, 0.0])
    q_true = q0 + np.array([0.0, 0.5, 0.0, 0.0, 0.0, 0.0, 0.0])  # joint 2 well outside the box
    model.lowerPositionLimit, model.upperPositionLimit = q0 - 0.05, q0 + 0.05
    goal = fk(model, frame, q_true)
    with pytest.raises(JointLimitError, match="no start converges within the joint limits") as err:
        spatial_ik(model, frame, goal.translation, goal.rotation, q0, seeds=3)
    assert err.value.violations and all(excess > 0 for *_, excess in err.value.violations)


@pytest.mark.parametrize("arm", ARMS)
def test_closest_solution_and_q_start_itself(arm):
    model, frame = ARMS[arm]()
    rng = np.random.default_rng(11)
    goal = fk(model, frame, random_q(model, rng))
    q_start = random_q(model, rng)
    solutions = spatial_ik(model, frame, goal.translation, goal.rotation, q_start)
    distances = [np.linalg.norm(s.q - q_start) for s in solutions]
    assert select_branch(solutions, q_start).q is solutions[int(np.argmin(distances))].q

    q_goal = random_q(model, rng)  # q_start already solves the goal: it is the first, nearest solution
    goal = fk(model, frame, q_goal)
    solutions = spatial_ik(model, frame, goal.translation, goal.rotation, q_goal)
    best = select_branch(solutions, q_goal)
    assert best is solutions[0] and best.branch == "seed-0"
    assert np.array_equal(best.q, q_goal)


def test_deterministic():
    model, frame = talos_arm()
    goal = fk(model, frame, random_q(model, np.random.default_rng(5)))
    runs = [spatial_ik(model, frame, goal.translation, goal.rotation, pin.neutral(model), seeds=6) for _ in range(2)]
    assert [s.branch for s in runs[0]] == [s.branch for s in runs[1]]
    assert all(np.array_equal(a.q, b.q) for a, b in zip(*runs))


def test_infinite_limits_are_sampled_in_a_turn():
    """Unbounded joints (inf, or the huge limits URDF loaders write) are seeded in [-pi, pi] and still solve."""
    model, frame = panda_arm()
    model = model.copy()
    model.lowerPositionLimit = np.array([-np.inf, -1.79e308, -np.inf, -np.inf, -1e300, -np.inf, -np.inf])
    model.upperPositionLimit = -model.lowerPositionLimit
    goal = fk(model, frame, np.array([0.3, -0.4, 0.2, -1.8, 0.1, 1.9, 0.5]))
    solutions = spatial_ik(model, frame, goal.translation, goal.rotation, pin.neutral(model), seeds=4)
    for s in solutions:
        assert np.all(np.isfinite(s.q))
        assert_solution(model, frame, s.q, goal.translation, goal.rotation)


def test_bad_frame_is_a_value_error():
    model, _ = talos_arm()
    with pytest.raises(ValueError, match="no_such_frame"):
        spatial_ik(model, "no_such_frame", [0.3, 0.3, 1.0], None, pin.neutral(model))


def test_unlimited_solution_shifted_by_a_turn_into_the_limits_is_returned():
    """The fallback without limits shifts revolute joints by 2 pi: a start a turn away on joint 1 lands on q_true."""
    model, frame = panda_arm()
    q_true = np.array([0.3, -0.4, 0.2, -1.8, 0.1, 1.9, 0.5])
    goal = fk(model, frame, q_true)
    task = _Task(model, frame, goal, True)
    start = q_true - np.array([2 * np.pi, 0, 0, 0, 0, 0, 0])
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    [(k, q)] = _outside_limits(task, model, "goal", [start], lo, hi, 1e-10, 200)
    assert k == 0 and np.allclose(q, q_true, atol=1e-9)
    assert_solution(model, frame, q, goal.translation, goal.rotation)


def test_bad_rotation_is_a_value_error():
    model, frame = talos_arm()
    with pytest.raises(ValueError, match="rotation matrix"):
        spatial_ik(model, frame, [0.3, 0.3, 1.0], 2 * np.eye(3), pin.neutral(model))
