"""Work a solve does not repeat: evaluations at arguments already evaluated, and the band
maps of the KKT patterns an SQP alternates between.

The references: the same evaluations done afresh (a new problem object, a fresh
factorisation through NumPy's dense solve), and counts of the calls a solve makes.
"""

from __future__ import annotations

import importlib
import math
from dataclasses import replace
from types import SimpleNamespace

import numpy as np
import pytest
import scipy.sparse as sp
from bvp_cases import bratu

from flexbvp import load_example
from flexbvp.direct import solve_direct, start_point, uniform_mesh
from flexbvp.direct.transcription import Transcription
from flexbvp.ocp.problem import OptimalControlProblem
from flexbvp.planner import build
from flexbvp.solvers.collocation import solve

# the module (flexbvp.direct exports the function sqp under the same name)
sqp_module = importlib.import_module("flexbvp.direct.sqp")


@pytest.fixture(scope="module")
def planning():
    return build(load_example("paper-deflection"))


def _y(planning, m, seed):
    ocp = planning.ocp
    rng = np.random.default_rng(seed)
    x = ocp.x0[:, None] + 0.05 * rng.standard_normal((ocp.layout.N, m))
    lam = 1e-4 * rng.standard_normal((ocp.layout.N, m))
    return np.linspace(0.0, ocp.t_final, m), np.vstack([x, lam])


def test_collocation_never_evaluates_fun_twice_at_the_same_arguments():
    case = bratu(1.0)
    seen, repeats = [], []

    def fun(t, y):
        if any(np.array_equal(t, s) and np.array_equal(y, z) for s, z in seen):
            repeats.append(t.size)
        seen.append((t.copy(), y.copy()))
        return case.bvp.fun(t, y)

    res = solve(replace(case.bvp, fun=fun), case.t_guess, case.y_guess, tol=1e-8)
    assert res.success
    np.testing.assert_allclose(res.sol(res.t), case.exact(res.t), atol=1e-6)
    # solve_bvp asks at the guess before its Newton iteration does, and at the solution
    # after the last trial point: each answered from the last calls
    assert repeats == []
    assert res.nfev == sum(t.size for t, _ in seen)


def test_the_rhs_jacobian_after_the_rhs_at_the_same_points_reuses_its_control(
    planning, monkeypatch
):
    ocp = planning.ocp
    calls = []
    computed = OptimalControlProblem._optimal

    def counted(self, t, y, R_scale):
        calls.append(y.shape[1])
        return computed(self, t, y, R_scale)

    t, y = _y(planning, 30, 1)
    fresh = [ocp.rhs(t, y), ocp.rhs_jacobian(t, y)]  # before counting: the reference values
    ocp._recent_optimal = type(ocp._recent_optimal)()
    monkeypatch.setattr(OptimalControlProblem, "_optimal", counted)
    again = [ocp.rhs(t, y), ocp.rhs_jacobian(t, y)]
    assert calls == [30]
    for a, b in zip(again, fresh, strict=True):
        np.testing.assert_array_equal(a, b)


def test_a_remembered_value_is_not_given_for_changed_arguments(planning):
    """The caller's array changed in place after a call: the next call sees the new values,
    as a problem that never saw the old ones does."""
    ocp = planning.ocp
    t, y = _y(planning, 25, 2)
    ocp.rhs(t, y)
    ocp.accelerations(t, y[: ocp.layout.N], np.zeros((ocp.layout.controls, t.size)))
    y[:, 3] += 1e-3  # in place, as a solver's iterate may be
    fresh = build(load_example("paper-deflection")).ocp
    np.testing.assert_array_equal(ocp.rhs(t, y), fresh.rhs(t, y))
    np.testing.assert_array_equal(ocp.rhs_jacobian(t, y), fresh.rhs_jacobian(t, y))
    u = np.full((ocp.layout.controls, t.size), 0.3)
    x = y[: ocp.layout.N]
    np.testing.assert_array_equal(ocp.accelerations(t, x, u), fresh.accelerations(t, x, u))
    # what is remembered cannot be changed by one caller under another
    _, e_z, _, _ = ocp._system(t, x)
    with pytest.raises(ValueError, match="read-only"):
        e_z[0, 0, 0] = 1.0


