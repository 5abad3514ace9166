"""Problem files: the schema (``schema``, ``obstacles``, ``types``), reading (``load``, ``yaml_reader``)
and the validation messages (``messages``)."""

from hatopt.problem.load import load_problem, parse_problem
from hatopt.problem.schema import (
    Discretisation,
    FixedDuration,
    FreeDuration,
    Hat,
    LoadedArm,
    MultiStart,
    Objective,
    PlanarArm,
    PlanarGoal,
    Problem,
    Refine,
    Solver,
    SpatialGoal,
    Verify,
)
from hatopt.problem.yaml_reader import MAX_FILE_BYTES, ProblemError

__all__ = ["Discretisation", "FixedDuration", "FreeDuration", "Hat", "LoadedArm", "MAX_FILE_BYTES", "MultiStart", "Objective",
           "PlanarArm", "PlanarGoal", "Problem", "ProblemError", "Refine", "Solver", "SpatialGoal", "Verify",
           "load_problem", "parse_problem"]
