"""The four-stage Lobatto IIIA collocation equations on one mesh (``collocation6``).

The method's coefficients, the collocation residuals, Newton's condensed system and its
solution, the piecewise quartic and its residual, and the problem in the scaled variables:
:mod:`flexbvp.solvers.lobatto` (whose docstring describes the method) adapts the mesh and
runs Newton on these.
"""

from __future__ import annotations

import time

import numpy as np
from numpy.polynomial import polynomial as P
from scipy.interpolate import PPoly
from scipy.linalg import lapack
from scipy.sparse import csr_matrix
from scipy.sparse.linalg import splu

__all__ = ["A", "C", "RESIDUAL_CONSTANT", "Mesh", "ScaledProblem", "TimeUp"]

# ---- the method's coefficients -------------------------------------------------------------

_ROOT5 = np.sqrt(5.0)
#: The collocation (Lobatto) points on [0, 1].
C = np.array([0.0, (5.0 - _ROOT5) / 10.0, (5.0 + _ROOT5) / 10.0, 1.0])


def _lagrange_basis(points):
    """Coefficients (low to high) of the Lagrange polynomials of ``points``."""
    basis = []
    for k, ck in enumerate(points):
        others = np.delete(points, k)
        poly = P.polyfromroots(others)
        basis.append(poly / P.polyval(ck, poly))
    return np.array(basis)


#: L[k]: the Lagrange polynomial of stage k (coefficients low to high, degree 3).
_L = _lagrange_basis(C)
#: Q[k]: its integral from 0 (degree 4, Q[k](0) = 0): u(s) = y_i + h sum_k Q_k(s) F_k.
_Q = np.array([P.polyint(row) for row in _L])
#: Lobatto IIIA: A[j, k] = Q_k(c_j); row 3 holds the weights b = (1, 5, 5, 1) / 12.
A = np.array([[P.polyval(cj, _Q[k]) for k in range(4)] for cj in C])

# The residual's rms over an interval: six-point Lobatto rule on [0, 1], interior points only
# (the residual is zero at the end points, which are collocation points).
_S7 = np.sqrt(7.0)
_INNER = np.sqrt(1.0 / 3.0 - 2.0 * _S7 / 21.0)
_OUTER = np.sqrt(1.0 / 3.0 + 2.0 * _S7 / 21.0)
_RULE_POINTS = 0.5 + 0.5 * np.array([-_OUTER, -_INNER, _INNER, _OUTER])
_RULE_WEIGHTS = 0.5 * np.array([14 - _S7, 14 + _S7, 14 + _S7, 14 - _S7]) / 30.0
_RULE_L = np.array([[P.polyval(s, _L[k]) for k in range(4)] for s in _RULE_POINTS])
_RULE_Q = np.array([[P.polyval(s, _Q[k]) for k in range(4)] for s in _RULE_POINTS])

#: The leading term of the residual is ``-h^4 y^(5) w(s) / 4!`` with ``w(s) = prod (s - c_k)``
#: (the interpolation error of ``y'`` at the four points); its rms over [0, 1] per unit
#: ``h^4 |y^(5)|`` is this constant (the six-point rule integrates ``w^2``, of degree 8, exactly).
_W = P.polyfromroots(C)
RESIDUAL_CONSTANT = float(np.sqrt(np.sum(_RULE_WEIGHTS * P.polyval(_RULE_POINTS, _W) ** 2)) / 24.0)


class TimeUp(Exception):
    """Raised from inside ``fun`` when the time limit has passed."""


# ---- the discretisation on one mesh --------------------------------------------------------


