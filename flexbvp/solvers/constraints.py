"""Inequality constraints in the indirect method, smoothed by a parameter ``eps > 0``.

Two pieces, each a frozen description and pure functions over arrays (docs/solver.md, "Limits
and free final time: the design"):

:class:`ControlBox` -- a box ``lower <= u <= upper`` on the controls, by a logarithmic barrier
    on ``u`` (Bertrand & Epenoy, Optimal Control Appl. Methods 23, 2002). For each component,
    with ``u = c + h v`` (``c`` the box's centre, ``h`` its half-width), the Hamiltonian's part in
    ``u`` is ``1/2 r u^2 + g u`` and the barrier is ``eps B(u)``, ``B = -ln(1 - v^2) >= 0``; the
    control law is its minimiser::

        phi(v) = 1/2 a v^2 + b v - eps ln(1 - v^2),   a = r h^2,  b = h (r c + g)      (1)
        phi'(v) = 0  <=>  F(v) = (a v + b)(1 - v^2) + 2 eps v = 0                    (2)

    ``phi`` is strictly convex on ``(-1, 1)`` for ``eps > 0`` and ``F(-1) = -2 eps < 0 <
    F(1)``, so (2) has exactly one root there: the law is smooth, strictly inside the box for
    every ``eps > 0``, and tends to ``clip(-g / r, lower, upper)`` as ``eps -> 0`` (to
    ``-sign(g)`` with ``r = 0``, the bang-bang law). Each ``eps`` is the exact minimum principle
    of the problem whose running cost has ``eps B(u)`` added, so the costate equations are the
    usual ``lambda' = -dH/dx`` at ``u*`` (``dH/du = 0`` there), and the BVP Jacobian needs only
    ``du*/dg`` (implicit differentiation of (2), :func:`box_control`).

:func:`inverse_penalty` -- a pure state constraint ``G(x) >= 0`` by the interior penalty
    ``eps / G`` added to the running cost (Lasdon, Warren & Rice, "An interior penalty method
    for inequality constrained optimal control problems", IEEE Trans. Automatic Control 12,
    1967). It is infinite on the boundary strongly enough to keep the extremal strictly inside
    for constraints of order 1 and 2: a trajectory that touches ``G = 0`` does so like
    ``G ~ k (t - t0)^2`` (order 2) or faster, and ``int dt / (t - t0)^2`` diverges, while a
    logarithmic penalty's ``int ln|t - t0| dt`` does not and lets the extremal touch. The
    caller chains ``dP/dG``, ``d2P/dG2`` with ``G``'s own derivatives into ``lambda'`` and its
    Jacobian.

Nothing here solves a BVP; :mod:`flexbvp.solvers.smoothing` drives ``eps`` to its target. The
law of :func:`affine_barrier_control` for a control of several components is
:func:`flexbvp.solvers.affine_barrier.affine_barrier_control_vector`.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.typing import ArrayLike

__all__ = [
    "ControlBox",
    "affine_barrier_control",
    "barrier_root",
    "box_barrier",
    "box_control",
    "extended_inverse_penalty",
    "inverse_penalty",
    "log_barrier",
    "log_barrier_derivatives",
]

# Newton on (2) inside a bracket: a few steps from the start below; the bisection fallback
# halves the bracket at worst, so this many reach round-off from any start.
_MAX_ITERATIONS = 100
# |v| <= 1: an absolute step of a few units in the last place is round-off.
_ROOT_TOL = 4 * np.finfo(float).eps


@dataclass(frozen=True)
class ControlBox:
    """A box ``lower <= u <= upper`` on ``k`` controls (the same for every time).

    Attributes
    ----------
    lower, upper : ndarray, shape (k,)
        Finite, ``lower < upper`` componentwise.
    """

    lower: np.ndarray
    upper: np.ndarray

    def __post_init__(self) -> None:
        lower = np.atleast_1d(np.asarray(self.lower, dtype=float))
        upper = np.atleast_1d(np.asarray(self.upper, dtype=float))
        if lower.shape != upper.shape or lower.ndim != 1:
            raise ValueError(
                f"`lower` and `upper` must be 1-dimensional of one shape, but have shapes "
                f"{lower.shape} and {upper.shape}."
            )
        if not (np.all(np.isfinite(lower)) and np.all(np.isfinite(upper))):
            raise ValueError("`lower` and `upper` must be finite.")
        if np.any(lower >= upper):
            bad = int(np.argmax(lower >= upper))
            raise ValueError(
                f"`lower` must be below `upper` in every component, but component {bad} has "
                f"lower = {lower[bad]:g} >= upper = {upper[bad]:g}."
            )
        object.__setattr__(self, "lower", lower)
        object.__setattr__(self, "upper", upper)

    @classmethod
    def symmetric(cls, bound: ArrayLike) -> ControlBox:
        """``|u_i| <= bound_i``."""
        bound = np.atleast_1d(np.asarray(bound, dtype=float))
        return cls(-bound, bound)

    @property
    def centre(self) -> np.ndarray:
        return 0.5 * (self.lower + self.upper)

    @property
    def half_width(self) -> np.ndarray:
        return 0.5 * (self.upper - self.lower)

    def clip(self, u: ArrayLike) -> np.ndarray:
        """``u``, shape ``(k, m)``, clipped into the box: the law at ``eps = 0``."""
        return np.clip(u, self.lower[:, None], self.upper[:, None])


def barrier_root(a: ArrayLike, b: ArrayLike, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """The minimiser ``v`` of (1) in ``(-1, 1)`` and ``dv/db``, elementwise.

    Parameters
    ----------
    a : array_like
        ``r h^2 >= 0`` (broadcast against ``b``).
    b : array_like
        ``h (r c + g)``.
    eps : float
        The barrier weight, > 0.

    Returns
    -------
    v, dv_db : ndarray, shape of ``b``
        ``dv/db = -(1 - v^2) / F'(v)`` from (2), ``F'(v) = phi''(v) (1 - v^2) > 0`` at the root.
    """
    eps = float(eps)
    if not eps > 0:
        raise ValueError(f"`eps` must be > 0, but is {eps}.")
    a, b = np.broadcast_arrays(np.asarray(a, dtype=float), np.asarray(b, dtype=float))
    if np.any(a < 0):
        raise ValueError("`a` (the weight r h^2) must be >= 0.")
    # The root lies between 0 and the nearer of the two one-term roots, the barrier's alone
    # (closed form of (2) with a = 0) and the clip of -b / a: phi' has the sign of b at 0 and
    # the opposite sign at both (each adds a term of that sign to the other's zero). Newton on
    # (2) from that end, kept inside the shrinking bracket, takes a few steps.
    barrier_only = -b / (eps + np.sqrt(eps * eps + b * b))
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        clipped = np.where(a > 0, np.clip(-b / np.where(a > 0, a, 1.0), -1.0, 1.0), barrier_only)
    v = np.where(np.abs(barrier_only) < np.abs(clipped), barrier_only, clipped)
    low, high = np.minimum(v, 0.0), np.maximum(v, 0.0)
    for _ in range(_MAX_ITERATIONS):
        F = (a * v + b) * (1.0 - v * v) + 2.0 * eps * v
        low = np.where(F < 0, v, low)
        high = np.where(F > 0, v, high)
        dF = a * (1.0 - v * v) - 2.0 * v * (a * v + b) + 2.0 * eps
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = v - F / dF
        inside = (newton >= low) & (newton <= high) & np.isfinite(newton)
        step = np.where(inside, newton, 0.5 * (low + high))
        done = np.abs(step - v) <= _ROOT_TOL
        v = step
        if np.all(done):
            break
    dF = a * (1.0 - v * v) - 2.0 * v * (a * v + b) + 2.0 * eps
    return v, -(1.0 - v * v) / dF


def box_control(
    box: ControlBox, gradient: ArrayLike, weight: ArrayLike, eps: float
) -> tuple[np.ndarray, np.ndarray]:
    """The smoothed control law of a box and its derivative in the gradient.

    Parameters
    ----------
    box : ControlBox
        ``k`` components.
    gradient : array_like, shape (k, m)
        ``g``: the coefficient of ``u`` in the Hamiltonian (for ``x' = a(x) + B(x) u`` and a
        running cost ``1/2 u^T R u``, ``g = B^T lambda``).
    weight : array_like, shape (k,) or (k, m)
        ``r``: the diagonal of ``R``, >= 0 (0 for a Hamiltonian linear in ``u``).
    eps : float
        The barrier weight, > 0.

    Returns
    -------
    u : ndarray, shape (k, m)
        The minimiser of ``1/2 r u^2 + g u + eps B(u)`` in the box, strictly inside it (to
        round-off: where ``eps / |g|`` is below the spacing of doubles near 1, ``u`` rounds to
        the bound).
    du_dg : ndarray, shape (k, m)
        ``du/dg`` (the law is componentwise, so this is the diagonal of ``du/dg``): chained
        with ``dg/dy`` it gives the control's rows of the BVP Jacobian.
    """
    g = np.atleast_2d(np.asarray(gradient, dtype=float))
    if g.shape[0] != box.lower.size:
        raise ValueError(
            f"`gradient` is expected to have {box.lower.size} rows, but has {g.shape[0]}."
        )
    r = np.asarray(weight, dtype=float)
    r = r[:, None] if r.ndim == 1 else r
    c, h = box.centre[:, None], box.half_width[:, None]
    v, dv_db = barrier_root(r * h * h, h * (r * c + g), eps)
    return c + h * v, h * h * dv_db


def box_barrier(box: ControlBox, u: ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """``B(u) = -ln(1 - v^2)`` summed over the components, and ``dB/du``, per point.

    Parameters
    ----------
    u : array_like, shape (k, m)
        Strictly inside the box.

    Returns
    -------
    value : ndarray, shape (m,)
        What ``eps`` multiplies in the running cost (and in the Hamiltonian).
    gradient : ndarray, shape (k, m)
    """
    u = np.atleast_2d(np.asarray(u, dtype=float))
    c, h = box.centre[:, None], box.half_width[:, None]
    v = (u - c) / h
    gap = 1.0 - v * v
    if np.any(gap <= 0):
        raise ValueError("`u` must be strictly inside the box.")
    return np.sum(-np.log(gap), axis=0), 2.0 * v / (h * gap)


def inverse_penalty(margin: ArrayLike, eps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The interior penalty ``P = eps / G`` of a constraint ``G >= 0`` and its derivatives.

    Parameters
    ----------
    margin : array_like
        ``G`` at the points, > 0 (the extremals of the penalised problem stay strictly inside).
    eps : float
        The penalty weight, > 0.

    Returns
    -------
    P, dP_dG, d2P_dG2 : ndarray, shape of ``margin``
        ``eps / G``, ``-eps / G^2``, ``2 eps / G^3``. For a running cost ``L + P(G(x))`` the
        costate gets ``-dP/dG dG/dx`` and the Jacobian ``-(d2P/dG2 dG/dx dG/dx^T + dP/dG
        d2G/dx2)``. Where ``G <= 0`` (an iterate outside) the values are ``inf``.
    """
    eps = float(eps)
    if not eps > 0:
        raise ValueError(f"`eps` must be > 0, but is {eps}.")
    G = np.asarray(margin, dtype=float)
    with np.errstate(divide="ignore"):
        inverse = np.where(G > 0, 1.0 / np.where(G > 0, G, 1.0), np.inf)
    return eps * inverse, -eps * inverse**2, 2.0 * eps * inverse**3


