"""The direct transcription with a free final time (flexbvp.direct.free_time).

References, none taken from the code under test:

- the minimum-time double integrator ``x'' = u``, ``|u| <= 1``, rest at 0 to rest at ``D``,
  cost ``tf + R int u^2 dt``. Its optimum in closed form (Pontryagin, derived here): the
  Hamiltonian ``H = R u^2 + lambda_x v + lambda_v u`` is ``-1`` (transversality, ``w = 1``),
  ``lambda_x = c`` and ``lambda_v`` linear, zero at the midpoint ``tf / 2 = a`` by symmetry;
  ``u = sat(-lambda_v / (2 R))`` is ``+1``, then a linear ramp through 0 on ``[a - d, a + d]``,
  then ``-1``. ``H`` at the midpoint (``u = 0``, speed ``v_mid = a - d / 2``) gives ``c =
  -1 / v_mid``; at ``t = 0`` (``v = 0``, ``u = 1``) ``R - a / v_mid = -1``, so ``v_mid = a /
  (1 + R)``, ``d = 2 a R / (1 + R)``, and the distance ``D = a^2 - d^2 / 3``. Hence
  ``tf = 2 a``, ``a = sqrt(D / (1 - 4 R^2 / (3 (1 + R)^2)))``, cost ``tf + R (2 a - 4 d / 3)``;
  as ``R -> 0`` the bang-bang ``tf = 2 sqrt(D)`` with the switch at ``tf / 2``;
- central differences of the transcription's own values, for its exact derivatives;
- the independent direct method (CasADi + IPOPT, Hermite-Simpson with a free final time,
  tests/data/min_time_reference.json) for the minimum-time example.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flexbvp.direct.free_time import (
    FreeTimeInequalities,
    FreeTimeTranscription,
    solve_direct_free_time,
)
from flexbvp.ocp.limits import LimitItem

REFERENCE = Path(__file__).resolve().parent / "data" / "min_time_reference.json"


class DoubleIntegrator:
    """``x = [p, v]``, ``u``: ``p' = v``, ``v' = u``; rest at ``start`` to rest at ``start +
    distance``."""

    def __init__(self, distance: float, R: float, start: float = 0.0) -> None:
        self.Q = np.zeros((2, 2))
        self.R = np.array([[R]])
        self.x0 = np.array([start, 0.0])
        self.t_final = 1.0
        self.final = {0: start + distance, 1: 0.0}

    def state_derivative(self, t, x, u):
        return np.vstack([x[1], u[0]])

    def state_derivative_jacobians(self, t, x, u):
        m = x.shape[1]
        f_x = np.zeros((2, 2, m))
        f_x[0, 1] = 1.0
        f_u = np.zeros((2, 1, m))
        f_u[1, 0] = 1.0
        return f_x, f_u


class Pendulum:
    """A nonlinear autonomous problem for the derivative checks: ``th' = om``,
    ``om' = -sin(th) + u cos(th)``, with a state weight."""

    def __init__(self) -> None:
        self.Q = np.diag([1.0, 0.5])
        self.R = np.array([[0.3]])
        self.x0 = np.array([0.2, 0.0])
        self.t_final = 1.0
        self.final = {0: 1.0}

    def state_derivative(self, t, x, u):
        return np.vstack([x[1], -np.sin(x[0]) + u[0] * np.cos(x[0])])

    def state_derivative_jacobians(self, t, x, u):
        m = x.shape[1]
        f_x = np.zeros((2, 2, m))
        f_x[0, 1] = 1.0
        f_x[1, 0] = -np.cos(x[0]) - u[0] * np.sin(x[0])
        f_u = np.zeros((2, 1, m))
        f_u[1, 0] = np.cos(x[0])
        return f_x, f_u


def regularised_optimum(distance: float, R: float) -> tuple[float, float, float]:
    """``(tf, cost, d)`` of the module docstring's closed form."""
    a = np.sqrt(distance / (1.0 - 4.0 * R**2 / (3.0 * (1.0 + R) ** 2)))
    d = 2.0 * a * R / (1.0 + R)
    return 2.0 * a, 2.0 * a + R * (2.0 * a - 4.0 * d / 3.0), d


