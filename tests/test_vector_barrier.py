"""The control law under affine limits for a control of several components
(flexbvp.solvers.affine_barrier.affine_barrier_control_vector).

Each check uses an independent route: for one component the scalar law
(flexbvp.solvers.constraints.affine_barrier_control, itself checked against a 40-digit bisection
in tests/test_arm_limits.py); for two the stationarity conditions solved in 40 digits by mpmath
and SciPy's constrained minimisation of the same function; at eps -> 0 the quadratic program's
minimiser in closed form (its KKT conditions on every set of active sides); its derivative in
the gradient by central differences of the law against the implicit function theorem.
"""

from __future__ import annotations

import itertools

import mpmath
import numpy as np
import pytest
from finite_differences import central_differences
from hypothesis import given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from scipy.optimize import linprog, minimize

from flexbvp.solvers.affine_barrier import affine_barrier_control_vector
from flexbvp.solvers.constraints import affine_barrier_control

EPS = np.finfo(float).eps

# ------------------------------------------------------------------------------- problems


def _random_problem(seed: int, m: int, nu: int, K: int, one_sided: bool = True):
    """W symmetric positive definite (condition up to ~1e3), g, a, c, and bounds of which
    some are one-sided, all drawn from ``seed``."""
    rng = np.random.default_rng(seed)
    root = rng.normal(size=(m, nu, nu))
    W = root @ np.swapaxes(root, 1, 2) + 1e-3 * np.eye(nu)
    g = rng.normal(0.0, 3.0, (m, nu))
    a = rng.normal(size=(m, K, nu))
    c = rng.normal(0.0, 0.3, (m, K))
    lower = -rng.uniform(0.2, 2.0, K)
    upper = rng.uniform(0.2, 2.0, K)
    if one_sided and K > 1:
        lower[0] = -np.inf
        upper[1] = np.inf
    return W, g, a, c, lower, upper


def _phi_parts(W, g, a, c, lower, upper, eps):
    """phi(u) = 1/2 u^T W u + g^T u + eps sum b_k, its gradient and Hessian, for one point."""

    def gaps(u):
        s = a @ u + c
        return s - lower, upper - s

    def phi(u):
        low, high = gaps(u)
        if np.any(low <= 0) or np.any(high <= 0):
            return np.inf
        barrier = -np.sum(np.log(low[np.isfinite(lower)])) - np.sum(
            np.log(high[np.isfinite(upper)])
        )
        return 0.5 * u @ W @ u + g @ u + eps * barrier

    def gradient(u):
        low, high = gaps(u)
        slope = np.where(np.isfinite(upper), 1 / high, 0) - np.where(np.isfinite(lower), 1 / low, 0)
        return W @ u + g + eps * a.T @ slope

    def hessian(u):
        low, high = gaps(u)
        curve = np.where(np.isfinite(upper), 1 / high**2, 0) + np.where(
            np.isfinite(lower), 1 / low**2, 0
        )
        return W + eps * (a.T * curve) @ a

    return phi, gradient, hessian


def _chebyshev_centre(a, c, lower, upper):
    """The centre and radius of the largest ball inside the limits, by SciPy's linear
    programming (a radius <= 0: no interior)."""
    rows, bounds = [], []
    for k in range(len(c)):
        norm = np.linalg.norm(a[k])
        if np.isfinite(upper[k]):
            rows.append(np.append(a[k], norm))
            bounds.append(upper[k] - c[k])
        if np.isfinite(lower[k]):
            rows.append(np.append(-a[k], norm))
            bounds.append(c[k] - lower[k])
    nu = a.shape[1]
    found = linprog(
        np.append(np.zeros(nu), -1.0),
        A_ub=np.array(rows),
        b_ub=np.array(bounds),
        bounds=[(-1e3, 1e3)] * nu + [(None, 1.0)],
        method="highs",
    )
    return found.x[:nu], found.x[nu]


# ------------------------------------------------------------------------------- one component


