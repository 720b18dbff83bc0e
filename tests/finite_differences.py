"""Central differences for the tests: the independent route by which exact derivatives (the
BVP Jacobians, the generated torque terms, the envelope theorem's gradients, the control laws'
sensitivities) are checked.

Every function checked here is evaluated at ``m`` points at once, each point's value depending
on that point's column only, so one pair of evaluations per component gives the derivative at
every point.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np


def central_differences(
    fun: Callable[[np.ndarray], np.ndarray],
    y: np.ndarray,
    relative: float = 1e-6,
    floor: float = 1e-12,
) -> np.ndarray:
    """``d fun / d y_i`` at each point, by central differences (error ``~ step^2``).

    Parameters
    ----------
    fun : callable
        ``fun(y) -> out``, ``y`` of shape ``(n, m)``, ``out`` of shape ``(..., m)``: column
        ``j`` of ``out`` depends on column ``j`` of ``y`` only.
    y : ndarray, shape (n, m)
    relative : float
        The step in component ``i`` is ``relative`` times ``max(max_j |y_ij|, floor)``: the
        same for every point, scaled to the component.
    floor : float
        The scale of a component that is zero at every point.

    Returns
    -------
    ndarray, shape (..., n, m)
        ``[..., i, j] = d out[..., j] / d y[i, j]``.
    """
    y = np.asarray(y, dtype=float)
    typical = np.max(np.abs(y), axis=1)
    columns = []
    for i in range(y.shape[0]):
        step = relative * max(float(typical[i]), floor)
        up, down = y.copy(), y.copy()
        up[i] += step
        down[i] -= step
        columns.append((np.asarray(fun(up)) - np.asarray(fun(down))) / (2 * step))
    return np.stack(columns, axis=-2)
