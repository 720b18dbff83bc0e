"""The second-order check (Jacobi's condition) of ``flexbvp.solvers.conjugate_points``.

Reference values:

- closed form: for ``x' = u`` with cost ``int u^2 - w^2 x^2 dt``, ``x(0)`` fixed and ``x(tf)``
  free, the Jacobi field with ``dlambda(tf) = 0`` is ``X(t) = cos(w (tf - t))``: conjugate points
  at ``tf - (2j + 1) pi / (2 w)``, none when ``w tf < pi / 2``;
- the linear-quadratic regulator (``Q >= 0``, ``R > 0``) is convex: no conjugate point on any
  horizon;
- an independent method: the Riccati equation of the accessory problem integrated backward by
  ``solve_ivp`` (Radau, adaptive), whose solution escapes to infinity at the conjugate point;
- the paper arm's second extremal (continuation started at R = 1e-2, J1 = 0.58, README "Known
  limitations"), which the check must flag, and the paper's optimum, which it must pass.
"""

from __future__ import annotations

import math

import bvp_cases
import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp
from scipy.linalg import expm, matrix_balance

import flexbvp
from flexbvp import SolveOptions
from flexbvp.examples import load_example
from flexbvp.solution import Solution
from flexbvp.solvers import BVPSolution
from flexbvp.solvers.conjugate_points import expm_stack, jacobi_check


def _oscillator_jacobian(frequencies):
    """``d y'/d y`` of the decoupled problems ``x_i' = u_i``, cost ``u_i^2 - w_i^2 x_i^2``.

    ``H = u^2 - w^2 x^2 + lambda u``, ``u = -lambda / 2``: ``x' = -lambda / 2``,
    ``lambda' = 2 w^2 x``.
    """
    N = len(frequencies)
    J = np.zeros((2 * N, 2 * N))
    for i, w in enumerate(frequencies):
        J[i, N + i] = -0.5
        J[N + i, i] = 2.0 * w**2

    def jacobian(t):
        return np.repeat(J[:, :, None], np.size(t), axis=2)

    return jacobian


def test_expm_stack_matches_scipy_expm():
    rng = np.random.default_rng(7)
    for scale in (0.0, 1e-3, 0.3, 3.0, 30.0, 300.0):
        a = rng.normal(size=(20, 8, 8)) * scale / 4
        reference = np.stack([expm(m) for m in a])
        size = np.abs(reference).max(axis=(1, 2))[:, None, None]
        # measured up to 9e-13 at scale 300 (16 x 16)
        assert np.max(np.abs(expm_stack(a) - reference) / size) < 1e-11


@pytest.mark.parametrize("t_final", [0.5, 1.5, 1.6, 3.0, 5.0])
def test_scalar_conjugate_point_matches_the_closed_form(t_final):
    result = jacobi_check(np.linspace(0.0, t_final, 41), _oscillator_jacobian([1.0]))
    if t_final < math.pi / 2:
        assert result.minimum and result.conjugate_point is None
    else:
        assert not result.minimum
        # the latest one: tf - pi/2 (measured error 5e-6 on 21 nodes)
        assert_allclose(result.conjugate_point, t_final - math.pi / 2, atol=1e-4)


@pytest.mark.parametrize("t_final", [1.0, 3.0, 4.0, 7.0])
def test_fixed_final_state_conjugate_point_matches_the_closed_form(t_final):
    # x(tf) fixed: dx(tf) = 0 and dlambda(tf) free, so X(t) = sin(w (tf - t)) / (2 w) with
    # conjugate points at tf - j pi / w; none when w tf < pi
    result = jacobi_check(np.linspace(0.0, t_final, 41), _oscillator_jacobian([1.0]), fixed=[0])
    if t_final < math.pi:
        assert result.minimum
    else:
        # measured error 7e-6 (4 s) and 4e-5 (7 s) on 41 nodes
        assert_allclose(result.conjugate_point, t_final - math.pi, atol=1e-4)


