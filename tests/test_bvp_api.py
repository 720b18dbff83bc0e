"""``flexbvp.solvers.solve_bvp``: SciPy's interface, by collocation, shooting and auto.

The problems are the examples of ``scipy.integrate.solve_bvp``'s documentation and tests; the
reference answers come from their closed forms (Bratu's problem: the analytic solution of
``y'' + exp(y) = 0``; Sturm-Liouville: the eigenvalue ``2 pi``; the Emden equation with its
singular term: ``(1 + x^2 / 3)^(-1/2)``), and from plain ``scipy.integrate.solve_bvp`` on the
same input where the test says so.
"""

import math
import time

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_bvp as scipy_solve_bvp
from scipy.optimize import brentq

from flexbvp.solvers import BVPResult, shooting, solve_bvp

SCIPY_FIELDS = (
    "sol",
    "p",
    "x",
    "y",
    "yp",
    "rms_residuals",
    "niter",
    "status",
    "message",
    "success",
)


# ---- Bratu's problem: y'' + exp(y) = 0, y(0) = y(1) = 0 (SciPy's first example) ---------------


def bratu_fun(x, y):
    return np.vstack((y[1], -np.exp(y[0])))


def bratu_bc(ya, yb):
    return np.array([ya[0], yb[0]])


def bratu_slopes():
    """``y'(0)`` of Bratu's two solutions (lambda = 1), from the closed form
    ``y = -2 ln(cosh((x - 1/2) theta / 2) / cosh(theta / 4))`` with
    ``theta = sqrt(2) cosh(theta / 4)``: ``y'(0) = theta tanh(theta / 4)``."""
    g = lambda theta: theta - math.sqrt(2.0) * math.cosh(theta / 4.0)  # noqa: E731
    thetas = brentq(g, 0.1, 4.0), brentq(g, 4.0, 20.0)
    return [theta * math.tanh(theta / 4.0) for theta in thetas]


@pytest.mark.parametrize("method", ["collocation", "shooting", "auto"])
@pytest.mark.parametrize("start, branch", [(0.0, 0), (3.0, 1)])
def test_bratu_gives_both_solutions_as_scipy_does(method, start, branch):
    # SciPy's documentation: from y = 0 the lower solution, from y = 3 the upper one.
    x = np.linspace(0, 1, 5)
    y = np.zeros((2, x.size))
    y[0] = start
    res = solve_bvp(bratu_fun, bratu_bc, x, y, method=method)
    assert isinstance(res, BVPResult)
    for name in SCIPY_FIELDS:
        assert name in res
    assert res.success, res.message
    assert res.status == 0
    # tol = 1e-3 (SciPy's default) on the residual: the slope is within that of the closed form
    assert res.sol(np.array([0.0]))[1, 0] == pytest.approx(bratu_slopes()[branch], abs=2e-3)
    plain = scipy_solve_bvp(bratu_fun, bratu_bc, x, y)
    x_check = np.linspace(0, 1, 11)
    assert_allclose(res.sol(x_check), plain.sol(x_check), atol=3e-3)
    assert res.yp.shape == res.y.shape == (2, res.x.size)
    assert res.method == ("shooting" if method == "shooting" else "collocation")
    assert np.isfinite(res.error_estimate)


def test_collocation_is_plain_solve_bvp():
    # method="collocation" without p, S or scale is SciPy's solver on the same input: the
    # same mesh and the same values, to rounding
    x = np.linspace(0, 1, 5)
    y = np.zeros((2, x.size))
    res = solve_bvp(bratu_fun, bratu_bc, x, y, tol=1e-5)
    plain = scipy_solve_bvp(bratu_fun, bratu_bc, x, y, tol=1e-5)
    assert_allclose(res.x, plain.x, rtol=0, atol=1e-14)
    assert_allclose(res.y, plain.y, rtol=1e-12, atol=1e-14)
    assert res.niter == plain.niter


# ---- Sturm-Liouville: y'' + k^2 y = 0, y(0) = y(1) = 0, y'(0) = k, unknown k in p -------------


def sturm_fun(x, y, p):
    return np.vstack((y[1], -(p[0] ** 2) * y[0]))


