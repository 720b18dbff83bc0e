"""``flexbvp example minimum-time``: the paper's arm rest to rest along x = 2 cos(2 s) in least
time under torque bounds, against the independent direct method with free final time.

The reference (tests/data/min_time_reference.json) is the direct method's (CasADi + IPOPT,
Hermite-Simpson on 200, 400 and 800 intervals, tf and the cost by Richardson; the junctions of
the active arcs, where the torque reaches its bound, on the 800-interval mesh refined around
them, with their convergence over the refinements; written by benchmarks/bench_min_time.py).
flexbvp's junctions compared with them are the ones where the torque reaches its bound too
(``start_at_bound``, ``end_at_bound`` of flexbvp.limits.activity), not the ends of its active
intervals (a margin of 1e-3 of the bound, which lies outside them by that margin over the rate
at which the torque leaves its bound). The example's problem must be the reference's own (its
R, torque bounds, range, path and ends): checked first, without solving.
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pytest

from flexbvp.examples import load_example

REFERENCE = Path(__file__).resolve().parent / "data" / "min_time_reference.json"

#: the solve takes minutes to tens of minutes on two shared cores: FLEXBVP_LONG_TESTS=1 runs it
LONG = pytest.mark.skipif(
    os.environ.get("FLEXBVP_LONG_TESTS") != "1",
    reason="a solve of many minutes on two shared cores; FLEXBVP_LONG_TESTS=1 runs it",
)


@pytest.fixture(scope="module")
def reference() -> dict:
    if not REFERENCE.is_file():
        pytest.fail(f"{REFERENCE} is missing: benchmarks/bench_min_time.py writes it")
    return json.loads(REFERENCE.read_text(encoding="utf-8"))


def test_the_example_is_the_reference_case(reference):
    problem = load_example("minimum-time")
    case = reference["case"]
    task, objective = problem.task, problem.objective
    assert objective.kind == "time" and objective.time_weight == case["time_weight"] == 1.0
    assert objective.R == ((case["R"],),)
    assert (objective.R_s if objective.R_s is not None else case["R"]) == case["R_s"]
    assert list(problem.limits.torque) == case["torque"]
    assert list(task.t_final_range) == case["t_final_range"]
    assert list(task.s_dot) == case["s_dot"]
    assert [expression.source for _, expression in task.tip] == case["path"]
    assert task.t_final_free


@pytest.mark.slow
@LONG
def test_minimum_time_agrees_with_the_direct_method(reference):
    from flexbvp import solve
    from flexbvp.limits.activity import limit_activity

    solution = solve(load_example("minimum-time"))
    assert solution.success, solution.message
    tf = reference["t_final"]["value"]
    assert abs(solution.t_final - tf) <= 1e-4 * tf
    assert solution.free_time["bound"] is None
    # the fastest motion without s_dot >= 0 overshoots s = 1 (the direct method has s_dot = 0
    # on a final arc): solved with the limit, and keeping it
    speed = solution.free_time["path_speed"]
    assert speed["limited"] is True and speed["min"] >= -1e-4 * speed["size"]
    # the active arcs: each junction of the direct method's within 1e-4 of tf, both taken
    # where the torque reaches its bound
    arcs = [
        (f"{entry.kind} {entry.number}", interval)
        for entry in limit_activity(solution)
        if entry.kind == "torque"
        for interval in entry.intervals
    ]
    expected = reference["junctions"]["arcs"]
    assert [name for name, _ in arcs] == [arc["limit"] for arc in expected]
    for (_, interval), arc in zip(arcs, expected, strict=True):
        assert abs(interval.start_at_bound - arc["start"]) <= 1e-4 * tf
        assert abs(interval.end_at_bound - arc["end"]) <= 1e-4 * tf
    # at rest at the end: every velocity and elastic coordinate below 1e-6
    end = solution.evaluate(np.array([solution.t_final]))
    for name in ("theta_dot", "phi", "phi_dot", "s_dot"):
        assert np.max(np.abs(end[name])) < 1e-6, name
    assert abs(end["s"][0, 0] - 1.0) < 1e-9
