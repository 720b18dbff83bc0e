"""Boundary value problems with closed-form solutions, shared by every solver test.

Each case builds a :class:`flexbvp.solvers.BVP` with analytic Jacobians, an exact solution
``exact(t) -> (n, len(t))`` and a deliberately plain first guess.
"""

from dataclasses import dataclass

import numpy as np
from scipy.linalg import expm

from flexbvp.solvers import BVP


@dataclass(frozen=True)
class Case:
    name: str
    bvp: BVP
    exact: object
    t_guess: np.ndarray
    y_guess: np.ndarray


def linear_quadratic(q=1.0, r=0.1, t_final=2.0):
    """Double integrator, cost int x^T Q x + r u^2, x(0) = [1, 0], lambda(T) = 0.

    Indirect form: y = [x; lambda], u = -b^T lambda / (2 r),
    lambda' = -2 Q x - A^T lambda. The system is linear, y' = H y, so the exact solution is
    y(t) = expm(H t) y(0) with lambda(0) fixed by lambda(T) = 0 (the Riccati solution).
    """
    A = np.array([[0.0, 1.0], [0.0, 0.0]])
    b = np.array([[0.0], [1.0]])
    Q = np.diag([q, 0.1 * q])
    H = np.block([[A, -(b @ b.T) / (2 * r)], [-2 * Q, -A.T]])
    x0 = np.array([1.0, 0.0])
    Phi_T = expm(H * t_final)
    # lambda(T) = Phi_21 x0 + Phi_22 lambda0 = 0
    lam0 = np.linalg.solve(Phi_T[2:, 2:], -Phi_T[2:, :2] @ x0)
    y0 = np.concatenate([x0, lam0])

    def exact(t):
        return np.stack([expm(H * ti) @ y0 for ti in np.atleast_1d(t)], axis=1)

    def fun(t, y):
        return H @ y

    def fun_jac(t, y):
        return np.repeat(H[:, :, None], y.shape[1], axis=2)

    def bc(ya, yb):
        return np.concatenate([ya[:2] - x0, yb[2:]])

    def bc_jac(ya, yb):
        da = np.zeros((4, 4))
        db = np.zeros((4, 4))
        da[0, 0] = da[1, 1] = 1.0
        db[2, 2] = db[3, 3] = 1.0
        return da, db

    t = np.linspace(0.0, t_final, 11)
    y = np.zeros((4, t.size))
    y[0] = 1.0
    bvp = BVP(fun=fun, bc=bc, a=0.0, b=t_final, n=4, fun_jac=fun_jac, bc_jac=bc_jac)
    return Case(f"linear-quadratic(q={q}, r={r})", bvp, exact, t, y)


def boundary_layer(eps=1e-4):
    """eps y'' = y, y(0) = 1, y(1) = 0: a layer of width sqrt(eps) at t = 0.

    Exact: y = sinh((1 - t)/sqrt(eps)) / sinh(1/sqrt(eps)), written with exponentials so it
    does not overflow for small eps.
    """
    k = 1.0 / np.sqrt(eps)

    def exact(t):
        t = np.atleast_1d(t)
        # sinh(k(1-t))/sinh(k) = (e^{-kt} - e^{-k(2-t)}) / (1 - e^{-2k})
        den = 1.0 - np.exp(-2 * k)
        y0 = (np.exp(-k * t) - np.exp(-k * (2 - t))) / den
        y1 = -k * (np.exp(-k * t) + np.exp(-k * (2 - t))) / den
        return np.vstack([y0, y1])

    def fun(t, y):
        return np.vstack([y[1], y[0] / eps])

    def fun_jac(t, y):
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0] = 1.0 / eps
        return J

    def bc(ya, yb):
        return np.array([ya[0] - 1.0, yb[0]])

    def bc_jac(ya, yb):
        return np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0]])

    t = np.linspace(0.0, 1.0, 11)
    y = np.vstack([1.0 - t, -np.ones_like(t)])
    bvp = BVP(fun=fun, bc=bc, a=0.0, b=1.0, n=2, fun_jac=fun_jac, bc_jac=bc_jac)
    return Case(f"boundary-layer(eps={eps})", bvp, exact, t, y)


