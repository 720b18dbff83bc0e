"""Driving a smoothing parameter to its end: :class:`SmoothingSchedule` and :func:`smooth_out`.

A constraint smoothed by ``eps`` (:mod:`flexbvp.solvers.constraints`) is a family of
unconstrained boundary problems ``family(eps)``; the constrained extremal is their limit. The
family is walked from a well-conditioned ``start`` down to ``target`` by the continuation of
:mod:`flexbvp.solvers.continuation` (its step rule, warm starts and secant predictor), and the
result says which ``eps`` was reached: a continuation that stopped short is a failure, whatever
its last solution looks like.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import dataclass

from numpy.typing import ArrayLike

from ..events import Sink
from .base import BVP, BVPSolution
from .continuation import continuation
from .continuation_records import ContinuationResult
from .settings import ContinuationSettings

__all__ = ["SmoothingResult", "SmoothingSchedule", "smooth_out"]


@dataclass(frozen=True)
class SmoothingSchedule:
    """Where a smoothing parameter starts and where it must end.

    Attributes
    ----------
    start : float
        A value at which the smoothed problem is well-conditioned and solves from a rough
        guess (> 0).
    target : float
        The value the result must reach (> 0, below ``start``): the smoothing left at the end.
    name : str
        The parameter's name in events and messages.
    """

    start: float = 1.0
    target: float = 1e-4
    name: str = "eps"

    def __post_init__(self) -> None:
        for field_name in ("start", "target"):
            value = float(getattr(self, field_name))
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"`{field_name}` must be a finite number > 0, but is {value}.")
        if not self.target < self.start:
            raise ValueError(
                f"`target` ({self.target:g}) must be below `start` ({self.start:g}): the "
                "smoothing is driven towards zero."
            )


@dataclass(frozen=True)
class SmoothingResult:
    """The outcome of :func:`smooth_out`.

    Attributes
    ----------
    success : bool
        True if and only if ``reached == target`` and the solve there converged.
    reached : float or None
        The smallest ``eps`` with a converged solution (None: not even the start).
    target : float
    solution : BVPSolution
        The solution at ``reached`` (or the failed start solve).
    continuation : ContinuationResult
        Every solve, for the record.
    """

    success: bool
    reached: float | None
    target: float
    solution: BVPSolution
    continuation: ContinuationResult

    @property
    def message(self) -> str:
        return self.continuation.message


def smooth_out(
    family: Callable[[float], BVP],
    schedule: SmoothingSchedule,
    t: ArrayLike,
    y: ArrayLike,
    settings: ContinuationSettings | None = None,
    *,
    events: Sink | None = None,
) -> SmoothingResult:
    """Solve ``family(schedule.target)`` by continuation from ``family(schedule.start)``.

    Parameters
    ----------
    family : callable
        ``family(eps) -> BVP``, every one of the same size and interval.
    schedule : SmoothingSchedule
    t, y : array_like
        The first guess at ``schedule.start``.
    settings : ContinuationSettings, optional
        How each step is solved (its ``name`` is replaced by the schedule's).
    events : callable, optional
        ``events(step)`` gets a :class:`~flexbvp.events.Step` for every solve.

    Returns
    -------
    SmoothingResult
        Never raises for non-convergence.
    """
    settings = ContinuationSettings() if settings is None else settings
    settings = settings.replace(name=schedule.name)
    result = continuation(family, schedule.start, schedule.target, t, y, settings, events=events)
    reached = result.parameter
    success = bool(result.success) and reached is not None and reached == schedule.target
    return SmoothingResult(success, reached, schedule.target, result.solution, result)
