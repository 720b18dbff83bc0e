"""flexbvp.direct with limits: the transcribed inequalities and the interior point.

Oracles:

- closed forms: a convex QP and an NLP with a curved inequality, whose optima and multipliers
  follow from their KKT conditions by hand;
- central differences (tests/finite_differences.py) for the inequalities' exact Jacobian and
  curvature on problem 1 (a torque, an acceleration and a tip-deflection limit);
- the independent direct method of benchmarks/direct_casadi.py (CasADi + IPOPT, Hermite-Simpson,
  Richardson over 800 and 1600 intervals): problem 1 with the torque of joint 1 bounded at 0.8
  and 0.6 of the unconstrained peak, as tests/data/limits_reference.json records it; here the
  trapezoidal transcription's Richardson extrapolation (order 2) over 400 and 800 intervals;
- the KKT conditions themselves (primal and dual feasibility, complementarity) over random
  boxes on a double integrator (hypothesis).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import scipy.sparse as sp
from finite_differences import central_differences
from hypothesis import given, settings
from hypothesis import strategies as st

from flexbvp.direct import solve_direct, start_point, uniform_mesh
from flexbvp.direct.inequalities import TranscribedLimits
from flexbvp.direct.interior_point import interior_point
from flexbvp.direct.transcription import Transcription
from flexbvp.ocp.limits import LimitItem

REFERENCE = Path(__file__).resolve().parent / "data" / "limits_reference.json"


# closed forms ---------------------------------------------------------------------------------
def _linear(rows):
    matrix = sp.csr_matrix(np.atleast_2d(rows))
    return lambda z: (matrix @ z, matrix)


def test_convex_qp_with_a_binding_bound_has_its_closed_form_optimum():
    # min 1/2 |z|^2  s.t.  z1 + z2 = 1,  z1 >= 0.8: without the bound (0.5, 0.5); with it the
    # bound is active, z = (0.8, 0.2), and z + lambda [1, 1] - y [1, 0] = 0 gives
    # lambda = -0.2, y = 0.6
    equality = _linear([1.0, 1.0])

    def constraints(z):
        c, A = equality(z)
        return c - 1.0, A

    def inequalities(z):
        return np.array([0.8 - z[0]]), sp.csr_matrix([[-1.0, 0.0]])

    result = interior_point(
        sp.identity(2),
        constraints,
        lambda z: constraints(z)[0],
        inequalities,
        lambda z: inequalities(z)[0],
        np.zeros(2),
    )
    assert result.success, result.message
    np.testing.assert_allclose(result.z, [0.8, 0.2], atol=1e-9)
    np.testing.assert_allclose(result.multipliers, [-0.2], atol=1e-8)
    np.testing.assert_allclose(result.inequality_multipliers, [0.6], atol=1e-8)


def test_curved_inequality_with_its_curvature_has_its_closed_form_optimum():
    # min 1/2 |z|^2  s.t.  z1 + z2 = 2,  z1^2 <= 0.25: the free optimum (1, 1) leaves the
    # bound; at (0.5, 1.5): z2 + lambda = 0 -> lambda = -1.5, z1 + lambda + 2 y z1 = 0 -> y = 1.
    # From a start beyond the bound on the other side (z1 = -2), with the bound's curvature.
    def constraints(z):
        return np.array([z[0] + z[1] - 2.0]), sp.csr_matrix([[1.0, 1.0]])

    def inequalities(z):
        return np.array([z[0] ** 2 - 0.25]), sp.csr_matrix([[2.0 * z[0], 0.0]])

    result = interior_point(
        sp.identity(2),
        constraints,
        lambda z: constraints(z)[0],
        inequalities,
        lambda z: inequalities(z)[0],
        np.array([2.0, 0.0]),
        curvature=lambda z, lam: sp.csr_matrix((2, 2)),
        inequality_curvature=lambda z, y: sp.diags([2.0 * y[0], 0.0]),
    )
    assert result.success, result.message
    np.testing.assert_allclose(result.z, [0.5, 1.5], atol=1e-9)
    np.testing.assert_allclose(result.multipliers, [-1.5], atol=1e-8)
    np.testing.assert_allclose(result.inequality_multipliers, [1.0], atol=1e-8)
    assert result.max_inequality <= 1e-10


# problem 1 -------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def reference() -> dict:
    return json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]


def _limited_planning(limits):
    from flexbvp import load_example
    from flexbvp.planner import build

    problem = dataclasses.replace(load_example("paper-deflection"), limits=limits)
    return build(problem)


@pytest.fixture(scope="module")
def torque_planning(reference):
    from flexbvp.config.schema import Limits

    return _limited_planning(Limits(torque=tuple(reference["p1-torque-0.8"]["limits"]["torque"])))


def test_inequality_derivatives_match_central_differences_on_problem_1():
    from flexbvp.config.schema import Limits

    planning = _limited_planning(
        Limits(torque=(40.0, (-0.5, 0.7)), acceleration=(3.0,), tip_deflection=(0.03,))
    )
    ocp = planning.ocp
    t = uniform_mesh(ocp.t_final, 12)
    nlp = Transcription(ocp, t)
    x, u = start_point(planning, t, "random-3")
    limits = TranscribedLimits(nlp, ocp.items)
    assert {item.kind for item in limits.items} == {"torque", "acceleration", "tip_deflection"}
    z = nlp.pack(x, u)
    W = np.vstack([x, u])  # (N + nu, m): node k's unknowns in column k
    count, width, m = limits.count, nlp.width, nlp.m

    def per_node(values):
        return values.reshape(m, count).T  # (count, m)

    g, G = limits.jacobian(z)
    np.testing.assert_allclose(g, limits.values(z), rtol=1e-13, atol=1e-13)
    blocks = _node_blocks(G, count, width, m)
    assert G.nnz <= blocks.size  # nothing outside the nodes' blocks
    numeric = central_differences(
        lambda W_: per_node(limits.values(nlp.pack(*_split(W_, nlp)))), W, floor=1e-2
    )
    np.testing.assert_allclose(
        blocks, np.moveaxis(numeric, -1, 0), rtol=1e-6, atol=1e-6 * np.max(np.abs(blocks))
    )

    y = np.random.default_rng(0).uniform(0.1, 2.0, size=limits.num_inequalities)

    def weighted_gradient(W_):
        _, G_ = limits.jacobian(nlp.pack(*_split(W_, nlp)))
        return (G_.T @ y).reshape(m, width).T  # (width, m)

    curvature = limits.curvature(z, y)
    hess_blocks = _node_blocks(curvature, width, width, m)
    numeric = central_differences(weighted_gradient, W, relative=1e-5, floor=1e-2)
    scale = np.max(np.abs(hess_blocks))
    np.testing.assert_allclose(hess_blocks, np.moveaxis(numeric, -1, 0), atol=1e-5 * scale)
    np.testing.assert_allclose(hess_blocks, np.swapaxes(hess_blocks, 1, 2), atol=1e-12 * scale)


def _node_blocks(matrix, rows: int, cols: int, m: int) -> np.ndarray:
    """The diagonal blocks of ``matrix``, node after node, shape (m, rows, cols)."""
    matrix = sp.csr_matrix(matrix)
    return np.array(
        [matrix[k * rows : (k + 1) * rows, k * cols : (k + 1) * cols].toarray() for k in range(m)]
    )


def _split(W, nlp):
    return W[: nlp.N], W[nlp.N :]


def _direct_under_torque(planning, intervals: int):
    """The unconstrained trapezoidal optimum from the coasting start, then the limited one from
    it (outside the bound)."""
    ocp = planning.ocp
    t = uniform_mesh(ocp.t_final, intervals)
    x, u = start_point(planning, t, "coasting")
    free = solve_direct(ocp, t, x, u)
    assert free.success, free.message
    return free, solve_direct(ocp, t, free.x, free.u, limits=ocp.items)


@pytest.mark.parametrize("case", ["p1-torque-0.8", "p1-torque-0.6"])
def test_problem_1_under_a_binding_torque_bound_agrees_with_the_casadi_direct_method(
    reference, case
):
    from flexbvp.config.schema import Limits

    recorded = reference[case]
    planning = _limited_planning(Limits(torque=tuple(recorded["limits"]["torque"])))
    (item,) = planning.ocp.items
    costs = []
    for intervals in (400, 800):
        free, limited = _direct_under_torque(planning, intervals)
        assert limited.success, limited.message
        z = limited.transcription.pack(limited.x, limited.u)
        torque = limited.limits.limit_values(z)[item]
        # the start went beyond the bound; the result keeps it at every node, and binds
        free_torque = limited.limits.limit_values(free.transcription.pack(free.x, free.u))[item]
        assert np.max(np.abs(free_torque)) > item.upper * 1.2
        assert np.max(np.abs(torque)) <= item.upper * (1 + 1e-12)
        assert np.max(np.abs(torque)) >= item.upper * (1 - 1e-6)
        assert limited.cost > free.cost
        costs.append(limited.cost)
    # the trapezoid's cost converges at order 2: Richardson over the mesh ratio 2
    extrapolated = costs[1] + (costs[1] - costs[0]) / 3.0
    assert extrapolated == pytest.approx(recorded["cost"], rel=1e-5)


# random boxes on a double integrator ----------------------------------------------------------
class DoubleIntegrator:
    """``p'' = u`` from rest at 0 to rest at 1 in 1 s, cost ``int (1e-2 p^2 + u^2) dt``: without
    limits ``u`` peaks near 6 and ``p'`` near 1.5, so boxes below those bind."""

    Q = np.diag([1e-2, 0.0])
    R = np.array([[1.0]])
    x0 = np.zeros(2)
    t_final = 1.0
    final = {0: 1.0, 1: 0.0}

    def state_derivative(self, t, x, u):
        return np.vstack([x[1], u[0]])

    def state_derivative_jacobians(self, t, x, u):
        m = x.shape[1]
        f_x = np.zeros((2, 2, m))
        f_x[0, 1] = 1.0
        f_u = np.zeros((2, 1, m))
        f_u[1, 0] = 1.0
        return f_x, f_u


