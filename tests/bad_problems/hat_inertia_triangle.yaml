# bad input: hat principal moments that break the triangle inequality (no rigid body has them)
name: hat_3r
robot:
  link_lengths_m: [0.4, 0.3, 0.1]
  link_masses_kg: [1.0, 0.75, 0.25]
  joint_limits:
    lower_deg: [-120, -150, -150]
    upper_deg: [180, 150, 150]
    velocity_rad_s: [3.0, 3.0, 3.0]
    torque_Nm: [12.0, 6.0, 2.0]
hat:
  mass_kg: 0.2
  inertia_kg_m2: [1.0, 1.0e-6, 1.0e-6]
start:
  q_deg: [-90, 0, 0]
goal:
  position_m: [0.0, 0.5]
  orientation_deg: 180
duration_s: 2.0
transcription:
  intervals: 50
