# The second humanoid: Unitree G1 (example-robot-data's "g1", 1.3 m tall) puts a hat on its own
# head with its left arm (7 joints) cut out of the full robot; every other joint and the
# floating base stay at G1's reference pose. Units SI; angles in degrees.
#
# Frame: G1's world frame, z up, x forward, y to the robot's left. Joint and torque limits are
# the URDF's; its velocity limits (22-37 rad/s) are capped at 3 rad/s, a speed one puts a hat on
# with (uncapped, the optimum whipped the arm at 37 rad/s between the coarse mesh's nodes and
# re-integrated 12.5 rad/s apart; docs/body-collision.md).
name: g1_hat
description: >
  G1 lifts a small hat from beside its hip onto its own head in 3 s, without touching its own
  body: the hat held by the brim's edge in the rubber hand, the crown lowered onto the head
  along its axis, resting where the crown's opening meets the head mesh.

robot:
  type: example-robot-data
  name: g1
  joints: [left_shoulder_pitch_joint, left_shoulder_roll_joint, left_shoulder_yaw_joint, left_elbow_joint,
           left_wrist_roll_joint, left_wrist_pitch_joint, left_wrist_yaw_joint]
  tip_frame: left_rubber_hand
  # the grasp: the rubber hand's own frame (the brim's edge in the hand, the brim along the
  # frame's x to the crown's axis)
  grasp: {position_m: [0.0, 0.0, 0.0], rpy_deg: [0, 0, 0]}
  velocity_cap_rad_s: 3.0

hat:
  brim: {radius_m: 0.12, thickness_m: 0.008}
  crown: {radius_m: 0.08, height_m: 0.09, wall_m: 0.004}   # hollow: G1's head is about 14 cm wide
  areal_density_kg_m2: 1.0                               # assumed: felt; mass and inertia derived

start:
  # holding the hat out beside the left hip (found by IK, clear of the body on the meshes and on
  # the optimiser's capsules)
  q_deg: [-24.7, 18.6, 45.8, 37.7, -79.8, 40.9, -9.6]

goal:
  place_on: head_link
  grasp_yaw_deg: -60
  descent_m: 0.08
  descent_time_fraction: 0.3

duration_s: 3.0

transcription:
  intervals: 60

solver:
  max_iter: 1500                         # the first mesh's third lazy round took 435 iterations

# One start: on this machine one start takes minutes (docs/body-collision.md).
multistart: false
