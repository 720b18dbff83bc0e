"""Stage 1 of the vector barrier law (:mod:`flexbvp.solvers.affine_barrier`): a strictly
feasible start at every point that has one, near the minimiser where the active sides can be
told, and which points have none."""

from __future__ import annotations

import numpy as np

from .affine_sides import (
    _EPS,
    _TIGHT,
    _TO_BOUNDARY,
    _product,
    _solve,
    _times,
    _times_transposed,
)

__all__ = ["start"]

# phase 1: Newton steps per centring, barrier weight growth per round, rounds
_PHASE1_NEWTON = 50
_PHASE1_GROWTH = 8.0
_PHASE1_ROUNDS = 60


def start(W, limits, sides, unconstrained, eps):
    """A strictly feasible ``u`` (nu, m) per point (stage 1), its slacks, which points have
    one, and which start from the active sides' multipliers (:func:`_active_set_start`);
    ``limits`` an :class:`~flexbvp.solvers.affine_sides.AffineLimits`."""
    a, c, lower, upper = limits
    s = _times(a, unconstrained) + c
    low, high = lower[:, None], upper[:, None]
    finite_low, finite_high = np.isfinite(low), np.isfinite(high)
    both = finite_low & finite_high
    # one bound only: half the larger of the bound's size and the distance to it inside
    bound = np.where(finite_low, low, np.where(finite_high, high, 0.0))
    away = np.maximum(np.abs(bound), np.abs(s - bound))
    away = 0.5 * np.where(away > 0, away, 1.0)
    inner_low = np.where(both, low + 0.25 * (high - low), np.where(finite_low, low + away, -np.inf))
    inner_high = np.where(
        both, high - 0.25 * (high - low), np.where(finite_high, high - away, np.inf)
    )
    target = np.clip(s, inner_low, inner_high)
    u0 = unconstrained.copy()
    if a.shape[0]:
        # the least-squares move to the targets, by the normal equations with a ridge of
        # round-off size (the minimum-norm move where the rows do not span u)
        at = np.swapaxes(a, 0, 1)
        normal = _product(at, a)
        ridge = 1e-13 * np.max(np.abs(normal), axis=(0, 1)) + np.finfo(float).tiny
        normal = normal + ridge * np.eye(a.shape[1])[..., None]
        u0 += _solve(normal, _times(at, np.nan_to_num(target - s)))
    S0 = sides.slack(u0)
    guess = _active_set_start(W, unconstrained, sides, eps)
    guessed = np.zeros(u0.shape[1], bool)
    if guess is not None:
        taken, u0[:, taken], S0[:, taken] = guess
        guessed[taken] = True
    inside = np.all(S0 > 0, axis=0)
    feasible = inside.copy()
    if not np.all(inside):
        todo = np.flatnonzero(~inside)
        found, feasible[todo] = _phase1(u0[:, todo], sides.at(todo))
        # the phase 1 may end far out along an unbounded direction: back toward the law
        # without limits, as far as the limits let (nine tenths of the way to the first)
        towards = unconstrained[:, todo] - found
        at = sides.at(todo)
        S, rate = at.slack(found), _times(at.rows, towards)
        room = np.min(np.where(rate < 0, -S / rate, np.inf), axis=0, initial=np.inf)
        u0[:, todo] = found + np.minimum(1.0, 0.9 * room) * towards
        S0[:, todo] = at.slack(u0[:, todo])
    return np.where(feasible, u0, 0.0), S0, feasible, guessed


