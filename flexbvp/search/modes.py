"""A start from fewer modes: solve the arm with fewer elastic modes, then add the rest.

A flexible link's assumed modes are its clamped-free eigenfunctions (or the eigenmodes of one
finite-element beam), each normalised to a unit tip value: the first ``k`` of them are the same
functions whatever the number kept (:func:`flexbvp.model.links.link_properties`). So a solution
of the arm with fewer modes is a point of the full state space too, with the left-out modal
coordinates, their rates and their costates at zero (:func:`embed`): there the full arm's mass
matrix, velocity terms, tip and cost restricted to the kept coordinates are the fewer-mode
arm's, to round-off (``tests/test_search_modes.py``). What it lacks is the left-out modes' own
response to the motion, small when their frequencies are far above what the motion excites.

The number of modes cannot be continued in like a real field (docs/problem-file.md,
``solver.homotopy``): it changes the state layout. It is stepped instead, with a step rule like
the R-continuation's: the arm with at most :data:`FEWEST_MODES` modes per link
(:func:`fewest_modes`: the paper's model, which the search solves fastest and most reliably) is
solved by the search, then its solution is embedded in the asked arm and refined by the
indirect method at the requested R, without continuation. A refinement that fails is retried
once by a short R-continuation: from :data:`RETRY_R_SCALE` times the requested R, from the same
embedded guess (a larger R is a better-conditioned problem whose optimum moves the new modes
less). When that fails too, the step is halved (:func:`halfway`): the arm with modes halfway
is refined first, and from it the asked one again. The path ends at the asked modes, its end
checked by Jacobi's condition like every extremal (docs/solver.md, "Several extremals"), or when
a step of one mode per link fails: then the search's answer stands, or, when the search did not
run, the asked problem's own R-continuation is the answer (a solution with fewer modes is
another problem's).

Why the whole step first: on the arms measured the fewest-mode optimum embedded converges at
the asked modes as fast as from a rung halfway (benchmarks/results/search_design.md), so a rung
only adds its own solves. The halving is for arms whose optimum leans on the modes left out
more than those do.
"""

from __future__ import annotations

import time

import numpy as np

from ..config.schema import Problem
from ..config.validation import parse_problem
from ..events import Sink, note_sink
from ..options import SolveOptions
from ..planner import build
from ..solution import Solution
from .alternatives import the_better, verdict
from .loop import SEARCH_ORDER, search
from .paths import NAMES_ON_THE_PROBLEM
from .state import SearchState

__all__ = [
    "FEWEST_MODES",
    "RETRY_R_SCALE",
    "ModesPath",
    "embed",
    "kept_indices",
    "fewest_modes",
    "halfway",
    "solve_from_fewer_modes",
    "wanted",
    "with_modes",
]

#: The bottom rung: at most this many modes per flexible link.
FEWEST_MODES = 2
#: A rung whose refinement at the requested R fails is retried by an R-continuation from this
#: multiple of the requested R to it (the control term then dominates more, and the optimum
#: moves the new modes less).
RETRY_R_SCALE = 100.0


def mode_counts(problem: Problem) -> tuple[int, ...]:
    """The number of modes of each link (0 for a rigid one)."""
    return tuple(link.num_elastic for link in problem.robot.links)


def fewest_modes(counts: tuple[int, ...]) -> tuple[int, ...]:
    """Where the path starts: ``min(m_i, FEWEST_MODES)`` modes on link ``i``."""
    return tuple(min(m, FEWEST_MODES) for m in counts)