def test_a_band_keeps_the_map_of_each_pattern_it_alternates_between(planning, monkeypatch):
    mesh = uniform_mesh(planning.ocp.t_final, 30)
    nlp = Transcription(planning.ocp, mesh, 1.0)
    x, u = start_point(planning, mesh, "coasting")
    z = nlp.pack(x, u)
    c, A = nlp.constraints(z)
    H = sp.csc_matrix(nlp.hessian)
    rng = np.random.default_rng(4)
    W = H + nlp.curvature(z, rng.standard_normal(c.size))
    built = []
    original = sqp_module._BandMap.__init__

    def counted(self, *args):
        built.append(1)
        original(self, *args)

    monkeypatch.setattr(sqp_module._BandMap, "__init__", counted)
    band = sqp_module._Band(nlp.kkt_order())
    rhs = rng.standard_normal(W.shape[0] + A.shape[0])
    for hessian in (H, W, H, W, 2.0 * W):
        dense = sp.bmat([[hessian, A.T], [A, None]]).toarray()
        expected = np.linalg.solve(dense, rhs)
        solved = band.factor(hessian, A).solve(rhs)
        np.testing.assert_allclose(solved, expected, rtol=1e-8, atol=1e-10 * np.abs(expected).max())
    assert len(built) == 2  # the cost's Hessian's pattern and the Lagrangian Hessian's


def test_the_rhs_jacobian_solves_each_reduction_once_for_all_its_derivatives(planning, monkeypatch):
    """One batched solve with ``E_z^T`` (the multipliers' derivatives in x and in lambda) and
    one with ``E_z`` (the accelerations'), not one per derivative. The reference: central
    differences of ``rhs``."""
    ocp = planning.ocp
    t, y = _y(planning, 12, 5)
    R_scale = 1e-3
    ocp.rhs(t, y, R_scale)  # the control and multipliers, remembered for the Jacobian
    solves = []
    solve = np.linalg.solve

    def counted(a, b):
        solves.append(a.shape)
        return solve(a, b)

    monkeypatch.setattr(np.linalg, "solve", counted)
    jac = ocp.rhs_jacobian(t, y, R_scale)
    monkeypatch.undo()
    assert len(solves) == 2
    # the rhs is large (its costate coupling is of order 1 / R): rounding, not truncation,
    # limits the differences below this step
    step = 1e-5 * np.maximum(1.0, np.abs(y))
    for j in range(y.shape[0]):
        plus, minus = y.copy(), y.copy()
        plus[j] += step[j]
        minus[j] -= step[j]
        column = (ocp.rhs(t, plus, R_scale) - ocp.rhs(t, minus, R_scale)) / (2 * step[j])
        scale = np.abs(jac[:, j]).max() + np.abs(column).max() + 1.0
        np.testing.assert_allclose(jac[:, j], column, atol=1e-4 * scale)


def test_an_sqp_computes_the_accelerations_once_at_each_point(planning, monkeypatch):
    """A line search's trial point, accepted, is where the constraint Jacobian and then the
    curvature are asked for: the accelerations there are computed once, and what a caller gets
    is its own array (the remembered one unchanged by it)."""
    ocp = planning.ocp
    mesh = uniform_mesh(ocp.t_final, 30)
    x, u = start_point(planning, mesh, "coasting")
    checked = []  # every computation of the accelerations checks the reduction first
    original = OptimalControlProblem._check_regular

    def counted(self, t, e_z, x=None):
        checked.append(x.copy())
        return original(self, t, e_z, x)

    fresh = build(load_example("paper-deflection")).ocp
    monkeypatch.setattr(OptimalControlProblem, "_check_regular", counted)
    direct = solve_direct(fresh, mesh, x, u, R_scale=1.0, start="coasting")
    assert direct.success
    distinct = []
    for point in checked:
        if not any(np.array_equal(point, known) for known in distinct):
            distinct.append(point)
    assert len(checked) == len(distinct)
    monkeypatch.undo()
    # the values: those of a problem that never saw these points
    fresh = build(load_example("paper-deflection")).ocp
    ocp.accelerations(mesh, direct.x, direct.u)
    qdd = ocp.accelerations(mesh, direct.x, direct.u)
    np.testing.assert_array_equal(qdd, fresh.accelerations(mesh, direct.x, direct.u))
    qdd[:] = 0.0
    np.testing.assert_array_equal(
        ocp.accelerations(mesh, direct.x, direct.u), fresh.accelerations(mesh, direct.x, direct.u)
    )


