# Where hatopt is going: a humanoid puts a hat on its own head in 3-D. The arm is Talos's
# left arm (7 joints) cut out of example-robot-data's full robot; every other joint and the
# floating base stay at Talos's reference standing pose. Units SI; angles in degrees.
#
# Frame: Talos's world frame, z up, x forward, y to the robot's left; the head (head_2_link)
# is at (0.00, 0.00, 1.41) m and the left shoulder (arm_left_1_link) at (0.00, 0.16, 1.32) m
# in the reference pose. Joint, velocity and torque limits are the URDF's.
name: talos_hat
description: >
  Talos lifts a hat from its hanging arm onto its head in 3 s, without touching its own body:
  the brim level, the crown centred over the head, the gripper at the brim's edge 0.23 m from
  the crown's axis (its y axis straight down, its x axis along the brim).

robot:
  type: example-robot-data
  name: talos
  joints: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint,
           arm_left_5_joint, arm_left_6_joint, arm_left_7_joint]
  tip_frame: gripper_left_base_link      # the hat is held here (named "gripper" inside hatopt)

hat:
  mass_kg: 0.3                           # assumed: a wide-brimmed hat, brim radius 0.23 m
  com_m: [0.23, -0.04, 0.0]              # on the crown's axis (0.23 m along the brim), 4 cm up (gripper -y)
  inertia_kg_m2: [4.0e-3, 8.0e-3, 4.0e-3]  # a disc of radius 0.23 m: m r^2 / 4 about the level axes, m r^2 / 2 about the vertical

start:
  q_deg: [14.8, 9.9, 0.0, -30.1, 0.0, 0.0, 5.7]   # Talos's reference pose (example-robot-data q0)

# The hat goes on the head: its crown's axis through the head's centre (x 0.0095, y 0.0 in the
# reference pose), its brim level, the crown's top (0.1 m above the brim) 5 mm above the head
# mesh's top (z 1.6926, measured: hatopt.body.survey.head_top), the gripper holding the brim's
# edge 0.23 m from the axis, reaching from behind-left (yaw -15 deg). Closer grasps put the hand
# into the head or the capsules around the hand into the torso's (docs/body-collision.md).
goal:
  position_m: [-0.2127, 0.0595, 1.5976]
  rpy_deg: [-90, 0, -15]                 # R = Rz(-15) Rx(-90): gripper y = world -z, x along the brim to the axis

duration_s: 3.0

transcription:
  intervals: 60                          # 50 leaves one interval with a re-integration gap of 1.2e-4 (> 1e-4)
  torques: expressions                   # with torques as variables Ipopt hits max_iter here (625 iterations,
                                         #   inverse-dynamics rows 0.01 N·m off); substituted it converges

solver:
  max_iter: 500

# One start: on this machine the first start alone takes ~150 s (docs/body-collision.md), more
# than multistart.budget_s (60 s), so every further start was abandoned unfinished and only cost
# two worker processes of CPU and memory.
multistart: false