class Mesh:
    """The collocation equations on one mesh, in the scaled variables.

    Unknowns: ``Y`` (n, m) at the nodes, ``Z`` (n, m - 1, 2) the interior stages, ``q`` the
    parameters (shape (k,)).
    """

    def __init__(self, t, problem):
        self.t = t
        self.h = np.diff(t)
        self.m = t.size
        self.problem = problem
        self.tz = (t[:-1, None] + C[None, 1:3] * self.h[:, None]).ravel()

    # -- residuals ---------------------------------------------------------------------------

    def stage_values(self, Y, Z, q):
        """``F`` (n, m - 1, 4): ``fun`` at the four stages of every interval."""
        fun, n, m = self.problem.fun, Y.shape[0], self.m
        Fn = fun(self.t, Y, q)
        Fz = fun(self.tz, Z.reshape(n, -1), q).reshape(n, m - 1, 2)
        return np.stack([Fn[:, :-1], Fz[..., 0], Fz[..., 1], Fn[:, 1:]], axis=-1), Fn

    def residuals(self, Y, Z, q):
        """The stage defects ``R_int`` (n, m - 1, 2), the end defects ``R_end`` (n, m - 1),
        the boundary residuals ``g`` and the stage derivatives ``F``."""
        F, Fn = self.stage_values(Y, Z, q)
        hF = F * self.h[None, :, None]
        R_int = Z - Y[:, :-1, None] - np.einsum("nik,jk->nij", hF, A[1:3])
        R_end = Y[:, 1:] - Y[:, :-1] - hF @ A[3]
        g = self.problem.bc(Y[:, 0], Y[:, -1], q)
        return R_int, R_end, g, F, Fn

    def defects(self, R_int, R_end, g, F):
        """The largest stage defect relative to ``h (1 + |F|)``, and the largest boundary
        residual (infinite when not finite)."""
        unit = self.h[None, :] * (1.0 + np.max(np.abs(F), axis=-1))
        stages = max(np.max(np.abs(R_end) / unit), np.max(np.abs(R_int) / unit[..., None]))
        boundary = np.max(np.abs(g)) if g.size else 0.0
        return tuple(float(v) if np.isfinite(v) else np.inf for v in (stages, boundary))

    # -- Newton's linear system --------------------------------------------------------------

    def factorise(self, Y, Z, q):
        """Build and factorise the condensed Jacobian at ``(Y, Z, q)`` (module docstring)."""
        pr = self.problem
        n, m, k, h = Y.shape[0], self.m, pr.k, self.h
        eye = np.eye(n)
        Jn, Pn = pr.fun_jac(self.t, Y, q)
        Jz, Pz = pr.fun_jac(self.tz, Z.reshape(n, -1), q)
        Jn = np.moveaxis(Jn, -1, 0)  # (m, n, n)
        Jz = np.moveaxis(Jz, -1, 0).reshape(m - 1, 2, n, n)
        hh = h[:, None, None]
        # the stage equations' block in the interior stages, and its inverse
        K = np.empty((m - 1, 2 * n, 2 * n))
        for j in range(2):
            for s in range(2):
                K[:, j * n : (j + 1) * n, s * n : (s + 1) * n] = (eye if j == s else 0.0) - hh * A[
                    j + 1, s + 1
                ] * Jz[:, s]
        Kinv = np.linalg.inv(K)
        del K
        # ... in the node values at either end, and in p
        B = np.concatenate([-eye - hh * A[j + 1, 0] * Jn[:-1] for j in range(2)], axis=1)
        XB = Kinv @ B
        del B
        Cm = np.concatenate([-hh * A[j + 1, 3] * Jn[1:] for j in range(2)], axis=1)
        XC = Kinv @ Cm
        del Cm
        D = np.concatenate([-hh * A[3, s + 1] * Jz[:, s] for s in range(2)], axis=2)
        G = -eye - hh * A[3, 0] * Jn[:-1] - D @ XB
        H = eye - hh * A[3, 3] * Jn[1:] - D @ XC
        XP = Pp = None
        if k:
            Pn = np.moveaxis(Pn, -1, 0)  # (m, n, k)
            Pz = np.moveaxis(Pz, -1, 0).reshape(m - 1, 2, n, k)
            Fp = [Pn[:-1], Pz[:, 0], Pz[:, 1], Pn[1:]]
            Pint = np.concatenate(
                [-hh * sum(A[j + 1, s] * Fp[s] for s in range(4)) for j in range(2)], axis=1
            )
            XP = Kinv @ Pint
            Pp = -hh * sum(A[3, s] * Fp[s] for s in range(4)) - D @ XP
        dya, dyb, dp = pr.bc_jac(Y[:, 0], Y[:, -1], q)
        self.Kinv, self.XB, self.XC, self.XP, self.D = Kinv, XB, XC, XP, D
        ends = None if k else separated_ends(dya, dyb)
        if ends is None:
            matrix = _global_matrix(G, H, Pp, (dya, dyb, dp))
            del G, H, Pp
            self.lu = splu(matrix)
        else:
            self.lu = BandedLU(G, H, dya, dyb, ends)

    def step(self, R_int, R_end, g):
        """Newton's correction ``(dY, dZ, dq)`` for the residuals, by the last factorisation."""
        n, m = R_end.shape[0], self.m
        r_int = R_int.transpose(1, 2, 0).reshape(m - 1, 2 * n, 1)
        KR = self.Kinv @ r_int  # (m - 1, 2n, 1)
        r = R_end.T - (self.D @ KR)[..., 0]
        rhs = np.concatenate([r.ravel(), g])
        x = -self.lu.solve(rhs)
        dY = x[: m * n].reshape(m, n)
        dq = x[m * n :]
        dZ = -(
            KR[..., 0] + (self.XB @ dY[:-1, :, None])[..., 0] + (self.XC @ dY[1:, :, None])[..., 0]
        )
        if self.XP is not None:
            dZ -= self.XP @ dq
        dZ = dZ.reshape(m - 1, 2, n).transpose(2, 0, 1)
        return dY.T, dZ, dq

    def release(self):
        for name in ("Kinv", "XB", "XC", "XP", "D", "lu"):
            setattr(self, name, None)

    # -- the interpolant and its residual ----------------------------------------------------

    def interpolant(self, Y, F):
        """The piecewise quartic ``u`` (PPoly, values of shape (n,)), from the node values and
        ``F``."""
        h = self.h
        coef = np.empty((5, self.m - 1, Y.shape[0]))
        for d in range(1, 5):
            coef[4 - d] = ((F @ _Q[:, d]) * h[None, :] ** (1 - d)).T
        coef[4] = Y[:, :-1].T
        # Newton leaves an end defect (a fraction of tol); the s^4 term takes it up so that
        # u is continuous and interpolates the node values exactly
        defect = Y[:, 1:] - Y[:, :-1] - (F @ A[3]) * h[None, :]
        coef[0] += (defect / h[None, :] ** 4).T
        return PPoly.construct_fast(coef, self.t, True, 1)

    def rms_residuals(self, Y, F, q):
        """Each interval's rms relative residual (module docstring)."""
        n, m, h = Y.shape[0], self.m, self.h
        ts = (self.t[:-1, None] + _RULE_POINTS[None, :] * h[:, None]).ravel()
        us = Y[:, :-1, None] + h[None, :, None] * (F @ _RULE_Q.T)
        dus = F @ _RULE_L.T
        fs = self.problem.fun(ts, us.reshape(n, -1), q).reshape(n, m - 1, 4)
        r = (dus - fs) / (1.0 + np.abs(fs))
        return np.sqrt(np.sum(r**2, axis=0) @ _RULE_WEIGHTS)


