"""The direct method's KKT systems factored as a band (flexbvp.direct.sqp, ``kkt_order``).

The transcription orders the KKT unknowns node after node (Transcription.kkt_order); in that
order the matrix is a band, and LAPACK's banded LU solves it. The references: NumPy's dense
solve of the same matrix, and the SQP's own iterates with the general sparse LU.
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp

from flexbvp import load_example
from flexbvp.direct import solve_direct, start_point, uniform_mesh
from flexbvp.direct import transcription as transcription_module
from flexbvp.direct.sqp import _Band
from flexbvp.direct.transcription import Transcription
from flexbvp.planner import build


@pytest.fixture(scope="module")
def planning():
    return build(load_example("paper-deflection"))


@pytest.fixture(scope="module")
def kkt(planning):
    """A Lagrangian-Hessian KKT system of problem 1's transcription on 40 intervals."""
    mesh = uniform_mesh(planning.ocp.t_final, 40)
    nlp = Transcription(planning.ocp, mesh, 1.0)
    x, u = start_point(planning, mesh, "coasting")
    z = nlp.pack(x, u)
    c, A = nlp.constraints(z)
    multipliers = np.random.default_rng(1).standard_normal(c.size)
    W = sp.csc_matrix(nlp.hessian) + nlp.curvature(z, multipliers)
    return nlp, W, A


def test_the_order_visits_every_kkt_unknown_once_and_makes_a_narrow_band(kkt):
    nlp, W, A = kkt
    order = nlp.kkt_order()
    size = W.shape[0] + A.shape[0]
    assert np.array_equal(np.sort(order), np.arange(size))
    lu = _Band(order).factor(W, A)
    # a defect ties two nodes' unknowns: the half-width does not grow with the mesh
    assert max(lu.kl, lu.ku) <= 2 * nlp.N + nlp.nu - 1 < size // 10


def test_the_banded_lu_solves_the_kkt_system_as_a_dense_solve_does(kkt):
    nlp, W, A = kkt
    dense = sp.bmat([[W, A.T], [A, None]]).toarray()
    rhs = np.random.default_rng(2).standard_normal(dense.shape[0])
    expected = np.linalg.solve(dense, rhs)
    solved = _Band(nlp.kkt_order()).factor(W, A).solve(rhs)
    np.testing.assert_allclose(solved, expected, rtol=1e-8, atol=1e-10 * np.max(np.abs(expected)))


def test_a_singular_kkt_matrix_is_reported_as_splu_reports_it(kkt):
    nlp, W, A = kkt
    A = A.tolil()
    A[1, :] = 0.0  # a constraint that constrains nothing
    with pytest.raises(RuntimeError, match="singular"):
        _Band(nlp.kkt_order()).factor(W, sp.csr_matrix(A))


@pytest.mark.parametrize("start", ["coasting", "rest"])
def test_the_sqp_takes_the_same_steps_with_either_lu(planning, start, monkeypatch):
    mesh = uniform_mesh(planning.ocp.t_final, 60)
    x, u = start_point(planning, mesh, start)
    banded = solve_direct(planning.ocp, mesh, x, u, start=start)
    monkeypatch.setattr(transcription_module.Transcription, "kkt_order", lambda self: None)
    general = solve_direct(planning.ocp, mesh, x, u, start=start)
    assert banded.success and general.success
    assert banded.iterations == general.iterations
    assert abs(banded.cost - general.cost) <= 1e-12 * general.cost
    np.testing.assert_allclose(banded.x, general.x, rtol=0, atol=1e-9 * np.max(np.abs(general.x)))


def test_a_band_kept_across_factorizations_places_new_values_and_a_new_pattern(kkt):
    nlp, W, A = kkt
    band = _Band(nlp.kkt_order())
    rhs = np.random.default_rng(3).standard_normal(W.shape[0] + A.shape[0])
    band.factor(W, A)
    for changed in (2.0 * W, W + sp.identity(W.shape[0], format="csc")):  # same, new pattern
        dense = sp.bmat([[changed, A.T], [A, None]]).toarray()
        expected = np.linalg.solve(dense, rhs)
        np.testing.assert_allclose(
            band.factor(changed, A).solve(rhs),
            expected,
            rtol=1e-8,
            atol=1e-10 * np.max(np.abs(expected)),
        )