def test_jacobis_check_evaluates_only_the_new_gauss_points_of_split_intervals():
    """The stiff linear-quadratic problem of tests/test_conjugate_points.py on a mesh whose
    first half needs split steps (a fast rate there) and whose second half does not: after the
    split, the Jacobian is evaluated at the Gauss points of the split intervals only. The
    reference: the check on the split mesh itself, where every point is evaluated afresh (the
    split mesh needs no further split)."""
    from flexbvp.solvers.conjugate_points import MAX_STEP_GROWTH, jacobi_check

    def rate(t):
        return np.where(t < 0.5, 1000.0, 1.0)

    evaluated = []

    def jacobian(t):
        evaluated.append(np.size(t))
        J = np.zeros((2, 2, np.size(t)))
        J[0, 1] = -0.5
        J[1, 0] = -2.0 * rate(t) ** 2
        return J

    mesh = np.linspace(0.0, 1.0, 11)
    result = jacobi_check(mesh, jacobian)
    pieces = math.ceil(1000.0 * 0.1 / MAX_STEP_GROWTH)
    assert result.steps == 5 * pieces + 5
    # the 10 intervals' two Gauss points; then the 5 split intervals' pieces' only
    assert evaluated == [10, 10, 2 * 5 * pieces]
    evaluated.clear()
    again = jacobi_check(_the_split_mesh(mesh, pieces), jacobian)
    assert evaluated == [result.steps, result.steps]
    assert again == result


def _the_split_mesh(mesh, pieces):
    """``mesh`` with each of its first five intervals cut in ``pieces``, as the check cuts them
    (each piece's end ``start + h i / pieces``)."""
    parts = [mesh[:1]]
    for k, (start, length) in enumerate(zip(mesh[:-1], np.diff(mesh), strict=True)):
        count = pieces if k < 5 else 1
        parts.append(start + length * np.arange(1, count + 1) / count)
    refined = np.concatenate(parts)
    refined[-1] = mesh[-1]
    return refined


def test_the_state_derivative_at_one_point_skips_numpys_checked_helpers(planning, monkeypatch):
    """An integrator's call (the coasting first guess: one point at a time, hundreds of calls)
    goes without ``np.broadcast_to`` (the path's jets, the offset) and ``np.linalg.norm`` (the
    regularity test), whose argument checks cost more than their arithmetic on one point. The
    reference: the same derivative on a mesh of three points, of which this is the middle."""
    ocp = planning.ocp
    x = np.array(ocp.x0)[:, None] + np.linspace(-0.01, 0.01, 3)[None, :]
    u = np.full((ocp.layout.controls, 3), 0.2)
    t = np.array([0.3, 0.7, 1.1])
    on_mesh = ocp.state_derivative(t, x, u)
    called = []
    for module, name in ((np, "broadcast_to"), (np.linalg, "norm")):
        original = getattr(module, name)

        def counted(*args, _original=original, _name=name, **kwargs):
            called.append(_name)
            return _original(*args, **kwargs)

        monkeypatch.setattr(module, name, counted)
    at_point = ocp.state_derivative(t[1:2], x[:, 1:2], u[:, 1:2])
    monkeypatch.undo()
    assert called == []
    np.testing.assert_allclose(at_point[:, 0], on_mesh[:, 1], rtol=1e-13, atol=1e-15)


def test_a_solutions_integrals_are_taken_once_and_again_after_a_change(planning, monkeypatch):
    """The search takes an extremal's costs, the result its own from the same interpolant on
    the same mesh: one integration. An interpolant changed in place, or another control
    weight, is integrated afresh. The reference: the integrals of a copy of the interpolant,
    which was never integrated before."""
    from scipy.interpolate import CubicSpline

    from flexbvp.ocp import costs

    t, y = _y(planning, 40, 6)
    solution = SimpleNamespace(t=t, sol=CubicSpline(t, y, axis=1))  # what is read of a result
    integrated = []
    original = costs.integrate_on_mesh

    def counted(*args, **kwargs):
        integrated.append(1)
        return original(*args, **kwargs)

    monkeypatch.setattr(costs, "integrate_on_mesh", counted)
    first = costs.solution_integrals(planning.ocp, solution, 1e-3)
    again = costs.solution_integrals(planning.ocp, solution, 1e-3)
    assert len(integrated) == 1
    assert again == first
    copy = SimpleNamespace(t=t.copy(), sol=CubicSpline(t, y, axis=1))
    assert costs.solution_integrals(planning.ocp, copy, 1e-3) == first
    assert len(integrated) == 2
    other = costs.solution_integrals(planning.ocp, solution, 2e-3)
    assert other != first and len(integrated) == 3
    solution.sol.c[0] *= 1.01  # in place
    changed = costs.solution_integrals(planning.ocp, solution, 1e-3)
    assert len(integrated) == 4 and changed != first


