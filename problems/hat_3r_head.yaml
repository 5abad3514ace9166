# The tutorial's challenge on the humanoid (as hat_3r.yaml: its head and torso in the arm's plane,
# the hat put on the head), starting with the hat held at the chest, where a straight lift drives
# it through the face. Units SI; keys that take degrees end in _deg.
#
# Frame: the shoulder (joint 1) is the origin, x to the robot's side (away from the head),
# y up; the arm moves in the xy-plane and gravity acts along -y, as the tutorial assumes.
# Every number the tutorial does not give is an assumption, marked "assumed".
name: hat_3r_head
description: >
  The hat starts at the chest: the quintic baseline sweeps it through the head; the optimum
  lifts it over the head and lowers it on along the crown's axis.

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
  # Held at the brim's edge (the grip); the brim lies along the gripper's x axis (the last link,
  # continued), the crown on the gripper's -y side, which is up at the goal. Sizes assumed: a
  # small felt hat. Mass, centre of mass and inertia follow from the shape (thin shells).
  brim: {radius_m: 0.15, thickness_m: 0.01}            # radius: from the crown's axis to the gripped edge
  crown: {radius_m: 0.075, height_m: 0.1, wall_m: 0.005}  # hollow: the opening's radius, the height
                                                        #   above the brim's mid-plane, walls and top
  areal_density_kg_m2: 1.6                             # assumed: stiff felt (0.19 kg in all)

start:
  # The hat held in front of the chest, brim tilted down towards the neck: upper arm out to
  # the side, forearm raised. Lifting it straight (the quintic) drives the brim through the face.
  q_deg: [0, 120, 90]

goal:
  # The hat on the head: crown's axis through the head's top, brim level, lowered until the
  # crown's opening meets the head; the resting height is computed from the shapes (report.json
  # "resting": the gripped edge ends 0.4997 m above the shoulder, the tutorial's 0.5 m within
  # 0.3 mm). The motion ends with a straight descent along the crown's axis (the last 5 cm
  # within 2 mm of it, imposed over the last quarter of the motion).
  place_on: head
  descent_m: 0.05
  descent_time_fraction: 0.25
  ik_branch: best                        # the baseline: the IK branch nearest the start; the optimiser: every branch

duration_s: 2.0                          # assumed: an unhurried two-second motion

scene:
  # The humanoid's own body in the arm's plane (assumed sizes). The arm keeps 2 cm from both, the
  # hat 2 cm from the torso; against the head the hat's brim and the crown's outside must clear it
  # (they end a few millimetres from it), and only the crown's inside may touch it (at most 1 mm
  # deep): that is where the hat rests.
  margin_m: 0.02                         # required clearance, any link or hat part to any obstacle
  link_radius_m: 0.025                   # links are capsules of this radius
  obstacles:
    head: {type: circle, center_m: [-0.15, 0.445], radius_m: 0.09}   # top at y = 0.535 m
    torso: {type: box, center_m: [-0.2, -0.25], size_m: [0.24, 0.5]}  # x -0.32..-0.08, y -0.5..0

transcription:
  method: hermite-simpson
  intervals: 100                         # the torques ride their limits: 50 intervals re-integrate 3e-4 off

objective:
  effort: 1.0                            # minimise the integral of the sum of squared torques

solver:
  max_iter: 500
