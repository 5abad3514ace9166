"""Pinocchio models evaluated in CasADi symbols: forward kinematics and rigid-body dynamics.

The optimiser needs the robot's kinematics and dynamics as differentiable CasADi
expressions, and ``pin`` from PyPI ships no ``pinocchio.casadi``. :class:`SymbolicModel`
therefore re-implements what the planners need on top of the numbers stored in a fixed-base
``pinocchio.Model`` (parents, joint placements, joint types and axes, inertias, frames,
gravity), using Pinocchio's conventions: spatial vectors (linear, angular) in each joint's
local frame and gravity entered as the base acceleration ``-g``.

The default symbol type is SX: mapped over the nodes it evaluates several times faster than
MX, and MX expanded gives the same SX graph, only built more slowly (measured:
docs/measurements.md).
"""

from __future__ import annotations

import re
from typing import NamedTuple

import casadi
import numpy as np
import pinocchio as pin

_REVOLUTE = {"JointModelRX", "JointModelRY", "JointModelRZ", "JointModelRevoluteUnaligned"}
_PRISMATIC = {"JointModelPX", "JointModelPY", "JointModelPZ", "JointModelPrismaticUnaligned"}
# Unbounded revolute joints: q = (cos theta, sin theta), v = theta dot.
_UNBOUNDED = {"JointModelRUBX", "JointModelRUBY", "JointModelRUBZ", "JointModelRevoluteUnboundedUnaligned"}


class _Joint(NamedTuple):
    """What the recursions need to know about one joint, read once from the model."""

    parent: int
    kind: str  # "revolute", "prismatic" or "unbounded"
    axis: np.ndarray  # unit axis in the joint frame
    idx_q: int
    idx_v: int
    placement: tuple[casadi.DM, casadi.DM]  # (R, p) of the joint frame in its parent's, at q = 0
    s_lin: casadi.DM  # motion subspace S = (s_lin, s_ang)
    s_ang: casadi.DM
    mass: float
    com: casadi.DM
    inertia: casadi.DM  # rotational inertia about the centre of mass
    armature: float  # rotor inertia reflected on the joint, added to M's diagonal as Pinocchio does


def _joint_axis(model: pin.Model, i: int) -> np.ndarray:
    """Unit axis of 1-DoF joint ``i``, read from its motion subspace S at the neutral q.

    Only RevoluteUnaligned and PrismaticUnaligned expose ``.extract().axis`` in pin 4; the
    motion subspace ``S`` of the joint data gives the axis of every 1-DoF joint the same way.
    """
    joint = model.joints[i]
    data = joint.createData()
    joint.calc(data, pin.neutral(model))
    s = np.asarray(data.S, dtype=float).reshape(6)
    return s[:3] if joint.shortname() in _PRISMATIC else s[3:]


def _read_joint(model: pin.Model, i: int) -> _Joint:
    """Parse joint ``i`` of ``model``; raise NotImplementedError for unsupported joint types."""
    kind_name = model.joints[i].shortname()
    if kind_name in _REVOLUTE:
        kind = "revolute"
    elif kind_name in _PRISMATIC:
        kind = "prismatic"
    elif kind_name in _UNBOUNDED:
        kind = "unbounded"
    else:
        raise NotImplementedError(
            f"SymbolicModel does not support joint {model.names[i]!r} of type {kind_name} "
            "(supported: 1-DoF revolute, prismatic and unbounded revolute joints on a fixed base)"
        )
    axis = _joint_axis(model, i)
    zero = np.zeros(3)
    s_lin, s_ang = (axis, zero) if kind == "prismatic" else (zero, axis)
    placement = model.jointPlacements[i]
    inertia = model.inertias[i]
    return _Joint(
        parent=int(model.parents[i]),
        kind=kind,
        axis=axis,
        idx_q=int(model.idx_qs[i]),
        idx_v=int(model.idx_vs[i]),
        placement=(casadi.DM(placement.rotation), casadi.DM(placement.translation)),
        s_lin=casadi.DM(s_lin),
        s_ang=casadi.DM(s_ang),
        mass=float(inertia.mass),
        com=casadi.DM(inertia.lever),
        inertia=casadi.DM(inertia.inertia),
        armature=float(model.armature[model.idx_vs[i]]),
    )


