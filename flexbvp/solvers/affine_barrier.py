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
Two stages, each vectorised over the points (arrays are held with the points last, so that the
sums over a handful of sides and components are sums of whole rows):

1. **A strictly feasible start.** The least-squares point of the limits' targets (each ``s_k``
   at the unconstrained minimiser, moved a quarter of the way into its interval, or away from
   its one bound): exact when ``K <= nu`` and the rows ``a_k`` are independent. Where it is not
   strictly feasible, a phase 1 (Boyd & Vandenberghe, *Convex Optimization*, 2004, sec. 11.4):
   the barrier method on ``min z`` subject to ``S_i(u) / |r_i| + z > 0`` (each slack as the
   distance to its side), stopped as soon as ``z < 0`` and brought back toward the law without
   limits as far as they let it; a point whose smallest ``z`` is certified ``>= 0`` (the barrier
   method's gap bound), or that does not reach ``z < 0`` within :data:`_PHASE1_ROUNDS` rounds
   (a feasible set with no interior), has no feasible control: its ``u`` and gaps are NaN.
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
   :data:`_BASIS_ROUNDS` times). Each step goes to the minimum of phi along the Newton direction
   (the scalar law of :mod:`flexbvp.solvers.constraints` along it), so every iterate
   is strictly feasible; the full step once the Newton decrement of the self-concordant
   ``phi / eps`` is below 1/2 (then it is feasible and converges quadratically, Nesterov &
   Nemirovskii 1994).
