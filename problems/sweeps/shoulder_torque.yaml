# How strong must the shoulder servo be? hat_3r with the shoulder's torque limit from 2 to 12 N·m
# (the elbow's and wrist's as in the file): where each planner stops being feasible, and what
# the optimum costs. 11 variants; `hatopt sweep problems/sweeps/shoulder_torque.yaml`.
base: ../hat_3r.yaml
set:
  transcription.intervals: 20
  verify.defect_tol: 1.0e-2        # see hat_mass_height.yaml: a coarse mesh, a looser re-integration gate
axes:
  robot.joint_limits.torque_Nm[0]: {from: 2, to: 12, count: 11}
