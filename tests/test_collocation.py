"""flexbvp.solvers.collocation: closed-form cases, scaling, failure as a result, input checks."""

from dataclasses import replace

import numpy as np
import pytest
from bvp_cases import boundary_layer, bratu, linear_quadratic
from numpy.testing import assert_allclose
from scipy.interpolate import PPoly

from flexbvp.solvers import BVP, get_method, solve_problem
from flexbvp.solvers.collocation import solve

TOL = 1e-6

CASES = [
    linear_quadratic(),
    linear_quadratic(q=1.0, r=1e-3),
    boundary_layer(1e-2),
    boundary_layer(1e-4),
    boundary_layer(1e-6),
    bratu(1.0),
]


def check_grid(a, b, layer_at=None):
    """Points to compare at: 401 uniform, plus 200 geometric towards a layer at ``layer_at``.

    The geometric part reaches 1e-7 (b - a) from the layer, inside the thinnest layer tested
    (width sqrt(1e-6) = 1e-3 at t = 0, or eps = 1e-3 around 0.745).
    """
    t = np.linspace(a, b, 401)
    if layer_at is not None:
        d = (b - a) * np.geomspace(1e-7, 1.0, 200)
        t = np.concatenate([t, layer_at + d, layer_at - d])
    return np.unique(np.clip(t, a, b))


def assert_matches(case_exact, sol, t, tol):
    """``sol(t)`` equals the exact solution to ``tol`` times each component's magnitude.

    solve_bvp holds the rms residual relative to ``1 + |f|`` below ``tol`` on every interval; for
    these stable problems the global error is that times an O(1) stability constant (measured:
    1e-3 to 5e-2 of ``tol``). ``tol (1 + max|y_i|)`` per component therefore passes with a margin
    of at least 20 and fails as soon as the solution is wrong by more than the tolerance.
    """
    exact = case_exact(t)
    got = sol(t)
    for i in range(exact.shape[0]):
        atol = tol * (1.0 + np.max(np.abs(exact[i])))
        assert_allclose(got[i], exact[i], rtol=0, atol=atol, err_msg=f"component {i}")


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_closed_form_cases(case):
    res = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    assert res.success, res.message
    assert res.status == 0
    assert res.method == "collocation"
    assert res.nodes == res.t.size == res.y.shape[1]
    assert res.max_residual <= TOL
    t = check_grid(case.bvp.a, case.bvp.b, layer_at=case.bvp.a)
    assert_matches(case.exact, res.sol, t, TOL)
    assert_allclose(res.sol(res.t), res.y, rtol=1e-12, atol=1e-12)


def test_registry_resolves_to_this_module():
    # the registry's entry is the common entry point bound to this method, which calls solve
    method = get_method("collocation")
    assert method.func is solve_problem and method.keywords == {"method": "collocation"}
    case = linear_quadratic()
    via_registry = method(case.bvp, case.t_guess, case.y_guess, tol=1e-6, max_nodes=10000)
    direct = solve(case.bvp, case.t_guess, case.y_guess, tol=1e-6, max_nodes=10000)
    np.testing.assert_array_equal(via_registry.y, direct.y)


def _rescaled_lq(factor):
    """The linear-quadratic case with costates mu = factor * lambda: exact answer D y_exact."""
    case = linear_quadratic()
    b = case.bvp
    d = np.array([1.0, 1.0, factor, factor])

    def fun(t, y):
        return d[:, None] * b.fun(t, y / d[:, None])

    def fun_jac(t, y):
        return b.fun_jac(t, y / d[:, None]) * (d[:, None] / d[None, :])[:, :, None]

    def bc(ya, yb):
        # rows 2, 3 are mu(T) = 0, in mu's units
        return d * b.bc(ya / d, yb / d)

    def bc_jac(ya, yb):
        return tuple(m * (d[:, None] / d[None, :]) for m in b.bc_jac(ya / d, yb / d))

    bvp = BVP(fun=fun, bc=bc, a=b.a, b=b.b, n=4, fun_jac=fun_jac, bc_jac=bc_jac)
    return case, bvp, d


