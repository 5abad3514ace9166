# The tutorial's challenge (METR4202 tutorial 4) as stated: a bare 3R arm, no body (its optimum swings the elbow
# through where the torso is; problems/hat_3r.yaml has the body). Units SI; keys that take degrees end in _deg.
#
# Frame: the shoulder (joint 1) is the origin, x to the robot's side (away from the head),
# y up; the arm moves in the xy-plane and gravity acts along -y, as the tutorial assumes.
# Every number the tutorial does not give is an assumption, marked "assumed".
name: tutorial_bare_arm
description: >
  The tutorial's statement, bare arm (no body): place the hat with the brim's gripped edge 0.5 m above the shoulder,
  brim horizontal, in 2 s, under torque, velocity and joint limits.

robot:
  link_lengths_m: [0.4, 0.3, 0.1]        # L1, L2, L3 from the tutorial
  link_masses_kg: [1.0, 0.75, 0.25]      # assumed: 2.5 kg per metre of link (tube + servo)
  com_fraction: 0.5                      # the tutorial's assumption: centre of mass at mid-link
  gravity_m_s2: [0.0, -9.81, 0.0]        # along -y, as in the tutorial's question 1
  joint_limits:
    lower_deg: [-120, -150, -150]        # assumed servo ranges; the start (-90, 0, 0) and
    upper_deg: [180, 150, 150]           #   both IK branches of the goal lie inside them
    velocity_rad_s: [3.0, 3.0, 3.0]      # assumed: a hobby servo's ~3 rad/s under load
    torque_Nm: [12.0, 6.0, 2.0]          # assumed: shoulder, elbow and wrist servos

hat:
  # Held at the right-most edge of the brim; the brim lies along the gripper's x axis
  # (the last link, continued). The values are in the gripper frame.
  mass_kg: 0.2                           # assumed: a light felt hat
  com_m: [0.15, -0.03, 0.0]              # assumed: mid-brim, 3 cm towards the crown; the crown
                                         #   is on the gripper's -y side, which is up at the goal
  inertia_kg_m2: [2.0e-4, 8.0e-4, 8.0e-4]  # assumed, about the centre of mass
  brim_width_m: 0.3
  crown_width_m: 0.16
  crown_height_m: 0.1

start:
  q_deg: [-90, 0, 0]                     # assumed: arm hanging straight down, hat in hand

goal:
  # The brim's gripped edge 0.5 m straight above the shoulder (tutorial). Orientation 180°:
  # the last link, and with it the brim, points in -x, towards the head, so the hat lies
  # over the head with the hand at its outer edge; at 0° the hat would hang off to the side.
  frame: gripper
  position_m: [0.0, 0.5]
  orientation_deg: 180
  ik_branch: best                        # the baseline: the IK branch nearest the start; the optimiser: every branch

duration_s: 2.0                          # assumed: an unhurried two-second motion

transcription:
  method: hermite-simpson
  intervals: 50

objective:
  effort: 1.0                            # minimise the integral of the sum of squared torques

solver:
  max_iter: 500
