"""Boundary-value methods (no SymPy here) and the continuation driver that steers them.

:func:`solve_bvp` is the library's entry point, with ``scipy.integrate.solve_bvp``'s interface
and ``method=`` "collocation", "shooting" or "auto" (:mod:`.api`). ``METHODS`` maps a method
name to the module that implements it; every module exposes
``solve(bvp, t, y, *, tol, max_nodes, **options) -> BVPSolution`` (see ``base``), and
:func:`get_method` returns that contract bound to :func:`.api.solve_problem`, the same entry
point for a :class:`BVP` (``method="auto"`` is no entry here: it is two methods, and the
planner's ``method: auto`` runs its own fallback over whole continuations, ``auto.py``).
"""

from functools import partial

from .api import METHOD_OPTIONS, BVPResult, solve_bvp, solve_problem
from .base import BVP, BVPSolution

METHODS = {
    "collocation": "flexbvp.solvers.collocation",
    "collocation6": "flexbvp.solvers.lobatto",
    "shooting": "flexbvp.solvers.shooting",
}


def get_method(name):
    """The method called ``name`` as ``solve(bvp, t, y, *, tol, max_nodes, **options)``."""
    if name not in METHODS:
        known = ", ".join(sorted(METHODS))
        raise ValueError(f"unknown method {name!r}; expected one of {known}")
    return partial(solve_problem, method=name)


__all__ = [
    "BVP",
    "BVPResult",
    "BVPSolution",
    "METHODS",
    "METHOD_OPTIONS",
    "get_method",
    "solve_bvp",
    "solve_problem",
]
