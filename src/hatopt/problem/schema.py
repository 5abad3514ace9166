"""The problem file's schema: one :class:`Problem`, its sections and their documented defaults.

A problem says which arm, which hat, where the arm starts, where the hat must end, within
which limits and how long, and how to transcribe and solve it. Two sections are tagged
unions chosen by ``robot.type``: the robot (:class:`PlanarArm`, built from link lengths, or
:class:`LoadedArm`, cut out of an ``example-robot-data`` robot) and the goal
(:class:`PlanarGoal` in the arm's plane, :class:`SpatialGoal` in 3-D). The duration is
:class:`FixedDuration` or :class:`FreeDuration` (``duration_s: free``: minimum time).

Every field is typed (pydantic, see ``types``), unknown keys are refused, and cross-field
checks raise :class:`~hatopt.problem.messages.Issues` that ``load`` turns into one line per
problem naming the file, the field and its YAML line. Units are SI; angles are radians inside
hatopt, and a key that takes degrees says so (``q_deg``, ``orientation_deg``, ``lower_deg``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Annotated, Any, ClassVar, Literal, Union

import numpy as np
import pinocchio as pin
from pydantic import Discriminator, Field, PrivateAttr, Tag, create_model, field_validator, model_serializer, model_validator

from hatopt.model.robots import GRIPPER_FRAME, PAYLOAD_FRAME, Payload, example_robot_joints, loaded_arm, planar_arm
from hatopt.planners.backends import BACKENDS
from hatopt.problem.hat import Hat, hat_issues
from hatopt.problem.messages import Issue, Issues, closest
from hatopt.problem.obstacles import Scene
from hatopt.problem.types import (
    MAX_INTERVALS,
    MAX_LINKS,
    Duration,
    Finite,
    Fraction,
    Gravity,
    IpoptValue,
    Length,
    Mass,
    Moment,
    NonNegative,
    PerJoint,
    Positive,
    Strict,
    StrictValue,
)
from hatopt.problem.yaml_reader import ProblemError, one_line, shown  # noqa: F401 - ProblemError is part of the API

MAX_NAME_CHARS = 100  # problem names become folder names
SUPPORTED_PLANAR_LINKS = (2, 3)  # the closed-form goal IK (planners.ik.planar_ik) covers these


# ----------------------------------------------------------------------------- robots


class JointLimits(Strict):
    """Per-joint limits; each is one value for all joints or a list with one per joint."""

    lower_deg: PerJoint(Finite) = -180.0
    upper_deg: PerJoint(Finite) = 180.0
    velocity_rad_s: PerJoint(Positive) = 3.0
    torque_Nm: PerJoint(Positive) = 10.0



def _joint_array(value, n: int) -> np.ndarray:
    """A per-joint value (one number or a list) as an array of ``n``."""
    return np.broadcast_to(np.asarray(value, float), (n,)).copy()


class PlanarArm(Strict):
    """A planar n-link arm (joints about z, gravity in the plane), built by ``robots.planar_arm``."""

    kind: ClassVar[str] = "planar"
    planar: ClassVar[bool] = True

    type: Literal["planar"] = "planar"
    link_lengths_m: list[Length] = Field(min_length=1, max_length=MAX_LINKS)  # 2 or 3 links (see check)
    link_masses_kg: list[Mass] | None = None  # default: robots.DEFAULT_LINEAR_DENSITY x length
    com_fraction: PerJoint(Fraction) = 0.5
    link_inertias_zz_kg_m2: list[Moment] | None = None  # default: uniform rod m L^2 / 12
    gravity_m_s2: tuple[Gravity, Gravity, Gravity] = (0.0, -9.81, 0.0)
    joint_limits: JointLimits = JointLimits()

    @property
    def n_joints(self) -> int:
        return len(self.link_lengths_m)

    def controls_orientation(self) -> bool:
        """A planar arm sets the gripper's angle as well as its position with three joints or more."""
        return self.n_joints >= 3

    def build_model(self, payload: Payload | None, name: str) -> pin.Model:
        """The arm, the hat and the file's limits as one ``pinocchio.Model``."""
        n, limits = self.n_joints, self.joint_limits
        return planar_arm(
            self.link_lengths_m,
            masses=self.link_masses_kg,
            com_fractions=self.com_fraction,
            inertias_zz=self.link_inertias_zz_kg_m2,
            gravity=self.gravity_m_s2,
            lower=np.radians(_joint_array(limits.lower_deg, n)),
            upper=np.radians(_joint_array(limits.upper_deg, n)),
            velocity_limit=_joint_array(limits.velocity_rad_s, n),
            effort_limit=_joint_array(limits.torque_Nm, n),
            payload=payload,
            name=name,
        )

    def check(self, problem: Problem, shared: list[Issue]) -> None:
        """Raise :class:`Issues` for per-joint lists of the wrong length, crossed limits and a start
        outside them (with ``shared``, the checks every robot type makes, in the first round)."""
        n = self.n_joints
        limits = ("robot", "joint_limits")
        per_joint = {
            ("robot", "link_masses_kg"): self.link_masses_kg,
            ("robot", "com_fraction"): self.com_fraction,
            ("robot", "link_inertias_zz_kg_m2"): self.link_inertias_zz_kg_m2,
            (*limits, "lower_deg"): self.joint_limits.lower_deg,
            (*limits, "upper_deg"): self.joint_limits.upper_deg,
            (*limits, "velocity_rad_s"): self.joint_limits.velocity_rad_s,
            (*limits, "torque_Nm"): self.joint_limits.torque_Nm,
            ("start", "q_deg"): problem.start.q_deg,
        }
        issues = [
            Issue(loc, f"has {len(value)} values but the arm has {n} joints", see=(("robot", "link_lengths_m"),),
                  line_last=True)
            for loc, value in per_joint.items() if isinstance(value, list) and len(value) != n
        ]
        if n not in SUPPORTED_PLANAR_LINKS:
            issues.append(Issue(("robot", "link_lengths_m"), f"has {n} link{'s' if n != 1 else ''}; hatopt plans "
                                f"planar arms of 2 or 3 links (the goal's IK is closed form for those); an arm of "
                                f"another size can come from example-robot-data (robot.type)"))
        issues += shared
        if issues:
            raise Issues(issues)

        def at(field: str, i: int) -> tuple:
            return (*limits, field, i) if isinstance(getattr(self.joint_limits, field), list) else (*limits, field)

        lower = _joint_array(self.joint_limits.lower_deg, n)
        upper = _joint_array(self.joint_limits.upper_deg, n)
        for i in range(n):
            if lower[i] >= upper[i]:
                issues.append(Issue(at("lower_deg", i), f"joint {i + 1} lower limit {lower[i]:g} deg is not below "
                                                        f"its upper limit {upper[i]:g} deg",
                                    see=(at("upper_deg", i),)))
        if issues:
            raise Issues(issues)
        q0 = problem.start.q_deg
        for i in range(n):
            if not lower[i] <= q0[i] <= upper[i]:
                side = "lower_deg" if q0[i] < lower[i] else "upper_deg"
                issues.append(Issue(("start", "q_deg", i), f"joint {i + 1} starts at {q0[i]:g} deg, outside its "
                                                           f"limits [{lower[i]:g}, {upper[i]:g}] deg",
                                    see=(at(side, i),)))
        if issues:
            raise Issues(issues)