def test_a_transcriptions_sparse_matrices_take_their_index_arrays_as_built(planning):
    """The constraint Jacobian's and the curvature's patterns are the mesh's, built once in the
    index type SciPy keeps (int32): a new matrix takes them as they are, without the search
    for their largest value and the conversion that int64 arrays cost at every construction.
    The reference for the values: the dense Jacobian by central differences of the
    constraints."""
    mesh = uniform_mesh(planning.ocp.t_final, 12)
    nlp = Transcription(planning.ocp, mesh, 1.0)
    x, u = start_point(planning, mesh, "coasting")
    z = nlp.pack(x, u)
    c, A = nlp.constraints(z)
    curvature = nlp.curvature(z, np.ones(c.size))
    # taken as built: views of the same memory, not converted copies
    for matrix, built in ((A, nlp._csr_structure[1:]), (curvature, nlp._curvature_structure)):
        assert np.shares_memory(matrix.indices, built[0])
        assert np.shares_memory(matrix.indptr, built[1])
    dense = np.empty((c.size, z.size))
    for j in range(z.size):
        step = 1e-6 * max(1.0, abs(z[j]))
        plus, minus = z.copy(), z.copy()
        plus[j] += step
        minus[j] -= step
        dense[:, j] = (nlp.constraint_values(plus) - nlp.constraint_values(minus)) / (2 * step)
    np.testing.assert_allclose(A.toarray(), dense, atol=1e-6 * np.abs(dense).max())


@pytest.mark.parametrize("example", ["paper-deflection", "four-link"])
def test_one_point_accelerations_skip_the_batched_layers_and_equal_them_to_the_bit(
    example, monkeypatch
):
    # an integrator's call (the coasting first guess: several hundred a solve) goes straight
    # to the arithmetic; the reference is the batched path on the same one point
    ocp = build(load_example(example)).ocp
    rng = np.random.default_rng(5)
    N, nu = ocp.layout.N, ocp.layout.controls
    points = [
        (
            np.array([rng.uniform(0.0, ocp.t_final)]),
            ocp.x0 + 0.3 * rng.standard_normal(N),
            rng.standard_normal(nu),
        )
        for _ in range(200)
    ]
    batched = [
        OptimalControlProblem._computed_accelerations(ocp, t, x[:, None], u[:, None])
        for t, x, u in points
    ]

    def batched_layer(*args):
        raise AssertionError("a one-point call went through the batched path")

    monkeypatch.setattr(ocp, "_computed_accelerations", batched_layer)
    monkeypatch.setattr(ocp, "_system", batched_layer)
    for (t, x, u), expected in zip(points, batched, strict=True):
        np.testing.assert_array_equal(ocp.accelerations(t, x[:, None], u[:, None]), expected)
        xdot = ocp.state_derivative(t, x[:, None], u[:, None])
        np.testing.assert_array_equal(xdot[ocp.layout.velocity_index], expected)


def test_a_band_is_handed_to_lapack_in_its_own_column_major_order(planning, monkeypatch):
    # given a row-major band, dgbtrf first copies it into column-major order, which took
    # longer than the factorization; the reference solve is NumPy's dense one
    mesh = uniform_mesh(planning.ocp.t_final, 30)
    nlp = Transcription(planning.ocp, mesh, 1.0)
    x, u = start_point(planning, mesh, "coasting")
    c, A = nlp.constraints(nlp.pack(x, u))
    H = sp.csc_matrix(nlp.hessian)
    handed = []
    original = sqp_module.lapack.dgbtrf

    def recorded(ab, *args, **kwargs):
        handed.append(ab.flags.f_contiguous)
        return original(ab, *args, **kwargs)

    monkeypatch.setattr(sqp_module.lapack, "dgbtrf", recorded)
    rhs = np.random.default_rng(6).standard_normal(H.shape[0] + A.shape[0])
    solved = sqp_module._Band(nlp.kkt_order()).factor(H, A).solve(rhs)
    expected = np.linalg.solve(sp.bmat([[H, A.T], [A, None]]).toarray(), rhs)
    np.testing.assert_allclose(solved, expected, rtol=1e-8, atol=1e-10 * np.abs(expected).max())
    assert handed == [True]