@given(seed=st.integers(0, 2**32 - 1), eps_exponent=st.integers(-12, -1))
def test_one_component_is_the_scalar_law(seed, eps_exponent):
    eps = 10.0**eps_exponent
    rng = np.random.default_rng(seed)
    m, K = 50, 3
    r = rng.uniform(0.05, 5.0, m)
    g = rng.normal(0.0, 5.0, m)
    a = rng.normal(0.0, 1.0, (m, K))
    c = rng.normal(0.0, 1.0, (m, K))
    lower = np.array([-1.0, -np.inf, -0.5])
    upper = np.array([1.0, 2.0, np.inf])
    u1, low1, high1 = affine_barrier_control(r, g, a, c, lower, upper, eps)
    u, low, high = affine_barrier_control_vector(
        r[:, None, None], g[:, None], a[..., None], c, lower, upper, eps
    )
    assert np.array_equal(np.isnan(u[:, 0]), np.isnan(u1))
    # the scalar law holds u as the nearer end of the feasible interval plus a distance, so
    # its own round-off is that of the end (its error, not this law's, where u is near 0)
    with np.errstate(divide="ignore", invalid="ignore"):
        ends = np.concatenate([(lower - c) / a, (upper - c) / a], axis=1)
    end = np.max(np.where(np.isfinite(ends), np.abs(ends), 0.0), axis=1)
    solved = ~np.isnan(u1)
    assert np.all(
        np.abs(u[solved, 0] - u1[solved]) <= 1e-14 * np.abs(u1[solved]) + 4 * EPS * end[solved]
    )
    # the gaps, the active ones formed without cancellation in both laws
    resolution = 4 * EPS * (np.abs(a) * end[:, None])[solved]
    for ours, theirs in ((low[solved], low1[solved]), (high[solved], high1[solved])):
        finite = np.isfinite(theirs)
        assert np.array_equal(np.isfinite(ours), finite)
        difference = np.abs(ours[finite] - theirs[finite])
        assert np.all(difference <= 1e-13 * np.abs(theirs[finite]) + resolution[finite])


def test_one_component_with_a_shared_weight_matrix():
    r, g = 2.0, np.array([[5.0], [-0.1], [30.0]])
    a, c = np.ones((3, 1, 1)), np.zeros((3, 1))
    u, low, high = affine_barrier_control_vector(np.array([[r]]), g, a, c, [-1.0], [1.0], 1e-7)
    u1, low1, high1 = affine_barrier_control(r, g[:, 0], a[..., 0], c, [-1.0], [1.0], 1e-7)
    assert_allclose(u[:, 0], u1, rtol=1e-14)
    assert_allclose(high, high1, rtol=1e-13)


# ------------------------------------------------------------------------------- two components


@settings(max_examples=20)  # each a Nelder-Mead search to its finest tolerance
@given(seed=st.integers(0, 2**32 - 1), K=st.integers(1, 4), eps_exponent=st.integers(-4, -1))
def test_two_components_are_scipys_constrained_minimiser(seed, K, eps_exponent):
    eps = 10.0**eps_exponent
    W, g, a, c, lower, upper = _random_problem(seed, 1, 2, K)
    W, g, a, c = W[0], g[0], a[0], c[0]
    u, _, _ = affine_barrier_control_vector(W, g[None], a[None], c[None], lower, upper, eps)
    centre, radius = _chebyshev_centre(a, c, lower, upper)
    if radius <= 1e-9:  # no interior: the law says so
        assert np.all(np.isnan(u))
        return
    phi, _, _ = _phi_parts(W, g, a, c, lower, upper, eps)
    # a derivative-free search of phi (infinite outside the limits) from inside them
    found = minimize(
        phi,
        centre,
        method="Nelder-Mead",
        options={"xatol": 1e-14, "fatol": 1e-16, "maxiter": 20000, "maxfev": 40000},
    )
    assert phi(u[0]) <= phi(found.x) + 1e-13 * (1 + abs(phi(found.x)))
    assert_allclose(u[0], found.x, rtol=1e-6, atol=1e-8)