def solve_double_integrator(intervals: int, distance=1.0, R=1e-2, t_guess=3.0):
    problem = DoubleIntegrator(distance, R)
    tau = np.linspace(0.0, 1.0, intervals + 1)
    x = np.vstack([distance * tau, np.zeros_like(tau)])
    u = np.zeros((1, tau.size))
    box = LimitItem("acceleration", 0, -1.0, 1.0, 1.0)
    return solve_direct_free_time(
        problem, tau, x, u, t_guess, weight=1.0, t_range=(0.5, 10.0), limits=[box]
    )


def test_minimum_time_double_integrator_matches_the_closed_form():
    tf_exact, cost_exact, ramp = regularised_optimum(1.0, 1e-2)
    errors = []
    for intervals in (100, 200):
        solution = solve_double_integrator(intervals)
        assert solution.success, solution.message
        errors.append(solution.t_final - tf_exact)
        # the cost w tf + R int u^2 by the trapezoid rule: its error is second order too
        assert abs(solution.cost - cost_exact) <= 2e-4 * cost_exact
        assert solution.spread <= 1e-12  # every copy of tf is the same
    # the trapezoid rule is second order in the step: the error falls by ~4 when it halves
    # (the control's kinks at the ramp's ends keep it from being exactly 4)
    assert abs(errors[1]) <= 5e-5 * tf_exact
    assert 3.0 <= errors[0] / errors[1] <= 5.0
    # bang-bang but for the ramp of half-width d around the switch at tf / 2; the switch
    # (u = 0) within a tenth of a step of the midpoint
    t, u = solution.t, solution.u[0]
    h = t[1] - t[0]
    crossing = np.flatnonzero(np.diff(np.sign(u)) != 0)[0]
    switch = t[crossing] - u[crossing] * h / (u[crossing + 1] - u[crossing])
    assert abs(switch - solution.t_final / 2) <= 0.1 * h
    outside = np.abs(t - solution.t_final / 2) > ramp + h
    assert np.all(np.abs(u[outside]) >= 1.0 - 1e-6)
    assert np.all(u[t < solution.t_final / 2 - ramp - h] > 0)
    # and the bang-bang limit: tf = 2 sqrt(D) to O(R^2) (2 R^2 / 3 relative at R = 1e-2)
    assert abs(solution.t_final / 2.0 - 1.0 - 2e-4 / 3) <= 5e-5


def test_costate_estimates_keep_the_hamiltonian_at_minus_the_weight():
    # transversality H(tf) + w = 0, and H constant along the extremal of an autonomous problem
    solution = solve_double_integrator(200)
    lam = solution.costates()
    R = 1e-2
    H = R * solution.u[0] ** 2 + lam[0] * solution.x[1] + lam[1] * solution.u[0]
    assert np.max(np.abs(H + 1.0)) <= 1e-3


def test_a_range_that_cuts_the_optimum_holds_tf_at_its_bound():
    # tf >= 2.5 > 2.0001: the lower bound is active, with a positive multiplier
    problem = DoubleIntegrator(1.0, 1e-2)
    tau = np.linspace(0.0, 1.0, 101)
    x = np.vstack([tau, np.zeros_like(tau)])
    box = LimitItem("acceleration", 0, -1.0, 1.0, 1.0)
    solution = solve_direct_free_time(
        problem, tau, x, np.zeros((1, 101)), 3.0, weight=1.0, t_range=(2.5, 10.0), limits=[box]
    )
    assert solution.success, solution.message
    assert abs(solution.t_final - 2.5) <= 1e-8
    assert solution.range_multipliers[0] > 1e-3 and solution.range_multipliers[1] < 1e-8


