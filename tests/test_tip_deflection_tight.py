"""Problem 1 under a tip-deflection limit whose direct start fails at the asked limit:
``|w_2(L_2)| <= 0.015`` m (the unconstrained optimum deflects 0.0538 m).

The direct plans on 200 and 400 intervals at 0.015 m are optima of their transcriptions only
(costs 0.0045655 and 0.0043374) and the indirect solve from either runs past its node budget;
the search then makes the same direct start at a looser limit, 0.0203 m, and moves the limit
from there to 0.015 m (``flexbvp/search/looser_start.py``). Before, it ended with exit 1.

The reference is the independent CasADi direct method (``benchmarks/bench_limits.py``, case
``p1-tip-deflection-0.015``: Hermite-Simpson on 800, 1600, 3200 and 6400 intervals, IPOPT; the
cost by Richardson over the two finest), stored in ``tests/data/limits_reference.json``.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from limit_checks import reference_case, solve_paper_deflection_under

from flexbvp.ocp.limits import LimitItem
from flexbvp.search.limit_homotopy import START_MARGIN
from flexbvp.search.limit_records import reached
from flexbvp.search.looser_start import LOOSER_PARTS, start_from_looser_limits


def test_the_looser_limits_are_tried_nearest_the_asked_ones_first():
    # the rungs follow from the walk's start widening alone: a limit of size 0.015 that the
    # optimum without limits passes by 0.03881 starts the walk widened by
    # w = 1 + (1 + START_MARGIN) 0.03881 / 0.015, and the rungs are 1 + part (w - 1)
    asked = LimitItem("tip_deflection", 0, -0.015, 0.015, 0.015, np.ones(1))
    tried = []

    class Rung:
        steps = ["a step"]

        def __init__(self, items):
            tried.append(items)

        def start_from_direct(self, free):  # no indirect solve from the direct plan
            return SimpleNamespace(success=False, parameter=None)

    path = SimpleNamespace(
        items=(asked,),
        settings=SimpleNamespace(deadline=None),
        events=None,
        steps=[],
        at_limits=Rung,
    )
    assert start_from_looser_limits(path, None, {asked: 0.03881}) is None
    widening = 1.0 + (1.0 + START_MARGIN) * 0.03881 / 0.015
    expected = [0.015 * (1.0 + part * (widening - 1.0)) for part in LOOSER_PARTS]
    assert [items[0].upper for items in tried] == pytest.approx(expected, rel=1e-12)
    assert [items[0].lower for items in tried] == pytest.approx([-b for b in expected])
    assert expected == sorted(expected)  # nearest the asked limit first
    assert path.steps == ["a step"] * len(LOOSER_PARTS)  # each rung's steps are the path's


@pytest.fixture(scope="module")
def case():
    return reference_case("p1-tip-deflection-0.015")


@pytest.fixture(scope="module")
def solution(case):
    # about 80 s of processor time (the smoothing to eps = 1e-9 is most of it)
    return solve_paper_deflection_under(case)


@pytest.mark.slow
def test_it_converges_within_the_limit_where_it_binds(case, solution):
    assert solution.success, solution.message
    bound = case["limits"]["tip_deflection"][0]
    ((item, values),) = reached(solution.ocp.items, solution).items()
    assert item.kind == "tip_deflection"
    assert np.max(np.abs(values)) <= bound
    assert np.max(np.abs(values)) >= bound * (1 - 1e-4)  # it binds, within 1e-4 of it
    assert solution.smoothing["reached"] == solution.smoothing["target"]
    # reached by the continuation from the looser limit (phase "homotopy", no homotopy asked)
    assert "homotopy" in {step["phase"] for step in solution.stats.steps}


@pytest.mark.slow
def test_the_cost_is_the_direct_methods(case, solution):
    # To what the reference can vouch for, its error estimate (5.6e-7, 1.3e-4 relative: its
    # cost on 3200 intervals is 5.6e-7 above the one on 6400, but 7.8e-7 above the one on
    # 1600 too; the midpoints of the touches between 0.5 and 0.75 s are within 0.5 ms of those
    # on 6400 on 1600 intervals, 1.5 to 2.5 ms later on 3200: the 3200-interval optimum is the
    # outlier), plus the solve's: the barriers' share of the smoothed cost, by which an
    # interior penalty's optimum lies off the limited one
    allowance = case["cost_error_estimate"] + solution.smoothing["barrier_cost"]
    assert abs(solution.cost["total"] - case["cost"]) <= allowance
