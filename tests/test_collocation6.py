"""flexbvp.solvers.lobatto (``method="collocation6"``): order, contract, p, limits.

Reference values: the closed forms of tests/bvp_cases.py, the eigenvalue ``2 pi`` of
``y'' + k^2 y = 0, y(0) = y(1) = 0`` (SciPy's documentation example), and the node counts of
the fourth-order method (``method="collocation"``) run in the same test.
"""

import bvp_cases
import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose
from scipy.integrate import solve_bvp as scipy_solve_bvp
from test_bvp_api import bratu_bc, bratu_fun, sturm_bc, sturm_bc_jac, sturm_fun, sturm_fun_jac

import flexbvp
from flexbvp.solvers import get_method, lobatto, lobatto_equations, solve_bvp, solve_problem
from flexbvp.solvers.collocation import solve as solve_fourth_order

TOL = 1e-6

CASES = [
    bvp_cases.linear_quadratic(),
    bvp_cases.linear_quadratic(q=1.0, r=1e-3),
    bvp_cases.boundary_layer(1e-2),
    bvp_cases.boundary_layer(1e-4),
    bvp_cases.boundary_layer(1e-6),
    bvp_cases.bratu(1.0),
]


def _on_fixed_mesh(case, m):
    """The collocation solution on ``m`` uniform nodes, no refinement: Newton to rounding."""
    t = np.linspace(case.bvp.a, case.bvp.b, m)
    y = np.vstack([np.interp(t, case.t_guess, row) for row in case.y_guess])
    n = case.bvp.n
    problem = lobatto_equations.ScaledProblem(case.bvp, np.ones(n), np.ones(n), 0, None)
    state = lobatto._State(problem, t, y, np.zeros(0), 1e-14)
    singular, _ = lobatto._newton(state, 1e-14, 1e-14)
    assert not singular
    return t, state


@pytest.mark.parametrize(
    "case", [bvp_cases.boundary_layer(1e-2), bvp_cases.linear_quadratic()], ids=lambda c: c.name
)
def test_sixth_order_at_the_nodes_fifth_between(case):
    # halving h divides the nodal error by 2^6 = 64 and the interpolant's by 2^5 = 32
    nodal, between = [], []
    fine = np.linspace(case.bvp.a, case.bvp.b, 1001)
    for m in (11, 21, 41):
        t, state = _on_fixed_mesh(case, m)
        nodal.append(np.max(np.abs(state.Y - case.exact(t))))
        sol = state.mesh.interpolant(state.Y, state.F)
        between.append(np.max(np.abs(sol(fine) - case.exact(fine))))
    nodal_ratios = np.array(nodal[:-1]) / np.array(nodal[1:])
    between_ratios = np.array(between[:-1]) / np.array(between[1:])
    assert np.all((nodal_ratios > 56) & (nodal_ratios < 72)), nodal_ratios
    assert np.all((between_ratios > 24) & (between_ratios < 40)), between_ratios


def test_coefficients_are_lobatto_iiia():
    # the weights of the four-point Lobatto rule, and every stage integrating exactly the
    # polynomials of degree <= 3 (stage order 4): sum_k A_jk c_k^q = c_j^(q+1) / (q + 1)
    assert_allclose(lobatto.A[3], [1 / 12, 5 / 12, 5 / 12, 1 / 12], rtol=1e-14)
    for q in range(4):
        assert_allclose(lobatto.A @ lobatto.C**q, lobatto.C ** (q + 1) / (q + 1), atol=1e-14)