def sturm_bc(ya, yb, p):
    return np.array([ya[0], yb[0], ya[1] - p[0]])


def sturm_fun_jac(x, y, p):
    m = x.size
    df_dy = np.zeros((2, 2, m))
    df_dy[0, 1] = 1.0
    df_dy[1, 0] = -(p[0] ** 2)
    df_dp = np.zeros((2, 1, m))
    df_dp[1, 0] = -2.0 * p[0] * y[0]
    return df_dy, df_dp


def sturm_bc_jac(ya, yb, p):
    dya = np.array([[1.0, 0.0], [0.0, 0.0], [0.0, 1.0]])
    dyb = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 0.0]])
    return dya, dyb, np.array([[0.0], [0.0], [-1.0]])


@pytest.mark.parametrize("method", ["collocation", "shooting"])
@pytest.mark.parametrize("jacobians", [False, True])
def test_sturm_liouville_eigenvalue_in_p(method, jacobians):
    # SciPy's documentation: from k = 6 the eigenvalue 2 pi (SciPy finds 6.28329);
    # the eigenfunction is sin(2 pi x)
    x = np.linspace(0, 1, 5)
    y = np.zeros((2, x.size))
    y[0, 1], y[0, 3] = 1.0, -1.0
    jacs = {"fun_jac": sturm_fun_jac, "bc_jac": sturm_bc_jac} if jacobians else {}
    res = solve_bvp(sturm_fun, sturm_bc, x, y, p=[6], method=method, **jacs)
    assert res.success, res.message
    assert res.p.shape == (1,)
    assert res.p[0] == pytest.approx(2 * np.pi, abs=1e-3)
    x_check = np.linspace(0, 1, 21)
    assert_allclose(res.sol(x_check)[0], np.sin(2 * np.pi * x_check), atol=5e-3)
    assert res.y.shape == (2, res.x.size)


# ---- a singular term: the Emden equation y'' + (2/x) y' + y^5 = 0 (SciPy's tests) -------------


def emden_fun(x, y):
    return np.vstack((y[1], -(y[0] ** 5)))


def emden_bc(ya, yb):
    return np.array([ya[1], yb[0] - (3 / 4) ** 0.5])


@pytest.mark.parametrize("method", ["collocation", "shooting"])
def test_singular_term_S(method):
    S = np.array([[0.0, 0.0], [0.0, -2.0]])
    x = np.linspace(0, 1, 10)
    y = np.empty((2, x.size))
    y[0], y[1] = (3 / 4) ** 0.5, -1e-4
    res = solve_bvp(emden_fun, emden_bc, x, y, S=S, method=method)
    assert res.success, res.message
    x_check = np.linspace(0, 1, 11)
    exact = (1 + x_check**2 / 3) ** -0.5
    assert_allclose(res.sol(x_check)[0], exact, atol=1e-3)
    # yp includes the singular term: y'' = -y^5 - 2 y' / x, against the closed form's
    inner = res.x > 0.1
    exact_dd = (2 * res.x**2 / 9 - 1 / 3) * (1 + res.x**2 / 3) ** -2.5
    assert_allclose(res.yp[1, inner], exact_dd[inner], atol=5e-3)


# ---- shooting's globalisation and stopping rule ---------------------------------------------


def troesch(mu):
    """``u'' = mu sinh(mu u)``, ``u(0) = 0``, ``u(1) = 1`` (Troesch's problem)."""

    def fun(x, y):
        return np.vstack((y[1], mu * np.sinh(mu * y[0])))

    def fun_jac(x, y):
        jac = np.zeros((2, 2, x.size))
        jac[0, 1] = 1.0
        jac[1, 0] = mu**2 * np.cosh(mu * y[0])
        return jac

    def bc(ya, yb):
        return np.array([ya[0], yb[0] - 1.0])

    def bc_jac(ya, yb):
        return np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0]])

    return fun, bc, fun_jac, bc_jac


