"""Limits on the arm by the indirect method (flexbvp.ocp.limits, flexbvp.search.limited).

The pieces are checked against what they must equal by an independent route: the generated
torque terms against finite differences of the arm's torques (eq. 1), the control law against a
brute-force minimisation of the Hamiltonian written from the forward dynamics, the costate
equation against finite differences of the minimised Hamiltonian (the envelope theorem). The
paper's problem 1 under a torque limit on joint 1 (its peak, 70.16 N m, is the larger of the
two) is then solved by default.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import mpmath
import numpy as np
import pytest
from finite_differences import central_differences
from limit_checks import assert_active_where_the_direct_method_is
from scipy.optimize import minimize_scalar

from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
from flexbvp.diagnostics import STATUS_LIMITS
from flexbvp.exceptions import ConfigError
from flexbvp.limits.activity import limit_activity
from flexbvp.ocp.problem import OptimalControlProblem
from flexbvp.planner import build
from flexbvp.search.limit_records import reached
from flexbvp.solvers.constraints import affine_barrier_control

#: Optima under limits by an independent direct method (CasADi + IPOPT, Hermite-Simpson on
#: graded meshes, Richardson over the two finest), each with the command that wrote it
#: (benchmarks/bench_limits.py).
REFERENCE = Path(__file__).parent / "data" / "limits_reference.json"


@pytest.fixture(scope="module")
def problem_1():
    return load_example("paper-deflection")


@pytest.fixture(scope="module")
def torque_peak(paper_deflection):
    """The unconstrained optimum's peak |tau_1| (70.16 N m by an independent direct method)."""
    return float(np.max(np.abs(paper_deflection.samples["tau"][0])))


def _with_limits(problem, **limits):
    return dataclasses.replace(problem, limits=Limits(**limits))


def _limited_ocp(problem, eps, cost_scale, **limits):
    return build(_with_limits(problem, **limits)).ocp.at(eps=eps, cost_scale=cost_scale)


def test_the_unconstrained_peak_is_the_direct_methods(torque_peak):
    # the independent direct method's 70.16 N m (joint 1) is the one a torque limit must bind
    assert torque_peak == pytest.approx(70.16, abs=0.01)


# ----------------------------------------------------------------------- the pointwise law


def _brute_force(phi, low, high):
    """The minimiser of a convex ``phi`` on ``(low, high)`` by a bounded scalar search."""
    inner = 1e-14 * (abs(low) + abs(high))
    found = minimize_scalar(
        phi, bounds=(low + inner, high - inner), method="bounded", options={"xatol": 1e-13}
    )
    return found.x


@pytest.mark.parametrize(
    ("r", "g", "a", "c", "lower", "upper"),
    [
        (2.0, 5.0, [1.0], [0.0], [-1.0], [1.0]),  # a box, the clip at -1 binding
        (2.0, -0.1, [1.0], [0.0], [-1.0], [1.0]),  # a box, inside
        (1e-6, 3e-5, [40.0, 1.0], [2.0, 0.0], [-30.0, -10.0], [30.0, 10.0]),  # torque and box
        (2e-6, -1e-4, [-25.0], [5.0], [-np.inf], [20.0]),  # a one-sided torque limit
    ],
)
def test_affine_barrier_control_is_the_brute_force_minimiser(r, g, a, c, lower, upper):
    eps = 1e-7
    a, c, lower, upper = (np.array(v, dtype=float) for v in (a, c, lower, upper))
    u, gap_lower, gap_upper = affine_barrier_control(
        r, np.array([g]), a[None], c[None], lower, upper, eps
    )

    # phi' by bisection in 40 digits: an independent root of the stationarity condition
    mpmath.mp.dps = 40

    def phi_prime(v):
        total = mpmath.mpf(r) * v + g
        for ak, ck, lo, hi in zip(a, c, lower, upper, strict=True):
            s = mpmath.mpf(ak) * v + ck
            if np.isfinite(hi):
                total += eps * ak / (hi - s)
            if np.isfinite(lo):
                total -= eps * ak / (s - lo)
        return total

    ends = np.sort(np.vstack([(lower - c) / a, (upper - c) / a]), axis=0)
    low = mpmath.mpf(np.max(ends[0])) if np.isfinite(np.max(ends[0])) else mpmath.mpf(-1e3)
    high = mpmath.mpf(np.min(ends[1])) if np.isfinite(np.min(ends[1])) else mpmath.mpf(1e3)
    for _ in range(200):
        middle = (low + high) / 2
        low, high = (middle, high) if phi_prime(middle) < 0 else (low, middle)
    expected = float((low + high) / 2)
    assert u[0] == pytest.approx(expected, rel=1e-14, abs=1e-15)
    s = a * u[0] + c
    # the gaps are the distances to the limits, formed without cancellation
    np.testing.assert_allclose(gap_lower[0][np.isfinite(lower)], (s - lower)[np.isfinite(lower)])
    np.testing.assert_allclose(gap_upper[0][np.isfinite(upper)], (upper - s)[np.isfinite(upper)])
    assert np.all(s > lower) and np.all(s < upper)