class Grasp(Strict):
    """A frame in the robot's ``tip_frame``: position (m) and roll-pitch-yaw (deg, as SpatialGoal)."""

    position_m: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)
    rpy_deg: tuple[Finite, Finite, Finite] = (0.0, 0.0, 0.0)

    def placement(self) -> pin.SE3:
        return pin.SE3(pin.rpy.rpyToMatrix(*np.radians(self.rpy_deg)), np.asarray(self.position_m, float))


class LoadedArm(Strict):
    """An arm cut out of a robot of ``example-robot-data`` (a humanoid's arm, a manipulator).

    ``joints`` move; every other joint, the floating base included, stays at the robot's
    reference configuration. Limits are the URDF's; the world frame is the robot's, z up.
    """

    kind: ClassVar[str] = "spatial"
    planar: ClassVar[bool] = False

    type: Literal["example-robot-data"]
    name: str  # as for example_robot_data.load, e.g. talos, g1, panda
    joints: list[str] = Field(min_length=1, max_length=MAX_LINKS)
    tip_frame: str  # the frame holding the hat (the gripper frame is here, or at grasp in it)
    # where the hat's brim edge is held, in tip_frame (e.g. between the fingertips): the gripper
    # frame of the hat's conventions (x along the brim to the crown's axis, the crown on -y)
    grasp: Grasp | None = None
    # the URDF's velocity limits, capped at this (one value or one per joint): a humanoid's URDF may
    # allow speeds no one puts a hat on with (G1: 22-37 rad/s), which a coarse mesh then exploits
    velocity_cap_rad_s: PerJoint(Positive) | None = None

    @property
    def n_joints(self) -> int:
        return len(self.joints)

    def controls_orientation(self) -> bool:
        """An arm in 3-D sets a full orientation with six joints or more."""
        return self.n_joints >= 6

    def build_model(self, payload: Payload | None, name: str) -> pin.Model:
        """The arm cut out of the robot, with the hat at the tip frame (see ``robots.loaded_arm``)."""
        grasp = None if self.grasp is None else self.grasp.placement()
        model = loaded_arm(self.name, self.joints, self.tip_frame, payload, grasp)
        if self.velocity_cap_rad_s is not None:
            model.velocityLimit = np.minimum(model.velocityLimit, _joint_array(self.velocity_cap_rad_s, self.n_joints))
        return model

    def check(self, problem: Problem, shared: list[Issue]) -> None:
        """Raise :class:`Issues` for unknown joints or frames, a start of the wrong length or outside
        the URDF's limits, and obstacles (planar-only for now)."""
        issues = []
        try:
            movable = example_robot_joints(self.name)
        except Exception as exc:  # noqa: BLE001 - an unknown name; the loader's message lists the robots
            raise Issues([Issue(("robot", "name"), one_line(str(exc))[:300])]) from None
        for i, joint in enumerate(self.joints):
            if joint not in movable:
                hint = closest(joint, movable)
                issues.append(Issue(("robot", "joints", i), f"{self.name} has no joint {joint!r}"
                                    + (f"; did you mean {hint!r}?" if hint else "")))
        if len(set(self.joints)) != len(self.joints):
            issues.append(Issue(("robot", "joints"), "lists a joint twice"))
        if isinstance(self.velocity_cap_rad_s, list) and len(self.velocity_cap_rad_s) != self.n_joints:
            issues.append(Issue(("robot", "velocity_cap_rad_s"), f"has {len(self.velocity_cap_rad_s)} values but the "
                                                                 f"arm has {self.n_joints} joints"))
        if len(problem.start.q_deg) != self.n_joints:
            issues.append(Issue(("start", "q_deg"), f"has {len(problem.start.q_deg)} values but the arm has "
                                                    f"{self.n_joints} joints", see=(("robot", "joints"),),
                                line_last=True))
        if problem.scene is not None:
            issues.append(Issue(("scene",), "obstacles are supported for planar arms only (for now)"))
        issues += shared
        if issues:
            raise Issues(issues)
        try:
            model = problem.build_model()
        except ValueError as exc:
            raise Issues([Issue(("robot", "tip_frame"), str(exc))]) from None
        q0 = np.radians(np.asarray(problem.start.q_deg, float))
        for i in range(self.n_joints):
            low, high = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if not low - 1e-9 <= q0[i] <= high + 1e-9:
                issues.append(Issue(("start", "q_deg", i), f"joint {self.joints[i]} starts at "
                                    f"{math.degrees(q0[i]):g} deg, outside its URDF limits "
                                    f"[{math.degrees(low):.4g}, {math.degrees(high):.4g}] deg"))
        if issues:
            raise Issues(issues)


