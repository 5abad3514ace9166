# Where hatopt is going: a humanoid puts a hat on its own head in 3-D. The arm is Talos's
# left arm (7 joints) cut out of example-robot-data's full robot; every other joint and the
# floating base stay at Talos's reference standing pose. Units SI; angles in degrees.
#
# Frame: Talos's world frame, z up, x forward, y to the robot's left; the head (head_2_link)
# is at (0.00, 0.00, 1.41) m and the left shoulder (arm_left_1_link) at (0.00, 0.16, 1.32) m
# in the reference pose. Joint, velocity and torque limits are the URDF's.
name: talos_hat
description: >
  Talos lifts a hat from beside its hip onto its own head in 3 s, without touching its own
  body: the hat held by the brim's edge between the gripper's fingertips, the crown lowered onto
  the head along its axis, resting where the crown's opening meets the head mesh.

robot:
  type: example-robot-data
  name: talos
  joints: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint,
           arm_left_5_joint, arm_left_6_joint, arm_left_7_joint]
  tip_frame: gripper_left_base_link
  # the grasp: between the three fingertips (13.5 cm along the base link's -z, where the fingers
  # point), the brim in the gap between finger 3 and fingers 1-2 (normal to the base's y); the
  # brim runs on along -z from there to the crown's axis (rpy: Ry(90) turns the base's -z into
  # the hat's x, the crown on the base's -y side)
  grasp: {position_m: [0.0, 0.0, -0.135], rpy_deg: [0, 90, 0]}

hat:
  brim: {radius_m: 0.2, thickness_m: 0.01}                 # from the crown's axis to the gripped edge
  crown: {radius_m: 0.10, height_m: 0.12, wall_m: 0.005}    # hollow: opening radius 10 cm (Talos's head is 19-22 cm wide)
  areal_density_kg_m2: 1.0                                # assumed: felt; mass and inertia derived from the shape

start:
  # holding the hat level out in front of its left side at hip height (the crown's axis at
  # (0.50, 0.50, 1.00) m); found by IK, clear of the body on the meshes (>= 14 mm) and on the
  # optimiser's capsules (>= 12 mm)
  q_deg: [21.9, 53.2, -46.3, -79.3, 139.0, -43.3, -0.3]

# On the head: the crown's axis through the top of head_2_link's collision mesh, the brim level,
# lowered until the crown first touches the mesh (computed by hatopt.body.resting, reported);
# the gripper holds the brim from the robot's left (the brim from the grip to the axis along
# yaw -75 deg). The last 10 cm come straight down the crown's axis (within 2 mm).
goal:
  place_on: head_2_link
  grasp_yaw_deg: -75
  descent_m: 0.10
  descent_time_fraction: 0.3

duration_s: 3.0

transcription:
  intervals: 60
  torques: variables                     # the default; substituted (expressions) reaches the same optimum
                                         #   in 356 s instead of 282 s (docs/measurements.md)

solver:
  max_iter: 500

# One start: on this machine one start takes minutes (docs/body-collision.md).
multistart: false
