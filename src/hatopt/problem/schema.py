"""Problem files: the YAML schema, its documented defaults, loading and validation.

A problem file says which arm, which hat, where the arm starts, where the hat must end,
within which limits and how long, and how to transcribe and solve it. The arm is planar
(built from link lengths: :class:`Problem`) or cut out of an ``example-robot-data`` robot
(``robot.type: example-robot-data``: :class:`SpatialProblem`, with a goal pose in 3-D). Every field is
typed (pydantic), unknown keys are refused with the closest valid name suggested, and
every error names the file, the field, the YAML line and the reason, raised as one
:class:`ProblemError` so the CLI can print it without a traceback (exit code 2)::

    problems/x.yaml: robot.link_lengths_m.1 (line 13): must be greater than 0 (got -0.3)

Several errors are joined by ``"; "`` on the same line, at most :data:`MAX_ERRORS_SHOWN`
of them followed by ``"and N more"``.

Units are SI; angles are radians inside hatopt, and a key that takes degrees says so
in its name (``start_deg``, ``orientation_deg``, ``lower_deg``).

What counts as a value of each type (decided here, on purpose stricter than pydantic's
lax mode, which would silently turn ``"2.0"`` into 2.0 and ``true`` into 1.0):

* **numbers** are YAML numbers: ``2``, ``2.0``, ``-0.3``, ``2.0e-4`` and also ``1e-3``
  (YAML 1.2 spelling, which PyYAML's YAML 1.1 resolver would read as a string). A quoted
  number (``"2.0"``) is a string and is refused with "expected a number"; so is a boolean
  (``true``/``false``, and YAML 1.1's ``yes``/``no``/``on``/``off``). Integers are accepted
  where a real number belongs. ``.nan`` and ``.inf`` are refused everywhere.
* **whole numbers** (``intervals``, ``max_iter``, ...) are written without a decimal point:
  ``50``, not ``50.0`` or ``"50"``.
* **text** fields refuse numbers and booleans (``name: 123`` is an error, quote it).
* **lists** are YAML sequences; a mapping or a scalar where a list belongs is refused.
  Per-joint values take one number (for all joints) or a list with one per joint.
* ``solver.ipopt`` values are numbers or strings passed to Ipopt as they are; a YAML
  boolean there becomes Ipopt's ``"yes"``/``"no"``.

The reader is defensive, so that any file, however malformed or hostile, gets one clear
message and never a traceback, a hang or unbounded memory:

* files above :data:`MAX_FILE_BYTES` are refused by size before being read (and reading a
  device or a pipe stops after that many bytes); bytes that are not UTF-8 are refused with
  their line and column;
* the YAML event stream is scanned first, without building anything: more than
  :data:`MAX_YAML_NODES` values once aliases are expanded ("billion laughs"), nesting
  deeper than :data:`MAX_YAML_DEPTH` and aliases that contain themselves are refused
  before the document is composed or constructed;
* only plain YAML values are accepted: a tag such as ``!!python/object`` is refused (the
  safe loader would never build such an object anyway), and so is a key given twice in
  one mapping (PyYAML would silently keep the last), naming both lines;
* absurd sizes are refused before any model is built: at most :data:`MAX_LINKS` links and
  :data:`MAX_INTERVALS` collocation intervals.
"""

from __future__ import annotations

import contextvars
import difflib
import math
import re
from dataclasses import dataclass
from pathlib import Path
from typing import Annotated, Any, Literal, Union, get_args, get_origin

import numpy as np
from pydantic import (
    BaseModel,
    Field,
    ValidationError,
    field_validator,
    model_validator,
)

from hatopt.problem.obstacles import Scene
from hatopt.model.robots import GRIPPER_FRAME, PAYLOAD_FRAME, Payload, example_robot_joints, loaded_arm, planar_arm
from hatopt.problem.yaml_reader import (  # noqa: F401 - ProblemError and the limits stay importable from here
    MAX_ERRORS_SHOWN,
    MAX_FILE_BYTES,
    MAX_YAML_DEPTH,
    MAX_YAML_NODES,
    ProblemError,
    decode_utf8,
    dotted,
    joined,
    one_line,
    read_yaml,
    short,
    shown,
    Where,
)
from hatopt.problem.types import (  # noqa: F401 - re-exported: the schema's building blocks
    Duration,
    Finite,
    Fraction,
    IpoptValue,
    NonNegative,
    Number,
    PerJoint,
    Positive,
    Strict,
    StrictValue,
)

