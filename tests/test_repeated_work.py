"""Work a solve does not repeat: evaluations at arguments already evaluated, and the band
maps of the KKT patterns an SQP alternates between.

The references: the same evaluations done afresh (a new problem object, a fresh
factorisation through NumPy's dense solve), and counts of the calls a solve makes.
"""

from __future__ import annotations

import importlib
from dataclasses import replace

import numpy as np
import pytest
import scipy.sparse as sp
from bvp_cases import bratu

from flexbvp import load_example
from flexbvp.direct import start_point, uniform_mesh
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