def test_torque_gradient_against_finite_differences(problem_1, paper_deflection, torque_peak):
    ocp = _limited_ocp(problem_1, 1e-3, 1e-3, torque=(0.8 * torque_peak, None))
    solution = paper_deflection
    N = ocp.layout.N
    y = solution.y_mesh[:, ::40]
    x = y[:N]
    qdd = ocp.accelerations(solution.mesh[::40], x, ocp.control(solution.mesh[::40], y))
    weights = np.random.default_rng(1).normal(size=(ocp.layout.n, x.shape[1]))
    generated = ocp.torque_module.torque_gradient(x, qdd, weights, ocp.arm.params)

    def weighted_torques(states):
        q, qd = ocp.split(states)
        return np.sum(weights * ocp.arm.torques(q, qd, qdd), axis=0)

    numeric = central_differences(weighted_torques, x, floor=1.0)
    assert np.max(np.abs(generated - numeric)) <= 1e-7 * np.max(np.abs(numeric))


def _hamiltonian(ocp, t, y, u):
    """``x^T Q x + u^T R u + eps b(tau) + lambda^T f(x, u)`` from the forward dynamics and the
    arm's torques (eq. 1), written independently of the law's affine maps."""
    N = ocp.layout.N
    x, lam = y[:N], y[N:]
    u = np.atleast_2d(u)
    f = ocp.state_derivative(t, x, u)
    qdd = ocp.accelerations(t, x, u)
    q, qd = ocp.split(x)
    tau = ocp.arm.torques(q, qd, qdd)
    barrier = np.zeros(x.shape[1])
    for item in ocp.control_items:
        s = tau[item.index] if item.kind == "torque" else u[item.index]
        barrier -= np.log((s - item.lower) / item.size) + np.log((item.upper - s) / item.size)
    running = np.einsum("im,ij,jm->m", x, ocp.Q, x) + np.einsum("im,ij,jm->m", u, ocp.R, u)
    return running + ocp.weight * barrier + np.sum(lam * f, axis=0)


def test_control_law_minimises_the_hamiltonian(problem_1, paper_deflection, torque_peak):
    # with the limit at 0.8 of the peak, the free optimum's costates ask for torques beyond it
    # near t = 0, so the law binds there
    ocp = _limited_ocp(problem_1, 1e-4, 1e-3, torque=(0.8 * torque_peak, None))
    t = paper_deflection.mesh[::25]
    y = paper_deflection.y_mesh[:, ::25]
    u = ocp.control(t, y)[0]
    bound = 0.8 * torque_peak
    active = 0
    for k in range(t.size):
        tk, yk = t[k : k + 1], y[:, k : k + 1]

        def phi(v, tk=tk, yk=yk):
            with np.errstate(invalid="ignore"):
                value = _hamiltonian(ocp, tk, yk, np.array([[v]]))[0]
            return value if np.isfinite(value) else np.inf

        # the feasible interval of u: the torque is affine in u at this state
        q, qd = ocp.split(yk[: ocp.layout.N])
        tau = [
            ocp.arm.torques(q, qd, ocp.accelerations(tk, yk[: ocp.layout.N], [[v]]))[0, 0]
            for v in (0.0, 1.0)
        ]
        ends = sorted(((-bound - tau[0]) / (tau[1] - tau[0]), (bound - tau[0]) / (tau[1] - tau[0])))
        expected = _brute_force(phi, *ends)
        assert u[k] == pytest.approx(expected, abs=1e-7 * (ends[1] - ends[0]))
        unconstrained = paper_deflection.ocp.control(tk, yk)[0, 0]
        active += not (ends[0] < unconstrained < ends[1])
    assert active > 0  # the comparison covered points where the limit binds


