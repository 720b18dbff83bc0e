"""Free final time as an unknown parameter (flexbvp.solvers.free_time), by collocation
(solve_bvp's ``p``) and shooting (``p`` among the shooting unknowns), against a closed form."""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp.solvers import solve_problem
from flexbvp.solvers.free_time import (
    AutonomousProblem,
    ParameterMethod,
    free_final_time,
    parameters_as_states,
)

X0, WEIGHT = 1.0, 1.0
# min w tf + 1/2 int u^2, x'' = u, rest at X0 to rest at 0: for a fixed tf the energy optimum is
# u linear in t with 1/2 int u^2 = 6 X0^2 / tf^3, so the total w tf + 6 X0^2 / tf^3 is least at
# tf^4 = 18 X0^2 / w (and H = -w along the extremal)
TF = (18.0 * X0**2 / WEIGHT) ** 0.25


def _time_and_energy() -> AutonomousProblem:
    """``y = [x, v, lambda_x, lambda_v]``, ``u = -lambda_v``,
    ``H = 1/2 u^2 + lambda_x v + lambda_v u``."""

    def fun(y):
        return np.vstack([y[1], -y[3], 0 * y[0], -y[2]])

    def fun_jac(y):
        jac = np.zeros((4, 4, y.shape[1]))
        jac[0, 1], jac[1, 3], jac[3, 2] = 1.0, -1.0, -1.0
        return jac

    def bc(ya, yb):
        return np.array([ya[0] - X0, ya[1], yb[0], yb[1]])

    def bc_jac(ya, yb):
        dya, dyb = np.zeros((4, 4)), np.zeros((4, 4))
        dya[0, 0] = dya[1, 1] = dyb[2, 0] = dyb[3, 1] = 1.0
        return dya, dyb

    def hamiltonian(y):
        u = -y[3]
        H = 0.5 * u**2 + y[2] * y[1] + y[3] * u
        return H, np.vstack([0 * y[0], y[2], y[1], u])

    return AutonomousProblem(fun, fun_jac, bc, bc_jac, hamiltonian, 4)


def _guess(m: int = 11):
    tau = np.linspace(0.0, 1.0, m)
    # the fixed-time energy optimum for tf = 2.5 (tf is free to change sign: w tf + 6 X0^2 / tf^3
    # is stationary at -TF too, which a guess of the wrong costates' signs can reach)
    tf = 2.5
    x = X0 * (1 - 3 * tau**2 + 2 * tau**3)
    v = X0 * (6 * tau**2 - 6 * tau) / tf
    return tau, np.vstack([x, v, 0 * tau + 12 * X0 / tf**3, (6 * X0 / tf**2) * (1 - 2 * tau)])


@pytest.mark.parametrize("method", ["collocation", "shooting"])
def test_the_final_time_is_the_closed_form_optimum(method):
    bvp = free_final_time(_time_and_energy(), WEIGHT)
    tau, y = _guess()
    solution = solve_problem(bvp, tau, y, method=method, p=[2.5], tol=1e-8)
    assert solution.success, solution.message
    tf = solution.extra["p"][0]
    assert_allclose(tf, TF, rtol=1e-7)
    # the control is the fixed-time energy optimum for that tf: u(0) = -6 X0 / tf^2
    assert_allclose(-solution.sol(np.array([0.0]))[3, 0], -6 * X0 / TF**2, rtol=1e-6)


def test_the_jacobians_are_the_difference_quotients():
    bvp = free_final_time(_time_and_energy(), WEIGHT)
    rng = np.random.default_rng(0)
    tau, y, p = np.linspace(0, 1, 5), rng.normal(size=(4, 5)), np.array([1.7])
    df_dy, df_dp = bvp.fun_jac(tau, y, p)
    h = 1e-7
    for j in range(4):
        step = np.zeros((4, 1))
        step[j] = h
        assert_allclose(
            df_dy[:, j], (bvp.fun(tau, y + step, p) - bvp.fun(tau, y, p)) / h, atol=1e-6
        )
    assert_allclose(df_dp[:, 0], (bvp.fun(tau, y, p + h) - bvp.fun(tau, y, p)) / h, atol=1e-6)
    ya, yb = rng.normal(size=4), rng.normal(size=4)
    dya, dyb, dp = bvp.bc_jac(ya, yb, p)
    for j in range(4):
        e = np.eye(4)[j] * h
        assert_allclose(dyb[:, j], (bvp.bc(ya, yb + e, p) - bvp.bc(ya, yb, p)) / h, atol=1e-6)
        assert_allclose(dya[:, j], (bvp.bc(ya + e, yb, p) - bvp.bc(ya, yb, p)) / h, atol=1e-6)
    assert_allclose(dp[:, 0], (bvp.bc(ya, yb, p + h) - bvp.bc(ya, yb, p)) / h, atol=1e-6)


@pytest.mark.parametrize("method", ["collocation", "shooting"])
def test_a_parameter_posed_as_a_constant_state_is_solved_through_p(method):
    # what a continuation's family holds: tf as the last component of the state
    bvp = parameters_as_states(free_final_time(_time_and_energy(), WEIGHT), 1)
    tau, y = _guess()
    z = np.vstack([y, np.full(tau.size, 2.5)])
    solution = ParameterMethod(method, 1)(bvp, tau, z, tol=1e-8, max_nodes=1000)
    assert solution.success, solution.message
    assert solution.y.shape[0] == 5
    assert_allclose(solution.y[4], TF, rtol=1e-7)
    assert_allclose(solution.sol(np.array([0.5]))[4], [TF], rtol=1e-7)
    assert_allclose(solution.sol(0.5)[4], TF, rtol=1e-7)