def test_the_latest_of_several_conjugate_points_is_reported():
    # w = 1 has one at tf - pi/2 = 1.43, w = 3 at tf - pi/6 = 2.48, 1.43, 0.39
    result = jacobi_check(np.linspace(0.0, 3.0, 301), _oscillator_jacobian([1.0, 3.0]))
    assert_allclose(result.conjugate_point, 3.0 - math.pi / 6, atol=1e-4)


@pytest.mark.parametrize("t_final", [2.0, 20.0])
def test_a_convex_linear_quadratic_problem_has_no_conjugate_point(t_final):
    case = bvp_cases.linear_quadratic(t_final=t_final)
    t = np.linspace(0.0, t_final, 201)
    result = jacobi_check(t, lambda s: case.bvp.fun_jac(s, case.exact(s)))
    assert result.minimum
    assert 0 < result.min_sigma <= 1


@given(
    frequencies=st.lists(st.floats(0.2, 5.0), min_size=1, max_size=3),
    t_final=st.floats(0.2, 4.0),
)
def test_decoupled_oscillators_match_the_closed_form(frequencies, t_final):
    # the latest conjugate point is the fastest oscillator's, at tf - pi / (2 w_max)
    t = np.linspace(0.0, t_final, 401)
    crossings = np.array(
        [t_final - (2 * j + 1) * math.pi / (2 * w) for w in frequencies for j in range(20)]
    )
    crossings = np.sort(crossings[crossings > 0])
    # the sign test sees a crossing only when it is alone in its mesh interval (module
    # docstring): equal frequencies cross together, and det X keeps its sign
    assume(np.all(np.diff(crossings) > 2 * (t[1] - t[0])))
    result = jacobi_check(t, _oscillator_jacobian(frequencies))
    expected = t_final - math.pi / (2 * max(frequencies))
    if expected < -1e-3:
        assert result.minimum
    elif expected > 1e-3:
        assert_allclose(result.conjugate_point, expected, atol=1e-3)


@given(seed=st.integers(0, 2**32 - 1), size=st.integers(1, 4), t_final=st.floats(0.5, 10.0))
def test_convex_linear_quadratic_problems_never_have_a_conjugate_point(seed, size, t_final):
    # x' = A x + B u, cost x^T Q x + u^T R u with Q >= 0, R > 0: the cost is convex in u, so
    # every extremal is the global minimum. H = x^T Q x + u^T R u + lambda^T (A x + B u) gives
    # u = -R^-1 B^T lambda / 2 and lambda' = -2 Q x - A^T lambda.
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(size, size))
    B = rng.normal(size=(size, 1))
    C = rng.normal(size=(size, size))
    Q = C.T @ C
    R = np.array([[rng.uniform(0.01, 1.0)]])
    J = np.block([[A, -0.5 * B @ np.linalg.solve(R, B.T)], [-2.0 * Q, -A.T]])
    result = jacobi_check(
        np.linspace(0.0, t_final, 201), lambda t: np.repeat(J[:, :, None], np.size(t), axis=2)
    )
    assert result.minimum


def test_bad_meshes_are_refused():
    jacobian = _oscillator_jacobian([1.0])
    with pytest.raises(ValueError, match="strictly increasing 1-d mesh"):
        jacobi_check(np.array([0.0, 1.0, 1.0]), jacobian)
    with pytest.raises(ValueError, match="strictly increasing 1-d mesh"):
        jacobi_check(np.array([0.0]), jacobian)
    with pytest.raises(ValueError, match="non-finite values along the trajectory"):
        jacobi_check(np.linspace(0, 1, 5), lambda t: np.full((2, 2, np.size(t)), np.nan))
    with pytest.raises(ValueError, match=r"`fixed` must hold state indices in \[0, 1\)"):
        jacobi_check(np.linspace(0, 1, 5), jacobian, fixed=[1])
    with pytest.raises(ValueError, match=r"expected to return shape \(2N, 2N, 4\)"):
        jacobi_check(np.linspace(0, 1, 5), lambda t: np.zeros((3, 3, np.size(t))))


