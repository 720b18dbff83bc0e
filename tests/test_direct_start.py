"""The direct transcription (flexbvp.direct): costs, costate estimates, and the indirect start.

Every reference is independent of the code under test: closed forms of linear-quadratic
problems (Riccati and the minimum-energy double integrator), the indirect solution of the
paper's problem 2 (collocation on Pontryagin's boundary problem), the paper's J1 for problem 1,
and finite differences for the exact derivatives.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.sparse as sp
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from flexbvp import SingularReductionError, SolveOptions, build, load_example, solve
from flexbvp.direct import (
    Transcription,
    direct_starts,
    dynamics_and_jacobians,
    solve_direct,
    sqp,
    start_point,
    uniform_mesh,
    weighted_curvature,
)
from flexbvp.direct.dynamics import finite_difference_jacobians

# ======================================================== linear-quadratic problems, closed forms


class ScalarLQ:
    """``x' = u``, ``L = q x^2 + r u^2``, ``x(0) = x0``, ``x(T)`` free: the duck-typed interface.

    Closed form (Pontryagin): ``x'' = a^2 x``, ``a = sqrt(q / r)``, ``x'(T) = 0``, so
    ``x = x0 cosh(a (T - t)) / cosh(a T)``, ``lambda = -2 r x' = 2 r a x0 sinh(a (T - t)) /
    cosh(a T)`` and the optimal cost is the Riccati value ``sqrt(q r) tanh(a T) x0^2``.
    """

    def __init__(self, q: float, r: float, T: float, x0: float) -> None:
        self.Q = np.array([[q]])
        self.R = np.array([[r]])
        self.x0 = np.array([x0])
        self.t_final = T
        self.final: dict[int, float] = {}

    def state_derivative(self, t, x, u):
        return np.asarray(u, dtype=float).copy()

    def closed_form(self, t):
        q, r, T, x0 = self.Q[0, 0], self.R[0, 0], self.t_final, self.x0[0]
        a = math.sqrt(q / r)
        x = x0 * np.cosh(a * (T - t)) / math.cosh(a * T)
        lam = 2 * r * a * x0 * np.sinh(a * (T - t)) / math.cosh(a * T)
        return x, lam, math.sqrt(q * r) * math.tanh(a * T) * x0**2


class MinimumEnergy:
    """``x1' = x2, x2' = u``, ``L = r u^2``, ``x(0) = 0``, ``x1(T) = 1`` fixed, ``x2(T)`` free.

    ``lambda1 = c``, ``lambda2 = c (T - t)``, ``u = -lambda2 / (2 r)``, ``x1(T) = 1`` gives
    ``c = -6 r / T^3`` and the cost ``3 r / T^3``. Offers its own Jacobians.
    """

    def __init__(self, r: float, T: float) -> None:
        self.Q = np.zeros((2, 2))
        self.R = np.array([[r]])
        self.x0 = np.zeros(2)
        self.t_final = T
        self.final = {0: 1.0}

    def state_derivative(self, t, x, u):
        return np.vstack([x[1], u[0]])

    def state_derivative_jacobians(self, t, x, u):
        m = x.shape[1]
        f_x = np.zeros((2, 2, m))
        f_x[0, 1] = 1.0
        f_u = np.zeros((2, 1, m))
        f_u[1, 0] = 1.0
        return f_x, f_u


@given(
    q=st.floats(0.1, 10.0),
    r=st.floats(0.1, 10.0),
    T=st.floats(0.5, 3.0),
    x0=st.floats(-2.0, 2.0).filter(lambda v: abs(v) > 0.1),
)
def test_linear_quadratic_problem_is_solved_in_one_iteration_to_its_closed_form(q, r, T, x0):
    problem = ScalarLQ(q, r, T, x0)
    K = 200
    t = uniform_mesh(T, K)
    result = solve_direct(problem, t, np.zeros((1, t.size)), np.zeros((1, t.size)))
    assert result.success, result.message
    # a QP: the first KKT step is the solution, the second iteration only confirms it
    assert result.iterations <= 2
    x, lam, cost = problem.closed_form(t)
    # the trapezoid rule's error is O(h^2) in the scale of the solution's curvature a^2
    h2 = (math.sqrt(q / r) * T / K) ** 2
    assert abs(result.cost - cost) <= h2 * abs(cost)
    assert_allclose(result.x[0], x, atol=h2 * abs(x0))
    assert_allclose(result.costates()[0], lam, atol=h2 * np.max(np.abs(lam)) + 1e-12)


def test_fixed_final_state_and_its_costate_from_the_final_multiplier():
    r, T = 0.5, 2.0
    problem = MinimumEnergy(r, T)
    t = uniform_mesh(T, 100)
    result = solve_direct(problem, t, np.zeros((2, t.size)), np.zeros((1, t.size)))
    assert result.success, result.message
    assert result.iterations <= 2
    assert_allclose(result.x[0, -1], 1.0, atol=1e-12)
    c = -6 * r / T**3
    lam = result.costates()
    assert_allclose(result.cost, 3 * r / T**3, rtol=1e-3)
    assert_allclose(lam[0], c, rtol=1e-3)  # lambda1(tf) = c comes from the final multiplier
    assert_allclose(lam[1], c * (T - t), atol=1e-3 * abs(c) * T)
    t_guess, y_guess = result.bvp_guess()
    assert y_guess.shape == (4, t.size) and np.array_equal(t_guess, t)


def test_bad_inputs_are_refused_with_what_was_expected():
    problem = ScalarLQ(1.0, 1.0, 1.0, 1.0)
    t = uniform_mesh(1.0, 10)
    with pytest.raises(ValueError, match=r"x and u are expected to have shapes \(1, 11\)"):
        solve_direct(problem, t, np.zeros((2, 11)), np.zeros((1, 11)))
    with pytest.raises(ValueError, match="t is expected to run from 0 to t_final = 1"):
        Transcription(problem, uniform_mesh(2.0, 10))
    with pytest.raises(ValueError, match="hessian is expected to be 'exact' or 'gauss-newton'"):
        solve_direct(problem, t, np.zeros((1, 11)), np.zeros((1, 11)), hessian="newton")


# ======================================================================= the paper's problem 2


@pytest.fixture(scope="module")
def joint_velocity(paper_joint_velocity):
    """The indirect solution of problem 2 and direct solutions from the coasting start."""
    planning = build(paper_joint_velocity.problem)
    direct = {}
    for K in (50, 100, 200):
        t = uniform_mesh(planning.ocp.t_final, K)
        x, u = start_point(planning, t, "coasting")
        direct[K] = solve_direct(planning.ocp, t, x, u)
        assert direct[K].success, direct[K].message
    return paper_joint_velocity, direct


def test_direct_cost_converges_to_the_indirect_cost_at_second_order(joint_velocity):
    indirect, direct = joint_velocity
    errors = [abs(direct[K].cost - indirect.cost["total"]) for K in (50, 100, 200)]
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert 3.5 < coarse / fine < 4.6, errors
    assert_allclose(direct[200].cost, 0.0959191, rtol=1e-4)  # the paper's J2


def test_costate_estimates_converge_to_the_indirect_costates(joint_velocity):
    indirect, direct = joint_velocity
    N = indirect.ocp.layout.N
    errors = []
    for K in (50, 100, 200):
        t = direct[K].t
        reference = indirect.y(t)[N:]
        scale = np.max(np.abs(reference))
        errors.append(np.max(np.abs(direct[K].costates() - reference)) / scale)
    # sign and scale: lambda ~ -(defect multipliers); the error falls with the mesh (first
    # order in the boundary layer at t = 0, second order elsewhere)
    assert errors[0] < 1e-3, errors
    for coarse, fine in zip(errors, errors[1:], strict=False):
        assert fine < coarse / 1.8, errors


def test_the_guess_costates_give_the_direct_control_through_the_control_law(joint_velocity):
    """The law ``u = -R^{-1} f_u^T lambda / 2`` (eq. 21) divides by R = 1e-6: at t = 0 the raw
    estimate ``-mu_0`` misses the direct control by O(h) / R; the guess's costates are changed
    there (and nowhere else beyond round-off) until the law gives it."""
    indirect, direct = joint_velocity
    ocp = indirect.ocp
    N = ocp.layout.N
    for K in (50, 100, 200):
        solution = direct[K]
        size = np.max(np.abs(solution.u))
        raw = ocp.control(solution.t, np.vstack([solution.x, solution.costates()]))
        t, y = solution.bvp_guess()
        guessed = ocp.control(t, y)
        # the defect the change repairs, and that only at t = 0: interior nodes hold the law
        assert np.max(np.abs(raw[:, 0] - solution.u[:, 0])) > 10 * size
        assert_allclose(raw[:, 1:-1], solution.u[:, 1:-1], atol=1e-6 * size)
        assert_allclose(guessed[:, :-1], solution.u[:, :-1], atol=1e-6 * size)
        # lambda(tf) = 0, the boundary condition, is kept
        assert np.array_equal(y[N:, -1], solution.costates()[:, -1])
        change = np.abs(y[N:] - solution.costates())
        assert np.max(change[:, 1:]) <= 1e-9 * np.max(np.abs(y[N:]))


def test_the_starts_of_problem_2_all_reach_one_minimum(joint_velocity):
    indirect, _ = joint_velocity
    found = direct_starts(build(indirect.problem), intervals=50)
    assert len(found) == 1
    assert found[0].start == "coasting"


def test_exact_derivatives_match_finite_differences(joint_velocity):
    indirect, _ = joint_velocity
    ocp = indirect.ocp
    rng = np.random.default_rng(3)
    t = np.linspace(0.0, ocp.t_final, 7)
    x = indirect.y(t)[: ocp.layout.N] + 1e-2 * rng.standard_normal((ocp.layout.N, t.size))
    u = rng.standard_normal((1, t.size))
    f, f_x, f_u = dynamics_and_jacobians(ocp, t, x, u)
    f_fd, f_x_fd, f_u_fd = finite_difference_jacobians(ocp, t, x, u)
    assert_allclose(f, f_fd)
    assert_allclose(f_x, f_x_fd, atol=1e-6 * np.max(np.abs(f_x)))
    assert_allclose(f_u, f_u_fd, atol=1e-6 * np.max(np.abs(f_u)))
    omega = rng.standard_normal(x.shape)
    curvature = weighted_curvature(ocp, t, x, u, omega)
    step = 1e-6
    for j in range(ocp.layout.N + 1):
        v = np.vstack([x, u])
        plus, minus = v.copy(), v.copy()
        plus[j] += step
        minus[j] -= step
        gradient = []
        for w in (plus, minus):
            _, jx, ju = dynamics_and_jacobians(ocp, t, w[:-1], w[-1:])
            gradient.append(np.einsum("mn,mnv->mv", omega.T, np.concatenate([jx, ju], axis=2)))
        column = (gradient[0] - gradient[1]) / (2 * step)
        assert_allclose(curvature[:, :, j], column, atol=1e-6 * np.max(np.abs(curvature)))


# ======================================================================= the paper's problem 1


def test_direct_start_refined_indirectly_reaches_the_papers_J1():
    problem = load_example("paper-deflection")
    planning = build(problem)
    t = uniform_mesh(planning.ocp.t_final, 200)
    x, u = start_point(planning, t, "coasting")
    direct = solve_direct(planning.ocp, t, x, u)
    assert direct.success, direct.message
    refined = solve(problem, planning=planning, guess=direct.bvp_guess())
    assert refined.success, refined.message
    # no continuation: every solve is at the requested R = 1e-6
    assert all(step["R_scale"] == 1.0 for step in refined.stats.steps)
    assert_allclose(refined.metrics["J_deflection"], 1.43871e-3, rtol=1e-4)


# ======================================================================= the SQP's safeguards


def test_sqp_backtracks_from_a_trial_point_where_the_constraints_are_undefined():
    """``min z^2 / 2  s.t.  z^3 = 8`` from ``z = 1``: the full Newton step lands at 10/3, where
    the constraint raises SingularReductionError (as the arm's reduction does); the line search
    must shorten the step, and the solution is ``z = 2`` with ``lambda = -z / (3 z^2) = -1/6``."""
    calls = []

    def values(z):
        calls.append(float(z[0]))
        if z[0] > 3.0:
            raise SingularReductionError("undefined beyond 3", time=0.0)
        return z**3 - 8.0

    def constraints(z):
        return values(z), sp.csr_matrix(3.0 * z[None, :] ** 2)

    result = sqp(sp.identity(1, format="csc"), constraints, values, np.array([1.0]))
    assert result.success, result.message
    assert any(z > 3.0 for z in calls)  # the undefined trial point was tried and rejected
    assert_allclose(result.z, [2.0], rtol=1e-10)
    assert_allclose(result.multipliers, [-1.0 / 6.0], rtol=1e-8)


def test_sqp_reports_a_start_that_cannot_be_evaluated():
    def values(z):
        raise SingularReductionError("the arm cannot follow the task at t = 0.5 s", time=0.5)

    result = sqp(sp.identity(1, format="csc"), lambda z: (values(z), None), values, np.ones(1))
    assert not result.success and result.status == 3
    assert "cannot follow the task at t = 0.5 s" in result.message


# ================================================================ a larger arm: three links


def three_link_joint_velocity():
    """The 3x2 arm of benchmarks/bench_scaling.py (a rigid tube, two flexible strips of two modes
    each: 28 components) on its x-y circle from rest, joint-velocity objective, R = 1e-6."""
    from flexbvp import parse_problem

    strip = {
        "length": 1.0,
        "density": 2710.0,
        "area": "0.02*0.004",
        "flexible": True,
        "youngs_modulus": "71e9",
        "second_moment": "0.02*0.004**3/12",
        "modes": 2,
    }
    smooth = "pi*(1 - cos(pi*t/4))"
    document = {
        "name": "three-link-joint-velocity",
        "robot": {
            "gravity": 0.0,
            "links": [
                {"length": 1.0, "density": 2710.0, "area": 2.0e-4, "flexible": False},
                strip,
                dict(strip),
            ],
        },
        "task": {
            "t_final": 4.0,
            "tip": {"x": f"1.35 + 0.2*cos({smooth})", "y": f"0.9 + 0.2*sin({smooth})"},
            "tip_point": "rigid",
            "redundant_joints": [1],
        },
        # theta_1 = 0.5 rad, the last two by two-link inverse kinematics: tip at (1.55, 0.9)
        "initial": {
            "theta": [0.5, -1.1041, 2.3261],
            "theta_dot": [0.0, 0.0, 0.0],
            "phi": [0.0] * 4,
            "phi_dot": [0.0] * 4,
            "consistency": "project",
        },
        "objective": {"kind": "joint_velocity", "R": 1e-6},
        "solver": {"tol": 1e-3},
    }
    return parse_problem(document, source="three-link joint-velocity test")


def test_a_direct_start_on_a_three_link_arm_is_refined_at_the_requested_R():
    """The refinement of a direct start (no continuation) on 28 components. It used to fail in
    one Newton iteration (the control law at the raw t = 0 costates gave |u| = 1783 against the
    direct 0.49) and then, from the 101 direct nodes, wander to 8000 nodes; from the guess of
    ``DirectSolution.bvp_guess`` on the mesh predicted for the loose tolerance it converges.
    Reference: the direct transcription itself, Richardson-extrapolated over 100 and 200
    intervals (the trapezoid rule's cost error is O(h^2); measured: 0.3472513, and 0.3472473
    over 200 and 400, against flexbvp's 0.3472440 at tol 1e-3)."""
    problem = three_link_joint_velocity()
    planning = build(problem)
    options = SolveOptions.from_problem(problem).replace(starts=("direct",))
    solution = solve(problem, planning=planning, options=options)
    assert solution.success, solution.message
    assert all(step["R_scale"] == 1.0 for step in solution.stats.steps)
    costs = {}
    for K in (100, 200):
        t = uniform_mesh(planning.ocp.t_final, K)
        x, u = start_point(planning, t, "coasting")
        direct = solve_direct(planning.ocp, t, x, u)
        assert direct.success, direct.message
        costs[K] = direct.cost
    extrapolated = (4 * costs[200] - costs[100]) / 3
    assert solution.cost["total"] == pytest.approx(extrapolated, rel=1e-4)


class LinearSystem:
    """``x' = A x + B u`` with its own Jacobians: a generic problem for the costate repair."""

    def __init__(self, A: np.ndarray, B: np.ndarray) -> None:
        self.A, self.B = A, B

    def state_derivative(self, t, x, u):
        return self.A @ x + self.B @ u

    def state_derivative_jacobians(self, t, x, u):
        m = x.shape[1]
        return np.repeat(self.A[:, :, None], m, axis=2), np.repeat(self.B[:, :, None], m, axis=2)


@given(seed=st.integers(0, 2**31 - 1), acting=st.sampled_from([2, 1]))
def test_consistent_costates_satisfy_the_control_law_with_the_least_change(seed, acting):
    """After the repair ``-R^{-1} B^T lambda / 2 = u`` for every control that acts (``acting``
    of the two: with one, B has a zero column and that control cannot be reached), and the
    change lies in the range of B (the least-norm one)."""
    from flexbvp.direct.transcription import consistent_costates

    rng = np.random.default_rng(seed)
    N, m = 4, 6
    B = rng.normal(size=(N, 2))
    B[:, acting:] = 0.0
    problem = LinearSystem(rng.normal(size=(N, N)), B)
    R = np.diag(rng.uniform(1e-6, 1.0, size=2))
    t, x = np.linspace(0.0, 1.0, m), rng.normal(size=(N, m))
    u, lam = rng.normal(size=(2, m)), rng.normal(size=(N, m))
    repaired = consistent_costates(problem, t, x, u, lam, R)
    law = -np.linalg.solve(R, B.T @ repaired) / 2
    assert_allclose(law[:acting], u[:acting], rtol=1e-8, atol=1e-8)
    change = repaired - lam
    in_range = B[:, :acting] @ np.linalg.lstsq(B[:, :acting], change, rcond=None)[0]
    assert_allclose(change, in_range, atol=1e-10 * (1.0 + np.max(np.abs(change))))