def test_scaled_solve_of_rescaled_problem_is_the_original_solve():
    # With scale = d the solver sees exactly the original problem (up to rounding), so it must
    # take the same mesh and give d times the original solution.
    case, bvp, d = _rescaled_lq(1e-7)
    ref = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    res = solve(replace(bvp, scale=d), case.t_guess, d[:, None] * case.y_guess, tol=TOL)
    assert res.success, res.message
    assert_allclose(res.t, ref.t, rtol=0, atol=1e-14)
    assert_allclose(res.y / d[:, None], ref.y, rtol=1e-10, atol=1e-12)
    assert_allclose(res.extra["bc_row_scale"], d)
    t = check_grid(0.0, 2.0)
    # mu / factor is lambda: held to tol relative, as in the original problem
    assert_matches(case.exact, lambda s: res.sol(s) / d[:, None], t, TOL)


def test_bc_row_scale_without_bc_jac_found_by_perturbation():
    _, bvp, d = _rescaled_lq(1e-7)
    case = linear_quadratic()
    res = solve(replace(bvp, bc_jac=None, scale=d), case.t_guess, d[:, None] * case.y_guess)
    assert res.success, res.message
    assert_allclose(res.extra["bc_row_scale"], d)


def _tiny_block(eps, factor=1e-7):
    """[linear-quadratic (4 components); factor * boundary_layer(eps) (2 components)] on [0, 1].

    Uncoupled blocks, so the exact solution is the two closed forms stacked. The tiny block needs
    a fine mesh in its layer that the O(1) block does not, and its residuals are ``factor`` times
    an O(1) residual: the unscaled test ``|r| < tol (1 + |f|)`` never asks for that mesh.
    """
    lq, bl = linear_quadratic(t_final=1.0), boundary_layer(eps)
    p, q = lq.bvp, bl.bvp

    def fun(t, y):
        return np.vstack([p.fun(t, y[:4]), factor * q.fun(t, y[4:] / factor)])

    def fun_jac(t, y):
        jac = np.zeros((6, 6, t.size))
        jac[:4, :4] = p.fun_jac(t, y[:4])
        jac[4:, 4:] = q.fun_jac(t, y[4:] / factor)
        return jac

    def bc(ya, yb):
        tiny = factor * q.bc(ya[4:] / factor, yb[4:] / factor)
        return np.concatenate([p.bc(ya[:4], yb[:4]), tiny])

    def bc_jac(ya, yb):
        da, db = np.zeros((6, 6)), np.zeros((6, 6))
        da[:4, :4], db[:4, :4] = p.bc_jac(ya[:4], yb[:4])
        da[4:, 4:], db[4:, 4:] = q.bc_jac(ya[4:] / factor, yb[4:] / factor)
        return da, db

    def exact(t):
        return np.vstack([lq.exact(t), factor * bl.exact(t)])

    bvp = BVP(fun=fun, bc=bc, a=0.0, b=1.0, n=6, fun_jac=fun_jac, bc_jac=bc_jac)
    y = np.vstack([lq.y_guess, factor * bl.y_guess])  # both guesses are on 11 nodes of [0, 1]
    # the peak magnitudes: |y_4| <= factor, |y_5| <= factor / sqrt(eps)
    scale = np.array([1.0, 1.0, 1.0, 1.0, factor, factor / np.sqrt(eps)])
    return bvp, exact, bl.t_guess, y, scale


def test_scaling_holds_a_tiny_component_to_the_relative_tolerance():
    bvp, exact, t, y, scale = _tiny_block(1e-4)
    tt = check_grid(0.0, 1.0, layer_at=0.0)
    ex = exact(tt)
    peak = np.max(np.abs(ex), axis=1)

    scaled = solve(replace(bvp, scale=scale), t, y, tol=TOL)
    assert scaled.success, scaled.message
    err_scaled = np.max(np.abs(scaled.sol(tt) - ex), axis=1) / peak

    plain = solve(bvp, t, y, tol=TOL)
    assert plain.success, plain.message  # it "converges" ...
    err_plain = np.max(np.abs(plain.sol(tt) - ex), axis=1) / peak

    # ... but the tiny block is wrong by far more than tol relative (measured 2.9e-4, on 48
    # nodes), while scaled it is within tol (measured 1.9e-9, 274 nodes); the O(1) block is
    # accurate either way.
    assert np.all(err_scaled <= TOL)
    assert np.all(err_plain[4:] > 50 * TOL)
    assert np.all(err_plain[:4] <= TOL)
    assert scaled.nodes > plain.nodes


