"""Multiple shooting against closed forms, its Jacobian against finite differences, its errors.

Accuracy statements, used throughout: the method stops when every scaled continuity defect and
boundary residual is at most ``tol``; the arcs are integrated at ``rtol = tol / (100 sqrt(K))``.
For the well-conditioned cases here the solution error is then a small multiple of ``tol``
(measured: at most 2e-7 relative to ``1 + |y|`` at ``tol = 1e-6``), so ``10 tol`` relative to
``1 + |y|`` is a bound with a margin that still catches a lost order of magnitude.
"""

import dataclasses
import re
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

sys.path.insert(0, str(Path(__file__).parent))

import bvp_cases  # noqa: E402

from flexbvp.solvers import BVP, BVPSolution, shooting  # noqa: E402
from flexbvp.solvers.shooting import ShootingSetup, solve  # noqa: E402
from flexbvp.solvers.shooting.arcs import GROWTH_PER_ARC, MIN_ARCS, place_arcs  # noqa: E402
from flexbvp.solvers.shooting.driver import ShootingProblem  # noqa: E402
from flexbvp.solvers.shooting.propagation import (  # noqa: E402
    ArcPropagator,
    IntegrationFailed,
    OutputIntegrationFailed,
)

TOL = 1e-6

#: ``dense_unknowns`` values that force each linear-algebra path on every problem here.
LINEAR_ALGEBRA = {"dense": 10**9, "sparse": 0}

CASES = {
    "linear_quadratic": bvp_cases.linear_quadratic,
    "boundary_layer_1e-2": lambda: bvp_cases.boundary_layer(1e-2),
    "boundary_layer_1e-4": lambda: bvp_cases.boundary_layer(1e-4),
    "bratu": bvp_cases.bratu,
}


@pytest.fixture(params=sorted(LINEAR_ALGEBRA))
def linear_algebra(request):
    """Run a test through both Newton solvers (dense SVD trust region, sparse LU)."""
    return request.param


def assert_matches_exact(case, result, tol=TOL, points=401):
    t = np.linspace(case.bvp.a, case.bvp.b, points)
    exact = case.exact(t)
    assert_allclose(result.sol(t), exact, rtol=10 * tol, atol=10 * tol)
    assert_allclose(result.y, case.exact(result.t), rtol=10 * tol, atol=10 * tol)


# ---- closed forms ---------------------------------------------------------------------------


@pytest.mark.parametrize("name", sorted(CASES))
def test_closed_form(name, linear_algebra):
    case = CASES[name]()
    result = solve(
        case.bvp,
        case.t_guess,
        case.y_guess,
        tol=TOL,
        dense_unknowns=LINEAR_ALGEBRA[linear_algebra],
    )
    assert isinstance(result, BVPSolution)
    assert result.success, result.message
    assert result.status == 0
    assert result.method == "shooting"
    assert result.max_residual <= TOL
    assert result.extra["linear_algebra"] == linear_algebra
    assert result.nodes == result.extra["t_arcs"].size - 1
    assert result.niter >= 1 and result.nfev > 0 and result.njev > 0
    assert result.time_s > 0
    assert_matches_exact(case, result)


def test_output_grid_and_interpolant():
    case = bvp_cases.linear_quadratic()
    result = solve(case.bvp, case.t_guess, case.y_guess)
    n, K = case.bvp.n, result.nodes
    assert result.t[0] == case.bvp.a and result.t[-1] == case.bvp.b
    assert np.all(np.diff(result.t) > 0)
    assert result.y.shape == (n, result.t.size)
    # Every arc boundary is on the output grid, with the arc start there.
    t_arcs = result.extra["t_arcs"]
    assert np.all(np.isin(t_arcs, result.t))
    assert result.extra["arc_starts"].shape == (n, K)
    assert_allclose(
        result.y[:, np.searchsorted(result.t, t_arcs[:-1])],
        result.extra["arc_starts"],
        rtol=0,
        atol=0,
    )
    # The interpolant reproduces the grid values, and is continuous across arc boundaries to
    # within the defects.
    assert_allclose(result.sol(result.t), result.y, rtol=1e-12, atol=1e-12)
    inner = t_arcs[1:-1]
    assert_allclose(result.sol(inner - 1e-12), result.sol(inner), atol=10 * TOL)
    assert result.sol(1.0).shape == (n,)
    assert_allclose(result.sol(1.0), result.sol(np.array([1.0]))[:, 0])