def bratu(lam=1.0):
    """Bratu's problem y'' + lam exp(y) = 0, y(0) = y(1) = 0 (the lower branch).

    Exact: y = -2 log(cosh((t - 1/2) s / 2) / cosh(s / 4)) with s = sqrt(2 lam) cosh(s / 4),
    the smaller root, found here by fixed-point iteration (a contraction for lam = 1).
    """
    s = 1.0
    for _ in range(200):
        s = np.sqrt(2 * lam) * np.cosh(s / 4)

    def exact(t):
        t = np.atleast_1d(t)
        y0 = -2 * np.log(np.cosh((t - 0.5) * s / 2) / np.cosh(s / 4))
        y1 = -s * np.tanh((t - 0.5) * s / 2)
        return np.vstack([y0, y1])

    def fun(t, y):
        return np.vstack([y[1], -lam * np.exp(y[0])])

    def fun_jac(t, y):
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0] = -lam * np.exp(y[0])
        return J

    def bc(ya, yb):
        return np.array([ya[0], yb[0]])

    def bc_jac(ya, yb):
        return np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0]])

    t = np.linspace(0.0, 1.0, 11)
    y = np.zeros((2, t.size))
    bvp = BVP(fun=fun, bc=bc, a=0.0, b=1.0, n=2, fun_jac=fun_jac, bc_jac=bc_jac)
    return Case(f"bratu(lam={lam})", bvp, exact, t, y)


def oscillator_to_rest(w=2.0, t_final=3.0, x0=(1.0, 0.0)):
    """An undamped oscillator x'' + w^2 x = u driven to rest, x(T) = 0, with least control
    energy int u^2 dt; its free-end form (lambda(T) = 0) has u = 0.

    Indirect form: y = [x, v, lambda_x, lambda_v], u = -lambda_v / 2, lambda' = -A^T lambda.
    Linear, y' = H y: the exact solution is expm(H t) y(0), lambda(0) fixed by x(T) = 0 (the
    minimum-energy control of the controllability Gramian). Returns the Case of the fixed end
    and ``with_final(values)``, the BVP with ``{index in x: value}`` fixed at T (the others'
    costates zero there).
    """
    A = np.array([[0.0, 1.0], [-(w**2), 0.0]])
    b = np.array([[0.0], [1.0]])
    H = np.block([[A, -(b @ b.T) / 2.0], [np.zeros((2, 2)), -A.T]])
    x0 = np.asarray(x0, dtype=float)
    Phi_T = expm(H * t_final)
    lam0 = np.linalg.solve(Phi_T[:2, 2:], -Phi_T[:2, :2] @ x0)
    y0 = np.concatenate([x0, lam0])

    def exact(t):
        return np.stack([expm(H * ti) @ y0 for ti in np.atleast_1d(t)], axis=1)

    def with_final(values):
        def bc(ya, yb):
            end = yb[2:].copy()
            for k, v in values.items():
                end[k] = yb[k] - v
            return np.concatenate([ya[:2] - x0, end])

        def bc_jac(ya, yb):
            da, db = np.zeros((4, 4)), np.zeros((4, 4))
            da[0, 0] = da[1, 1] = 1.0
            db[2, 2] = db[3, 3] = 1.0
            for k in values:
                db[2 + k, 2 + k], db[2 + k, k] = 0.0, 1.0
            return da, db

        return BVP(
            fun=lambda t, y: H @ y,
            bc=bc,
            a=0.0,
            b=t_final,
            n=4,
            fun_jac=lambda t, y: np.repeat(H[:, :, None], y.shape[1], axis=2),
            bc_jac=bc_jac,
        )

    t = np.linspace(0.0, t_final, 11)
    y = np.zeros((4, t.size))
    y[0] = x0[0]
    case = Case(f"oscillator-to-rest(w={w})", with_final({0: 0.0, 1: 0.0}), exact, t, y)
    return case, with_final