@pytest.mark.parametrize("seed", range(12))
@pytest.mark.parametrize("eps", [1e-2, 1e-6, 1e-10])
def test_two_components_solve_the_stationarity_conditions_in_40_digits(seed, eps):
    W, g, a, c, lower, upper = _random_problem(seed, 1, 2, 3)
    u, gap_low, gap_high = affine_barrier_control_vector(W, g, a, c, lower, upper, eps)
    if np.isnan(u[0, 0]):
        assert _chebyshev_centre(a[0], c[0], lower, upper)[1] <= 1e-9
        return
    mpmath.mp.dps = 40
    W0, g0, a0, c0 = W[0], g[0], a[0], c[0]
    W, g, a, c = (mpmath.matrix(x[0].tolist()) for x in (W, g[:, :, None], a, c[:, :, None]))

    def stationarity(u1, u2):
        out = [W[i, 0] * u1 + W[i, 1] * u2 + g[i] for i in range(2)]
        for k in range(len(lower)):
            s = a[k, 0] * u1 + a[k, 1] * u2 + c[k]
            slope = (1 / (upper[k] - s) if np.isfinite(upper[k]) else 0) - (
                1 / (s - lower[k]) if np.isfinite(lower[k]) else 0
            )
            for i in range(2):
                out[i] += eps * a[k, i] * slope
        return out

    exact = mpmath.findroot(stationarity, (mpmath.mpf(u[0, 0]), mpmath.mpf(u[0, 1])))
    expected = np.array([float(exact[0]), float(exact[1])])
    # a backward-stable law errs by its Hessian's inverse times the round-off of the gradient
    # (of its largest terms), and, pinned to the limits, by the rows' inverse times the
    # round-off of the limits' values: the forward error bound of this problem
    hessian = _phi_parts(W0, g0, a0, c0, lower, upper, eps)[2](expected)
    terms = (
        np.abs(W0) @ np.abs(expected)
        + np.abs(g0)
        + eps * np.abs(a0).T @ np.abs(1 / gap_high[0] - 1 / gap_low[0])
    )
    bounds = np.maximum(
        np.where(np.isfinite(lower), -lower, 0), np.where(np.isfinite(upper), upper, 0)
    )
    values = np.abs(c0) + np.abs(a0) @ np.abs(expected) + bounds
    bound = (
        8
        * EPS
        * (
            np.linalg.norm(np.linalg.inv(hessian), 2) * np.max(terms)
            + np.linalg.norm(np.linalg.pinv(a0), 2) * np.max(values)
        )
    )
    assert np.all(np.abs(u[0] - expected) <= bound)
    # every gap to a few units of round-off of itself, however small it is
    for k in range(len(lower)):
        s = a[k, 0] * exact[0] + a[k, 1] * exact[1] + c[k]
        if np.isfinite(lower[k]):
            assert gap_low[0, k] == pytest.approx(float(s - lower[k]), rel=1e-12)
        if np.isfinite(upper[k]):
            assert gap_high[0, k] == pytest.approx(float(upper[k] - s), rel=1e-12)


@given(seed=st.integers(0, 2**32 - 1), K=st.integers(0, 4), eps_exponent=st.integers(-12, -1))
def test_the_minimiser_is_strictly_feasible_and_stationary(seed, K, eps_exponent):
    eps = 10.0**eps_exponent
    W, g, a, c, lower, upper = _random_problem(seed, 200, 2, K)
    u, gap_low, gap_high = affine_barrier_control_vector(W, g, a, c, lower, upper, eps)
    solved = ~np.isnan(u[:, 0])
    assert solved.sum() >= 100  # most random problems have an interior
    u, W, g, a, c = u[solved], W[solved], g[solved], a[solved], c[solved]
    gap_low, gap_high = gap_low[solved], gap_high[solved]
    s = np.einsum("mkn,mn->mk", a, u) + c
    assert np.all(gap_low > 0) and np.all(gap_high > 0)
    # the gaps are those of u (to the round-off of s itself)
    scale = np.abs(s) + np.abs(np.where(np.isfinite(lower), lower, 0))
    finite = np.isfinite(lower)
    assert np.all(
        np.abs((s - lower)[:, finite] - gap_low[:, finite]) <= 1e-13 * (1 + scale[:, finite])
    )
    assert np.all(np.isinf(gap_low[:, ~finite])) and np.all(
        np.isinf(gap_high[:, ~np.isfinite(upper)])
    )
    # W u + g + eps sum a_k b_k'(s_k) = 0, relative to the largest of its terms
    slope = 1 / gap_high - 1 / gap_low
    barrier = eps * np.einsum("mkn,mk->mn", a, slope)
    quadratic = np.einsum("mij,mj->mi", W, u)
    residual = quadratic + g + barrier
    # the round-off of each term is that of the sum of its terms' sizes
    size = (
        np.einsum("mij,mj->mi", np.abs(W), np.abs(u))
        + np.abs(g)
        + eps * np.einsum("mkn,mk->mn", np.abs(a), np.abs(slope))
    )
    assert np.all(np.abs(residual) <= 1e-11 * np.max(size, axis=1, keepdims=True))


