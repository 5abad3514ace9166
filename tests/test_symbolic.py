"""hatopt.symbolic against Pinocchio's own numerics, model by model, at random states."""

from __future__ import annotations

import casadi
import example_robot_data as erd
import numpy as np
import pinocchio as pin
import pytest

from hatopt.model.robots import GRIPPER_FRAME, PAYLOAD_FRAME, Payload, loaded_arm, tutorial_arm
from hatopt.model.symbolic import SymbolicModel

N_STATES = 100
TOL = 1e-10  # absolute, and relative for large values
NO_LIMIT = 1e10  # Pinocchio stores "unbounded" as +-max double, not inf

# Two continuous joints: one about an unaligned axis (RevoluteUnboundedUnaligned), one about z (RUBZ).
CONTINUOUS_URDF = """<robot name="continuous">
  <link name="base"/>
  <link name="l1"><inertial><origin xyz="0.1 0.02 0" rpy="0 0 0"/><mass value="1.2"/>
    <inertia ixx="0.01" ixy="0.001" ixz="0" iyy="0.02" iyz="0" izz="0.015"/></inertial></link>
  <link name="l2"><inertial><origin xyz="0.05 0 0.03" rpy="0.1 0.2 0.3"/><mass value="0.8"/>
    <inertia ixx="0.004" ixy="0" ixz="0" iyy="0.005" iyz="0" izz="0.006"/></inertial></link>
  <joint name="j1" type="continuous"><parent link="base"/><child link="l1"/>
    <origin xyz="0 0 0.1" rpy="0.3 0 0"/><axis xyz="0 0.6 0.8"/></joint>
  <joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0.3 0 0" rpy="0 0 0.5"/><axis xyz="0 0 1"/></joint>
</robot>"""


def random_tree(seed: int = 7) -> pin.Model:
    """A branching tree of every supported joint type, random placements, inertias, gravity."""
    rng = np.random.default_rng(seed)
    pin.seed(seed)  # pin.Inertia.Random draws from the C++ generator

    def unit() -> np.ndarray:
        u = rng.normal(size=3)
        return u / np.linalg.norm(u)

    def placement() -> pin.SE3:
        return pin.SE3(pin.exp3(rng.normal(size=3)), rng.uniform(-0.5, 0.5, 3))

    # (parent, joint), in depth-first order: pin.crba and pin.computeRNEADerivatives assume
    # each subtree's velocity indices are contiguous. Branches at the universe, joints 1 and 2.
    joints = [
        (0, pin.JointModelRX()),
        (1, pin.JointModelRevoluteUnaligned(unit())),
        (2, pin.JointModelRZ()),
        (3, pin.JointModelRUBX()),
        (4, pin.JointModelRUBY()),
        (2, pin.JointModelPrismaticUnaligned(unit())),
        (6, pin.JointModelPX()),
        (1, pin.JointModelPY()),
        (0, pin.JointModelRUBZ()),
        (9, pin.JointModelRY()),
        (10, pin.JointModelPZ()),
        (11, pin.JointModelRevoluteUnaligned(np.array([0.0, -1.0, 0.0]))),  # about a negative basis axis
    ]
    model = pin.Model()
    model.name = "random_tree"
    model.gravity.linear = rng.uniform(-10.0, 10.0, 3)
    for k, (parent, joint) in enumerate(joints, start=1):
        index = model.addJoint(parent, joint, placement(), f"joint{k}")
        model.appendBodyToJoint(index, pin.Inertia.Random(), placement())
        model.addFrame(pin.Frame(f"op{k}", index, placement(), pin.FrameType.OP_FRAME))
        if k % 3 == 0:  # a second body on some joints, with its own frame
            body = placement()
            model.appendBodyToJoint(index, pin.Inertia.Random(), body)
            model.addFrame(pin.Frame(f"body{k}", index, body, pin.FrameType.BODY))
    model.addFrame(pin.Frame("fixed_in_world", 0, placement(), pin.FrameType.OP_FRAME))
    model.armature = rng.uniform(0.0, 0.1, model.nv)
    return model


