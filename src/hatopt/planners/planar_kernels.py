"""A planar scene's clearance rows as a few compiled kernels, shared by scenes with the same kinds.

Every smooth clearance row of ``checks.geometry`` is the same formula with other numbers: the
smooth signed distance of a point to a rounded box, one of the two riding a frame of the arm
(``geometry.RowRecipe``). So each *kind* of row (the frame, which of the two moves, whether
the box has an inside, whether a moving point is the frame's origin) is one CasADi function of
(q, 12 numbers), whose gradient and Hessian are compiled (``row_kernels.kernel_derivatives``,
cached on disk, the library named by a hash of the kinds): obstacle positions and sizes, hat
sizes and margins are numbers, so the scenes of one arm with the same kinds share a library
(another set of kinds, say without a hat or with boxes for discs, compiles its own, ~1 s).
Interpreted, the rows' Hessian was ~40 % of a hat_3r iteration (1170 instructions a row, the
sd bound's second derivatives; sharing the frame's kinematics would not help, docs/measurements.md).

The descent's few rows (``planners.descent``) stay per-row kernels, interpreted.
"""

from __future__ import annotations

import casadi as ca
import numpy as np

from hatopt.checks.geometry import RowRecipe, sd_lower_bound
from hatopt.planners.row_kernels import RowKernels

NUMBERS = 12  # see geometry.RowRecipe


def kind_function(sym, frame: str, body_moves: bool, box: tuple[bool, bool], at_origin: bool = False) -> ca.Function:
    """(q, numbers) -> the row, for the rows of one kind (see geometry.RowRecipe); ``at_origin``:
    the moving point is the frame's origin, which does not turn with the frame's own joint (the
    kind then depends on the joints the row depends on, so the Jacobian keeps CasADi's structure)."""
    q, p = ca.SX.sym("q", sym.model.nq), ca.SX.sym("p", NUMBERS)
    position, rotation = sym.frame_placement(frame)(q)
    o, ex, ey = position[0:2], rotation[0:2, 0], rotation[0:2, 1]
    if body_moves:
        c, u, v, w = o + ex * p[0] + ey * p[1], ex * p[2] + ey * p[3], -ex * p[3] + ey * p[2], p[4:6]
    else:
        c, u, v, w = p[0:2], p[2:4], p[4:6], (o if at_origin else o + ex * p[6] + ey * p[7])
    d = w - c
    x, y = u[0] * d[0] + u[1] * d[1], v[0] * d[0] + v[1] * d[1]
    row = sd_lower_bound(x, y, p[8], p[9], p[10], positive=box) - p[11]
    name = f"planar_{frame}_{'body' if body_moves else 'origin' if at_origin else 'point'}_{int(box[0])}{int(box[1])}"
    return ca.Function(name, [q, p], [row])


def planar_kernels(sym, recipes: list[RowRecipe], extra: ca.Function | None = None) -> RowKernels:
    """The clearance rows of ``recipes`` by kind, then (``extra``: q -> rows, the descent) one
    interpreted kernel per row of ``extra``, in that order (the rows of ``descent.with_descent``)."""
    keys = [(recipe.frame, recipe.body_moves, tuple(bool(b) for b in recipe.box),
             not recipe.body_moves and recipe.numbers[6] == recipe.numbers[7] == 0.0) for recipe in recipes]
    kinds = {key: i for i, key in enumerate(sorted(set(keys)))}  # in a fixed order: scenes with the same kinds share a library
    kind = [kinds[key] for key in keys]
    numbers = [recipe.numbers for recipe in recipes]
    functions = [kind_function(sym, *key) for key in kinds]
    compiled = [True] * len(functions)
    if extra is not None and extra.size1_out(0):
        q, p = ca.SX.sym("q", sym.model.nq), ca.SX.sym("p", NUMBERS)
        for r, row in enumerate(ca.vertsplit(extra(q))):
            kind.append(len(functions))
            numbers.append((0.0,) * NUMBERS)
            functions.append(ca.Function(f"extra_row_{r}", [q, p], [row]))
            compiled.append(False)
    params = np.array(numbers, float).T.reshape(NUMBERS, len(kind))
    return RowKernels(tuple(functions), np.array(kind, int), params, compile=tuple(compiled))