def _robot_kind(value: Any) -> str:
    """``<spatial>`` for ``type: example-robot-data``, else ``<planar>`` (whose errors then name the field)."""
    return "<spatial>" if isinstance(value, dict) and value.get("type") == "example-robot-data" else "<planar>"


Robot = Annotated[Union[Annotated[PlanarArm, Tag("<planar>")], Annotated[LoadedArm, Tag("<spatial>")]],
                  Discriminator(_robot_kind)]


# ----------------------------------------------------------------------------- hat, start, goal


class Start(Strict):
    q_deg: list[Finite]



class PlanarGoal(Strict):
    """Gripper pose at the end, at rest: a position in the plane and the last link's angle.

    ``frame`` is ``gripper`` (the tip of the last link) or ``hat`` (the same place, named
    after the payload; only with a hat of positive mass).
    """

    kind: ClassVar[str] = "planar"

    frame: Literal["gripper", "hat"] = "gripper"
    position_m: tuple[Finite, Finite]
    orientation_deg: Finite
    # "best": the baseline takes the branch nearest the start, the optimiser starts from every
    # admissible branch and keeps the best (see ``multistart``); a named branch is honoured
    ik_branch: Literal["best", "closest", "elbow-up", "elbow-down"] = "best"

    def rotation(self) -> np.ndarray:
        """The goal orientation as a rotation about z."""
        return pin.utils.rotate("z", math.radians(self.orientation_deg))


