"""A box on the control through the minimum principle, smoothed by a barrier and driven to zero
(flexbvp.solvers.constraints.box_control, flexbvp.solvers.smoothing.smooth_out), on the
minimum-time double integrator, whose bang-bang answer is known in closed form."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st
from limit_problems import minimum_time_family, minimum_time_guess
from numpy.testing import assert_allclose

from flexbvp.solvers.constraints import ControlBox, barrier_root, box_barrier, box_control
from flexbvp.solvers.free_time import ParameterMethod
from flexbvp.solvers.settings import ContinuationSettings
from flexbvp.solvers.smoothing import SmoothingSchedule, smooth_out

finite = st.floats(-1e3, 1e3, allow_nan=False)


@given(
    g=st.lists(finite, min_size=1, max_size=20),
    r=st.floats(0.0, 1e3),
    eps=st.floats(1e-8, 10.0),
    lower=st.floats(-5.0, 4.0),
    width=st.floats(1e-3, 10.0),
)
def test_the_smoothed_law_is_the_minimiser_strictly_inside_the_box(g, r, eps, lower, width):
    box = ControlBox(np.array([lower]), np.array([lower + width]))
    gradient = np.array([g])
    u, _ = box_control(box, gradient, np.array([r]), eps)
    assert np.all(u > box.lower[0]) and np.all(u < box.upper[0])
    # the minimiser of 1/2 r u^2 + g u + eps B(u): no point of a fine grid inside the box does
    # better (a brute-force check independent of the root finder)
    grid = np.linspace(box.lower[0], box.upper[0], 4001)[1:-1][:, None]
    cost = 0.5 * r * grid**2 + gradient * grid + eps * box_barrier(box, grid.T)[0][:, None]
    at_u = 0.5 * r * u**2 + gradient * u + eps * box_barrier(box, u)[0]
    assert np.all(at_u <= cost.min(axis=0) + 1e-9 * (1 + np.abs(cost.min(axis=0))))


@given(g=st.lists(st.floats(-100, 100), min_size=1, max_size=20), r=st.floats(1e-3, 10.0))
def test_the_smoothed_law_tends_to_the_clip(g, r):
    box = ControlBox.symmetric(1.5)
    gradient = np.array([g])
    clip = box.clip(-gradient / r)
    weights = (1e-2, 1e-4, 1e-6, 1e-8)
    errors = [
        np.max(np.abs(box_control(box, gradient, np.array([r]), eps)[0] - clip)) for eps in weights
    ]
    # from (2): off the bounds u moves by O(eps); where the unconstrained law sits on a bound
    # (b = -a), -a (1 - v)^2 (1 + v) + 2 eps ~ 0, so h (1 - v) ~ sqrt(eps / r): the worst case
    assert all(e <= 5 * np.sqrt(eps / r) for e, eps in zip(errors, weights, strict=True))
    assert errors[-1] <= errors[0] + 1e-15


@given(a=st.floats(0.0, 1e3), b=st.floats(-1e3, 1e3), eps=st.floats(1e-8, 1.0))
def test_the_law_s_derivative_is_its_difference_quotient(a, b, eps):
    v, dv_db = barrier_root(a, b, eps)
    h = 1e-5 * (eps + a + abs(b))  # the law changes on the scale eps + a + |b|
    up, _ = barrier_root(a, b + h, eps)
    down, _ = barrier_root(a, b - h, eps)
    central = (up - down) / (2 * h)
    assert_allclose(dv_db, central, rtol=1e-4, atol=1e-9)


def test_without_the_weight_the_law_is_the_closed_form_barrier_law():
    # a = 0 in (2): b (1 - v^2) + 2 eps v = 0, v = -b / (eps + sqrt(eps^2 + b^2))
    b = np.linspace(-3, 3, 13)
    v, _ = barrier_root(0.0, b, 0.1)
    assert_allclose(v, -b / (0.1 + np.sqrt(0.01 + b**2)), rtol=1e-14, atol=1e-15)


def test_the_box_refuses_an_empty_interval():
    with pytest.raises(ValueError, match="component 0 has lower = 1 >= upper = 1"):
        ControlBox(np.array([1.0]), np.array([1.0]))


def test_the_schedule_refuses_a_target_above_its_start():
    with pytest.raises(ValueError, match="must be below `start`"):
        SmoothingSchedule(start=1e-3, target=1e-2)


# --------------------------------------------------------------- minimum time, |u| <= 1

X0 = 1.0
TF = 2.0 * np.sqrt(X0)  # bang-bang: u = -1 on [0, tf/2], +1 after (Bryson & Ho, sec. 7.2)


def _minimum_time(method: str, start: float, target: float, **options):
    tau, z = minimum_time_guess(X0, 2.5)
    settings = ContinuationSettings(
        method=ParameterMethod(method, 1), method_options=options, scale=None, tol=1e-8
    )
    return smooth_out(minimum_time_family(X0), SmoothingSchedule(start, target), tau, z, settings)


def _switching_time(result) -> float:
    """Where ``lambda_v`` (the law's gradient, ``u = 0`` at its zero) changes sign."""
    tau = np.linspace(0.0, 1.0, 200001)
    lam_v = result.solution.sol(tau)[3]
    k = int(np.argmax(np.sign(lam_v) != np.sign(lam_v[0])))
    root = tau[k - 1] - lam_v[k - 1] * (tau[k] - tau[k - 1]) / (lam_v[k] - lam_v[k - 1])
    return float(root * result.solution.y[4, 0])


def _expected_error(eps: float) -> float:
    """``tf(eps) - tf`` to first order. Off the switch the barrier keeps ``1 - |u|`` at about
    ``eps / |lambda_v|``, ``lambda_v = lambda_x (ts - t)``; reaching rest needs
    ``int (tf - t) u dt = -x0``, and the symmetric deficit adds ``int 2 s eps / (lambda_x s) ds
    = eps tf / lambda_x`` to it (the lever arm ``s`` cancels the ``1/s``: no log). With
    ``H = -1`` at the switch (``u = 0``, ``v = -tf/2``) ``lambda_x = 2 / tf``, so
    ``tf^2 / 4 (1 - 2 eps) = x0``: ``tf(eps) = tf / sqrt(1 - 2 eps) = tf (1 + eps + O(eps^2))``;
    the ``R = eps`` term changes ``u`` only within ``O(R)`` of the switch, an ``O(eps^2)``
    effect."""
    return TF * (1.0 / np.sqrt(1.0 - 2.0 * eps) - 1.0)


@pytest.mark.parametrize("target", [1e-2, 1e-3, 1e-4])
def test_minimum_time_by_collocation_sharpens_to_bang_bang(target):
    result = _minimum_time("collocation", 1.0, target)
    assert result.success, result.message
    assert result.reached == target
    tf = result.solution.y[4, 0]
    # tf approaches the bang-bang time from above at the predicted first-order rate
    assert_allclose(tf - TF, _expected_error(target), rtol=0.05)
    # the switch is at tf(eps) / 2 (the problem is symmetric in time about it)
    assert_allclose(_switching_time(result), tf / 2, rtol=1e-6)
    assert abs(_switching_time(result) - TF / 2) <= 1.05 * target * TF / 2
    # every node inside the box
    u = np.diff(result.solution.y[1]) / np.diff(result.solution.t) / tf
    assert np.all(np.abs(u) < 1.0 + 1e-6)


def test_minimum_time_by_shooting_agrees_with_the_closed_form():
    result = _minimum_time("shooting", 0.1, 1e-3, refinements=0, arcs=10)
    assert result.success, result.message
    tf = result.solution.y[4, 0]
    assert_allclose(tf - TF, _expected_error(1e-3), rtol=0.05)
    assert_allclose(_switching_time(result), tf / 2, rtol=1e-6)


def test_a_smoothing_that_stops_short_is_a_failure():
    # one step is all the continuation may take: it cannot reach the target from the start
    from flexbvp.solvers.step_control import StepPolicy

    tau, z = minimum_time_guess(X0, 2.5)
    settings = ContinuationSettings(
        method=ParameterMethod("collocation", 1),
        scale=None,
        policy=StepPolicy(max_steps=2),
        schedule=(1e-1, 1e-2),
    )
    result = smooth_out(minimum_time_family(X0), SmoothingSchedule(1.0, 1e-6), tau, z, settings)
    assert not result.success
    assert result.reached is not None and result.reached > result.target