@pytest.mark.parametrize("eps", [1e-2, 1e-6])
def test_the_law_moves_with_the_gradient_as_the_implicit_function_theorem_says(eps):
    # W u + g + eps sum_k a_k b_k'(s_k) = 0 at the minimiser, so du/dg = -H^-1 (H: phi's
    # Hessian there): the derivative the BVP Jacobian's implicit differentiation relies on,
    # against central differences of the law itself
    W, g, a, c, lower, upper = _random_problem(5, 40, 2, 3)
    u, _, _ = affine_barrier_control_vector(W, g, a, c, lower, upper, eps)
    solved = np.flatnonzero(~np.isnan(u[:, 0]))
    W, g, a, c, u = W[solved], g[solved], a[solved], c[solved], u[solved]

    def law(gradient):  # (nu, m) -> (nu, m), the points as columns
        return affine_barrier_control_vector(W, gradient.T, a, c, lower, upper, eps)[0].T

    # next to a limit du/dg ~ eps and phi's third derivative ~ eps / gap^3: at eps = 1e-6 the
    # truncation (~ step^2) and the round-off of u over the step (1e-16 |u| / step) balance
    # near a step of 1e-5 of g, at about 1.5e-5 of du/dg (measured over steps 1e-3 to 1e-7);
    # -W^-1, the law without limits', is off by its whole size there
    numeric = central_differences(law, g.T, relative=1e-5)  # [i, j, point] = du_i / dg_j
    for k in range(len(solved)):
        hessian = _phi_parts(W[k], g[k], a[k], c[k], lower, upper, eps)[2](u[k])
        exact = -np.linalg.inv(hessian)
        assert_allclose(numeric[..., k], exact, rtol=0, atol=1e-4 * np.max(np.abs(exact)))


def _quadratic_program_minimiser(W, g, a, c, lower, upper):
    """min 1/2 u^T W u + g^T u subject to lower <= a u + c <= upper, in closed form: the one
    set of active sides (of at most nu) whose equality-constrained minimiser is feasible with
    multipliers >= 0 (W positive definite: the KKT point is unique)."""
    normals = np.concatenate([a, -a])  # n_i^T u <= d_i
    bounds = np.concatenate([upper - c, c - lower])
    nu = W.shape[0]
    for size in range(nu + 1):
        for active in itertools.combinations(range(len(bounds)), size):
            N = normals[list(active)]
            kkt = np.block([[W, N.T], [N, np.zeros((size, size))]])
            if abs(np.linalg.det(kkt)) < 1e-12:
                continue
            solution = np.linalg.solve(kkt, np.concatenate([-g, bounds[list(active)]]))
            u, multipliers = solution[:nu], solution[nu:]
            if np.all(multipliers >= -1e-12) and np.all(normals @ u <= bounds + 1e-12):
                return u
    raise AssertionError("no KKT point")


@pytest.mark.parametrize("seed", range(8))
def test_as_eps_falls_the_law_tends_to_the_quadratic_programs_minimiser(seed):
    W, g, a, c, lower, upper = _random_problem(seed, 1, 2, 3, one_sided=False)
    W1, g1, a1, c1 = W[0], g[0], a[0], c[0]
    centre, radius = _chebyshev_centre(a1, c1, lower, upper)
    if radius <= 1e-3:
        pytest.skip("a nearly empty feasible set")  # drawn, not chosen: no QP to compare
    qp = _quadratic_program_minimiser(W1, g1, a1, c1, lower, upper)
    errors = []
    for eps in (1e-2, 1e-4, 1e-6, 1e-8):
        u, _, _ = affine_barrier_control_vector(W, g, a, c, lower, upper, eps)
        errors.append(np.linalg.norm(u[0] - qp))
    # the barrier's error is O(eps) (the multipliers times eps over the slack's rate)
    assert errors[-1] <= 1e-5 * (1 + np.linalg.norm(qp))
    assert all(later <= earlier + 1e-9 for earlier, later in zip(errors, errors[1:], strict=False))


# ------------------------------------------------------------------------------- edge cases


