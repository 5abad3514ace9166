"""Pinocchio models of the arms hatopt plans for.

Every planner and checker reads the robot from one ``pinocchio.Model``: kinematics,
inertias, gravity and the joint limits (``lowerPositionLimit``, ``upperPositionLimit``,
``velocityLimit``, ``effortLimit``) all live on it, so the baseline, the optimiser and
the verifier can never disagree about the numbers.

Planar arms are ordinary 3-D models whose joints all turn about z; the plane of motion
is the world xy-plane and gravity defaults to -y, as in the tutorial.

Defaults for what the tutorial does not give (it gives only the link lengths):

* link masses: ``DEFAULT_LINEAR_DENSITY`` kg per metre of link (1.0 kg for the 0.4 m link);
* centre of mass: the link midpoint (the tutorial's assumption, l_i = a_i / 2);
* inertia: a uniform thin rod about its centre of mass, Izz = Iyy = m L^2 / 12, Ixx = 0;
* limits: +-pi rad, 3 rad/s, 10 N m on every joint (problem files override them).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from typing import Sequence

import numpy as np
import pinocchio as pin

GRIPPER_FRAME = "gripper"
PAYLOAD_FRAME = "hat"
STANDARD_GRAVITY = 9.81

DEFAULT_LINEAR_DENSITY = 2.5  # kg/m: a light aluminium-tube-and-servo link
DEFAULT_POSITION_LIMIT = np.pi  # rad, symmetric
DEFAULT_VELOCITY_LIMIT = 3.0  # rad/s
DEFAULT_EFFORT_LIMIT = 10.0  # N m

TUTORIAL_ARMS = {
    "2r": (0.4, 0.3),  # the question-1 arm: a1, a2 are symbolic in the tutorial; distinct values here catch a1/a2 mix-ups
    "3r": (0.4, 0.3, 0.1),  # the challenge's humanoid arm, L1, L2, L3
}


@dataclass(frozen=True)
class Payload:
    """A rigid body held by the gripper (the hat), rigidly attached to the last link.

    ``com`` and ``inertia`` (about the centre of mass) are expressed in the gripper frame.
    """

    mass: float
    com: Sequence[float] = (0.0, 0.0, 0.0)
    inertia: np.ndarray = field(default_factory=lambda: np.zeros((3, 3)))

    def spatial_inertia(self) -> pin.Inertia:
        return pin.Inertia(float(self.mass), np.asarray(self.com, float), np.asarray(self.inertia, float))


def rod_inertia(mass: float, length: float) -> np.ndarray:
    """Rotational inertia of a uniform thin rod along x about its centre of mass."""
    i = mass * length**2 / 12.0
    return np.diag([0.0, i, i])


def _per_joint(values, n: int, name: str, default) -> np.ndarray:
    """Broadcast a scalar or check a per-joint sequence of length ``n``."""
    if values is None:
        values = default
    arr = np.asarray(values, dtype=float)
    if arr.ndim == 0:
        return np.full(n, float(arr))
    if arr.shape != (n,):
        raise ValueError(f"{name} needs {n} values (one per joint), got {arr.size}")
    return arr


def planar_arm(
    lengths: Sequence[float],
    masses: Sequence[float] | None = None,
    com_fractions: Sequence[float] | float = 0.5,
    inertias_zz: Sequence[float] | None = None,
    gravity: Sequence[float] = (0.0, -STANDARD_GRAVITY, 0.0),
    lower: Sequence[float] | float | None = None,
    upper: Sequence[float] | float | None = None,
    velocity_limit: Sequence[float] | float | None = None,
    effort_limit: Sequence[float] | float | None = None,
    payload: Payload | None = None,
    name: str = "planar_arm",
) -> pin.Model:
    """Build a planar n-link revolute arm as a ``pinocchio.Model``.

    Joint i turns about z and sits at the tip of link i-1 (joint 1 at the origin, the
    shoulder). Link i lies along the x axis of joint i, its centre of mass at
    ``com_fractions[i] * lengths[i]``. A frame named ``gripper`` sits at the tip of the last
    link (x along the link); an optional ``payload`` (the hat) is attached there and gets a
    frame named ``hat``.

    ``inertias_zz`` gives each link's inertia about z through its centre of mass; by default a
    uniform rod. Limits are per joint (or one scalar for all) and are stored on the model.
    """
    lengths = np.asarray(lengths, dtype=float)
    n = lengths.size
    if n < 1 or lengths.ndim != 1:
        raise ValueError("a planar arm needs at least one link length")
    if np.any(~np.isfinite(lengths)) or np.any(lengths <= 0):
        raise ValueError(f"link lengths must be finite and positive, got {lengths.tolist()}")
    masses = _per_joint(masses, n, "masses", DEFAULT_LINEAR_DENSITY * lengths)
    fractions = _per_joint(com_fractions, n, "com_fractions", 0.5)

    model = pin.Model()
    model.name = name
    model.gravity.linear = np.asarray(gravity, dtype=float)
    parent = 0
    for i in range(n):
        offset = np.array([lengths[i - 1], 0.0, 0.0]) if i > 0 else np.zeros(3)
        placement = pin.SE3(np.eye(3), offset)
        joint = model.addJoint(parent, pin.JointModelRZ(), placement, f"joint{i + 1}")
        com = np.array([fractions[i] * lengths[i], 0.0, 0.0])
        rot = rod_inertia(masses[i], lengths[i])
        if inertias_zz is not None:
            rot = rot.copy()
            rot[2, 2] = _per_joint(inertias_zz, n, "inertias_zz", 0.0)[i]
        model.appendBodyToJoint(joint, pin.Inertia(masses[i], com, rot), pin.SE3.Identity())
        model.addFrame(pin.Frame(f"link{i + 1}", joint, pin.SE3.Identity(), pin.FrameType.BODY))
        parent = joint

    tip = pin.SE3(np.eye(3), np.array([lengths[-1], 0.0, 0.0]))
    model.addFrame(pin.Frame(GRIPPER_FRAME, parent, tip, pin.FrameType.OP_FRAME))
    if payload is not None:
        model.appendBodyToJoint(parent, payload.spatial_inertia(), tip)
        model.addFrame(pin.Frame(PAYLOAD_FRAME, parent, tip, pin.FrameType.BODY))

    model.lowerPositionLimit = _per_joint(lower, n, "lower", -DEFAULT_POSITION_LIMIT)
    model.upperPositionLimit = _per_joint(upper, n, "upper", DEFAULT_POSITION_LIMIT)
    model.velocityLimit = _per_joint(velocity_limit, n, "velocity_limit", DEFAULT_VELOCITY_LIMIT)
    model.effortLimit = _per_joint(effort_limit, n, "effort_limit", DEFAULT_EFFORT_LIMIT)
    return model


def tutorial_arm(name: str, payload: Payload | None = None, **kwargs) -> pin.Model:
    """The tutorial's arms by name: ``"2r"`` (question 1) or ``"3r"`` (the hat challenge)."""
    key = name.lower()
    if key not in TUTORIAL_ARMS:
        raise KeyError(f"unknown tutorial arm {name!r}; choose one of {sorted(TUTORIAL_ARMS)}")
    return planar_arm(TUTORIAL_ARMS[key], payload=payload, name=f"tutorial_{key}", **kwargs)


