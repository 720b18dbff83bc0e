"""The control law under affine limits for a control of any dimension, smoothed by barriers.

At each of ``m`` points, ``u`` (``nu`` components) minimises the strictly convex

    phi(u) = 1/2 u^T W u + g^T u + eps sum_k b_k(s_k),   s_k = a_k^T u + c_k,
    b_k(s) = -ln((s - lower_k) / w_k) - ln((upper_k - s) / w_k)  (the finite sides only),    (1)

the vector form of :func:`flexbvp.solvers.constraints.affine_barrier_control` (a redundant
joint's acceleration and the path's ``s_ddot`` under torque limits, each torque affine in the
controls at a given state). The limit's size ``w_k`` (:mod:`flexbvp.ocp.limits`) only adds a
constant to ``phi``: the minimiser, and so this law, does not depend on it, and for ``nu = 1``
the two laws are the same function.

Every finite side ``i`` of every limit is a slack ``S_i(u) = e_i + r_i^T u > 0`` (``s_k -
lower_k`` or ``upper_k - s_k``); an unbounded side is the constant slack ``inf`` (``r_i = 0``),
which adds nothing to ``phi``'s derivatives (:func:`flexbvp.solvers.constraints.log_barrier`).
Where no side is tight at the law without limits, a few full Newton steps in ``u`` itself from
there settle the point (no side need be a coordinate, below). Elsewhere two stages, each
vectorised over the points (arrays are held with the points last, so that the sums over a
handful of sides and components are sums of whole rows):

1. **A strictly feasible start** (:mod:`flexbvp.solvers.affine_barrier_start`): where the
   active sides can be told (two steps of an active-set method on the quadratic program), the
   point where they have the gaps ``eps / nu_k`` their multipliers predict; elsewhere the
   least-squares point of the limits' targets (each ``s_k`` at the unconstrained minimiser,
   moved a quarter of the way into its interval, or away from its one bound). Where that is
   not strictly feasible, a phase 1 (Boyd & Vandenberghe, *Convex Optimization*, 2004, sec.
   11.4): the barrier method on ``min z`` subject to ``S_i(u) / |r_i| + z > 0``, stopped as soon
   as ``z < 0``; a point whose smallest ``z`` is certified ``>= 0`` (the barrier method's gap
   bound), or that does not reach ``z < 0`` within its rounds (a feasible set with no
   interior), has no feasible control: its ``u`` and gaps are NaN.
2. **Damped Newton on (1) in the slacks.** Near an active limit the minimiser sits at a
   distance ``~ eps / |nu_k|`` from it, which in ``u`` itself would carry few correct digits of
   that distance, and the Hessian in ``u`` is as ill-conditioned as ``eps / gap^2`` is large.
   Newton's method is affine invariant, so it is run in other coordinates: the slacks of ``nu``
   independent sides, the tightest first (a slack small beside the terms it is formed from;
   completed by coordinates of ``u`` where fewer sides are tight and independent), taken from
   the point reached. Every slack is affine in them and the basis's own slacks are the
   coordinates themselves, so the gaps of the (at most ``nu``) active limits come out without
   cancellation, as the scalar law's do, and their large curvatures sit on the diagonal. A point
   whose tightest sides change on the way starts again in the new ones (at most
   :data:`_BASIS_ROUNDS` times), one that came a long way from where it is in the same ones.
   Each step goes to the minimum of phi along the Newton direction (the scalar law of
   :mod:`flexbvp.solvers.constraints` along it), so every iterate is strictly feasible; the
   full step once the Newton decrement of the self-concordant ``phi / eps`` is below 1/4 (then
   it is feasible and converges quadratically, Nesterov & Nemirovskii 1994).
"""

from __future__ import annotations

import copy

import numpy as np
from numpy.typing import ArrayLike

