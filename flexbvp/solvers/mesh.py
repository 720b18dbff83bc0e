"""Re-meshing between continuation steps.

``solve_bvp`` only ever inserts nodes. Warm-starting every continuation step on the previous mesh
therefore keeps every node any earlier step needed: a boundary layer that sharpens from
``sqrt(1e-1)`` to ``sqrt(1e-6)`` leaves behind the nodes of each intermediate width, and a measured
arm case ended with 525 nodes after 21 steps against 76 for a direct solve. :func:`coarsen`
builds a new mesh for the same solution that is fine only where the solution needs it.

The monitor is the residual ``solve_bvp`` would see on each interval. Its solution is a cubic
Hermite interpolant of 4th-order collocation; on an interval of length ``h`` the rms residual
of that cubic is ``C h^3 |y''''|`` (relative to ``1 + |f|``, components combined in the 2-norm,
as ``solve_bvp`` does; ``C`` is about 0.0057, measured, and not needed below). ``y''''`` is
estimated from the jumps of the piecewise-constant third derivative of the interpolant across the
nodes. Equidistributing ``h * M`` with the density ``M = (|y''''| / (1 + |f|))^(1/3)`` gives
every new interval the same predicted residual.

How many intervals: by default the new mesh holds every interval to half the predicted residual
of the *worst* interval of the given mesh. A converged mesh has all its residuals below ``tol``,
so the new mesh meets the same tolerance wherever the given one did, without ``coarsen`` needing
to know ``tol`` or the constant ``C`` (measured on the closed-form cases: the re-solve from the
coarsened mesh converges in one iteration without inserting a node). An over-resolved mesh
keeps proportionally more nodes; it is never refined: at most ``m`` nodes come back. The
solution is interpolated onto the new mesh, so the coarsened guess is exactly the old solution's
interpolant.

Told the tolerance of the next solve (``tol=``), the count instead aims every interval at
``tol / 2`` by the residual model, with ``C = _RESIDUAL_CONSTANT``. A mesh over-resolved for
``tol`` -- one solved to a tighter tolerance, or refined by a continuation step for its Newton
iterates -- then comes back to what the solution needs at ``tol``, whatever the tighter
tolerance was: measured on the closed-form cases, from meshes solved to ``tol / 10`` to
``tol / 1000`` (2 to 13 times the nodes), the counts agree within 4 %, at 0.3 to 1.2 times the
nodes of a direct ``solve_bvp`` solve at ``tol`` from a plain guess (which over-refines in a
layer), and the re-solve converges in one or two iterations with at most 10 nodes inserted. A
mesh that does not meet ``tol`` is not refined either: the count then aims at half its worst
residual, as without ``tol``, capped at ``m``. The model needs the third-derivative jumps to
stand above their rounding error; on meshes refined to residuals of about ``1e-12`` (intervals
below about ``1e-4`` of the solution's scale of variation) they no longer do, the fourth
derivative is underestimated and too few nodes come back. Continuation meshes, solved to
``1e-3`` or to the target's ``tol``, are far from that.

Refining (``max_nodes=``, with ``tol``): the same count, from a mesh that does *not* meet ``tol``
-- the solution of the solve before, at a looser tolerance -- places as many nodes as the model
says ``tol`` needs, up to ``max_nodes``. ``solve_bvp`` inserts at most two nodes per interval
and iteration, with a Newton solve on every intermediate mesh; tightening the tolerance a
thousandfold from a mesh made for the looser one (``(1e3)^(1/3) = 10`` times the nodes) takes it
five to seven such iterations, while from the predicted mesh it starts close to the end. The
prediction is only as good as the fourth derivative estimated on the coarser mesh: a layer
under-resolved there is under-predicted, and ``solve_bvp`` still refines it.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike
from scipy.interpolate import CubicHermiteSpline

# The new mesh aims at this fraction of the worst given residual. Equidistribution puts *every*
# interval at the target, so with no margin estimation noise alone pushes about half of them over
# the tolerance and solve_bvp refines them all again (measured: 214 -> 407 nodes on
# boundary_layer(1e-4)); a factor 2 in residual costs 2**(1/3) = 1.26 times the nodes.
_RESIDUAL_MARGIN = 0.5

# The rms residual of the collocation cubic on an interval is about
# _RESIDUAL_CONSTANT h^3 |y4| / (1 + |f|), y4 the fourth derivative (measured on the closed-form
# cases: the median ratio of solve_bvp's residuals to h^3 |y4| / (1 + |f|) is 0.0043-0.0057 at
# tol 1e-3 to 1e-9; the larger value errs towards more nodes). Used only when coarsen is told tol.
_RESIDUAL_CONSTANT = 0.0057

_EPS = np.finfo(float).eps
# Bounds on the rounding error of the estimated third derivatives are taken this many times over.
_NOISE_SAFETY = 10.0


def coarsen(
    t: ArrayLike,
    y: ArrayLike,
    yp_or_sol: ArrayLike | Callable[[np.ndarray], np.ndarray],
    *,
    target_nodes: int | None = None,
    min_nodes: int = 11,
    scale: ArrayLike | None = None,
    tol: float | None = None,
    max_nodes: int | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """Redistribute the nodes of a solution so they follow where it is hard to resolve.

    Parameters
    ----------
    t : array_like, shape (m,)
        The mesh of a (converged) solution, strictly increasing.
    y : array_like, shape (n, m)
        The solution at ``t``.
    yp_or_sol : array_like, shape (n, m), or callable
        Either ``y'`` at ``t`` (``fun(t, y)``; ``solve_bvp``'s ``yp``), and the solution is then
        the cubic Hermite interpolant of ``(t, y, yp)`` -- exactly ``solve_bvp``'s ``sol`` -- or
        an interpolant ``sol(t) -> (n, len(t))``, sampled at four points per interval.
    target_nodes : int or None
        Number of nodes of the new mesh. ``None``: as many as keep every new interval at half
        the largest predicted residual of the given mesh (see the module docstring), at most
        ``m`` (which then wins over ``min_nodes``).
    min_nodes : int
        Lower bound on the number of nodes; it also bounds every interval by
        ``(b - a) / (min_nodes - 1)``, so a region where the solution is (nearly) a cubic still
        gets nodes.
    scale : array_like, shape (n,), or None
        Component magnitudes, as ``BVP.scale``: the monitor is computed for ``y / scale`` so that
        it matches the residual test of a scaled solve.
    tol : float or None
        The tolerance the next solve is held to. Given, the node count aims every new interval
        at half of ``tol`` by the residual model of the module docstring, instead of at half the
        worst given residual: an over-resolved mesh (continuation steps refine for their Newton
        iterates, not only for the solution) then comes back to what the solution needs.
    max_nodes : int or None
        With ``tol``: the mesh may also be *refined*, to as many nodes as the residual model
        says ``tol`` needs, at most ``max_nodes`` (module docstring, "Refining"). None: at most
        ``m`` nodes come back.

    Returns
    -------
    t_new : ndarray, shape (k,)
        The new mesh, same end points.
    y_new : ndarray, shape (n, k)
        The solution interpolated onto ``t_new``.
    """
    t, y = _check_mesh(t, y)
    n, m = y.shape
    if isinstance(min_nodes, bool) or not isinstance(min_nodes, int | np.integer):
        raise ValueError(f"`min_nodes` must be an integer, got {min_nodes!r}.")
    if min_nodes < 2:
        raise ValueError(f"`min_nodes` must be at least 2, got {min_nodes}.")
    if target_nodes is not None:
        if isinstance(target_nodes, bool) or not isinstance(target_nodes, int | np.integer):
            raise ValueError(f"`target_nodes` must be an integer or None, got {target_nodes!r}.")
        if target_nodes < min_nodes:
            raise ValueError(
                f"`target_nodes` ({target_nodes}) is smaller than `min_nodes` ({min_nodes})."
            )
    s = np.ones(n) if scale is None else np.asarray(scale, dtype=float)
    if s.shape != (n,):
        raise ValueError(f"`scale` is expected to have shape ({n},), but has shape {s.shape}.")
    if not np.all(np.isfinite(s) & (s > 0)):
        raise ValueError(f"`scale` must be finite and > 0, got {s}.")

    h = np.diff(t)
    if callable(yp_or_sol):
        sol = yp_or_sol
        # Four equispaced samples per interval determine the cubic on it exactly (solve_bvp's
        # sol is piecewise cubic), so the third difference is its third derivative.
        u = t[:-1, None] + h[:, None] * (np.arange(4) / 3)[None, :]
        v = np.asarray(sol(u.ravel()), dtype=float).reshape(n, m - 1, 4)
        d3 = 27.0 * (v[..., 3] - 3 * v[..., 2] + 3 * v[..., 1] - v[..., 0]) / h**3
        noise = 27.0 * 8 * _EPS * np.max(np.abs(v), axis=-1) / h**3
    else:
        yp = np.asarray(yp_or_sol, dtype=float)
        if yp.shape != y.shape:
            raise ValueError(f"`yp` is expected to have shape {y.shape}, but has {yp.shape}.")
        sol = CubicHermiteSpline(t, y, yp, axis=1)
        slope = (y[:, 1:] - y[:, :-1]) / h
        d3 = 6.0 * (yp[:, :-1] + yp[:, 1:] - 2 * slope) / h**2
        magnitude = np.abs(yp[:, :-1]) + np.abs(yp[:, 1:]) + 2 * np.abs(slope)
        noise = 6.0 * _EPS * (magnitude + 2 * (np.abs(y[:, :-1]) + np.abs(y[:, 1:])) / h) / h**2

    density, worst = _density(t, y, d3, _NOISE_SAFETY * noise, s)
    worst *= _RESIDUAL_MARGIN ** (1.0 / 3.0)
    a, b = t[0], t[-1]
    if worst == 0.0:
        # A cubic everywhere: nothing to resolve, only the interval bound applies.
        k = target_nodes if target_nodes is not None else min_nodes
        t_new = np.linspace(a, b, k)
    else:
        # What every new interval's h * density aims at (the cube root of its residual, in units
        # of _RESIDUAL_CONSTANT).
        per_interval = worst
        most = m
        if tol is not None and target_nodes is None:
            aim = (_RESIDUAL_MARGIN * tol / _RESIDUAL_CONSTANT) ** (1.0 / 3.0)
            per_interval = max(worst, aim)
            if max_nodes is not None:
                per_interval, most = aim, max(m, int(max_nodes))
        # Bound every interval by (b - a) / (min_nodes - 1): a floor on the density, relative to
        # the same per_interval that the node count divides by (relative to `worst` instead, a
        # tol-based count would stretch the intervals of a smooth region far past the bound).
        density = np.maximum(density, per_interval * (min_nodes - 1) / (b - a))
        cumulative = np.concatenate([[0.0], np.cumsum(density * h)])
        if target_nodes is None:
            k = int(np.clip(np.ceil(cumulative[-1] / per_interval) + 1, min_nodes, most))
        else:
            k = int(target_nodes)
        t_new = np.interp(np.linspace(0.0, cumulative[-1], k), cumulative, t)
        t_new[0], t_new[-1] = a, b
    y_new = np.asarray(sol(t_new), dtype=float)
    return t_new, y_new


def _density(
    t: np.ndarray, y: np.ndarray, d3: np.ndarray, noise: np.ndarray, s: np.ndarray
) -> tuple[np.ndarray, float]:
    """Node density per interval and the largest ``h * density`` of the given mesh.

    Returns
    -------
    density : ndarray, shape (m - 1,)
        ``(|y''''| / (1 + |f|))^(1/3)`` for ``y / s``, widened by one interval each side.
    worst : float
        ``max(h * density)`` before widening: the predicted residual (to the power 1/3) of the
        given mesh's worst interval.
    """
    h = np.diff(t)
    n, m = y.shape
    d3 = d3 / s[:, None]
    noise = noise / s[:, None]
    y4 = np.zeros((n, m))
    if m > 2:
        # A jump no larger than the rounding of the third derivatives on either side is zero:
        # otherwise a cubic (exactly resolved) would be meshed after its rounding noise.
        jump = np.abs(np.diff(d3, axis=1)) - (noise[:, :-1] + noise[:, 1:])
        y4[:, 1:-1] = np.maximum(jump, 0.0) / (0.5 * (h[:-1] + h[1:]))
        y4[:, 0], y4[:, -1] = y4[:, 1], y4[:, -2]
    # The estimate at an interval's worse end, so a layer edge is not underrated.
    y4 = np.maximum(y4[:, :-1], y4[:, 1:])
    weight = 1.0 + np.abs(np.diff(y, axis=1) / s[:, None]) / h
    raw = np.sqrt(np.sum((y4 / weight) ** 2, axis=0)) ** (1.0 / 3.0)
    worst = float(np.max(h * raw))
    # Widening by one interval keeps nodes on the flanks of a layer, which a continuation step
    # that sharpens or moves the layer needs before solve_bvp has refined anything.
    widened = raw.copy()
    if widened.size > 1:
        widened[1:] = np.maximum(widened[1:], raw[:-1])
        widened[:-1] = np.maximum(widened[:-1], raw[1:])
    return widened, worst


def _check_mesh(t: ArrayLike, y: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise ValueError(f"`t` must be 1 dimensional with at least 2 nodes, got shape {t.shape}.")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise ValueError("`t` must be finite and strictly increasing.")
    y = np.asarray(y, dtype=float)
    if y.ndim != 2:
        raise ValueError(f"`y` must be 2 dimensional, but has shape {y.shape}.")
    if y.shape[1] != t.size:
        raise ValueError(
            f"`y` is expected to have {t.size} columns, but actually has {y.shape[1]}."
        )
    if not np.all(np.isfinite(y)):
        raise ValueError("`y` must be finite.")
    return t, y
