"""Problem files: reading (``yaml_reader``), the schema (``schema``, ``obstacles``) and its messages."""

from hatopt.problem.schema import *  # noqa: F401,F403
from hatopt.problem.schema import load_problem, parse_problem, Problem, ProblemError  # noqa: F401