def test_the_free_time_search_starts_from_the_direct_plan():
    # the search of flexbvp.search.free_time from the direct plan at the barrier of the
    # smoothing's first eps: one solve with tf free replaces the fixed-time phases, and the
    # smoothing ends at the bang-bang time as from the guess (tests/test_free_time_search.py:
    # tf(eps) = 2 sqrt(x0) / sqrt(1 - 2 eps) to first order)
    from limit_problems import minimum_time_double_integrator

    from flexbvp.search.free_time import Plan, solve_free_time
    from flexbvp.solvers.settings import ContinuationSettings
    from flexbvp.solvers.smoothing import SmoothingSchedule

    start_eps, target = 1.0, 1e-4
    # that family's cost tf + int (R/2 u^2 + eps B(u)) dt with R = eps: the direct problem's
    # R u^2 at R = eps / 2, the interior point's barrier left at eps tf (its target times its
    # unit)
    problem = DoubleIntegrator(-1.0, start_eps / 2, start=1.0)
    tau = np.linspace(0.0, 1.0, 201)
    box = LimitItem("acceleration", 0, -1.0, 1.0, 1.0)
    plan = solve_direct_free_time(
        problem,
        tau,
        np.vstack([1.0 - tau, np.zeros_like(tau)]),
        np.zeros((1, tau.size)),
        3.0,
        weight=1.0,
        t_range=(0.5, 10.0),
        limits=[box],
        barrier_target=start_eps,
        barrier_scale=2.0,  # tf near 2
    )
    assert plan.success, plan.message
    t, y = plan.bvp_guess()
    result = solve_free_time(
        lambda eps: minimum_time_double_integrator(1.0, eps, eps),
        3.0,
        (0.5, 10.0),
        1.0,
        start=Plan(t / plan.t_final, y, plan.t_final),
        options=ContinuationSettings(method="collocation", tol=1e-8),
        smoothing=SmoothingSchedule(start_eps, target),
    )
    assert result.success, result.message
    assert [phase.name for phase in result.phases] == ["direct", "smoothing", "polish"]
    expected = 2.0 / np.sqrt(1.0 - 2.0 * target)
    assert abs(result.t_final - expected) <= 0.05 * (expected - 2.0)
    assert abs(result.stationarity) <= 1e-6


def _numerical_jacobian(fun, z, step=1e-6):
    columns = []
    for i in range(z.size):
        delta = step * max(1.0, abs(z[i]))
        plus, minus = z.copy(), z.copy()
        plus[i] += delta
        minus[i] -= delta
        columns.append((fun(plus) - fun(minus)) / (2.0 * delta))
    return np.array(columns).T


def _check_derivatives(nlp, inequalities, z, rng):
    """The constraint and inequality Jacobians and curvatures against central differences."""
    _, A = nlp.constraints(z)
    np.testing.assert_allclose(
        A.toarray(), _numerical_jacobian(nlp.constraint_values, z), rtol=1e-6, atol=1e-7
    )
    lam = rng.normal(size=nlp.num_constraints)
    gradient = lambda point: nlp.constraints(point)[1].T @ lam  # noqa: E731
    curvature = nlp.curvature(z, lam).toarray()
    np.testing.assert_allclose(curvature, curvature.T, atol=1e-12)
    np.testing.assert_allclose(curvature, _numerical_jacobian(gradient, z), rtol=1e-5, atol=1e-6)
    _, G = inequalities.jacobian(z)
    np.testing.assert_allclose(
        G.toarray(), _numerical_jacobian(inequalities.values, z), rtol=1e-6, atol=1e-7
    )
    y = rng.uniform(0.1, 1.0, size=inequalities.num_inequalities)
    inequality_gradient = lambda point: inequalities.jacobian(point)[1].T @ y  # noqa: E731
    np.testing.assert_allclose(
        inequalities.curvature(z, y).toarray(),
        _numerical_jacobian(inequality_gradient, z),
        rtol=1e-5,
        atol=1e-6,
    )


def test_exact_derivatives_on_a_nonlinear_problem():
    rng = np.random.default_rng(3)
    problem = Pendulum()
    tau = np.array([0.0, 0.2, 0.5, 0.7, 1.0])
    nlp = FreeTimeTranscription(problem, tau, weight=0.7)
    box = LimitItem("acceleration", 0, -2.0, 1.5, 1.75)
    speed = LimitItem("joint_velocity", 0, -3.0, 3.0, 3.0, row=np.array([0.0, 1.0]))
    inequalities = FreeTimeInequalities(nlp, (box, speed), (0.5, 4.0), 1.3)
    x = rng.normal(size=(2, tau.size))
    u = rng.normal(size=(1, tau.size))
    z = nlp.pack(x, u, 1.3) + 1e-2 * rng.normal(size=nlp.m * nlp.width)  # copies of tf differ
    _check_derivatives(nlp, inequalities, z, rng)