def log_barrier(
    gap_lower: ArrayLike, gap_upper: ArrayLike, size: ArrayLike = 1.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The logarithmic barrier of limits ``lower <= s <= upper`` from their gaps.

    ``b(s) = -ln((s - lower) / size) - ln((upper - s) / size)``, the finite sides only: the
    barrier of (3) and of :func:`flexbvp.solvers.affine_barrier.affine_barrier_control_vector`,
    made dimensionless by the limit's ``size`` (which moves no minimiser: it only adds a
    constant).

    Parameters
    ----------
    gap_lower, gap_upper : array_like
        ``s - lower`` and ``upper - s`` (broadcast together), ``inf`` for an open side, which
        adds nothing; NaN gives NaN.
    size : array_like, optional
        The limit's scale, > 0 (broadcast against the gaps).

    Returns
    -------
    value, slope, curvature : ndarray
        ``b``, ``b'(s) = 1 / gap_upper - 1 / gap_lower`` and ``b''(s) = 1 / gap_upper^2 + 1 /
        gap_lower^2`` (:func:`log_barrier_derivatives`), elementwise.
    """
    low = np.asarray(gap_lower, dtype=float)
    high = np.asarray(gap_upper, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.where(low == np.inf, 0.0, -np.log(low / size)) + np.where(
            high == np.inf, 0.0, -np.log(high / size)
        )
    return (value, *log_barrier_derivatives(low, high))


def log_barrier_derivatives(
    gap_lower: ArrayLike, gap_upper: ArrayLike
) -> tuple[np.ndarray, np.ndarray]:
    """``b'(s)`` and ``b''(s)`` of :func:`log_barrier` (which do not depend on the size): the
    part a Newton iteration on the control law needs at every step, without the logarithms."""
    with np.errstate(divide="ignore"):
        return (
            1.0 / gap_upper - 1.0 / gap_lower,
            1.0 / np.square(gap_upper) + 1.0 / np.square(gap_lower),
        )


def affine_barrier_control(
    weight: ArrayLike,
    gradient: ArrayLike,
    slope: ArrayLike,
    offset: ArrayLike,
    lower: ArrayLike,
    upper: ArrayLike,
    eps: float,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The scalar control law under affine limits ``lower_k < slope_k u + offset_k < upper_k``.

    At each of ``m`` points, ``u`` minimises the strictly convex

        phi(u) = 1/2 r u^2 + g u + eps sum_k b_k(s_k),   s_k = a_k u + c_k,
        b_k(s) = -ln(s - lower_k) - ln(upper_k - s)  (the finite sides only),           (3)

    the law of one redundant joint under torque limits (``s_k`` a torque, affine in ``u`` at a
    given state) and an acceleration box (``a = 1, c = 0``). ``phi'`` runs from ``-inf`` to
    ``+inf`` across the open interval of feasible ``u``, so the root is unique. Near an active
    limit it sits at a distance ``~ eps / |phi'|`` from the limit's end, which in ``u`` itself
    would carry no correct digit of that distance; the root is therefore found as the distance
    ``delta`` from the nearer end of the interval, by a bracketed Newton iteration on
    ``delta phi'`` (almost linear in ``delta`` there: ``eps / |a|`` plus ``delta`` times the
    rest), and every gap ``s_k - lower_k``, ``upper_k - s_k`` is formed from ``delta`` without
    cancellation.

    Parameters
    ----------
    weight : array_like, shape (m,) or ()
        ``r > 0``.
    gradient : array_like, shape (m,)
        ``g``.
    slope, offset : array_like, shape (m, K)
        ``a_k``, ``c_k`` per point and limit.
    lower, upper : array_like, shape (K,)
        ``-inf`` / ``inf`` where a side is unbounded; ``lower < upper``.
    eps : float
        > 0.

    Returns
    -------
    u : ndarray, shape (m,)
        NaN where no ``u`` satisfies every limit.
    gap_lower, gap_upper : ndarray, shape (m, K)
        ``s_k - lower_k`` and ``upper_k - s_k`` at the root (``inf`` for an unbounded side):
        ``b_k'(s_k) = 1 / gap_upper - 1 / gap_lower``.
    """
    eps = float(eps)
    if not eps > 0:
        raise ValueError(f"`eps` must be > 0, but is {eps}.")
    g = np.atleast_1d(np.asarray(gradient, dtype=float))
    law = _AffineLaw(
        np.broadcast_to(np.asarray(weight, dtype=float), g.shape),
        g,
        np.atleast_2d(np.asarray(slope, dtype=float)),
        np.atleast_2d(np.asarray(offset, dtype=float)),
        np.asarray(lower, dtype=float)[None, :],
        np.asarray(upper, dtype=float)[None, :],
        eps,
    )
    end, direction, reach = law.bracket()
    # from the law without limits where it is inside, else near the end (K is almost linear
    # there): a few Newton steps either way
    with np.errstate(invalid="ignore", divide="ignore"):
        unconstrained = direction * (-law.g / law.r - end)
    delta = np.clip(np.nan_to_num(unconstrained, nan=0.0), 1e-6 * reach, reach)
    below, above = np.zeros_like(reach), reach.copy()
    with np.errstate(invalid="ignore", divide="ignore", over="ignore"):
        for _ in range(_MAX_ITERATIONS):
            K, dK, noise = law.scaled_residual(delta, end, direction)
            below = np.where(K > 0, delta, below)
            above = np.where(K <= 0, delta, above)
            newton = delta - K / dK
            # converged when Newton's own step, or the residual, is round-off (tested before
            # the bracket: at the root the step may land on a bracket end, which is no reason
            # to bisect; and the residual's floor is the round-off of its largest term)
            converged = (np.abs(newton - delta) <= _ROOT_TOL * delta) | (np.abs(K) <= noise)
            inside = (newton > below) & (newton < above) & np.isfinite(newton)
            step = np.where(inside | converged, newton, 0.5 * (below + above))
            done = converged | ~law.feasible
            delta = step
            if np.all(done):
                break
    gap_lower, gap_upper = law.gaps(*law.distances(delta, direction > 0))
    bad = ~law.feasible[:, None]
    u = np.where(law.feasible, end + direction * delta, np.nan)
    return u, np.where(bad, np.nan, gap_lower), np.where(bad, np.nan, gap_upper)