"""

from __future__ import annotations

import numpy as np
from numpy.typing import ArrayLike

from .constraints import affine_barrier_control, log_barrier_derivatives

__all__ = ["affine_barrier_control_vector"]

_EPS = np.finfo(float).eps
# Newton steps per basis: a few from a strictly feasible start
_MAX_NEWTON = 100
# the first trial step of a line search stops this fraction of the way to the boundary
_TO_BOUNDARY = 0.99
# phase 1: Newton steps per centring, barrier weight growth per round, rounds
_PHASE1_NEWTON = 50
_PHASE1_GROWTH = 8.0
_PHASE1_ROUNDS = 60
# a row adds to a basis when its part outside the span of those before is this large (the
# coordinates' condition stays moderate: phi's gradient in them is formed without growth)
_INDEPENDENT = 1e-2
# rounds of a new basis (the tightest sides at the point reached) for a point
_BASIS_ROUNDS = 6
# a side is a coordinate when its slack is below this fraction of the terms it is the sum of
# (``tightness``): formed from u, such a slack loses digits to cancellation; the slack of any
# other side as a coordinate would cost u its digits instead (u = M (z - e), z close to e)
_TIGHT = 0.1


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
        u0, feasible, unconstrained = _start(W, g, a, c, lower, upper, sides)
        points = np.flatnonzero(feasible)
        # the first basis: the sides the law without limits violates most (the likely active
        # ones); then the tightest at the point reached, whose slacks (formed without
        # cancellation) carry over
        slack_at_start = sides.slack(u0)
        tightest = sides.tightness(unconstrained, sides.slack(unconstrained))
        for last in [False] * (_BASIS_ROUNDS - 1) + [True]:
            coords = _Coordinates(
                W[..., points],
                g[:, points],
                u0[:, points],
                sides.at(points),
                tightest[:, points],
                slack_at_start[:, points],
            )
            z, switched, failed = _newton(coords, eps, may_switch=not last)
            u[:, points] = coords.u(z)
            slack[:, points] = coords.final_slack(z)
            feasible[points[failed]] = False
            # the points whose tightest sides changed start again from where they are, and so
            # do those that came a long way: u_ref + M (z - z_ref) resolves u only to the
            # round-off of the larger of the two terms, a new start at u to that of u
            far = coords.travelled(z)
            u0[:, points] = u[:, points]
            slack_at_start[:, points] = slack[:, points]
            tightest[:, points] = sides.at(points).tightness(u[:, points], slack[:, points])
            points = points[(switched | far) & ~failed]
            if points.size == 0:
                break
        u[:, ~feasible] = np.nan
    gap_lower = np.where(np.isfinite(lower)[:, None], slack[:K], np.inf)
    gap_upper = np.where(np.isfinite(upper)[:, None], slack[K:], np.inf)
    bad = ~feasible
    gap_lower[:, bad], gap_upper[:, bad] = np.nan, np.nan
    return u.T.copy(), gap_lower.T.copy(), gap_upper.T.copy()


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


# --------------------------------------------------------------------------- small algebra
# Stacks of small matrices with the points last: (i, j, m) times (j, m), unrolled over the
# small axis (numpy's reductions over a short axis, and stacked matmul, cost several times more).


def _times(A, x):
    """``A x``: (i, j, m) times (j, m) -> (i, m)."""
    return sum(A[:, j] * x[j] for j in range(x.shape[0]))


def _times_transposed(A, x):
    """``A^T x``: (i, j, m) times (i, m) -> (j, m)."""
    return sum(A[i] * x[i] for i in range(x.shape[0]))


def _product(A, B):
    """``A B``: (i, j, m) times (j, k, m) -> (i, k, m)."""
    return sum(A[:, j, None, :] * B[None, j] for j in range(B.shape[0]))


def _solve(A, b):
    """``A^-1 b`` for a stack of small symmetric positive definite ``A`` (nu, nu, m); 1x1 and
    2x2 in closed form (batched LAPACK costs more than the arithmetic at these sizes)."""
    nu = b.shape[0]
    if nu == 1:
        return b / A[0]
    if nu == 2:
        p, q, r = A[0, 0], A[0, 1], A[1, 1]
        det = p * r - q * q
        return np.stack([r * b[0] - q * b[1], p * b[1] - q * b[0]]) / det
    return np.linalg.solve(np.moveaxis(A, -1, 0), b.T[..., None])[..., 0].T


def _inverse(A):
    """``A^-1`` for a stack (nu, nu, m) of well-conditioned matrices."""
    if A.shape[0] == 1:
        return 1.0 / A
    if A.shape[0] == 2:
        p, q, r, s = A[0, 0], A[0, 1], A[1, 0], A[1, 1]
        return np.array([[s, -q], [-r, p]]) / (p * s - q * r)
    return np.moveaxis(np.linalg.inv(np.moveaxis(A, -1, 0)), 0, -1)


# --------------------------------------------------------------------------- the limits


class _Sides:
    """Every side of every limit as a slack ``S = e + r^T u`` (lower sides first, then upper),
    e (p, m) and rows (p, nu, m), with which are finite, shape (p,). An open side is the
    constant slack ``inf`` (``r = 0``), the gap :func:`log_barrier_derivatives` takes for a
    side that adds nothing."""

    def __init__(self, a, c, lower, upper, finite=None):
        if finite is None:
            finite = np.concatenate([np.isfinite(lower), np.isfinite(upper)])
            e = np.concatenate([c - lower[:, None], upper[:, None] - c])
            rows = np.concatenate([a, -a])
            a = np.where(finite[:, None, None], rows, 0.0)
            c = np.where(finite[:, None], e, np.inf)
        self.rows, self.e, self.finite = a, c, finite

    def at(self, points):
        return _Sides(self.rows[..., points], self.e[:, points], None, None, self.finite)

    def slack(self, u):
        return self.e + _times(self.rows, u)

    def tightness(self, u, S):
        """``S / (|e| + |r|^T |u|)`` (inf for an unbounded side): how much of its terms a
        slack ``S`` at ``u`` is, small where forming it from u cancels digits (negative where
        the side is violated)."""
        terms = np.abs(self.e) + _times(np.abs(self.rows), np.abs(u))
        return np.where(self.finite[:, None], S / terms, np.inf)


def _start(W, g, a, c, lower, upper, sides):
    """A strictly feasible ``u`` (nu, m) per point (stage 1), which points have one, and the
    law without limits."""
    unconstrained = -_solve(W, g)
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
    inside = np.all(sides.slack(u0) > 0, axis=0)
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
    return np.where(feasible, u0, 0.0), feasible, unconstrained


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
        S_ref = S.copy()
        naive = e + _times(rows, u)
        z = naive.copy()
        for j in range(nu):
            points = np.flatnonzero(chosen[j] >= 0)
            side = chosen[j, points]
            z[j, points] = S[side, points]  # a basis side's coordinate is its slack
            T[side, :, points] = 0.0
            T[side, j, points] = 1.0
        # u made consistent with the slacks it comes with, which are formed without
        # cancellation (u itself may carry the round-off of a long way travelled)
        u = u + _times(M, z - naive)
        self.z, self.z_ref, self.u_ref, self.S_ref = z, z.copy(), u, S_ref
        self.M, self.T, self.W, self.g = M, T, W, g
        self.chosen = chosen
        self.in_basis = np.zeros(S.shape, bool)  # (p, m): which sides are coordinates
        for j in range(nu):
            taken = np.flatnonzero(chosen[j] >= 0)
            self.in_basis[chosen[j, taken], taken] = True
        self.sides = sides
        self.A = _product(np.swapaxes(M, 0, 1), _product(W, M))
        # each limit's row in z (a_k M: the lower side's, the negative of the upper's), exact
        # where a side of it is a coordinate
        K = S.shape[0] // 2
        self.limit_rows = np.where(sides.finite[:K, None, None], T[:K], -T[K:])
        for j in range(nu):
            taken = np.flatnonzero(chosen[j] >= K)
            self.limit_rows[chosen[j, taken] - K, :, taken] = -T[chosen[j, taken], :, taken]

    def u(self, z, points=slice(None)):
        return self.u_ref[:, points] + _times(self.M[..., points], z - self.z_ref[:, points])

    def slack(self, z, points=slice(None)):
        S = self.S_ref[:, points] + _times(self.T[..., points], z - self.z_ref[:, points])
        # a basis side's slack is its coordinate itself, not the reference plus a change
        chosen = self.chosen[:, points]
        for j in range(chosen.shape[0]):
            taken = np.flatnonzero(chosen[j] >= 0)
            S[chosen[j, taken], taken] = z[j, taken]
        return S

    def final_slack(self, z):
        """The slacks at ``z`` as they are reported: a basis side's its coordinate, every
        other formed from u (which carries less round-off than a long sum of changes)."""
        S = self.sides.slack(self.u(z))
        chosen = self.chosen
        for j in range(chosen.shape[0]):
            taken = np.flatnonzero(chosen[j] >= 0)
            S[chosen[j, taken], taken] = z[j, taken]
        return S

    def travelled(self, z):
        """Whether ``u(z)`` is much smaller than the terms it is formed from."""
        u = self.u(z)
        size = np.max(np.abs(u), axis=0)
        terms = np.maximum(np.max(np.abs(self.u_ref), axis=0), np.max(np.abs(u - self.u_ref), 0))
        return terms > 4 * size

    def quadratic_gradient(self, z, points):
        """``M^T (W u + g)``: the gradient of phi's quadratic part in z."""
        M, W = self.M[..., points], self.W[..., points]
        return _times_transposed(M, _times(W, self.u(z, points)) + self.g[:, points])

    def tolerance(self, z, points):
        """A step below this (per coordinate) is round-off: relative to a slack coordinate
        itself, relative to the size of ``u`` for a coordinate of ``u``."""
        size = np.max(np.abs(self.u(z, points)), axis=0)
        return 4 * _EPS * np.where(self.chosen[:, points] >= 0, np.abs(z), size)

    def switch(self, z, S, points):
        """Whether the basis is no longer the tight sides at ``z`` (slacks ``S``): a side
        outside it has become tighter (:meth:`_Sides.tightness`) than half the loosest side in
        it (than half of :data:`_TIGHT` where the basis has coordinates of u), or a side in it
        looser than twice :data:`_TIGHT`."""
        u = self.u(z, points)
        terms = np.abs(self.sides.e[:, points]) + _times(
            np.abs(self.sides.rows[..., points]), np.abs(u)
        )
        relative = np.where(self.sides.finite[:, None], S / terms, np.inf)
        in_basis = self.in_basis[:, points]
        chosen = self.chosen[:, points]
        loosest = np.max(np.where(in_basis, relative, -np.inf), axis=0, initial=-np.inf)
        bar = np.where(np.all(chosen >= 0, axis=0), loosest, np.maximum(loosest, _TIGHT))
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
        add(take, row, rest, left, np.take_along_axis(sides.e, side[None], axis=0)[0], side)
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
    step is round-off (or its decrement stops falling at round-off), or, ``may_switch``, until
    its basis is no longer its tightest sides. Returns ``z``, which points stopped so, and
    which failed (a start or an iterate not strictly feasible, which round-off can make of a
    point at the edge of a feasible set without room: such a point gets NaN)."""
    z = coords.z.copy()
    m = z.shape[1]
    failed = ~(np.all(coords.slack(z) > 0, axis=0) & np.all(np.isfinite(z), axis=0))
    points = np.flatnonzero(~failed)
    previous = np.full(m, np.inf)
    switched = np.zeros(m, bool)
    for _ in range(_MAX_NEWTON):
        zp, T, A = z[:, points], coords.T[..., points], coords.A[..., points]
        rows = coords.limit_rows[..., points]
        S = coords.slack(zp, points)
        K = rows.shape[0]
        slope, curvature = log_barrier_derivatives(S[:K], S[K:])
        quadratic = coords.quadratic_gradient(zp, points)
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
        z[:, points] = zp + moved
        S_new = coords.slack(z[:, points], points)
        lost = ~(np.all(S_new > 0, axis=0) & (alpha > 0))
        failed[points[lost]] = True
        small = np.all(np.abs(moved) <= coords.tolerance(z[:, points], points), axis=0)
        # after a full step from a decrement lambda^2 the next is about lambda^4: below
        # 1e-16, the step just taken left round-off; a decrement that stopped falling near
        # round-off has nothing left to gain either
        converged = (alpha == 1.0) & (decrement < 1e-16)
        stalled = (decrement < 1e-8) & (decrement > 0.1 * previous[points])
        previous[points] = decrement
        done = small | converged | stalled | ~(decrement > 0) | lost
        if may_switch:
            leave = ~done & coords.switch(z[:, points], S_new, points)
            switched[points[leave]] = True
            done |= leave
        points = points[~done]
        if points.size == 0:
            break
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