MAX_INTERVALS = 5000  # beyond this the NLP would not fit the 2-core machines this runs on
MAX_LINKS = 12  # the planar arms hatopt builds; more is a typo, not a robot
MAX_NAME_CHARS = 100  # problem names become folder names

class JointLimits(Strict):
    """Per-joint limits; each is one value for all joints or a list with one per joint."""

    lower_deg: PerJoint(Finite) = -180.0
    upper_deg: PerJoint(Finite) = 180.0
    velocity_rad_s: PerJoint(Positive) = 3.0
    torque_Nm: PerJoint(Positive) = 10.0


class Robot(Strict):
    """A planar n-link arm (joints about z, gravity in the plane)."""

    type: Literal["planar"] = "planar"
    link_lengths_m: list[Positive] = Field(min_length=1, max_length=MAX_LINKS)
    link_masses_kg: list[Positive] | None = None  # default: robots.DEFAULT_LINEAR_DENSITY x length
    com_fraction: PerJoint(Fraction) = 0.5
    link_inertias_zz_kg_m2: list[NonNegative] | None = None  # default: uniform rod m L^2 / 12
    gravity_m_s2: tuple[Finite, Finite, Finite] = (0.0, -9.81, 0.0)
    joint_limits: JointLimits = JointLimits()

    @property
    def n_joints(self) -> int:
        return len(self.link_lengths_m)


class Hat(Strict):
    """The payload held at the brim's edge; the brim lies along the gripper's x axis."""

    mass_kg: NonNegative = 0.1
    com_m: tuple[Finite, Finite, Finite] = (0.15, -0.03, 0.0)  # in the gripper frame
    inertia_kg_m2: tuple[NonNegative, NonNegative, NonNegative] = (2e-4, 8e-4, 8e-4)  # diagonal, about the COM
    brim_width_m: Positive = 0.3
    crown_width_m: Positive = 0.16
    crown_height_m: Positive = 0.1


class Start(Strict):
    q_deg: list[Finite]


class Goal(Strict):
    """Gripper pose at the end, at rest: a position in the plane and the last link's angle.

    ``frame`` is ``gripper`` (the tip of the last link) or ``hat`` (the same place, named
    after the payload; only with a hat of positive mass).
    """

    frame: Literal["gripper", "hat"] = "gripper"
    position_m: tuple[Finite, Finite]
    orientation_deg: Finite
    ik_branch: Literal["closest", "elbow-up", "elbow-down"] = "closest"


class LoadedArm(Strict):
    """An arm cut out of a robot of ``example-robot-data`` (a humanoid's arm, a manipulator).

    ``joints`` move; every other joint, the floating base included, stays at the robot's
    reference configuration. Limits are the URDF's; the world frame is the robot's, z up.
    """

    type: Literal["example-robot-data"]
    name: str  # as for example_robot_data.load, e.g. talos, g1, panda
    joints: list[str] = Field(min_length=1, max_length=MAX_LINKS)
    tip_frame: str  # the frame holding the hat (it gets the name "gripper")

    @property
    def n_joints(self) -> int:
        return len(self.joints)


class SpatialGoal(Strict):
    """The gripper's pose at the end, at rest, in the world frame: position and roll-pitch-yaw
    (rotation R = Rz(yaw) Ry(pitch) Rx(roll), as ``pinocchio.rpy.rpyToMatrix``)."""

    frame: Literal["gripper", "hat"] = "gripper"
    position_m: tuple[Finite, Finite, Finite]
    rpy_deg: tuple[Finite, Finite, Finite]
    ik_branch: Literal["closest"] = "closest"  # numerical IK: the solution nearest the start


class Transcription(Strict):
    """How the motion is discretised: the collocation scheme (see ``schemes``) and the mesh."""

    method: Literal["hermite-simpson", "trapezoidal", "radau"] = "hermite-simpson"
    degree: Annotated[int, StrictValue(), Field(ge=1, le=9)] = 3  # Radau only: polynomial degree of the states
    intervals: Annotated[int, StrictValue(), Field(ge=2, le=MAX_INTERVALS)] = 50


