"""The pieces the vector barrier law (:mod:`flexbvp.solvers.affine_barrier`) and its start
(:mod:`flexbvp.solvers.affine_barrier_start`) share: the limits' sides as slacks, and the algebra
of stacks of small matrices with the points last."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np

__all__: list[str] = []  # internal to the barrier law

_EPS = np.finfo(float).eps
# the first trial step of a line search stops this fraction of the way to the boundary
_TO_BOUNDARY = 0.99
# a side is a coordinate when its slack is below this fraction of the terms it is the sum of
# (``tightness``): formed from u, such a slack loses digits to cancellation; the slack of any
# other side as a coordinate would cost u its digits instead (u = M (z - e), z close to e)
_TIGHT = 0.1


class AffineLimits(NamedTuple):
    """The limits ``lower_k < a_k^T u + c_k < upper_k``: a (K, nu, m), c (K, m), lower and
    upper (K,)."""

    a: np.ndarray
    c: np.ndarray
    lower: np.ndarray
    upper: np.ndarray

    def at(self, points) -> AffineLimits:
        return AffineLimits(self.a[..., points], self.c[:, points], self.lower, self.upper)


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


def _loose(sides, u):
    """Whether every side at ``u`` is strictly kept and not tight (:meth:`_Sides.tightness`
    at least :data:`_TIGHT`): no side need be a coordinate there."""
    return np.all(sides.tightness(u, sides.slack(u)) >= _TIGHT, axis=0)