# ---- the stiff, singularly perturbed case -----------------------------------------------------


def test_boundary_layer_needs_many_arcs():
    """eps = 1e-4: growth rate 100, so about 34 arcs of g h <= 3 each, by the default rule."""
    case = bvp_cases.boundary_layer(1e-4)
    result = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    assert result.success, result.message
    assert_allclose(result.extra["growth_rate"], 100.0, rtol=1e-12)
    assert result.nodes == 34
    assert result.extra["growth_per_arc"] <= GROWTH_PER_ARC + 1e-12
    # exp(g h) = exp(3) = 20 per arc, times the 1/sqrt(eps) = 100 of the unscaled y[1].
    assert result.extra["arc_amplification"] < 1e4
    assert result.extra["ivp_method"] == "DOP853"
    # The layer itself: y'(0) = -1/sqrt(eps) = -100.
    assert_allclose(result.sol(0.0)[1], -100.0, rtol=10 * TOL)
    assert_matches_exact(case, result)


def test_single_shooting_is_not_attempted_by_default():
    # Even a harmless problem gets MIN_ARCS arcs: the default never degenerates to one shot.
    case = bvp_cases.bratu()
    assert solve(case.bvp, case.t_guess, case.y_guess).nodes == MIN_ARCS


def test_long_arcs_switch_to_radau():
    # 4 arcs with g = 100 give g h = 25 > STIFF_GROWTH: the arcs are stiff (and the shooting
    # matrix ill-conditioned, which is why the default rule never does this).
    case = bvp_cases.boundary_layer(1e-4)
    setup = ShootingSetup.from_inputs(case.bvp, case.t_guess, case.y_guess, tol=TOL, arcs=4)
    assert setup.ivp_method == "Radau"
    assert_allclose(setup.growth_per_arc, 25.0)


@pytest.mark.parametrize("method", ["Radau", "BDF", "RK45"])
def test_ivp_method_override(method):
    case = bvp_cases.boundary_layer(1e-2)
    result = solve(case.bvp, case.t_guess, case.y_guess, ivp_method=method)
    assert result.success, result.message
    assert result.extra["ivp_method"] == method
    assert_matches_exact(case, result)


def test_arc_count_clamped_by_max_nodes_is_reported():
    case = bvp_cases.boundary_layer(1e-4)
    result = solve(case.bvp, case.t_guess, case.y_guess, max_nodes=20)
    assert result.nodes == 20
    assert "the growth rate asks for 34 arcs, clamped to 20" in result.message
    assert result.success, result.message
    assert_matches_exact(case, result)


@pytest.mark.parametrize("arcs", [1, 3, np.array([0.0, 0.3, 1.1, 2.0])])
def test_explicit_arcs(arcs):
    case = bvp_cases.linear_quadratic()
    result = solve(case.bvp, case.t_guess, case.y_guess, arcs=arcs)
    assert result.success, result.message
    expected = np.linspace(0.0, 2.0, arcs + 1) if np.ndim(arcs) == 0 else arcs
    assert_allclose(result.extra["t_arcs"], expected)
    assert_matches_exact(case, result)


def test_warm_start_on_the_same_arcs_is_immediate():
    case = bvp_cases.bratu()
    first = solve(case.bvp, case.t_guess, case.y_guess)
    again = solve(case.bvp, first.t, first.y, arcs=first.extra["t_arcs"])
    assert again.success
    assert again.niter == 1  # the guess is evaluated once and is already within tol
    assert_allclose(again.y, first.y, rtol=1e-9, atol=1e-12)


