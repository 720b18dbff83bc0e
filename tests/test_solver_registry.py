"""Every registered method on every closed-form case: the contract of ``flexbvp.solvers.base``.

Until a registered module exists (e.g. while ``collocation`` is being written) its
parametrisations fail at ``get_method``; that is intended, not skipped.

Tolerance: every method is run at ``tol = 1e-6`` on its own residual (collocation: relative
residual on the mesh; shooting: scaled defects). On these well-conditioned cases both give
solution errors of at most 2e-7 relative to ``1 + |y|`` (measured); ``1e-5`` keeps a margin
and still catches an order-of-magnitude regression.
"""

import re
import sys
from pathlib import Path

import numpy as np
import pytest
from numpy.testing import assert_allclose

sys.path.insert(0, str(Path(__file__).parent))

import bvp_cases  # noqa: E402

import flexbvp.solvers  # noqa: E402
from flexbvp.solvers import METHODS, BVPSolution, get_method  # noqa: E402

TOL = 1e-6
ACCURACY = 1e-5

CASES = {
    "linear_quadratic": bvp_cases.linear_quadratic,
    "boundary_layer_1e-2": lambda: bvp_cases.boundary_layer(1e-2),
    "boundary_layer_1e-4": lambda: bvp_cases.boundary_layer(1e-4),
    "bratu": bvp_cases.bratu,
}


@pytest.mark.parametrize("case_name", sorted(CASES))
@pytest.mark.parametrize("method", sorted(METHODS))
def test_method_solves_closed_form(method, case_name):
    case = CASES[case_name]()
    solve = get_method(method)
    result = solve(case.bvp, case.t_guess, case.y_guess, tol=TOL, max_nodes=100000)
    assert isinstance(result, BVPSolution)
    assert result.success, result.message
    assert result.status == 0
    assert result.method == method
    assert result.max_residual <= TOL
    n = case.bvp.n
    assert result.t.ndim == 1 and result.t[0] == case.bvp.a and result.t[-1] == case.bvp.b
    assert result.y.shape == (n, result.t.size)
    t = np.linspace(case.bvp.a, case.bvp.b, 301)
    values = result.sol(t)
    assert values.shape == (n, t.size)
    assert_allclose(values, case.exact(t), rtol=ACCURACY, atol=ACCURACY)
    assert_allclose(result.y, case.exact(result.t), rtol=ACCURACY, atol=ACCURACY)
    assert result.nodes > 0 and result.niter > 0 and result.nfev > 0


def test_all_is_pinned():
    assert flexbvp.solvers.__all__ == [
        "BVP",
        "BVPResult",
        "BVPSolution",
        "METHODS",
        "METHOD_OPTIONS",
        "get_method",
        "solve_bvp",
        "solve_problem",
    ]


def test_registry_names():
    assert set(METHODS) == {"collocation", "collocation6", "shooting"}
    assert METHODS["collocation6"] == "flexbvp.solvers.lobatto"
    assert METHODS["shooting"] == "flexbvp.solvers.shooting"


def test_unknown_method_is_an_error():
    with pytest.raises(
        ValueError,
        match=re.escape(
            "unknown method 'newton'; expected one of collocation, collocation6, shooting"
        ),
    ):
        get_method("newton")