def test_stall_of_a_single_solve_is_resolved_by_refined_arcs():
    # Troesch's problem with mu = 5 from the straight line: one solve on the default arcs
    # stalls (the residual is far from linear over arcs this long); the refined arcs converge.
    # Reference: plain solve_bvp at tol 1e-8.
    fun, bc, fun_jac, bc_jac = troesch(5.0)
    x = np.linspace(0, 1, 2)
    y = np.vstack((x, np.zeros(2)))
    jacs = {"fun_jac": fun_jac, "bc_jac": bc_jac}
    single = solve_bvp(fun, bc, x, y, method="shooting", refinements=0, **jacs)
    assert not single.success
    res = solve_bvp(fun, bc, x, y, method="shooting", **jacs)
    assert res.success, res.message
    assert res.solution.extra["refinements"]
    x_fine = np.linspace(0, 1, 101)
    guess = np.vstack((x_fine, 0 * x_fine))
    tight = scipy_solve_bvp(fun, bc, x_fine, guess, tol=1e-8, max_nodes=10**5, **jacs)
    assert tight.success
    assert_allclose(res.sol(x_fine)[0], tight.sol(x_fine)[0], atol=1e-3)
    assert res.error_estimate <= 1e-3


def test_trust_region_crawl_is_gone():
    # Mazzia-Cash T32 at eps = 1e-2 from the straight line (y'''' = (y' y'' - y y''') / eps,
    # y(0) = y'(0) = 0, y(1) = 1, y'(1) = 0): the trust region on |r|^2 alone decreased the
    # residual by 0.3 % a step and used up its 50 evaluations at 4e-2; the damped Newton
    # iteration converges in a few. Reference: plain solve_bvp at tol 1e-8.
    eps = 1e-2

    def fun(x, y):
        return np.vstack([y[1], y[2], y[3], (y[1] * y[2] - y[0] * y[3]) / eps])

    def fun_jac(x, y):
        jac = np.zeros((4, 4, x.size))
        jac[0, 1] = jac[1, 2] = jac[2, 3] = 1.0
        jac[3] = np.array([-y[3], y[2], y[1], -y[0]]) / eps
        return jac

    def bc(ya, yb):
        return np.array([ya[0], ya[1], yb[0] - 1.0, yb[1]])

    x = np.array([0.0, 1.0])
    y = np.zeros((4, 2))
    y[0, 1] = 1.0
    res = solve_bvp(fun, bc, x, y, fun_jac=fun_jac, method="shooting", refinements=0)
    assert res.success, res.message
    assert res.niter <= 15
    x_fine = np.linspace(0, 1, 101)
    tight = scipy_solve_bvp(fun, bc, x, y, fun_jac=fun_jac, tol=1e-8, max_nodes=10**5)
    assert tight.success
    assert_allclose(res.sol(x_fine), tight.sol(x_fine), atol=1e-3 * np.max(np.abs(tight.y)))


def test_error_estimate_bounds_the_error():
    # Bratu's upper solution at tol 1e-6: the estimate |J^-1 r| is within tol and the error of
    # y'(0) against the closed form is of that order too
    x = np.linspace(0, 1, 5)
    y = np.full((2, x.size), 0.0)
    y[0] = 3.0
    res = solve_bvp(bratu_fun, bratu_bc, x, y, tol=1e-6, method="shooting")
    assert res.success
    assert res.error_estimate <= 1e-6
    assert abs(res.sol(np.array([0.0]))[1, 0] - bratu_slopes()[1]) <= 1e-5


# ---- time_limit -------------------------------------------------------------------------------


def stiff_fun(x, y):
    # a stiff linear problem: an explicit integrator needs ~1e6 steps per unit of x
    return np.vstack((-1e6 * (y[0] - np.cos(x)),))


def stiff_bc(ya, yb):
    return np.array([ya[0] - 1.0])


def test_time_limit_ends_a_runaway_integration():
    # one arc by RK45 over [0, 100] would take minutes; the limit is checked inside the
    # integration, so the solve ends soon after it (the bound below is generous on purpose)
    x = np.linspace(0, 100, 3)
    y = np.ones((1, 3))
    started = time.perf_counter()
    res = solve_bvp(
        stiff_fun, stiff_bc, x, y, method="shooting", arcs=1, ivp_method="RK45", time_limit=0.5
    )
    elapsed = time.perf_counter() - started
    assert not res.success
    assert res.status == shooting.STATUS_TIME_LIMIT
    assert "time limit" in res.message
    assert elapsed < 20.0


