"""A planar scene's clearance rows as kernels by kind (``planners.planar_kernels``).

Reference: the rows of ``checks.geometry.clearance_function`` (the symbolic rows the optimiser
imposes, built with the scene's numbers as constants) at random configurations; the kernels'
derivatives are compared with CasADi's own in tests/test_row_kernels.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
from hatopt.planners.row_kernels import _depends_on
from hatopt.pipeline import path_constraint
from hatopt.problem import load_problem
from hatopt.task import resolve


def _kernels(name: str, **scene_changes):
    problem = load_problem(ROOT / "problems" / f"{name}.yaml")
    if scene_changes:
        problem = problem.model_copy(update={"scene": problem.scene.model_copy(update=scene_changes)})
    task = resolve(problem)
    return task, path_constraint(task)


@pytest.mark.parametrize("name", ["hat_3r", "hat_3r_head"])
def test_each_kernel_row_is_the_clearance_functions_row(name):
    task, constraint = _kernels(name)
    kernels = constraint.kernels
    assert kernels.rows == constraint.function.size1_out(0) > 50
    worth = kernels.compiled_kinds()
    assert 4 <= sum(worth) < 20  # a few kinds: frame x which side moves x shape
    rng = np.random.default_rng(7)
    low, high = task.model.lowerPositionLimit, task.model.upperPositionLimit
    compared = []
    for q in rng.uniform(low, high, (25, task.model.nq)):
        rows = np.asarray(constraint.function(q)).ravel()
        ours = np.array([float(kernels.functions[k](q, kernels.params[:, r])) for r, k in enumerate(kernels.kind)])
        assert np.allclose(ours, rows, rtol=0, atol=1e-12)
        compared.append(rows)
    assert np.min(compared) < 0 < 0.2 < np.max(compared)  # violated, near and far rows all compared


def test_each_kind_depends_on_the_joints_its_rows_depend_on():
    """The Jacobian's structure comes from the kinds (row_kernels._depends_on): each row's own
    dependence on q (its symbolic row) must be its kind's, e.g. the elbow (link 2's origin) on
    the shoulder's joint alone."""
    task, constraint = _kernels("hat_3r_head")
    kernels = constraint.kernels
    import casadi as ca

    q = ca.SX.sym("q", task.model.nq)
    rows = ca.vertsplit(constraint.function(q))
    for r, k in enumerate(kernels.kind):
        own = np.array([ca.depends_on(rows[r], q[j]) for j in range(task.model.nq)])
        assert (own == _depends_on(kernels.functions[k])).all(), constraint.names[r]


def test_a_point_at_a_frames_origin_is_its_own_kind():
    """A fixed box's distance to link 2's origin (the elbow) depends on the shoulder's joint
    only; written as a general point of link 2 its kind would depend on the elbow's joint too
    (a denser Jacobian than CasADi's own). The same value either way."""
    import casadi as ca

    from hatopt.checks.geometry import RowRecipe
    from hatopt.model.symbolic import SymbolicModel
    from hatopt.planners.planar_kernels import kind_function, planar_kernels

    task, _ = _kernels("hat_3r")
    sym = SymbolicModel(task.model)
    numbers = (-0.2, -0.25, 1.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.12, 0.25, 0.0, 0.02)  # the torso box, the point (0, 0)
    kernels = planar_kernels(sym, [RowRecipe("link2", False, (True, True), numbers)])
    assert _depends_on(kernels.functions[0]).tolist() == [True, False, False]
    general = kind_function(sym, "link2", False, (True, True))
    assert _depends_on(general).tolist() == [True, True, False]
    for q in np.random.default_rng(3).uniform(-2, 2, (5, 3)):
        assert float(kernels.functions[0](q, ca.DM(numbers))) == pytest.approx(float(general(q, ca.DM(numbers))), abs=1e-15)


def test_scenes_on_one_arm_share_their_compiled_kinds():
    """Other obstacle sizes and margins are other numbers, not other functions: both scenes'
    compiled kinds serialise alike (so they share one library on disk)."""
    _, first = _kernels("hat_3r")
    obstacles = {"head": {"type": "circle", "center_m": [-0.16, 0.44], "radius_m": 0.1},
                 "torso": {"type": "box", "center_m": [-0.21, -0.26], "size_m": [0.26, 0.48]}}
    problem = load_problem(ROOT / "problems" / "hat_3r.yaml")
    scene = type(problem.scene).model_validate({**problem.scene.model_dump(), "margin_m": 0.025,
                                                "obstacles": obstacles})
    second = path_constraint(resolve(problem.model_copy(update={"scene": scene})))
    compiled = [[f.serialize() for f, worth in zip(c.kernels.functions, c.kernels.compiled_kinds()) if worth]
                for c in (first, second)]
    assert compiled[0] == compiled[1]
    numbers = [c.kernels.params[:, c.kernels.kind < len(compiled[0])] for c in (first, second)]
    assert numbers[0].shape != numbers[1].shape or not np.allclose(*numbers)  # the numbers differ