def separated_ends(dya, dyb):
    """The boundary rows at ``a`` and at ``b`` (index arrays) when every boundary condition
    involves one end only and there are no parameters; None otherwise."""
    at_a = ~np.any(dyb != 0.0, axis=1)
    at_b = ~np.any(dya != 0.0, axis=1)
    if np.any(at_a & at_b) or not np.all(at_a | at_b):
        return None
    return np.flatnonzero(at_a), np.flatnonzero(at_b)


class BandedLU:
    """The condensed system with separated boundary conditions as a band matrix, factorised
    by LAPACK's banded LU with partial pivoting (``dgbtrf``).

    With the equations ordered as the conditions at ``a``, the intervals' block rows
    ``[G_i H_i]`` in turn, then the conditions at ``b``, and the unknowns node by node, every
    entry lies within ``n_a + n - 1`` below and ``2 n - 1 - n_a`` above the diagonal
    (``n_a`` conditions at ``a``). The band holds ``(3 n + n_a - 1) m n`` values and the factors
    fill nothing outside it: the memory is known before it is taken, where SuperLU reserves
    room for its factors by an estimate twenty times their size (docs/solver.md, "Memory").
    ``solve`` takes the right-hand side in :func:`_global_matrix`'s row order (intervals, then
    every boundary condition in ``bc``'s order), as ``splu``'s does.
    """

    def __init__(self, G, H, dya, dyb, ends):
        rows_a, rows_b = ends
        m, n = G.shape[0] + 1, G.shape[1]
        na = rows_a.size
        kl, ku = na + n - 1, 2 * n - 1 - na
        size = m * n
        # column-major, LAPACK's order: dgbtrf would otherwise copy it into that order first
        band = np.zeros((2 * kl + ku + 1, size), order="F")
        # entry (row, col) of the matrix is band[kl + ku + row - col, col]
        i = np.arange(m - 1)[:, None, None]
        a = np.arange(n)[None, :, None]
        c = np.arange(2 * n)[None, None, :]
        rows = na + i * n + a
        cols = i * n + c
        band[kl + ku + rows - cols, cols] = np.concatenate([G, H], axis=2)
        del rows, cols
        a_rows = np.arange(na)[:, None]
        a_cols = np.arange(n)[None, :]
        band[kl + ku + a_rows - a_cols, a_cols] = dya[rows_a]
        b_rows = na + (m - 1) * n + np.arange(rows_b.size)[:, None]
        b_cols = (m - 1) * n + np.arange(n)[None, :]
        band[kl + ku + b_rows - b_cols, b_cols] = dyb[rows_b]
        self.lu, self.pivots, info = lapack.dgbtrf(band, kl, ku, overwrite_ab=True)
        if info > 0:
            raise np.linalg.LinAlgError("singular matrix in the banded factorisation")
        self.kl, self.ku, self.rows_a, self.rows_b, self.intervals = kl, ku, rows_a, rows_b, m - 1
        self.n = n

    def solve(self, rhs):
        split = self.intervals * self.n
        interval, g = rhs[:split], rhs[split:]
        ordered = np.concatenate([g[self.rows_a], interval, g[self.rows_b]])
        x, info = lapack.dgbtrs(self.lu, self.kl, self.ku, ordered, self.pivots)
        if info != 0:
            raise np.linalg.LinAlgError(f"dgbtrs: argument {-info} is not valid")
        return x


