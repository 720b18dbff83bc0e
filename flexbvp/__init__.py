"""flexbvp: optimal trajectory planning for flexible, redundant planar arms by the indirect method.

The library in four calls::

    from flexbvp import load_problem, solve
    problem = load_problem("problem.yaml")      # or load_example("paper-deflection")
    solution = solve(problem)                     # or solve(problem, options=SolveOptions(...))
    solution.metrics["J_deflection"], solution.evaluate(t)["theta"]
"""

from ._version import __version__
from .config import Problem, dump_problem, load_problem, parse_problem
from .examples import EXAMPLES, load_example
from .exceptions import (
    CacheError,
    ConfigError,
    ExpressionError,
    FlexbvpError,
    IntegrationError,
    ModelError,
    OutputLocationError,
    SingularReductionError,
)
from .options import SolveOptions
from .planner import Planning, build, preflight
from .report import load_solution_mesh, write_output
from .search.solve import solve
from .solution import Solution

__all__ = [
    "EXAMPLES",
    "CacheError",
    "ConfigError",
    "ExpressionError",
    "FlexbvpError",
    "IntegrationError",
    "ModelError",
    "OutputLocationError",
    "Planning",
    "Problem",
    "SingularReductionError",
    "Solution",
    "SolveOptions",
    "__version__",
    "build",
    "dump_problem",
    "load_example",
    "load_problem",
    "load_solution_mesh",
    "parse_problem",
    "preflight",
    "solve",
    "write_output",
]
