"""The limits of a problem on the trapezoidal transcription's nodes: ``g(z) <= 0`` and its
derivatives.

Each finite side of each limit (a :class:`flexbvp.ocp.limits.LimitItem`: ``lower <= s <=
upper``) gives one inequality per node, written in parts of the limit's size so that every row
is dimensionless:

    g = (s(w_k) - upper) / size <= 0,        g = (lower - s(w_k)) / size <= 0,

with ``w_k = [x_k; u_k]`` the unknowns of node ``k``. The limited quantity ``s`` is

- ``c^T x`` for a state limit (joint angle, joint velocity, tip deflection; the item's ``row``);
- ``u_i`` for an acceleration limit (a box on the control);
- ``tau_j = M_1(q) qdd(x, u) + d_1(q, qd)`` for a torque limit: a mixed state-control
  constraint, affine in ``u`` at a given state (the torques of eq. 1 at the reduced dynamics'
  accelerations, as :mod:`flexbvp.ocp.limits` evaluates them).

A row depends on its node's unknowns only, so the Jacobian ``G`` has one block of
``(rows, N + nu)`` per node and the curvature ``sum_i y_i g_i''`` is block diagonal: added to
the KKT matrix (:mod:`flexbvp.direct.interior_point`) it keeps the transcription's band.

The torque's first derivative, with ``D = d qdd / d w`` of the reduced dynamics
(:func:`flexbvp.direct.dynamics.dynamics_and_jacobians`), is

    d tau_j / d w = [T_mx,j, 0] + M_1,j D,

``T_mx = d tau / dx`` at fixed ``qdd`` (the generated ``torque_hessian``). Its curvature, for
weights ``omega_j`` on the torques, with ``P = dx/dw``:

    d^2 (omega^T tau) / dw^2 = P^T T_xx P + P^T T_qx^T D + D^T T_qx P
                               + d^2 ((M_1^T omega)^T qdd) / dw^2,

``T_qx = d(M_1^T omega)/dx`` and ``T_xx`` the Hessian of ``omega^T tau`` at fixed ``qdd`` (the
same generated function at ``omega``), the last term the reduced dynamics' own curvature
(:func:`flexbvp.direct.dynamics.weighted_curvature` with the velocity weights ``M_1^T omega``).
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import scipy.sparse as sp

from .dynamics import dynamics_and_jacobians, weighted_curvature


class _Row:
    """One side of one limit: ``g = side (s - bound) / size``."""

    def __init__(self, item, side: float, bound: float) -> None:
        self.item, self.side, self.bound = item, side, bound


class TranscribedLimits:
    """The inequalities ``g(z) <= 0`` of ``items`` at every node of ``transcription`` (module
    docstring).

    Rows are taken node after node: row ``k * count + j`` is side ``j`` at node ``k``.

    Parameters
    ----------
    transcription : flexbvp.direct.transcription.Transcription
    items : sequence of LimitItem
        Duck-typed: ``kind``, ``index``, ``lower``, ``upper``, ``size`` and, for a state limit,
        ``row`` (shape (N,)). A torque limit needs the arm's limited problem
        (:class:`flexbvp.ocp.limits.LimitedProblem`) as the transcription's problem.
    """

    def __init__(self, transcription, items: Sequence) -> None:
        self.nlp = transcription
        self.items = tuple(items)
        self.rows: list[_Row] = []
        for item in self.items:
            if item.kind == "torque" and not hasattr(transcription.problem, "torque_module"):
                raise ValueError(
                    f"limits.{item.kind}.{item.index}: a torque limit needs the arm's limited "
                    "problem (flexbvp.ocp.limits.LimitedProblem)"
                )
            if item.kind == "acceleration" and not 0 <= item.index < transcription.nu:
                raise ValueError(
                    f"limits.acceleration.{item.index}: the problem has {transcription.nu} controls"
                )
            for side, bound in ((1.0, item.upper), (-1.0, item.lower)):
                if np.isfinite(bound):
                    self.rows.append(_Row(item, side, float(bound)))
        self.count = len(self.rows)
        self.torque_joints = sorted({r.item.index for r in self.rows if r.item.kind == "torque"})
        self._slope = np.array([r.side / r.item.size for r in self.rows])
        self._offset = np.array([-r.side * r.bound / r.item.size for r in self.rows])

    @property
    def num_inequalities(self) -> int:
        return self.count * self.nlp.m

    def node_weights(self) -> np.ndarray:
        """Each row's share of the time, ``c_k / tf`` (the trapezoid weight of its node): the
        barrier ``sum w_i ln s_i`` is then the trapezoid rule of ``int ln s dt / tf`` on every
        mesh (:func:`flexbvp.direct.interior_point.interior_point`), shape (count m,)."""
        share = self.nlp.weights / float(self.nlp.t[-1] - self.nlp.t[0])
        return np.repeat(share, self.count)

    # the limited quantities -----------------------------------------------------------------
    def _torques(self, x, u, with_jacobian: bool):
        """``tau`` of the limited joints (m, T), and, asked for, ``d tau / d w`` (m, T, N + nu)
        with the pieces the curvature reuses."""
        problem = self.nlp.problem
        lay = problem.layout
        joints = self.torque_joints
        m = x.shape[1]
        if with_jacobian:
            f, f_x, f_u = dynamics_and_jacobians(problem, self.nlp.t, x, u)
            D = np.concatenate([f_x, f_u], axis=2)[:, lay.velocity_index]  # (m, nq, N + nu)
            qdd = f[lay.velocity_index]
        else:
            qdd = problem.accelerations(self.nlp.t, x, u)
            D = None
        q, qd = problem.split(x)
        mass, forcing = problem.arm.dynamics(q, qd)
        M1 = np.zeros((m, len(joints), lay.nq))  # s_ddot (a path in s) moves no torque itself
        M1[:, :, : lay.arm_nq] = np.moveaxis(mass, -1, 0)[:, joints, :]
        tau = np.einsum("mtq,qm->mt", M1, qdd) + np.moveaxis(forcing, -1, 0)[:, joints]
        if not with_jacobian:
            return tau, None, None
        t_mx, _, _ = problem._torque_hessian(x, qdd, np.zeros((lay.n, m)))
        jac = M1 @ D
        jac[:, :, : lay.N] += t_mx[:, joints]
        return tau, jac, (qdd, D, M1)

    def _quantities(self, z: np.ndarray, with_jacobian: bool):
        """Each row's ``s`` (m, count) and, asked for, ``ds/dw`` (m, count, N + nu)."""
        x, u = self.nlp.unpack(z)
        m, width, N = self.nlp.m, self.nlp.width, self.nlp.N
        values = np.empty((m, self.count))
        jac = np.zeros((m, self.count, width)) if with_jacobian else None
        torque = torque_jac = None
        if self.torque_joints:
            torque, torque_jac, _ = self._torques(x, u, with_jacobian)
        for j, row in enumerate(self.rows):
            item = row.item
            if item.kind == "torque":
                k = self.torque_joints.index(item.index)
                values[:, j] = torque[:, k]
                if with_jacobian:
                    jac[:, j] = torque_jac[:, k]
            elif item.kind == "acceleration":
                values[:, j] = u[item.index]
                if with_jacobian:
                    jac[:, j, N + item.index] = 1.0
            else:
                values[:, j] = item.row @ x
                if with_jacobian:
                    jac[:, j, :N] = item.row
        return values, jac

    # the inequalities -----------------------------------------------------------------------
    def values(self, z: np.ndarray) -> np.ndarray:
        """``g(z)``, shape (count m,); may raise :class:`flexbvp.exceptions.SingularReductionError`
        (the reduced dynamics, under a torque limit)."""
        s, _ = self._quantities(z, False)
        return (s * self._slope + self._offset).ravel()

    def jacobian(self, z: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """``g(z)`` and its sparse Jacobian ``G``, shape (count m, m (N + nu))."""
        s, ds = self._quantities(z, True)
        m, width, count = self.nlp.m, self.nlp.width, self.count
        blocks = ds * self._slope[None, :, None]
        rows = np.broadcast_to(np.arange(m * count).reshape(m, count, 1), blocks.shape)
        cols = np.broadcast_to(
            (np.arange(m) * width)[:, None, None] + np.arange(width)[None, None, :], blocks.shape
        )
        G = sp.csr_matrix(
            (blocks.ravel(), (rows.ravel(), cols.ravel())), shape=(m * count, m * width)
        )
        return (s * self._slope + self._offset).ravel(), G

    def curvature(self, z: np.ndarray, multipliers: np.ndarray) -> sp.csc_matrix:
        """``sum_i y_i g_i''(z)`` for the multipliers ``y`` (count m,): block diagonal, zero but
        for the torques (module docstring)."""
        m, width, N = self.nlp.m, self.nlp.width, self.nlp.N
        if not self.torque_joints:
            return sp.csc_matrix((m * width, m * width))
        y = np.asarray(multipliers, dtype=float).reshape(m, self.count)
        problem = self.nlp.problem
        lay = problem.layout
        # omega: the weight each limited torque carries at each node
        omega = np.zeros((m, lay.n))
        for j, row in enumerate(self.rows):
            if row.item.kind == "torque":
                omega[:, row.item.index] += y[:, j] * self._slope[j]
        x, u = self.nlp.unpack(z)
        _, _, (qdd, D, M1) = self._torques(x, u, True)
        _, t_qx, t_xx = problem._torque_hessian(x, qdd, omega.T)
        hess = np.zeros((m, width, width))
        hess[:, :N, :N] = t_xx
        cross = np.swapaxes(t_qx, 1, 2) @ D  # (m, N, N + nu): P^T T_qx^T D
        hess[:, :N, :] += cross
        hess[:, :, :N] += np.swapaxes(cross, 1, 2)
        velocity_weights = np.zeros((N, m))
        velocity_weights[lay.velocity_index] = np.einsum(
            "mtq,mt->qm", M1, omega[:, self.torque_joints]
        )
        hess += weighted_curvature(problem, self.nlp.t, x, u, velocity_weights)
        return sp.block_diag(list(hess), format="csc")

    def limit_values(self, z: np.ndarray) -> dict:
        """``{item: s at the nodes (m,)}``: each limited quantity (a torque, a control, ``c^T
        x``)."""
        s, _ = self._quantities(z, False)
        out = {}
        for j, row in enumerate(self.rows):
            out.setdefault(row.item, s[:, j])
        return out
