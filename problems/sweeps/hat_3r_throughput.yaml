# The throughput benchmark of docs/sweeps.md: 10 hat masses x 20 goal heights = 200 variants of
# hat_3r.yaml at 20 intervals (~0.3 s of CPU a variant), 10 NLP structures (the hat's mass is in
# the dynamics; the goal is an NLP parameter).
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
axes:
  hat.mass_kg: {from: 0.05, to: 0.5, count: 10}
  goal.position_m[1]: {from: 0.40, to: 0.685, count: 20}