@pytest.fixture(scope="module")
def minimum_time_planning():
    from flexbvp.examples import load_example
    from flexbvp.planner import build

    return build(load_example("minimum-time"))


def _timing_start(planning, tau):
    """The timing law's first guess (the redundant joint coasting, s on a cubic) at the
    example's t_final_guess, on ``tau``."""
    from flexbvp.planner import timing_law

    ocp = planning.ocp
    t_guess = planning.problem.task.t_final
    t, y = planning.first_guess()
    x = np.array([np.interp(tau * t_guess, t, row) for row in y[: ocp.layout.N]])
    u = np.zeros((ocp.layout.controls, tau.size))
    u[-1] = timing_law(ocp)(tau * t_guess)
    return x, u, t_guess


def test_exact_derivatives_on_the_arm_along_a_path_in_s(minimum_time_planning):
    # the reduced dynamics on a path in s (s, s_dot states, s_ddot a control), the torque
    # limits and s_dot >= 0, at a point off any solution
    rng = np.random.default_rng(5)
    planning = minimum_time_planning
    ocp = planning.ocp
    tau = np.linspace(0.0, 1.0, 4)
    nlp = FreeTimeTranscription(ocp, tau, weight=1.0)
    inequalities = FreeTimeInequalities(nlp, ocp.items, (0.5, 10.0), 1.0)
    x, u, t_guess = _timing_start(planning, tau)
    u = u + 0.3 * rng.normal(size=u.shape)
    z = nlp.pack(x, u, t_guess) * (1.0 + 1e-3 * rng.normal(size=nlp.m * nlp.width))
    _check_derivatives(nlp, inequalities, z, rng)


@pytest.mark.slow
def test_the_minimum_time_example_starts_at_the_direct_reference(minimum_time_planning):
    # the direct plan within the torque bounds and s_dot >= 0, tf free, on 100 and 200
    # intervals, extrapolated by Richardson for the trapezoid rule's order 2, against the
    # independent Hermite-Simpson reference (its own error estimate 2.9e-6 s)
    reference = json.loads(REFERENCE.read_text(encoding="utf-8"))
    planning = minimum_time_planning
    ocp, problem = planning.ocp, planning.problem
    found = []
    for intervals in (100, 200):
        tau = np.linspace(0.0, 1.0, intervals + 1)
        x, u, t_guess = _timing_start(planning, tau)
        solution = solve_direct_free_time(
            ocp,
            tau,
            x,
            u,
            t_guess,
            weight=problem.objective.time_weight,
            t_range=problem.task.t_final_range,
            limits=ocp.items,
        )
        assert solution.success, solution.message
        found.append(solution)
        # within the limits at every node
        for item, values in solution.limits.limit_values(
            solution.transcription.pack(solution.x, solution.u)
        ).items():
            assert item.excess(values) <= 1e-8 * item.size, item.label
    tf = reference["t_final"]["value"]
    extrapolated = found[1].t_final + (found[1].t_final - found[0].t_final) / 3.0
    assert abs(found[1].t_final - tf) <= 3e-4 * tf  # the plain trapezoid rule on 200
    assert abs(extrapolated - tf) <= 3e-5 * tf
    assert abs(found[1].cost - reference["cost"]["value"]) <= 1e-4 * reference["cost"]["value"]
    # s_dot >= 0 binds on a final arc, as in the reference (its start within 3 steps): what
    # the search reads off the plan to take the limit from its start
    from flexbvp.search.timing_law import _binds

    plan = found[1]
    (speed,) = (item for item in ocp.items if item.kind == "path_speed")
    assert _binds(plan, speed)
    (arc,) = reference["s_dot_binds_inside"]["arcs"]
    column = [j for j, row in enumerate(plan.limits.rows) if row.item is speed]
    y = plan.limit_multipliers.reshape(plan.t.size, plan.limits.count)[:, column[0]]
    weights = plan.limits.node_weights().reshape(plan.t.size, plan.limits.count)[:, column[0]]
    binding = plan.t[y > 1e-4 * plan.cost * weights]
    step = plan.t[1] - plan.t[0]
    assert abs(binding[0] - arc["start"]) <= 3 * step
    assert np.all(binding >= arc["start"] - 3 * step)
