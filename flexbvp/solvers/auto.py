"""``method: auto``: the continuation by collocation, and multiple shooting when it fails.

Its collocation is the fourth-order method (``solve_bvp``'s) for boundary problems of fewer
than :data:`COLLOCATION6_FROM` components, and the sixth-order ``collocation6`` from there
(:func:`collocation_of`; docs/solver.md, "Which collocation method: auto").

Shooting starts from collocation's best iterate (its last converged continuation step) when
that iterate is usable, and continues from that step's parameter; when that fails, or the
iterate is not usable, it starts from the first guess where collocation began: a failed
collocation's iterate can lead shooting astray where the guess does not. The outcome says which
method produced the result and why the fallback ran (docs/solver.md,
"method: auto").
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..events import Caution, Note, Sink, emit
from .base import BVP
from .continuation import ContinuationResult, StepGuard, continuation
from .settings import ContinuationSettings

#: ``method: auto`` solves boundary problems of at least this many components by
#: ``collocation6``. The arms at or above it (three links of two modes and more: 28 and 40
#: components) meet tol 1e-6 at R = 1e-6 on a quarter of the fourth-order method's nodes and
#: about half its processor time and peak memory (benchmarks/results/scaling.md); below it
#: (the paper's two-link arm, 16) the meshes are small, the fourth-order solve takes a fraction
#: of a second, and its optima are the ones the rest of the documentation quotes.
COLLOCATION6_FROM = 24


def collocation_of(method: str, components: int) -> str:
    """The boundary-value method that ``method`` (``solver.method``) solves a problem of
    ``components`` components by: ``auto``'s collocation by size, any other as it is (a
    name other than shooting and collocation6: the fourth-order collocation)."""
    if method == "auto":
        return "collocation6" if components >= COLLOCATION6_FROM else "collocation"
    return method if method in ("shooting", "collocation6") else "collocation"


@dataclass
class Outcome:
    """The continuation's result, the method that produced it and the fallback's story."""

    result: ContinuationResult
    method: str
    fallback: str = ""


def continue_with_fallback(
    family: Callable[[float], BVP],
    start: float,
    t: np.ndarray,
    y: np.ndarray,
    settings: ContinuationSettings,
    *,
    events: Sink | None = None,
    accept_step: StepGuard | None = None,
) -> Outcome:
    """Continue ``family`` from ``start`` to 1 by ``settings.method``, then, when that fails and
    ``settings.fallback_options`` allows it, by multiple shooting (see the module docstring).

    ``family(p)`` is the boundary problem at control weight ``p R``; ``settings.display_scale``
    (the largest eigenvalue of R) only labels the events in the user's units.
    """
    method = _method_name(settings)
    shown = settings.display_scale
    emit(
        events,
        Note(f"solving by {method}: continuation in R from {start * shown:.3g} to {shown:.3g}"),
    )
    result = continuation(
        family, start, 1.0, t, y, settings, events=events, accept_step=accept_step
    )
    if result.success or settings.fallback_options is None:
        return Outcome(result, method)
    return shooting_fallback(family, start, t, y, result, settings, events, accept_step)


def shooting_fallback(
    family: Callable[[float], BVP],
    start: float,
    t: np.ndarray,
    y: np.ndarray,
    failed: ContinuationResult,
    settings: ContinuationSettings,
    events: Sink | None = None,
    accept_step: StepGuard | None = None,
) -> Outcome:
    """Multiple shooting after the collocation continuation ``failed``: from its best iterate,
    then, when that fails or is not usable, from the first guess ``(t, y)`` at ``start``."""
    fallback = (
        f"collocation failed ({failed.message}); retried by multiple shooting from its best iterate"
    )
    emit(events, Caution(fallback))
    shooting = settings.shooting()
    best = failed.solution
    warm_start = failed.parameter if failed.parameter is not None else start
    # a diverged iterate (or one where the arm cannot follow the task) is no warm start:
    # then shooting begins where collocation began
    usable = bool(np.all(np.isfinite(best.y)))
    if usable:
        with np.errstate(all="ignore"):
            usable = bool(np.all(np.isfinite(family(warm_start).fun(best.t, best.y))))
    steps = list(failed.steps)
    shot = None
    if usable:
        from_best = shooting.replace(schedule=settings.schedule if warm_start == 1.0 else "auto")
        shot = continuation(
            family,
            warm_start,
            1.0,
            best.t,
            best.y,
            from_best,
            events=events,
            accept_step=accept_step,
        )
        steps += shot.steps
    if shot is None or not shot.success:
        if shot is not None:
            fallback += "; that failed, and shooting from the first guess was tried"
            emit(events, Note("multiple shooting from collocation's iterate failed"))
        emit(events, Note("multiple shooting from the first guess"))
        from_guess = shooting.replace(schedule=settings.schedule if start == 1.0 else "auto")
        shot = continuation(
            family, start, 1.0, t, y, from_guess, events=events, accept_step=accept_step
        )
        steps += shot.steps
    if shot.success or not failed.solution.success:
        shot.steps = steps
        return Outcome(shot, "shooting", fallback)
    return Outcome(failed, "collocation", fallback)


def _method_name(settings: ContinuationSettings) -> str:
    return settings.method if isinstance(settings.method, str) else "custom"