MODELS = {
    "2r": lambda: tutorial_arm("2r"),
    "3r": lambda: tutorial_arm("3r"),
    "3r_payload": lambda: tutorial_arm("3r", payload=Payload(0.15, (0.15, -0.04, 0.0), np.diag([2e-4, 3e-4, 4e-4]))),
    "random_tree": random_tree,
    "continuous_urdf": lambda: pin.buildModelFromXML(CONTINUOUS_URDF),
    "talos_arm": lambda: erd.load("talos_arm").model,
    "ur5": lambda: erd.load("ur5").model,
    "panda": lambda: erd.load("panda").model,
    # the arms hatopt plans for in 3-D: cut out of humanoids, with a hat at the hand
    "talos_left_arm_hat": lambda: loaded_arm("talos", [f"arm_left_{i}_joint" for i in range(1, 8)],
                                             "gripper_left_base_link", Payload(0.3, (0.1, -0.05, 0.0), np.diag([1e-3] * 3))),
    "g1_left_arm": lambda: loaded_arm("g1", ["left_shoulder_pitch_joint", "left_shoulder_roll_joint",
                                             "left_shoulder_yaw_joint", "left_elbow_joint", "left_wrist_roll_joint",
                                             "left_wrist_pitch_joint", "left_wrist_yaw_joint"], "left_rubber_hand"),
}


@pytest.fixture(scope="module", params=list(MODELS))
def robot(request):
    """(model, SymbolicModel), built once per model for the whole module."""
    model = MODELS[request.param]()
    return model, SymbolicModel(model)


def random_q(model: pin.Model, rng: np.random.Generator) -> np.ndarray:
    """Uniform within finite limits, else in [-pi, pi]; unbounded revolutes as (cos, sin)."""
    q = np.empty(model.nq)
    lower, upper = model.lowerPositionLimit, model.upperPositionLimit
    for j in range(1, model.njoints):
        i = model.idx_qs[j]
        if model.nqs[j] == 2:
            angle = rng.uniform(-np.pi, np.pi)
            q[i : i + 2] = np.cos(angle), np.sin(angle)
        elif max(abs(lower[i]), abs(upper[i])) < NO_LIMIT:
            q[i] = rng.uniform(lower[i], upper[i])
        else:
            q[i] = rng.uniform(-np.pi, np.pi)
    return q


def states(model, seed: int = 0):
    """N_STATES random (q, v, a), the same for every test."""
    rng = np.random.default_rng(seed)
    return [(random_q(model, rng), rng.normal(size=model.nv), rng.normal(size=model.nv)) for _ in range(N_STATES)]


def assert_close(actual, expected, what: str) -> None:
    np.testing.assert_allclose(np.asarray(actual, dtype=float), expected, rtol=TOL, atol=TOL, err_msg=what)


def symmetric(upper: np.ndarray) -> np.ndarray:
    """Pinocchio fills only the upper triangle of M."""
    return np.triu(upper) + np.triu(upper, 1).T


def test_frame_placements(robot):
    model, sym = robot
    data = model.createData()
    frames = [sym.frame_placement(i) for i in range(model.nframes)]
    for q, _, _ in states(model):
        pin.framesForwardKinematics(model, data, q)
        for i, fk in enumerate(frames):
            p, R = fk(q)
            name = model.frames[i].name
            assert_close(np.asarray(p).ravel(), data.oMf[i].translation, f"{name} position at q={q}")
            assert_close(R, data.oMf[i].rotation, f"{name} rotation at q={q}")


def test_rnea(robot):
    model, sym = robot
    data = model.createData()
    rnea = sym.rnea()
    for q, v, a in states(model):
        assert_close(np.asarray(rnea(q, v, a)).ravel(), pin.rnea(model, data, q, v, a), f"tau at q={q}")


def test_rnea_mapped_over_nodes(robot):
    model, sym = robot
    data = model.createData()
    q, v, a = (np.column_stack(x) for x in zip(*states(model), strict=True))
    tau = np.asarray(sym.rnea().map(N_STATES)(q, v, a))
    expected = np.column_stack([pin.rnea(model, data, *x) for x in zip(q.T, v.T, a.T, strict=True)])
    assert_close(tau, expected, "mapped tau")


def test_mass_matrix(robot):
    model, sym = robot
    data = model.createData()
    mass_matrix = sym.mass_matrix()
    for q, _, _ in states(model):
        M = np.asarray(mass_matrix(q))
        assert_close(M, symmetric(pin.crba(model, data, q)), f"M at q={q}")
        np.testing.assert_array_equal(M, M.T)


def test_gravity(robot):
    model, sym = robot
    data = model.createData()
    gravity = sym.gravity()
    for q, _, _ in states(model):
        assert_close(np.asarray(gravity(q)).ravel(), pin.computeGeneralizedGravity(model, data, q), f"g at q={q}")


