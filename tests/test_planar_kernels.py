"""A planar scene's clearance rows as kernels by kind (``planners.planar_kernels``).

Reference: the rows of ``checks.geometry.clearance_function`` (the symbolic rows the optimiser
imposes, built with the scene's numbers as constants) at random configurations; the kernels'
derivatives are compared with CasADi's own in tests/test_row_kernels.py.
"""

from __future__ import annotations

import numpy as np
import pytest

from conftest import ROOT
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
    for q in rng.uniform(low, high, (25, task.model.nq)):
        rows = np.asarray(constraint.function(q)).ravel()
        ours = np.array([float(kernels.functions[k](q, kernels.params[:, r])) for r, k in enumerate(kernels.kind)])
        assert np.allclose(ours, rows, rtol=0, atol=1e-12)
    assert rows.min() < 0.02 and rows.max() > 0.2  # near and far rows both compared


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