class Objective(Strict):
    """Weights of the named cost terms; each integral is divided by its value on the baseline."""

    effort: NonNegative = 1.0  # integral of sum tau_i^2 dt
    power: NonNegative = 0.0  # integral of sum (tau_i v_i)^2 dt, a smooth stand-in for energy
    # integral of sum (da_i/dt)^2 dt. The small default is a regulariser: without it the
    # minimum-effort plan lets the accelerations ring between knots and midpoints (a mode
    # Hermite–Simpson barely sees), which the re-integration check rejects. Its cost in
    # effort: docs/measurements.md; 0 switches it off.
    jerk: NonNegative = 1e-4
    # with ``duration_s: free`` the objective is T (normalised by the baseline's duration) plus
    # the terms above multiplied by this factor, a small regulariser that makes the optimum unique
    free_time_regulariser: NonNegative = 1e-2

    @model_validator(mode="after")
    def _some_cost(self):
        if self.effort + self.power + self.jerk <= 0:  # a fixed-duration plan needs some cost
            raise ValueError("at least one objective weight must be positive")
        return self


class Solver(Strict):
    """The NLP solver: Ipopt (the reference, the default) or Fatrop (exploits the optimal-control
    structure: the same NLP stated stage by stage), with options passed as they are."""

    backend: Literal["ipopt", "fatrop"] = "ipopt"
    compile: Annotated[bool, StrictValue()] = False  # NLP functions as C, compiled once, cached on disk
    # (with refine: every mesh is a new NLP and compiles once)
    max_iter: Annotated[int, StrictValue(), Field(ge=1, le=100_000)] = 3000
    ipopt: dict[str, IpoptValue] = {}  # passed to Ipopt as-is, e.g. {tol: 1e-9, mu_strategy: adaptive}
    fatrop: dict[str, IpoptValue] = {}  # passed to Fatrop as-is, e.g. {mu_init: 1e-2}

    @model_validator(mode="after")
    def _options_match_backend(self):
        if self.backend == "ipopt" and self.fatrop:
            raise ValueError("solver.fatrop options are given but solver.backend is ipopt")
        if self.backend == "fatrop" and self.ipopt:
            raise ValueError("solver.ipopt options are given but solver.backend is fatrop")
        return self


class Verify(Strict):
    """Tolerances of the independent checks (see ``verify``)."""

    samples_per_interval: Annotated[int, StrictValue(), Field(ge=10, le=1000)] = 20
    limit_rel_tol: Positive = 1e-6
    position_tol_m: Positive = 1e-6
    orientation_tol_rad: Positive = 1e-6
    defect_tol: Positive = 1e-4  # max per-interval re-integration gap in rad or rad/s
    rk4_step_s: Positive = 1e-3


class Refine(Strict):
    """Mesh refinement (see ``refine``): split intervals until each one re-integrates accurately."""

    tolerance: Positive = 1e-5  # largest per-interval re-integration gap allowed, rad or rad/s
    max_rounds: Annotated[int, StrictValue(), Field(ge=1, le=20)] = 6
    max_intervals: Annotated[int, StrictValue(), Field(ge=2, le=MAX_INTERVALS)] = 800


@dataclass(frozen=True)
class _Issue:
    """One cross-field problem found by :meth:`Problem._consistent`, located in the file by ``loc``."""

    loc: tuple
    message: str
    see: tuple = ()  # other fields the message refers to; their lines are added to the message
    line_last: bool = False  # "field: message (line N)" instead of "field (line N): message"

    def __str__(self) -> str:
        return f"{dotted(self.loc)}: {self.message}"


class _Issues(ValueError):
    """Every cross-field problem at once; ``str`` is readable without the YAML line map."""

    def __init__(self, issues: list[_Issue]):
        super().__init__("; ".join(map(str, issues)))
        self.issues = issues