def _box(kind, lower, upper, row=None):
    size = 0.5 * (upper - lower)
    return LimitItem(kind, 0, float(lower), float(upper), float(size), row)


@settings(max_examples=15)
@given(
    u_lower=st.floats(5.5, 9.0),
    u_upper=st.floats(5.5, 9.0),
    v_upper=st.floats(1.4, 2.0),
)
def test_random_boxes_on_a_double_integrator_end_at_a_kkt_point(u_lower, u_upper, v_upper):
    problem = DoubleIntegrator()
    t = uniform_mesh(1.0, 40)
    items = (
        _box("acceleration", -u_lower, u_upper),
        _box("joint_velocity", -0.5, v_upper, np.array([0.0, 1.0])),
    )
    start = np.zeros((2, t.size)), np.zeros((1, t.size))
    solution = solve_direct(problem, t, *start, limits=items)
    assert solution.success, solution.message
    nlp, limits = solution.transcription, solution.limits
    z = nlp.pack(solution.x, solution.u)
    c, A = nlp.constraints(z)
    g, G = limits.jacobian(z)
    y = solution.limit_multipliers
    # primal feasibility
    assert np.max(np.abs(c)) <= 1e-10
    assert np.max(g) <= 1e-10
    # dual feasibility: stationarity of J + lambda^T c + y^T g, and y >= 0
    gradient = nlp.hessian @ z
    residual = gradient + A.T @ solution.multipliers + G.T @ y
    assert np.max(np.abs(residual)) <= 1e-8 * np.max(np.abs(gradient))
    assert np.all(y >= 0.0)
    # complementarity: y_i g_i = 0 to the last barrier parameter (a tiny part of the cost)
    assert np.sum(np.abs(y * g)) <= 1e-8 * solution.cost
    # the unconstrained optimum on the same mesh is beyond some box: the limited one costs more
    free = solve_direct(problem, t, *start)
    free_g = limits.values(nlp.pack(free.x, free.u))
    if np.max(free_g) > 1e-6:
        assert solution.cost > free.cost
        assert np.max(y) > 0.0
    else:
        assert solution.cost == pytest.approx(free.cost, rel=1e-8)


def test_problem_1_under_2_newton_metres_from_35_times_beyond_converges_to_the_indirect_optimum():
    # |tau_1| <= 2 N m where the unconstrained optimum peaks at 70.16: the cost rises 250-fold.
    # Reference: flexbvp's indirect optimum at this bound, 0.4726079285
    # (benchmarks/results/sweep_limits.md); the trapezoid's own error at 200 intervals is
    # O(h^2), measured 1.3e-4 relative, below the 3e-4 asked here.
    from flexbvp.config.schema import Limits

    planning = _limited_planning(Limits(torque=(2.0, None)))
    (item,) = planning.ocp.items
    free, limited = _direct_under_torque(planning, 200)
    assert limited.success, limited.message
    torque = limited.limits.limit_values(limited.transcription.pack(limited.x, limited.u))[item]
    assert np.max(np.abs(torque)) <= 2.0 * (1 + 1e-12)
    assert limited.cost == pytest.approx(0.4726079285, rel=3e-4)