def test_dense_unknowns_is_the_largest_dense_system():
    # 4 arcs of a 4-state system: 16 unknowns, dense up to dense_unknowns = 16 inclusive
    case = bvp_cases.linear_quadratic()
    default = solve(case.bvp, case.t_guess, case.y_guess)
    assert default.nodes * case.bvp.n == 16
    assert default.extra["linear_algebra"] == "dense"  # 16 <= DENSE_UNKNOWNS
    assert shooting.DENSE_UNKNOWNS == 300
    at = solve(case.bvp, case.t_guess, case.y_guess, dense_unknowns=16)
    below = solve(case.bvp, case.t_guess, case.y_guess, dense_unknowns=15)
    assert at.extra["linear_algebra"] == "dense"
    assert below.extra["linear_algebra"] == "sparse"
    assert at.success and below.success, (at.message, below.message)
    assert_matches_exact(case, below)


def test_setup_is_frozen():
    case = bvp_cases.linear_quadratic()
    setup = ShootingSetup.from_inputs(case.bvp, case.t_guess, case.y_guess)
    with pytest.raises(dataclasses.FrozenInstanceError):
        setup.dense_unknowns = 0


# ---- the residual Jacobian ----------------------------------------------------------------------


def _fd_jacobian(residual, x, step=1e-5):
    """Central differences of ``residual`` at ``x``, shape (m, len(x))."""
    columns = []
    for j in range(x.size):
        dx = np.zeros_like(x)
        dx[j] = step * max(1.0, abs(x[j]))
        columns.append((residual(x + dx) - residual(x - dx)) / (2 * dx[j]))
    return np.stack(columns, axis=1)


@pytest.mark.parametrize("name", ["bratu", "linear_quadratic"])
@pytest.mark.parametrize("dense", [True, False])
def test_jacobian_matches_finite_differences(name, dense):
    """The variational Jacobian is the derivative of the residual that the method solves.

    A tight tol (1e-10, so rtol ~ 5e-13) keeps the integration noise in the central
    differences (noise / step ~ 1e-7) below the 1e-6 comparison; a non-solution point so that
    nothing vanishes by accident; a scale so that the scaled blocks are exercised.
    """
    case = CASES[name]()
    bvp = dataclasses.replace(case.bvp, scale=np.linspace(0.5, 2.0, case.bvp.n))
    setup = ShootingSetup.from_inputs(
        bvp,
        case.t_guess,
        case.y_guess + 0.3,
        tol=1e-10,
        arcs=3,
        dense_unknowns=LINEAR_ALGEBRA["dense" if dense else "sparse"],
    )
    problem = ShootingProblem(setup)
    x = problem.x_guess() + 0.1 * np.sin(np.arange(problem.K * problem.n))
    jac = problem.jacobian(x)
    assert isinstance(jac, np.ndarray) == dense
    jac = jac if dense else jac.toarray()
    numeric = _fd_jacobian(problem.residual, x)
    assert_allclose(jac, numeric, rtol=1e-6, atol=1e-6 * np.max(np.abs(numeric)))


def test_jacobian_is_block_bidiagonal_plus_bc_rows():
    case = bvp_cases.linear_quadratic()
    setup = ShootingSetup.from_inputs(
        case.bvp, case.t_guess, case.y_guess, tol=TOL, arcs=5, dense_unknowns=0
    )
    problem = ShootingProblem(setup)
    jac = problem.jacobian(problem.x_guess()).toarray()
    n, K = problem.n, problem.K
    allowed = np.zeros((K, K), dtype=bool)
    for k in range(K - 1):
        allowed[k, k] = allowed[k, k + 1] = True
    allowed[K - 1, 0] = allowed[K - 1, K - 1] = True
    blocks = np.abs(jac).reshape(K, n, K, n).max(axis=(1, 3)) > 0
    assert not np.any(blocks & ~allowed)
    # The continuity blocks on the superdiagonal are -I.
    for k in range(K - 1):
        assert_allclose(jac[k * n : (k + 1) * n, (k + 1) * n : (k + 2) * n], -np.eye(n))


