"""The reduced dynamics ``xdot = f(t, x, u)`` and its first derivatives on a whole mesh at once.

A direct transcription needs ``f``, ``f_x`` and ``f_u`` at every mesh point. For the arm's
:class:`flexbvp.ocp.problem.OptimalControlProblem` they are exact and cheap: the dependent
accelerations ``z`` solve ``E_z z = -(E_u u + e - [Xdd; 0])`` (eqs. 2 and 9 of the paper), so

    dz/dx = -E_z^{-1} Hmx,      dz/du = -E_z^{-1} E_u,

with ``Hmx = d(E qdd + e)/dx`` at fixed ``qdd`` from the generated ``hessian`` function
(``flexbvp.ocp.conditions``; docs/solver.md, "Exact Jacobians"); on a tip path in ``s`` with
the path's rows and columns (``OptimalControlProblem._hessian``), ``s`` and ``s_dot`` being
states and ``s_ddot`` the last control. Any other problem object needs
only ``state_derivative`` (see :class:`DirectProblem`); it may offer
``state_derivative_jacobians(t, x, u) -> (f_x, f_u)``, else central finite differences are used,
vectorised over all points (``2 (N + nu)`` calls of ``state_derivative`` on the whole mesh).
"""

from __future__ import annotations

from typing import Protocol

import numpy as np