class Problem(Strict):
    name: str | None = None  # default: the file's stem
    description: str = ""
    robot: Robot
    hat: Hat | None = Hat()
    start: Start
    goal: Goal
    duration_s: Duration  # "free": minimum time within duration_bounds_s
    duration_bounds_s: tuple[Positive, Positive] = (0.05, 20.0)
    transcription: Transcription = Transcription()
    objective: Objective = Objective()
    solver: Solver = Solver()
    verify: Verify = Verify()
    refine: Refine | None = None  # off by default: one solve on the uniform mesh
    scene: Scene | None = None  # obstacles the arm and hat must clear (see ``geometry``); none by default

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
        n = self.robot.n_joints
        limits = ("robot", "joint_limits")
        per_joint = {
            ("robot", "link_masses_kg"): self.robot.link_masses_kg,
            ("robot", "com_fraction"): self.robot.com_fraction,
            ("robot", "link_inertias_zz_kg_m2"): self.robot.link_inertias_zz_kg_m2,
            (*limits, "lower_deg"): self.robot.joint_limits.lower_deg,
            (*limits, "upper_deg"): self.robot.joint_limits.upper_deg,
            (*limits, "velocity_rad_s"): self.robot.joint_limits.velocity_rad_s,
            (*limits, "torque_Nm"): self.robot.joint_limits.torque_Nm,
            ("start", "q_deg"): self.start.q_deg,
        }
        issues = [
            _Issue(loc, f"has {len(value)} values but the arm has {n} joints", see=(("robot", "link_lengths_m"),),
                   line_last=True)
            for loc, value in per_joint.items() if isinstance(value, list) and len(value) != n
        ]
        issues += self._goal_and_duration_issues()
        if issues:
            raise _Issues(issues)

        def at(field: str, i: int) -> tuple:
            return (*limits, field, i) if isinstance(getattr(self.robot.joint_limits, field), list) else (*limits, field)

        lower = self._joint_array(self.robot.joint_limits.lower_deg)
        upper = self._joint_array(self.robot.joint_limits.upper_deg)
        for i in range(n):
            if lower[i] >= upper[i]:
                issues.append(_Issue(at("lower_deg", i), f"joint {i + 1} lower limit {lower[i]:g} deg is not below "
                                                         f"its upper limit {upper[i]:g} deg",
                                     see=(at("upper_deg", i),)))
        if issues:
            raise _Issues(issues)
        q0 = self.start.q_deg
        for i in range(n):
            if not lower[i] <= q0[i] <= upper[i]:
                side = "lower_deg" if q0[i] < lower[i] else "upper_deg"
                issues.append(_Issue(("start", "q_deg", i), f"joint {i + 1} starts at {q0[i]:g} deg, outside its "
                                                            f"limits [{lower[i]:g}, {upper[i]:g}] deg",
                                     see=(at(side, i),)))
        if issues:
            raise _Issues(issues)
        return self

    def _goal_and_duration_issues(self) -> list[_Issue]:
        """The checks every problem type shares: a hat to name as the goal frame, ordered duration bounds."""
        issues = []
        if self.goal.frame == PAYLOAD_FRAME and (self.hat is None or self.hat.mass_kg <= 0):
            issues.append(_Issue(("goal", "frame"), f"frame '{PAYLOAD_FRAME}' needs a hat with mass_kg > 0; "
                                                    f"use '{GRIPPER_FRAME}'", see=(("hat",),)))
        low, high = self.duration_bounds_s
        if low >= high:
            issues.append(_Issue(("duration_bounds_s",), f"lower bound {low:g} s is not below the upper bound "
                                                         f"{high:g} s"))
        return issues

    def _payload(self) -> Payload | None:
        """The hat as a rigid body held by the gripper, or None without one (or a massless one)."""
        hat = self.hat
        return Payload(hat.mass_kg, hat.com_m, np.diag(hat.inertia_kg_m2)) if hat is not None and hat.mass_kg > 0 \
            else None

    def _joint_array(self, value) -> np.ndarray:
        return np.broadcast_to(np.asarray(value, float), (self.robot.n_joints,)).copy()

    @property
    def duration_free(self) -> bool:
        return self.duration_s == "free"

    @property
    def lower_rad(self) -> np.ndarray:
        return np.radians(self._joint_array(self.robot.joint_limits.lower_deg))

    @property
    def upper_rad(self) -> np.ndarray:
        return np.radians(self._joint_array(self.robot.joint_limits.upper_deg))

    @property
    def velocity_limit(self) -> np.ndarray:
        return self._joint_array(self.robot.joint_limits.velocity_rad_s)

    @property
    def torque_limit(self) -> np.ndarray:
        return self._joint_array(self.robot.joint_limits.torque_Nm)

    @property
    def q_start(self) -> np.ndarray:
        return np.radians(np.asarray(self.start.q_deg, float))

    @property
    def goal_angle_rad(self) -> float:
        return math.radians(self.goal.orientation_deg)

    @property
    def spatial(self) -> bool:
        """Whether the arm moves in 3-D (a loaded robot) rather than in a plane."""
        return False

    def build_model(self):
        """The problem's arm, hat and limits as one ``pinocchio.Model`` (see ``robots.planar_arm``)."""
        robot = self.robot
        return planar_arm(
            robot.link_lengths_m,
            masses=robot.link_masses_kg,
            com_fractions=robot.com_fraction,
            inertias_zz=robot.link_inertias_zz_kg_m2,
            gravity=robot.gravity_m_s2,
            lower=self.lower_rad,
            upper=self.upper_rad,
            velocity_limit=self.velocity_limit,
            effort_limit=self.torque_limit,
            payload=self._payload(),
            name=self.name or "problem",
        )


