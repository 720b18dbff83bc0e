"""Checks of a flexbvp plan under limits against the direct method's reference.

The references are cases of tests/data/limits_reference.json (CasADi + IPOPT, Hermite-Simpson on
graded meshes, written by benchmarks/bench_limits.py): per limit on the finest mesh, the active
arcs with their junction estimates, and that mesh's largest step (``junction_step``).
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
from flexbvp.limits.activity import limit_activity

REFERENCE = Path(__file__).parent / "data" / "limits_reference.json"


def reference_case(name: str) -> dict:
    """The reference ``name`` of tests/data/limits_reference.json."""
    return json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"][name]


def solve_paper_deflection_under(case: dict):
    """Problem 1 (``paper-deflection``) solved by default under ``case``'s tip-deflection
    limit."""
    limits = Limits(tip_deflection=tuple(case["limits"]["tip_deflection"]))
    return solve(dataclasses.replace(load_example("paper-deflection"), limits=limits))


def assert_active_where_the_direct_method_is(solution, case) -> None:
    """``solution``'s one limit is active where the direct method's finest plan of ``case`` is:
    as many active intervals as the plan has arcs, each of flexbvp's (an arc, or a touch, which
    reaches the bound at its time) reaching the bound within that mesh's largest step of the
    direct method's arc. A touch of a state limit of order two falls between the direct mesh's
    nodes, where the direct plan has it on one or two points: its resolution is that step."""
    (limit,) = case["limits_finest"]
    (activity,) = limit_activity(solution)
    step = case["junction_step"]
    assert len(activity.intervals) == len(limit["arcs"]), (activity.intervals, limit["arcs"])
    for interval, direct in zip(activity.intervals, limit["arcs"], strict=True):
        assert direct["start"] - step <= interval.start_at_bound <= direct["end"] + step
        assert direct["start"] - step <= interval.end_at_bound <= direct["end"] + step