def test_interpolant_is_a_ppoly_in_original_units():
    case, bvp, d = _rescaled_lq(1e-7)
    res = solve(replace(bvp, scale=d), case.t_guess, d[:, None] * case.y_guess, tol=TOL)
    assert isinstance(res.sol, PPoly)
    # Cubic Hermite: values and slopes at the nodes are the solution and fun there.
    # compared in units of each component (mu / factor), so rounding of O(1) values is 1e-16
    col = d[:, None]
    assert_allclose(res.sol(res.t) / col, res.y / col, rtol=0, atol=1e-12)
    assert_allclose(res.sol(res.t, 1) / col, res.extra["yp"] / col, rtol=0, atol=1e-12)
    assert_allclose(res.extra["yp"] / col, bvp.fun(res.t, res.y) / col, rtol=0, atol=1e-12)


def test_evaluations_counted_in_points():
    case = bratu(1.0)
    points = {"fun": 0, "jac": 0}

    def fun(t, y):
        points["fun"] += t.size
        return case.bvp.fun(t, y)

    def fun_jac(t, y):
        points["jac"] += t.size
        return case.bvp.fun_jac(t, y)

    res = solve(replace(case.bvp, fun=fun, fun_jac=fun_jac), case.t_guess, case.y_guess)
    assert res.success
    # every evaluation counted: fun and fun_jac are checked at their first calls, no extra one
    assert res.nfev == points["fun"] > 0
    assert res.njev == points["jac"] > 0

    res_fd = solve(replace(case.bvp, fun_jac=None), case.t_guess, case.y_guess)
    assert res_fd.success
    assert res_fd.njev == 0
    assert res_fd.nfev > res.nfev  # the finite-difference Jacobian costs fun calls


def logcosh(x):
    x = np.abs(x)
    return x + np.log1p(np.exp(-2 * x)) - np.log(2.0)


def corner_layer(eps):
    """eps y'' + (y')^2 = 1 with a corner layer of width eps at t = 0.745.

    A nonlinear singular-perturbation problem of the Cash test set. Exact, by substitution:
    y = 1 + eps log cosh((t - 0.745)/eps) has y' = tanh(.), eps y'' = sech^2(.), so
    eps y'' + y'^2 = 1; the boundary values are that function at 0 and 1.
    """
    ya = 1 + eps * logcosh(-0.745 / eps)
    yb = 1 + eps * logcosh(0.255 / eps)

    def exact(t):
        z = (np.atleast_1d(t) - 0.745) / eps
        return np.vstack([1 + eps * logcosh(z), np.tanh(z)])

    def fun(t, y):
        return np.vstack([y[1], (1 - y[1] ** 2) / eps])

    def fun_jac(t, y):
        jac = np.zeros((2, 2, t.size))
        jac[0, 1] = 1.0
        jac[1, 1] = -2 * y[1] / eps
        return jac

    def bc(a, b):
        return np.array([a[0] - ya, b[0] - yb])

    def bc_jac(a, b):
        return np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0]])

    bvp = BVP(fun=fun, bc=bc, a=0.0, b=1.0, n=2, fun_jac=fun_jac, bc_jac=bc_jac)
    t = np.linspace(0.0, 1.0, 11)
    y = np.vstack([ya + (yb - ya) * t, np.full_like(t, yb - ya)])  # the straight line
    return bvp, exact, t, y


def test_nonconvergence_is_a_result_not_an_exception():
    # From the straight line Newton diverges (measured: iterates overflow, then a singular
    # collocation Jacobian). pytest turns warnings into errors here, so this also checks that
    # the overflow of a diverging iterate is not reported as RuntimeWarnings.
    bvp, _, t, y = corner_layer(1e-3)
    res = solve(bvp, t, y, tol=TOL)
    assert not res.success
    assert res.status == 2
    assert res.message.startswith("A singular Jacobian encountered")