def test_finite_difference_fun_jac_fallback_is_reported():
    case = bvp_cases.bratu()
    bvp = dataclasses.replace(case.bvp, fun_jac=None, bc_jac=None)
    result = solve(bvp, case.t_guess, case.y_guess)
    assert result.success, result.message
    assert result.extra["jacobian"] == "finite-difference"
    assert "fun_jac not given" in result.message
    assert "bc_jac not given" in result.message
    assert_matches_exact(case, result)


# ---- scaling ------------------------------------------------------------------------------------


def _tiny_costates(case, factor=1e-6):
    """``case`` in the variables ``z = D y``, ``D = diag(1, 1, factor, factor)``."""
    D = np.array([1.0, 1.0, factor, factor])
    bvp = case.bvp

    def fun(t, z):
        return D[:, None] * bvp.fun(t, z / D[:, None])

    def fun_jac(t, z):
        return D[:, None, None] * bvp.fun_jac(t, z / D[:, None]) / D[None, :, None]

    def bc(za, zb):
        # The costate condition lambda(T) = 0 becomes z(T) = 0, in z's (tiny) units.
        return D * bvp.bc(za / D, zb / D)

    def bc_jac(za, zb):
        da, db = bvp.bc_jac(za / D, zb / D)
        return D[:, None] * da / D[None, :], D[:, None] * db / D[None, :]

    return D, BVP(fun=fun, bc=bc, a=bvp.a, b=bvp.b, n=bvp.n, fun_jac=fun_jac, bc_jac=bc_jac)


def test_scale_makes_tiny_costates_as_accurate_as_states():
    """With ``scale = D`` the method works in ``z / D = y``: the same iteration as unscaled."""
    case = bvp_cases.linear_quadratic()
    D, tiny = _tiny_costates(case)
    plain = solve(case.bvp, case.t_guess, case.y_guess)
    scaled = solve(dataclasses.replace(tiny, scale=D), case.t_guess, D[:, None] * case.y_guess)
    assert plain.success and scaled.success, (plain.message, scaled.message)
    assert scaled.nodes == plain.nodes and scaled.niter == plain.niter
    assert_allclose(scaled.max_residual, plain.max_residual, rtol=1e-6, atol=1e-15)
    t = np.linspace(case.bvp.a, case.bvp.b, 101)
    # The costates, of order 1e-6, to the same relative accuracy as the states.
    assert_allclose(scaled.sol(t) / D[:, None], case.exact(t), rtol=10 * TOL, atol=10 * TOL)


def test_scale_is_validated():
    case = bvp_cases.linear_quadratic()
    bad = dataclasses.replace(case.bvp, scale=np.ones(3))
    with pytest.raises(
        ValueError,
        match=re.escape("`bvp.scale` is expected to have shape (4,), but actually has (3,)."),
    ):
        solve(bad, case.t_guess, case.y_guess)
    bad = dataclasses.replace(case.bvp, scale=np.array([1.0, 0.0, 1.0, 1.0]))
    with pytest.raises(ValueError, match=re.escape("`bvp.scale` must be finite and positive.")):
        solve(bad, case.t_guess, case.y_guess)


# ---- misuse ------------------------------------------------------------------------------------


def _bad_return(case, name, value):
    return dataclasses.replace(case.bvp, **{name: lambda *args: value})


