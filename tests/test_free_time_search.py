"""The free-final-time search (flexbvp.search.free_time.solve_free_time) against closed forms:
the rest-to-rest double integrator with a time weight (interior optimum and each bound of the
range), and the minimum-time double integrator with ``|u| <= 1`` through the eps smoothing."""

from __future__ import annotations

import numpy as np
import pytest
from limit_problems import minimum_time_double_integrator, minimum_time_guess
from numpy.testing import assert_allclose

from flexbvp.diagnostics import STATUS_LIMITS
from flexbvp.search.free_time import (
    STATUS_FIXED_TIME,
    fixed_final_time,
    solve_free_time,
)
from flexbvp.solvers.free_time import AutonomousProblem
from flexbvp.solvers.settings import ContinuationSettings
from flexbvp.solvers.smoothing import SmoothingSchedule
from flexbvp.solvers.step_control import StepPolicy

METHODS = ["collocation", "shooting"]

# ---------------------------------------------------- rest to rest, cost w tf + 1/2 int u^2

D = 1.5  # the distance


def tf_optimal(w: float) -> float:
    """The optimum of ``w tf + 1/2 int u^2 dt`` for ``x'' = u`` from rest at ``D`` to rest at 0.

    For a fixed ``T`` the minimum-energy motion has ``u`` linear in ``t`` (the costate
    ``lambda_v`` is linear, ``u = -lambda_v``): ``x = D (1 - 3 s^2 + 2 s^3)``, ``s = t / T``,
    so ``u = x'' = D (12 s - 6) / T^2`` and ``1/2 int_0^T u^2 dt = (D^2 / (2 T^3)) int_0^1
    (12 s - 6)^2 ds = (D^2 / (2 T^3)) * 12 = 6 D^2 / T^3 = J(T)``. The total ``w T + J(T)`` is
    stationary where ``w = -J'(T) = 18 D^2 / T^4``: ``tf* = (18 D^2 / w)^(1/4)``, a minimum
    (``J'' > 0``). ``J'(T)`` is also the Hamiltonian of the fixed-``T`` extremal, so at a bound
    ``T`` of the range ``w + H(T) = w - 18 D^2 / T^4``, the KKT multiplier's sign.
    """
    return (18.0 * D**2 / w) ** 0.25


def slope(w: float, T: float) -> float:
    """``w + J'(T)`` (see :func:`tf_optimal`)."""
    return w - 18.0 * D**2 / T**4


def rest_to_rest() -> AutonomousProblem:
    """``y = [x, v, lambda_x, lambda_v]``, ``u = -lambda_v``,
    ``H = 1/2 u^2 + lambda_x v + lambda_v u``."""

    def fun(y):
        return np.vstack([y[1], -y[3], 0 * y[0], -y[2]])

    def fun_jac(y):
        jac = np.zeros((4, 4, y.shape[1]))
        jac[0, 1], jac[1, 3], jac[3, 2] = 1.0, -1.0, -1.0
        return jac

    def bc(ya, yb):
        return np.array([ya[0] - D, ya[1], yb[0], yb[1]])

    def bc_jac(ya, yb):
        dya, dyb = np.zeros((4, 4)), np.zeros((4, 4))
        dya[0, 0] = dya[1, 1] = dyb[2, 0] = dyb[3, 1] = 1.0
        return dya, dyb

    def hamiltonian(y):
        u = -y[3]
        return 0.5 * u**2 + y[2] * y[1] + y[3] * u, np.vstack([0 * y[0], y[2], y[1], u])

    return AutonomousProblem(fun, fun_jac, bc, bc_jac, hamiltonian, 4)


def coarse_start(t_guess: float, m: int = 11):
    """A rest-to-rest cubic with zero costates: not a solution of anything."""
    t = np.linspace(0.0, t_guess, m)
    s = t / t_guess
    return t, np.vstack(
        [D * (1 - 3 * s**2 + 2 * s**3), D * (6 * s**2 - 6 * s) / t_guess, 0 * t, 0 * t]
    )


def search(t_guess, t_range, w, method, **settings):
    options = ContinuationSettings(method=method, tol=1e-8, **settings)
    return solve_free_time(
        lambda eps: rest_to_rest(),
        t_guess,
        t_range,
        w,
        start=coarse_start(t_guess),
        options=options,
    )