from .affine_barrier_start import start
from .affine_sides import (
    _EPS,
    _TIGHT,
    _TO_BOUNDARY,
    AffineLimits,
    _inverse,
    _loose,
    _product,
    _Sides,
    _solve,
    _times,
    _times_transposed,
)
from .constraints import affine_barrier_control, log_barrier_derivatives

__all__ = ["affine_barrier_control_vector"]

# Newton steps per basis: a few from a strictly feasible start
_MAX_NEWTON = 100
# a row adds to a basis when its part outside the span of those before is this large (the
# coordinates' condition stays moderate: phi's gradient in them is formed without growth)
_INDEPENDENT = 1e-2
# Newton steps in u itself for the points where no side is tight (a few from the law without
# limits; a point not done by then goes the general way)
_MAX_NEWTON_IN_U = 8
# rounds of a new basis (the tightest sides at the point reached) for a point
_BASIS_ROUNDS = 6


def affine_barrier_control_vector(
    weight: ArrayLike,
    gradient: ArrayLike,
    slope: ArrayLike,
    offset: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    eps: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The control law (1) under affine limits ``lower_k < a_k^T u + c_k < upper_k``.

    Parameters
    ----------
    weight : array_like, shape (m, nu, nu) or (nu, nu)
        ``W``, symmetric positive definite.
    gradient : array_like, shape (m, nu)
        ``g``.
    slope : array_like, shape (m, K, nu)
        ``a_k`` per point and limit.
    offset : array_like, shape (m, K)
        ``c_k``.
    lower, upper : array_like, shape (K,)
        ``-inf`` / ``inf`` where a side is unbounded; ``lower < upper``.
    eps : float
        > 0.

    Returns
    -------
    u : ndarray, shape (m, nu)
        The minimiser, strictly inside every limit; NaN where no ``u`` satisfies every limit
        strictly (an empty feasible set, or one without interior).
    gap_lower, gap_upper : ndarray, shape (m, K)
        ``s_k - lower_k`` and ``upper_k - s_k`` at the minimiser (``inf`` for an unbounded
        side, NaN where ``u`` is): ``b_k'(s_k) = 1 / gap_upper - 1 / gap_lower``.
    """
    eps = float(eps)
    if not eps > 0:
        raise ValueError(f"`eps` must be > 0, but is {eps}.")
    W, g, a, c, lower, upper = _checked(weight, gradient, slope, offset, lower, upper)
    nu, m = g.shape
    K = lower.size
    u = np.full((nu, m), np.nan)
    slack = np.full((2 * K, m), np.nan)
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        sides = _Sides(a, c, lower, upper)
        unconstrained = -_solve(W, g)
        tight_there = sides.tightness(unconstrained, sides.slack(unconstrained))
        feasible = np.zeros(m, bool)
        # the points where no side is tight: Newton in u itself, most of them done at once
        loose = np.flatnonzero(np.all(tight_there >= _TIGHT, axis=0))
        if loose.size:
            u_loose, S_loose, settled = _newton_in_u(
                W[..., loose],
                g[:, loose],
                unconstrained[:, loose],
                sides.at(loose),
                eps,
            )
            done = loose[settled]
            u[:, done], slack[:, done] = u_loose[:, settled], S_loose[:, settled]
            feasible[done] = True
        rest = np.flatnonzero(~feasible)
        if rest.size:
            u[:, rest], slack[:, rest], feasible[rest] = _solve_in_slacks(
                W[..., rest],
                g[:, rest],
                AffineLimits(a, c, lower, upper).at(rest),
                sides.at(rest),
                unconstrained[:, rest],
                tight_there[:, rest],
                eps,
            )
        u[:, ~feasible] = np.nan
    gap_lower = np.where(np.isfinite(lower)[:, None], slack[:K], np.inf)
    gap_upper = np.where(np.isfinite(upper)[:, None], slack[K:], np.inf)
    bad = ~feasible
    gap_lower[:, bad], gap_upper[:, bad] = np.nan, np.nan
    return u.T.copy(), gap_lower.T.copy(), gap_upper.T.copy()


def _solve_in_slacks(W, g, limits, sides, unconstrained, tight_there, eps):
    """Stages 1 and 2 at the points where a side is tight: ``u`` (nu, m), the slacks (p, m)
    and which points have a feasible control."""
    u0, slack_at_start, feasible, guessed = start(W, limits, sides, unconstrained, eps)
    u, slack = np.full_like(u0, np.nan), np.full_like(slack_at_start, np.nan)
    points = np.flatnonzero(feasible)
    # the first basis: the tightest sides at a start from the active sides' multipliers, else
    # the sides the law without limits violates most (the likely active ones); then the
    # tightest at the point reached, whose slacks (formed without cancellation) carry over
    tightest = np.where(guessed, sides.tightness(u0, slack_at_start), tight_there)
    for last in [False] * (_BASIS_ROUNDS - 1) + [True]:
        if points.size == 0:
            break
        coords = _Coordinates(
            W[..., points],
            g[:, points],
            u0[:, points],
            sides.at(points),
            tightest[:, points],
            slack_at_start[:, points],
        )
        may_switch = np.full(points.size, not last)
        z, switched, failed = _newton(coords, eps, may_switch)
        # those that came a long way start again from where they are, in the same basis:
        # u_ref + M (z - z_ref) resolves u only to the round-off of the larger of the two
        # terms, a new start at u to that of u
        far = np.flatnonzero(coords.travelled(z) & ~switched & ~failed)
        u_reached, S_reached = coords.u(z), coords.final_slack(z)
        if far.size:
            again = coords.moved_to(z, far)
            z_far, switched[far], failed[far] = _newton(again, eps, may_switch[far])
            u_reached[:, far], S_reached[:, far] = (
                again.u(z_far),
                again.final_slack(z_far),
            )
        u[:, points], slack[:, points] = u_reached, S_reached
        feasible[points[failed]] = False
        # the points whose tightest sides changed start again from where they are
        u0[:, points], slack_at_start[:, points] = u_reached, S_reached
        tightest[:, points] = sides.at(points).tightness(u_reached, S_reached)
        points = points[switched & ~failed]
    return u, slack, feasible


def _checked(weight, gradient, slope, offset, lower, upper):
    """The arguments as float arrays with the points last: W (nu, nu, m), g (nu, m), a (K, nu,
    m), c (K, m), and lower, upper (K,)."""
    g = np.atleast_2d(np.asarray(gradient, dtype=float))
    m, nu = g.shape
    W = np.asarray(weight, dtype=float)
    if W.shape not in ((nu, nu), (m, nu, nu)):
        raise ValueError(
            f"`weight` is expected to have shape ({nu}, {nu}) or ({m}, {nu}, {nu}), but has "
            f"{W.shape}."
        )
    W = np.broadcast_to(W, (m, nu, nu))
    lower = np.atleast_1d(np.asarray(lower, dtype=float))
    upper = np.atleast_1d(np.asarray(upper, dtype=float))
    K = lower.size
    if lower.shape != (K,) or upper.shape != (K,):
        raise ValueError(
            f"`lower` and `upper` must be 1-dimensional of one shape, but have shapes "
            f"{lower.shape} and {upper.shape}."
        )
    if np.any(~(lower < upper)):
        raise ValueError("`lower` must be below `upper` for every limit.")
    a = np.asarray(slope, dtype=float)
    c = np.asarray(offset, dtype=float)
    if a.shape != (m, K, nu) or c.shape != (m, K):
        raise ValueError(
            f"`slope` and `offset` are expected to have shapes ({m}, {K}, {nu}) and ({m}, {K}), "
            f"but have {a.shape} and {c.shape}."
        )
    last = np.moveaxis
    return last(W, 0, -1), g.T, last(a, 0, -1), c.T, lower, upper


def _newton_in_u(W, g, u, sides, eps):
    """Newton on (1) in ``u`` itself from the strictly feasible ``u`` (nu, m) of points where
    no side is tight: the law without limits, which the barrier moves by little, so that a few
    full steps converge (the first basis of such a point is the unit vectors, with which the
    Newton iteration in the slacks is this one). Returns ``u``, its slacks and which points
    settled: converged with no side tight at the end (:func:`_loose`) and not far from the
    start (the rest go through the iteration in the slacks, from where they are)."""
    start = u
    K = sides.rows.shape[0] // 2
    rows = np.where(sides.finite[:K, None, None], sides.rows[:K], -sides.rows[K:])  # a_k
    converged = np.zeros(u.shape[1], bool)
    stuck = np.zeros(u.shape[1], bool)  # needs a damped step: not loose
    for _ in range(_MAX_NEWTON_IN_U):
        S = sides.slack(u)
        slope, curvature = log_barrier_derivatives(S[:K], S[K:])
        gradient = _times(W, u) + g + eps * _times_transposed(rows, slope)
        hessian = W + eps * np.sum(curvature[:, None, None] * rows[:, :, None] * rows[:, None], 0)
        step = -_solve(hessian, gradient)
        decrement = -np.sum(gradient * step, axis=0) / eps
        rate = _times(sides.rows, step)
        limit = np.min(np.where(rate < 0, -S / rate, np.inf), axis=0, initial=np.inf)
        # the full step only (inside the Dikin ellipsoid): a point that needs a damped one is
        # not loose and goes the general way
        stuck |= ~converged & ~((decrement < 0.25) & (limit > 1.0))
        alpha = np.where(converged | stuck, 0.0, 1.0)
        moved = alpha * step
        u = u + moved
        size = np.max(np.abs(u), axis=0)
        small = np.all(np.abs(step) <= 4 * _EPS * size, axis=0)
        converged |= ~stuck & (small | (decrement < 1e-16))
        if np.all(converged | stuck):
            break
    S = sides.slack(u)
    terms = np.maximum(np.max(np.abs(start), axis=0), np.max(np.abs(u - start), axis=0))
    settled = converged & ~stuck & _loose(sides, u) & ~(terms > 4 * np.max(np.abs(u), axis=0))
    return u, S, settled


# --------------------------------------------------------------------------- Newton


class _Coordinates:
    """The coordinates Newton works in at ``m`` points: ``z`` the slacks of ``nu`` independent
    sides, the tightest first, completed by coordinates of ``u`` where fewer sides are
    independent. Taken from a point ``u_ref`` (coordinates ``z_ref``, slacks ``S_ref``), so
    that nothing is formed from a far vertex of the basis: ``u = u_ref + M (z - z_ref)``,
    every slack ``S = S_ref + T (z - z_ref)`` (a basis side's is its coordinate), and phi's
    gradient ``M^T (W u + g) + eps sum_k t_k b_k'``, its Hessian ``M^T W M + eps sum_k t_k t_k^T
    b_k''`` (``t_k`` the limit's row in z, the rows of T its sides' up to sign; ``b_k'``,
    ``b_k''`` of its gaps by :func:`flexbvp.solvers.constraints.log_barrier_derivatives`)."""

    def __init__(self, W, g, u, sides, order_by, S):
        """At ``u`` with slacks ``S``, the basis chosen by the tightness ``order_by``."""
        nu = u.shape[0]
        rows, e, chosen = _basis(sides, order_by)
        M = _inverse(rows)  # the basis rows' inverse: dz = rows du
        T = _product(sides.rows, M)
        for j in range(nu):
            points = np.flatnonzero(chosen[j] >= 0)
            side = chosen[j, points]
            T[side, :, points] = 0.0
            T[side, j, points] = 1.0
        self.rows, self.e, self.M, self.T, self.W, self.g = rows, e, M, T, W, g
        self.chosen = chosen
        # which sides are coordinates, (p, m), and which coordinate each is: (p, nu, m), 1 at
        # (side, j) where side is coordinate j
        self.selector = np.zeros(T.shape)
        for j in range(nu):
            taken = np.flatnonzero(chosen[j] >= 0)
            self.selector[chosen[j, taken], j, taken] = 1.0
        self.in_basis = np.any(self.selector > 0, axis=1)
        self.sides = sides
        self.A = _product(np.swapaxes(M, 0, 1), _product(W, M))
        # each limit's row in z (a_k M: the lower side's, the negative of the upper's), exact
        # where a side of it is a coordinate
        K = S.shape[0] // 2
        self.limit_rows = np.where(sides.finite[:K, None, None], T[:K], -T[K:])
        for j in range(nu):
            taken = np.flatnonzero(chosen[j] >= K)
            self.limit_rows[chosen[j, taken] - K, :, taken] = -T[chosen[j, taken], :, taken]
        self._anchor(u, S)

    def _anchor(self, u, S):
        """Take the reference point at ``u`` with slacks ``S``: a basis side's coordinate is
        its slack, and u is made consistent with those slacks, which are formed without
        cancellation (u itself may carry the round-off of a long way travelled)."""
        naive = self.e + _times(self.rows, u)
        # (the open sides' slacks are inf: out before the selector's zeros meet them)
        picked = _times_transposed(self.selector, np.where(self.in_basis, S, 0.0))
        z = np.where(self.chosen >= 0, picked, naive)
        self.u_ref = u + _times(self.M, z - naive)
        self.z, self.z_ref, self.S_ref = z, z.copy(), S.copy()

    def at(self, points):
        """These coordinates at some of the points only (a view for the iteration)."""
        new = copy.copy(self)
        for name in _Coordinates._PER_POINT:
            setattr(new, name, getattr(self, name)[..., points])
        new.sides = self.sides.at(points)
        return new

    _PER_POINT = (
        "rows",
        "e",
        "M",
        "T",
        "W",
        "g",
        "chosen",
        "in_basis",
        "selector",
        "A",
    )
    _PER_POINT += ("limit_rows", "u_ref", "z_ref", "S_ref", "z")

    def moved_to(self, z, points):
        """These coordinates at ``points`` with the reference point moved to ``z`` there (the
        same basis): a point that came a long way starts again from where it is, which
        resolves u to its own round-off, without choosing its basis again."""
        new = self.at(points)
        new._anchor(self.u(z)[:, points], self.final_slack(z)[:, points])
        return new

    def u(self, z):
        return self.u_ref + _times(self.M, z - self.z_ref)

    def slack(self, z):
        # a basis side's slack is its coordinate itself, not the reference plus a change
        # (the selector's ones and zeros pick it out exactly)
        S = self.S_ref + _times(self.T, z - self.z_ref)
        return np.where(self.in_basis, _times(self.selector, z), S)

    def final_slack(self, z):
        """The slacks at ``z`` as they are reported: a basis side's its coordinate, every
        other formed from u (which carries less round-off than a long sum of changes)."""
        return np.where(self.in_basis, _times(self.selector, z), self.sides.slack(self.u(z)))

    def travelled(self, z):
        """Whether ``u(z)`` is much smaller than the terms it is formed from."""
        u = self.u(z)
        size = np.max(np.abs(u), axis=0)
        terms = np.maximum(np.max(np.abs(self.u_ref), axis=0), np.max(np.abs(u - self.u_ref), 0))
        return terms > 4 * size

    def quadratic_gradient(self, u):
        """``M^T (W u + g)``: the gradient of phi's quadratic part in z."""
        return _times_transposed(self.M, _times(self.W, u) + self.g)

    def tolerance(self, z, u):
        """A step below this (per coordinate) is round-off: relative to a slack coordinate
        itself, relative to the size of ``u`` for a coordinate of ``u``."""
        size = np.max(np.abs(u), axis=0)
        return 4 * _EPS * np.where(self.chosen >= 0, np.abs(z), size)

    def switch(self, z, S):
        """Whether the basis is no longer the tight sides at ``z`` (slacks ``S``): a side
        outside it has become tighter (:meth:`_Sides.tightness`) than half the loosest side in
        it (than half of :data:`_TIGHT` where the basis has coordinates of u), or a side in it
        looser than twice :data:`_TIGHT`."""
        relative = self.sides.tightness(self.u(z), S)
        in_basis = self.in_basis
        loosest = np.max(np.where(in_basis, relative, -np.inf), axis=0, initial=-np.inf)
        bar = np.where(np.all(self.chosen >= 0, axis=0), loosest, np.maximum(loosest, _TIGHT))
        outside = np.min(np.where(in_basis, np.inf, relative), axis=0, initial=np.inf)
        tighter = outside < 0.5 * bar
        return tighter | (loosest > 2 * _TIGHT)


def _basis(sides, relative):
    """Per point: ``nu`` independent rows (nu, nu, m), the tight finite sides by increasing
    tightness ``relative`` (:meth:`_Sides.tightness`), then the unit vectors farthest from
    their span; their offsets ``e`` (nu, m) and the side each is (-1 for a unit vector)."""
    p, nu, m = sides.rows.shape
    order = np.argsort(relative, axis=0)
    rows, e = np.zeros((nu, nu, m)), np.zeros((nu, m))
    chosen = np.full((nu, m), -1)
    Q = np.zeros((nu, nu, m))  # orthonormal rows spanning the rows chosen so far
    count = np.zeros(m, int)

    def add(take, row, rest, left, offset, side):
        slot = count[take]
        Q[slot, :, take] = (rest[:, take] / left[take]).T
        rows[slot, :, take] = row[:, take].T
        e[slot, take] = offset[take]
        chosen[slot, take] = side[take]
        count[take] += 1

    for k in range(p):
        side = order[k]
        row = np.take_along_axis(sides.rows, side[None, None], axis=0)[0]
        rest = row - _times_transposed(Q, _times(Q, row))
        size, left = np.linalg.norm(row, axis=0), np.linalg.norm(rest, axis=0)
        tight = np.take_along_axis(relative, side[None], axis=0)[0] < _TIGHT
        take = np.flatnonzero((count < nu) & tight & (left > _INDEPENDENT * size) & (size > 0))
        add(
            take,
            row,
            rest,
            left,
            np.take_along_axis(sides.e, side[None], axis=0)[0],
            side,
        )
    # the rest of the slots: each time the unit vector that is farthest from the span so far
    eye = np.eye(nu)[..., None]
    for _ in range(nu):
        rests = [eye[j] - _times_transposed(Q, _times(Q, eye[j])) for j in range(nu)]
        lefts = np.array([np.linalg.norm(rest, axis=0) for rest in rests])
        best = np.argmax(lefts, axis=0)
        rest = np.take_along_axis(np.array(rests), best[None, None], axis=0)[0]
        left = np.max(lefts, axis=0)
        row = np.broadcast_to(eye, (nu, nu, m))[best, :, np.arange(m)].T
        take = np.flatnonzero(count < nu)
        add(take, row, rest, left, np.zeros(m), np.full(m, -1))
    return rows, e, chosen


def _newton(coords, eps, may_switch):
    """Minimise phi over ``z`` from the strictly feasible ``coords.z``, each point until its
    step is round-off (or its decrement stops falling at round-off), or, where ``may_switch``
    (per point), until its basis is no longer its tightest sides. Returns ``z``, which points
    stopped so, and which failed (a start or an iterate not strictly feasible, which round-off
    can make of a point at the edge of a feasible set without room: such a point gets NaN)."""
    z = coords.z.copy()
    m = z.shape[1]
    S = coords.slack(z)
    failed = ~(np.all(S > 0, axis=0) & np.all(np.isfinite(z), axis=0))
    switched = np.zeros(m, bool)
    points = np.flatnonzero(~failed)
    view, zp, S = coords.at(points), z[:, points], S[:, points]
    may_switch = may_switch[points]
    previous = np.full(points.size, np.inf)
    if points.size == 0:
        return z, switched, failed
    K = coords.limit_rows.shape[0]
    for _ in range(_MAX_NEWTON):
        rows, T, A = view.limit_rows, view.T, view.A
        slope, curvature = log_barrier_derivatives(S[:K], S[K:])
        u = view.u(zp)
        quadratic = view.quadratic_gradient(u)
        gradient = quadratic + eps * _times_transposed(rows, slope)
        hessian = A + eps * np.sum(curvature[:, None, None] * rows[:, :, None] * rows[:, None], 0)
        step = -_solve(hessian, gradient)
        decrement = -np.sum(gradient * step, axis=0) / eps  # of the self-concordant phi / eps
        rate = _times(T, step)
        limit = np.min(np.where(rate < 0, -S / rate, np.inf), axis=0, initial=np.inf)
        # near the minimum the full step (feasible for a decrement < 1/4, inside the Dikin
        # ellipsoid); elsewhere the minimum along the step
        alpha = np.ones(points.size)
        damped = np.flatnonzero(~((decrement < 0.25) & (limit > 1.0)))
        if damped.size:
            d, Ad = step[:, damped], A[..., damped]
            alpha[damped] = _line_search(
                np.sum(d * _times(Ad, d), axis=0),
                np.sum(d * quadratic[:, damped], axis=0),
                S[:, damped],
                rate[:, damped],
                eps,
                limit[damped],
                coords.sides.finite,
            )
        moved = alpha * step
        zp = zp + moved
        S = view.slack(zp)
        lost = ~(np.all(S > 0, axis=0) & (alpha > 0))
        small = np.all(np.abs(moved) <= view.tolerance(zp, u), axis=0)
        # after a full step from a decrement lambda^2 the next is about lambda^4: below
        # 1e-16, the step just taken left round-off; a decrement that stopped falling near
        # round-off has nothing left to gain either
        converged = (alpha == 1.0) & (decrement < 1e-16)
        stalled = (decrement < 1e-8) & (decrement > 0.1 * previous)
        previous = decrement
        done = small | converged | stalled | ~(decrement > 0) | lost
        if np.any(may_switch):
            leave = ~done & may_switch & view.switch(zp, S)
            switched[points[leave]] = True
            done |= leave
        if not np.any(done):
            continue
        finished = np.flatnonzero(done)
        z[:, points[finished]] = zp[:, finished]
        failed[points[lost]] = True
        left = np.flatnonzero(~done)
        if left.size == 0:
            break
        points, view, zp, S = points[left], view.at(left), zp[:, left], S[:, left]
        previous, may_switch = previous[left], may_switch[left]
    else:
        z[:, points] = zp
    return z, switched, failed


def _line_search(curvature, slope, S, rate, eps, limit, finite):
    """The step ``alpha`` in ``(0, limit)`` that minimises phi along the Newton direction,
    ``psi(alpha) = 1/2 alpha^2 curvature + alpha slope - eps sum ln(S_i + alpha rate_i)``
    (``curvature = d^T A d``, ``slope`` the quadratic part's along d): the scalar law of one
    control under
    the limits ``S_i + alpha rate_i > 0``, which finds a minimum next to the boundary at its
    distance from it."""
    S, rate = S[finite], rate[finite]  # the open sides constrain nothing
    count = S.shape[0]
    alpha, _, _ = affine_barrier_control(
        curvature, slope, rate.T, S.T, np.zeros(count), np.full(count, np.inf), eps
    )
    # round-off may put the minimum of a flat psi at the boundary itself: stay inside
    return np.where(alpha < limit, alpha, _TO_BOUNDARY * limit)
