"""The weights of ``F = x^T Q x + u^T R u`` (eq. 13) from the problem's objective."""

from __future__ import annotations

import numpy as np


def state_weight(objective, n: int, r: int) -> np.ndarray:
    """``Q`` of shape ``(2 (n + r), 2 (n + r))`` in the order ``[theta, theta_dot, Phi, Phi_dot]``.

    ``deflection``: ``diag(0, 0, C, 0)`` (eq. 14); ``joint_velocity``: ``diag(0, C, 0, 0)``
    (eq. 15); ``custom``: the matrix given; ``time`` (the minimum-time problem, its cost
    ``w tf + int u^T R u dt``): zero.
    """
    size = 2 * (n + r)
    if objective.kind == "time":
        return np.zeros((size, size))
    if objective.kind == "custom":
        return np.array(objective.Q, dtype=float).reshape(size, size)
    Q = np.zeros((size, size))
    C = np.array(objective.C, dtype=float)
    if objective.kind == "deflection":
        block = slice(2 * n, 2 * n + r)
    elif objective.kind == "joint_velocity":
        block = slice(n, 2 * n)
    else:  # pragma: no cover - the config layer admits only the four kinds
        raise ValueError(f"unknown objective kind {objective.kind!r}")
    Q[block, block] = C
    return Q


def control_weight(objective) -> np.ndarray:
    """``R``: symmetric positive definite (checked by the config layer)."""
    return np.array(objective.R, dtype=float)


def path_acceleration_weight(objective) -> float:
    """``R_s``, the weight of ``s_ddot^2`` on a tip path in s: ``objective.R_s``, by default
    the mean of ``R``'s diagonal (the path coordinate's acceleration then costs what a
    redundant joint's does)."""
    given = getattr(objective, "R_s", None)
    if given is not None:
        return float(given)
    return float(np.mean(np.diag(np.atleast_2d(np.asarray(objective.R, dtype=float)))))
