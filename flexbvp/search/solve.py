"""``flexbvp.solve``: a problem's answer, by the paths its ``solver.starts`` allows.

A problem with ``solver.homotopy`` is reached from its start problem by continuation in the
fields it names (:func:`flexbvp.search.homotopy.solve_by_homotopy`). Every other problem goes
to the search (:func:`flexbvp.search.loop.search`) over :data:`PATHS`: the paths on the asked
problem (:data:`~flexbvp.search.loop.SEARCH_ORDER`), then, when they end on no local minimum,
the start from fewer modes (:mod:`flexbvp.search.modes`) and the homotopy from the unloaded arm
(:mod:`flexbvp.search.automatic`). A problem with limits is reached from its problem
without them (:mod:`flexbvp.search.limited`); its homotopy, guess and planning apply only there:
the limits are always moved and smoothed by that search. A problem on a tip path in ``s`` (its
timing law planned, ``t_final`` free or given) goes to :mod:`flexbvp.search.timing_law`: the
fixed-time problem at the guess, ``t_final`` released, the limits smoothed.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from ..events import Sink, fan_out, log_event, text_sink
from ..exceptions import ConfigError
from ..ocp.limits import LimitedProblem
from ..options import SolveOptions
from ..planner import Planning
from ..solution import Solution
from .automatic import LoadHomotopyPath
from .homotopy import homotopy_solve
from .limited import solve_with_limits
from .loop import SEARCH_ORDER, resolved_options, search
from .modes import ModesPath
from .paths import Path
from .timing_law import solve_on_path

#: Every path of a solve, in the order they run.
PATHS: tuple[Path, ...] = (*SEARCH_ORDER, ModesPath(), LoadHomotopyPath())


def solve(
    problem,
    *,
    options: SolveOptions | None = None,
    method: str | None = None,
    progress: Callable[[str], None] | None = None,
    events: Sink | None = None,
    planning: Planning | None = None,
    guess: tuple[np.ndarray, np.ndarray] | None = None,
    guess_R_scale: float | None = None,
) -> Solution:
    """Solve ``problem`` (a :class:`flexbvp.config.Problem`).

    Parameters
    ----------
    problem : flexbvp.config.Problem
    options : SolveOptions, optional
        How to solve; default: what ``problem.solver`` asks for
        (:meth:`SolveOptions.from_problem`).
    method : {"auto", "collocation", "shooting"}, optional
        Overrides ``options.method``.
    progress : callable, optional
        ``progress(line)`` gets one line per step, note and warning (the events' text).
    events : callable, optional
        ``events(event)`` gets every :mod:`flexbvp.events` event. Either way every event also
        goes to the ``"flexbvp"`` logger.
    planning : Planning, optional
        A result of :func:`flexbvp.build` to reuse (the model and generated code are then not
        rebuilt). It is not changed by the solve. With it, only the paths on the asked problem
        run. For a problem with limits it is the limited problem's (its problem without them
        is then searched as without ``planning``).
    guess : (t, y), optional
        A first guess at the requested R: ``t`` shape (m,), ``y = [x; lambda]`` shape
        (2N, m), e.g. ``(solution.mesh, solution.y_mesh)`` of another solve or
        ``flexbvp.load_solution_mesh("solution.npz")``. The solve then starts at the requested
        R (no continuation, unless ``options.continuation`` lists values), by the paths on the
        asked problem only. For a problem with limits it is a guess at the problem without
        them; the limits are then reached from that problem's optimum as always.
    guess_R_scale : float, optional
        With ``guess``: start at this multiple of the requested R from it, and continue in R
        from there (``options.continuation`` "auto"); default: at the requested R.

    Returns
    -------
    Solution
        Converged or not; see ``Solution.success`` and ``Solution.message``.
    """
    sink = fan_out(log_event, events, None if progress is None else text_sink(progress))
    options = resolved_options(problem, options, method)
    if problem.task.path_parameter == "s":  # the timing law planned (flexbvp.search.timing_law)
        _refuse_on_path(problem, guess)
        return solve_on_path(problem, options, sink, planning=planning)
    if problem.limits.any:  # the problem without them first (flexbvp.search.limited)
        if planning is not None and not isinstance(planning.ocp, LimitedProblem):
            raise ConfigError("planning: it was built without the problem's limits")
        return solve_with_limits(
            problem,
            options,
            sink,
            lambda free: solve(
                free, options=options, events=sink, guess=guess, guess_R_scale=guess_R_scale
            ),
            planning=planning,
        )
    asks_homotopy = getattr(problem.solver, "homotopy", None) is not None
    if asks_homotopy and guess is None and planning is None:
        return homotopy_solve(problem, options=options, events=sink)
    return search(
        problem,
        options,
        sink,
        paths=PATHS,
        planning=planning,
        guess=guess,
        guess_R_scale=guess_R_scale,
    )


def _refuse_on_path(problem, guess) -> None:
    """What the search of a tip path in s does not take, refused rather than ignored."""
    errors = []
    if guess is not None:
        errors.append(
            "guess: not taken on a tip path in s (the search starts from the timing law's own "
            "first guess at t_final_guess)"
        )
    if getattr(problem.solver, "homotopy", None) is not None:
        errors.append("solver.homotopy: not taken on a tip path in s")
    if errors:
        raise ConfigError(errors)