class DirectProblem(Protocol):
    """What the direct transcription uses of a problem (duck-typed).

    ``OptimalControlProblem`` has all of it; a hand-written test problem needs no more.

    Attributes
    ----------
    Q : ndarray, shape (N, N)
        Symmetric positive semidefinite state weight of ``L = x^T Q x + u^T R u`` (eq. 13).
    R : ndarray, shape (nu, nu)
        Symmetric positive definite control weight.
    x0 : ndarray, shape (N,)
    t_final : float
    final : dict
        ``{index in x: value}`` of the states fixed at ``t_final``.
    """

    Q: np.ndarray
    R: np.ndarray
    x0: np.ndarray
    t_final: float
    final: dict

    def state_derivative(self, t: np.ndarray, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``f(t, x, u)``: t shape (m,), x (N, m), u (nu, m) -> (N, m). May raise
        :class:`flexbvp.exceptions.SingularReductionError`."""
        ...


def _is_arm_problem(problem) -> bool:
    return all(hasattr(problem, name) for name in ("module", "layout", "arm", "_system"))


def _points_first(a: np.ndarray) -> np.ndarray:
    return np.moveaxis(a, -1, 0)


def dynamics_and_jacobians(
    problem: DirectProblem, t: np.ndarray, x: np.ndarray, u: np.ndarray
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``f``, ``f_x`` and ``f_u`` at the points of a mesh.

    Parameters
    ----------
    problem : DirectProblem
    t : ndarray, shape (m,)
    x : ndarray, shape (N, m)
    u : ndarray, shape (nu, m)

    Returns
    -------
    f : ndarray, shape (N, m)
    f_x : ndarray, shape (m, N, N)
    f_u : ndarray, shape (m, N, nu)
        Points first, as the block assembly of the constraint Jacobian wants them.
    """
    if _is_arm_problem(problem):
        return _arm_jacobians(problem, t, x, u)
    if hasattr(problem, "state_derivative_jacobians"):
        f = problem.state_derivative(t, x, u)
        f_x, f_u = problem.state_derivative_jacobians(t, x, u)
        return f, _points_first(np.asarray(f_x)), _points_first(np.asarray(f_u))
    return finite_difference_jacobians(problem, t, x, u)


def _arm_jacobians(problem, t, x, u):
    lay = problem.layout
    N, nq = lay.N, lay.nq
    m = x.shape[1]
    nu = lay.controls
    qdd = problem.accelerations(t, x, u)  # raises SingularReductionError where it must
    _, e_z, e_u, _, jets = problem._system_and_jets(t, x)
    h_mx = problem._hessian(x, qdd, np.zeros((lay.constraints, m)), jets)[0]
    # one factorisation-free batched solve for both right-hand sides
    dz = -np.linalg.solve(e_z, np.concatenate([h_mx, e_u], axis=2))
    f = np.empty_like(x)
    f[lay.position_index] = x[lay.velocity_index]
    f[lay.velocity_index] = qdd
    dqdd = np.zeros((m, nq, N + nu))
    dqdd[:, lay.z_columns] = dz
    dqdd[:, lay.u_columns, N + np.arange(nu)] = 1.0
    jac = np.zeros((m, N, N + nu))
    jac[:, lay.position_index, lay.velocity_index] = 1.0
    jac[:, lay.velocity_index] = dqdd
    return f, jac[:, :, :N], jac[:, :, N:]


def finite_difference_jacobians(
    problem: DirectProblem, t: np.ndarray, x: np.ndarray, u: np.ndarray, step: float = 1e-6
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Central differences of ``state_derivative``, every point perturbed at once.

    The step in component ``j`` is ``step * max(1, |v_j|)`` per point. Same returns as
    :func:`dynamics_and_jacobians`.
    """
    f = problem.state_derivative(t, x, u)
    N, m = x.shape
    nu = u.shape[0]
    v = np.vstack([x, u])
    jac = np.empty((m, N, N + nu))
    for j in range(N + nu):
        delta = step * np.maximum(1.0, np.abs(v[j]))
        plus, minus = v.copy(), v.copy()
        plus[j] += delta
        minus[j] -= delta
        f_plus = problem.state_derivative(t, plus[:N], plus[N:])
        f_minus = problem.state_derivative(t, minus[:N], minus[N:])
        jac[:, :, j] = ((f_plus - f_minus) / (2 * delta)).T
    return f, jac[:, :, :N], jac[:, :, N:]


def weighted_curvature(
    problem: DirectProblem, t: np.ndarray, x: np.ndarray, u: np.ndarray, omega: np.ndarray
) -> np.ndarray:
    """The Hessian of ``omega_k^T f(t_k, x_k, u_k)`` in ``v = [x; u]`` at every point.

    For the arm it is exact: with ``mu`` from ``E_z^T mu = omega_z`` (the weights of the
    dependent accelerations), the implicit function ``z(x, u)`` of ``E qdd + e = [Xdd; 0]``
    gives

        d^2 (omega^T f) / dv^2 = -(P^T Hxx P + P^T Hqx^T D + D^T Hqx P),

    ``P = dx/dv``, ``D = dqdd/dv``, ``Hxx, Hqx`` from the generated ``hessian`` function at
    ``mu`` (the same pieces as the costate Jacobian of docs/solver.md). Other problems get
    central differences of ``omega^T [f_x, f_u]``.

    Parameters
    ----------
    omega : ndarray, shape (N, m)

    Returns
    -------
    ndarray, shape (m, N + nu, N + nu)
    """
    if not _is_arm_problem(problem):
        return _finite_difference_curvature(problem, t, x, u, omega)
    lay = problem.layout
    N, nq, nu = lay.N, lay.nq, lay.controls
    m = x.shape[1]
    qdd = problem.accelerations(t, x, u)
    _, e_z, e_u, _, jets = problem._system_and_jets(t, x)
    omega_z = _points_first(omega[lay.velocity_index][lay.z_columns])
    mu = np.linalg.solve(np.swapaxes(e_z, 1, 2), omega_z[..., None])[..., 0]
    h_mx, h_qx, h_xx = problem._hessian(x, qdd, mu.T, jets)
    dz = -np.linalg.solve(e_z, np.concatenate([h_mx, e_u], axis=2))
    D = np.zeros((m, nq, N + nu))
    D[:, lay.z_columns] = dz
    D[:, lay.u_columns, N + np.arange(nu)] = 1.0
    cross = np.swapaxes(h_qx, 1, 2) @ D  # (m, N, N + nu): P^T Hqx^T D
    hess = np.zeros((m, N + nu, N + nu))
    hess[:, :N, :N] = h_xx
    hess[:, :N, :] += cross
    hess[:, :, :N] += np.swapaxes(cross, 1, 2)
    return -hess


def _finite_difference_curvature(problem, t, x, u, omega, step: float = 1e-5):
    N, m = x.shape
    v = np.vstack([x, u])
    width = v.shape[0]
    hess = np.empty((m, width, width))
    for j in range(width):
        delta = step * np.maximum(1.0, np.abs(v[j]))
        rows = []
        for sign in (1.0, -1.0):
            w = v.copy()
            w[j] += sign * delta
            _, f_x, f_u = dynamics_and_jacobians(problem, t, w[:N], w[N:])
            rows.append(np.einsum("mn,mnv->mv", omega.T, np.concatenate([f_x, f_u], axis=2)))
        hess[:, :, j] = (rows[0] - rows[1]) / (2 * delta[:, None])
    return 0.5 * (hess + np.swapaxes(hess, 1, 2))
