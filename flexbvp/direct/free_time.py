"""The direct transcription with a free final time: ``tf`` an unknown of the NLP.

On the scaled time ``tau = t / tf`` in ``[0, 1]`` (mesh ``tau_0 = 0 < ... < tau_K = 1``, steps
``h_k``, trapezoid weights ``c_k`` summing to 1) the problem

    minimise    w tf + int_0^tf L(x, u) dt,     L = x^T Q x + u^T R u
    subject to  x' = f(x, u),  x(0) = x0,  x_i(tf) = value_i,  g(x, u) <= 0,  a <= tf <= b

is transcribed as :mod:`flexbvp.direct.transcription` does at a fixed ``tf``, with the physical
step ``tf h_k``. The problem must be autonomous (a tip path in ``s``,
:mod:`flexbvp.ocp.timing`): ``f`` is evaluated at ``t = tf tau`` with no derivative in ``t``.

**The unknowns**, node after node: ``sigma_k`` and ``v_k = sigma_k w_k``, ``w_k = [x_k; u_k]``,
``sigma_k^2 = tf`` (the equalities ``sigma_(k+1) = sigma_k`` make every copy the same). Why:

- the cost stays a quadratic with a constant Hessian, as the SQP and the interior point
  (:mod:`flexbvp.direct.interior_point`) take it:
  ``sum_k c_k (v_k^T blkdiag(Q, R) v_k + w sigma_k^2) = w tf + sum_k tf c_k L(w_k)``, the
  trapezoid rule of the cost on the physical mesh; its Gauss-Newton steps and convergence test
  are those of the fixed final time;
- ``tf`` couples every node, and one unknown in every defect would fill the band of the KKT
  matrix. A copy of it per node, each defect touching the copies of its own two nodes, keeps
  the band (one more row and column per node): the same elimination as a bordered solve
  (the Schur complement on the one extra unknown), done by the band LU of
  :func:`flexbvp.direct.sqp.sqp` without a dense row or column.

**The constraints** are the physical ones in ``w_k = v_k / sigma_k``:

    x_0 - x0 = 0,
    x_(k+1) - x_k - h_k/2 (sigma_k^2 f_k + sigma_(k+1)^2 f_(k+1)) = 0,   sigma_(k+1) - sigma_k = 0,
    x_K[i] - value_i = 0,

each term of a defect in the unknowns of one node, so that the constraint curvature is block
diagonal. At a solution every ``sigma_k^2`` is ``tf`` and these are the fixed-time
transcription's constraints at that ``tf``, in other variables: the multipliers are the same
functions of the solution (stationarity in ``w_k`` is stationarity in ``v_k`` at fixed
``sigma_k``), so the costate estimates, the limits' multipliers and the indirect method's guess
are those of :class:`flexbvp.direct.transcription.DirectSolution` on the physical mesh at the
optimal ``tf`` (its result is one). The transversality ``H(tf) + w = 0`` is the stationarity in
``sigma``: the estimates satisfy it to the discretisation's order.

**Derivatives**, exact: for a term ``psi(w, sigma)`` of one node and ``w = v / sigma``,

    d/dv = psi_w / sigma,          d/dsigma = psi_sigma - psi_w w / sigma,

and the second derivatives by the chain rule once more (:func:`_chain_hessian`), from the
dynamics' exact ``f_x, f_u`` and curvature (:mod:`flexbvp.direct.dynamics`) and the limits'
(:class:`flexbvp.direct.inequalities.TranscribedLimits`, evaluated on the physical unknowns).

**The range** ``a <= tf <= b``: ``(a - sigma_k^2) / a <= 0`` and ``(sigma_k^2 - b) / b <= 0``
at every node, weighted by its share ``c_k``, after the limits' rows. The NLP is solved by the
interior point (with or without limits) from a start in physical units at a guess of ``tf``.
"""

from __future__ import annotations

import copy
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from .dynamics import DirectProblem, dynamics_and_jacobians, weighted_curvature
from .inequalities import TranscribedLimits
from .interior_point import interior_point
from .transcription import DirectSolution, Transcription, trapezoid_weights

__all__ = ["FreeTimeDirectSolution", "FreeTimeTranscription", "solve_direct_free_time"]


