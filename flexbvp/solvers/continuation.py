"""Continuation: reach a hard problem through a chain of easier ones.

:func:`continuation` walks a homotopy parameter ``p`` from an easy ``start`` to the ``target``
in geometric steps, each warm-started from the last converged solution. The step rule is a
:class:`~flexbvp.solvers.step_control.StepController` under a
:class:`~flexbvp.solvers.step_control.StepPolicy`, which never solves anything; the solving is
:class:`~flexbvp.solvers.continuation_driver.ContinuationDriver`'s. How it is run (method,
tolerance, node budget, schedule, bounds) is one
:class:`~flexbvp.solvers.settings.ContinuationSettings`. docs/solver.md, "The continuation",
gives the design: the loose tolerance before the target, the node budget per step, the secant
predictor, re-meshing, component scaling and the guard.
"""

from __future__ import annotations

from collections.abc import Callable

from numpy.typing import ArrayLike

from ..events import Sink
from .base import BVP
from .continuation_driver import ContinuationDriver
from .continuation_records import (
    ContinuationResult,
    StepCandidate,
    StepGuard,
    StepRecord,
    auto_scale,
)
from .settings import ContinuationSettings
from .step_control import (
    EASY_GROWTH,
    EASY_ITERATIONS,
    GROWTH_POWER,
    HOLD_AFTER_FAILURE,
    INITIAL_FACTOR,
    INTERMEDIATE_TOL,
    MAX_FACTOR,
    NODE_BUDGET_FLOOR,
    NODE_BUDGET_GROWTH,
    StepController,
    StepPolicy,
    Trial,
)

__all__ = [
    "EASY_GROWTH",
    "EASY_ITERATIONS",
    "GROWTH_POWER",
    "HOLD_AFTER_FAILURE",
    "INITIAL_FACTOR",
    "INTERMEDIATE_TOL",
    "MAX_FACTOR",
    "NODE_BUDGET_FLOOR",
    "NODE_BUDGET_GROWTH",
    "ContinuationDriver",
    "ContinuationResult",
    "ContinuationSettings",
    "StepCandidate",
    "StepController",
    "StepGuard",
    "StepPolicy",
    "StepRecord",
    "Trial",
    "auto_scale",
    "continuation",
]


def continuation(
    family: Callable[[float], BVP],
    start: float,
    target: float,
    t: ArrayLike,
    y: ArrayLike,
    settings: ContinuationSettings | None = None,
    *,
    events: Sink | None = None,
    accept_step: StepGuard | None = None,
) -> ContinuationResult:
    """Solve ``family(target)`` by continuation from ``family(start)``.

    Parameters
    ----------
    family : callable
        ``family(p) -> BVP`` for a parameter value ``p > 0``. Every ``BVP`` must have the same
        ``n``, ``a`` and ``b``.
    start, target : float
        Positive parameter values. ``start`` should be a well-conditioned problem that the method
        solves from ``(t, y)``; ``p`` moves from it to ``target`` by factors, in either direction.
    t : array_like, shape (m,)
    y : array_like, shape (n, m)
        First guess for the solve at ``start``.
    settings : ContinuationSettings, optional
        How to run it (default ``ContinuationSettings()``: collocation to 1e-6, adaptive steps).
        ``schedule="off"`` is one solve at ``target`` from ``(t, y)``; a sequence lists
        intermediate values, strictly monotone from ``start`` towards ``target``, each tried
        directly from the previous one and subdivided by the adaptive rule when it fails.
    events : callable, optional
        ``events(step)`` gets a :class:`~flexbvp.events.Step` for every solve.
    accept_step : callable, optional
        ``accept_step(candidate: StepCandidate) -> bool | str``, asked about every step after the
        start that the method converged on: True accepts it, False or a string (the reason)
        refuses it, and the step is retried with a smaller factor. None accepts every converged
        step.

    Returns
    -------
    ContinuationResult
        Never raises for non-convergence.
    """
    settings = ContinuationSettings() if settings is None else settings
    if not isinstance(settings, ContinuationSettings):
        raise TypeError(f"`settings` must be a ContinuationSettings, got {type(settings)!r}")
    controller = StepController.begin(
        settings.policy, start, target, settings.tol, settings.schedule
    )
    driver = ContinuationDriver(family, settings, events=events, accept_step=accept_step)
    return driver.run(controller, t, y)