def _axis_rotation(axis: np.ndarray, c, s):
    """Rotation by the angle with cosine ``c`` and sine ``s`` about the unit ``axis``.

    Axes along +-x, +-y, +-z get the explicit matrix (9 entries, 4 of them symbolic);
    other axes use Rodrigues' formula c I + s [a]x + (1 - c) a a^T.
    """
    k = int(np.argmax(np.abs(axis)))
    if abs(abs(axis[k]) - 1.0) < 1e-15:
        s = s if axis[k] > 0 else -s
        i, j = (k + 1) % 3, (k + 2) % 3
        rows = [[0, 0, 0], [0, 0, 0], [0, 0, 0]]
        rows[k][k] = 1
        rows[i][i], rows[i][j] = c, -s
        rows[j][i], rows[j][j] = s, c
        return casadi.vertcat(*[casadi.horzcat(*row) for row in rows])
    a = casadi.DM(axis)
    return c * casadi.DM.eye(3) + s * casadi.skew(a) + (1 - c) * casadi.mtimes(a, a.T)


def _compose(Ra, pa, Rb, pb):
    """Placement product aMb * bMc as (R, p)."""
    return casadi.mtimes(Ra, Rb), pa + casadi.mtimes(Ra, pb)


def _motion_act_inv(R, p, lin, ang):
    """A motion (lin, ang) in the parent frame, expressed in the child frame (R, p)."""
    Rt = R.T
    return casadi.mtimes(Rt, lin - casadi.cross(p, ang)), casadi.mtimes(Rt, ang)


def _force_act(R, p, f, n):
    """A force (f, n) in the child frame (R, p), expressed in the parent frame."""
    f_parent = casadi.mtimes(R, f)
    return f_parent, casadi.mtimes(R, n) + casadi.cross(p, f_parent)


def _function_name(prefix: str, name: str) -> str:
    """A valid CasADi Function name (letters, digits, single underscores) from a frame name."""
    return re.sub("_+", "_", f"{prefix}_" + re.sub("[^0-9A-Za-z]", "_", name))