# ---------------------------------------------------------------- the paper arm's extremals


def _riccati_escape(solution):
    """Where the backward Riccati solution P = Lambda X^-1 of the accessory problem escapes.

    ``P' = C + D P - P A - P B P``, ``P(tf) = 0``, with ``[[A, B], [C, D]]`` the state-costate
    Jacobian; integrated by Radau from ``tf`` towards 0 in balanced coordinates. Returns the
    time where ``max |P|`` passes 1e8, or None if it reaches ``t = 0`` bounded.
    """
    ocp, R_scale = solution.ocp, solution.R_scale
    N = ocp.layout.N

    def jacobian(t):
        t = np.atleast_1d(t)
        return ocp.rhs_jacobian(t, solution.y(t), R_scale)

    mean = np.mean(np.abs(np.moveaxis(jacobian(solution.mesh), -1, 0)), axis=0)
    _, (balance, _) = matrix_balance(mean, permute=False, separate=True)

    def riccati(t, p):
        J = jacobian(t)[:, :, 0] * balance[None, :] / balance[:, None]
        A, B, C, D = J[:N, :N], J[:N, N:], J[N:, :N], J[N:, N:]
        P = p.reshape(N, N)
        return (C + D @ P - P @ A - P @ B @ P).ravel()

    def escape(t, p):
        return 1e8 - np.max(np.abs(p))

    escape.terminal = True
    result = solve_ivp(
        riccati,
        (ocp.t_final, 0.0),
        np.zeros(N * N),
        method="Radau",
        rtol=1e-7,
        atol=1e-9,
        events=escape,
    )
    assert result.status in (0, 1), result.message
    return float(result.t_events[0][0]) if result.status == 1 else None


@pytest.fixture(scope="module")
def paper_optimum(paper_deflection):
    return paper_deflection


@pytest.fixture(scope="module")
def second_extremal():
    # The continuation started at R = 1e-2 instead of 1 reaches another solution of the
    # necessary conditions (README, "Known limitations"): J1 = 0.58 against 1.44e-3.
    problem = load_example("paper-deflection")
    # the plain continuation, unguarded: the robust search would refuse this branch and find
    # the minimum (tests/test_search.py)
    options = SolveOptions.from_problem(problem).replace(
        start_control_weight=1e-2, guard=False, starts=("continuation",)
    )
    solution = flexbvp.solve(problem, options=options)
    assert solution.success, solution.message
    assert solution.metrics["J_deflection"] > 0.1
    return solution


def test_the_paper_optimum_passes_the_second_order_check(paper_optimum):
    check = paper_optimum.second_order
    assert check.minimum, check.describe()
    assert not any("conjugate point" in w for w in paper_optimum.warnings)
    assert paper_optimum.summary()["second_order"]["local_minimum"] is True
    # the independent Riccati integration stays bounded on [0, tf] too
    assert _riccati_escape(paper_optimum) is None


def test_the_second_extremal_is_flagged_as_no_minimum(second_extremal):
    check = second_extremal.second_order
    assert not check.minimum
    # the Riccati solution escapes at 1.27564 s (measured); the sweep on the solver's mesh
    # interpolates the sign change of det X to 1.2781 s
    escape = _riccati_escape(second_extremal)
    assert escape is not None
    assert_allclose(check.conjugate_point, escape, atol=0.01)
    warning = next(w for w in second_extremal.warnings if "conjugate point" in w)
    assert "not a minimum" in warning
    summary = second_extremal.summary()["second_order"]
    assert summary["local_minimum"] is False
    assert_allclose(summary["conjugate_point"], check.conjugate_point)


def test_the_check_converges_with_the_mesh(second_extremal):
    ocp, R_scale = second_extremal.ocp, second_extremal.R_scale
    mesh = second_extremal.mesh
    halves = np.sort(np.concatenate([mesh, 0.5 * (mesh[1:] + mesh[:-1])]))
    refined = jacobi_check(halves, lambda t: ocp.rhs_jacobian(t, second_extremal.y(t), R_scale))
    # measured 1.2781 and 1.2759 s
    assert_allclose(
        refined.conjugate_point, second_extremal.second_order.conjugate_point, atol=5e-3
    )


