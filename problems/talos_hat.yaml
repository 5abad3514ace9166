# Where hatopt is going: a humanoid puts a hat on its own head in 3-D. The arm is Talos's
# left arm (7 joints) cut out of example-robot-data's full robot; every other joint and the
# floating base stay at Talos's reference standing pose. Units SI; angles in degrees.
#
# Frame: Talos's world frame, z up, x forward, y to the robot's left; the head (head_2_link)
# is at (0.00, 0.00, 1.41) m and the left shoulder (arm_left_1_link) at (0.00, 0.16, 1.32) m
# in the reference pose. Joint, velocity and torque limits are the URDF's.
name: talos_hat
description: >
  Talos lifts a hat from its hanging arm to above its head in 3 s: the gripper ends 0.32 m
  above the head, its y axis pointing straight down (the hat upright on the brim's edge) and
  its x axis, along the brim, horizontal.

robot:
  type: example-robot-data
  name: talos
  joints: [arm_left_1_joint, arm_left_2_joint, arm_left_3_joint, arm_left_4_joint,
           arm_left_5_joint, arm_left_6_joint, arm_left_7_joint]
  tip_frame: gripper_left_base_link      # the hat is held here (named "gripper" inside hatopt)

hat:
  mass_kg: 0.3                           # assumed: a felt hat for a 1.75 m robot
  com_m: [0.12, -0.05, 0.0]              # assumed: mid-brim along the gripper's x, crown towards -y
  inertia_kg_m2: [1.0e-3, 3.0e-3, 3.0e-3]  # assumed, about the centre of mass

start:
  q_deg: [14.8, 9.9, 0.0, -30.1, 0.0, 0.0, 5.7]   # Talos's reference pose (example-robot-data q0)

goal:
  position_m: [0.0, 0.04, 1.73]
  rpy_deg: [-90, 0, -56]                 # R = Rz(-56) Rx(-90): gripper y = world -z, x horizontal

duration_s: 3.0

transcription:
  intervals: 60                          # 50 leaves one interval with a re-integration gap of 1.2e-4 (> 1e-4)

solver:
  max_iter: 500