class _AffineLaw:
    """The pieces of :func:`affine_barrier_control` at ``m`` points: each limit's interval of
    ``u`` (ends ``L_k < U_k``), their intersection ``(low, high)``, and ``phi'`` from the
    distances to the ends."""

    def __init__(self, r, g, a, c, lower, upper, eps):
        # a limit that does not depend on u (a = 0, not met in practice) constrains nothing
        a = np.where(a == 0.0, np.finfo(float).tiny, a)
        self.r, self.g, self.a, self.eps = r, g, a, eps
        with np.errstate(invalid="ignore", over="ignore"):
            at_upper, at_lower = (upper - c) / a, (lower - c) / a
        self.rising = a > 0
        self.end_high = np.where(self.rising, at_upper, at_lower)  # U_k
        self.end_low = np.where(self.rising, at_lower, at_upper)  # L_k
        self.high, self.low = np.min(self.end_high, axis=1), np.max(self.end_low, axis=1)
        self.feasible = self.low < self.high

    def gaps(self, d_high, d_low):
        """``s - lower``, ``upper - s`` from the distances (>= 0) to each limit's ends in u."""
        size = np.abs(self.a)
        return (
            np.where(self.rising, d_low, d_high) * size,
            np.where(self.rising, d_high, d_low) * size,
        )

    def derivative(self, d_high, d_low):
        """The barrier's ``phi'`` and ``phi''`` terms from the distances to the ends."""
        slope, curvature = log_barrier_derivatives(*self.gaps(d_high, d_low))
        a = self.a
        return self.eps * np.sum(a * slope, axis=1), self.eps * np.sum(a * a * curvature, axis=1)

    def phi_prime(self, v):
        with np.errstate(invalid="ignore"):
            barrier, _ = self.derivative(self.end_high - v[:, None], v[:, None] - self.end_low)
        return self.r * v + self.g + barrier

    def bracket(self):
        """``(end, direction, reach)``: the root is ``end + direction * delta``, ``delta`` in
        ``(0, reach]``, from the end of the interval nearer to it (phi' at a point inside
        tells which); an unbounded side is stepped away from until phi' brackets."""
        low, high, feasible = self.low, self.high, self.feasible
        both = np.isfinite(low) & np.isfinite(high)
        span = np.where(both, high - low, 1.0 + np.abs(np.where(np.isfinite(low), low, high)))
        ref = np.where(both, 0.5 * (low + high), np.where(np.isfinite(low), low, high))
        ref = np.where(feasible, ref, 0.0)
        away = np.where(np.isfinite(low), 1.0, -1.0)
        ref = np.where(both, ref, ref + away * span)
        for _ in range(_MAX_ITERATIONS):
            wrong = ~both & feasible & (self.phi_prime(ref) * away < 0)
            if not np.any(wrong):
                break
            span = np.where(wrong, 2.0 * span, span)
            ref = np.where(wrong, ref + away * span, ref)
        from_low = self.phi_prime(ref) > 0
        end = np.where(from_low, low, high)
        return end, np.where(from_low, 1.0, -1.0), np.abs(ref - end)

    def distances(self, delta, from_low):
        """Each limit's distances to its ends in u at ``end + direction * delta``, formed
        without cancellation (np.where evaluates both sides: the unused one may be inf - inf)."""
        low, high = self.low[:, None], self.high[:, None]
        d, up = delta[:, None], from_low[:, None]
        with np.errstate(invalid="ignore"):
            d_high = np.where(up, (self.end_high - low) - d, (self.end_high - high) + d)
            d_low = np.where(up, (low - self.end_low) + d, (high - self.end_low) - d)
        return d_high, d_low

    def scaled_residual(self, delta, end, direction):
        """``K(delta) = delta * sigma phi'`` (> 0 near the end, <= 0 at ``reach``), its
        derivative in ``delta``, and the round-off of ``K`` (a few units in the last place of
        its largest term)."""
        barrier, curvature = self.derivative(*self.distances(delta, direction > 0))
        v = end + direction * delta
        value = -direction * (self.r * v + self.g + barrier)  # sigma phi', > 0 near the end
        largest = np.maximum(np.abs(self.r * v), np.maximum(np.abs(self.g), np.abs(barrier)))
        noise = 8.0 * np.finfo(float).eps * delta * largest
        return delta * value, value - delta * (self.r + curvature), noise


def extended_inverse_penalty(
    margin: ArrayLike, eps: float, knee: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """:func:`inverse_penalty` for ``G >= knee``, continued below ``knee`` by its quadratic
    Taylor polynomial there (an extended interior penalty: twice continuously differentiable
    and convex, finite for every ``G``).

    A continuation step's warm start, and Newton's iterates, may leave the limit; the pure
    interior penalty is undefined there and the step fails for no fault of the problem. With
    ``knee`` well below the margin the extremal keeps at ``eps`` (``~ eps^(1/3)`` on a boundary
    arc, docs/solver.md), the converged extremal never uses the extension: the caller checks
    that it ends inside the limit.
    """
    G = np.asarray(margin, dtype=float)
    knee = float(knee)
    if not knee > 0:
        raise ValueError(f"`knee` must be > 0, but is {knee}.")
    P, dP, d2P = inverse_penalty(np.maximum(G, knee), eps)
    below = G < knee
    d = G - knee
    P = np.where(below, eps * (1.0 / knee - d / knee**2 + d * d / knee**3), P)
    dP = np.where(below, eps * (-1.0 / knee**2 + 2.0 * d / knee**3), dP)
    d2P = np.where(below, 2.0 * eps / knee**3, d2P)
    return P, dP, d2P
