"""The search's least-peak plan tries the interior point's filter line search first and the l1
merit's where the filter converges at no cost share
(flexbvp.search.least_violation.PEAK_LINE_SEARCHES; docs/solver.md, "Two line searches").

The case where the order matters is problem 1 under |tau_2| <= 0.05 N m, below the elbow
torque's edge: from the direct optimum at 0.25 N m on 200 uniform trapezoidal intervals the
merit's line search does not converge at every cost share (at none in 1500 iterations in
benchmarks/results/joint2_edge.md, last table; on another machine at the first only, the next
not in 300), while the filter's converges at every share.
The least peak there is local: CasADi + IPOPT on the same trapezoidal NLP from the same start
finds 0.208058 N m at the last share and 0.183214 N m at the first (the same table), and
0.1787 N m at best over three starts.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import flexbvp.search.least_violation as least_violation
from flexbvp import load_example
from flexbvp.config.schema import Limits
from flexbvp.direct import solve_direct, start_point, uniform_mesh
from flexbvp.planner import build

#: IPOPT's least peak of the same NLP from the same start at the last cost share (module
#: docstring), and the least any method found on it.
IPOPT_FROM_THIS_START = 0.208058
LEAST_FOUND = 0.1787


def _planning(limits: Limits):
    return build(dataclasses.replace(load_example("paper-deflection"), limits=limits))


@pytest.fixture(scope="module")
def elbow_case():
    """Problem 1 under |tau_2| <= 0.05 N m on 200 intervals, from the direct optimum at
    0.25 N m (the study's start of the module docstring)."""
    planning = _planning(Limits(torque=(None, 0.05)))
    ocp = planning.ocp
    t = uniform_mesh(ocp.t_final, 200)
    free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
    within = _planning(Limits(torque=(None, 0.25))).ocp
    start = solve_direct(within, t, free.x, free.u, limits=within.items)
    assert free.success and start.success, (free.message, start.message)
    return ocp, t, start.x, start.u


def _never_stopped(message: str) -> None:
    """A deadline watch that never stops the solve."""


def test_below_the_elbow_edge_the_least_peak_plan_is_found_where_the_merit_alone_fails(
    elbow_case,
):
    ocp, t, x, u = elbow_case
    plan, failure = least_violation.least_peak_plan(ocp, ocp.items, t, x, u, _never_stopped)
    assert plan is not None, failure
    _, _, _, relaxation, peak = plan
    assert peak.success, peak.message  # every cost share converged
    (item,) = ocp.items
    torque = peak.limit_values()[item]
    least = float(np.max(np.abs(torque)))
    # a plan keeps it at every node: the relaxed bound lies just beyond it, on both sides
    assert {side.side for side in relaxation.left} == {"lower", "upper"}
    for side in relaxation.left:
        assert abs(side.found) <= least * (1 + 1e-12)
    # well below the asked bound's 0.05 N m cannot be: above the least any method found; and
    # within 2 % of IPOPT's local least peak from the same start on the same NLP
    assert LEAST_FOUND <= least <= 1.02 * IPOPT_FROM_THIS_START


class _FailingWith:
    """``solve_least_peak`` stopped after one iteration for the line searches named: that
    solve then converges at no cost share."""

    def __init__(self, solve_least_peak, failing):
        self.solve_least_peak, self.failing, self.asked = solve_least_peak, failing, []

    def __call__(self, *args, **kwargs):
        self.asked.append(kwargs["line_search"])
        if kwargs["line_search"] in self.failing:
            kwargs = {**kwargs, "max_iterations": 1}
        return self.solve_least_peak(*args, **kwargs)


@pytest.fixture(scope="module")
def joint_rate_case():
    """Problem 1 under |theta_dot_i| <= 0.01 rad/s (no motion follows the path:
    tests/test_limits_infeasible.py) on 100 intervals, from the unconstrained direct optimum."""
    planning = _planning(Limits(joint_velocity=(0.01, 0.01)))
    ocp = planning.ocp
    t = uniform_mesh(ocp.t_final, 100)
    free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
    assert free.success, free.message
    return ocp, t, free.x, free.u


def test_where_the_filter_converges_at_no_share_the_merit_gives_the_plan(
    joint_rate_case, monkeypatch
):
    ocp, t, x, u = joint_rate_case
    failing = _FailingWith(least_violation.solve_least_peak, {"filter"})
    monkeypatch.setattr(least_violation, "solve_least_peak", failing)
    plan, failure = least_violation.least_peak_plan(ocp, ocp.items, t, x, u, _never_stopped)
    assert failing.asked == ["filter", "merit"]
    assert plan is not None, failure
    peak = plan[4]
    assert peak.cost_share is not None
    # joint 1's least rate, above the closed form (2 - 4 * 0.01) / 6 of the module named above
    joint_1 = next(item for item in ocp.items if item.index == 0)
    least = float(np.max(np.abs(peak.limit_values()[joint_1])))
    assert (2.0 - 0.04) / 6.0 <= least <= 1.01 * (2.0 - 0.04) / 6.0


def test_where_the_filter_converges_the_merit_is_not_run(joint_rate_case, monkeypatch):
    ocp, t, x, u = joint_rate_case
    watching = _FailingWith(least_violation.solve_least_peak, set())
    monkeypatch.setattr(least_violation, "solve_least_peak", watching)
    plan, failure = least_violation.least_peak_plan(ocp, ocp.items, t, x, u, _never_stopped)
    assert plan is not None, failure
    assert watching.asked == ["filter"]


def test_where_both_line_searches_fail_the_message_says_what_each_did(joint_rate_case, monkeypatch):
    ocp, t, x, u = joint_rate_case
    failing = _FailingWith(least_violation.solve_least_peak, {"filter", "merit"})
    monkeypatch.setattr(least_violation, "solve_least_peak", failing)
    plan, failure = least_violation.least_peak_plan(ocp, ocp.items, t, x, u, _never_stopped)
    assert plan is None
    assert failure.startswith("the least-peak direct method: with the filter line search at ")
    assert "; with the merit line search at cost share 0.01: no convergence in 1 iterations" in (
        failure
    )