@pytest.mark.parametrize(
    ("change", "message"),
    [
        (lambda c: dict(y=c.y_guess[:3]), "`y` is expected to have 4 rows, but actually has 3."),
        (
            lambda c: dict(y=c.y_guess[:, :-1]),
            "`y` is expected to have 11 columns, but actually has 10.",
        ),
        (lambda c: dict(y=c.y_guess[0]), "`y` must be 2-dimensional, but has shape (11,)."),
        (lambda c: dict(t=c.t_guess[::-1]), "`t` must be strictly increasing."),
        (lambda c: dict(t=c.t_guess[None]), "`t` must be 1-dimensional, but has shape (1, 11)."),
        (lambda c: dict(t=c.t_guess * 0.9), "`t` must span [a, b] = [0, 2], but spans [0, 1.8]."),
        (lambda c: dict(y=np.where(c.y_guess == 1.0, np.nan, c.y_guess)), "`y` must be finite."),
        (lambda c: dict(tol=-1.0), "`tol` must be positive and finite, but is -1.0."),
        (lambda c: dict(tol=1e-16), "`tol` must be at least 100 * machine epsilon"),
        (
            lambda c: dict(max_iterations=0),
            "`max_iterations` must be a positive integer, but is 0.",
        ),
        (lambda c: dict(max_nodes=2.5), "`max_nodes` must be a positive integer, but is 2.5."),
        (lambda c: dict(arcs=0), "`arcs` must be a positive integer, but is 0."),
        (
            lambda c: dict(arcs=10, max_nodes=5),
            "`arcs` asks for 10 arcs, more than `max_nodes` = 5.",
        ),
        (
            lambda c: dict(arcs=np.array([0.0, 1.5, 1.0, 2.0])),
            "`arcs` boundaries must be finite and strictly increasing.",
        ),
        (
            lambda c: dict(arcs=np.array([0.0, 1.0])),
            "`arcs` must span [a, b] = [0, 2], but spans [0, 1].",
        ),
        (
            lambda c: dict(ivp_method="LSODA"),
            "`ivp_method` must be one of 'BDF', 'DOP853', 'RK23', 'RK45', 'Radau' or None, "
            "but is 'LSODA'.",
        ),
        (lambda c: dict(verbose=3), "`verbose` must be 0, 1 or 2, but is 3."),
        (
            lambda c: dict(dense_unknowns=-1),
            "`dense_unknowns` must be a non-negative integer, but is -1.",
        ),
        (
            lambda c: dict(dense_unknowns=True),
            "`dense_unknowns` must be a non-negative integer, but is True.",
        ),
        (
            lambda c: dict(bvp=_bad_return(c, "fun", np.zeros((4, 10)))),
            "`fun` return is expected to have shape (4, 11), but actually has (4, 10).",
        ),
        (
            lambda c: dict(bvp=_bad_return(c, "fun_jac", np.zeros((4, 4)))),
            "`fun_jac` return is expected to have shape (4, 4, 11), but actually has (4, 4).",
        ),
        (
            lambda c: dict(bvp=_bad_return(c, "bc", np.zeros(3))),
            "`bc` return is expected to have shape (4,), but actually has (3,).",
        ),
        (
            lambda c: dict(bvp=_bad_return(c, "bc_jac", (np.zeros((4, 4)), np.zeros((4, 3))))),
            "`bc_jac[1]` return is expected to have shape (4, 4), but actually has (4, 3).",
        ),
        (
            lambda c: dict(bvp=_bad_return(c, "fun", np.full((4, 11), np.inf))),
            "`fun` returned non-finite values on the initial guess.",
        ),
        (
            lambda c: dict(bvp={"fun": None}),
            "`bvp` is expected to be a flexbvp.solvers.BVP, but actually is dict.",
        ),
    ],
)
def test_bad_input_messages(change, message):
    case = bvp_cases.linear_quadratic()
    arguments = dict(bvp=case.bvp, t=case.t_guess, y=case.y_guess)
    arguments.update(change(case))
    bvp, t, y = arguments.pop("bvp"), arguments.pop("t"), arguments.pop("y")
    with pytest.raises(ValueError, match=re.escape(message)):
        solve(bvp, t, y, **arguments)