def at_final_time(problem: DirectProblem, t_final: float) -> DirectProblem:
    """A shallow copy of ``problem`` with ``t_final`` set (the problem is autonomous: nothing
    else changes)."""
    other = problem.at() if hasattr(problem, "at") else copy.copy(problem)
    other.t_final = float(t_final)
    return other


def _chain_gradient(psi_w: np.ndarray, psi_s: np.ndarray, w: np.ndarray, sigma: np.ndarray):
    """The derivatives of node terms ``psi(w, sigma)`` in ``(v, sigma)``, ``w = v / sigma``.

    ``psi_w`` shape (m, r, W) and ``psi_s`` (m, r) for ``r`` terms per node; returns shapes
    (m, r, W) and (m, r)."""
    d_v = psi_w / sigma[:, None, None]
    d_s = psi_s - np.einsum("mrw,mw->mr", psi_w, w) / sigma[:, None]
    return d_v, d_s


def _chain_hessian(psi_w, psi_s, psi_ww, psi_ws, psi_ss, w, sigma) -> np.ndarray:
    """The Hessian of a node's scalar term ``psi(w, sigma)`` in ``(v, sigma)``, ``w = v /
    sigma``: shapes ``psi_w, psi_ws`` (m, W), ``psi_s, psi_ss`` (m,), ``psi_ww`` (m, W, W);
    returns (m, W + 1, W + 1), ``sigma`` last."""
    m, W = w.shape
    s = sigma[:, None]
    ww_w = np.einsum("mab,mb->ma", psi_ww, w)
    out = np.empty((m, W + 1, W + 1))
    out[:, :W, :W] = psi_ww / (s * s)[:, :, None]
    cross = -ww_w / s**2 - psi_w / s**2 + psi_ws / s
    out[:, :W, W] = cross
    out[:, W, :W] = cross
    out[:, W, W] = (
        np.einsum("ma,ma->m", w, ww_w) / sigma**2
        + 2.0 * np.einsum("ma,ma->m", psi_w, w) / sigma**2
        - 2.0 * np.einsum("ma,ma->m", psi_ws, w) / sigma
        + psi_ss
    )
    return out


