"""Problem 1 under a tip-deflection limit whose direct start on the coarse mesh is not enough:
``|w_2(L_2)| <= 0.02`` m (the unconstrained optimum deflects 0.0538 m).

The direct method's plan on 200 intervals from the unconstrained optimum is an optimum of that
transcription only (cost 0.003574, where the same transcription has 0.003304 from a better
start), and the indirect solve from it runs past its node budget; the search refines the direct
plan on twice the intervals and solves from that (``DIRECT_REFINEMENT`` in
``flexbvp/search/limited.py``). The reference is the independent CasADi direct method
(``benchmarks/bench_limits.py``, case ``p1-tip-deflection-0.02``: Hermite-Simpson on 800, 1600
and 3200 intervals, IPOPT; the cost by Richardson over the two finest), stored in
``tests/data/limits_reference.json``.
"""

from __future__ import annotations

import numpy as np
import pytest
from limit_checks import (
    assert_active_where_the_direct_method_is,
    reference_case,
    solve_paper_deflection_under,
)

from flexbvp.search.limit_records import reached

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def case():
    return reference_case("p1-tip-deflection-0.02")


@pytest.fixture(scope="module")
def solution(case):
    return solve_paper_deflection_under(case)


def test_it_converges_within_the_limit_where_it_binds(case, solution):
    assert solution.success, solution.message
    bound = case["limits"]["tip_deflection"][0]
    ((item, values),) = reached(solution.ocp.items, solution).items()
    assert item.kind == "tip_deflection"
    assert np.max(np.abs(values)) <= bound
    assert np.max(np.abs(values)) >= bound * (1 - 1e-4)  # it binds, within 1e-4 of it
    assert solution.smoothing["reached"] == solution.smoothing["target"]


def test_the_cost_is_the_direct_methods(case, solution):
    # to what the reference vouches for, its own error estimate (5.3e-8, 1.6e-5 relative: its
    # last refinement's change, from 1600 to 3200 intervals, where a touch between nodes
    # leaves the cost converging at order 2), plus the solve's: the barriers' share of the
    # smoothed cost, by which an interior penalty's optimum lies off the limited one (3.9e-6
    # relative at eps = 1e-9, where the plan is 1.4e-6 above the reference)
    allowance = case["cost_error_estimate"] + solution.smoothing["barrier_cost"]
    assert abs(solution.cost["total"] - case["cost"]) <= allowance


def test_it_touches_where_the_direct_method_does(case, solution):
    # the CasADi plan on 3200 intervals: an arc at 0.22-0.34 s, four touches, four arcs
    assert_active_where_the_direct_method_is(solution, case)