def test_unknown_option_is_an_error():
    case = bvp_cases.linear_quadratic()
    with pytest.raises(TypeError, match="unexpected keyword argument 'bc_tol'"):
        solve(case.bvp, case.t_guess, case.y_guess, bc_tol=1e-6)


# ---- non-convergence is a result ---------------------------------------------------------------


def test_iteration_budget_exhausted_is_a_result(linear_algebra):
    case = bvp_cases.bratu()
    result = solve(
        case.bvp,
        case.t_guess,
        case.y_guess + 3.0,
        max_iterations=1,
        dense_unknowns=LINEAR_ALGEBRA[linear_algebra],
        # one solve's budget: the refinements after a failure have budgets of their own
        refinements=0,
    )
    assert not result.success
    assert result.extra["linear_algebra"] == linear_algebra
    assert result.status == shooting.STATUS_MAX_ITERATIONS
    assert "max_iterations = 1 residual evaluations used up" in result.message
    assert result.niter == 1
    assert result.max_residual > TOL
    # The best iterate, with a usable interpolant.
    assert result.y.shape == (2, result.t.size)
    assert result.sol(np.linspace(0.0, 1.0, 5)).shape == (2, 5)


def test_problem_without_solution_stalls_without_raising(linear_algebra):
    # Bratu's problem has no solution for lam > 3.51.
    case = bvp_cases.bratu()

    def fun(t, y):
        return np.vstack([y[1], -4.0 * np.exp(y[0])])

    def fun_jac(t, y):
        jac = np.zeros((2, 2, y.shape[1]))
        jac[0, 1] = 1.0
        jac[1, 0] = -4.0 * np.exp(y[0])
        return jac

    bvp = dataclasses.replace(case.bvp, fun=fun, fun_jac=fun_jac)
    result = solve(
        bvp,
        case.t_guess,
        case.y_guess,
        max_iterations=30,
        dense_unknowns=LINEAR_ALGEBRA[linear_algebra],
        refinements=0,
    )
    assert not result.success
    assert result.extra["linear_algebra"] == linear_algebra
    assert result.status in (shooting.STATUS_MAX_ITERATIONS, shooting.STATUS_STALLED)
    assert result.niter <= 30
    assert np.isfinite(result.max_residual) and result.max_residual > TOL


def test_blow_up_from_the_guess_is_a_result():
    # y' = y^2 from y = 10 blows up at t = 0.1, inside the first arc (h = 0.25).
    bvp = BVP(
        fun=lambda t, y: y**2,
        bc=lambda ya, yb: ya - 10.0,
        a=0.0,
        b=1.0,
        n=1,
        fun_jac=lambda t, y: 2.0 * y[None],
        bc_jac=lambda ya, yb: (np.eye(1), np.zeros((1, 1))),
    )
    t = np.linspace(0.0, 1.0, 5)
    result = solve(bvp, t, np.full((1, 5), 10.0), refinements=0)
    assert not result.success
    assert result.status == shooting.STATUS_INITIAL_INTEGRATION_FAILED
    assert "cannot be integrated from the initial guess" in result.message
    assert_allclose(result.y, np.full((1, 5), 10.0))
    assert_allclose(result.sol(np.array([0.5])), [[10.0]])


def test_verbose_goes_to_stderr(capsys):
    case = bvp_cases.linear_quadratic()
    solve(case.bvp, case.t_guess, case.y_guess, verbose=2)
    captured = capsys.readouterr()
    assert captured.out == ""
    assert "shooting: 4 arcs" in captured.err
    assert "iteration   1" in captured.err
    assert "converged" in captured.err
    solve(case.bvp, case.t_guess, case.y_guess, verbose=0)
    assert capsys.readouterr().err == ""