@pytest.mark.parametrize("case", CASES, ids=lambda c: c.name)
def test_closed_form_cases_with_fewer_nodes(case):
    res = lobatto.solve(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    assert res.success, res.message
    assert res.status == 0 and res.method == "collocation6"
    assert res.nodes == res.t.size == res.y.shape[1]
    assert res.max_residual <= TOL
    t = np.unique(
        np.concatenate(
            [np.linspace(case.bvp.a, case.bvp.b, 401), case.bvp.a + np.geomspace(1e-7, 1.0, 200)]
        )
    )
    t = t[t <= case.bvp.b]
    exact = case.exact(t)
    got = res.sol(t)
    for i in range(exact.shape[0]):
        atol = TOL * (1.0 + np.max(np.abs(exact[i])))
        assert_allclose(got[i], exact[i], rtol=0, atol=atol, err_msg=f"component {i}")
    assert_allclose(res.sol(res.t), res.y, rtol=1e-12, atol=1e-12)
    fourth = solve_fourth_order(case.bvp, case.t_guess, case.y_guess, tol=TOL)
    assert fourth.success
    # the same tolerance on the same residual measure, at most 3/4 of the nodes
    # (measured: 0.2 to 0.5 of them)
    assert res.nodes <= 0.75 * fourth.nodes, (res.nodes, fourth.nodes)


def test_registry_and_common_entry_point():
    method = get_method("collocation6")
    assert method.func is solve_problem and method.keywords == {"method": "collocation6"}
    case = bvp_cases.linear_quadratic()
    via_registry = method(case.bvp, case.t_guess, case.y_guess, tol=1e-6, max_nodes=10000)
    direct = lobatto.solve(case.bvp, case.t_guess, case.y_guess, tol=1e-6, max_nodes=10000)
    np.testing.assert_array_equal(via_registry.y, direct.y)


@pytest.mark.parametrize("jacobians", [False, True])
def test_eigenvalue_in_p(jacobians):
    x = np.linspace(0, 1, 5)
    y = np.zeros((2, x.size))
    y[0, 1], y[0, 3] = 1.0, -1.0
    jacs = {"fun_jac": sturm_fun_jac, "bc_jac": sturm_bc_jac} if jacobians else {}
    res = solve_bvp(sturm_fun, sturm_bc, x, y, p=[6], method="collocation6", tol=1e-8, **jacs)
    assert res.success, res.message
    assert res.p.shape == (1,)
    assert res.p[0] == pytest.approx(2 * np.pi, abs=1e-8)
    x_check = np.linspace(0, 1, 21)
    assert_allclose(res.sol(x_check)[0], np.sin(2 * np.pi * x_check), atol=1e-7)


def test_scipy_interface_fields():
    x = np.linspace(0, 1, 5)
    res = solve_bvp(bratu_fun, bratu_bc, x, np.zeros((2, 5)), method="collocation6", tol=1e-8)
    assert res.success, res.message
    assert res.yp.shape == res.y.shape == (2, res.x.size)
    assert res.rms_residuals.shape == (res.x.size - 1,)
    assert np.max(res.rms_residuals) <= 1e-8
    assert_allclose(res.yp, bratu_fun(res.x, res.y), rtol=1e-12, atol=1e-12)


def test_scale_keeps_a_small_component_accurate():
    # costates 1e-6 times the linear-quadratic case's: with scale, the same relative accuracy
    case = bvp_cases.linear_quadratic()
    factor = np.array([1.0, 1.0, 1e-6, 1e-6])
    b = case.bvp

    def fun(t, y):
        return b.fun(t, y / factor[:, None]) * factor[:, None]

    def fun_jac(t, y):
        return b.fun_jac(t, y) * (factor[:, None] / factor[None, :])[:, :, None]

    def bc(ya, yb):
        return b.bc(ya / factor, yb / factor)

    def bc_jac(ya, yb):
        da, db = b.bc_jac(ya, yb)
        return da / factor[None, :], db / factor[None, :]

    scaled = lobatto.BVP(fun, bc, b.a, b.b, 4, fun_jac=fun_jac, bc_jac=bc_jac, scale=factor)
    res = lobatto.solve(scaled, case.t_guess, case.y_guess * factor[:, None], tol=TOL)
    assert res.success, res.message
    t = np.linspace(b.a, b.b, 201)
    exact = case.exact(t) * factor[:, None]
    for i in range(4):
        size = np.max(np.abs(exact[i]))
        assert_allclose(res.sol(t)[i], exact[i], rtol=0, atol=TOL * size, err_msg=str(i))


def test_memory_limit_refuses_as_a_failed_solve():
    case = bvp_cases.boundary_layer(1e-6)
    res = lobatto.solve(case.bvp, case.t_guess, case.y_guess, tol=TOL, memory_limit=10**6)
    assert not res.success and res.status == 7
    assert "memory limit of 1 MB (solver.memory_limit)" in res.message
    assert "first mesh has 11 nodes" in res.message
    # a limit that admits the first mesh but not the refined ones: refused before that mesh
    limit = lobatto.newton_peak_bytes(60, 2)
    res = lobatto.solve(case.bvp, case.t_guess, case.y_guess, tol=TOL, memory_limit=limit)
    assert not res.success and res.status == 7
    assert "finer mesh" in res.message and res.nodes <= 60


def test_node_budget_and_time_limit_are_failed_solves():
    case = bvp_cases.boundary_layer(1e-6)
    res = lobatto.solve(case.bvp, case.t_guess, case.y_guess, tol=TOL, max_nodes=40)
    assert not res.success and res.status == 1 and res.nodes <= 40
    res = lobatto.solve(case.bvp, case.t_guess, case.y_guess, tol=TOL, time_limit=1e-9)
    assert not res.success and res.status == 6 and "time limit" in res.message


def test_singular_term_is_refused():
    case = bvp_cases.bratu(1.0)
    with pytest.raises(ValueError, match="does not take a singular term `S`"):
        lobatto.solve(case.bvp, case.t_guess, case.y_guess, S=np.zeros((2, 2)))


def test_warm_start_on_a_fourth_order_mesh_is_thinned():
    # the continuation hands over meshes made for the fourth-order method: solved from such a
    # mesh, the result has the nodes this method needs, not the fourth-order count
    case = bvp_cases.boundary_layer(1e-6)
    fourth = solve_fourth_order(case.bvp, case.t_guess, case.y_guess, tol=1e-8)
    assert fourth.success and fourth.nodes > 1000
    cold = lobatto.solve(case.bvp, case.t_guess, case.y_guess, tol=1e-8)
    warm = lobatto.solve(case.bvp, fourth.t, fourth.y, tol=1e-8)
    assert warm.success and cold.success
    assert warm.extra["meshes"][0] < 0.7 * fourth.nodes
    assert warm.nodes <= 1.5 * cold.nodes, (warm.nodes, cold.nodes)
    t = np.linspace(0.0, 1.0, 401)
    assert_allclose(warm.sol(t), case.exact(t), rtol=0, atol=1e-6 * 1e3)


def test_problem_file_selects_the_method():
    document = yaml.safe_load(flexbvp.dump_problem(flexbvp.load_example("paper-deflection")))
    document["solver"]["method"] = "collocation6"
    problem = flexbvp.parse_problem(document, source="test")
    assert problem.solver.method == "collocation6"
    settings = flexbvp.SolveOptions.from_problem(problem).continuation_settings()
    assert settings.method == "collocation6"


def test_paper_problem_1_reaches_the_default_optimum():
    # the README's J1 = 0.00143871 (the state cost of the paper's problem 1), and the default
    # method's optimum in the same run to 1e-7 relative, on fewer nodes
    problem = flexbvp.load_example("paper-deflection")
    planning = flexbvp.build(problem)
    sixth = flexbvp.solve(
        problem,
        planning=planning,
        options=flexbvp.SolveOptions.from_problem(problem, method="collocation6"),
    )
    assert sixth.success and sixth.stats.method == "collocation6"
    assert sixth.cost["state"] == pytest.approx(0.00143871, rel=5e-6)
    default = flexbvp.solve(problem, planning=planning)
    assert default.success
    for part in ("state", "total"):
        assert sixth.cost[part] == pytest.approx(default.cost[part], rel=1e-7)
    assert sixth.stats.nodes < 0.5 * default.stats.nodes


def test_nodes_far_below_tol_are_removed():
    # the exact solution on 300 uniform nodes (below the thinning of warm starts): the
    # intervals' residuals are far below tol, pairs of them are merged, and the result still
    # meets tol on fewer nodes
    case = bvp_cases.linear_quadratic()
    t = np.linspace(case.bvp.a, case.bvp.b, 300)
    res = lobatto.solve(case.bvp, t, case.exact(t), tol=TOL)
    assert res.success, res.message
    assert res.extra["meshes"][0] == 300
    assert res.nodes < 150
    assert res.max_residual <= TOL
    fine = np.linspace(case.bvp.a, case.bvp.b, 401)
    assert_allclose(res.sol(fine), case.exact(fine), rtol=0, atol=TOL)


def test_a_shock_from_a_plain_guess_starts_again_from_the_fourth_order_solution():
    # the test set's T26 at eps = 0.01 (eps u'' + u u' - u = 0, u(0) = 1, u(1) = -1/3: a
    # shock near x = 1/6) from the straight line: the sixth-order Newton settles on spurious
    # coarse-mesh solutions, the fourth-order method converges; the answer is this method's,
    # checked against an independent tight solve (SciPy's solve_bvp at tol 1e-8)
    eps = 0.01

    def fun(x, y):
        return np.vstack([y[1], y[0] * (1.0 - y[1]) / eps])

    def fun_jac(x, y):
        J = np.zeros((2, 2, x.size))
        J[0, 1] = 1.0
        J[1, 0] = (1.0 - y[1]) / eps
        J[1, 1] = -y[0] / eps
        return J

    def bc(ya, yb):
        return np.array([ya[0] - 1.0, yb[0] + 1.0 / 3.0])

    x = np.array([0.0, 1.0])
    y = np.array([[1.0, -1.0 / 3.0], [0.0, 0.0]])
    res = solve_bvp(fun, bc, x, y, fun_jac=fun_jac, tol=1e-3, max_nodes=5000, method="collocation6")
    assert res.success, res.message
    assert res.solution.extra["start"] == "fourth-order collocation"
    tight = scipy_solve_bvp(fun, bc, x, y, fun_jac=fun_jac, tol=1e-8, max_nodes=10**5)
    assert tight.success
    check = np.linspace(0.0, 1.0, 401)
    size = np.max(np.abs(tight.sol(check)), axis=1, keepdims=True)
    assert np.max(np.abs(res.sol(check) - tight.sol(check)) / size) < 1e-3


def test_newton_failing_on_two_meshes_in_a_row_ends_the_solve():
    # Bratu's problem y'' + lam e^y = 0, y(0) = y(1) = 0 has no solution for lam above about
    # 3.51 (the fold of its solution branch): at lam = 10 Newton cannot converge on any mesh,
    # and refining its iterates would triple the mesh up to the node budget.
    lam = 10.0

    def fun(t, y):
        return np.vstack([y[1], -lam * np.exp(y[0])])

    def fun_jac(t, y):
        J = np.zeros((2, 2, y.shape[1]))
        J[0, 1] = 1.0
        J[1, 0] = -lam * np.exp(y[0])
        return J

    def bc_jac(ya, yb):
        return np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0]])

    bvp = lobatto.BVP(fun, bratu_bc, 0.0, 1.0, 2, fun_jac=fun_jac, bc_jac=bc_jac)
    t = np.linspace(0.0, 1.0, 11)
    solution = lobatto.solve(bvp, t, np.zeros((2, 11)), tol=TOL, max_nodes=100000, restart=False)
    assert not solution.success
    assert solution.status == 8
    assert "did not converge on 2 meshes" in solution.message
    assert solution.extra["meshes"] == [11, 31]