def _active_set_start(W, unconstrained, sides, eps):
    """Where the law without limits ``u*`` violates sides or comes close to them, a start
    near the minimiser, from the gaps a one-side model predicts; None where there is none.

    Along ``u = u* + t W^-1 r_i`` (the quadratic's steepest way to move side i's slack
    ``S_i``, by ``t G_ii``, ``G = R W^-1 R^T``) phi is minimal where the gap ``z`` solves
    ``z^2 - S_i(u*) z - eps G_ii = 0``:

        z_i = (S_i(u*) + sqrt(S_i(u*)^2 + 4 eps G_ii)) / 2,

    ``eps / nu_i`` for a violated side (``nu_i = -S_i(u*) / G_ii`` its multiplier in the
    quadratic program), ``S_i(u*)`` for a loose one. The start is ``u* + W^-1 R_V^T nu'``
    with the tight sides ``V`` (at most nu of them) at those gaps; where the violated sides'
    multipliers ``nu_V = (R_V W^-1 R_V^T)^-1 (-S_V(u*))`` are all > 0 and the start keeps
    every other side, the guess of the active sides is right (the KKT conditions), and
    Newton takes a few steps instead of walking to the boundary in steps of the distance
    left. Returns ``(points, u, S)`` for the points where that holds."""
    S = sides.slack(unconstrained)
    violated = sides.finite[:, None] & ~(S > 0)  # (p, m)
    tight = sides.finite[:, None] & (sides.tightness(unconstrained, S) < _TIGHT)
    count = np.sum(tight, axis=0)
    nu = unconstrained.shape[0]
    points = np.flatnonzero((count > 0) & (count <= nu))
    if points.size == 0:
        return None
    at = sides.at(points)
    V, S, u_star = tight[:, points], S[:, points], unconstrained[:, points]
    violated = violated[:, points]
    W = W[..., points]
    p = V.shape[0]
    X = np.stack([_solve(W, at.rows[i]) for i in range(p)])  # W^-1 r_i, (p, nu, m)
    G = np.stack([_times(X, at.rows[i]) for i in range(p)])  # r_i^T W^-1 r_j, (p, p, m)
    along = np.abs(np.einsum("iim->im", G))  # G_ii
    root = np.sqrt(S * S + 4.0 * eps * along)
    gap = np.where(S < 0, 2.0 * eps * along / (root - S), 0.5 * (S + root))
    # a start nearer the boundary than u resolves with digits to spare (here 1e8 units of
    # the round-off of the terms a slack is formed from) can come out on the wrong side or
    # cost the iteration its footing: it stays that far in, Newton comes the rest of the way
    # in the slacks
    terms = np.abs(at.e) + _times(np.abs(at.rows), np.abs(u_star))
    floor = 1e8 * _EPS * np.where(np.isfinite(terms), terms, 0.0)
    gap = np.maximum(gap, floor)
    eye = np.eye(p)[..., None]

    def attempt(V, active):
        """The start with the sides ``V`` at their gaps (the ``active`` ones at ``eps / nu``
        from their multipliers in the quadratic program), where it holds, and the active
        sides' multipliers."""
        # the sides' block of G, the identity elsewhere (a ridge of round-off size keeps a
        # point with dependent rows solvable: its multipliers come out wild and fail the tests)
        block = np.where(V[:, None] & V[None, :], G, eye)
        block = np.moveaxis(block + 1e-14 * np.max(np.abs(block), axis=(0, 1)) * eye, -1, 0)

        def move(target):
            """The multipliers that bring the sides' slacks from ``S`` to ``target``."""
            rhs = np.where(V, target - S, 0.0)
            return np.linalg.solve(block, rhs.T[..., None])[..., 0].T

        multiplier = move(np.where(active, 0.0, S))
        positive = active & V & (multiplier > 0)
        holds = np.all(np.where(active & V, positive, True), axis=0)
        target = np.where(
            positive, np.maximum(eps / np.where(positive, multiplier, 1.0), floor), gap
        )
        u = u_star + _times_transposed(X, move(target))
        S_new = at.slack(u)  # not the gaps predicted: a slack must be u's, the basis fixes it
        holds &= np.all(S_new > 0, axis=0) & np.all(np.isfinite(u), axis=0)
        return holds, u, S_new, np.where(V, multiplier, np.inf)

    holds, u, S_new, multiplier = attempt(V, violated)
    # a second step of an active-set method: a violated side whose multiplier is not > 0 is
    # not active, once more without it; a side the start leaves violated is, once more with it
    inactive = violated & ~(multiplier > 0)
    added = sides.finite[:, None] & ~(S_new > 0) & ~V
    for retry, again in (
        (np.any(inactive, axis=0), (V & ~inactive, violated & ~inactive)),
        (
            np.any(added, axis=0) & (np.sum(V | added, axis=0) <= nu),
            (V | added, violated | added),
        ),
    ):
        retry &= ~holds
        if np.any(retry):
            holds_again, u_again, S_again, _ = attempt(*again)
            better = retry & holds_again
            u[:, better], S_new[:, better] = u_again[:, better], S_again[:, better]
            holds |= better
    taken = np.flatnonzero(holds)
    return points[taken], u[:, taken], S_new[:, taken]