def halfway(below: tuple[int, ...], above: tuple[int, ...]) -> tuple[int, ...]:
    """The modes halfway from ``below`` to ``above`` (at least one more on every link that has
    more above), or ``below`` itself when every link is within one mode of ``above``.

    ``halfway((0, 2), (0, 6)) == (0, 4)``; ``halfway((0, 2), (0, 3)) == (0, 2)``.
    """
    if all(a - b <= 1 for b, a in zip(below, above, strict=True)):
        return below
    return tuple(b + max((a - b) // 2, min(a - b, 1)) for b, a in zip(below, above, strict=True))


def wanted(found: Solution | None, options: SolveOptions, problem: Problem) -> bool:
    """Whether the modes path should run after ``found`` (the search's answer; None when the
    search did not run): allowed, some link with more than :data:`FEWEST_MODES` modes, and,
    unless the path was asked for by name, no local minimum found."""
    if "modes" not in options.paths or max(mode_counts(problem), default=0) <= FEWEST_MODES:
        return False
    if found is None or options.starts != "auto":
        return True
    return not (found.success and found.second_order.minimum)


def kept_indices(fewer: tuple[int, ...], counts: tuple[int, ...]) -> np.ndarray:
    """Where each state component of the arm with ``fewer`` modes per link sits in the state
    ``x = [theta, theta_dot, Phi, Phi_dot]`` of the arm with ``counts`` (docs/model.md): the
    joints' in place, each link's first ``fewer[i]`` modal coordinates at the start of its own."""
    n = len(counts)
    r = sum(counts)
    starts = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(int)
    modal = np.concatenate(
        [start + np.arange(k) for start, k in zip(starts, fewer, strict=True)] + [np.zeros(0)]
    ).astype(int)
    return np.concatenate([np.arange(2 * n), 2 * n + modal, 2 * n + r + modal]).astype(int)


def embed(y: np.ndarray, fewer: tuple[int, ...], counts: tuple[int, ...]) -> np.ndarray:
    """``y = [x; lambda]`` of the arm with ``fewer`` modes per link in the layout of the arm with
    ``counts``: the left-out modal coordinates, their rates and their costates zero.

    ``y`` has shape (2 N_fewer, m); the result (2 N, m).
    """
    kept = kept_indices(fewer, counts)
    size = 2 * (len(counts) + sum(counts))
    small = kept.size
    y = np.asarray(y, dtype=float)
    if y.shape[0] != 2 * small:
        raise ValueError(f"y has {y.shape[0]} rows; the arm with {fewer} modes has {2 * small}")
    out = np.zeros((2 * size,) + y.shape[1:])
    out[kept] = y[:small]
    out[size + kept] = y[small:]
    return out


def with_modes(problem: Problem, fewer: tuple[int, ...]) -> Problem:
    """``problem`` with ``fewer[i]`` modes on link ``i`` (at most its own): the same arm, task and
    weights, restricted to the kept coordinates (``C`` or ``Q``, the initial and fixed final
    modal values), validated anew. Without ``solver.homotopy`` (it is the asked problem's path)."""
    counts = mode_counts(problem)
    if any(k > m for k, m in zip(fewer, counts, strict=True)):
        raise ValueError(f"cannot embed {fewer} modes in {counts}")
    document = problem.to_dict()
    document["solver"]["homotopy"] = None
    for link, k in zip(document["robot"]["links"], fewer, strict=True):
        if link.get("flexible"):
            link["modes"] = k
    kept = kept_indices(fewer, counts)
    n = len(counts)
    modal = kept[2 * n : 2 * n + (kept.size - 2 * n) // 2] - 2 * n
    objective = document["objective"]
    if objective["kind"] == "deflection":
        objective["C"] = _restricted(objective["C"], modal)
    elif objective["kind"] == "custom":
        objective["Q"] = _restricted(objective["Q"], kept)
    for section in ("initial", "final"):
        for block in ("phi", "phi_dot"):
            values = document.get(section, {}).get(block)
            if isinstance(values, list):
                document[section][block] = [values[i] for i in modal]
    return parse_problem(document, f"<{problem.name} with modes {fewer}>")


def _restricted(matrix, index: np.ndarray) -> list:
    return np.asarray(matrix, dtype=float)[np.ix_(index, index)].tolist()


def describe(counts: tuple[int, ...]) -> str:
    """``"2 modes on link 2"``, ``"2 and 4 modes on links 2 and 3"``: the flexible links'."""
    links = [(i, m) for i, m in enumerate(counts, start=1) if m]
    if len(links) == 1:
        i, m = links[0]
        return f"{m} mode{'s' if m != 1 else ''} on link {i}"
    modes = ", ".join(str(m) for _, m in links)
    names = ", ".join(str(i) for i, _ in links)
    return f"{modes} modes on links {names}"


class ModesPath:
    """The ``modes`` path: the start from fewer modes, after the search (module docstring)."""

    name = "modes"

    def wanted(self, state: SearchState) -> bool:
        options, problem = state.options, state.problem
        if state.given or not wanted(None, options, problem):  # not without the search's answer
            return False
        return wanted(self._found(state), options, problem)

    def run(self, state: SearchState) -> None:
        found = self._found(state)
        state.solution = solve_from_fewer_modes(state.problem, found, state.options, state.events)

    @staticmethod
    def _found(state: SearchState) -> Solution | None:
        """The search's answer, or None when it is not to run (only this path asked for)."""
        options, problem = state.options, state.problem
        if set(options.paths) & set(NAMES_ON_THE_PROBLEM) or not wanted(None, options, problem):
            return state.answer()
        return None


def solve_from_fewer_modes(
    problem: Problem,
    found: Solution | None,
    options: SolveOptions,
    events: Sink | None,
) -> Solution:
    """The better of ``found`` (the search's answer, None when it did not run) and the start
    from :func:`fewest_modes` (see the module docstring)."""
    progress = note_sink(events)
    began = time.perf_counter()
    counts = mode_counts(problem)
    below = fewest_modes(counts)
    how = f"start from fewer modes ({describe(below)} to {describe(counts)})"
    spent = 0.0 if found is None else found.stats.time_s

    def left() -> float | None:
        if options.time_limit is None:
            return None
        return options.time_limit - spent - (time.perf_counter() - began)

    def out_of_time() -> bool:
        return left() is not None and left() <= 0.0

    if found is not None and out_of_time():
        found.extra_warnings.append(f"no time was left for the {how}")
        return found
    if found is not None:
        progress(
            f"{how}: "
            + ("asked for" if options.starts != "auto" else "no path ended on a local minimum")
        )
    paths = tuple(p for p in options.paths if p in NAMES_ON_THE_PROBLEM) or "auto"
    progress(f"{how}: solving the arm with {describe(below)}")
    current = search(
        with_modes(problem, below), _limited(options.replace(starts=paths), left()), events
    )
    steps = _labelled(current, below)
    progress(f"{how}: {describe(below)}: {_said(current)}")
    target = counts
    why = "" if current.success else f"{describe(below)} did not converge: {current.message}"
    while current.success and below != counts:
        if out_of_time():
            why = f"the time limit ended it at {describe(below)}"
            break
        refined, tried = _refined(
            problem, current, below, target, options, left, events, f"{how}: {describe(target)}"
        )
        steps += tried
        progress(f"{how}: {describe(target)}: {_said(refined)}")
        if refined.success:
            current, below, target = refined, target, counts
            continue
        smaller = halfway(below, target)
        if smaller == below or out_of_time():
            current = refined
            why = f"the step from {describe(below)} to {describe(target)} failed: {refined.message}"
            break
        progress(f"{how}: trying {describe(smaller)} first")
        target = smaller
    reached = current
    reached.stats.steps = steps
    reached.stats.continuation_steps = len(steps)
    reached.stats.time_s = spent + time.perf_counter() - began
    if mode_counts(reached.planning.problem) == counts:
        return the_better(found, reached, how)
    # stopped below the asked modes: a solution of another problem, which is no answer
    why = f"the {how} stopped: {why}"
    progress(why)
    if found is not None:
        found.extra_warnings.append(why)
        return found
    # nothing else ran: the asked problem's own R-continuation, as the search runs when no
    # path is allowed
    progress("solving the asked problem by its R-continuation instead")
    plain = search(problem, _limited(options.replace(starts=("continuation",)), left()), events)
    plain.extra_warnings.append(why)
    return plain


def _refined(problem, current, below, target, options, left, events, label):
    """``current`` (a solution with ``below`` modes) embedded in the arm with ``target`` modes
    and refined by collocation at the requested R; if that fails, once more by a continuation
    from :data:`RETRY_R_SCALE` times the requested R. Returns the last solve and every step."""
    progress = note_sink(events)
    asked = problem if target == mode_counts(problem) else with_modes(problem, target)
    planning = build(asked, progress)
    guess = (current.mesh, embed(current.y_mesh, below, target))
    refine = options.replace(starts=("continuation",), continuation="auto")
    progress(f"{label}, refined at the requested R from {describe(below)}")
    steps: list[dict] = []
    solution = None
    for scale in (None, RETRY_R_SCALE):
        if solution is not None:
            if solution.success or (left() is not None and left() <= 0.0):
                break
            progress(
                f"{label} did not converge at the requested R; continuing in R from "
                f"{scale:g} times it"
            )
        solution = search(
            asked,
            _limited(refine, left()),
            events,
            paths=SEARCH_ORDER,
            planning=planning,
            guess=guess,
            guess_R_scale=scale,
        )
        steps += _labelled(solution, target)
    return solution, steps


def _limited(options: SolveOptions, left: float | None) -> SolveOptions:
    return options if left is None else options.replace(time_limit=max(left, 1e-3))


def _labelled(solution: Solution, rung: tuple[int, ...]) -> list[dict]:
    """The solve's steps, each with the modes it was solved with."""
    return [{**step, "modes": list(rung)} for step in solution.stats.steps]


def _said(solution: Solution) -> str:
    if not solution.success:
        return f"did not converge ({solution.message})"
    return f"an extremal of cost {solution.cost['total']:.6g}, {verdict(solution)}"