def test_the_banded_factorisation_solves_the_condensed_system_as_superlu_does():
    # an almost-block-diagonal system with separated boundary conditions (two at a, three at
    # b, one of them coupling two components), solved by SuperLU on the same CSC matrix
    from scipy.sparse.linalg import splu

    rng = np.random.default_rng(7)
    m, n = 9, 5
    G, H = rng.normal(size=(m - 1, n, n)), rng.normal(size=(m - 1, n, n))
    dya, dyb = np.zeros((n, n)), np.zeros((n, n))
    dya[0, 0], dya[3, 1] = 1.0, 2.0
    dyb[1, 2], dyb[2, 3], dyb[4, 4], dyb[4, 0] = 1.0, -1.5, 3.0, 0.5
    ends = lobatto_equations.separated_ends(dya, dyb)
    assert [list(rows) for rows in ends] == [[0, 3], [1, 2, 4]]
    matrix = lobatto_equations._global_matrix(G, H, None, (dya, dyb, np.zeros((n, 0))))
    rhs = rng.normal(size=m * n)
    banded = lobatto_equations.BandedLU(G, H, dya, dyb, ends).solve(rhs)
    assert_allclose(banded, splu(matrix).solve(rhs), rtol=1e-10, atol=1e-12)


def test_boundary_conditions_coupling_both_ends_are_not_banded():
    periodic_a, periodic_b = np.eye(2), -np.eye(2)  # y(a) = y(b)
    assert lobatto_equations.separated_ends(periodic_a, periodic_b) is None
    empty_row = np.array([[1.0, 0.0], [0.0, 0.0]]), np.zeros((2, 2))
    assert lobatto_equations.separated_ends(*empty_row) is None


