"""``flexbvp.solve``: the planner, or a homotopy when the problem file asks for one.

A problem with ``solver.homotopy`` is reached from its start problem by continuation in the
fields it names (:func:`flexbvp.search.homotopy.solve_by_homotopy`); every other problem, and any
solve given a first guess or a built planning, goes to :func:`flexbvp.planner.solve`. When that
search ends on no local minimum, an arm with more than two modes on a link is solved with fewer
and the rest added (:mod:`flexbvp.search.modes`), and an arm that carries a load (payload,
gravity) is reached by the homotopy from the unloaded arm (:mod:`flexbvp.search.automatic`).
``solver.starts`` may ask for either path by name; with only them, the search itself does not run.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from . import planner
from .exceptions import ConfigError
from .options import SolveOptions
from .solution import Solution


def solve(
    problem,
    *,
    options: SolveOptions | None = None,
    method: str | None = None,
    progress: Callable[[str], None] | None = None,
    planning: planner.Planning | None = None,
    guess: tuple[np.ndarray, np.ndarray] | None = None,
) -> Solution:
    """Solve ``problem``; the parameters are those of :func:`flexbvp.planner.solve`."""
    homotopy = getattr(problem.solver, "homotopy", None)
    if homotopy is not None and guess is None and planning is None:
        from .search.homotopy import solve_by_homotopy

        return solve_by_homotopy(
            problem, options=_options(problem, options, method), progress=progress
        )
    options = _options(problem, options, method)
    if guess is not None or planning is not None:
        # the caller chose the path
        return planner.solve(
            problem, options=options, progress=progress, planning=planning, guess=guess
        )
    from .search import automatic, modes

    say = progress or (lambda line: None)
    found = None
    if set(options.paths) & set(modes.SEARCH_PATHS) or not modes.wanted(None, options, problem):
        found = planner.solve(problem, options=options, progress=progress)
    if modes.wanted(found, options, problem):
        found = modes.solve_from_fewer_modes(problem, found, options, say)
    if not automatic.wanted(found, options, problem):
        return found
    return automatic.solve_with_fallback_homotopy(problem, found, options, say)


def _options(problem, options: SolveOptions | None, method: str | None) -> SolveOptions:
    try:
        return (options or SolveOptions.from_problem(problem)).replace(
            **({"method": method} if method is not None else {})
        )
    except ValueError as error:
        raise ConfigError([f"solver options: {error}"]) from None
