# The tutorial's challenge with the robot's head and torso as obstacles: the hat and the arm
# must keep a 2 cm clearance from both over the whole motion. Everything else is as in
# hat_3r.yaml. Units SI; keys that take degrees end in _deg.
#
# Frame: the shoulder (joint 1) is the origin, x to the robot's side (away from the head),
# y up; the arm moves in the xy-plane and gravity acts along -y, as the tutorial assumes.
# Every number the tutorial does not give is an assumption, marked "assumed".
name: hat_3r_head
description: >
  The tutorial challenge with the head and torso in the way: the quintic baseline sweeps the
  hat through the head; the optimum keeps a 2 cm clearance everywhere.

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
  # The hat held in front of the chest, brim tilted down towards the neck: upper arm out to
  # the side, forearm raised. Lifting it straight (the quintic) drives the brim through the face.
  q_deg: [0, 120, 90]

goal:
  # The brim's gripped edge 0.5 m straight above the shoulder (tutorial). Orientation 180°:
  # the last link, and with it the brim, points in -x, towards the head, so the hat lies
  # over the head with the hand at its outer edge; at 0° the hat would hang off to the side.
  frame: gripper
  position_m: [0.0, 0.5]
  orientation_deg: 180
  ik_branch: best                        # the baseline: the IK branch nearest the start; the optimiser: every branch

duration_s: 2.0                          # assumed: an unhurried two-second motion

scene:
  # Obstacles in the arm's plane (the robot's own body). At the goal the brim (1 cm thick,
  # from x = 0 to -0.3 m at y = 0.5 m) rests one margin plus 5 mm above the head's top,
  # 0.495 - 0.025 m: the optimiser's smooth clearance bound is a lower bound, conservative
  # by a fraction of a millimetre, so a goal exactly at the margin would be out of reach.
  margin_m: 0.02                         # required clearance, any link or hat part to any obstacle
  link_radius_m: 0.025                   # links are capsules of this radius
  brim_thickness_m: 0.01
  obstacles:
    head: {type: circle, center_m: [-0.15, 0.38], radius_m: 0.09}    # top at y = 0.47 m
    torso: {type: box, center_m: [-0.2, -0.25], size_m: [0.24, 0.5]}  # x -0.32..-0.08, y -0.5..0

transcription:
  method: hermite-simpson
  intervals: 50

objective:
  effort: 1.0                            # minimise the integral of the sum of squared torques

solver:
  max_iter: 500
  ipopt:
    mu_strategy: adaptive                # 167 iterations over the 4 refined meshes (50 -> 67 intervals,
                                         #   effort 26.78) instead of 679 with mu_init 1e-3 (27.27)
