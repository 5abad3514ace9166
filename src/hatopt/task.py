"""The resolved task: a problem's facts worked out once, for every planner and check to read.

A :class:`~hatopt.problem.Problem` is what the file says; a :class:`Task` is what follows
from it on the model: the Pinocchio model (limits on it), whether the arm is planar, the goal
as a pose (position, rotation, whether the orientation is imposed), the start, the duration
policy and the obstacles. The pipeline builds it once (:func:`resolve`); the baseline, the
collocation, the checks and the plots take it, so none of them re-derives a fact or imports
another planner to learn what the goal means.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from functools import cached_property

import numpy as np
import pinocchio as pin

from hatopt.problem import FixedDuration, FreeDuration, Problem
from hatopt.problem.obstacles import Scene


@dataclass(frozen=True)
class GoalPose:
    """Where ``frame`` must be at the end (at rest): a position (2 coordinates for a planar arm,
    3 in 3-D) and a rotation, imposed only when ``oriented`` (the arm has the joints for it)."""

    frame: str
    position: np.ndarray
    rotation: np.ndarray
    oriented: bool
    ik_branch: str
    angle_rad: float | None = None  # a planar goal's angle about z, as the file gives it


@dataclass(frozen=True)
class Task:
    """One problem resolved on its model (see the module docstring)."""

    problem: Problem
    model: pin.Model
    planar: bool
    goal: GoalPose
    q_start: np.ndarray
    duration: FixedDuration | FreeDuration

    @cached_property
    def body(self):
        """The robot's own collision geometry and the pairs that matter (``body.collision``) for an
        arm cut out of a humanoid; None for a planar arm (its obstacles are the ``scene``)."""
        if self.planar:
            return None
        from hatopt.body.collision import body_collision

        section = self.problem.hat_section()
        hat = section if section is not None and section.hollow else None  # a shape: it is checked too
        return body_collision(self.problem.robot.name, self.problem.robot.joints, self.model, hat=hat,
                              target=self.place_on)

    @cached_property
    def body_proxies(self):
        """Capsules around :attr:`body`'s pieces, every mesh vertex inside (``body.proxies``), for
        the optimiser's clearance rows; None for a planar arm."""
        if self.body is None:
            return None
        from hatopt.body.proxies import fit_proxies

        return fit_proxies(self.body, anchors=self.anchors())

    def anchors(self) -> list[np.ndarray]:
        """Configurations a plan passes through: the start and the goal's IK solution the baseline
        takes (the optimiser's first warm start ends there), for the joint ranges of
        ``body.proxies`` to hold where they can."""
        from hatopt.planners.goal_ik import goal_configurations

        try:
            best, _ = goal_configurations(self)
        except ValueError:  # an unreachable goal: reported by the planners
            return [self.q_start]
        return [self.q_start, best.q]

    @cached_property
    def body_gate(self):
        """The coal mesh gate over :attr:`body`'s pairs (built once per task), or None."""
        if self.body is None:
            return None
        from hatopt.body.mesh_clearance import MeshGate

        return MeshGate(self.body)

    @property
    def name(self) -> str:
        return self.problem.name

    @property
    def free_time(self) -> bool:
        return isinstance(self.duration, FreeDuration)

    @property
    def scene(self) -> Scene | None:
        return self.problem.scene

    @property
    def hat(self):
        return self.problem.hat

    @property
    def placement(self):
        """Where the hat rests (``placement.Resting``) when the goal is ``place_on``, else None."""
        return getattr(self.problem.goal, "resting", None) if hasattr(self.problem.goal, "place_on") else None

    @property
    def place_on(self) -> str | None:
        """The obstacle the hat is put on (``goal.place_on``), or None."""
        return getattr(self.problem.goal, "place_on", None)

    def with_problem(self, problem: Problem) -> Task:
        """The same model with another variant of the problem's settings (mesh, solver, duration)."""
        return resolve(problem, self.model)


def resolve(problem: Problem, model: pin.Model | None = None) -> Task:
    """Resolve ``problem`` once: build its model (unless given) and its goal pose."""
    model = problem.build_model() if model is None else model
    goal = problem.goal
    angle = math.radians(goal.orientation_deg) if problem.robot.planar else None
    pose = GoalPose(goal.frame, np.asarray(goal.position_m, float), goal.rotation(),
                    problem.robot.controls_orientation(), goal.ik_branch, angle)
    return Task(problem, model, problem.robot.planar, pose, problem.q_start, problem.duration)
