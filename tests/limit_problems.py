"""Hand-written optimal-control problems with closed-form answers, for the limits' machinery
(flexbvp.solvers.constraints, .free_time, .smoothing)."""

from __future__ import annotations

import numpy as np

from flexbvp.solvers import BVP
from flexbvp.solvers.constraints import ControlBox, box_barrier, box_control, inverse_penalty
from flexbvp.solvers.free_time import AutonomousProblem, free_final_time, parameters_as_states

UNIT_BOX = ControlBox.symmetric(1.0)


def minimum_time_double_integrator(x0: float, eps: float, R: float) -> AutonomousProblem:
    """``x'' = u``, ``|u| <= 1``, from rest at ``x0`` to rest at 0, cost
    ``tf + int (R/2 u^2 + eps B(u)) dt`` (B the box barrier).

    ``y = [x, v, lambda_x, lambda_v]``; ``H = R/2 u^2 + eps B(u) + lambda_x v + lambda_v u``,
    so ``g = lambda_v`` and ``lambda_x' = 0``, ``lambda_v' = -lambda_x``.
    """

    def control(y):
        return box_control(UNIT_BOX, y[3:4], np.array([R]), eps)

    def fun(y):
        u, _ = control(y)
        return np.vstack([y[1], u[0], np.zeros_like(y[0]), -y[2]])

    def fun_jac(y):
        _, du = control(y)
        jac = np.zeros((4, 4, y.shape[1]))
        jac[0, 1] = 1.0
        jac[1, 3] = du[0]
        jac[3, 2] = -1.0
        return jac

    def bc(ya, yb):
        return np.array([ya[0] - x0, ya[1], yb[0], yb[1]])

    def bc_jac(ya, yb):
        dya, dyb = np.zeros((4, 4)), np.zeros((4, 4))
        dya[0, 0] = dya[1, 1] = dyb[2, 0] = dyb[3, 1] = 1.0
        return dya, dyb

    def hamiltonian(y):
        u, _ = control(y)
        B, _ = box_barrier(UNIT_BOX, u)
        H = 0.5 * R * u[0] ** 2 + eps * B + y[2] * y[1] + y[3] * u[0]
        return H, np.vstack([np.zeros_like(y[0]), y[2], y[1], u[0]])

    return AutonomousProblem(fun, fun_jac, bc, bc_jac, hamiltonian, 4)


def minimum_time_family(x0: float, R_per_eps: float = 1.0):
    """``eps -> BVP`` in ``z = [y; tf]``: the continuation's family, ``R = R_per_eps * eps``."""

    def family(eps: float) -> BVP:
        problem = minimum_time_double_integrator(x0, eps, R_per_eps * eps)
        return parameters_as_states(free_final_time(problem), 1)

    return family


def minimum_time_guess(x0: float, tf: float, m: int = 41):
    """A rough rest-to-rest guess in ``z = [y; tf]`` on ``tau`` in ``[0, 1]``."""
    tau = np.linspace(0.0, 1.0, m)
    x = x0 * (1 - 3 * tau**2 + 2 * tau**3)
    v = x0 * (-6 * tau + 6 * tau**2) / tf
    lam_x = np.full(m, 2.0 / tf)
    lam_v = (2.0 / tf) * tf * (0.5 - tau)
    return tau, np.vstack([x, v, lam_x, lam_v, np.full(m, tf)])


def bryson_denham(limit: float, eps: float) -> BVP:
    """Bryson & Ho's state-constrained problem (Applied Optimal Control, sec. 3.11):
    ``min 1/2 int_0^1 u^2 dt``, ``x'' = u``, ``x(0) = 0, x'(0) = 1, x(1) = 0, x'(1) = -1``,
    ``x <= limit``, the constraint ``G = limit - x >= 0`` by the interior penalty ``eps / G``.

    ``y = [x, v, lambda_x, lambda_v]``; ``u = -lambda_v``, ``lambda_x' = -dP/dx = dP/dG``,
    ``lambda_v' = -lambda_x``.
    """

    def fun(t, y):
        _, dP, _ = inverse_penalty(limit - y[0], eps)
        return np.vstack([y[1], -y[3], dP, -y[2]])

    def fun_jac(t, y):
        _, _, d2P = inverse_penalty(limit - y[0], eps)
        jac = np.zeros((4, 4, y.shape[1]))
        jac[0, 1] = 1.0
        jac[1, 3] = -1.0
        jac[2, 0] = -d2P  # d(dP/dG)/dx, dG/dx = -1
        jac[3, 2] = -1.0
        return jac

    def bc(ya, yb):
        return np.array([ya[0], ya[1] - 1.0, yb[0], yb[1] + 1.0])

    def bc_jac(ya, yb):
        dya, dyb = np.zeros((4, 4)), np.zeros((4, 4))
        dya[0, 0] = dya[1, 1] = dyb[2, 0] = dyb[3, 1] = 1.0
        return dya, dyb

    return BVP(fun, bc, 0.0, 1.0, 4, fun_jac=fun_jac, bc_jac=bc_jac)


def bryson_denham_guess(limit: float, m: int = 41):
    """A guess strictly inside the constraint (the penalty is infinite outside)."""
    t = np.linspace(0.0, 1.0, m)
    peak = 0.5 * min(limit, 0.25)
    return t, np.vstack([4 * peak * (t - t * t), 4 * peak * (1 - 2 * t), 0 * t, 0 * t])


def bryson_denham_cost(limit: float) -> float:
    """The optimum's ``1/2 int u^2``: 2 unconstrained (``limit >= 1/4``, ``x = t - t^2``); a
    touch at ``t = 1/2`` for ``1/6 <= limit <= 1/4``, each half the cubic with ``x(1/2) =
    limit``, ``x'(1/2) = 0``: ``8 (1 - 6 limit + 12 limit^2)``; a boundary arc on
    ``[3 limit, 1 - 3 limit]`` for ``limit <= 1/6``: ``4 / (9 limit)`` (Bryson & Ho,
    sec. 3.11; the middle case integrated by hand)."""
    if limit >= 0.25:
        return 2.0
    if limit >= 1.0 / 6.0:
        return 8.0 * (1.0 - 6.0 * limit + 12.0 * limit * limit)
    return 4.0 / (9.0 * limit)
