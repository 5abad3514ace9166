# How heavy a hat, and how tall the head it goes on, can the 3R arm of hat_3r.yaml manage in 2 s,
# and how much effort does the optimum save over the IK + quintic baseline? The hat's mass comes
# from its felt's areal density (hat_3r: 1.6 kg/m^2, 0.19 kg; 0.8-4.0 kg/m^2 is 0.09-0.47 kg);
# the head is moved up and down (its centre's y), the goal follows it (place_on: head, the
# resting height computed per variant). 4 x 4 = 16 variants, each solved and verified as
# `hatopt solve` does (the file's 100 intervals and default checks), each its own NLP structure
# (the head is an obstacle of the NLP); about a minute of CPU each.
#
#   hatopt sweep problems/sweeps/hat_mass_height.yaml                    # 2 local workers
#   hatopt sweep problems/sweeps/hat_mass_height.yaml --scheduler tcp://HOST:8786
#
# Writes results/sweeps/hat_mass_height/: sweep.csv, sweep_maps.png, variants/*.json.
base: ../hat_3r.yaml
axes:
  hat.areal_density_kg_m2: {from: 0.8, to: 4.0, count: 4}
  scene.obstacles.head.center_m[1]: {from: 0.395, to: 0.52, count: 4}
