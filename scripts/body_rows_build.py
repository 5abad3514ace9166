"""How long building a lazy round's body rows takes: the whole clearance function inlined at every
node (``old``, as before 2026-12-22) against ``collocation.RowSubsets`` (``new``).

    python scripts/body_rows_build.py talos_hat new    # docs/body-collision.md
    python scripts/body_rows_build.py talos_hat old

5 % of the (row, node) pairs at 61 nodes are imposed at random (seed 0); prints the seconds to
build the rows' expressions and their Jacobian, the instruction count and the sum of the rows at
the start (the same in both modes).
"""

import sys
import time

import casadi as ca
import numpy as np

from hatopt.pipeline import path_constraint
from hatopt.planners.collocation import RowSubsets
from hatopt.problem import load_problem
from hatopt.task import resolve

name, mode = sys.argv[1], sys.argv[2]
task = resolve(load_problem(f"problems/{name}.yaml"))
constraint = path_constraint(task)
print("rows", len(constraint.names), flush=True)
nodes = 61
Q = ca.SX.sym("Q", task.model.nq, nodes)
active = np.random.default_rng(0).random((len(constraint.names), nodes)) < 0.05
started = time.perf_counter()
if mode == "old":
    at = {k: constraint.function(Q[:, k]) for k in range(nodes)}
else:
    subsets, at = RowSubsets(constraint.function), {}
    for k in range(nodes):
        rows = tuple(int(r) for r in np.flatnonzero(active[:, k]))
        at[k] = dict(zip(rows, ca.vertsplit(subsets(rows)(Q[:, k]))))
exprs = [ca.horzcat(*[at[k][r] for k in np.flatnonzero(active[r])]) for r in np.flatnonzero(active.any(1))]
g = ca.vertcat(*[ca.vec(e) for e in exprs])
f = ca.Function("g", [Q], [g])
built = time.perf_counter() - started
ca.Function("J", [Q], [ca.jacobian(g, Q)])
print(f"{mode}: expressions {built:.2f} s, with the Jacobian {time.perf_counter() - started:.2f} s, "
      f"{f.n_instructions()} instructions", flush=True)
print("sum of the rows at the start", float(ca.sum1(f(np.tile(task.q_start[:, None], (1, nodes))))))
