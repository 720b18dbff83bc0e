"""The search: the loop over a list of paths on one :class:`~flexbvp.search.state.SearchState`,
then the choice of the result (docs/solver.md, "The search").

:data:`SEARCH_ORDER` lists the paths that solve the asked problem itself, cheapest first: what
they find bounds the work of the ones after. :func:`flexbvp.search.solve.solve` adds the paths
that reach it from a neighbour (``modes``, ``homotopy``); the modes and homotopy paths solve
their neighbours by :func:`search` with :data:`SEARCH_ORDER`.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from ..events import PathEnded, PathStarted, Sink, emit
from ..exceptions import ConfigError
from ..options import SolveOptions
from ..planner import Planning
from ..solution import Solution
from .direct_path import DirectPath
from .paths import CautiousPath, ContinuationPath, FinalValuesPath, Path, ShootingPath
from .raised import RaisedDirectPath
from .state import SearchState

#: The paths of the search on the asked problem, in the order they run.
SEARCH_ORDER: tuple[Path, ...] = (
    DirectPath(),
    ContinuationPath(),
    FinalValuesPath(),
    CautiousPath(),
    RaisedDirectPath(),
    ShootingPath(),
)


def search(
    problem,
    options: SolveOptions,
    events: Sink | None,
    *,
    paths: Sequence[Path] = SEARCH_ORDER,
    planning: Planning | None = None,
    guess: tuple[np.ndarray, np.ndarray] | None = None,
    guess_R_scale: float | None = None,
) -> Solution:
    """Run every path of ``paths`` that is wanted, in order, and return the answer.

    ``planning``, ``guess`` and ``guess_R_scale`` are those of :func:`flexbvp.solve`.
    """
    state = SearchState(
        problem, options, events, planning=planning, guess=guess, guess_R_scale=guess_R_scale
    )
    for path in paths:
        if not path.wanted(state):
            continue
        emit(events, PathStarted(path.name))
        ended = path.run(state)
        cost, verdict = (np.nan, "") if ended is None else (ended.cost, ended.verdict)
        emit(events, PathEnded(path.name, cost, verdict))
    return state.answer()


def resolved_options(problem, options: SolveOptions | None, method: str | None) -> SolveOptions:
    """``options`` (default: what ``problem.solver`` asks for) with ``method`` when given."""
    try:
        return (options or SolveOptions.from_problem(problem)).replace(
            **({"method": method} if method is not None else {})
        )
    except ValueError as error:
        raise ConfigError([f"solver options: {error}"]) from None
