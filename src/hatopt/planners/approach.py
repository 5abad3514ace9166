"""A warm start for putting the hat on a head: up above the head first, then straight down.

The baseline (IK of the resting pose + one quintic) sweeps the hat through the head, and from
there the optimiser cannot get the head out of the crown: Ipopt ends locally infeasible, the head
caught between the crown's walls. For ``goal.place_on`` the optimiser starts instead from two
quintics in joint space: to the resting pose lifted :data:`LIFT_ABOVE_DESCENT_M` beyond the descent
(the same IK branch as the rest), over the motion's first part, then down onto the head over its
last ``descent_time_fraction``, which is nearly a straight line for a few centimetres.
A perturbed start of the multi-start (``planners.multistart``) keeps its bump on the way up
(without it every perturbed start was this same trajectory: hat_3r's three starts one optimum,
bit for bit). It is only a warm start; the baseline planner stays the tutorial's method.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from hatopt.planners.ik import planar_ik
from hatopt.trajectory import QuinticTrajectory, Trajectory, add_bump

LIFT_ABOVE_DESCENT_M = 0.05


@dataclass
class ApproachTrajectory(Trajectory):
    """Rest to rest from ``q0`` to ``q_above`` over ``split`` s (plus ``offset``'s bump,
    ``trajectory.add_bump``, when given), then to ``q1`` by ``total_time``."""

    model: pin.Model
    q0: np.ndarray
    q_above: np.ndarray
    q1: np.ndarray
    total_time: float
    split: float
    offset: np.ndarray | None = None
    planner: str = "approach"

    def __post_init__(self):
        self.knots = np.linspace(0.0, self.total_time, 51)
        self._up = QuinticTrajectory(self.model, self.q0, self.q_above, self.split)
        self._down = QuinticTrajectory(self.model, self.q_above, self.q1, self.total_time - self.split)

    def sample(self, t) -> dict[str, np.ndarray]:
        t = np.atleast_1d(np.asarray(t, float))
        up, down = self._up.sample(t), self._down.sample(t - self.split)
        if self.offset is not None:
            up = add_bump(up, t, self.split, self.offset, self.model, self._up._data)
        first = (t <= self.split)[:, None]
        return {k: np.where(first, up[k], down[k]) for k in up}


def approach_warm_start(task, baseline: Trajectory, offset: np.ndarray | None = None) -> Trajectory:
    """The warm start for ``task`` (``goal.place_on``): :class:`ApproachTrajectory` through the
    lifted resting pose (with ``offset``'s bump on the way up), or ``baseline`` itself when the
    lifted pose has no IK solution."""
    goal, rest = task.problem.goal, task.placement
    q1 = baseline.sample([baseline.duration])["q"][0]
    lift = goal.descent_m + LIFT_ABOVE_DESCENT_M
    if task.planar:
        lifted = np.asarray(rest.gripper_position_m) + np.array([0.0, lift])
        solutions = planar_ik(task.model, lifted, task.goal.angle_rad, frame=task.goal.frame)
    else:
        from hatopt.planners.spatial_ik import spatial_ik

        lifted = np.asarray(rest.gripper_position_m) + np.array([0.0, 0.0, lift])
        try:
            solutions = spatial_ik(task.model, task.goal.frame, lifted, task.goal.rotation, q1)
        except ValueError:  # unreachable, or only outside the joint limits
            solutions = []
    if not solutions:
        return baseline
    q_above = min((s.q for s in solutions), key=lambda q: float(np.linalg.norm(q - q1)))
    duration = baseline.duration
    return ApproachTrajectory(task.model, task.q_start, q_above, q1, duration,
                              duration * (1.0 - goal.descent_time_fraction), offset)