def _global_matrix(G, H, Pp, bc_blocks):
    """The condensed almost-block-diagonal matrix: per interval ``[G_i H_i | Pp_i]``, then
    the boundary conditions' rows, in CSR built row by row (every row of interval ``i`` holds
    the ``2n`` columns from ``i n`` and the ``k`` parameter columns: no sorting, no duplicates)."""
    dya, dyb, dp = bc_blocks
    m, n = G.shape[0] + 1, G.shape[1]
    k = 0 if Pp is None else Pp.shape[2]
    size = m * n + k
    # the intervals' rows: columns i n .. (i + 2) n - 1, then m n .. m n + k - 1
    interval_data = np.concatenate([G, H] + ([Pp] if k else []), axis=2).reshape(
        (m - 1) * n, 2 * n + k
    )
    first = np.repeat(np.arange(m - 1) * n, n)[:, None]
    interval_cols = np.concatenate(
        [first + np.arange(2 * n)[None, :], np.broadcast_to(m * n + np.arange(k), (first.size, k))],
        axis=1,
    )
    # the boundary conditions' rows: columns 0 .. n - 1, (m - 1) n .. m n - 1, the parameters
    bc_data = np.concatenate(
        [np.asarray(dya, float), np.asarray(dyb, float)] + ([np.asarray(dp, float)] if k else []),
        axis=1,
    )
    bc_cols = np.concatenate([np.arange(n), (m - 1) * n + np.arange(n), m * n + np.arange(k)])
    bc_cols = np.broadcast_to(bc_cols, bc_data.shape)
    data = np.concatenate([interval_data.ravel(), bc_data.ravel()])
    indices = np.concatenate([interval_cols.ravel(), bc_cols.ravel()])
    # every row, the boundary conditions' too, holds 2 n + k entries
    indptr = np.arange(size + 1) * (2 * n + k)
    # SuperLU factorises CSC; from CSR that is a transposition in linear time
    return csr_matrix((data, indices, indptr), shape=(size, size)).tocsc()


