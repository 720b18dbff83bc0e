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
``solver.homotopy``): it changes the state layout. It is climbed instead, in rungs
(:func:`mode_ladder`): the arm with at most :data:`FEWEST_MODES` modes per link (the paper's
model, which the search solves fastest and most reliably) is solved by the whole search, then
each rung adds up to :data:`MODES_PER_RUNG` modes per link and refines the embedded solution of
the rung below by the indirect method at the requested R, without continuation. A refinement
that fails is retried once by a short R-continuation: from :data:`RETRY_R_SCALE` times the
requested R, from the same embedded guess (a larger R is a better-conditioned problem whose
optimum moves the new modes less). The path ends at the asked modes, its end checked by
Jacobi's condition like every extremal (docs/solver.md, "Several extremals"), or at the first
rung that fails: then the search's answer stands, or, when the search did not run, the asked
problem's own R-continuation is the answer (a rung's solution is another problem's).

Why rungs of two and not one jump: the left-out modes matter most when the optimum leans on them.
Planned with two stiffened modes, problem 1's optimum excites the third mode to 0.29 m of tip
deflection where it plans 0.046 m (README, "Plans that hold"); from four modes on, the next ones
add a few tens of percent at most. A rung then starts where its new modes are a correction.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..config.schema import Problem
from ..config.validation import parse_problem
from ..options import SolveOptions
from ..planner import build, solve
from ..solution import Solution
from .alternatives import the_better, verdict

__all__ = [
    "FEWEST_MODES",
    "MODES_PER_RUNG",
    "RETRY_R_SCALE",
    "embed",
    "kept_indices",
    "mode_ladder",
    "solve_from_fewer_modes",
    "wanted",
    "with_modes",
]

#: The bottom rung: at most this many modes per flexible link.
FEWEST_MODES = 2
#: Each rung adds at most this many modes per flexible link.
MODES_PER_RUNG = 2
#: A rung whose refinement at the requested R fails is retried by an R-continuation from this
#: multiple of the requested R to it (the control term then dominates more, and the optimum
#: moves the new modes less).
RETRY_R_SCALE = 100.0


def mode_counts(problem: Problem) -> tuple[int, ...]:
    """The number of modes of each link (0 for a rigid one)."""
    return tuple(link.num_elastic for link in problem.robot.links)


def mode_ladder(counts: tuple[int, ...]) -> list[tuple[int, ...]]:
    """The rungs from the bottom (``min(m_i, FEWEST_MODES)``) to ``counts``, both included.

    ``mode_ladder((0, 6)) == [(0, 2), (0, 4), (0, 6)]``; ``mode_ladder((0, 2)) == [(0, 2)]``.
    """
    rung = tuple(min(m, FEWEST_MODES) for m in counts)
    ladder = [rung]
    while rung != tuple(counts):
        rung = tuple(min(m, k + MODES_PER_RUNG) for m, k in zip(counts, rung, strict=True))
        ladder.append(rung)
    return ladder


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


#: The paths of the search itself (:mod:`flexbvp.search.strategy`), which the bottom rung uses.
SEARCH_PATHS = ("continuation", "cautious", "direct", "shooting")


def describe(counts: tuple[int, ...]) -> str:
    """``"2 modes on link 2"``, ``"2 and 4 modes on links 2 and 3"``: the flexible links'."""
    links = [(i, m) for i, m in enumerate(counts, start=1) if m]
    if len(links) == 1:
        i, m = links[0]
        return f"{m} mode{'s' if m != 1 else ''} on link {i}"
    modes = ", ".join(str(m) for _, m in links)
    names = ", ".join(str(i) for i, _ in links)
    return f"{modes} modes on links {names}"


def solve_from_fewer_modes(
    problem: Problem,
    found: Solution | None,
    options: SolveOptions,
    progress: Callable[[str], None],
) -> Solution:
    """The better of ``found`` (the search's answer, None when it did not run) and the climb up
    :func:`mode_ladder` to ``problem``'s modes (see the module docstring)."""
    began = time.perf_counter()
    counts = mode_counts(problem)
    ladder = mode_ladder(counts)
    how = "start from fewer modes (" + " -> ".join(describe(rung) for rung in ladder) + ")"
    spent = 0.0 if found is None else found.stats.time_s

    def left() -> float | None:
        if options.time_limit is None:
            return None
        return options.time_limit - spent - (time.perf_counter() - began)

    if found is not None and left() is not None and left() <= 0.0:
        found.extra_warnings.append(f"no time was left for the {how}")
        return found
    if found is not None:
        progress(
            f"{how}: "
            + ("asked for" if options.starts != "auto" else "no path ended on a local minimum")
        )
    bottom = with_modes(problem, ladder[0])
    paths = tuple(p for p in options.paths if p in SEARCH_PATHS) or "auto"
    progress(f"{how}: solving the arm with {describe(ladder[0])}")
    current = solve(
        bottom, options=_limited(options.replace(starts=paths), left()), progress=progress
    )
    steps = _labelled(current, ladder[0])
    progress(f"{how}: {describe(ladder[0])}: {_said(current)}")
    for below, rung in zip(ladder, ladder[1:], strict=False):
        if not current.success:
            break
        if left() is not None and left() <= 0.0:
            current.success = False
            current.message = f"the time limit ended the {how} at {describe(below)}"
            break
        asked = problem if rung == counts else with_modes(problem, rung)
        planning = build(asked, progress)
        guess = (current.mesh, embed(current.y_mesh, below, rung))
        refine = options.replace(starts=("continuation",), continuation="auto")
        progress(f"{how}: {describe(rung)}, refined at the requested R from {describe(below)}")
        # at the requested R; if that fails, once more by a continuation from a larger R
        for scale in (None, RETRY_R_SCALE):
            if scale is not None:
                if current.success or (left() is not None and left() <= 0.0):
                    break
                progress(
                    f"{how}: {describe(rung)} did not converge at the requested R; continuing "
                    f"in R from {scale:g} times it"
                )
            current = solve(
                asked,
                options=_limited(refine, left()),
                progress=progress,
                planning=planning,
                guess=guess,
                guess_R_scale=scale,
            )
            steps += _labelled(current, rung)
        progress(f"{how}: {describe(rung)}: {_said(current)}")
    reached = current
    reached.stats.steps = steps
    reached.stats.continuation_steps = len(steps)
    reached.stats.time_s = spent + time.perf_counter() - began
    stopped = mode_counts(reached.planning.problem)
    if stopped == counts:
        return the_better(found, reached, how)
    # stopped below the asked modes: a solution of another problem, which is no answer
    why = f"the {how} stopped at {describe(stopped)}: {reached.message}"
    progress(why)
    if found is not None:
        found.extra_warnings.append(why)
        return found
    # nothing else ran: the asked problem's own R-continuation, as the search runs when no
    # path is allowed
    progress("solving the asked problem by its R-continuation instead")
    plain = solve(
        problem,
        options=_limited(options.replace(starts=("continuation",)), left()),
        progress=progress,
    )
    plain.extra_warnings.append(why)
    return plain


def _limited(options: SolveOptions, left: float | None) -> SolveOptions:
    return options if left is None else options.replace(time_limit=max(left, 1e-3))


def _labelled(solution: Solution, rung: tuple[int, ...]) -> list[dict]:
    """The solve's steps, each with the modes it was solved with."""
    return [{**step, "modes": list(rung)} for step in solution.stats.steps]


def _said(solution: Solution) -> str:
    if not solution.success:
        return f"did not converge ({solution.message})"
    return f"an extremal of cost {solution.cost['total']:.6g}, {verdict(solution)}"