@pytest.mark.parametrize("method", METHODS)
@pytest.mark.parametrize("w, t_guess", [(1.0, 3.0), (0.01, 1.0), (1.0, 10.0)])
def test_the_released_final_time_is_the_closed_form_optimum(method, w, t_guess):
    result = search(t_guess, (0.5, 20.0), w, method)
    assert result.success, result.message
    assert result.status == 0 and result.bound is None
    assert_allclose(result.t_final, tf_optimal(w), rtol=1e-7)
    # the transversality holds, and H is constant along the extremal
    assert abs(result.stationarity) <= 1e-6 * w
    assert result.hamiltonian_spread <= 1e-6 * w
    # the control is the fixed-time energy optimum for tf*: u(0) = -6 D / tf^2
    T = tf_optimal(w)
    assert_allclose(-result.sol([0.0])[3, 0], -6 * D / T**2, rtol=1e-6)
    assert_allclose(result.sol([T])[0, 0], 0.0, atol=1e-8)
    assert [phase.name for phase in result.phases] == ["fixed", "walk", "release"]
    # the walk's last two fixed-time solves bracket tf*, and Newton from between them needs
    # the whole step only: the start, then w itself
    walk, release = result.phases[1:]
    solved = [t_guess] + [step.p for step in walk.steps[:-1] if step.success]
    assert min(solved[-2:]) < T < max(solved[-2:])
    assert_allclose(walk.steps[-1].p, T, rtol=0.1)  # the secant's estimate
    assert len(release.steps) == 2 and all(step.success for step in release.steps)


def test_a_far_guess_is_walked_to_the_optimum():
    # from tf = 10 the fixed-time extremal is the optimum for w0 = 18 D^2 / 10^4 = 4e-3: the
    # weight 1000 is 2.5e5 times further, and tf* = 0.449 s is 22 times shorter
    result = search(10.0, (0.05, 20.0), 1000.0, "collocation")
    assert result.success, result.message
    assert_allclose(result.t_final, tf_optimal(1000.0), rtol=1e-7)
    walk = result.phases[1]
    assert walk.name == "walk" and len(walk.steps) >= 8  # factors of at most 1.5
    solved = [step.p for step in walk.steps[:-1] if step.success]
    assert solved == sorted(solved, reverse=True) and solved[-1] < tf_optimal(1000.0)


def test_without_the_walk_the_weight_continuation_releases_a_far_guess(monkeypatch):
    # the fallback when the walk stalls: the continuation in the weight from the guess's own
    # w0 = 4e-3 to 1000, the whole step (Newton) failing first, shorter steps reaching w
    import flexbvp.search.free_time as free_time

    monkeypatch.setattr(free_time._FreeTimeSearch, "walk", lambda self, end: end)
    result = search(10.0, (0.05, 20.0), 1000.0, "collocation")
    assert result.success, result.message
    assert_allclose(result.t_final, tf_optimal(1000.0), rtol=1e-7)
    release = result.phases[-1]
    assert release.name == "release"
    assert release.steps[0].success and not release.steps[1].success
    assert release.steps[-1].success and release.steps[-1].p == 1000.0


@pytest.mark.parametrize("method", METHODS)
def test_an_optimum_below_the_range_is_held_at_its_lower_bound(method):
    w = 1.0
    low = 3.0
    assert tf_optimal(w) < low  # 40.5^(1/4) = 2.52
    result = search(4.0, (low, 10.0), w, method)
    assert result.success, result.message
    assert result.bound == "lower"
    assert result.t_final == low
    # the KKT sign: F'(a) = w + H(a) >= 0, with the closed-form value
    assert_allclose(result.stationarity, slope(w, low), rtol=1e-6)
    assert result.stationarity > 0
    assert "lower bound" in result.message
    assert result.phases[-1].name == "bound"


@pytest.mark.parametrize("method", METHODS)
def test_an_optimum_above_the_range_is_held_at_its_upper_bound(method):
    w = 1.0
    high = 1.5
    assert tf_optimal(w) > high
    result = search(1.0, (0.5, high), w, method)
    assert result.success, result.message
    assert result.bound == "upper" and result.t_final == high
    assert_allclose(result.stationarity, slope(w, high), rtol=1e-6)
    assert result.stationarity < 0
    assert "upper bound" in result.message


def test_a_guess_at_the_bound_the_optimum_lies_beyond_stays_there():
    # F'(b) <= 0 at the guess b: b is the KKT point, no release is tried
    result = search(1.5, (0.5, 1.5), 1.0, "collocation")
    assert result.success and result.bound == "upper"
    assert [phase.name for phase in result.phases] == ["fixed", "bound"]


def test_the_fixed_time_problem_is_scaled_time():
    bvp = fixed_final_time(rest_to_rest(), 2.0)
    y = np.arange(8.0).reshape(4, 2)
    assert_allclose(bvp.fun(None, y), 2.0 * rest_to_rest().fun(y))
    assert (bvp.a, bvp.b) == (0.0, 1.0)


@pytest.mark.parametrize(
    "t_range, t_guess, w, match",
    [
        ((2.0, 1.0), 1.5, 1.0, "must be 0 < a < b"),
        ((0.0, 1.0), 0.5, 1.0, "must be 0 < a < b"),
        ((0.5, 1.0), 2.0, 1.0, "must lie in `t_range`"),
        ((0.5, 1.0), 0.7, -1.0, "`weight` must be"),
    ],
)
def test_malformed_input_is_refused(t_range, t_guess, w, match):
    with pytest.raises(ValueError, match=match):
        solve_free_time(
            lambda eps: rest_to_rest(), t_guess, t_range, w, start=coarse_start(t_guess)
        )