class SpatialProblem(Problem):
    """A problem for an arm cut out of an example-robot-data robot, with a 3-D goal pose.

    Chosen when the file says ``robot: {type: example-robot-data, ...}``. Limits come from
    the URDF (so there is no ``robot.joint_limits``); obstacles (``scene``) are planar-only
    for now and refused here.
    """

    robot: LoadedArm
    goal: SpatialGoal
    hat: Hat | None = None

    @model_validator(mode="after")
    def _consistent(self):
        robot = self.robot
        issues = []
        try:
            movable = example_robot_joints(robot.name)
        except Exception as exc:  # noqa: BLE001 - an unknown name; the loader's message lists the robots
            raise _Issues([_Issue(("robot", "name"), one_line(str(exc))[:300])]) from None
        for i, joint in enumerate(robot.joints):
            if joint not in movable:
                hint = _closest(joint, movable)
                issues.append(_Issue(("robot", "joints", i), f"{robot.name} has no joint {joint!r}"
                                     + (f"; did you mean {hint!r}?" if hint else "")))
        if len(set(robot.joints)) != len(robot.joints):
            issues.append(_Issue(("robot", "joints"), "lists a joint twice"))
        if len(self.start.q_deg) != robot.n_joints:
            issues.append(_Issue(("start", "q_deg"), f"has {len(self.start.q_deg)} values but the arm has "
                                                     f"{robot.n_joints} joints", see=(("robot", "joints"),),
                                 line_last=True))
        if self.scene is not None:
            issues.append(_Issue(("scene",), "obstacles are supported for planar arms only (for now)"))
        issues += self._goal_and_duration_issues()
        if issues:
            raise _Issues(issues)
        try:
            model = self.build_model()
        except ValueError as exc:
            raise _Issues([_Issue(("robot", "tip_frame"), str(exc))]) from None
        q0 = self.q_start
        for i in range(robot.n_joints):
            low, high = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if not low - 1e-9 <= q0[i] <= high + 1e-9:
                issues.append(_Issue(("start", "q_deg", i), f"joint {robot.joints[i]} starts at "
                                     f"{math.degrees(q0[i]):g} deg, outside its URDF limits "
                                     f"[{math.degrees(low):.4g}, {math.degrees(high):.4g}] deg"))
        if issues:
            raise _Issues(issues)
        return self

    @property
    def spatial(self) -> bool:
        return True

    @property
    def goal_rotation(self) -> np.ndarray:
        import pinocchio as pin

        return pin.rpy.rpyToMatrix(*np.radians(self.goal.rpy_deg))

    def build_model(self):
        """The arm cut out of the robot, with the hat at the tip frame (see ``robots.loaded_arm``)."""
        return loaded_arm(self.robot.name, self.robot.joints, self.robot.tip_frame, self._payload())

    def _urdf_limit(self, name: str) -> np.ndarray:
        return np.asarray(getattr(self.build_model(), name), float)

    # the URDF's limits, as the planar problem's properties of the same names give the file's
    lower_rad = property(lambda self: self._urdf_limit("lowerPositionLimit"))
    upper_rad = property(lambda self: self._urdf_limit("upperPositionLimit"))
    velocity_limit = property(lambda self: self._urdf_limit("velocityLimit"))
    torque_limit = property(lambda self: self._urdf_limit("effortLimit"))


# the schema being validated (Problem or SpatialProblem), for the error messages' field lookups
_ROOT: contextvars.ContextVar = contextvars.ContextVar("schema_root", default=Problem)


def _root_for(data: dict) -> type[Problem]:
    """SpatialProblem when the file's robot is loaded from example-robot-data, else Problem."""
    robot = data.get("robot")
    return SpatialProblem if isinstance(robot, dict) and robot.get("type") == "example-robot-data" else Problem

# ---------------------------------------------------------------------------------------
# Messages
# ---------------------------------------------------------------------------------------





