"""The paths of the search on the asked problem: each a small object over one
:class:`~flexbvp.search.state.SearchState`.

A path has a ``name``, says whether it is ``wanted`` given what the state holds, and ``run``s:
it records the extremal it ends on (or its failure) in the state and returns it, or returns
None when it ended on nothing. The search (:func:`flexbvp.search.loop.search`) is the loop
over a list of them, in order; a new path is one class more and one entry in that list. The
paths here solve the planning's own problem; ``modes`` and ``homotopy``
(:mod:`flexbvp.search.modes`, :mod:`flexbvp.search.automatic`) solve a neighbour on the way.

:func:`run_bounded` is how a path is run once a minimum is known: loosely, within a work bound,
and refined only when it could be the result (docs/solver.md, "Polishing and the work bound").
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Protocol

import numpy as np

from ..solvers.auto import Outcome, continue_with_fallback, shooting_fallback
from ..solvers.continuation import auto_scale, continuation
from ..solvers.settings import ContinuationSettings
from .final_values import ease_final_states
from .guards import second_order_check
from .state import Extremal, SearchState, predicted_mesh

#: The names ``solver.starts`` gives the paths on the asked problem itself (the ``modes`` and
#: ``homotopy`` paths solve other problems on the way).
NAMES_ON_THE_PROBLEM = ("continuation", "cautious", "direct", "shooting")


class Path(Protocol):
    """One way into the problem (module docstring)."""

    name: str

    def wanted(self, state: SearchState) -> bool: ...

    def run(self, state: SearchState) -> Extremal | None: ...


#: ``runner(settings, guard) -> Outcome``: one path's solve under the settings it is given.
Runner = Callable[[ContinuationSettings, object], Outcome]


def run_bounded(state: SearchState, how: str, runner: Runner) -> Extremal:
    """Run a path; once a minimum is known, to the loose tolerance only, within a work bound,
    and refined to ``tol`` only when it could be the result."""
    minima = [e.cost for e in state.found if e.minimum]
    settings = state.settings
    if not minima:
        outcome = runner(settings, state.guard)
        state.spent += outcome.result.work
        return state.record(how, outcome)
    policy = state.policy
    loose = settings.loosened()
    bounded = loose.replace(max_work=policy.path_work * state.spent)
    outcome = runner(bounded, state.loose_guard)
    state.spent += outcome.result.work
    rough = state.extremal(how, outcome, check=False)
    if not rough.converged:
        state.failures.append(rough)
        return rough
    same = [e for e in state.found if _close(state, rough, e)]
    if same:
        state.say(
            f"{how}: the extremal found before (cost {rough.cost:.6g} at tol {loose.tol:g}, "
            f"{same[0].cost:.6g} at tol {settings.tol:g})"
        )
        return same[0]
    if rough.cost > (1.0 + policy.polish_margin) * min(minima):
        return _dearer(state, rough, loose.tol, min(minima))
    if loose.tol <= settings.tol:  # solved to tol already
        return state.record(how, outcome)
    state.say(
        f"{how}: cost {rough.cost:.6g} at tol {loose.tol:g}; refining it to tol {settings.tol:g}"
    )
    # from the mesh the residual model predicts for tol (flexbvp.solvers.mesh, "Refining")
    most = max(np.size(rough.solution.t), settings.max_nodes // 2)
    t_start, y_start = predicted_mesh(rough.solution, settings.tol, most)
    polish = settings.replace(
        schedule="off", scale=auto_scale(rough.solution.y), fallback_options=None
    )
    polished = continuation(state.family, 1.0, 1.0, t_start, y_start, polish, events=state.events)
    state.spent += polished.work
    polished.steps = list(outcome.result.steps) + list(polished.steps)
    return state.record(how, Outcome(polished, outcome.method, outcome.fallback))


def _dearer(state: SearchState, rough: Extremal, tol: float, cheapest: float) -> Extremal:
    """A loose end dearer than a known minimum: listed as it is, with its tolerance in its
    ``how`` and in its verdict, which is swept over the mesh of ``policy.sweep_tol``."""
    how = rough.how
    rough.how = f"{how}, to tol {tol:g} only: dearer than a known minimum"
    rough.check = check = _second_order(state, rough)
    if check is not None and check.checked:
        kind = "local minimum" if check.minimum else "not a minimum"
        rough.verdict = f"{kind} at tol {tol:g}, not refined"
    state.found.append(rough)
    state.say(
        f"{how}: an extremal of cost {rough.cost:.6g} at tol {tol:g}; not refined to "
        f"tol {state.settings.tol:g}, the minimum of cost {cheapest:.6g} is cheaper"
    )
    return rough


def _second_order(state: SearchState, extremal: Extremal):
    return second_order_check(state.ocp, state.swept(extremal.result), 1.0)


def _close(state: SearchState, rough: Extremal, known: Extremal) -> bool:
    """Whether ``rough``, solved to the loose tolerance, is the converged extremal ``known``."""
    if not known.converged:
        return False
    policy = state.policy
    if abs(rough.cost - known.cost) > policy.loose_same_cost * max(abs(known.cost), 1e-300):
        return False
    return state.close_states(known, rough, policy.loose_same_states)


class ContinuationPath:
    """The R-continuation from the first guess with the default step rule, guarded. Not run
    when the first guess is the minimum-velocity motion and a direct start found a minimum, nor
    when every direct start ended on one minimum (``solver.starts: auto``)."""

    name = "continuation"
    how = "R-continuation from the first guess"

    def wanted(self, state: SearchState) -> bool:
        if self.name not in state.options.paths or state.out_of_time():
            return False
        without = state.agreed is not None or (
            state.start.kind == "minimum velocity" and state.settled
        )
        return not without

    def run(self, state: SearchState) -> Extremal:
        start = state.start

        def from_guess(settings: ContinuationSettings, guard) -> Outcome:
            return continue_with_fallback(
                state.family,
                start.start,
                start.t,
                start.y,
                settings.replace(fallback_options=None),
                events=state.events,
                accept_step=guard,
            )

        state.main_path = self.how
        state.main = run_bounded(state, self.how, from_guess)
        return state.main


class FinalValuesPath:
    """With states fixed at ``tf``: the free-end problem, then a continuation of the final
    values from its ``x(tf)`` to the asked ones, when no path so far ended on a minimum."""

    name = "final_values"
    how = "continuation of the final values from the free-end solution"

    def wanted(self, state: SearchState) -> bool:
        # not a name of solver.starts: it runs with any path of the search itself
        if not set(state.options.paths) & set(NAMES_ON_THE_PROBLEM):
            return False
        if state.settled or state.schedule != "auto" or state.out_of_time():
            return False
        return bool(state.ocp.final)

    def run(self, state: SearchState) -> Extremal:
        start = state.start
        result = ease_final_states(
            state.planning,
            start.start,
            start.t,
            start.y,
            state.settings,
            state.options.guard,
            events=state.events,
            on_singular=state.crossed,
        )
        return state.record(self.how, Outcome(result, state.first_method))


class CautiousPath:
    """The R-continuation in small steps (``SearchPolicy.cautious``), when no path so far
    ended on a minimum and the solve at the start itself did not fail."""

    name = "cautious"
    how = "R-continuation in small steps"

    def wanted(self, state: SearchState) -> bool:
        if self.name not in state.options.paths or state.settled:
            return False
        main = state.main
        # small steps cannot help when the solve at the start itself failed (the same solve)
        started = main is None or main.converged or main.result.parameter is not None
        return started and state.schedule == "auto" and not state.out_of_time()

    def run(self, state: SearchState) -> Extremal:
        policy = state.policy.cautious
        state.say(f"{self.how}: from the first guess, factors of at most {policy.max_factor:.3g}")
        start = state.start
        settings = state.settings.replace(policy=policy)
        result = continuation(
            state.family,
            start.start,
            1.0,
            start.t,
            start.y,
            settings,
            events=state.events,
            accept_step=state.guard,
        )
        return state.record(self.how, Outcome(result, state.first_method))


class ShootingPath:
    """``method: auto``: multiple shooting from the best iterate of the failed collocation
    paths (:mod:`flexbvp.solvers.auto`), when no path converged."""

    name = "shooting"
    how = "multiple shooting from the best collocation iterate"

    def wanted(self, state: SearchState) -> bool:
        options = state.options
        if self.name not in options.paths or state.found or not state.failures:
            return False
        auto = options.method == "auto" and options.fallback
        return auto and not state.out_of_time()

    def run(self, state: SearchState) -> Extremal:
        best = max(state.failures, key=lambda e: -(e.result.parameter or np.inf))
        start = state.start
        outcome = shooting_fallback(
            state.family, start.start, start.t, start.y, best.result, state.settings, state.events
        )
        return state.record(self.how, outcome)