def _phase1(u, sides):
    """Stage 1's phase 1: the barrier method on ``min z`` subject to ``S_i(u) / |r_i| + z > 0``
    (each slack as the distance to its side, so ``-z`` is the radius of a ball inside), stopped
    at ``z < 0``. Returns ``(u, found)``."""
    nu, m = u.shape
    norm = np.sqrt(np.sum(sides.rows**2, axis=1))  # (p, m)
    # sides that do not depend on u (the unbounded ones) only need their constant slack > 0
    moving = norm > 0
    scale = np.where(moving, norm, 1.0)
    rows, e = sides.rows / scale[:, None], np.where(moving, sides.e / scale, 1.0)
    h = moving.astype(float)
    count = np.sum(moving, axis=0)
    distance = e + _times(rows, u)
    worst = np.max(np.where(moving, -distance, -np.inf), axis=0)
    # from z above the largest violation, every augmented slack is >= 1 + |worst| > 0
    z = worst + 1.0 + np.abs(worst)
    extended = np.concatenate([rows, h[:, None]], axis=1)
    x = np.concatenate([u, z[None]])
    found, infeasible = np.zeros(m, bool), np.zeros(m, bool)
    t = np.ones(m)
    for _ in range(_PHASE1_ROUNDS):
        active = ~(found | infeasible)
        if not np.any(active):
            break
        for _ in range(_PHASE1_NEWTON):
            S = e + _times(extended, x)
            weighted = extended / S[:, None, :]
            gradient = -np.sum(weighted, axis=0)
            gradient[nu] += t
            hessian = np.sum(weighted[:, :, None] * weighted[:, None, :], axis=0)
            # u may have directions no side constrains: regularised at round-off
            hessian += 1e-12 * np.max(np.abs(hessian), axis=(0, 1)) * np.eye(nu + 1)[..., None]
            step = -_solve(hessian, gradient)
            decrement = -np.sum(gradient * step, axis=0)
            rate = _times(extended, step)
            limit = np.min(np.where(rate < 0, -S / rate, np.inf), axis=0)
            # a direction no side bounds would take u far away for nothing: u moves at most
            # about the distance it still has to go
            length = np.sqrt(np.sum(step[:nu] ** 2, axis=0))
            reach = (1.0 + np.abs(x[nu])) / np.where(length > 0, length, 1.0)
            alpha = np.where(active, np.minimum(np.minimum(1.0, _TO_BOUNDARY * limit), reach), 0)
            x = x + alpha * step
            found |= active & (x[nu] < 0)
            active &= ~found
            if not np.any(active & (decrement > 1e-6)):
                break
        # centred (to a decrement of 1e-6): z - z* <= count / t, so z > count / t certifies
        # that no u is feasible
        infeasible |= active & (decrement <= 1e-6) & (x[nu] > count / t)
        t = np.where(active, _PHASE1_GROWTH * t, t)
    u = x[:nu]
    found &= np.all(sides.slack(u) > 0, axis=0)
    return u, found
