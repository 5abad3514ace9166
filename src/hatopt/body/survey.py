"""Measure a humanoid's left arm for the hat task: reach above the head, collision meshes, costs.

``python -m hatopt.body.survey [talos g1 icub]`` prints, per robot: load time, the arm's
joints and hand frame, the top of the head mesh in the reference pose, how much of the arm's
joint box puts the hand above the head (and how close to the head's axis, and whether such
configurations are free of self-collision on the meshes), the collision pieces (count,
vertices, convex/closed/open), the pairs of :func:`~hatopt.body.collision.body_collision`,
the capsule fit (time, volume excess) and the gate's time on a 3 s motion at 1 kHz. These
are the numbers behind the choice of the second humanoid (docs/body-collision.md).
``python -m hatopt.body.survey --talos-gate`` runs the gate on the shipped Talos problem.
"""

from __future__ import annotations

import sys
import time

import numpy as np
import pinocchio as pin

from hatopt.model.robots import loaded_arm
from hatopt.trajectory import QuinticTrajectory
from hatopt.body.collision import body_collision
from hatopt.body.mesh_clearance import MeshGate
from hatopt.body.meshes import is_mesh, mesh_arrays, solid
from hatopt.body.proxies import fit_proxies

ARMS = {  # robot: (left arm joints, hand frame, head piece)
    "talos": ([f"arm_left_{i}_joint" for i in range(1, 8)], "gripper_left_base_link", "head_2_link_0"),
    "g1": (["left_shoulder_pitch_joint", "left_shoulder_roll_joint", "left_shoulder_yaw_joint", "left_elbow_joint",
            "left_wrist_roll_joint", "left_wrist_pitch_joint", "left_wrist_yaw_joint"], "left_rubber_hand",
           "head_link_0"),
    "icub": (["l_shoulder_pitch", "l_shoulder_roll", "l_shoulder_yaw", "l_elbow", "l_wrist_prosup", "l_wrist_pitch",
              "l_wrist_yaw"], "l_hand", "head_0"),
}


def head_top(collision, head: str) -> tuple[float, np.ndarray]:
    """Highest point of the head piece in the reference pose, and the head's AABB centre."""
    index = [g.name for g in collision.geometry.geometryObjects].index(head)
    g = collision.geometry.geometryObjects[index]
    points = solid(g.geometry).points @ g.placement.rotation.T + g.placement.translation  # fixed: world frame
    return float(points[:, 2].max()), 0.5 * (points.min(axis=0) + points.max(axis=0))


def self_collision_free(gate: MeshGate, q) -> bool:
    """No pair inside on the meshes (pairs whose hulls are apart are apart)."""
    geom_data = gate.hulls.createData()
    pin.computeDistances(gate.model, gate.data, gate.hulls, geom_data, np.asarray(q, float))
    mesh_data = gate.body.geometry.createData()
    pin.updateGeometryPlacements(gate.model, gate.data, gate.body.geometry, mesh_data, np.asarray(q, float))
    for pair, result in zip(gate.body.pairs, geom_data.distanceResults):
        if result.min_distance < 0 and gate.signed(pair.first, pair.second, mesh_data.oMg[pair.first],
                                                   mesh_data.oMg[pair.second]) <= 0:
            return False
    return True


