"""The interior point's elastic mode (flexbvp.direct.interior_point, ``elastic``) and the
relaxation of the limits it calls for (flexbvp.search.least_violation).

Oracles:

- closed forms: small QPs whose l1 elastic solutions follow by hand from their KKT conditions
  (where the rows cannot all be kept, and where the penalty is below the multiplier, so that the
  penalty is not exact);
- linear programs solved by SciPy's HiGHS (an independent method) on the trapezoidal double
  integrator rest to rest with ``|u| <= U`` too small: the least weighted l1 violation, which
  the elastic plan must attain to within the cost over the penalty, and the least bound that
  any plan needs (close to the closed form ``4 D / T^2`` of the continuous problem), which the
  elastic plan must reach;
- a property (hypothesis): a box that contains a feasible plan is kept, the elastic plan being
  the plain interior point's optimum.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.optimize import linprog
from test_direct_inequalities import DoubleIntegrator, _box

from flexbvp.direct import solve_direct, uniform_mesh
from flexbvp.direct.interior_point import interior_point
from flexbvp.direct.transcription import trapezoid_weights
from flexbvp.ocp.limits import LimitItem
from flexbvp.search.least_violation import RELAXATION_MARGIN, Relaxation


def _qp(equality_value, rows, bounds, weights, elastic):
    """``min 1/2 |z|^2  s.t.  z1 + z2 = equality_value,  rows z <= bounds`` from 0."""
    matrix = sp.csr_matrix(np.atleast_2d(rows))

    def constraints(z):
        return np.array([z[0] + z[1] - equality_value]), sp.csr_matrix([[1.0, 1.0]])

    def inequalities(z):
        return matrix @ z - bounds, matrix

    return interior_point(
        sp.identity(2),
        constraints,
        lambda z: constraints(z)[0],
        inequalities,
        lambda z: inequalities(z)[0],
        np.zeros(2),
        weights=np.asarray(weights, dtype=float),
        elastic=elastic,
    )


# closed forms ---------------------------------------------------------------------------------
def test_rows_that_cannot_all_be_kept_are_left_by_the_cheapest_elastic_variable():
    # z1 + z2 = 2, z1 <= 0.5, z2 <= 0.5 (at most 1 together): one unit must be given up. With
    # weights (1, 2) the cheaper row 1 takes it all: z = (1.5, 0.5), v = (1, 0). KKT by hand, at
    # rho = 10: v1 > 0 makes y1 = rho w1 = 10; z1 + lambda + y1 = 0 -> lambda = -11.5;
    # z2 + lambda + y2 = 0 -> y2 = 11, inside [0, rho w2 = 20] as v2 = 0 requires.
    result = _qp(2.0, np.eye(2), np.array([0.5, 0.5]), [1.0, 2.0], elastic=10.0)
    assert result.success, result.message
    np.testing.assert_allclose(result.z, [1.5, 0.5], atol=1e-8)
    np.testing.assert_allclose(result.elastic, [1.0, 0.0], atol=1e-8)
    np.testing.assert_allclose(result.inequality_multipliers, [10.0, 11.0], rtol=1e-7)
    np.testing.assert_allclose(result.multipliers, [-11.5], rtol=1e-7)


def test_equal_weights_share_the_violation_the_cost_decides_how():
    # the same rows at weights (1, 1): any v1 + v2 = 1 is the least violation, and the cost
    # 1/2 |z|^2 takes z = (1, 1), v = (1/2, 1/2); then y = (rho, rho), lambda = -1 - rho
    result = _qp(2.0, np.eye(2), np.array([0.5, 0.5]), [1.0, 1.0], elastic=10.0)
    assert result.success, result.message
    np.testing.assert_allclose(result.z, [1.0, 1.0], atol=1e-8)
    np.testing.assert_allclose(result.elastic, [0.5, 0.5], atol=1e-8)
    np.testing.assert_allclose(result.multipliers, [-11.0], rtol=1e-7)


@pytest.mark.parametrize(
    ("rho", "z1", "v"),
    [
        # exact: rho above the multiplier 0.6 of the kept problem, whose optimum is returned
        (10.0, 0.8, 0.0),
        # not exact: min 1/2 z1^2 + 1/2 (1 - z1)^2 + rho (0.8 - z1) gives z1 = (1 + rho) / 2
        (0.5, 0.75, 0.05),
    ],
)
def test_the_penalty_is_exact_only_above_the_multiplier(rho, z1, v):
    # z1 + z2 = 1, z1 >= 0.8: kept, z = (0.8, 0.2) with y = 0.6 (the closed form of
    # tests/test_direct_inequalities.py)
    result = _qp(1.0, [[-1.0, 0.0]], np.array([-0.8]), [1.0], elastic=rho)
    assert result.success, result.message
    np.testing.assert_allclose(result.z, [z1, 1.0 - z1], atol=1e-8)
    np.testing.assert_allclose(result.elastic, [v], atol=1e-8)


def test_a_penalty_that_is_not_positive_is_refused():
    with pytest.raises(ValueError, match="elastic is expected to be a positive penalty"):
        _qp(1.0, [[-1.0, 0.0]], np.array([-0.8]), [1.0], elastic=0.0)


# the double integrator against linear programs ------------------------------------------------
def _trapezoid_rest_to_rest(t):
    """The equalities of the trapezoidal double integrator ``p'' = u`` from rest at 0 to rest at
    1 on ``t``, in the unknowns ``[p (m), q (m), u (m)]``: ``(A_eq, b_eq)``."""
    m = t.size
    h = np.diff(t)
    rows, rhs = [], []

    def row():
        return np.zeros(3 * m)

    for k in range(m - 1):
        velocity = row()  # q_(k+1) - q_k - h/2 (u_k + u_(k+1)) = 0
        velocity[m + k + 1], velocity[m + k] = 1.0, -1.0
        velocity[2 * m + k] = velocity[2 * m + k + 1] = -h[k] / 2
        position = row()  # p_(k+1) - p_k - h/2 (q_k + q_(k+1)) = 0
        position[k + 1], position[k] = 1.0, -1.0
        position[m + k] = position[m + k + 1] = -h[k] / 2
        rows += [velocity, position]
        rhs += [0.0, 0.0]
    for index, value in ((0, 0.0), (m, 0.0), (m - 1, 1.0), (2 * m - 1, 0.0)):
        fixed = row()
        fixed[index] = 1.0
        rows.append(fixed)
        rhs.append(value)
    return np.array(rows), np.array(rhs)


def _least_l1_violation(t, bound):
    """``min sum_k w_k (v+_k + v-_k)`` over plans with ``v+-_k >= (+-u_k - U) / U``, ``v >= 0``
    (the elastic rows of a symmetric acceleration limit ``U``, in parts of its size, weighted by
    each node's share of the time), and a plan that attains it, ``(p, u)``."""
    m = t.size
    A_eq, b_eq = _trapezoid_rest_to_rest(t)
    A_eq = np.hstack([A_eq, np.zeros((A_eq.shape[0], 2 * m))])
    w = trapezoid_weights(t) / t[-1]
    cost = np.concatenate([np.zeros(3 * m), w, w])
    upper = np.zeros((m, 5 * m))  # u_k / U - v+_k <= 1, -u_k / U - v-_k <= 1
    lower = np.zeros((m, 5 * m))
    for k in range(m):
        upper[k, 2 * m + k], upper[k, 3 * m + k] = 1.0 / bound, -1.0
        lower[k, 2 * m + k], lower[k, 4 * m + k] = -1.0 / bound, -1.0
    free = [(None, None)] * (3 * m) + [(0.0, None)] * (2 * m)
    lp = linprog(
        cost,
        A_ub=np.vstack([upper, lower]),
        b_ub=np.ones(2 * m),
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=free,
        method="highs",
    )
    assert lp.status == 0, lp.message
    return lp.fun, lp.x[:m], lp.x[2 * m : 3 * m]


def _least_bound(t):
    """``min B`` over plans with ``|u_k| <= B`` at every node."""
    m = t.size
    A_eq, b_eq = _trapezoid_rest_to_rest(t)
    A_eq = np.hstack([A_eq, np.zeros((A_eq.shape[0], 1))])
    cost = np.zeros(3 * m + 1)
    cost[-1] = 1.0
    box = np.zeros((2 * m, 3 * m + 1))
    for k in range(m):
        box[k, 2 * m + k], box[k, -1] = 1.0, -1.0
        box[m + k, 2 * m + k], box[m + k, -1] = -1.0, -1.0
    lp = linprog(
        cost,
        A_ub=box,
        b_ub=np.zeros(2 * m),
        A_eq=A_eq,
        b_eq=b_eq,
        bounds=[(None, None)] * (3 * m + 1),
        method="highs",
    )
    assert lp.status == 0, lp.message
    return lp.fun


def test_an_acceleration_box_too_small_for_rest_to_rest_gives_the_least_l1_violation():
    # D = 1 m in T = 1 s needs |u| up to 4 D / T^2 = 4 (bang-bang); the box is |u| <= 3
    problem = DoubleIntegrator()
    t = uniform_mesh(1.0, 40)
    bound = 3.0
    item = _box("acceleration", -bound, bound)
    start = np.zeros((2, t.size)), np.zeros((1, t.size))
    assert not solve_direct(problem, t, *start, limits=(item,)).success
    elastic = 1e4
    plan = solve_direct(problem, t, *start, limits=(item,), elastic=elastic)
    assert plan.success, plan.message
    nlp = plan.transcription
    z = nlp.pack(plan.x, plan.u)
    assert np.max(np.abs(nlp.constraint_values(z))) <= 1e-10
    # its weighted violation is the least: P* <= P <= P* + J_lp / rho (the elastic plan
    # minimises J + rho P, and the LP's plan is one of its candidates; rho = elastic * 1 here,
    # the start's cost being 0)
    least, p_lp, u_lp = _least_l1_violation(t, bound)
    lp_cost = float(trapezoid_weights(t) @ (1e-2 * p_lp**2 + u_lp**2))
    violation = np.maximum(np.abs(plan.u[0]) - bound, 0.0) / bound
    weighted = float(trapezoid_weights(t) @ violation / t[-1])
    assert least <= weighted * (1 + 1e-8) + 1e-12
    assert weighted <= least + lp_cost / elastic
    # and it needs at least the least bound any plan needs (near the continuous 4 D / T^2)
    least_bound = _least_bound(t)
    assert least_bound == pytest.approx(4.0, rel=0.1)
    assert np.max(np.abs(plan.u)) >= least_bound * (1 - 1e-9)
    # the relaxation: the upper and lower sides both left, each moved out to the plan's peak
    relaxation = Relaxation.of_plan((item,), plan.limits.limit_values(z))
    peak, least_u = float(np.max(plan.u)), float(np.min(plan.u))
    assert [(s.side, s.asked) for s in relaxation.left] == [("upper", 3.0), ("lower", -3.0)]
    (relaxed,) = relaxation.relaxed
    assert relaxed.upper == pytest.approx(peak + RELAXATION_MARGIN * (peak - 3.0), rel=1e-12)
    assert relaxed.lower == pytest.approx(least_u - RELAXATION_MARGIN * (-3.0 - least_u))
    # the plan keeps the relaxed limits at every node
    assert np.all(plan.u[0] <= relaxed.upper) and np.all(plan.u[0] >= relaxed.lower)


@settings(max_examples=10, deadline=None)
@given(lower=st.floats(4.6, 9.0), upper=st.floats(4.6, 9.0))
def test_a_box_that_holds_a_feasible_plan_is_kept_by_the_elastic_mode(lower, upper):
    # rest to rest over D = 1 in T = 1 with u in [-a, b] is feasible iff a b / (a + b) >= 2 D /
    # T^2 (accelerate at b, brake at a); a, b >= 4.6 give 2.3 >= 2, a margin over the mesh's
    # own error
    assert lower * upper / (lower + upper) >= 2.0
    problem = DoubleIntegrator()
    t = uniform_mesh(1.0, 40)
    items = (_box("acceleration", -lower, upper),)
    start = np.zeros((2, t.size)), np.zeros((1, t.size))
    kept = solve_direct(problem, t, *start, limits=items)
    plan = solve_direct(problem, t, *start, limits=items, elastic=1e4)
    assert kept.success and plan.success, (kept.message, plan.message)
    z = plan.transcription.pack(plan.x, plan.u)
    assert np.max(plan.limits.values(z)) <= 1e-10
    assert plan.cost == pytest.approx(kept.cost, rel=1e-7)
    relaxation = Relaxation.of_plan(items, plan.limits.limit_values(z))
    assert not relaxation.any and relaxation.relaxed[0].upper == upper


def test_the_relaxation_names_each_side_left_with_its_unit():
    item = LimitItem("torque", 0, -0.1, 0.1, 0.1)
    relaxation = Relaxation.of_plan((item,), {item: np.array([-0.05, 0.2, 0.29])})
    (left,) = relaxation.left
    assert left.side == "upper" and left.relaxed == pytest.approx(0.29 + RELAXATION_MARGIN * 0.19)
    assert relaxation.describe({"torque": "N m"}) == (
        "limits.torque.0: asked at most 0.1 N m, the least-violating plan reaches 0.29019 N m"
    )
    record = relaxation.record()
    assert record["kind"] == "least-violating"
    assert record["asked_limits"] == {"limits.torque.0": [-0.1, 0.1]}
    assert record["relaxed_limits"]["limits.torque.0"] == [-0.1, pytest.approx(0.29019)]
