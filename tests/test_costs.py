"""The reported integrals, taken on the solution's own mesh (flexbvp.ocp.costs).

Oracle: the scalar linear-quadratic regulator

    minimise  int_0^T (q x^2 + r u^2) dt,   x' = u,   x(0) = x0,   x(T) free,

whose optimal cost is ``P(0) x0^2`` with the Riccati solution ``P(t) = sqrt(q r) tanh(sqrt(q/r)
(T - t))`` (``-P' = q - P^2 / r``, ``P(T) = 0``). At small ``r`` the optimal state falls as
``exp(-t / eps)``, ``eps = sqrt(r / q)``: a boundary layer at ``t = 0`` that a collocation mesh
resolves and uniform samples do not.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import simpson

from flexbvp.ocp.costs import integrate_on_mesh, quadrature, solution_integrals
from flexbvp.solvers import solve_bvp

Q_WEIGHT, R_WEIGHT, T_FINAL, X0 = 1.0, 1.0e-8, 1.0, 1.0
EPS = np.sqrt(R_WEIGHT / Q_WEIGHT)  # boundary-layer width 1e-4 s
EXACT_COST = np.sqrt(Q_WEIGHT * R_WEIGHT) * np.tanh(T_FINAL / EPS) * X0**2


class ScalarRegulator:
    """The regulator as flexbvp's optimal-control problem presents itself to the integrals:
    ``y = [x; lambda]``, ``u = -lambda / (2 r)`` from ``dH/du = 0``."""

    layout = SimpleNamespace(
        N=1,
        # x is a velocity-like state here: J_joint_velocity is int x^2 dt, J_deflection is 0
        state_parts=lambda x: {"theta_dot": x, "phi": np.zeros((0,) + x.shape[1:])},
    )

    def running_cost(self, t, y, R_scale=1.0):
        u = -y[1] / (2 * R_scale * R_WEIGHT)
        return Q_WEIGHT * y[0] ** 2, R_scale * R_WEIGHT * u**2


def _solved(tol=1e-10):
    def fun(t, y):
        return np.vstack([-y[1] / (2 * R_WEIGHT), -2 * Q_WEIGHT * y[0]])

    def bc(ya, yb):
        return np.array([ya[0] - X0, yb[1]])

    t = np.linspace(0.0, T_FINAL, 101)
    result = solve_bvp(fun, bc, t, np.zeros((2, t.size)), tol=tol, max_nodes=100000)
    assert result.success, result.message
    return result.solution


def test_quadrature_integrates_polynomials_of_degree_9_exactly_on_an_uneven_mesh():
    mesh = np.array([0.0, 0.1, 0.15, 0.7, 0.7, 1.3])  # a repeated node gets zero weight
    nodes, weights = quadrature(mesh)
    for degree in range(10):
        exact = (1.3 ** (degree + 1)) / (degree + 1)
        assert_allclose(weights @ nodes**degree, exact, rtol=1e-13)
    with pytest.raises(ValueError, match="non-decreasing"):
        quadrature([0.0, 1.0, 0.5])


def test_the_regulator_cost_on_the_mesh_agrees_with_the_closed_form():
    solution = _solved()
    integrals = solution_integrals(ScalarRegulator(), solution)
    # The mesh rule integrates the interpolant: its cost is the closed form to the solve's
    # accuracy (tol 1e-10), across a boundary layer 1e-4 s wide.
    assert_allclose(integrals.total, EXACT_COST, rtol=1e-8)
    # Along the optimum the state and control costs are equal (the layer is exp(-2t/eps) in
    # both: q x^2 = r u^2 when u = -x / eps): a second closed form, per term.
    assert_allclose(integrals.state, EXACT_COST / 2, rtol=1e-8)
    assert_allclose(integrals.control, EXACT_COST / 2, rtol=1e-8)
    assert_allclose(integrals.J_joint_velocity, EXACT_COST / (2 * Q_WEIGHT), rtol=1e-8)
    assert integrals.J_deflection == 0.0


def test_uniform_simpson_misses_the_boundary_layer():
    """The rule the results used before: Simpson's on 4001 uniform points of the same
    interpolant, off by far more than the solve's accuracy."""
    solution = _solved()
    t = np.linspace(0.0, T_FINAL, 4001)
    state, control = ScalarRegulator().running_cost(t, solution.sol(t))
    uniform = simpson(state + control, x=t)
    assert abs(uniform / EXACT_COST - 1) > 1e-3


def test_integrate_on_mesh_takes_several_integrands_at_once_and_in_chunks(monkeypatch):
    import flexbvp.ocp.costs as costs

    monkeypatch.setattr(costs, "_CHUNK", 7)  # many chunks, an uneven last one
    mesh = np.linspace(0.0, np.pi, 13)
    values = integrate_on_mesh(
        mesh, lambda t: np.vstack([np.sin(t), np.cos(t)]), lambda t, y: np.vstack([y[0], y[1] ** 2])
    )
    assert_allclose(values, [2.0, np.pi / 2], rtol=1e-10)