class FreeTimeTranscription:
    """The NLP of the module docstring on the mesh ``tau`` for ``problem``, time weight
    ``weight``, at control weight ``R_scale R``.

    Parameters
    ----------
    problem : DirectProblem
        Autonomous; its ``t_final`` is not used.
    tau : ndarray, shape (m,)
        Increasing, from 0 to 1.
    weight : float
        ``w >= 0`` of the cost ``w tf + int L dt``.
    R_scale : float
    """

    def __init__(
        self, problem: DirectProblem, tau: np.ndarray, weight: float, R_scale: float = 1.0
    ) -> None:
        tau = np.asarray(tau, dtype=float)
        if tau.ndim != 1 or tau.size < 2 or np.any(np.diff(tau) <= 0):
            raise ValueError("tau is expected to be an increasing mesh of at least 2 nodes")
        if abs(tau[0]) > 1e-12 or abs(tau[-1] - 1.0) > 1e-12:
            raise ValueError(f"tau is expected to run from 0 to 1, got {tau[0]:g}..{tau[-1]:g}")
        if not (np.isfinite(weight) and weight >= 0):
            raise ValueError(f"weight is expected to be a finite number >= 0, got {weight}")
        self.problem = problem
        self.tau = tau
        self.h = np.diff(tau)
        self.weight = float(weight)
        self.R_scale = float(R_scale)
        self.Q = np.asarray(problem.Q, dtype=float)
        self.R = self.R_scale * np.asarray(problem.R, dtype=float)
        self.N, self.nu, self.m = self.Q.shape[0], self.R.shape[0], tau.size
        self.physical_width = self.N + self.nu
        self.width = self.physical_width + 1
        self.x0 = np.asarray(problem.x0, dtype=float)
        self.final = dict(problem.final)
        self.weights = trapezoid_weights(tau)
        self.hessian = self._cost_hessian()

    # layout ---------------------------------------------------------------------------------
    def pack(self, x: np.ndarray, u: np.ndarray, t_final: float) -> np.ndarray:
        """``z`` from the physical ``x`` (N, m), ``u`` (nu, m) and ``tf``."""
        sigma = np.sqrt(float(t_final))
        nodes = np.hstack([sigma * np.vstack([x, u]).T, np.full((self.m, 1), sigma)])
        return nodes.ravel()

    def nodes(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The physical ``w`` shape (m, N + nu) (node after node) and ``sigma`` shape (m,)."""
        v = z.reshape(self.m, self.width)
        sigma = v[:, -1]
        return v[:, :-1] / sigma[:, None], sigma

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray, float]:
        """The physical ``x`` (N, m), ``u`` (nu, m) and ``tf`` (``sigma_0^2``)."""
        w, sigma = self.nodes(z)
        return w[:, : self.N].T.copy(), w[:, self.N :].T.copy(), float(sigma[0] ** 2)

    def physical_times(self, z: np.ndarray) -> np.ndarray:
        return self.tau * float(z[self.width - 1] ** 2)

    # cost -----------------------------------------------------------------------------------
    def _cost_hessian(self) -> sp.csc_matrix:
        N, nu = self.N, self.nu
        block = np.zeros((self.width, self.width))
        block[:N, :N] = 2.0 * self.Q
        block[N : N + nu, N : N + nu] = 2.0 * self.R
        block[-1, -1] = 2.0 * self.weight
        return sp.block_diag([c * block for c in self.weights], format="csc")

    def cost(self, z: np.ndarray) -> float:
        """``w tf + sum_k tf c_k L(w_k)`` (when the copies of ``sigma`` agree)."""
        return float(0.5 * z @ (self.hessian @ z))

    # constraints ----------------------------------------------------------------------------
    @property
    def num_constraints(self) -> int:
        return self.N + (self.N + 1) * (self.m - 1) + len(self.final)

    def _values_from(self, w, sigma, f) -> np.ndarray:
        x = w[:, : self.N].T
        rate = f * sigma**2
        defects = x[:, 1:] - x[:, :-1] - 0.5 * self.h * (rate[:, :-1] + rate[:, 1:])
        links = np.diff(sigma)
        per_interval = np.vstack([defects, links[None, :]]).T.ravel()
        end = np.array([x[i, -1] - v for i, v in self.final.items()])
        return np.concatenate([x[:, 0] - self.x0, per_interval, end])

    def constraint_values(self, z: np.ndarray) -> np.ndarray:
        """The constraints (initial state; per interval its defect and link; final states)."""
        w, sigma = self.nodes(z)
        x, u = w[:, : self.N].T, w[:, self.N :].T
        f = self.problem.state_derivative(self.physical_times(z), x, u)
        return self._values_from(w, sigma, f)

    def constraints(self, z: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """Values and the sparse Jacobian, shape (mc, m (N + nu + 1))."""
        w, sigma = self.nodes(z)
        N, W, m, K = self.N, self.physical_width, self.m, self.m - 1
        x, u = w[:, :N].T, w[:, N:].T
        f, f_x, f_u = dynamics_and_jacobians(self.problem, self.physical_times(z), x, u)
        df = np.concatenate([f_x, f_u], axis=2)  # (m, N, W)
        eye = np.zeros((N, W))
        eye[:, :N] = np.eye(N)
        half_h = 0.5 * self.h[:, None, None]
        s2 = (sigma**2)[:, None, None]
        # the defect's terms of node k (left) and node k + 1 (right), in w and in sigma
        left_w = -eye[None] - half_h * s2[:-1] * df[:-1]
        right_w = eye[None] - half_h * s2[1:] * df[1:]
        left_s = -self.h[:, None] * sigma[:-1, None] * f[:, :-1].T
        right_s = -self.h[:, None] * sigma[1:, None] * f[:, 1:].T
        left_v, left_s = _chain_gradient(left_w, left_s, w[:-1], sigma[:-1])
        right_v, right_s = _chain_gradient(right_w, right_s, w[1:], sigma[1:])
        init_v, _ = _chain_gradient(
            np.broadcast_to(eye, (1, N, W)), np.zeros((1, N)), w[:1], sigma[:1]
        )
        width = self.width
        blocks_rows, blocks_cols, blocks_data = [], [], []

        def add(rows, cols, data):
            rows, cols, data = np.broadcast_arrays(rows, cols, data)
            blocks_rows.append(rows.ravel())
            blocks_cols.append(cols.ravel())
            blocks_data.append(data.ravel())

        first = N + (N + 1) * np.arange(K)  # the first row of each interval
        defect_rows = first[:, None, None] + np.arange(N)[None, :, None]
        node_cols = (width * np.arange(K))[:, None, None] + np.arange(W)[None, None, :]
        add(defect_rows, node_cols, left_v)
        add(defect_rows, node_cols + width, right_v)
        sigma_col = (width * np.arange(K) + W)[:, None]
        add(defect_rows[:, :, 0], sigma_col, left_s)
        add(defect_rows[:, :, 0], sigma_col + width, right_s)
        link_rows = first + N
        add(link_rows, width * np.arange(K) + W, -1.0)
        add(link_rows, width * np.arange(1, K + 1) + W, 1.0)
        add(np.arange(N)[:, None], np.arange(W)[None, :], init_v[0])
        add(np.arange(N), W, -x[:, 0] / sigma[0])
        final_rows = N + (N + 1) * K + np.arange(len(self.final))
        indices = np.array(list(self.final), dtype=int)
        add(final_rows, width * K + indices, 1.0 / sigma[-1])
        add(final_rows, width * K + W, -x[indices, -1] / sigma[-1])
        A = sp.csr_matrix(
            (
                np.concatenate(blocks_data),
                (np.concatenate(blocks_rows), np.concatenate(blocks_cols)),
            ),
            shape=(self.num_constraints, m * width),
        )
        return self._values_from(w, sigma, f), A

    def split_multipliers(self, multipliers: np.ndarray):
        """``(mu_0 (N,), nu (N, K), links (K,), mu_f)`` from the constraints' multipliers."""
        N, K = self.N, self.m - 1
        per_interval = multipliers[N : N + (N + 1) * K].reshape(K, N + 1)
        return (
            multipliers[:N],
            per_interval[:, :N].T,
            per_interval[:, N],
            multipliers[N + (N + 1) * K :],
        )

    def physical_multipliers(self, multipliers: np.ndarray) -> np.ndarray:
        """The multipliers in the fixed-time transcription's layout (without the links)."""
        mu_0, nu, _, mu_f = self.split_multipliers(multipliers)
        return np.concatenate([mu_0, nu.T.ravel(), mu_f])

    def curvature(self, z: np.ndarray, multipliers: np.ndarray) -> sp.csc_matrix:
        """``sum_i lambda_i c_i''`` in the unknowns: block diagonal (module docstring)."""
        w, sigma = self.nodes(z)
        N, W, m = self.N, self.physical_width, self.m
        x, u = w[:, :N].T, w[:, N:].T
        mu_0, nu, _, mu_f = self.split_multipliers(multipliers)
        # each node's term a^T x_j + omega_j^T sigma_j^2 f_j
        a = np.zeros((m, N))
        a[0] += mu_0
        a[1:] += nu.T
        a[:-1] -= nu.T
        for j, (i, _) in enumerate(self.final.items()):
            a[-1, i] += mu_f[j]
        omega = np.zeros((N, m))
        omega[:, :-1] -= 0.5 * self.h * nu
        omega[:, 1:] -= 0.5 * self.h * nu
        t = self.physical_times(z)
        f, f_x, f_u = dynamics_and_jacobians(self.problem, t, x, u)
        df = np.concatenate([f_x, f_u], axis=2)
        omega_df = np.einsum("nm,mnw->mw", omega, df)
        omega_f = np.einsum("nm,nm->m", omega, f)
        s = sigma[:, None]
        psi_w = np.zeros((m, W))
        psi_w[:, :N] = a
        psi_w += s**2 * omega_df
        hess_f = weighted_curvature(self.problem, t, x, u, omega)
        blocks = _chain_hessian(
            psi_w,
            2.0 * sigma * omega_f,
            (sigma**2)[:, None, None] * hess_f,
            2.0 * s * omega_df,
            2.0 * omega_f,
            w,
            sigma,
        )
        return sp.block_diag(list(blocks), format="csc")

    # the KKT's band -------------------------------------------------------------------------
    def kkt_order(self) -> np.ndarray:
        """The KKT unknowns node after node (as :meth:`Transcription.kkt_order`): the initial
        constraints, then each node's unknowns and its interval's rows, then the final ones."""
        N, width, m = self.N, self.width, self.m
        nz = m * width
        node = np.arange(width)[None, :] + width * np.arange(m)[:, None]
        rows = nz + N + np.arange(N + 1)[None, :] + (N + 1) * np.arange(m)[:, None]
        per_node = np.concatenate([node, rows], axis=1)
        per_node[-1, width:] = -1
        order = np.concatenate(
            [
                nz + np.arange(N),
                per_node.ravel(),
                nz + N + (N + 1) * (m - 1) + np.arange(len(self.final)),
            ]
        )
        return order[order >= 0]

    def variable_scale(self, z: np.ndarray) -> np.ndarray:
        """Per-variable magnitudes for the step test: ``max_k |z_k[j]|``, floored."""
        size = np.max(np.abs(z.reshape(self.m, self.width)), axis=0)
        floor = max(1e-12, 1e-8 * float(np.max(size)))
        return np.tile(np.maximum(size, floor), self.m)


class FreeTimeInequalities:
    """The limits at every node (:class:`TranscribedLimits` on the physical unknowns) and the
    range of ``tf``, as functions of the free-time unknowns (module docstring)."""

    def __init__(self, nlp: FreeTimeTranscription, items, t_range, t_guess: float) -> None:
        self.nlp = nlp
        guess_problem = at_final_time(nlp.problem, t_guess)
        self.physical = Transcription(guess_problem, t_guess * nlp.tau, nlp.R_scale)
        self.limits = TranscribedLimits(self.physical, items) if items else None
        self.t_range = None if t_range is None else tuple(float(v) for v in t_range)
        self.kept = self._varying_rows()
        self.count = int(np.count_nonzero(self.kept))
        # a bound on every copy of tf, weighted by its node's share: one copy alone would
        # carry the whole barrier curvature of an active bound, and its steps be noise
        self.range_rows = 0 if self.t_range is None else 2 * nlp.m

    def _varying_rows(self) -> np.ndarray:
        """Which of the limits' rows are kept: all but a state limit's at an end where the
        boundary conditions fix its quantity (``s_dot >= 0`` at a rest end: a row held at 0
        by an equality leaves the interior point no interior)."""
        if self.limits is None:
            return np.zeros(0, dtype=bool)
        nlp, limits = self.nlp, self.limits
        kept = np.ones((nlp.m, limits.count), dtype=bool)
        fixed_at_end = np.zeros(nlp.N, dtype=bool)
        fixed_at_end[list(nlp.final)] = True
        for j, row in enumerate(limits.rows):
            if row.item.row is None:
                continue
            kept[0, j] = False  # x_0 = x0
            support = np.flatnonzero(row.item.row)
            kept[-1, j] = not np.all(fixed_at_end[support])
        return kept.ravel()

    def full_limit_multipliers(self, y: np.ndarray) -> np.ndarray:
        """The kept rows' multipliers in the layout of :class:`TranscribedLimits` (zero on the
        rows left out)."""
        full = np.zeros(self.kept.size)
        full[self.kept] = y[: self.count]
        return full

    @property
    def num_inequalities(self) -> int:
        return self.count + self.range_rows

    def weights(self) -> np.ndarray:
        limits = np.zeros(0) if self.limits is None else self.limits.node_weights()[self.kept]
        shares = np.repeat(self.nlp.weights, 2) if self.t_range is not None else np.zeros(0)
        return np.concatenate([limits, shares])

    def _physical_z(self, z):
        w, sigma = self.nlp.nodes(z)
        return w, sigma, w.ravel()

    def _range_values(self, sigma: np.ndarray) -> np.ndarray:
        """``(a - sigma_k^2) / a`` and ``(sigma_k^2 - b) / b``, node after node."""
        if self.t_range is None:
            return np.zeros(0)
        low, high = self.t_range
        tf = sigma**2
        return np.column_stack([(low - tf) / low, (tf - high) / high]).ravel()

    def values(self, z: np.ndarray) -> np.ndarray:
        w, sigma, flat = self._physical_z(z)
        limits = np.zeros(0) if self.limits is None else self.limits.values(flat)[self.kept]
        return np.concatenate([limits, self._range_values(sigma)])

    def jacobian(self, z: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        nlp = self.nlp
        w, sigma, flat = self._physical_z(z)
        m, W, width = nlp.m, nlp.physical_width, nlp.width
        parts_values, parts = [], []
        if self.limits is not None:
            g, G = self.limits.jacobian(flat)
            g, G = g[self.kept], sp.coo_matrix(G.tocsr()[self.kept])
            node = G.col // W
            # d/dv = G / sigma, d/dsigma = -(G w) / sigma
            cols_v = node * width + G.col % W
            data_v = G.data / sigma[node]
            data_s = -G.data * flat[G.col] / sigma[node]
            rows = np.concatenate([G.row, G.row])
            cols = np.concatenate([cols_v, node * width + W])
            data = np.concatenate([data_v, data_s])
            parts.append(sp.csr_matrix((data, (rows, cols)), shape=(self.count, m * width)))
            parts_values.append(g)
        if self.t_range is not None:
            low, high = self.t_range
            d = 2.0 * np.outer(sigma, [-1.0 / low, 1.0 / high]).ravel()
            columns = np.repeat(np.arange(m) * width + W, 2)
            parts.append(sp.csr_matrix((d, (np.arange(2 * m), columns)), shape=(2 * m, m * width)))
            parts_values.append(self._range_values(sigma))
        return np.concatenate(parts_values), sp.vstack(parts, format="csr")

    def curvature(self, z: np.ndarray, multipliers: np.ndarray) -> sp.csc_matrix:
        nlp = self.nlp
        w, sigma, flat = self._physical_z(z)
        m, W, width = nlp.m, nlp.physical_width, nlp.width
        y = np.asarray(multipliers, dtype=float)
        blocks = np.zeros((m, width, width))
        if self.limits is not None:
            y_limits = self.full_limit_multipliers(y)
            _, G = self.limits.jacobian(flat)
            psi_w = (G.T @ y_limits).reshape(m, W)
            curv = sp.csr_matrix(self.limits.curvature(flat, y_limits))
            index = (np.arange(m) * W)[:, None, None]
            rows = np.broadcast_to(index + np.arange(W)[None, :, None], (m, W, W))
            cols = np.broadcast_to(index + np.arange(W)[None, None, :], (m, W, W))
            psi_ww = np.asarray(curv[rows.ravel(), cols.ravel()]).reshape(m, W, W)
            zeros = np.zeros(m)
            blocks += _chain_hessian(psi_w, zeros, psi_ww, np.zeros((m, W)), zeros, w, sigma)
        if self.t_range is not None:
            low, high = self.t_range
            y_range = y[self.count :].reshape(m, 2)
            blocks[:, W, W] += 2.0 * (y_range[:, 1] / high - y_range[:, 0] / low)
        return sp.block_diag(list(blocks), format="csc")


@dataclass
class FreeTimeDirectSolution(DirectSolution):
    """:class:`DirectSolution` of the free-final-time NLP, on the physical mesh ``t = tf tau``
    at the ``tf`` found; ``cost`` is ``w tf + int L dt`` (``cost_split["time"]`` the first
    term).

    Attributes (besides DirectSolution's)
    ----------
    t_final : float
    weight : float
    t_range : (float, float) or None
    range_multipliers : ndarray, shape (2,)
        The multipliers of ``tf >= a`` and ``tf <= b`` (summed over the copies of ``tf``; zero
        without a range).
    spread : float
        ``max_k |sigma_k^2 - tf|``: how well the copies of ``tf`` agree.
    """

    t_final: float = float("nan")
    weight: float = 0.0
    t_range: tuple | None = None
    range_multipliers: np.ndarray | None = None
    spread: float = 0.0


def solve_direct_free_time(
    problem: DirectProblem,
    tau: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    t_guess: float,
    *,
    weight: float,
    t_range: tuple[float, float] | None,
    limits=None,
    R_scale: float = 1.0,
    tol: float = 1e-8,
    constraint_tol: float = 1e-10,
    max_iterations: int = 500,
    hessian: str = "exact",
    barrier_target: float = 1e-10,
    barrier_scale: float | None = None,
    start: str = "given",
    progress: Callable[[str], None] | None = None,
) -> FreeTimeDirectSolution:
    """Solve the free-final-time transcription on the mesh ``tau`` (module docstring).

    Parameters
    ----------
    problem : DirectProblem
        Autonomous (e.g. ``planning.ocp`` of a tip path in ``s``).
    tau : ndarray, shape (m,)
        The mesh in scaled time, from 0 to 1.
    x : ndarray, shape (N, m)
    u : ndarray, shape (nu, m)
        The start at the nodes ``t_guess * tau`` (physical units); need not be feasible.
    t_guess : float
        The start's ``tf`` (s), inside ``t_range``.
    weight : float
        ``w`` of the cost ``w tf + int L dt``.
    t_range : (float, float) or None
        ``0 < a < b``: the bounds of ``tf``; None: unbounded (then ``w > 0`` is needed).
    limits : sequence of LimitItem, optional
        As for :func:`flexbvp.direct.transcription.solve_direct`.
    R_scale, tol, constraint_tol, max_iterations, hessian, barrier_target, start, progress
        As for :func:`~flexbvp.direct.transcription.solve_direct`.
    barrier_scale : float, optional
        The barrier's unit (:func:`~flexbvp.direct.interior_point.interior_point`; default the
        cost). Given, the plan at ``barrier_target`` is the optimum of the cost plus
        ``barrier_target * barrier_scale * sum_k c_k b_k``, ``b_k`` the logarithmic barrier of
        the limits' rows at node ``k``: the trapezoid rule of ``eps cost_scale int b dt`` for
        ``barrier_target * barrier_scale = eps cost_scale tf``, the smoothed limits of
        :mod:`flexbvp.ocp.limits` (the torque and control limits' own barrier).
    """
    if hessian not in ("exact", "gauss-newton"):
        raise ValueError(f"hessian is expected to be 'exact' or 'gauss-newton', got {hessian!r}")
    if t_range is not None and not (0.0 < t_range[0] < t_range[1] < np.inf):
        raise ValueError(f"t_range is expected to be 0 < a < b, finite, got {t_range}")
    if not t_guess > 0:
        raise ValueError(f"t_guess is expected to be > 0, got {t_guess}")
    nlp = FreeTimeTranscription(problem, tau, weight, R_scale)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if x.shape != (nlp.N, nlp.m) or u.shape != (nlp.nu, nlp.m):
        raise ValueError(
            f"x and u are expected to have shapes {(nlp.N, nlp.m)} and {(nlp.nu, nlp.m)}, "
            f"but actually have {x.shape} and {u.shape}"
        )
    inequalities = FreeTimeInequalities(nlp, tuple(limits or ()), t_range, t_guess)
    if inequalities.num_inequalities == 0:
        raise ValueError("a free final time needs t_range or limits (an unbounded tf)")
    outcome = interior_point(
        nlp.hessian,
        nlp.constraints,
        nlp.constraint_values,
        inequalities.jacobian,
        inequalities.values,
        nlp.pack(x, u, t_guess),
        weights=inequalities.weights(),
        curvature=nlp.curvature if hessian == "exact" else None,
        inequality_curvature=inequalities.curvature if hessian == "exact" else None,
        scale=nlp.variable_scale,
        tol=tol,
        constraint_tol=constraint_tol,
        max_iterations=max_iterations,
        barrier_target=barrier_target,
        barrier_scale=barrier_scale,
        kkt_order=nlp.kkt_order(),
        progress=progress,
    )
    return _solution(nlp, inequalities, outcome, start)


def _solution(nlp, inequalities, outcome, start) -> FreeTimeDirectSolution:
    x, u, tf = nlp.unpack(outcome.z)
    _, sigma = nlp.nodes(outcome.z)
    problem = at_final_time(nlp.problem, tf)
    physical = Transcription(problem, tf * nlp.tau, nlp.R_scale)
    z_physical = physical.pack(x, u)
    split = physical.cost_split(z_physical)
    split["time"] = nlp.weight * tf
    split["total"] += split["time"]
    multipliers = outcome.multipliers
    if multipliers.size == nlp.num_constraints:
        multipliers = nlp.physical_multipliers(multipliers)
    else:
        multipliers = np.zeros(physical.num_constraints)
    y = outcome.inequality_multipliers
    count = inequalities.count
    limits = (
        None
        if inequalities.limits is None
        else TranscribedLimits(physical, inequalities.limits.items)
    )
    return FreeTimeDirectSolution(
        t=physical.t,
        x=x,
        u=u,
        cost=split["total"],
        cost_split=split,
        success=outcome.success,
        status=outcome.status,
        message=outcome.message,
        iterations=outcome.iterations,
        time_s=outcome.time_s,
        multipliers=multipliers,
        R_scale=nlp.R_scale,
        transcription=physical,
        start=start,
        limits=limits,
        limit_multipliers=inequalities.full_limit_multipliers(y)
        if y.size
        else np.zeros(inequalities.kept.size),
        t_final=tf,
        weight=nlp.weight,
        t_range=inequalities.t_range,
        range_multipliers=y[count:].reshape(-1, 2).sum(axis=0) if y.size else np.zeros(2),
        spread=float(np.max(np.abs(sigma**2 - tf))),
    )
