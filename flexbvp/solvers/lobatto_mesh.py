"""How ``collocation6`` changes its mesh: intervals split, pairs merged, warm starts thinned.

The rules and their reasons are in the docstring of :mod:`flexbvp.solvers.lobatto`; all of them
rest on the residual of the collocation quartic falling like ``h^4``
(:data:`~flexbvp.solvers.lobatto_equations.RESIDUAL_CONSTANT`).
"""

from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .lobatto_equations import RESIDUAL_CONSTANT, Mesh

__all__ = ["merged", "refined", "thinned"]

#: An interval over ``tol`` is split into pieces predicted at this fraction of ``tol``.
_SPLIT_AIM = 0.5
_MOST_PIECES = 5
#: Neighbouring intervals are merged when the merged one is predicted (``2^4`` times the
#: larger residual) below this fraction of ``tol``.
_MERGE_AIM = 0.2
#: A warm start is thinned to no fewer than this fraction of its nodes, and only when that
#: keeps at most ``_PRECOARSEN_GAIN`` of them ...
_PRECOARSEN_FLOOR = 0.1
_PRECOARSEN_GAIN = 0.7
#: ... and no interval of the thinned mesh is longer than ``(b - a) / _SMOOTH_INTERVALS``.
_SMOOTH_INTERVALS = 20

_EPS = np.finfo(float).eps


def refined(t, rms, tol, converged):
    """``t`` with every interval over ``tol`` split in as many equal pieces as the ``h^4``
    residual predicts for ``_SPLIT_AIM * tol`` (two to ``_MOST_PIECES``). After a Newton solve
    that did not converge the residuals are those of an iterate, not of the collocation
    solution, and say nothing of how the residual falls with ``h``: then as ``solve_bvp``
    does, two pieces, three where the residual is over ``100 tol``."""
    over = rms > tol
    pieces = np.ones(rms.size, dtype=int)
    if converged:
        wanted = np.ceil((rms[over] / (_SPLIT_AIM * tol)) ** 0.25)
        pieces[over] = np.clip(wanted, 2, _MOST_PIECES).astype(int)
    else:
        pieces[over] = np.where(rms[over] > 100 * tol, 3, 2)
    h = np.diff(t)
    parts = [t[:-1]]
    for j in range(1, _MOST_PIECES):
        split = pieces > j
        parts.append(t[:-1][split] + h[split] * j / pieces[split])
    return np.unique(np.concatenate(parts + [t[-1:]]))


def merged(t, rms, tol):
    """``t`` with one node removed from each pair of neighbouring intervals that, merged,
    are predicted below ``_MERGE_AIM * tol``; None when that removes fewer than 5 % of the
    nodes."""
    small = 16.0 * rms < _MERGE_AIM * tol
    keep = np.ones(t.size, dtype=bool)
    i = 0
    while i < rms.size - 1:
        if small[i] and small[i + 1]:
            keep[i + 1] = False
            i += 2
        else:
            i += 1
    removed = t.size - np.count_nonzero(keep)
    if removed < 0.05 * t.size or t.size - removed < 3:
        return None
    return t[keep]


def thinned(problem, t, Y, q, tol):
    """A warm start's mesh thinned to what the residual model predicts from the guess's fifth
    derivative (module docstring), with the guess on it as ``(mesh, Y, Z)``; None when that
    saves less than ``1 - _PRECOARSEN_GAIN`` of the nodes."""
    m = t.size
    f = problem.fun(t, Y, q)
    if not np.all(np.isfinite(f)):
        return None
    # fourth divided differences of f: y^(5) / 4! on each window of five nodes, less a bound
    # on their rounding error (a jump no larger than that is no derivative)
    d = f
    for order in range(1, 5):
        d = (d[:, 1:] - d[:, :-1]) / (t[order:] - t[:-order])
    span = t[4:] - t[:-4]
    window = np.lib.stride_tricks.sliding_window_view(np.abs(f), 5, axis=1).max(axis=-1)
    noise = 10.0 * 16.0 * _EPS * window / (span / 4.0) ** 4
    y5 = 24.0 * np.maximum(np.abs(d) - noise, 0.0)
    per_window = np.sqrt(np.sum((y5 / (1.0 + window)) ** 2, axis=0))
    # interval i lies in windows i - 3 .. i; the largest of them, widened by one interval
    padded = np.concatenate([np.zeros(3), per_window, np.zeros(3)])
    density = np.lib.stride_tricks.sliding_window_view(padded, 4).max(axis=-1) ** 0.25
    density[1:] = np.maximum(density[1:], density[:-1].copy())
    density[:-1] = np.maximum(density[:-1], density[1:].copy())
    # rms residual = C h^4 |y5| / (1 + |f|) at _SPLIT_AIM * tol: h * density = length
    length = (_SPLIT_AIM * tol / RESIDUAL_CONSTANT) ** 0.25
    a, b = t[0], t[-1]
    density = np.maximum(density, length * _SMOOTH_INTERVALS / (b - a))
    cumulative = np.concatenate([[0.0], np.cumsum(density * np.diff(t))])
    count = int(np.ceil(cumulative[-1] / length)) + 1
    count = max(count, int(np.ceil(_PRECOARSEN_FLOOR * m)))
    if count > _PRECOARSEN_GAIN * m:
        return None
    t_new = np.interp(np.linspace(0.0, cumulative[-1], count), cumulative, t)
    t_new[0], t_new[-1] = a, b
    t_new = np.unique(t_new)
    spline = CubicHermiteSpline(t, Y, f, axis=1)
    mesh = Mesh(t_new, problem)
    n = Y.shape[0]
    return mesh, spline(t_new), spline(mesh.tz).reshape(n, t_new.size - 1, 2)