class SpatialGoal(Strict):
    """The gripper's pose at the end, at rest, in the world frame: position and roll-pitch-yaw
    (rotation R = Rz(yaw) Ry(pitch) Rx(roll), as ``pinocchio.rpy.rpyToMatrix``)."""

    kind: ClassVar[str] = "spatial"

    frame: Literal["gripper", "hat"] = "gripper"
    position_m: tuple[Finite, Finite, Finite]
    rpy_deg: tuple[Finite, Finite, Finite]
    # numerical IK: "closest" the solution nearest the start; "best": the baseline takes that one,
    # the optimiser starts from every distinct solution found and keeps the best (``multistart``)
    ik_branch: Literal["best", "closest"] = "best"

    def rotation(self) -> np.ndarray:
        return pin.rpy.rpyToMatrix(*np.radians(self.rpy_deg))


class PlaceOnGoal(Strict):
    """The hat put on a head: an obstacle of the scene (planar arms, ``hatopt.placement``) or a link
    of the humanoid with collision meshes (arms in 3-D, ``hatopt.body.resting``). The resting
    pose follows from the geometry, and the motion ends with a descent along the crown's axis.
    In 3-D, ``grasp_yaw_deg`` is the world yaw of the gripper's x axis (from the grip to the
    crown's axis) at rest: the side the arm holds the hat from.

    ``descent_m``: the final stretch over which the crown's axis stays within ``lateral_tol_m`` of
    its resting line (checked by ``verify``); the optimiser imposes it over the last
    ``descent_time_fraction`` of the motion, starting at least ``descent_m`` above the rest.
    """

    kind: ClassVar[str] = "planar"
    frame: ClassVar[str] = GRIPPER_FRAME

    place_on: str  # an obstacle's name in scene.obstacles; in 3-D a link of the robot (head_2_link)
    grasp_yaw_deg: Finite | None = None  # 3-D only; default 0 (the grip on the -x side, behind the head)

    @model_serializer(mode="wrap")
    def _without_absent_yaw(self, handler):  # a planar goal dumps as before (no grasp_yaw_deg: null)
        data = handler(self)
        if data.get("grasp_yaw_deg", 0) is None:
            data.pop("grasp_yaw_deg")
        return data
    descent_m: Positive = 0.05
    lateral_tol_m: Positive = 0.002
    descent_time_fraction: Annotated[float, StrictValue(), Field(gt=0, lt=1)] = 0.25
    ik_branch: Literal["best", "closest", "elbow-up", "elbow-down"] = "best"  # as PlanarGoal.ik_branch
    _rest: Any = PrivateAttr(default=None)

    @property
    def resting(self):
        """The :class:`~hatopt.placement.Resting` pose, set when the problem is validated."""
        if self._rest is None:
            raise RuntimeError("the resting pose is computed by Problem validation")
        return self._rest

    @property
    def position_m(self) -> tuple[float, float]:
        return self.resting.gripper_position_m

    @property
    def orientation_deg(self) -> float:
        return self.resting.gripper_orientation_deg

    def rotation(self) -> np.ndarray:
        if hasattr(self.resting, "rotation"):  # in 3-D
            return self.resting.rotation()
        return pin.utils.rotate("z", math.radians(self.orientation_deg))