class SymbolicModel:
    """A fixed-base ``pinocchio.Model`` as CasADi Functions: frame placements, RNEA, M(q), g(q).

    Everything is read from ``model`` at construction (later edits to the model are not
    seen). Each Function is built on first request and cached, so planners can call and
    ``map`` it freely. ``sym`` is ``casadi.SX`` (default: fastest, see the module docstring)
    or ``casadi.MX``.
    """

    def __init__(self, model: pin.Model, sym=casadi.SX):
        self.model = model
        self.nq = model.nq
        self.nv = model.nv
        self._sym = sym
        self._joints = [_read_joint(model, i) for i in range(1, model.njoints)]
        self._gravity = casadi.DM(np.asarray(model.gravity.vector, dtype=float))
        self._q = sym.sym("q", self.nq)
        self._local = [self._joint_placement(joint) for joint in self._joints]
        self._world = [(casadi.DM(np.eye(3)), casadi.DM.zeros(3))]
        for joint, (R, p) in zip(self._joints, self._local, strict=True):
            self._world.append(_compose(*self._world[joint.parent], R, p))
        self._cache: dict = {}

    def _joint_placement(self, joint: _Joint):
        """Placement of a joint frame in its parent joint's frame at the symbolic q."""
        Rp, pp = joint.placement
        q = self._q[joint.idx_q]
        if joint.kind == "prismatic":
            return Rp, pp + casadi.mtimes(Rp, casadi.DM(joint.axis) * q)
        if joint.kind == "revolute":
            R = _axis_rotation(joint.axis, casadi.cos(q), casadi.sin(q))
        else:
            R = _axis_rotation(joint.axis, q, self._q[joint.idx_q + 1])
        return casadi.mtimes(Rp, R), pp

    def _rnea(self, v, a, gravity) -> list:
        """Recursive Newton-Euler at the symbolic q: the nv joint torques for (v, a, gravity).

        Forward pass: joint velocities and accelerations in local frames, the base moving
        with acceleration -gravity; backward pass: body forces summed towards the root and
        projected on each joint's motion subspace, plus ``model.armature * a`` as in
        ``pin.rnea``. O(njoints).
        """
        zero = casadi.DM.zeros(3)
        velocity = [(zero, zero)]
        acceleration = [(-gravity[:3], -gravity[3:])]
        forces = [None]
        for joint, (R, p) in zip(self._joints, self._local, strict=True):
            qd, qdd = v[joint.idx_v], a[joint.idx_v]
            vj_lin, vj_ang = joint.s_lin * qd, joint.s_ang * qd
            v_lin, v_ang = _motion_act_inv(R, p, *velocity[joint.parent])
            v_lin, v_ang = v_lin + vj_lin, v_ang + vj_ang
            a_lin, a_ang = _motion_act_inv(R, p, *acceleration[joint.parent])
            a_lin = a_lin + joint.s_lin * qdd + casadi.cross(v_ang, vj_lin) + casadi.cross(v_lin, vj_ang)
            a_ang = a_ang + joint.s_ang * qdd + casadi.cross(v_ang, vj_ang)
            velocity.append((v_lin, v_ang))
            acceleration.append((a_lin, a_ang))
            # f = I a + v x* (I v), with I the body's spatial inertia about the joint origin
            h_lin, h_ang = self._inertia_times(joint, v_lin, v_ang)
            f_lin, f_ang = self._inertia_times(joint, a_lin, a_ang)
            f_lin = f_lin + casadi.cross(v_ang, h_lin)
            f_ang = f_ang + casadi.cross(v_ang, h_ang) + casadi.cross(v_lin, h_lin)
            forces.append([f_lin, f_ang])
        tau = [None] * self.nv
        for i in range(len(self._joints), 0, -1):
            joint, (R, p) = self._joints[i - 1], self._local[i - 1]
            f_lin, f_ang = forces[i]
            tau[joint.idx_v] = (
                casadi.dot(joint.s_lin, f_lin) + casadi.dot(joint.s_ang, f_ang) + joint.armature * a[joint.idx_v]
            )
            if joint.parent > 0:
                df_lin, df_ang = _force_act(R, p, f_lin, f_ang)
                forces[joint.parent][0] = forces[joint.parent][0] + df_lin
                forces[joint.parent][1] = forces[joint.parent][1] + df_ang
        return tau

    @staticmethod
    def _inertia_times(joint: _Joint, lin, ang):
        """Spatial inertia (mass, com c, inertia Ic about c) times a motion: the momentum."""
        f = joint.mass * (lin - casadi.cross(joint.com, ang))
        return f, casadi.mtimes(joint.inertia, ang) + casadi.cross(joint.com, f)

    def rnea(self) -> casadi.Function:
        """'rnea': (q, v, a) -> tau, the inverse dynamics including gravity (pin.rnea)."""
        if "rnea" not in self._cache:
            v = self._sym.sym("v", self.nv)
            a = self._sym.sym("a", self.nv)
            tau = casadi.vertcat(*self._rnea(v, a, self._gravity))
            self._cache["rnea"] = casadi.Function("rnea", [self._q, v, a], [tau], ["q", "v", "a"], ["tau"])
        return self._cache["rnea"]

    def gravity(self) -> casadi.Function:
        """'gravity': q -> g(q) = rnea(q, 0, 0), the torques that hold the arm still."""
        if "gravity" not in self._cache:
            zero = casadi.DM.zeros(self.nv)
            g = casadi.vertcat(*self._rnea(zero, zero, self._gravity))
            self._cache["gravity"] = casadi.Function("gravity", [self._q], [g], ["q"], ["g"])
        return self._cache["gravity"]

    def mass_matrix(self) -> casadi.Function:
        """'mass_matrix': q -> M(q) (nv x nv), the joint-space inertia matrix (pin.crba).

        Column k is the RNEA with v = 0, a = e_k and no gravity; the upper triangle is kept
        and mirrored, so M is exactly symmetric. With SX the zero terms fold away, leaving
        only the subtree/ancestor products a CRBA would compute.
        """
        if "mass_matrix" not in self._cache:
            zero = casadi.DM.zeros(self.nv)
            no_gravity = casadi.DM.zeros(6)
            M = self._sym.zeros(self.nv, self.nv)
            for k in range(self.nv):
                unit = casadi.DM.zeros(self.nv)
                unit[k] = 1.0
                column = self._rnea(zero, unit, no_gravity)
                for j in range(k + 1):
                    M[j, k] = column[j]
                    M[k, j] = column[j]
            self._cache["mass_matrix"] = casadi.Function("mass_matrix", [self._q], [M], ["q"], ["M"])
        return self._cache["mass_matrix"]

    def frame_placement(self, frame: str | int) -> casadi.Function:
        """'fk_<name>': q -> (p, R), the world position (3) and rotation (3x3) of a frame.

        ``frame`` is a frame name or index of ``model.frames``; the same as Pinocchio's
        ``data.oMf[frame]`` after ``framesForwardKinematics``.
        """
        index = self._frame_index(frame)
        key = ("frame", index)
        if key not in self._cache:
            f = self.model.frames[index]
            placement = f.placement
            R, p = _compose(
                *self._world[f.parentJoint], casadi.DM(placement.rotation), casadi.DM(placement.translation)
            )
            name = _function_name("fk", f.name)
            self._cache[key] = casadi.Function(name, [self._q], [p, R], ["q"], ["p", "R"])
        return self._cache[key]

    def _frame_index(self, frame: str | int) -> int:
        if isinstance(frame, str):
            if not self.model.existFrame(frame):
                raise KeyError(f"model {self.model.name!r} has no frame named {frame!r}")
            return int(self.model.getFrameId(frame))
        index = int(frame)
        if not 0 <= index < self.model.nframes:
            raise IndexError(f"frame index {index} out of range (model has {self.model.nframes} frames)")
        return index