def test_node_budget_is_a_result():
    case = boundary_layer(1e-6)
    res = solve(case.bvp, case.t_guess, case.y_guess, max_nodes=100)
    assert not res.success
    assert res.status == 1
    assert res.message == "The maximum number of mesh nodes is exceeded."
    assert res.y.shape == (2, res.nodes)


def _lq():
    return linear_quadratic()


@pytest.mark.parametrize(
    ("change", "match"),
    [
        (lambda c: {"y": c.y_guess[:3]}, r"^`y` is expected to have 4 rows, but actually has 3\.$"),
        (
            lambda c: {"y": c.y_guess[:, :10]},
            r"^`y` is expected to have 11 columns, but actually has 10\.$",
        ),
        (lambda c: {"y": c.y_guess[0]}, r"^`y` must be 2 dimensional, but has shape \(11,\)\.$"),
        (
            lambda c: {"t": c.t_guess * 0.5},
            r"^`t` must span \[bvp\.a, bvp\.b\] = \[0\.0, 2\.0\], but spans \[0\.0, 1\.0\]\.$",
        ),
        (lambda c: {"t": c.t_guess[::-1]}, r"^`t` must be strictly increasing\.$"),
        (lambda c: {"y": np.where(c.y_guess == 1, np.nan, 0)}, r"^`y` must be finite\.$"),
        (lambda c: {"tol": 1e-16}, r"^`tol` must be at least 2\.22e-14, got 1e-16\.$"),
        (
            lambda c: {"max_nodes": 5},
            r"^`max_nodes` \(5\) is smaller than the number of nodes in `t` \(11\)\.$",
        ),
        (lambda c: {"verbose": 3}, r"^`verbose` must be 0, 1 or 2, got 3\.$"),
        (
            lambda c: {"bvp": replace(c.bvp, scale=np.ones(3))},
            r"^`bvp\.scale` is expected to have shape \(4,\), but has shape \(3,\)\.$",
        ),
        (
            lambda c: {"bvp": replace(c.bvp, scale=np.array([1.0, 0.0, 1.0, 1.0]))},
            r"^`bvp\.scale` must be finite and > 0",
        ),
        (
            lambda c: {"bvp": replace(c.bvp, fun=lambda t, y: y[:3])},
            r"^fun returned shape \(3, 11\), expected \(4, 11\)$",
        ),
        (
            lambda c: {"bvp": replace(c.bvp, fun=lambda t, y: np.where(t == 1.0, np.nan, 1.0) * y)},
            r"^fun returned non-finite values at the guess: entry \[0\] at t = 1$",
        ),
        (
            lambda c: {"bvp": replace(c.bvp, fun_jac=lambda t, y: np.zeros((4, 4, 3)))},
            r"^fun_jac returned shape \(4, 4, 3\), expected \(4, 4, 11\)$",
        ),
        (
            lambda c: {"bvp": replace(c.bvp, bc=lambda ya, yb: ya[:3])},
            r"^bc returned shape \(3,\), expected \(4,\)$",
        ),
        (
            lambda c: {"bvp": replace(c.bvp, bc_jac=lambda ya, yb: np.eye(4))},
            r"^bc_jac must return a pair \(dbc_dya, dbc_dyb\)$",
        ),
        (
            lambda c: {"bvp": replace(c.bvp, bc_jac=lambda ya, yb: (np.eye(4), np.eye(3)))},
            r"^bc_jac returned dbc_dyb of shape \(3, 3\), expected \(4, 4\)$",
        ),
    ],
)
def test_input_validation_messages(change, match):
    case = _lq()
    args = {"bvp": case.bvp, "t": case.t_guess, "y": case.y_guess}
    options = {}
    for key, value in change(case).items():
        (args if key in args else options)[key] = value
    with pytest.raises(ValueError, match=match):
        solve(args["bvp"], args["t"], args["y"], **options)


def test_end_points_within_rounding_are_snapped():
    case = _lq()
    t = case.t_guess.copy()
    t[-1] = 2.0 * (1 + 1e-15)
    res = solve(case.bvp, t, case.y_guess)
    assert res.success
    assert res.t[-1] == 2.0
