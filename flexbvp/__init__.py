"""flexbvp: optimal trajectory planning for flexible, redundant planar arms by the indirect method.

The library in four calls::

    from flexbvp import load_problem, solve
    problem = load_problem("problem.yaml")      # or load_example("paper-deflection")
    solution = solve(problem)                     # or solve(problem, options=SolveOptions(...))
    solution.metrics["J_deflection"], solution.evaluate(t)["theta"]

The names below are imported when first used (PEP 562), so that ``import flexbvp`` -- and the
``flexbvp`` command, which imports this package first -- costs nothing until the library is
used: ``flexbvp --version`` need not load NumPy, SciPy and SymPy.
"""

import importlib
import typing

from ._version import __version__

#: Each public name and the module it comes from.
_SOURCES = {
    "Problem": "config",
    "dump_problem": "config",
    "load_problem": "config",
    "parse_problem": "config",
    "solve": "search.solve",
    "EXAMPLES": "examples",
    "load_example": "examples",
    "CacheError": "exceptions",
    "ConfigError": "exceptions",
    "ExpressionError": "exceptions",
    "FlexbvpError": "exceptions",
    "IntegrationError": "exceptions",
    "ModelError": "exceptions",
    "OutputLocationError": "exceptions",
    "SingularReductionError": "exceptions",
    "SolveOptions": "options",
    "Planning": "planner",
    "build": "planner",
    "preflight": "problem_checks",  # no solver imported: what `flexbvp check` runs
    "load_solution_mesh": "report",
    "write_output": "report",
    "Solution": "solution",
}

if typing.TYPE_CHECKING:  # what a type checker and an editor see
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
    from .planner import Planning, build
    from .problem_checks import preflight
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


def __getattr__(name: str):
    source = _SOURCES.get(name)
    if source is None:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{source}", __name__), name)
    globals()[name] = value  # imported once
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
