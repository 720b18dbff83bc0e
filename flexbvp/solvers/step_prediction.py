"""The first guess of a continuation step: the secant predictor along the solution path, and
the check that a guess stays inside the problem's domain."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from .base import BVP

__all__ = ["MAX_EXTRAPOLATION", "finite_at", "secant_prediction"]

# The secant predictor extrapolates at most this many previous steps ahead: further out the
# linear model of the solution's dependence on log p is no better than the plain warm start.
MAX_EXTRAPOLATION = 2.0


def finite_at(bvp: BVP, t: np.ndarray, y: np.ndarray) -> bool:
    """Whether ``y`` and ``bvp.fun(t, y)`` are finite: an extrapolation may leave fun's domain."""
    if not np.all(np.isfinite(y)):
        return False
    with np.errstate(all="ignore"):
        return bool(np.all(np.isfinite(np.asarray(bvp.fun(t, y), dtype=float))))


def secant_prediction(
    sol_now: Callable[[np.ndarray], np.ndarray],
    sol_before: Callable[[np.ndarray], np.ndarray],
    t: np.ndarray,
    log_step: float,
    log_previous_step: float,
) -> np.ndarray:
    """First guess at the next parameter by linear extrapolation in ``log p``.

    The solution path ``y(t; log p)`` is smooth between folds; extrapolating along the secant of
    the last two converged solutions starts Newton nearer the next solution than the plain warm
    start (the special case of a zero ratio).

    Parameters
    ----------
    sol_now, sol_before : callable
        The interpolants of the last and the one-but-last converged solutions.
    t : ndarray, shape (m,)
        The mesh of the step.
    log_step, log_previous_step : float
        ``log(p_try / p_now)`` and ``log(p_now / p_before)``: same sign, non-zero.

    Returns
    -------
    y : ndarray, shape (n, m)
    """
    ratio = min(log_step / log_previous_step, MAX_EXTRAPOLATION)
    now = np.asarray(sol_now(t), dtype=float)
    before = np.asarray(sol_before(t), dtype=float)
    return now + ratio * (now - before)