def survey(robot: str, samples: int = 20000, seed: int = 0) -> dict:
    import example_robot_data

    joints, hand, head = ARMS[robot]
    start = time.perf_counter()
    example_robot_data.load(robot)
    out = {"robot": robot, "load_s": time.perf_counter() - start, "arm_joints": len(joints), "hand_frame": hand}
    model = loaded_arm(robot, joints, hand)
    collision = body_collision(robot, joints, model)
    top, centre = head_top(collision, head)
    out["head_top_z_m"] = top
    rng = np.random.default_rng(seed)
    lo, hi = model.lowerPositionLimit, model.upperPositionLimit
    qs = rng.uniform(lo, hi, (samples, model.nq))
    data, fid = model.createData(), model.getFrameId("gripper")
    hand_p = np.empty((samples, 3))
    for k, q in enumerate(qs):
        pin.framesForwardKinematics(model, data, q)
        hand_p[k] = data.oMf[fid].translation
    above = hand_p[:, 2] > top
    out["hand_max_z_m"] = float(hand_p[:, 2].max())
    out["share_hand_above_head"] = float(above.mean())
    radial = np.linalg.norm(hand_p[:, :2] - centre[:2], axis=1)
    out["closest_to_head_axis_above_m"] = float(radial[above].min()) if above.any() else None
    pieces = collision.geometry.geometryObjects
    kinds = [solid(g.geometry).kind for g in pieces]
    vertices = [mesh_arrays(g.geometry)[0].shape[0] for g in pieces if is_mesh(g.geometry)]
    out.update(pieces=len(pieces), meshes=len(vertices), vertices_total=int(sum(vertices)),
               vertices_max=int(max(vertices)), kinds={k: kinds.count(k) for k in sorted(set(kinds))},
               pairs=len(collision.pairs), adjacent=len(collision.adjacent), out_of_reach=len(collision.out_of_reach),
               in_contact_at_rest=[p.label for p in collision.in_contact])
    gate = MeshGate(collision)
    order = np.argsort(radial + np.where(above, 0.0, np.inf))[:40]  # the 40 above the head nearest its axis
    free = [int(k) for k in order if np.isfinite(radial[k]) and above[k] and self_collision_free(gate, qs[k])]
    out["above_head_free_of_40"] = len(free)
    out["closest_free_to_head_axis_m"] = float(radial[free[0]]) if free else None
    start = time.perf_counter()
    proxies = fit_proxies(collision)
    out["proxy_fit_s"] = time.perf_counter() - start
    out["capsules"] = len(proxies.proxies)
    out["capsule_pairs"] = len(proxies.pairs)
    moving = [b for b in proxies.bodies.values() if b.joint > 0]
    out["arm_capsule_excess"] = float(sum(b.proxy_volume for b in moving) / sum(b.hull_volume for b in moving) - 1)
    out["body_capsule_excess"] = float(sum(b.proxy_volume for b in proxies.bodies.values())
                                       / sum(b.hull_volume for b in proxies.bodies.values()) - 1)
    goal = qs[free[0]] if free else qs[order[0]]
    motion = QuinticTrajectory(model, collision.q_ref, goal, 3.0)
    result = gate.along(motion)
    out["gate_3s_1kHz_s"] = result.seconds
    worst = result.minimum
    out["gate_minimum"] = f"{worst.label} {worst.distance_m * 1e3:.1f} mm at {worst.time_s:.3f} s"
    return out


def talos_gate(problem_path: str = "problems/talos_hat.yaml") -> None:
    """The gate on the shipped Talos problem's baseline and collocation optimum, with its costs."""
    from hatopt.planners.baseline import plan_baseline
    from hatopt.checks.diagnose import precheck
    from hatopt.pipeline import plan
    from hatopt.problem import load_problem
    from hatopt.body.mesh_clearance import clearance_verdicts

    problem = load_problem(problem_path)
    from hatopt.task import resolve

    task = resolve(problem)
    model = task.model
    goal = precheck(task)
    gate = MeshGate(body_collision("talos", problem.robot.joints, model))
    plans = {"baseline": plan_baseline(task, goal).trajectory,
             "optimum": plan(task, goal, judge_baseline=False).result.trajectory}
    for name, trajectory in plans.items():
        result = gate.along(trajectory)
        inside = sum(m.distance_m < 0 for m in result.per_pair)
        print(f"{name}: {result.samples} samples x {len(result.per_pair)} pairs in {result.seconds:.2f} s "
              f"({result.mesh_evaluations} mesh and {result.hull_evaluations} extra hull evaluations); "
              f"{inside} pairs inside")
        for line in clearance_verdicts(result)[:8]:
            print("   ", line)


def main(argv=None) -> None:
    argv = list(argv or [])
    if "--talos-gate" in argv:
        talos_gate()
        return
    for robot in (argv if argv else ["talos", "g1", "icub"]):
        for key, value in survey(robot).items():
            print(f"{robot:6s} {key:30s} {value:.4g}" if isinstance(value, float) else f"{robot:6s} {key:30s} {value}")
        print()


if __name__ == "__main__":
    main(sys.argv[1:])
