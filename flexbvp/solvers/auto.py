"""``method: auto``: the continuation by collocation, and multiple shooting when it fails.

Shooting starts from collocation's best iterate (its last converged continuation step) when
that iterate is usable, else from the first guess, and continues from that step's parameter.
The outcome says which method produced the result and why the fallback ran (docs/solver.md).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from .base import BVP
from .continuation import ContinuationResult, StepGuard, continuation
from .step_control import StepPolicy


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
    options,
    schedule: str | Sequence[float],
    R_max: float,
    progress: Callable[[str], None],
    *,
    accept_step: StepGuard | None = None,
    deadline: float | None = None,
    max_work: int | None = None,
) -> Outcome:
    """Continue ``family`` from ``start`` to 1 by ``options.method`` (see the module docstring).

    ``family(p)`` is the boundary problem at control weight ``p R``; ``R_max`` (the largest
    eigenvalue of R) only labels the progress messages in the user's units. ``accept_step``,
    ``deadline`` and ``max_work`` go to :func:`~flexbvp.solvers.continuation.continuation`.
    """
    first = "shooting" if options.method == "shooting" else "collocation"
    progress(f"solving by {first}: continuation in R from {start * R_max:.3g} to {R_max:.3g}")
    result = continue_in_R(
        family,
        start,
        t,
        y,
        options,
        schedule,
        R_max,
        progress,
        accept_step=accept_step,
        deadline=deadline,
        max_work=max_work,
    )
    if result.success or options.method != "auto" or not options.fallback:
        return Outcome(result, first)
    return shooting_fallback(
        family, start, t, y, result, options, schedule, R_max, progress, deadline, accept_step
    )


def continue_in_R(
    family: Callable[[float], BVP],
    start: float,
    t: np.ndarray,
    y: np.ndarray,
    options,
    schedule: str | Sequence[float],
    R_max: float,
    progress: Callable[[str], None],
    *,
    policy: StepPolicy | None = None,
    accept_step: StepGuard | None = None,
    deadline: float | None = None,
    scale: str | np.ndarray | None = "auto",
    max_work: int | None = None,
    start_nodes: int | None = None,
) -> ContinuationResult:
    """One continuation in R from ``start`` to 1 by ``options.method`` (no fallback), with
    progress in the user's units (``R = R_max p``) and the shooting options when it shoots.
    ``scale``, ``max_work`` and ``start_nodes`` go to
    :func:`~flexbvp.solvers.continuation.continuation`."""
    method = "shooting" if options.method == "shooting" else "collocation"
    return continuation(
        family,
        start,
        1.0,
        t,
        y,
        method=method,
        tol=options.tol,
        max_nodes=options.max_nodes,
        schedule=schedule,
        progress=progress,
        name="R",
        display_scale=R_max,
        policy=policy,
        accept_step=accept_step,
        deadline=deadline,
        scale=scale,
        max_work=max_work,
        start_nodes=start_nodes,
        **(_shooting_options(options) if method == "shooting" else {}),
    )


def _shooting_options(options) -> dict:
    shooting = {"arcs": options.arcs} if options.arcs else {}
    if options.dense_unknowns is not None:
        shooting["dense_unknowns"] = options.dense_unknowns
    return shooting


def shooting_fallback(
    family: Callable[[float], BVP],
    start: float,
    t: np.ndarray,
    y: np.ndarray,
    failed: ContinuationResult,
    options,
    schedule: str | Sequence[float],
    R_max: float,
    progress: Callable[[str], None],
    deadline: float | None = None,
    accept_step: StepGuard | None = None,
) -> Outcome:
    """Multiple shooting after the collocation continuation ``failed``, from its best iterate."""
    fallback = (
        f"collocation failed ({failed.message}); retried by multiple shooting from its best iterate"
    )
    progress("warning: " + fallback)
    best = failed.solution
    warm_start = failed.parameter if failed.parameter is not None else start
    # a diverged iterate (or one where the arm cannot follow the task) is no warm start:
    # then shooting begins where collocation began
    usable = bool(np.all(np.isfinite(best.y)))
    if usable:
        with np.errstate(all="ignore"):
            usable = bool(np.all(np.isfinite(family(warm_start).fun(best.t, best.y))))
    best_t, best_y = (best.t, best.y) if usable else (t, y)
    shot = continuation(
        family,
        warm_start,
        1.0,
        best_t,
        best_y,
        method="shooting",
        tol=options.tol,
        max_nodes=options.max_nodes,
        schedule=schedule if warm_start == 1.0 else "auto",
        progress=progress,
        name="R",
        display_scale=R_max,
        accept_step=accept_step,
        deadline=deadline,
        **_shooting_options(options),
    )
    if shot.success or not failed.solution.success:
        shot.steps = list(failed.steps) + list(shot.steps)
        return Outcome(shot, "shooting", fallback)
    return Outcome(failed, "collocation", fallback)