# ---------------------------------------------------- minimum time, |u| <= 1

X0 = 1.0
TF = 2.0 * np.sqrt(X0)  # bang-bang: u = -1 on [0, tf/2], +1 after (Bryson & Ho, sec. 7.2)


def tf_smoothed(eps: float) -> float:
    """``tf(eps)`` to first order in ``eps``: ``TF / sqrt(1 - 2 eps)``, the barrier keeping
    ``1 - |u|`` at ``eps / |lambda_v|`` (derived in tests/test_bounded_control.py,
    ``_expected_error``)."""
    return TF / np.sqrt(1.0 - 2.0 * eps)


def minimum_time_start(t_guess: float):
    tau, z = minimum_time_guess(X0, t_guess)
    return t_guess * tau, z[:4]


def switching_time(result) -> float:
    """Where ``lambda_v`` (``u = 0`` at its zero) changes sign, in physical time."""
    t = np.linspace(0.0, result.t_final, 200001)
    lam_v = result.sol(t)[3]
    k = int(np.argmax(np.sign(lam_v) != np.sign(lam_v[0])))
    return float(t[k - 1] - lam_v[k - 1] * (t[k] - t[k - 1]) / (lam_v[k] - lam_v[k - 1]))


def minimum_time(method, target, t_guess=2.5, method_options=None, **settings):
    options = ContinuationSettings(
        method=method, tol=1e-8, method_options=method_options or {}, **settings
    )
    return solve_free_time(
        lambda eps: minimum_time_double_integrator(X0, eps, eps),
        t_guess,
        (0.5, 10.0),
        1.0,
        start=minimum_time_start(t_guess),
        options=options,
        smoothing=SmoothingSchedule(1.0, target),
    )


@pytest.mark.parametrize(
    "method, options",
    [("collocation", {}), ("shooting", {"arcs": 10, "refinements": 0})],
)
def test_minimum_time_with_a_bounded_control_is_the_bang_bang_time(method, options):
    target = 1e-4
    result = minimum_time(method, target, method_options=options)
    assert result.success, result.message
    assert result.eps == target and result.bound is None
    assert [phase.name for phase in result.phases] == [
        "fixed",
        "walk",
        "release",
        "smoothing",
        "polish",
    ]
    # tf approaches the bang-bang time 2 sqrt(x0) at the barrier's first-order rate
    assert_allclose(result.t_final - TF, tf_smoothed(target) - TF, rtol=0.05)
    assert abs(result.t_final - TF) <= 1.1 * target * TF
    # the switch at half of it, sqrt(x0) in the limit
    assert_allclose(switching_time(result), result.t_final / 2, rtol=1e-6)
    assert abs(switching_time(result) - np.sqrt(X0)) <= 1.1 * target * TF
    # the transversality of the smoothed problem: H(tf) = -1
    assert abs(result.stationarity) <= 1e-6
    # at rest at the origin, and the control inside the box at every node
    assert_allclose(result.sol([result.t_final])[:2, 0], [0.0, 0.0], atol=1e-8)
    u = np.diff(result.solution.y[1]) / np.diff(result.mesh)
    assert np.all(np.abs(u) < 1.0 + 1e-6)


def test_a_smoothing_that_stops_short_is_a_failure():
    result = minimum_time("collocation", 1e-6, policy=StepPolicy(max_steps=2))
    assert not result.success
    assert result.status == STATUS_LIMITS
    assert result.eps is not None and result.eps > 1e-6
    assert "stopped at eps" in result.message
    assert not result.solution.success


def test_an_infeasible_fixed_time_guess_is_a_failure():
    # |u| <= 1 cannot bring x from 1 to rest at 0 in less than 2 s: the problem at 1.2 s has no
    # solution, and tf is never released
    result = minimum_time("collocation", 1e-4, t_guess=1.2, max_nodes=2000)
    assert not result.success
    assert result.status == STATUS_FIXED_TIME
    assert "held at 1.2 s did not converge" in result.message
    assert [phase.name for phase in result.phases] == ["fixed"]


def test_without_a_range_the_final_time_is_held():
    result = solve_free_time(
        lambda eps: rest_to_rest(),
        3.0,
        None,
        1.0,
        start=coarse_start(3.0),
        options=ContinuationSettings(tol=1e-8),
    )
    assert result.success, result.message
    assert result.t_final == 3.0 and result.bound is None
    assert [phase.name for phase in result.phases] == ["fixed"]
    # the fixed-time energy optimum: u(0) = -6 D / T^2, and H = J'(T) = -18 D^2 / T^4
    assert_allclose(-result.sol([0.0])[3, 0], -6 * D / 9.0, rtol=1e-6)
    assert_allclose(result.stationarity, slope(1.0, 3.0), rtol=1e-6)
