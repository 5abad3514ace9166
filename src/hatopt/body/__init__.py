"""The humanoid's own body as obstacles for an arm cut out of an example-robot-data robot.

* :mod:`.collision` — the full robot's collision geometry reduced with the arm, each piece
  tagged moving or fixed, and the list of pairs that matter (with what was left out and why);
* :mod:`.proxies` — capsules that contain every collision mesh, and a smooth CasADi lower
  bound of their distances for the optimiser;
* :mod:`.mesh_clearance` — the independent gate: coal distances on the actual meshes along a
  whole trajectory at >= 1 kHz.

Nothing here is wired into the planners: the functions take plain inputs (robot name, joint
names, ``pinocchio.Model``, arrays, a trajectory with ``sample`` and ``duration``).
"""