class _PlanarGoalInput(dict):
    """A goal section read for a planar arm (the goal's type follows the robot's)."""


class _SpatialGoalInput(dict):
    """A goal section read for an arm in 3-D."""


def _goal_kind(value: Any) -> str:
    if isinstance(value, PlaceOnGoal) or (isinstance(value, dict) and "place_on" in value):
        return "<place_on>"
    return "<spatial>" if isinstance(value, (_SpatialGoalInput, SpatialGoal)) else "<planar>"


Goal = Annotated[Union[Annotated[PlanarGoal, Tag("<planar>")], Annotated[SpatialGoal, Tag("<spatial>")],
                       Annotated[PlaceOnGoal, Tag("<place_on>")]],
                 Discriminator(_goal_kind)]


@dataclass(frozen=True)
class FixedDuration:
    """The motion takes exactly ``seconds``."""

    seconds: float


@dataclass(frozen=True)
class FreeDuration:
    """Minimum time: the duration is a variable within ``bounds_s``."""

    bounds_s: tuple[float, float]


# ----------------------------------------------------------------------------- how to solve and check


class Discretisation(Strict):
    """How the motion is discretised: the collocation scheme (see ``schemes``) and the mesh."""

    method: Literal["hermite-simpson", "trapezoidal", "radau"] = "hermite-simpson"
    degree: Annotated[int, StrictValue(), Field(ge=1, le=9)] = 3  # Radau only: polynomial degree of the states
    intervals: Annotated[int, StrictValue(), Field(ge=2, le=MAX_INTERVALS)] = 50
    # the limits between the nodes (Bernstein rows): "all" on every interval; "lazy" only where they
    # can bind, adding the ones the plan breaks (planners.lazy_limits; faster on some problems,
    # slower on others: docs/reference-transcription.md)
    limits_between_nodes: Literal["all", "lazy"] = "all"
    # the joint torques: "variables" tied to the motion by inverse-dynamics rows (a sparser Hessian,
    # a third faster per iteration on the planar arms), or "expressions" RNEA(q, v, a) substituted
    # (on talos_hat, with its body's clearance rows, Ipopt converges only this way)
    torques: Literal["variables", "expressions"] = "variables"


class Objective(Strict):
    """Weights of the named cost terms; each integral is divided by its value on the baseline.
    All of effort, power and jerk 0 is refused for a fixed duration (Problem checks it); with a
    free duration it asks for the pure minimum time."""

    effort: NonNegative = 1.0  # integral of sum tau_i^2 dt
    power: NonNegative = 0.0  # integral of sum (tau_i v_i)^2 dt, a smooth stand-in for energy
    # integral of sum (da_i/dt)^2 dt: a real cost term, off by default. (It used to default to a
    # 1e-4 "regulariser"; that moved the minimum-effort optimum by 5-6 % on hat_3r and 80 % on
    # a 3R arm with weaker motors; see docs/objective.md.)
    jerk: NonNegative = 0.0
    # with ``duration_s: free`` the objective is T plus this factor times the terms above, effort
    # and power normalised by the limits (sum tau_max^2, sum (tau_max v_max)^2) so that each is at
    # most T: the duration found exceeds the minimum time by at most this factor times
    # (effort + power weights), 0.1 % by default, whatever the baseline or the duration bounds
    free_time_regulariser: NonNegative = 1e-3


class Verify(Strict):
    """Tolerances of the independent checks (see ``verify``)."""

    samples_per_interval: Annotated[int, StrictValue(), Field(ge=10, le=1000)] = 20
    limit_rel_tol: Positive = 1e-6
    position_tol_m: Positive = 1e-6
    orientation_tol_rad: Positive = 1e-6
    defect_tol: Positive = 1e-4  # max per-interval re-integration gap in rad or rad/s
    rk4_step_s: Positive = 1e-3


class MultiStart(Strict):
    """Several warm starts on the file's mesh, the best converged optimum kept and refined
    (see ``planners.multistart``): the quintic to each admissible IK branch, plus perturbed ones."""

    perturbed: Annotated[int, StrictValue(), Field(ge=0, le=32)] = 2  # perturbed quintics
    # processes, used when a solve takes longer than building the NLP in a fresh process
    workers: Annotated[int, StrictValue(), Field(ge=1, le=64)] = 2
    budget_s: Positive = 60.0  # wall time for the starts after the first; later ones are skipped
    seed: Annotated[int, StrictValue(), Field(ge=0)] = 0  # of the perturbations