def test_time_limit_of_collocation():
    x = np.linspace(0, 100, 3)
    res = solve_bvp(stiff_fun, stiff_bc, x, np.ones((1, 3)), max_nodes=10**6, time_limit=1e-3)
    assert not res.success
    assert "time limit" in res.message


# ---- auto ---------------------------------------------------------------------------------------


def test_auto_says_which_method_produced_the_answer():
    # Troesch's problem with mu = 5: collocation from the straight line hits a singular
    # collocation Jacobian (as plain solve_bvp does); auto then shoots
    fun, bc, fun_jac, bc_jac = troesch(5.0)
    x = np.linspace(0, 1, 2)
    y = np.vstack((x, np.zeros(2)))
    with np.errstate(over="ignore", invalid="ignore"):
        plain = scipy_solve_bvp(fun, bc, x, y, fun_jac=fun_jac, bc_jac=bc_jac)
    assert not plain.success
    res = solve_bvp(fun, bc, x, y, fun_jac=fun_jac, bc_jac=bc_jac, method="auto")
    assert res.success, res.message
    assert res.method == "shooting"
    assert res.start in ("guess", "collocation iterate")
    assert "collocation_message" in res.solution.extra


# ---- bad input ----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "method, options, match",
    [
        ("collocation", {"arcs": 4}, "method='collocation' does not take the option"),
        ("shooting", {"mesh": 4}, "method='shooting' does not take the option.*mesh"),
        ("newton", {}, "`method` must be one of"),
        ("shooting", {"refinements": -1}, "`refinements` must be a non-negative integer"),
        ("shooting", {"ivp_method": "Euler"}, "`ivp_method` must be one of"),
    ],
)
def test_bad_options_are_a_clear_error(method, options, match):
    x = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match=match):
        solve_bvp(bratu_fun, bratu_bc, x, np.zeros((2, 5)), method=method, **options)


def test_bad_time_limit_is_a_clear_error():
    x = np.linspace(0, 1, 5)
    with pytest.raises(ValueError, match="`time_limit` must be > 0"):
        solve_bvp(bratu_fun, bratu_bc, x, np.zeros((2, 5)), time_limit=0)


@pytest.mark.slow
def test_auto_shoots_from_the_guess_when_collocations_iterate_diverged():
    """Troesch's problem with mu = 10 (the Mazzia-Cash set's T23 at eps = 0.1) from the straight
    line: collocation's last iterate diverges (slopes near 9e3, non-finite residuals), shooting
    from it does not converge in the time given, and shooting from the guess does; ``auto``
    must end converged, from the guess, within the same time. The reference is the tight
    collocation solve of benchmarks/bvp_testset.py's method: u(1) = 1 and u'(0) from a plain
    solve_bvp at tol 1e-8 on the converged mesh."""
    fun, bc, fun_jac, bc_jac = troesch(10.0)
    x = np.linspace(0, 1, 2)
    y = np.vstack((x, np.zeros(2)))
    kw = dict(fun_jac=fun_jac, bc_jac=bc_jac, tol=1e-3, max_nodes=5000)
    with np.errstate(over="ignore", invalid="ignore"):
        colloc = solve_bvp(fun, bc, x, y, method="collocation", **kw)
        assert not colloc.success and not np.all(np.isfinite(colloc.rms_residuals))
        astray = solve_bvp(fun, bc, colloc.x, colloc.y, method="shooting", time_limit=10, **kw)
        assert not astray.success
        res = solve_bvp(fun, bc, x, y, method="auto", time_limit=60, **kw)
    assert res.success, res.message
    assert res.method == "shooting" and res.start == "guess"
    with np.errstate(over="ignore", invalid="ignore"):
        tight = scipy_solve_bvp(
            fun, bc, res.x, res.y, fun_jac=fun_jac, bc_jac=bc_jac, tol=1e-8, max_nodes=10**6
        )
    assert tight.success
    s = np.linspace(0, 1, 101)
    assert_allclose(res.sol(s)[0], tight.sol(s)[0], atol=1e-3)
