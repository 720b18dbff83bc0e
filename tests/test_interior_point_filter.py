"""The interior point's filter line search with inertia correction
(flexbvp.direct.interior_point, ``line_search="filter"``; Waechter and Biegler, Math. Program.
106, 2006, sec. 2.3 and 3.1) on problems with published answers, and the determinant's sign
that its inertia test reads from the KKT matrix's LU.

References: W. Hock and K. Schittkowski, Test Examples for Nonlinear Programming Codes,
Lecture Notes in Economics and Mathematical Systems 187, Springer 1981 (problems 14, 21, 35,
39, 44, 76, with their published optima and starts).
"""

from __future__ import annotations

import numpy as np
import pytest
import scipy.sparse as sp
from scipy.sparse.linalg import splu

from flexbvp.direct.interior_point import _determinant_sign, interior_point
from flexbvp.direct.sqp import _Band


def _linear_rows(M, b):
    """``g(z) = M z - b <= 0`` as the interior point's callables."""
    M = np.asarray(M, dtype=float)
    b = np.asarray(b, dtype=float)
    jac = sp.csr_matrix(M)
    return (lambda z: (M @ z - b, jac)), (lambda z: M @ z - b)


def _no_equalities(nz):
    empty = sp.csr_matrix((0, nz))
    return (lambda z: (np.zeros(0), empty)), (lambda z: np.zeros(0))


def _solve(problem, line_search):
    return interior_point(
        problem["H"],
        *problem["equalities"],
        *problem["inequalities"],
        np.asarray(problem["start"], dtype=float),
        curvature=problem.get("curvature"),
        inequality_curvature=problem.get("inequality_curvature"),
        linear=np.asarray(problem["q"], dtype=float),
        barrier_scale=1.0,
        max_iterations=300,
        line_search=line_search,
    )


def hs014():
    """HS 14: min (x1 - 2)^2 + (x2 - 1)^2 s.t. x1 - 2 x2 + 1 = 0, x1^2 / 4 + x2^2 - 1 <= 0;
    start (2, 2); x* = ((sqrt 7 - 1) / 2, (sqrt 7 + 1) / 4), f* = 9 - 2.875 sqrt 7 (the
    constant 5 of the cost added back below)."""
    A = sp.csr_matrix(np.array([[1.0, -2.0]]))

    def inequalities(z):
        g = np.array([z[0] ** 2 / 4 + z[1] ** 2 - 1.0])
        return g, sp.csr_matrix(np.array([[z[0] / 2, 2 * z[1]]]))

    return {
        "H": sp.csc_matrix(2.0 * np.eye(2)),
        "q": [-4.0, -2.0],
        "constant": 5.0,
        "equalities": (
            lambda z: (np.array([z[0] - 2 * z[1] + 1]), A),
            lambda z: np.array([z[0] - 2 * z[1] + 1]),
        ),
        "inequalities": (inequalities, lambda z: inequalities(z)[0]),
        "inequality_curvature": lambda z, y: sp.csc_matrix(np.diag([y[0] / 2, 2 * y[0]])),
        "start": [2.0, 2.0],
        "x": [(np.sqrt(7) - 1) / 2, (np.sqrt(7) + 1) / 4],
        "f": 9 - 2.875 * np.sqrt(7),
    }


def hs021():
    """HS 21: min 0.01 x1^2 + x2^2 - 100 s.t. 10 x1 - x2 >= 10, 2 <= x1 <= 50,
    -50 <= x2 <= 50; start (-1, -1); x* = (2, 0), f* = -99.96."""
    M = [[-10.0, 1.0], [-1.0, 0.0], [1.0, 0.0], [0.0, -1.0], [0.0, 1.0]]
    return {
        "H": sp.csc_matrix(np.diag([0.02, 2.0])),
        "q": [0.0, 0.0],
        "constant": -100.0,
        "equalities": _no_equalities(2),
        "inequalities": _linear_rows(M, [-10.0, -2.0, 50.0, 50.0, 50.0]),
        "start": [-1.0, -1.0],
        "x": [2.0, 0.0],
        "f": -99.96,
    }