class Refine(Strict):
    """Mesh refinement (see ``refine``): split intervals until each one re-integrates accurately."""

    tolerance: Positive = 1e-5  # largest per-interval re-integration gap allowed, rad or rad/s
    max_rounds: Annotated[int, StrictValue(), Field(ge=1, le=20)] = 6
    max_intervals: Annotated[int, StrictValue(), Field(ge=2, le=MAX_INTERVALS)] = 800




def _solver_model():
    """The ``solver:`` section, with one option mapping per registered backend (``solver.ipopt``, ...)."""
    names = tuple(BACKENDS)

    def options_match_backend(self):
        for name in names:
            if name != self.backend and getattr(self, name):
                raise ValueError(f"solver.{name} options are given but solver.backend is {self.backend}")
        issues = [Issue(("solver", self.backend, key), reason)
                  for key, reason in BACKENDS[self.backend].option_issues(getattr(self, self.backend))]
        if issues:
            raise Issues(issues)
        return self

    return create_model(
        "Solver",
        __base__=Strict,
        __doc__="The NLP solver (a backend of ``planners.backends``, Ipopt by default), with its options "
                "passed as they are (``solver.ipopt``, ``solver.fatrop``).",
        __validators__={"_options_match_backend": model_validator(mode="after")(options_match_backend)},
        backend=(Literal[names], "ipopt"),
        # NLP functions as C, compiled once, cached on disk (with refine: every mesh compiles once)
        compile=(Annotated[bool, StrictValue()], False),
        max_iter=(Annotated[int, StrictValue(), Field(ge=1, le=100_000)], 3000),
        **{name: (dict[str, IpoptValue], {}) for name in names},
    )


Solver = _solver_model()


# ----------------------------------------------------------------------------- the problem