def _kind(value: Any) -> str:
    """A value as the YAML author would name it."""
    if value is None:
        return "null (an empty value)"
    if isinstance(value, bool):
        return f"the boolean {str(value).lower()}"
    if isinstance(value, str):
        return f"the string {shown(value)}"
    if isinstance(value, dict):
        return "a mapping"
    if isinstance(value, (list, tuple)):
        return f"a list of {len(value)} item{'s' if len(value) != 1 else ''}"
    return shown(value)




def _quoted_number(value: Any) -> bool:
    if not isinstance(value, str):
        return False
    try:
        float(value.replace("_", ""))
    except ValueError:
        return value.strip().lower() in {".nan", ".inf", "-.inf", "+.inf"}
    return True


def _type_hint(value: Any) -> str:
    if isinstance(value, bool):
        return " (YAML reads true/false/yes/no/on/off as booleans)"
    if _quoted_number(value):
        return "; write the number without quotes"
    return ""


def _sections() -> dict[str, list[str]]:
    """Every field name of the schema -> the dotted sections it belongs to, for "belongs under" hints."""
    found: dict[str, list[str]] = {}
    todo: list[tuple[str, type[BaseModel]]] = [("", _ROOT.get())]
    while todo:
        prefix, model = todo.pop()
        for name, info in model.model_fields.items():
            found.setdefault(name, []).append(prefix.rstrip(".") or "the top level")
            sub = _submodel(info.annotation)
            if sub is not None:
                todo.append((f"{prefix}{name}.", sub))
    return found


def _submodel(annotation) -> type[BaseModel] | None:
    candidates = [annotation, *getattr(annotation, "__args__", ())]
    return next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)


def _allowed_keys(loc: tuple) -> list[str]:
    """Field names valid at a location of the schema, for "did you mean" suggestions."""
    model: type[BaseModel] | None = _ROOT.get()
    for part in loc[:-1]:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return []
        model = _submodel(model.model_fields[part].annotation)
    return list(model.model_fields) if model is not None else []


def _closest(word: str, options: list[str]) -> str | None:
    lowered = {o.lower(): o for o in options}
    close = difflib.get_close_matches(short(word, 60).lower(), list(lowered), n=1)
    return lowered[close[0]] if close else None


def _unknown_key(loc: tuple) -> str:
    key = str(loc[-1])
    allowed = _allowed_keys(loc)
    close = _closest(key, allowed)
    if close:
        return f"unknown key; did you mean '{close}'?"
    elsewhere = [s for s in _sections().get(key, []) if s != dotted(loc[:-1])]
    if elsewhere:
        return f"unknown key here; '{one_line(key)}' belongs under {' or '.join(elsewhere)}"
    return f"unknown key; valid keys: {', '.join(allowed)}" if allowed else "unknown key"


def _reason(error: dict, loc: tuple) -> str:
    """The reason part of one pydantic error, in the words of a YAML author."""
    kind, value, ctx = error["type"], error.get("input"), error.get("ctx") or {}
    got = f" (got {shown(value)})"
    if kind == "extra_forbidden":
        return _unknown_key(loc)
    if kind == "missing":
        return "required field is missing"
    if kind == "invalid_key":
        return f"keys must be names (strings), got {_kind(value)}"
    if kind in ("float_type", "float_parsing"):
        if isinstance(value, int) and not isinstance(value, bool):
            return f"expected a number, got {shown(value)} (too large)"
        return f"expected a number, got {_kind(value)}{_type_hint(value)}"
    if kind in ("int_type", "int_parsing", "int_from_float"):
        return f"expected a whole number (like 50), got {_kind(value)}{_type_hint(value)}"
    if kind in ("string_type", "str_type"):
        hint = "; quote it" if isinstance(value, (bool, int, float)) else ""
        return f"expected text, got {_kind(value)}{hint}"
    if kind in ("list_type", "tuple_type"):
        return f"expected a list (like [1, 2] or '- ' lines), got {_kind(value)}"
    if kind in ("dict_type", "model_type", "model_attributes_type"):
        return f"expected a mapping (key: value lines), got {_kind(value)}"
    if kind in ("per_joint", "ipopt_value", "duration"):
        case = "; write free in lower case" if isinstance(value, str) and value.strip().lower() == "free" else ""
        return f"{error['msg']}, got {_kind(value)}{_type_hint(value)}{case}"
    if kind == "finite_number":
        return f"must be a finite number{got}"
    if kind in ("too_long", "too_short"):
        count = ctx.get("actual_length", len(value) if hasattr(value, "__len__") else "?")
        if kind == "too_long":
            if loc == ("robot", "link_lengths_m"):
                return f"has {count} links; at most MAX_LINKS = {MAX_LINKS} are allowed"
            return f"has {count} items; at most {ctx.get('max_length')} are allowed"
        return f"has {count} item{'s' if count != 1 else ''}; at least {ctx.get('min_length')} are needed"
    if kind == "literal_error":
        options = re.findall(r"'([^']*)'", str(ctx.get("expected", "")))
        close = _closest(str(value), options) if isinstance(value, str) else None
        return (f"must be one of {', '.join(repr(o) for o in options)}{got}"
                + (f"; did you mean '{close}'?" if close else ""))
    if kind == "less_than_equal" and loc == ("transcription", "intervals"):
        return f"must be at most MAX_INTERVALS = {MAX_INTERVALS}{got}"
    if kind in ("greater_than", "greater_than_equal", "less_than", "less_than_equal", "multiple_of"):
        return error["msg"].replace("Input should be", "must be") + got
    return " ".join(error["msg"].removeprefix("Value error, ").split())


