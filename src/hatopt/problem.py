"""Problem files: the YAML schema, its documented defaults, loading and validation.

A problem file says which arm, which hat, where the arm starts, where the hat must end,
within which limits and how long, and how to transcribe and solve it. Every field is
typed (pydantic), unknown keys are refused with the closest valid name suggested, and
every error names the file, the field, the YAML line and the reason, raised as one
:class:`ProblemError` so the CLI can print it without a traceback (exit code 2).

Units are SI; angles are radians inside hatopt, and a key that takes degrees says so
in its name (``start_deg``, ``orientation_deg``, ``lower_deg``).
"""

from __future__ import annotations

import difflib
import math
from pathlib import Path
from typing import Annotated, Literal

import numpy as np
import yaml
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from .robots import Payload, planar_arm

MAX_FILE_BYTES = 1_000_000  # a problem file is a page of text; anything larger is refused unread
MAX_INTERVALS = 5000  # beyond this the NLP would not fit the 2-core machines this runs on
MAX_YAML_NODES = 20_000  # refuses alias bombs ("billion laughs") before they expand

Positive = Annotated[float, Field(gt=0, allow_inf_nan=False)]
NonNegative = Annotated[float, Field(ge=0, allow_inf_nan=False)]
Finite = Annotated[float, Field(allow_inf_nan=False)]


class ProblemError(ValueError):
    """A problem file that cannot be used: the message names file, field, line and reason."""


class Strict(BaseModel):
    """Base for every section: unknown keys are errors, values are not coerced from strings."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=False)


class JointLimits(Strict):
    """Per-joint limits; each is one value for all joints or a list with one per joint."""

    lower_deg: Finite | list[Finite] = -180.0
    upper_deg: Finite | list[Finite] = 180.0
    velocity_rad_s: Positive | list[Positive] = 3.0
    torque_Nm: Positive | list[Positive] = 10.0


class Robot(Strict):
    """A planar n-link arm (joints about z, gravity in the plane)."""

    type: Literal["planar"] = "planar"
    link_lengths_m: list[Positive] = Field(min_length=1, max_length=12)
    link_masses_kg: list[Positive] | None = None  # default: robots.DEFAULT_LINEAR_DENSITY x length
    com_fraction: Annotated[float, Field(ge=0, le=1)] | list[Annotated[float, Field(ge=0, le=1)]] = 0.5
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
    """Gripper pose at the end, at rest: a position in the plane and the last link's angle."""

    frame: str = "gripper"
    position_m: tuple[Finite, Finite]
    orientation_deg: Finite
    ik_branch: Literal["closest", "elbow-up", "elbow-down"] = "closest"


class Transcription(Strict):
    method: Literal["hermite-simpson"] = "hermite-simpson"
    intervals: Annotated[int, Field(ge=2, le=MAX_INTERVALS)] = 50


class Objective(Strict):
    """Weights of the named cost terms; each integral is divided by its value on the baseline."""

    effort: NonNegative = 1.0  # integral of sum tau_i^2 dt
    power: NonNegative = 0.0  # integral of sum (tau_i v_i)^2 dt, a smooth stand-in for energy
    # integral of sum (da_i/dt)^2 dt. The small default is a regulariser: without it the
    # minimum-effort plan lets the accelerations ring between knots and midpoints (a mode
    # Hermite–Simpson barely sees), which the re-integration check rejects. It costs ~3 %
    # effort on hat_3r; 0 switches it off.
    jerk: NonNegative = 1e-4

    @model_validator(mode="after")
    def _some_cost(self):
        if self.effort + self.power + self.jerk <= 0:
            raise ValueError("at least one objective weight must be positive")
        return self


class Solver(Strict):
    max_iter: Annotated[int, Field(ge=1, le=100_000)] = 3000
    ipopt: dict[str, float | int | str] = {}  # passed to Ipopt as-is, e.g. {tol: 1e-9, mu_strategy: adaptive}


class Verify(Strict):
    """Tolerances of the independent checks (see ``verify``)."""

    samples_per_interval: Annotated[int, Field(ge=10, le=1000)] = 20
    limit_rel_tol: Positive = 1e-6
    position_tol_m: Positive = 1e-6
    orientation_tol_rad: Positive = 1e-6
    defect_tol: Positive = 1e-4  # max per-interval re-integration gap in rad or rad/s
    rk4_step_s: Positive = 1e-3