class Problem(Strict):
    name: str | None = None  # default: the file's stem
    description: str = ""
    robot: Robot
    hat: Hat | None = Hat()  # a planar arm holds the default hat; an arm in 3-D none unless given
    start: Start
    goal: Goal  # PlanarGoal or SpatialGoal, following robot.type
    duration_s: Duration  # "free": minimum time within duration_bounds_s
    duration_bounds_s: tuple[Positive, Positive] = (0.05, 20.0)
    transcription: Discretisation = Discretisation()
    objective: Objective = Objective()
    solver: Solver = Solver()
    verify: Verify = Verify()
    # without the key: refine until the re-integration gate passes (see _default_refinement);
    # ``refine: false`` (or null): one solve on the file's mesh, whatever the gate says
    refine: Refine | None = None
    # several warm starts, the best optimum kept (MultiStart); ``multistart: false``: one start
    multistart: MultiStart | None = MultiStart()
    scene: Scene | None = None  # obstacles the arm and hat must clear (see ``checks.geometry``); none by default

    @model_validator(mode="before")
    @classmethod
    def _goal_follows_robot(cls, data):
        """Tag the goal section with the robot's type, and default the hat by it."""
        if not isinstance(data, dict):
            return data
        spatial = _robot_kind(data.get("robot")) == "<spatial>"
        data = dict(data)
        if isinstance(data.get("goal"), dict):
            data["goal"] = (_SpatialGoalInput if spatial else _PlanarGoalInput)(data["goal"])
        if spatial and "hat" not in data:
            data["hat"] = None
        return data

    @model_validator(mode="before")
    @classmethod
    def _default_refinement(cls, data):
        """A file without ``refine`` gets mesh refinement to the gate's own tolerance
        (``verify.defect_tol``); ``refine: false`` or ``null`` switches it off, ``true`` takes
        the defaults. The optimum of the stated objective has features narrower than the default
        mesh (on hat_3r the wrist reaches its velocity limit within 0.03 s of the start, shorter
        than one of the 50 intervals), which only a finer mesh resolves without a regulariser
        bending the optimum (docs/objective.md). A plan that already passes the gate on the
        file's mesh is solved once, as before."""
        if not isinstance(data, dict):
            return data
        if data.get("multistart") is False:
            data = {**data, "multistart": None}
        elif data.get("multistart") is True:
            data = {**data, "multistart": MultiStart()}
        if "refine" not in data:
            verify = data.get("verify")
            tolerance = verify.get("defect_tol") if isinstance(verify, dict) else getattr(verify, "defect_tol", None)
            if isinstance(tolerance, bool) or not isinstance(tolerance, (int, float)) \
                    or not 0 < tolerance < float("inf"):
                tolerance = Verify.model_fields["defect_tol"].default  # a bad value is reported under verify
            return {**data, "refine": Refine(tolerance=float(tolerance))}
        if data["refine"] is False:
            return {**data, "refine": None}
        if data["refine"] is True:
            return {**data, "refine": Refine()}
        return data

    @field_validator("name", mode="before")
    @classmethod
    def _safe_name(cls, value):
        if isinstance(value, str) and (
            not value or any(c in value for c in "/\\") or value.startswith(".")
            or any(not c.isprintable() for c in value) or len(value) > MAX_NAME_CHARS
        ):
            raise ValueError(f"must be a plain folder name (no slashes, no control characters, not starting "
                             f"with '.', at most {MAX_NAME_CHARS} characters), got {shown(value)}")
        return value

    @model_validator(mode="after")
    def _consistent(self):
        shared = self._goal_and_duration_issues() + self._hat_and_placement_issues()
        self.robot.check(self, shared)
        return self

    def _hat_and_placement_issues(self) -> list[Issue]:
        """The hat's own cross-field checks, and for ``goal.place_on`` its resting pose (set on the goal)."""
        from hatopt.placement import placement_issues

        scene_thickness = self.scene.brim_thickness_m if self.scene is not None else None
        issues = hat_issues(self.hat, scene_thickness)
        if not issues and isinstance(self.goal, PlaceOnGoal):
            issues = placement_issues(self)
        return issues

    def _goal_and_duration_issues(self) -> list[Issue]:
        """The checks every robot type shares: a hat to name as the goal frame, a cost to minimise,
        ordered duration bounds."""
        issues = []
        if self.goal.frame == PAYLOAD_FRAME and (self.hat is None or self.hat.mass() <= 0):
            issues.append(Issue(("goal", "frame"), f"frame '{PAYLOAD_FRAME}' needs a hat with mass_kg > 0; "
                                                   f"use '{GRIPPER_FRAME}'", see=(("hat",),)))
        objective = self.objective
        if self.duration_s != "free" and objective.effort + objective.power + objective.jerk <= 0:
            issues.append(Issue(("objective", "effort"), "effort, power and jerk weights are all 0: a fixed-duration "
                                                         "plan needs a cost (duration_s: free minimises T alone)"))
        low, high = self.duration_bounds_s
        if low >= high:
            issues.append(Issue(("duration_bounds_s",), f"lower bound {low:g} s is not below the upper bound "
                                                        f"{high:g} s"))
        return issues

    @property
    def duration(self) -> FixedDuration | FreeDuration:
        """The duration policy: a fixed number of seconds, or free (minimum time) within the bounds."""
        if self.duration_s == "free":
            return FreeDuration(tuple(self.duration_bounds_s))
        return FixedDuration(float(self.duration_s))

    @property
    def q_start(self) -> np.ndarray:
        return np.radians(np.asarray(self.start.q_deg, float))

    def payload(self) -> Payload | None:
        """The hat as a rigid body held by the gripper, or None without one (or a massless one)."""
        hat = self.hat
        if hat is None:
            return None
        mass, com, inertia = hat.mass_properties(self.scene.brim_thickness_m if self.scene is not None else None)
        return Payload(mass, com, inertia) if mass > 0 else None

    def hat_section(self):
        """The hat's resolved shape (:class:`~hatopt.problem.hat.HatSection`), or None without a hat."""
        if self.hat is None:
            return None
        return self.hat.section(self.scene.brim_thickness_m if self.scene is not None else None)

    def build_model(self) -> pin.Model:
        """The problem's arm, hat and limits as one ``pinocchio.Model`` (built by the robot section)."""
        return self.robot.build_model(self.payload(), self.name or "problem")