def hs035():
    """HS 35: min 9 - 8 x1 - 6 x2 - 4 x3 + 2 x1^2 + 2 x2^2 + x3^2 + 2 x1 x2 + 2 x1 x3 s.t.
    x1 + x2 + 2 x3 <= 3, x >= 0; start (0.5, 0.5, 0.5); x* = (4/3, 7/9, 4/9), f* = 1/9."""
    H = np.array([[4.0, 2.0, 2.0], [2.0, 4.0, 0.0], [2.0, 0.0, 2.0]])
    M = [[1.0, 1.0, 2.0], [-1.0, 0, 0], [0, -1.0, 0], [0, 0, -1.0]]
    return {
        "H": sp.csc_matrix(H),
        "q": [-8.0, -6.0, -4.0],
        "constant": 9.0,
        "equalities": _no_equalities(3),
        "inequalities": _linear_rows(M, [3.0, 0, 0, 0]),
        "start": [0.5, 0.5, 0.5],
        "x": [4 / 3, 7 / 9, 4 / 9],
        "f": 1 / 9,
    }


def hs039():
    """HS 39: min -x1 s.t. x2 - x1^3 - x3^2 = 0, x1^2 - x2 - x4^2 = 0 (no inequality: one
    loose bound x1 <= 100 is added so that the interior point applies); start (2, 2, 2, 2);
    x* = (1, 1, 0, 0), f* = -1. Nonconvex: the Lagrangian Hessian is indefinite at the
    start."""

    def equalities(z):
        c = np.array([z[1] - z[0] ** 3 - z[2] ** 2, z[0] ** 2 - z[1] - z[3] ** 2])
        A = np.array([[-3 * z[0] ** 2, 1.0, -2 * z[2], 0.0], [2 * z[0], -1.0, 0.0, -2 * z[3]]])
        return c, sp.csr_matrix(A)

    def curvature(z, lam):
        return sp.csc_matrix(
            np.diag([-6 * z[0] * lam[0] + 2 * lam[1], 0, -2 * lam[0], -2 * lam[1]])
        )

    return {
        "H": sp.csc_matrix((4, 4)),
        "q": [-1.0, 0, 0, 0],
        "constant": 0.0,
        "equalities": (equalities, lambda z: equalities(z)[0]),
        "inequalities": _linear_rows([[1.0, 0, 0, 0]], [100.0]),
        "curvature": curvature,
        "start": [2.0, 2.0, 2.0, 2.0],
        "x": [1.0, 1.0, 0.0, 0.0],
        "f": -1.0,
    }


def hs044():
    """HS 44: min x1 - x2 - x3 - x1 x3 + x1 x4 + x2 x3 - x2 x4 s.t. six linear inequalities,
    x >= 0; start (0, 0, 0, 0); x* = (0, 3, 0, 4), f* = -15. An indefinite cost Hessian."""
    H = np.zeros((4, 4))
    H[0, 2] = H[2, 0] = -1.0
    H[0, 3] = H[3, 0] = 1.0
    H[1, 2] = H[2, 1] = 1.0
    H[1, 3] = H[3, 1] = -1.0
    M = [
        [1.0, 2.0, 0, 0],
        [4.0, 1.0, 0, 0],
        [3.0, 4.0, 0, 0],
        [0, 0, 2.0, 1.0],
        [0, 0, 1.0, 2.0],
        [0, 0, 1.0, 1.0],
        *(-np.eye(4)).tolist(),
    ]
    return {
        "H": sp.csc_matrix(H),
        "q": [1.0, -1.0, -1.0, 0.0],
        "constant": 0.0,
        "equalities": _no_equalities(4),
        "inequalities": _linear_rows(M, [8.0, 12.0, 12.0, 8.0, 8.0, 5.0, 0, 0, 0, 0]),
        "start": [0.0, 0.0, 0.0, 0.0],
        "x": [0.0, 3.0, 0.0, 4.0],
        "f": -15.0,
    }


