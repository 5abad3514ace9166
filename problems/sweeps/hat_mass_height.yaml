# How heavy a hat, and how high a goal, can the 3R arm of hat_3r.yaml manage in 2 s, and how
# much effort does the optimum save over the IK + quintic baseline?
# 8 hat masses x 8 goal heights = 64 variants, each solved and verified as `hatopt solve` does
# (the file's 50 intervals and default checks; ~1 s of CPU a variant).
#
#   hatopt sweep problems/sweeps/hat_mass_height.yaml                    # 2 local workers
#   hatopt sweep problems/sweeps/hat_mass_height.yaml --scheduler tcp://HOST:8786
#
# Writes results/sweeps/hat_mass_height/: sweep.csv, sweep_maps.png, variants/*.json.
base: ../hat_3r.yaml
axes:
  hat.mass_kg: {from: 0.1, to: 0.8, count: 8}
  goal.position_m[1]: {from: 0.40, to: 0.68, count: 8}