class Problem(Strict):
    name: str | None = None  # default: the file's stem
    description: str = ""
    robot: Robot
    hat: Hat | None = Hat()
    start: Start
    goal: Goal
    duration_s: Positive
    transcription: Transcription = Transcription()
    objective: Objective = Objective()
    solver: Solver = Solver()
    verify: Verify = Verify()

    @field_validator("name")
    @classmethod
    def _safe_name(cls, value):
        if value is not None and (not value or any(c in value for c in "/\\") or value.startswith(".")):
            raise ValueError("name must be a plain folder name (no slashes, not starting with '.')")
        return value

    @model_validator(mode="after")
    def _consistent(self):
        n = self.robot.n_joints
        per_joint = {
            "robot.link_masses_kg": self.robot.link_masses_kg,
            "robot.com_fraction": self.robot.com_fraction,
            "robot.link_inertias_zz_kg_m2": self.robot.link_inertias_zz_kg_m2,
            "robot.joint_limits.lower_deg": self.robot.joint_limits.lower_deg,
            "robot.joint_limits.upper_deg": self.robot.joint_limits.upper_deg,
            "robot.joint_limits.velocity_rad_s": self.robot.joint_limits.velocity_rad_s,
            "robot.joint_limits.torque_Nm": self.robot.joint_limits.torque_Nm,
            "start.q_deg": self.start.q_deg,
        }
        for field, value in per_joint.items():
            if isinstance(value, list) and len(value) != n:
                raise ValueError(f"{field}: has {len(value)} values but the arm has {n} joints")
        lower, upper = self.lower_rad, self.upper_rad
        for i in range(n):
            if lower[i] >= upper[i]:
                raise ValueError(
                    f"robot.joint_limits: joint {i + 1} lower limit {math.degrees(lower[i]):g} deg "
                    f"is not below its upper limit {math.degrees(upper[i]):g} deg"
                )
        q0 = self.q_start
        for i in range(n):
            if not lower[i] <= q0[i] <= upper[i]:
                raise ValueError(
                    f"start.q_deg: joint {i + 1} starts at {math.degrees(q0[i]):g} deg, outside its limits "
                    f"[{math.degrees(lower[i]):g}, {math.degrees(upper[i]):g}] deg"
                )
        return self

    def _joint_array(self, value) -> np.ndarray:
        return np.broadcast_to(np.asarray(value, float), (self.robot.n_joints,)).copy()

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

    def build_model(self):
        """The problem's arm, hat and limits as one ``pinocchio.Model`` (see ``robots.planar_arm``)."""
        hat = self.hat
        payload = None
        if hat is not None and hat.mass_kg > 0:
            payload = Payload(hat.mass_kg, hat.com_m, np.diag(hat.inertia_kg_m2))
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
            payload=payload,
            name=self.name or "problem",
        )


def _yaml_nodes_lines(node, path=(), out=None, budget=None):
    """Map each key path of a composed YAML tree to its 1-based line; count nodes for the bomb guard."""
    out = {} if out is None else out
    budget = [0] if budget is None else budget
    budget[0] += 1
    if budget[0] > MAX_YAML_NODES:
        raise ProblemError(f"has more than {MAX_YAML_NODES} YAML nodes (aliases expanding?); refused")
    out.setdefault(path, node.start_mark.line + 1)
    if isinstance(node, yaml.MappingNode):
        for key, value in node.value:
            out[path + (str(key.value),)] = key.start_mark.line + 1
            _yaml_nodes_lines(value, path + (str(key.value),), out, budget)
    elif isinstance(node, yaml.SequenceNode):
        for i, item in enumerate(node.value):
            _yaml_nodes_lines(item, path + (i,), out, budget)
    return out


def _allowed_keys(loc: tuple) -> list[str]:
    """Field names valid at a location of the schema, for "did you mean" suggestions."""
    model: type[BaseModel] | None = Problem
    for part in loc[:-1]:
        if model is None or not isinstance(part, str) or part not in model.model_fields:
            return []
        annotation = model.model_fields[part].annotation
        candidates = [annotation, *getattr(annotation, "__args__", ())]
        model = next((c for c in candidates if isinstance(c, type) and issubclass(c, BaseModel)), None)
    return list(model.model_fields) if model is not None else []


def _describe(error: dict, lines: dict) -> str:
    loc = tuple(error["loc"])
    field = ".".join(str(p) for p in loc) or "(top level)"
    line = None
    for cut in range(len(loc), -1, -1):
        if loc[:cut] in lines:
            line = lines[loc[:cut]]
            break
    where = f"{field} (line {line})" if line and error["type"] != "missing" else field
    if error["type"] == "extra_forbidden":
        allowed = _allowed_keys(loc)
        close = difflib.get_close_matches(str(loc[-1]), allowed, n=1)
        hint = f"; did you mean '{close[0]}'?" if close else (f"; valid keys: {', '.join(allowed)}" if allowed else "")
        return f"{where}: unknown key{hint}"
    message = error["msg"].removeprefix("Value error, ")
    if error["type"] == "missing":
        return f"{where}: required field is missing"
    return f"{where}: {message}"


def parse_problem(text: str, source: str = "<string>") -> Problem:
    """Validate the YAML text of a problem; raise :class:`ProblemError` naming what is wrong."""
    try:
        root = yaml.compose(text, Loader=yaml.SafeLoader)
    except yaml.YAMLError as exc:
        mark = getattr(exc, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark else ""
        reason = getattr(exc, "problem", None) or str(exc)
        raise ProblemError(f"{source}: YAML syntax error{where}: {reason}") from None
    if root is None:
        raise ProblemError(f"{source}: the file is empty; a problem needs at least robot, start, goal, duration_s")
    try:
        lines = _yaml_nodes_lines(root)
    except ProblemError as exc:
        raise ProblemError(f"{source}: {exc}") from None
    data = yaml.safe_load(text)
    if not isinstance(data, dict):
        raise ProblemError(f"{source}: the top level must be a mapping of keys (robot:, start:, goal:, ...), "
                           f"not a {type(data).__name__}")
    try:
        problem = Problem.model_validate(data)
    except ValidationError as exc:
        details = "; ".join(_describe(e, lines) for e in exc.errors())
        raise ProblemError(f"{source}: {details}") from None
    if problem.name is None:
        stem = Path(source).stem if source != "<string>" else "problem"
        problem = problem.model_copy(update={"name": stem})
    return problem


def load_problem(path: str | Path) -> Problem:
    """Read and validate a problem file (see :func:`parse_problem`)."""
    path = Path(path)
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ProblemError(f"{path}: is {size} bytes; problem files are limited to {MAX_FILE_BYTES} bytes")
        text = path.read_text(encoding="utf-8")
    except ProblemError:
        raise
    except (OSError, UnicodeDecodeError) as exc:
        raise ProblemError(f"{path}: cannot be read: {exc}") from None
    return parse_problem(text, str(path))