def test_a_trajectory_that_cannot_be_checked_says_so(paper_optimum):
    # e.g. a failed solve's iterate with non-finite values or outside the workspace: the
    # check reports why instead of raising from summary() or warnings
    rows = paper_optimum.y_mesh.shape[0]
    iterate = BVPSolution(
        success=True,
        status=0,
        message="The algorithm converged to the desired accuracy.",
        t=paper_optimum.mesh,
        y=np.full_like(paper_optimum.y_mesh, np.nan),
        sol=lambda t: np.full((rows, np.size(t)), np.nan),
        method="collocation",
    )
    broken = Solution(flexbvp.build(paper_optimum.problem), iterate, paper_optimum.stats)
    check = broken.second_order
    assert not check.checked and not check.minimum
    assert check.describe().startswith("second-order check: not available (")
    assert check.to_dict()["local_minimum"] is None
    assert check.describe() in broken.warnings
    # and a trajectory that is nowhere finite is off the path: not a success
    assert not broken.success and broken.message.startswith("the tip is off the path")


def test_a_stiff_extremal_is_swept_in_split_steps_without_overflow():
    """``x' = u``, cost ``u^2 + q x^2`` (a convex linear-quadratic problem: no conjugate point):
    ``x' = -lambda / 2``, ``lambda' = -2 q x``, eigenvalues ``+-sqrt(q)``. At ``sqrt(q) = 1000``
    on 10 intervals of 0.1 each step would grow by ``e^100``: the sweep splits every interval
    into ``ceil(100 / MAX_STEP_GROWTH) = 3`` and still finds the minimum. Also with a second,
    slow component, whose intervals need no split: the split follows the fastest one."""
    from flexbvp.solvers.conjugate_points import MAX_STEP_GROWTH

    for rates in ([1000.0], [1000.0, 1.0]):
        N = len(rates)
        J = np.zeros((2 * N, 2 * N))
        for i, rate in enumerate(rates):
            J[i, N + i] = -0.5
            J[N + i, i] = -2.0 * rate**2

        def jacobian(t, J=J):
            return np.repeat(J[:, :, None], np.size(t), axis=2)

        result = jacobi_check(np.linspace(0.0, 1.0, 11), jacobian)
        assert result.minimum, result
        assert result.steps == 10 * math.ceil(1000.0 * 0.1 / MAX_STEP_GROWTH)
        assert 0.0 < result.min_sigma <= 1.0


@given(
    seed=st.integers(0, 2**31 - 1),
    half=st.integers(1, 4),
    steps=st.integers(1, 120),
    size=st.floats(0.01, 3.0),
)
def test_the_grouped_sweep_gives_the_bases_of_one_orthonormalisation_per_step(
    seed, half, steps, size
):
    """``_node_bases`` orthonormalises once per group of steps; the reference here, written
    independently, does so after every step (``W_k = P_k W_k+1``, QR with positive diagonal).
    Random propagators ``expm(-Omega_k)``, ``|Omega_k|`` up to a few units, so that groups of
    one step and of many both occur."""
    from flexbvp.solvers.conjugate_points import _node_bases, _orthonormal

    rng = np.random.default_rng(seed)
    omega = size * rng.standard_normal((steps, 2 * half, 2 * half)) / (2 * half)
    propagators = np.stack([expm(-a) for a in omega])
    final, _ = _orthonormal(rng.standard_normal((2 * half, half)))
    grouped = _node_bases(propagators, omega, final)
    basis, expected = final, np.empty_like(grouped)
    for k in range(steps - 1, -1, -1):
        q, r = np.linalg.qr(propagators[k] @ basis)
        basis = expected[k] = q * np.sign(np.diag(r))
    assert_allclose(grouped, expected, atol=1e-9)