def tangent_map(model: pin.Model, q: np.ndarray) -> np.ndarray:
    """dq/d(delta) for q (+) delta: identity, and (-sin, cos) for unbounded revolutes."""
    T = np.zeros((model.nq, model.nv))
    for j in range(1, model.njoints):
        i, k = model.idx_qs[j], model.idx_vs[j]
        if model.nqs[j] == 2:
            T[i : i + 2, k] = -q[i + 1], q[i]
        else:
            T[i, k] = 1.0
    return T


def test_rnea_derivatives(robot):
    """CasADi's derivatives of the symbolic RNEA equal pin.computeRNEADerivatives."""
    model, sym = robot
    data = model.createData()
    q, v, a = (casadi.SX.sym(name, n) for name, n in (("q", model.nq), ("v", model.nv), ("a", model.nv)))
    tau = sym.rnea()(q, v, a)
    derivatives = casadi.Function("d", [q, v, a], [casadi.jacobian(tau, x) for x in (q, v, a)])
    for x in states(model):
        dq, dv, da = (np.asarray(d) for d in derivatives(*x))
        pin_dq, pin_dv, pin_da = pin.computeRNEADerivatives(model, data, *x)
        assert_close(dq @ tangent_map(model, x[0]), pin_dq, f"dtau/dq at q={x[0]}")
        assert_close(dv, pin_dv, f"dtau/dv at q={x[0]}")
        assert_close(da, symmetric(pin_da), f"dtau/da at q={x[0]}")


def test_functions_are_cached_and_named():
    model = tutorial_arm("3r", payload=Payload(0.1))
    sym = SymbolicModel(model)
    assert (sym.nq, sym.nv) == (3, 3)
    assert sym.rnea() is sym.rnea()
    assert sym.mass_matrix() is sym.mass_matrix()
    assert sym.gravity() is sym.gravity()
    gripper = sym.frame_placement(GRIPPER_FRAME)
    assert gripper is sym.frame_placement(model.getFrameId(GRIPPER_FRAME))
    assert gripper.name() == "fk_gripper"
    assert sym.frame_placement(PAYLOAD_FRAME).name() == "fk_hat"
    assert sym.rnea().name_in() == ["q", "v", "a"]
    assert gripper.name_out() == ["p", "R"]
    # at q = 0 the gripper lies along x at the total arm length
    np.testing.assert_allclose(np.asarray(gripper(np.zeros(3))[0]).ravel(), [0.8, 0.0, 0.0], atol=1e-15)


def test_unknown_frame():
    sym = SymbolicModel(tutorial_arm("2r"))
    with pytest.raises(KeyError, match="no_such_frame"):
        sym.frame_placement("no_such_frame")
    with pytest.raises(IndexError):
        sym.frame_placement(10_000)


def test_mx_gives_the_same_numbers():
    model = random_tree()
    sx, mx = SymbolicModel(model), SymbolicModel(model, casadi.MX)
    x = states(model, seed=1)[0]
    assert_close(np.asarray(mx.rnea()(*x)), np.asarray(sx.rnea()(*x)), "MX tau")
    assert_close(np.asarray(mx.mass_matrix()(x[0])), np.asarray(sx.mass_matrix()(x[0])), "MX M")
    assert_close(np.asarray(mx.gravity()(x[0])), np.asarray(sx.gravity()(x[0])), "MX g")
    assert_close(np.asarray(mx.frame_placement("op5")(x[0])[1]), np.asarray(sx.frame_placement("op5")(x[0])[1]), "MX R")


@pytest.mark.parametrize(
    "joint",
    [
        pin.JointModelFreeFlyer(),
        pin.JointModelSpherical(),
        pin.JointModelSphericalZYX(),
        pin.JointModelPlanar(),
        pin.JointModelTranslation(),
        pin.JointModelHX(0.1),
        pin.JointModelComposite(pin.JointModelRX()),
    ],
    ids=lambda joint: joint.shortname(),
)
def test_unsupported_joint_raises(joint):
    model = pin.Model()
    first = model.addJoint(0, pin.JointModelRZ(), pin.SE3.Identity(), "shoulder")
    model.addJoint(first, joint, pin.SE3.Identity(), "odd_joint")
    with pytest.raises(NotImplementedError, match=rf"'odd_joint'.*{joint.shortname()}"):
        SymbolicModel(model)


def test_free_flyer_robot_raises():
    with pytest.raises(NotImplementedError, match="JointModelFreeFlyer"):
        SymbolicModel(erd.load("talos").model)