def _run_with(propagator_class, case):
    """Solve ``case`` as :func:`solve` does, with arcs integrated by ``propagator_class``."""
    setup = ShootingSetup.from_inputs(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    return ShootingProblem(setup, propagator=propagator_class(setup)).run()


def test_an_iterate_that_cannot_be_integrated_for_output_is_a_failure():
    # seen on the three-link arm: the accepted arc starts failed the dense-output integration;
    # that must come back as success = False with the reason, never as an exception
    class RefusingOutput(ArcPropagator):
        def output(self, starts):
            raise OutputIntegrationFailed(
                "the final arcs could not be integrated for output (test)"
            )

    case = bvp_cases.linear_quadratic()
    res = _run_with(RefusingOutput, case)
    assert not res.success
    assert res.status == shooting.STATUS_STALLED
    assert "could not be integrated for output (test)" in res.message
    assert res.y.shape == case.y_guess.shape


def test_output_is_integrated_again_with_sensitivities_when_it_fails_without():
    # seen on the three-link arm at R = 1: the accepted starts (integrated with sensitivities)
    # failed the cheaper output integration without them. Repeating the accepted integration
    # takes the same steps, so the result must still be the solution (checked against the
    # closed form) and say how its output was obtained.
    class FailingWithoutSensitivities(ArcPropagator):
        def integrate(self, starts, sensitivities=True, dense_output=False):
            if not sensitivities:
                raise IntegrationFailed("non-finite derivative at tau = 0.5 (test)")
            return super().integrate(starts, sensitivities, dense_output)

    case = bvp_cases.linear_quadratic()
    res = _run_with(FailingWithoutSensitivities, case)
    assert res.success, res.message
    assert "output integrated with sensitivities" in res.message
    assert_matches_exact(case, res)
    assert res.sol(1.0).shape == (case.bvp.n,)


def test_output_failure_with_sensitivities_too_is_a_failure():
    class FailingDenseOutput(ArcPropagator):
        def integrate(self, starts, sensitivities=True, dense_output=False):
            if dense_output:
                raise IntegrationFailed("non-finite derivative (test)")
            return super().integrate(starts, sensitivities, dense_output)

    case = bvp_cases.linear_quadratic()
    res = _run_with(FailingDenseOutput, case)
    assert not res.success
    assert "with sensitivities: non-finite derivative (test)" in res.message


def test_fast_oscillations_get_more_arcs_than_growth_alone():
    # all arcs share one step sequence, so an arc should not hold more than about
    # RADIANS_PER_ARC radians of the fastest oscillation: int rho dt = 200 over [0, 2] gives
    # 10 arcs where the growth rate (int g dt / 3 = 0.67) asks for the minimum of 4
    t = np.linspace(0.0, 2.0, 41)
    t_arcs, wanted = place_arcs(t, np.full(t.size, 1.0), np.full(t.size, 100.0), 2000)
    assert wanted == 10 and t_arcs.size == 11
    assert_allclose(t_arcs, np.linspace(0.0, 2.0, 11))
    # where the oscillation rule does not ask for more, the arcs are the growth rule's exactly
    growth = 5.0 + 4.0 * np.sin(t)
    alone, wanted_alone = place_arcs(t, growth, np.zeros(t.size), 2000)
    with_radius, wanted_radius = place_arcs(t, growth, 2.0 * growth, 2000)
    assert wanted_alone == wanted_radius and np.array_equal(alone, with_radius)


def test_a_singular_newton_matrix_inside_the_integrator_is_a_failure_not_a_crash(monkeypatch):
    # Radau and BDF factor their Newton matrix with SuperLU, which raises RuntimeError ("Factor
    # is exactly singular") at some trial points; that must end as a failed solve, not a crash
    import flexbvp.solvers.shooting.propagation as propagation

    def singular(*args, **kwargs):
        raise RuntimeError("Factor is exactly singular")

    monkeypatch.setattr(propagation, "solve_ivp", singular)
    case = bvp_cases.linear_quadratic()
    result = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL, ivp_method="Radau")
    assert not result.success
    assert "the implicit integrator failed: Factor is exactly singular" in result.message
