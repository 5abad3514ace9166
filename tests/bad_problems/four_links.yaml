# bad input: a 4-link planar arm (the closed-form IK covers 2 and 3 links)
name: hat_3r
robot:
  link_lengths_m: [0.3, 0.2, 0.2, 0.1]
  link_masses_kg: [0.75, 0.5, 0.5, 0.25]
  joint_limits:
    lower_deg: -120
    upper_deg: 180
    velocity_rad_s: 3.0
    torque_Nm: 12.0
hat:
  mass_kg: 0.2
start:
  q_deg: [-90, 0, 0, 0]
goal:
  position_m: [0.0, 0.5]
  orientation_deg: 180
duration_s: 2.0
transcription:
  intervals: 50
