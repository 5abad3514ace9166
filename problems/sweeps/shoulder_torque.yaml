# How strong must the shoulder servo be? hat_3r.yaml with the shoulder's torque limit from 2 to
# 12 N·m (elbow and wrist as in the file): where each planner stops being feasible, and what the
# optimum costs. 11 variants at the file's 50 intervals:
#
#   hatopt sweep problems/sweeps/shoulder_torque.yaml
base: ../hat_3r.yaml
axes:
  robot.joint_limits.torque_Nm[0]: {from: 2, to: 12, count: 11}
