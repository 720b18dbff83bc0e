"""The homotopy the search falls back on: from the unloaded arm to the loaded one.

When no path of :func:`flexbvp.search.loop.search` ends on a local minimum, the problem is
often one the planner can solve with less load on the arm: a tip payload or gravity changes the
extremals' landscape (the payload case in docs/solver.md, where the first large R-step lands on
a saddle branch), while the same arm without them solves. :func:`solve_with_fallback_homotopy`
then solves the unloaded arm (its own search, continuation in R included) and continues in the
load from 0 to the asked value at the asked R (:func:`flexbvp.search.homotopy.solve_by_homotopy`),
checks the end with Jacobi's condition, and returns whichever of the two answers is the better
minimum, listing both extremals.

Only loads are continued in, because their zero is a natural start that keeps the state layout:
a stiffness, a damping or a path has no such neutral value, and the direct starts are what the
search uses for those.
"""

from __future__ import annotations

import time

from ..config.schema import Problem
from ..events import Sink, note_sink
from ..options import SolveOptions
from ..solution import Solution
from .alternatives import is_minimum, the_better, verdict
from .homotopy import homotopy_solve
from .state import SearchState


def load_fields(problem: Problem) -> list[tuple[str, float]]:
    """The fields that load the arm beyond its own links, each with its start value 0: the tip
    payload's mass and inertia and gravity, those that are not zero already."""
    robot = problem.robot
    candidates = [
        ("robot.payload.mass", robot.payload.mass),
        ("robot.payload.inertia", robot.payload.inertia),
        ("robot.gravity", robot.gravity),
    ]
    return [(path, 0.0) for path, value in candidates if value != 0.0]


def wanted(solution: Solution, options: SolveOptions, problem: Problem) -> bool:
    """Whether the fallback homotopy should run after ``solution`` (the search's answer)."""
    return "homotopy" in options.paths and bool(load_fields(problem)) and not is_minimum(solution)


class LoadHomotopyPath:
    """The ``homotopy`` path: from the unloaded arm, when the search found no local minimum."""

    name = "homotopy"

    def wanted(self, state: SearchState) -> bool:
        options, problem = state.options, state.problem
        if state.given or "homotopy" not in options.paths or not load_fields(problem):
            return False  # decided before the search's answer is asked for
        return wanted(state.answer(), options, problem)

    def run(self, state: SearchState) -> None:
        state.solution = solve_with_fallback_homotopy(
            state.problem, state.answer(), state.options, state.events
        )


def solve_with_fallback_homotopy(
    problem: Problem,
    found: Solution,
    options: SolveOptions,
    events: Sink | None,
) -> Solution:
    """The better of ``found`` (the search's answer) and the homotopy from the unloaded arm."""
    progress = note_sink(events)
    fields = load_fields(problem)
    names = ", ".join(path for path, _ in fields)
    how = f"homotopy from the unloaded arm ({names} from 0)"
    deadline = None
    if options.time_limit is not None:
        left = options.time_limit - found.stats.time_s
        if left <= 0.0:
            found.extra_warnings.append(f"no time was left for the {how}")
            return found
        deadline = time.perf_counter() + left
        options = options.replace(time_limit=left)
    progress(f"no path ended on a local minimum; trying the {how}")
    # the start problem's own search must not come back here
    start_paths = tuple(p for p in options.paths if p != "homotopy")
    reached = homotopy_solve(
        problem,
        fields,
        options=options.replace(starts=start_paths),
        events=events,
        deadline=deadline,
    )
    progress(
        f"{how}: "
        + (
            f"an extremal of cost {reached.cost['total']:.6g}, {verdict(reached)}"
            if reached.success
            else f"did not reach the asked problem ({reached.message})"
        )
    )
    return the_better(found, reached, how)