def test_no_limits_is_the_unconstrained_minimiser():
    W, g, _, _, _, _ = _random_problem(3, 20, 2, 1)
    u, low, high = affine_barrier_control_vector(
        W, g, np.zeros((20, 0, 2)), np.zeros((20, 0)), [], [], 1e-6
    )
    assert_allclose(u, -np.linalg.solve(W, g[..., None])[..., 0], rtol=1e-13)
    assert low.shape == high.shape == (20, 0)
    # unbounded limits are no limits
    u2, low2, _ = affine_barrier_control_vector(
        W, g, np.ones((20, 1, 2)), np.zeros((20, 1)), [-np.inf], [np.inf], 1e-6
    )
    assert_allclose(u2, u, rtol=1e-13)
    assert np.all(np.isinf(low2))


def test_an_empty_feasible_set_gives_nan_and_does_not_loop():
    # the limits are on u_1, u_2, u_1 + u_2 and u_1 - u_2 (the same rows at every point)
    rows = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 1.0], [1.0, -1.0]])
    lower = np.array([[-1.0, 2.0, 0.0, 1.0], [-1.0, 2.0, 2.5, -2.5], [-1.0, 2.0, 3.9, -3.0]])
    upper = np.array([[1.0, 3.0, 1.0, 2.0], [1.0, 3.0, 3.0, -2.0], [1.0, 3.0, 4.5, -2.9]])
    # point 0: u_2 > 2 and u_1 + u_2 < 1 need u_1 < -1; point 1: a small set around
    # (0.4, 2.45); point 2: u_1 + u_2 > 3.9 and u_1 - u_2 < -2.9 need u_1 < 0.5, u_2 > 3.4
    for k, expect_empty in enumerate([True, False, True]):
        u, low, high = affine_barrier_control_vector(
            np.eye(2), np.zeros((1, 2)), rows[None], np.zeros((1, 4)), lower[k], upper[k], 1e-6
        )
        if expect_empty:
            assert np.all(np.isnan(u)) and np.all(np.isnan(low)) and np.all(np.isnan(high))
        else:
            assert np.all(np.isfinite(u)) and np.all(low > 0) and np.all(high > 0)


def test_a_feasible_set_without_interior_gives_nan():
    # u_1 + u_2 in (0, 1) and u_1 + u_2 in (1, 2): they touch at u_1 + u_2 = 1 only
    a = np.array([[[1.0, 1.0], [1.0, 1.0]]])
    u, _, _ = affine_barrier_control_vector(
        np.eye(2), np.zeros((1, 2)), a, np.zeros((1, 2)), [0.0, 1.0], [1.0, 2.0], 1e-6
    )
    assert np.all(np.isnan(u))


def test_more_limits_than_components_with_an_infeasible_least_squares_start():
    # three limits on two components whose least-squares point of the centres lies outside
    # the third: the phase 1 finds the small feasible triangle
    a = np.array([[[1.0, 0.0], [0.0, 1.0], [1.0, 1.0]]])
    c = np.zeros((1, 3))
    lower = np.array([0.0, 0.0, -np.inf])
    upper = np.array([10.0, 10.0, 0.1])
    u, low, high = affine_barrier_control_vector(
        np.eye(2), np.array([[-5.0, -5.0]]), a, c, lower, upper, 1e-8
    )
    assert np.all(u > 0) and u.sum() < 0.1
    assert_allclose(u[0], [0.05, 0.05], rtol=1e-6)  # by symmetry, at the long side's middle
    assert high[0, 2] > 0 and np.isinf(low[0, 2])


@pytest.mark.parametrize(
    ("kwargs", "match"),
    [
        ({"eps": 0.0}, r"`eps` must be > 0, but is 0\.0\."),
        ({"weight": np.eye(3)}, r"`weight` is expected to have shape \(2, 2\) or \(4, 2, 2\)"),
        ({"lower": [1.0, 0.0], "upper": [1.0, 2.0]}, r"`lower` must be below `upper`"),
        ({"slope": np.ones((4, 3, 2))}, r"`slope` and `offset` are expected to have shapes"),
    ],
)
def test_misuse_is_refused(kwargs, match):
    arguments = {
        "weight": np.eye(2),
        "gradient": np.zeros((4, 2)),
        "slope": np.ones((4, 2, 2)),
        "offset": np.zeros((4, 2)),
        "lower": [-1.0, -1.0],
        "upper": [1.0, 1.0],
        "eps": 1e-6,
    }
    with pytest.raises(ValueError, match=match):
        affine_barrier_control_vector(**{**arguments, **kwargs})