def hs076():
    """HS 76: min x1^2 + 0.5 x2^2 + x3^2 + 0.5 x4^2 - x1 x3 + x3 x4 - x1 - 3 x2 + x3 - x4
    s.t. three linear inequalities, x >= 0; start (0.5, 0.5, 0.5, 0.5);
    f* = -4.681818181 (x* = (0.2727273, 2.090909, 0, 0.5454545))."""
    H = np.array([[2.0, 0, -1.0, 0], [0, 1.0, 0, 0], [-1.0, 0, 2.0, 1.0], [0, 0, 1.0, 1.0]])
    M = [[1.0, 2.0, 1.0, 1.0], [3.0, 1.0, 2.0, -1.0], [0, -1.0, -4.0, 0], *(-np.eye(4)).tolist()]
    return {
        "H": sp.csc_matrix(H),
        "q": [-1.0, -3.0, 1.0, -1.0],
        "constant": 0.0,
        "equalities": _no_equalities(4),
        "inequalities": _linear_rows(M, [5.0, 4.0, -1.5, 0, 0, 0, 0]),
        "start": [0.5, 0.5, 0.5, 0.5],
        "x": [0.2727273, 2.090909, 0.0, 0.5454545],
        "f": -4.681818181,
    }


PROBLEMS = {
    "HS14": hs014,
    "HS21": hs021,
    "HS35": hs035,
    "HS39": hs039,
    "HS44": hs044,
    "HS76": hs076,
}


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_the_filter_reaches_the_published_optimum(name):
    problem = PROBLEMS[name]()
    result = _solve(problem, "filter")
    assert result.success, result.message
    z = result.z
    f = 0.5 * z @ (problem["H"] @ z) + np.asarray(problem["q"]) @ z + problem["constant"]
    # the published optima carry 7 to 10 digits (the l1 merit's line search does not reach
    # those of HS 39 and HS 44: docs/solver.md, "Two line searches")
    assert f == pytest.approx(problem["f"], rel=1e-7, abs=1e-7)
    np.testing.assert_allclose(z, problem["x"], atol=1e-6)
    assert result.max_inequality <= 1e-10


def test_the_determinant_sign_of_a_band_lu_and_of_splu_is_that_of_the_matrix():
    # reference: numpy.linalg.det of the dense KKT matrix, on random symmetric W and full A
    rng = np.random.default_rng(3)
    for _ in range(100):
        n, m = int(rng.integers(3, 12)), int(rng.integers(1, 3))
        W = rng.normal(size=(n, n))
        W = sp.csr_matrix(W + W.T)
        A = sp.csr_matrix(rng.normal(size=(m, n)))
        K = np.block([[W.toarray(), A.T.toarray()], [A.toarray(), np.zeros((m, m))]])
        expected = np.sign(np.linalg.det(K))
        assert _determinant_sign(_Band(rng.permutation(n + m)).factor(W, A)) == expected
        assert _determinant_sign(splu(sp.csc_matrix(K))) == expected


def test_the_inertia_correction_makes_a_saddle_s_kkt_matrix_of_the_right_inertia():
    # min -x1^2 + x2^2 s.t. x1 <= 1, x1 >= -2 from x1 = 0.1: the cost's Hessian has one
    # negative eigenvalue; the uncorrected Newton step goes to the saddle x = 0, the corrected
    # one downhill, to the minimum x1 = -2 (cost -4; by hand)
    H = sp.csc_matrix(np.diag([-2.0, 2.0]))
    inequalities = _linear_rows([[1.0, 0.0], [-1.0, 0.0]], [1.0, 2.0])
    result = interior_point(
        H,
        *_no_equalities(2),
        *inequalities,
        np.array([-0.1, 0.5]),
        barrier_scale=1.0,
        line_search="filter",
    )
    assert result.success, result.message
    np.testing.assert_allclose(result.z, [-2.0, 0.0], atol=1e-8)
