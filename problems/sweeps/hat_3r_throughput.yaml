# The throughput benchmark of docs/sweeps.md: 10 hat weights x 20 shoulder torque limits = 200
# variants of hat_3r.yaml at 20 intervals, 10 NLP structures (the hat's mass, from its felt's
# areal density, is in the dynamics; the torque limits are NLP bounds). hat_3r's hat has a
# shape, so its mass is derived (0.19 kg at 1.6 kg/m^2; 0.4-4.0 kg/m^2 is 0.05-0.47 kg).
#
#   hatopt sweep problems/sweeps/hat_3r_throughput.yaml --workers 2 --out /tmp/t2
#   hatopt sweep problems/sweeps/hat_3r_throughput.yaml --workers 1 --out /tmp/t1
#   hatopt sweep problems/sweeps/hat_3r_throughput.yaml --workers 2 --no-group --out /tmp/t0
#
# Not a design answer: at 20 intervals the optimum's re-integration gap is about 4e-3 rad (the
# default gate, 1e-4, needs ~50 intervals); the gate is loosened so that most plans pass, and
# the red corner of its maps is still the mesh, not the arm. See hat_mass_height.yaml for that.
base: ../hat_3r.yaml
set:
  transcription.intervals: 20
  verify.defect_tol: 1.0e-2
  multistart: false                 # one start, one mesh: the unit of work is one solve
  refine: false
axes:
  hat.areal_density_kg_m2: {from: 0.4, to: 4.0, count: 10}
  robot.joint_limits.torque_Nm[0]: {from: 6, to: 16, count: 20}
