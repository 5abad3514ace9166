# How heavy a hat, and how high a goal, can the 3R arm manage, and what does the optimum save?
# 10 hat masses x 20 goal heights = 200 variants of hat_3r.yaml, each solved as `hatopt solve`
# does (precheck, IK + quintic baseline, collocation optimum, both verified).
#
#   hatopt sweep problems/sweeps/hat_mass_height.yaml              # 2 local worker processes
#   hatopt sweep problems/sweeps/hat_mass_height.yaml --scheduler tcp://HOST:8786
#
# The hat's mass enters the dynamics (the NLP's structure: one solver per mass, reused by a
# worker for every height); the goal is an NLP parameter.
base: ../hat_3r.yaml
set:
  # A coarse mesh for a quick sweep (~1 s a variant). At 20 intervals the optimum's
  # re-integration gap is about 4e-3 rad (the default gate, 1e-4, needs ~50 intervals), so the
  # gate is loosened here to let the limits, not the mesh, decide feasibility; solve a chosen
  # variant again at the default mesh before trusting its figures.
  transcription.intervals: 20
  verify.defect_tol: 1.0e-2
axes:
  hat.mass_kg: {from: 0.05, to: 0.5, count: 10}
  goal.position_m[1]: {from: 0.40, to: 0.685, count: 20}
