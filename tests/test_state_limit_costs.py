"""Costs under a state limit: within 1e-4 of the direct method's, the excess the penalties' share.

Under an interior penalty the plan's cost exceeds the limited optimum by about the penalties'
own share of the smoothed cost, which on an arc of a joint rate falls only like ``eps^(1/2)``:
at ``eps = 1e-7`` (the torque limits' end) problem 1 under ``|theta_dot_1| <= 2`` rad/s was
1.3e-4 above the direct method's optimum. Under a state limit the smoothing therefore goes on
to ``EPS_STATE_TARGET`` (docs/solver.md, "Where the smoothing ends").

Reference: ``p1-joint-rate1-2`` in tests/data/limits_reference.json, CasADi + IPOPT on
Hermite-Simpson meshes of 400, 800 and 1600 graded intervals, Richardson over the two finest
(error estimate 1.5e-5 relative: the observed order is 2.5, not Hermite-Simpson's 4), an
independent transcription of the same arm (``python benchmarks/bench_limits.py --cases
p1-joint-rate1-2 --merge --no-flexbvp``).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from flexbvp import load_example, solve
from flexbvp.config.schema import Limits

REFERENCE = Path(__file__).resolve().parent / "data" / "limits_reference.json"


def _reference(name):
    return json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"][name]


def test_a_joint_rate_limit_ends_within_its_penalty_share_of_the_direct_methods_cost():
    from flexbvp.search.limited import STATE_TOLERANCE
    from flexbvp.search.smoothing_end import EPS_STATE_TARGET

    bound = 2.0
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(joint_velocity=(bound, None))
    )
    solution = solve(problem)
    case = _reference("p1-joint-rate1-2")
    assert solution.success, solution.message
    # without resumption the smoothing stalled on meshes coarsened for its steps and was made
    # again to 1e-7; short of a failed value a step keeps the plan's own mesh (docs/solver.md,
    # "Warm start and re-meshing"; benchmarks/results/smoothing_stalls.md)
    assert solution.smoothing["reached"] == EPS_STATE_TARGET
    cost, reference = solution.cost["total"], case["cost"]
    # a state limit's cost to 1e-4 (it was 1.3e-4 above at eps = 1e-7)
    assert cost == pytest.approx(reference, rel=1e-4)
    # the excess is the penalties' share of the smoothed cost (what summary.json reports as
    # barrier_cost), to the reference's own error estimate: it is the smoothing's, not the mesh's
    excess = cost - reference
    allowance = case["cost_error_estimate"]
    assert -allowance <= excess <= solution.smoothing["barrier_cost"] + allowance
    # within the limit to the state tolerance, at the nodes and on the uniform samples
    for points in (solution.evaluate(solution.mesh), solution.samples):
        assert np.max(np.abs(points["theta_dot"][0])) <= bound * (1 + STATE_TOLERANCE)
    # the direct method's optimum is a minimum: no conjugate point (on the solver's 3001 nodes
    # alone the check found one at 0.835 s, none with the intervals halved; jacobi_check)
    assert solution.second_order.minimum, solution.second_order.describe()


def test_a_torque_limit_ends_its_smoothing_where_it_did():
    """The deeper end is for state limits only: under a torque limit the barrier's share is
    1e-7 of the cost already at EPS_TARGET (docs/solver.md), and the plan is unchanged."""
    from flexbvp.search.limited import EPS_TARGET

    problem = load_example("paper-deflection-torque-limited")
    solution = solve(problem)
    assert solution.success, solution.message
    assert solution.smoothing["reached"] == EPS_TARGET
    assert solution.smoothing["barrier_cost"] < 1e-6 * solution.cost["total"]


def test_a_torque_bound_and_a_joint_rate_limit_together_converge_to_the_direct_optimum():
    """Two kinds of limit on one motion: ``|tau_1| <= 45`` N m (unconstrained peak 70.16) with
    arcs next to those of ``|theta_dot_2| <= 4`` rad/s. Each alone converged; together the
    smoothing stalled at ``eps = 4.97e-7`` (every smaller step failed: singular collocation
    Jacobians, non-finite Newton iterates), both to 1e-9 and made again to 1e-7, and the search
    ended with exit 1. A walk resumed from the stalled plan got past it (SMOOTHING_RESUMES;
    docs/solver.md, "Where the smoothing ends") but stalled again short of 1e-9 and ended at
    1e-7: its steps kept returning to a value that had failed, each time on a mesh coarsened
    for it, where the plan's own mesh converges. Short of a failed
    value every step now starts on the own mesh while it is small ("Warm start and
    re-meshing"; benchmarks/results/smoothing_stalls.md), and with its one resumption the
    smoothing reaches its state target.

    Reference: ``p1-torque1-45-rate2-4`` in tests/data/limits_reference.json, CasADi + IPOPT
    on 400, 800 and 1600 graded Hermite-Simpson intervals, Richardson over the two finest
    (``python benchmarks/bench_limits.py --cases p1-torque1-45-rate2-4 --merge --no-flexbvp``).
    """
    from flexbvp.search.limited import STATE_TOLERANCE
    from flexbvp.search.smoothing_end import EPS_STATE_TARGET

    torque, rate = 45.0, 4.0
    problem = dataclasses.replace(
        load_example("paper-deflection"),
        limits=Limits(torque=(torque, None), joint_velocity=(None, rate)),
    )
    solution = solve(problem)
    case = _reference("p1-torque1-45-rate2-4")
    assert solution.success, solution.message
    assert solution.smoothing["reached"] == EPS_STATE_TARGET
    cost, reference = solution.cost["total"], case["cost"]
    # the excess is the penalties' share, to the reference's own error (as above)
    excess = cost - reference
    allowance = max(case["cost_error_estimate"], 1e-9 * reference)
    assert -allowance <= excess <= solution.smoothing["barrier_cost"] + allowance
    # the interior penalty's gap at eps = 1e-9 (benchmarks/results/smoothing_end.md: about
    # 1e-5 on every state limit there, ten times that at 1e-7)
    assert cost == pytest.approx(reference, rel=2e-5)
    # the torque within its bound to round-off at every node, the rate within the state
    # tolerance at the nodes and on the uniform samples
    nodes = solution.evaluate(solution.mesh)
    assert np.max(np.abs(nodes["tau"][0])) <= torque * (1 + 1e-9)
    for points in (nodes, solution.samples):
        assert np.max(np.abs(points["theta_dot"][1])) <= rate * (1 + STATE_TOLERANCE)