def test_a_singular_banded_system_is_a_singular_jacobian():
    G = np.zeros((3, 2, 2))
    H = np.zeros((3, 2, 2))
    dya, dyb = np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0]])
    with pytest.raises(np.linalg.LinAlgError):
        lobatto_equations.BandedLU(G, H, dya, dyb, lobatto_equations.separated_ends(dya, dyb))


def test_the_memory_limit_applies_to_the_thinned_warm_start():
    # a warm start on the fourth-order method's mesh (over a thousand nodes) under a limit that
    # admits only the meshes this method needs: it is thinned first, then solved
    case = bvp_cases.boundary_layer(1e-6)
    fourth = solve_fourth_order(case.bvp, case.t_guess, case.y_guess, tol=1e-8)
    cold = lobatto.solve(case.bvp, case.t_guess, case.y_guess, tol=1e-8)
    assert fourth.success and cold.success and fourth.nodes > 4 * cold.nodes
    most = 2 * max(cold.extra["meshes"])
    assert most < fourth.nodes  # the warm start's own mesh would be refused
    limit = lobatto.newton_peak_bytes(most, case.bvp.n)
    warm = lobatto.solve(case.bvp, fourth.t, fourth.y, tol=1e-8, memory_limit=limit)
    assert warm.success, warm.message
    assert max(warm.extra["meshes"]) <= most


def test_the_band_is_built_in_lapacks_column_major_order(monkeypatch):
    # dgbtrf copies a row-major band into column-major order before factoring it: a second
    # band's memory and a copy longer than the factorization; the reference is Bratu's
    # closed-form problem solved as in test_scipy_interface_fields
    handed = []
    original = lobatto_equations.lapack.dgbtrf

    def recorded(ab, *args, **kwargs):
        handed.append(ab.flags.f_contiguous)
        return original(ab, *args, **kwargs)

    monkeypatch.setattr(lobatto_equations.lapack, "dgbtrf", recorded)
    x = np.linspace(0, 1, 5)
    res = solve_bvp(bratu_fun, bratu_bc, x, np.zeros((2, 5)), method="collocation6", tol=1e-8)
    assert res.success
    assert handed and all(handed)
