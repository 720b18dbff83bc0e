"""Easing fixed final states in: continuation of the final values from the free end's.

A problem with states fixed at ``tf`` (``final:``) differs from the paper's free-end problem only
in its boundary conditions. The free-end optimum solves the fixed-end problem whose final values
are its own ``x_k(tf)``: its costates vanish at ``tf`` and the two sets of conditions coincide.
So the path is

1. the free-end problem at the requested R (the guarded R-continuation from the first guess),
2. a continuation in ``s`` from 0 to 1 of the fixed-end problems with final values
   ``(1 - s) x_k^free(tf) + s x_k^asked``, each step warm-started by the last.

Every problem on the path is as regular as the asked one (the boundary conditions only move), and
it starts from an exact solution, which is what a continuation wants. The search
(:mod:`flexbvp.search.strategy`) runs it when the other paths find no minimum of the fixed-end
problem; docs/solver.md, "Fixed final states".
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..events import Note, Sink, emit
from ..solvers.continuation import ContinuationResult, continuation
from ..solvers.settings import ContinuationSettings
from ..solvers.step_control import StepPolicy
from .guards import MinimumBranchGuard, second_order_check

#: Steps in s: a tenth at first, at most a quarter, as small as 1e-4 of the way.
FINAL_VALUES_POLICY = StepPolicy(initial_factor=1.1, max_factor=1.25, min_factor=1.0001)


def free_end(planning):
    """``planning`` with every final state free (the paper's ``lambda(tf) = 0``)."""
    return with_final_values(planning, {})


def with_final_values(planning, values: dict):
    """``planning`` with the final states ``values`` (``{index in x: value}``) fixed."""
    ocp = copy.copy(planning.ocp)
    ocp.final = dict(values)
    return replace(planning, ocp=ocp)


def final_value_family(make_bvp: Callable, reached: dict, asked: dict) -> Callable:
    """``family(p)``, ``p = 1 + s``: ``make_bvp(values)`` with the final values
    ``(1 - s) reached + s asked`` (``{index in x: value}`` each)."""

    def family(p: float):
        s = min(1.0, max(0.0, round(p - 1.0, 12)))
        return make_bvp({k: (1.0 - s) * reached[k] + s * asked[k] for k in asked})

    return family


def ease_final_states(
    planning,
    start: float,
    t: np.ndarray,
    y: np.ndarray,
    settings: ContinuationSettings,
    guard: bool = True,
    *,
    events: Sink | None = None,
    on_singular: Callable[[float | None], None] | None = None,
) -> ContinuationResult:
    """The two phases of the module from the first guess ``(t, y)`` at R scaling ``start``:
    the R-continuation of the free end under ``settings`` (no fallback), then the continuation
    in ``s``; ``guard``: each guarded (:class:`~flexbvp.search.guards.MinimumBranchGuard`, then
    :class:`MinimumAtEnd`); ``on_singular`` is told where an iterate met a singular reduction.

    Returns the continuation in ``s`` (its ``parameter`` is ``1 + s``), or the free end's failed
    continuation when that phase did not converge.
    """
    free = free_end(planning)
    emit(events, Note("final values: the free-end problem first"))
    first = continuation(
        lambda p: free.bvp(p, on_singular),
        start,
        1.0,
        t,
        y,
        settings,
        events=events,
        accept_step=MinimumBranchGuard(free.ocp) if guard else None,
    )
    if not first.success:
        return first
    solution = first.solution
    asked = dict(planning.ocp.final)
    reached = {k: float(solution.sol(np.array([planning.ocp.t_final]))[k, 0]) for k in asked}

    family = final_value_family(
        lambda values: with_final_values(planning, values).bvp(1.0, on_singular), reached, asked
    )

    emit(
        events,
        Note(
            "final values: continuation in s from the free end's x(tf) (s = 0) to the asked "
            "final states (s = 1)"
        ),
    )
    in_s = settings.replace(
        method_options={},
        schedule="auto",
        policy=FINAL_VALUES_POLICY,
        name="1 + s",
        display_scale=1.0,
        max_work=None,
        start_nodes=None,
        scale="auto",
    )
    result = continuation(
        family,
        1.0,
        2.0,
        np.asarray(solution.t),
        np.asarray(solution.y),
        in_s,
        events=events,
        accept_step=MinimumAtEnd(planning.ocp) if guard else None,
    )
    result.steps = list(first.steps) + list(result.steps)
    if not result.success:
        reached_s = result.parameter - 1.0 if result.parameter is not None else 0.0
        result.message = (
            f"the continuation of the final values stopped at s = {reached_s:.4g} (s = 1: the "
            f"asked final states): {result.message}"
        )
    # every problem on the path is at the requested R: the parameter the search reads as R
    result.parameter = 1.0 if result.parameter is not None else None
    return result


class MinimumAtEnd:
    """``accept_step`` of the continuation in s: Jacobi's condition at s = 1 (the asked final
    states, the requested R), where the result will be reported."""

    def __init__(self, ocp) -> None:
        self.ocp = ocp
        self.checked: tuple = ()

    def __call__(self, step) -> bool | str:
        if step.p != 2.0:
            return True
        check = second_order_check(self.ocp, step.solution, 1.0)
        self.checked = (step.solution, check)
        if check is not None and check.checked and not check.minimum:
            return f"not a minimum ({check.describe()})"
        return True
