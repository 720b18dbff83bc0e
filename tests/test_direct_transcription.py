"""Optimality evidence (b): an independent direct transcription does not beat the indirect cost.

The indirect method (Pontryagin's conditions (19)-(23) solved as a BVP) only finds a stationary
point; these tests check, with a direct method that shares none of its machinery, that no
admissible control of the same problem does better than the indirect solution by more than the
direct method's own discretisation error.

- Problem 2 (joint velocity) involves only theta, both in the cost and in the task constraint, so
  the direct model here is written from scratch: theta1 on a uniform grid, theta2 from the
  rigid kinematics x = 2 cos(theta1) + 4 cos(theta1 + theta2) = 2 cos(t) (eq. 25), derivatives
  by finite differences, trapezoid rule, L-BFGS-B with a complex-step gradient. Nothing of
  flexbvp is used except to obtain the indirect solution being checked.
- Problem 1 (deflection) has elastic dynamics, so the direct method shares the reduced dynamics
  ``ocp.state_derivative`` (eq. 8) with the indirect one; the optimisation is independent:
  single shooting with a piecewise-linear u, solve_ivp (DOP853) and a Gauss-Newton
  (scipy.optimize.least_squares) minimisation of the cost.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.optimize import approx_fprime, least_squares, minimize

# the paper's example (section 5; tf as the built-in example fixes it, docs/model.md):
# l1 = 2 m, l2 = 4 m, tip x = 2 cos t, tf = 2 s, R = 1e-6
T_FINAL, R_WEIGHT, THETA1_0 = 2.0, 1e-6, math.pi / 3


# ================================================================ problem 2: joint velocity


@pytest.fixture(scope="module")
def joint_velocity(paper_joint_velocity):
    return paper_joint_velocity


def _joint_velocity_integrand(t, theta1, theta1_dot):
    """theta1'^2 + theta2'^2, theta2 = acos(c) - theta1 on the task, c = (cos t - cos theta1) / 2.

    From eq. (25) with l1 = 2, l2 = 4: 4 cos(theta1 + theta2) = 2 cos t - 2 cos theta1, on the
    elbow branch through the start (theta1 + theta2 = acos(1/4) in (0, pi) at t = 0). Then
    theta2' = -c' / sqrt(1 - c^2) - theta1' with c' = (-sin t + sin(theta1) theta1') / 2.
    Written with NumPy functions that are analytic, so a complex step differentiates it exactly.
    """
    c = (np.cos(t) - np.cos(theta1)) / 2
    c_dot = (-np.sin(t) + np.sin(theta1) * theta1_dot) / 2
    theta2_dot = -c_dot / np.sqrt(1 - c * c) - theta1_dot
    return theta1_dot**2 + theta2_dot**2


def _joint_velocity_nlp(K: int):
    """Times, and the discrete cost with its gradient, of the transcription on K uniform intervals.

    Unknowns are theta1 at t_1..t_K (theta1(t_0) = pi/3 is fixed). theta1'(t_0) = 0 is imposed
    by a mirrored ghost node theta1(t_-1) = theta1(t_1) (second order). Velocities are central
    differences (one-sided second order at tf), u = theta1'' the 3-point second difference, and
    the cost int theta1'^2 + theta2'^2 + R u^2 dt the trapezoid rule: every piece is O(h^2), so
    the discrete optimum's cost is J + O(h^2).
    """
    h = T_FINAL / K
    t = np.linspace(0.0, T_FINAL, K + 1)
    weights = np.full(K + 1, h)
    weights[[0, -1]] = h / 2
    D = np.zeros((K + 1, K + 1))  # theta1' at the nodes; row 0 stays zero: theta1'(0) = 0
    L = np.zeros((K + 1, K + 1))  # theta1'' at the nodes
    for k in range(1, K):
        D[k, [k - 1, k + 1]] = [-1 / (2 * h), 1 / (2 * h)]
        L[k, [k - 1, k, k + 1]] = np.array([1.0, -2.0, 1.0]) / h**2
    D[K, [K - 2, K - 1, K]] = np.array([1.0, -4.0, 3.0]) / (2 * h)
    L[0, [0, 1]] = np.array([-2.0, 2.0]) / h**2  # the ghost node
    L[K, [K - 2, K - 1, K]] = np.array([1.0, -2.0, 1.0]) / h**2

    def cost(z):
        theta1 = np.concatenate([[THETA1_0], z])
        v, u = D @ theta1, L @ theta1
        F = _joint_velocity_integrand(t, theta1, v)
        value = weights @ F + R_WEIGHT * (weights @ (u * u))
        # the integrand is local in (theta1_k, v_k): one complex step per argument gives all the
        # partial derivatives at once, to rounding (step 1e-30, no subtraction)
        step = 1e-30
        dF_dtheta = _joint_velocity_integrand(t, theta1 + 1j * step, v).imag / step
        dF_dv = _joint_velocity_integrand(t, theta1, v + 1j * step).imag / step
        gradient = (
            weights * dF_dtheta + D.T @ (weights * dF_dv) + 2 * R_WEIGHT * L.T @ (weights * u)
        )
        return value, gradient[1:]

    return t, cost


def _direct_joint_velocity(K: int, theta1_guess):
    _, cost = _joint_velocity_nlp(K)
    result = minimize(
        cost,
        theta1_guess,
        jac=True,
        method="L-BFGS-B",
        options={"maxiter": 20000, "maxcor": 50, "ftol": 1e-15, "gtol": 1e-11},
    )
    assert result.success, result.message
    return result


def test_joint_velocity_nlp_gradient_matches_finite_differences():
    t, cost = _joint_velocity_nlp(40)
    rng = np.random.default_rng(20240611)
    z = THETA1_0 + 0.3 * rng.standard_normal(40)
    gradient = cost(z)[1]
    # forward differences with step 1e-7 carry about 1e-7 relative error
    reference = approx_fprime(z, lambda z: cost(z)[0], 1e-7)
    assert np.linalg.norm(gradient - reference) <= 1e-5 * np.linalg.norm(gradient)


def test_joint_velocity_direct_transcription_converges_to_the_indirect_cost(joint_velocity):
    J_indirect = joint_velocity.cost["total"]  # 0.0959191 (the paper: J2 = 0.0959)
    Ks = (80, 160, 320)
    costs, theta_errors = [], []
    for K in Ks:
        t = np.linspace(0.0, T_FINAL, K + 1)
        theta1_indirect = joint_velocity.evaluate(t)["theta"][0]
        warm = _direct_joint_velocity(K, theta1_indirect[1:])
        # the plain guess theta1 = pi/3: joint 1 stays, the elbow alone follows the task
        plain = _direct_joint_velocity(K, np.full(K, THETA1_0))
        # both starts end at the same discrete optimum (measured: equal to 10 digits)
        assert_allclose(plain.fun, warm.fun, rtol=1e-9)
        costs.append(min(warm.fun, plain.fun))
        theta_errors.append(np.max(np.abs(np.concatenate([[THETA1_0], plain.x]) - theta1_indirect)))
    costs = np.array(costs)
    # measured: J_80 = 0.09590789, J_160 = 0.09591633, J_320 = 0.09591844 against the indirect
    # 0.09591915: the discrete cost approximates from below, errors 1.13e-5, 2.82e-6, 7.06e-7
    errors = J_indirect - costs
    # second order: each halving of h divides the error by about 4 (measured 3.99 and 4.00)
    ratios = errors[:-1] / errors[1:]
    assert np.all((3.5 < ratios) & (ratios < 4.5)), ratios
    for J_K, J_2K in zip(costs[:-1], costs[1:], strict=True):
        # Richardson: the error of J_K is (J_2K - J_K) * 4/3; the direct optimum may undercut the
        # indirect cost by no more than that (with a 1.5 safety factor), never by more
        bound = 1.5 * (4 / 3) * abs(J_2K - J_K)
        assert J_K >= J_indirect - bound
        # and the extrapolated direct cost is the indirect one (measured: 8.5e-9 apart at 160/320,
        # below the collocation's own tolerance 1e-6): the indirect solution is the optimum
        extrapolated = (4 * J_2K - J_K) / 3
        assert_allclose(extrapolated, J_indirect, rtol=2e-6)
    # the trajectories agree too, to O(h^2): measured max |d theta1| 1.6e-3, 3.9e-4, 8.9e-5 rad
    assert theta_errors[-1] < 2e-4
    assert theta_errors[0] / theta_errors[-1] > 3.5**2


# ================================================================ problem 1: deflection
#
# Single shooting: u is piecewise linear on a grid of P pieces (its knot values are the
# unknowns); x(t) is integrated piece by piece by DOP853 through the shared reduced dynamics,
# with the running cost x^T Q x + R u^2 as a ninth state, so each cost is that of an admissible
# control of the continuous problem up to the integration tolerance: no such cost can lie below
# the continuous optimum. The minimisation is Gauss-Newton on the cost written as a sum of
# squares (Simpson on 2001 uniform points for Phi^T Phi, the exact piecewise-linear mass matrix
# for R u^2); its Jacobian comes from forward differences integrated as one batched system, so
# that every column shares the step sequence of the base solution.
#
# The grid. The indirect optimum (docs/solver.md) starts with a boundary layer, u about -8 rad/s^2
# decaying within 0.05 s, but its largest feature lies inside: u swings between -60 and +55 rad/s^2
# on 0.45 s < t < 0.95 s (measured on the indirect solution). Measured optimised direct costs
# with P = 24 pieces: graded towards t = 0 only (t = tf s^2) +5.7 % above the indirect cost,
# uniform +0.48 %, the grid below +0.32 %; with P = 40 the grid below gives +0.026 %.

SIMPSON_POINTS = 2001
_RTOL, _ATOL = 1e-8, 1e-13


def _deflection_grid(P: int) -> np.ndarray:
    """P pieces: P/8 graded (quadratically) on [0, 0.05], P/4 on [0.05, 0.4], P/2 on [0.4, 1],
    the rest on [1, 2].
    """
    n_layer, n_early, n_swing = P // 8, P // 4, P // 2
    n_late = P - n_layer - n_early - n_swing
    return np.unique(
        np.concatenate(
            [
                0.05 * np.linspace(0.0, 1.0, n_layer + 1) ** 2,
                np.linspace(0.05, 0.4, n_early + 1),
                np.linspace(0.4, 1.0, n_swing + 1),
                np.linspace(1.0, T_FINAL, n_late + 1),
            ]
        )
    )


def _piecewise_linear_mass(grid):
    """M with int u^2 dt = U^T M U for the piecewise-linear u through the knot values U."""
    M = np.zeros((grid.size, grid.size))
    for j, h in enumerate(np.diff(grid)):
        M[j : j + 2, j : j + 2] += h / 6 * np.array([[2.0, 1.0], [1.0, 2.0]])
    return M


class _Shooting:
    """Direct single shooting of the deflection problem on a given grid."""

    def __init__(self, ocp, grid):
        self.ocp, self.grid = ocp, grid
        self.N = ocp.layout.N
        self.phi_rows = ocp.layout.position_index[ocp.layout.n :]  # Phi in x
        self.t_quad = np.linspace(0.0, ocp.t_final, SIMPSON_POINTS)
        w = np.where(np.arange(SIMPSON_POINTS) % 2 == 1, 4.0, 2.0)
        w[[0, -1]] = 1.0
        self.sqrt_w = np.sqrt(w * (self.t_quad[1] - self.t_quad[0]) / 3)
        M = _piecewise_linear_mass(grid)
        self.mass_factor = np.linalg.cholesky(M).T  # M = F^T F
        # unknowns v = sqrt(diag M) U: the R u^2 term then weighs every unknown alike, however
        # unequal the pieces are
        self.scale = 1 / np.sqrt(np.diag(M))
        self.costs: list[float] = []  # every cost evaluated, in order

    def simulate(self, U):
        """Knot values U (P+1, m) -> Phi on the Simpson points (r, points, m) and the costs (m,)."""
        ocp, grid, N = self.ocp, self.grid, self.N
        Q, R = ocp.Q, float(ocp.R[0, 0])
        m = U.shape[1]

        def f(t, z):
            x = z.reshape(N + 1, m)[:N]
            j = min(max(np.searchsorted(grid, t, "right") - 1, 0), grid.size - 2)
            a = (t - grid[j]) / (grid[j + 1] - grid[j])
            u = ((1 - a) * U[j] + a * U[j + 1])[None]
            xdot = ocp.state_derivative(np.array([t]), x, u)
            running = np.einsum("im,ij,jm->m", x, Q, x) + R * u[0] ** 2
            return np.vstack([xdot, running[None]]).ravel()

        z = np.vstack([np.repeat(ocp.x0[:, None], m, axis=1), np.zeros((1, m))]).ravel()
        phi = np.empty((self.phi_rows.size, SIMPSON_POINTS, m))
        for j in range(grid.size - 1):
            # one integration per piece: u has a kink at every knot
            piece = solve_ivp(
                f,
                (grid[j], grid[j + 1]),
                z,
                method="DOP853",
                rtol=_RTOL,
                atol=_ATOL,
                dense_output=True,
            )
            assert piece.success, piece.message
            inside = (self.t_quad >= grid[j]) & (self.t_quad <= grid[j + 1])
            phi[:, inside] = (
                piece.sol(self.t_quad[inside])
                .reshape(N + 1, m, -1)[self.phi_rows]
                .transpose(0, 2, 1)
            )
            z = piece.y[:, -1]
        return phi, z.reshape(N + 1, m)[-1]

    def residuals(self, V, J_scale):
        """Residuals r with |r|^2 = J / J_scale (one column per column of V), and the costs."""
        U = self.scale[:, None] * V
        phi, costs = self.simulate(U)
        state = (self.sqrt_w[None, :, None] * phi).reshape(-1, V.shape[1])
        control = math.sqrt(float(self.ocp.R[0, 0])) * (self.mass_factor @ U)
        return np.vstack([state, control]) / math.sqrt(J_scale), costs

    def minimise(self, U_start, J_scale, max_nfev):
        def fun(v):
            r, costs = self.residuals(v[:, None], J_scale)
            self.costs.append(float(costs[0]))
            return r[:, 0]

        def jac(v):
            step = 1e-6 * np.maximum(1.0, np.abs(v))
            r, _ = self.residuals(np.hstack([v[:, None], v[:, None] + np.diag(step)]), J_scale)
            return (r[:, 1:] - r[:, :1]) / step

        result = least_squares(
            fun, U_start / self.scale, jac=jac, method="trf", x_scale="jac", max_nfev=max_nfev
        )
        r, costs = self.residuals(result.x[:, None], J_scale)
        # the Simpson / mass-matrix form the optimiser sees is the integrated cost (measured 1e-9)
        assert_allclose(np.sum(r**2) * J_scale, costs[0], rtol=1e-6)
        return float(costs[0])


@pytest.fixture(scope="module")
def deflection(paper_deflection):
    return paper_deflection


def _indirect_control_on(sol, grid):
    """The indirect optimum's u sampled at the knots."""
    return sol.evaluate(grid)["u"][0]


@pytest.mark.slow
def test_forward_simulation_reproduces_the_indirect_cost(deflection):
    """The shooting integrator and the indirect solution measure the same cost functional."""
    ocp = deflection.ocp
    N, Q, R = ocp.layout.N, ocp.Q, float(ocp.R[0, 0])

    def f(t, z):
        x = z[:N, None]
        u = ocp.control(np.array([t]), deflection.y(t))  # the indirect optimum's control law (21)
        return np.concatenate(
            [
                ocp.state_derivative(np.array([t]), x, u)[:, 0],
                [x[:, 0] @ Q @ x[:, 0] + R * u[0, 0] ** 2],
            ]
        )

    replay = solve_ivp(
        f,
        (0.0, ocp.t_final),
        np.concatenate([ocp.x0, [0.0]]),
        method="DOP853",
        rtol=1e-10,
        atol=1e-13,
    )
    # measured: 3e-10 relative; the state follows the BVP solution to about 2e-8
    assert_allclose(replay.y[-1, -1], deflection.cost["total"], rtol=1e-6)


@pytest.mark.slow
def test_deflection_direct_shooting_reaches_no_lower_cost(deflection):
    J_indirect = deflection.cost["total"]  # 1.8832e-3 (state 1.4387e-3 + control 4.444e-4)
    # |J_direct - J_indirect| below this is rounding: the cost of the indirect control integrated
    # forward matches to 3e-10 (previous test), the integration tolerance is 1e-8
    rounding = 1e-6

    # warm start on 40 pieces: the sampled optimum itself costs 2.2 x J_indirect (measured
    # 4.06e-3: the +-60 rad/s^2 swing is not piecewise linear), and Gauss-Newton brings it to
    # +0.027 % within 12 evaluations (+0.026 % when run to convergence)
    fine = _Shooting(deflection.ocp, _deflection_grid(40))
    J_fine = fine.minimise(_indirect_control_on(deflection, fine.grid), J_indirect, max_nfev=12)
    assert fine.costs[0] > 2 * J_indirect
    assert min(fine.costs) >= J_indirect * (1 - rounding), (
        "a piecewise-linear u beat the indirect optimum"
    )
    assert J_fine <= 1.005 * J_indirect

    # plain start u = 0 on 24 pieces: from 771 x the indirect cost (1.45, the coasting motion)
    # down towards it from above; measured +0.33 % after 25 evaluations (+0.32 % at convergence,
    # the same value as from the sampled optimum: one minimum in reach)
    coarse = _Shooting(deflection.ocp, _deflection_grid(24))
    J_coarse = coarse.minimise(np.zeros(coarse.grid.size), J_indirect, max_nfev=25)
    assert coarse.costs[0] > 100 * J_indirect
    assert min(coarse.costs) >= J_indirect * (1 - rounding), (
        "a piecewise-linear u beat the indirect optimum"
    )
    assert J_coarse <= 1.01 * J_indirect
    # the coarser control space ends higher: the direct costs approach the indirect one from above
    assert J_coarse > J_fine