# ---- the problem in the scaled variables ---------------------------------------------------


class ScaledProblem:
    """``bvp`` in ``yhat = y / s`` (boundary rows divided by ``r``), with ``p`` as an argument
    that is an empty array when there are none; counts the points evaluated and watches the
    deadline (module docstring of :mod:`flexbvp.solvers.collocation`)."""

    def __init__(self, bvp, s, r, k, deadline):
        self.bvp, self.s, self.r, self.k, self.deadline = bvp, s, r, k, deadline
        self.s_col = s[:, None]
        self.nfev = self.njev = 0

    def _args(self, q):
        return (q,) if self.k else ()

    def fun(self, x, yh, q):
        if self.deadline is not None and time.perf_counter() > self.deadline:
            raise TimeUp
        self.nfev += x.size
        return np.asarray(self.bvp.fun(x, self.s_col * yh, *self._args(q)), float) / self.s_col

    def bc(self, ya, yb, q):
        return np.asarray(self.bvp.bc(self.s * ya, self.s * yb, *self._args(q)), float) / self.r

    def fun_jac(self, x, yh, q):
        """``(df_dy, df_dp)``: shapes (n, n, M) and (n, k, M) (None without parameters)."""
        if self.bvp.fun_jac is None:
            return self._fun_jac_by_differences(x, yh, q)
        self.njev += x.size
        out = self.bvp.fun_jac(x, self.s_col * yh, *self._args(q))
        df_dy, df_dp = out if self.k else (out, None)
        factor = (self.s[None, :] / self.s[:, None])[:, :, None]
        df_dy = np.asarray(df_dy, float) * factor
        if self.k:
            df_dp = (
                np.asarray(df_dp, float).reshape(yh.shape[0], self.k, -1) / self.s_col[:, :, None]
            )
        return df_dy, df_dp

    def _fun_jac_by_differences(self, x, yh, q):
        f0 = self.fun(x, yh, q)
        n, M = yh.shape
        df_dy = np.empty((n, n, M))
        for j in range(n):
            step = np.sqrt(np.finfo(float).eps) * (1.0 + np.abs(yh[j]))
            moved = yh.copy()
            moved[j] += step
            df_dy[:, j] = (self.fun(x, moved, q) - f0) / step
        df_dp = None
        if self.k:
            df_dp = np.empty((n, self.k, M))
            for j in range(self.k):
                step = np.sqrt(np.finfo(float).eps) * (1.0 + abs(q[j]))
                moved = q.copy()
                moved[j] += step
                df_dp[:, j] = (self.fun(x, yh, moved) - f0) / step
        return df_dy, df_dp

    def bc_jac(self, ya, yb, q):
        """``(dbc_dya, dbc_dyb, dbc_dp)``, shapes (n + k, n) twice and (n + k, k)."""
        n, k = ya.size, self.k
        if self.bvp.bc_jac is None:
            g0 = self.bc(ya, yb, q)
            columns = []
            for which in range(2 * n + k):
                step = np.sqrt(np.finfo(float).eps)
                a, b, p = ya.copy(), yb.copy(), q.copy()
                target = a if which < n else b if which < 2 * n else p
                index = which % n if which < 2 * n else which - 2 * n
                step *= 1.0 + abs(target[index])
                target[index] += step
                columns.append((self.bc(a, b, p) - g0) / step)
            J = np.array(columns).T
            return J[:, :n], J[:, n : 2 * n], J[:, 2 * n :]
        out = self.bvp.bc_jac(self.s * ya, self.s * yb, *self._args(q))
        factor = self.s[None, :] / self.r[:, None]
        dya, dyb = np.asarray(out[0], float) * factor, np.asarray(out[1], float) * factor
        dp = np.asarray(out[2], float).reshape(n + k, k) if k else np.zeros((n, 0))
        return dya, dyb, dp
