"""A pure state constraint of order 2 by the interior penalty ``eps / G`` driven to zero
(flexbvp.solvers.constraints.inverse_penalty, flexbvp.solvers.smoothing.smooth_out), on the
Bryson-Denham problem, whose three cases of the bound have closed-form optima."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from limit_problems import bryson_denham, bryson_denham_cost, bryson_denham_guess
from numpy.testing import assert_allclose

from flexbvp.solvers.constraints import inverse_penalty
from flexbvp.solvers.settings import ContinuationSettings
from flexbvp.solvers.smoothing import SmoothingSchedule, smooth_out

#: The three cases: unconstrained (l >= 1/4), a touch at t = 1/2, a boundary arc (l <= 1/6).
LIMITS = (0.3, 0.2, 0.1)


@given(G=st.floats(1e-6, 1e6), eps=st.floats(1e-12, 1.0))
def test_the_penalty_s_derivatives_are_its_difference_quotients(G, eps):
    P, dP, d2P = inverse_penalty(G, eps)
    h = 1e-6 * G
    up, down = inverse_penalty(G + h, eps), inverse_penalty(G - h, eps)
    assert_allclose(dP, (up[0] - down[0]) / (2 * h), rtol=1e-6)
    assert_allclose(d2P, (up[1] - down[1]) / (2 * h), rtol=1e-6)
    assert P > 0


def test_the_penalty_is_infinite_outside():
    P, dP, _ = inverse_penalty(np.array([-1.0, 0.0, 1.0]), 1e-3)
    assert np.all(np.isinf(P[:2])) and P[2] == 1e-3


def _solve(limit: float, method: str, target: float):
    t, y = bryson_denham_guess(limit)
    options = {"refinements": 0} if method == "shooting" else {}
    settings = ContinuationSettings(method=method, method_options=options, tol=1e-8)
    family = lambda eps: bryson_denham(limit, eps)  # noqa: E731
    return smooth_out(family, SmoothingSchedule(1e-2, target), t, y, settings)


def _cost_and_peak(result) -> tuple[float, float]:
    """``1/2 int u^2`` (``u = -lambda_v``, without the penalty) and ``max x``, on a fine grid."""
    t = np.linspace(0.0, 1.0, 200001)
    y = result.solution.sol(t)
    return 0.5 * np.trapezoid(y[3] ** 2, t), float(np.max(y[0]))


@pytest.mark.parametrize("limit", LIMITS)
def test_bryson_denham_by_collocation_reaches_the_closed_form(limit):
    expected = bryson_denham_cost(limit)
    costs = []
    for target in (1e-6, 1e-8):
        result = _solve(limit, "collocation", target)
        assert result.success, result.message
        assert result.reached == target
        cost, peak = _cost_and_peak(result)
        # the penalised extremal is strictly feasible, so its cost is no lower than the optimum
        assert peak < limit
        assert cost >= expected * (1 - 1e-9)
        costs.append(cost)
    # measured: the cost error falls like eps^0.6 with the constraint active (x 15 per x 100)
    assert_allclose(costs[-1], expected, rtol=1e-4)
    if limit < 0.25:
        assert costs[-1] - expected < (costs[0] - expected) / 10


def test_the_boundary_arc_starts_at_3l():
    limit = 0.1
    result = _solve(limit, "collocation", 1e-10)
    assert result.success, result.message
    t = np.linspace(0.0, 1.0, 200001)
    x = result.solution.sol(t)[0]
    # the exact extremal: a cubic up to the junction 3 l, the arc x = l, the mirror image after
    arc = np.minimum(t, 1 - t) < 3 * limit
    exact = np.where(arc, limit * (1 - (1 - np.minimum(t, 1 - t) / (3 * limit)) ** 3), limit)
    assert np.max(np.abs(x - exact)) < 1e-4  # measured 2.8e-5, falling like eps^(1/3)
    # the junction seen by the penalised solution: where the margin first falls to twice its
    # smallest value (measured 3l - 0.0035, converging like eps^0.2)
    margin = limit - x
    junction = t[int(np.argmax(margin <= 2 * margin.min()))]
    assert abs(junction - 3 * limit) < 0.005
    assert abs((1 - t[::-1][int(np.argmax(margin[::-1] <= 2 * margin.min()))]) - 3 * limit) < 0.005


@pytest.mark.parametrize("limit", LIMITS)
def test_bryson_denham_by_shooting_agrees_with_collocation_and_the_closed_form(limit):
    shot = _solve(limit, "shooting", 1e-6)
    assert shot.success, shot.message
    assert shot.reached == 1e-6
    cost, peak = _cost_and_peak(shot)
    assert peak < limit
    collocated, _ = _cost_and_peak(_solve(limit, "collocation", 1e-6))
    assert_allclose(cost, collocated, rtol=1e-7)
    assert_allclose(cost, bryson_denham_cost(limit), rtol=1e-3)