def link_lengths(model: pin.Model) -> np.ndarray:
    """Link lengths of a planar arm built by :func:`planar_arm`, read back from the model."""
    n = model.njoints - 1
    offsets = [np.linalg.norm(model.jointPlacements[j].translation) for j in range(2, n + 1)]
    tip = model.frames[model.getFrameId(GRIPPER_FRAME)].placement.translation
    return np.array(offsets + [np.linalg.norm(tip)])


def is_planar_z(model: pin.Model) -> bool:
    """True when every joint is a revolute about z with z-preserving placements (a planar arm)."""
    for j in range(1, model.njoints):
        if model.joints[j].shortname() != "JointModelRZ":
            return False
        placement = model.jointPlacements[j]
        if abs(placement.translation[2]) > 1e-12 or not np.allclose(placement.rotation[:, 2], [0, 0, 1]):
            return False
    return True


@functools.lru_cache(maxsize=8)
def _example_robot(name: str):
    """``example_robot_data.load(name)``, once per process (loading a humanoid takes ~1 s)."""
    import example_robot_data

    return example_robot_data.load(name)


def example_robot_joints(name: str) -> list[str]:
    """The movable joints of an example-robot-data robot, in model order (no root joint)."""
    model = _example_robot(name).model
    return [model.names[j] for j in range(1, model.njoints) if model.joints[j].shortname() != "JointModelFreeFlyer"]


def loaded_arm(name: str, joints: Sequence[str], tip_frame: str, payload: Payload | None = None,
               grasp: pin.SE3 | None = None) -> pin.Model:
    """An arm cut out of an example-robot-data robot: ``joints`` move, every other joint
    (the floating base too) is locked at the robot's reference configuration ``q0``.

    The URDF's position, velocity and effort limits are kept. A ``gripper`` frame is added at
    ``tip_frame``, or at ``grasp`` in it (where the hat is held, e.g. between the fingertips), and
    the payload, when given, is attached there with a ``hat`` frame, so
    that goals name the same frames as for planar arms. Raises ``ValueError`` naming an unknown
    joint or frame, with the names that exist.
    """
    robot = _example_robot(name)
    full = robot.model
    movable = example_robot_joints(name)
    unknown = [j for j in joints if j not in movable]
    if unknown:
        raise ValueError(f"{name} has no movable joint {unknown[0]!r}; its joints are {', '.join(movable)}")
    if not full.existFrame(tip_frame):
        raise ValueError(f"{name} has no frame {tip_frame!r}")
    locked = [j for j in range(1, full.njoints) if full.names[j] not in joints]
    model = pin.buildReducedModel(full, locked, robot.q0)
    if model.nq != model.nv:
        raise ValueError(f"the joints kept from {name} must be 1-DOF revolute or prismatic joints")
    model.name = f"{name}_arm"
    tip = model.frames[model.getFrameId(tip_frame)]
    held = tip.placement if grasp is None else tip.placement * grasp
    model.addFrame(pin.Frame(GRIPPER_FRAME, tip.parentJoint, held, pin.FrameType.OP_FRAME))
    if payload is not None:
        model.appendBodyToJoint(tip.parentJoint, payload.spatial_inertia(), held)
        model.addFrame(pin.Frame(PAYLOAD_FRAME, tip.parentJoint, held, pin.FrameType.BODY))
    return model