def test_costate_equation_is_the_minimised_hamiltonians_gradient(
    problem_1, paper_deflection, torque_peak
):
    # envelope theorem: with H*(x, lambda) = min_u H, lambda' = -dH*/dx and x' = dH*/dlambda
    ocp = _limited_ocp(problem_1, 1e-3, 1e-3, torque=(0.8 * torque_peak, None))
    N = ocp.layout.N
    t = paper_deflection.mesh[:40:8]
    y = paper_deflection.y_mesh[:, :40:8]

    def minimised(yy):
        return _hamiltonian(ocp, t, yy, ocp.control(t, yy))

    rhs = ocp.rhs(t, y)
    numeric = central_differences(minimised, y, floor=1e-3)
    scale_costates = np.max(np.abs(rhs[N:]), axis=1, keepdims=True)
    np.testing.assert_allclose(rhs[N:], -numeric[:N], rtol=0, atol=1e-5 * np.max(scale_costates))
    np.testing.assert_allclose(rhs[:N], numeric[N:], rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize(
    "limits",
    [
        {"torque": (56.13, None)},
        {"torque": (56.13, 0.8), "acceleration": (8.0,)},
        {"acceleration": ((-3.0, 9.0),), "joint_velocity": (None, 3.0)},
        {"joint_velocity": (None, 3.0), "tip_deflection": (0.05,)},
    ],
)
def test_the_bvp_jacobian_is_exact(problem_1, paper_deflection, limits):
    # the implicit differentiation of the pointwise conditions against central differences of
    # the right-hand side (their error at this step: ~1e-8 of each row's size where exact)
    ocp = _limited_ocp(problem_1, 1e-4, 1e-3, **limits)
    t, y = paper_deflection.mesh[::20], paper_deflection.y_mesh[:, ::20]
    exact = ocp.rhs_jacobian(t, y)
    scale = np.max(np.abs(exact), axis=(1, 2), keepdims=True) + 1e-300
    numeric = central_differences(lambda yy: ocp.rhs(t, yy), y)
    assert np.max(np.abs(exact - numeric) / scale) < 1e-5
    # and the forward-difference Jacobian (kept for checks) agrees to its own error
    assert np.max(np.abs(exact - ocp.finite_difference_jacobian(t, y)) / scale) < 1e-3


def test_a_limit_on_a_joint_that_does_not_exist_is_refused(problem_1):
    with pytest.raises(ConfigError, match="limits.torque"):
        build(_with_limits(problem_1, torque=(1.0, 1.0, 1.0)))


# ----------------------------------------------------------------------- solving problem 1


@pytest.fixture(scope="module")
def torque_limited(problem_1, torque_peak):
    return {
        fraction: solve(_with_limits(problem_1, torque=(fraction * torque_peak, None)))
        for fraction in (0.8, 0.6)
    }


@pytest.mark.parametrize("fraction", [0.8, 0.6])
def test_torque_limit_converges_and_holds_at_every_node(torque_limited, torque_peak, fraction):
    solution = torque_limited[fraction]
    assert solution.success, solution.message
    smoothing = solution.smoothing
    assert smoothing["reached"] == smoothing["target"] and smoothing["parameter"] == "eps"
    # the barriers' share is reported apart, and is small at the target
    assert 0 < smoothing["barrier_cost"] < 1e-6 * solution.cost["total"]
    bound = fraction * torque_peak
    at_nodes = solution.evaluate(solution.mesh)["tau"][0]
    assert np.max(np.abs(at_nodes)) <= bound
    assert np.max(np.abs(solution.samples["tau"][0])) <= bound
    # and the limit binds: the plan goes to within a part in 1e4 of it
    assert np.max(np.abs(at_nodes)) >= bound * (1 - 1e-4)


def test_cost_rises_as_the_torque_limit_tightens(torque_limited, paper_deflection):
    free = paper_deflection.cost["total"]
    at_08 = torque_limited[0.8].cost["total"]
    at_06 = torque_limited[0.6].cost["total"]
    assert free < at_08 < at_06


def test_a_loose_limit_returns_the_unconstrained_optimum(problem_1, paper_deflection, torque_peak):
    solution = solve(_with_limits(problem_1, torque=(1.2 * torque_peak, None)))
    assert solution.success and solution.smoothing is None
    assert solution.cost["total"] == paper_deflection.cost["total"]
    np.testing.assert_array_equal(solution.y_mesh, paper_deflection.y_mesh)
    assert solution.problem.limits.torque[0] == 1.2 * torque_peak


def test_a_smoothing_stopped_short_is_a_failure(problem_1, torque_peak, monkeypatch):
    # the barriers' weight may not be driven below 1e-4: the result must not claim success
    from flexbvp.search import limited

    real = limited.smooth_out

    def short(family, schedule, t, y, settings, events=None):
        stopped = dataclasses.replace(settings, max_work=0)
        return real(family, schedule, t, y, stopped, events=events)

    monkeypatch.setattr(limited, "smooth_out", short)
    solution = solve(_with_limits(problem_1, torque=(0.8 * torque_peak, None)))
    assert not solution.success
    assert solution.status == STATUS_LIMITS
    assert "limits.torque.0" in solution.message
    assert solution.smoothing["reached"] != solution.smoothing["target"]


def test_a_tip_deflection_limit_ends_inside_it_at_the_direct_methods_cost(problem_1):
    # |w_2(L_2)| <= 0.04 m, where the unconstrained optimum reaches 0.0538 m; the direct
    # method's cost (Richardson over 1600 and 3200 intervals) is in the reference file
    case = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]["p1-tip-deflection-0.04"]
    bound = case["limits"]["tip_deflection"][0]
    solution = solve(_with_limits(problem_1, tip_deflection=(bound,)))
    assert solution.success, solution.message
    ((item, values),) = reached(solution.ocp.items, solution).items()
    assert item.kind == "tip_deflection"
    assert np.max(np.abs(values)) <= bound
    assert np.max(np.abs(values)) >= bound * (1 - 1e-4)  # the limit binds, within 1e-4 of it
    assert solution.cost["total"] == pytest.approx(case["cost"], rel=1e-5)
    # where it binds: the direct method's finest mesh (3200 intervals) has it on two points at
    # each of two places, a contact at its resolution; flexbvp's touches within that mesh's
    # step of the direct method's contacts
    assert_active_where_the_direct_method_is(solution, case)