def _locate(loc: tuple, where: Where, exact: bool = False) -> int | None:
    """The line of ``loc``, or of its nearest ancestor written in the file (not the top level unless asked)."""
    for cut in range(len(loc), -1 if not loc else 0, -1):
        for candidate in (loc[:cut], tuple(str(p) for p in loc[:cut])):
            if candidate in where.lines:
                return where.lines[candidate]
        if exact:
            return None
    return None


_UNION_TAGS = {"<number>", "<list>", "<integer>", "<string>", "<free>"}


def _union_site(prefix: tuple) -> bool:
    """Whether pydantic puts a union member's tag after ``prefix`` in an error location."""
    if len(prefix) == 3 and prefix[:2] in (("solver", "ipopt"), ("solver", "fatrop")):
        return True
    annotation = _annotation(prefix)
    return get_origin(annotation) is Union and type(None) not in get_args(annotation)


def _clean_loc(loc) -> tuple:
    """A pydantic location without the tags of union members (``<number>``, ``<list>``)."""
    loc = tuple(loc)
    return tuple(p for i, p in enumerate(loc) if not (i > 0 and p in _UNION_TAGS and _union_site(loc[:i])))


def _annotation(loc: tuple):
    """The schema's annotation at a field location (through nested sections), or None."""
    model: type[BaseModel] | None = _ROOT.get()
    annotation = None
    for part in loc:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return None
        annotation = model.model_fields[part].annotation
        model = _submodel(annotation)
    return annotation


def _describe(error: dict, where: Where) -> list[tuple[int | None, str]]:
    """One pydantic error as message parts ``(line, "field (line N): reason")``."""
    loc = _clean_loc(error["loc"])
    cause = (error.get("ctx") or {}).get("error")
    if error["type"] == "value_error" and isinstance(cause, _Issues):
        return [_describe_issue(issue, where) for issue in cause.issues]
    field = dotted(loc)
    line = _locate(loc, where)
    if error["type"] == "missing":
        parent = loc[:-1]
        annotation = _annotation(parent)
        if loc and isinstance(loc[-1], int) and get_origin(annotation) is tuple:
            expected = len(get_args(annotation))
            return [(line, f"{dotted(parent)} (line {line}): has {loc[-1]} value{'s' if loc[-1] != 1 else ''}; "
                           f"expected {expected}")]
        inside = f" (in {dotted(parent)}, line {where.lines[parent]})" if parent and parent in where.lines else ""
        return [(None, f"{field}: required field is missing{inside}")]
    located = f"{field} (line {line})" if line is not None else field
    return [(line, f"{located}: {_reason(error, loc)}")]


def _describe_all(errors: list[dict], where: Where) -> list[str]:
    """Every error in file order; a missing field is not reported when a misspelling of it was."""
    suggested = set()
    for e in errors:
        loc = _clean_loc(e["loc"])
        if e["type"] == "extra_forbidden" and loc:
            close = _closest(str(loc[-1]), _allowed_keys(loc))
            if close:
                suggested.add(loc[:-1] + (close,))
    parts = [part for e in errors if not (e["type"] == "missing" and _clean_loc(e["loc"]) in suggested)
             for part in _describe(e, where)]
    parts.sort(key=lambda p: (p[0] is None, p[0] or 0))  # stable: pydantic's order within a line
    return [text for _, text in parts]