# ----------------------------------------------------------------------- the direct method


def _arcs(solution, bound):
    """``[(start, end)]`` of the active arcs of ``|tau_1| <= bound``: where the law without the
    limit, at the plan's own states and costates, would exceed it (where the pointwise KKT
    multiplier is positive), junctions interpolated linearly on a grid of 1e-4 s."""
    t = np.linspace(0.0, solution.t_final, 20001)
    y = solution.y(t)
    ocp = solution.ocp
    x = y[: ocp.layout.N]
    free_law = OptimalControlProblem.control(ocp, t, y)
    q, qd = ocp.split(x)
    tau = ocp.arm.torques(q, qd, ocp.accelerations(t, x, free_law))[0]
    over = np.abs(tau) - bound
    edges = np.flatnonzero(np.sign(over[:-1]) != np.sign(over[1:]))
    crossings = [t[k] - over[k] * (t[k + 1] - t[k]) / (over[k + 1] - over[k]) for k in edges]
    if over[0] > 0:
        crossings.insert(0, 0.0)
    if over[-1] > 0:
        crossings.append(solution.t_final)
    return list(zip(crossings[::2], crossings[1::2], strict=True))


@pytest.mark.parametrize("fraction", [0.8, 0.6])
def test_torque_limited_optimum_agrees_with_the_direct_method(torque_limited, fraction):
    # The references, all of the independent direct method (CasADi + IPOPT, Hermite-Simpson,
    # benchmarks/bench_limits.py; the case's "command" and "date" say which run wrote them):
    # - the bound: 0.8 or 0.6 of the unconstrained optimum's peak |tau_1|, a number of the case;
    # - the cost: Richardson extrapolation over its two finest meshes (800, 1600 intervals);
    # - the junction times: its solution on the finest mesh, where each lies between the last
    #   collocation point on the arc and the first off it, estimated by extrapolating the
    #   margin of the two points off the arc linearly to zero; flexbvp's are to agree with
    #   them to that mesh's largest step (the direct method cannot place them closer).
    case = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"][f"p1-torque-{fraction}"]
    solution = torque_limited[fraction]
    bound = case["limits"]["torque"][0]
    assert bound == pytest.approx(solution.problem.limits.torque[0], rel=1e-12)  # the same
    assert solution.cost["total"] == pytest.approx(case["cost"], rel=1e-5)
    step = case["meshes"][-1]["largest_step"]
    (limit,) = case["limits_finest"]
    # what summary.json, report.md and the figures give as the junctions: where the value
    # reaches its bound (flexbvp.limits.activity), every active interval an arc
    (torque,) = limit_activity(solution)
    assert [interval.touch for interval in torque.intervals] == [False] * len(limit["arcs"])
    for interval, direct in zip(torque.intervals, limit["arcs"], strict=True):
        assert abs(interval.start_at_bound - direct["start"]) <= step
        assert abs(interval.end_at_bound - direct["end"]) <= step
        # inside the tolerance rule's interval, whose ends lie outside the junctions
        assert interval.start < interval.start_at_bound < interval.end_at_bound < interval.end
    # and the arcs of the plan's own pointwise multiplier (where the law without the limit
    # would exceed it) agree with the direct method's as well
    arcs = _arcs(solution, bound)
    assert len(arcs) == len(limit["arcs"])
    for (start, end), direct in zip(arcs, limit["arcs"], strict=True):
        assert abs(start - direct["start"]) <= step
        assert abs(end - direct["end"]) <= step