def _describe_issue(issue: _Issue, where: Where) -> tuple[int | None, str]:
    field, line = dotted(issue.loc), _locate(issue.loc, where)
    refs = []
    for loc in issue.see:
        ref_line = _locate(loc, where, exact=True)
        refs.append(f"{dotted(loc)}, line {ref_line}" if ref_line is not None else f"{dotted(loc)}: not in the "
                                                                                     f"file, the default")
    if issue.line_last:
        extra = [f"line {line}"] if line is not None else []
        return line, f"{field}: {issue.message}" + (f" ({'; '.join(extra + refs)})" if extra or refs else "")
    located = f"{field} (line {line})" if line is not None else field
    return line, f"{located}: {issue.message}" + (f" (see {'; '.join(refs)})" if refs else "")




def _toplevel_kind(data: Any) -> str:
    if isinstance(data, list):
        return "a list"
    if isinstance(data, str):
        return "a single string"
    if data is None:
        return "null"
    return _kind(data)


def parse_problem(text: str | bytes, source: str = "<string>") -> Problem:
    """Validate the YAML text of a problem; raise :class:`ProblemError` naming what is wrong.

    Anything wrong with ``text`` raises :class:`ProblemError` and nothing else (see the
    module's docstring for what is refused and why).
    """
    if isinstance(text, (bytes, bytearray)):
        text = decode_utf8(bytes(text), source)
    if len(text) > MAX_FILE_BYTES:
        raise ProblemError(f"{source}: has {len(text)} characters; problem files are limited to "
                           f"{MAX_FILE_BYTES} bytes (MAX_FILE_BYTES)")
    try:
        data, where = read_yaml(text)
        if not isinstance(data, dict):
            raise ProblemError(f"the top level must be a mapping of keys (robot:, start:, goal:, ...), "
                               f"not {_toplevel_kind(data)}")
        root = _root_for(data)
        token = _ROOT.set(root)
        try:
            problem = root.model_validate(data)
        except ValidationError as exc:
            try:
                details = joined(_describe_all(exc.errors(), where))
            except Exception as bug:  # noqa: BLE001 - a bug here must still give the user one line
                details = joined([f"{'.'.join(map(str, e['loc']))}: {e['msg']}" for e in exc.errors()])
                details += f" (message formatting failed: {type(bug).__name__})"
            raise ProblemError(details) from None
        finally:
            _ROOT.reset(token)
    except ProblemError as exc:
        raise ProblemError(one_line(f"{source}: {exc}")) from None
    except RecursionError:
        raise ProblemError(one_line(f"{source}: nested too deeply to read; refused")) from None
    if problem.name is None:
        stem = Path(source).stem if source != "<string>" else "problem"
        problem = problem.model_copy(update={"name": stem})
    return problem




def load_problem(path: str | Path) -> Problem:
    """Read and validate a problem file (see :func:`parse_problem`).

    The size is checked before reading (:data:`MAX_FILE_BYTES`), and reading stops after
    that many bytes whatever the file is (a device, a pipe), so memory stays bounded.
    """
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ProblemError(f"{path}: is {size} bytes; problem files are limited to {MAX_FILE_BYTES} bytes "
                               f"(MAX_FILE_BYTES)")
        with path.open("rb") as handle:
            data = handle.read(MAX_FILE_BYTES + 1)
            while len(data) <= MAX_FILE_BYTES:  # a pipe may deliver its bytes in pieces
                piece = handle.read(MAX_FILE_BYTES + 1 - len(data))
                if not piece:
                    break
                data += piece
        if len(data) > MAX_FILE_BYTES:
            raise ProblemError(f"{path}: is larger than {MAX_FILE_BYTES} bytes; problem files are limited to "
                               f"{MAX_FILE_BYTES} bytes (MAX_FILE_BYTES)")
    except ProblemError:
        raise
    except FileNotFoundError:
        raise ProblemError(f"{path}: no such file") from None
    except IsADirectoryError:
        raise ProblemError(f"{path}: is a directory, not a problem file") from None
    except PermissionError:
        raise ProblemError(f"{path}: permission denied") from None
    except OSError as exc:
        raise ProblemError(f"{path}: cannot be read: {exc.strerror or exc}") from None
    return parse_problem(decode_utf8(data, str(path)), str(path))
