"""Where the smoothing of a search on a tip path in s ends (flexbvp.search.smoothing_end,
flexbvp.search.timing_law): ``EPS_STATE_TARGET`` under a state limit (``s_dot >= 0`` is one),
redone to ``EPS_TARGET`` where the deeper target is not reached; ``EPS_TARGET`` under control
and torque limits alone.

The long test: ``flexbvp example minimum-time`` (its ``s_dot >= 0`` binds on a final arc)
against the independent direct method with free final time (tests/data/min_time_reference.json,
CasADi + IPOPT, Hermite-Simpson, Richardson over 200, 400, 800 intervals, written by
benchmarks/bench_min_time.py): ``t_final`` and the cost within twice the reference's own error
estimate. With the smoothing ended at ``EPS_TARGET`` they were 1.25e-5 s and 6.1e-7 above it
(estimates 2.9e-6 s and 5.7e-8; benchmarks/results/min_time_smoothing.md)."""

from __future__ import annotations

import json
import os
from pathlib import Path
from types import SimpleNamespace

import pytest

from flexbvp.search import smoothing_end, timing_law
from flexbvp.search.smoothing_end import EPS_STATE_TARGET, EPS_TARGET

REFERENCE = Path(__file__).resolve().parent / "data" / "min_time_reference.json"
LONG = pytest.mark.skipif(
    os.environ.get("FLEXBVP_LONG_TESTS") != "1",
    reason="a solve of several minutes on two shared cores; FLEXBVP_LONG_TESTS=1 runs it",
)


def limited(state: bool):
    """What the target is chosen from: a LimitedProblem's state items."""
    return SimpleNamespace(state_items=("s_dot >= 0",) if state else ())


def test_a_state_limit_smooths_deeper_than_a_torque_limit():
    assert EPS_STATE_TARGET < EPS_TARGET
    assert smoothing_end.smoothing_target(limited(True)) == EPS_STATE_TARGET
    assert smoothing_end.smoothing_target(limited(False)) == EPS_TARGET


def test_a_deeper_target_not_reached_is_smoothed_again_to_the_usual_one():
    asked, notes = [], []

    def smooth(target):
        asked.append(target)
        # the first smoothing's steps went below EPS_TARGET before it stalled
        deepest = EPS_STATE_TARGET * 10
        return f"to {target:g}", ("stalled" if target == EPS_STATE_TARGET else None), deepest

    assert smoothing_end.smoothed_to_target(limited(True), smooth, notes.append) == "to 1e-07"
    assert asked == [EPS_STATE_TARGET, EPS_TARGET]
    assert len(notes) == 1 and "stalled" in notes[0].text and "1e-07" in notes[0].text


def test_a_smoothing_that_reaches_its_target_is_kept():
    asked = []

    def smooth(target):
        asked.append(target)
        return target, None, target

    assert smoothing_end.smoothed_to_target(limited(True), smooth) == EPS_STATE_TARGET
    # under a torque limit alone the usual target, and no second try even where it stops short
    stalled = smoothing_end.smoothed_to_target(limited(False), lambda t: (t, "stalled", 1e-6))
    assert stalled == EPS_TARGET
    assert asked == [EPS_STATE_TARGET]


def test_a_smoothing_stalled_above_the_usual_target_is_not_made_again():
    # every step tried an eps above EPS_TARGET: with that target the step rule would take the
    # same steps (it sees the target only in a step that reaches it) and stall at the same eps
    asked, notes = [], []

    def smooth(target):
        asked.append(target)
        return f"to {target:g}", "stalled at eps = 4.97e-07", 2.192e-07

    first = smoothing_end.smoothed_to_target(limited(True), smooth, notes.append)
    assert first == f"to {EPS_STATE_TARGET:g}"
    assert asked == [EPS_STATE_TARGET]
    assert len(notes) == 1 and "not made again" in notes[0].text


def test_where_the_steps_tried_are_not_known_the_smoothing_is_made_again():
    asked = []

    def smooth(target):
        asked.append(target)
        return target, ("stalled" if target == EPS_STATE_TARGET else None), None

    assert smoothing_end.smoothed_to_target(limited(True), smooth) == EPS_TARGET
    assert asked == [EPS_STATE_TARGET, EPS_TARGET]


def _searched(phases, tried=(1e-2, 1e-8)):
    """A searched path's record: its phases, and its smoothing's steps at the eps ``tried``."""
    steps = [{"phase": "smoothing", "fields": {"eps": eps}} for eps in tried]
    return SimpleNamespace(free_time={"phases": phases}, stats=SimpleNamespace(steps=steps))


@pytest.mark.parametrize(
    ("state", "failed_phase", "targets", "deepest"),
    [
        (True, None, [EPS_STATE_TARGET], 1e-9),
        (True, "smoothing", [EPS_STATE_TARGET, EPS_TARGET], 1e-8),
        (True, "polish", [EPS_STATE_TARGET, EPS_TARGET], 1e-9),
        # a failure before the smoothing is not mended by a shallower target
        (True, "release", [EPS_STATE_TARGET], None),
        # every step above EPS_TARGET: made again, the smoothing would take the same steps
        (True, "smoothing", [EPS_STATE_TARGET], 4.97e-7),
        (False, None, [EPS_TARGET], 1e-7),
    ],
)
def test_the_timing_law_search_ends_its_smoothing_by_its_limits(
    monkeypatch, state, failed_phase, targets, deepest
):
    asked = []

    def search_to(planning, items, options, events, began, direct, target):
        asked.append(target)
        names = ("fixed", "walk", "release", "smoothing", "polish")
        return _searched(
            [
                {"name": name, "success": name != failed_phase or target == EPS_TARGET,
                 "message": "stopped"}
                for name in names
            ],
            tried=() if deepest is None else (1e-2, deepest),
        )  # fmt: skip

    monkeypatch.setattr(timing_law, "_search_to", search_to)
    planning = SimpleNamespace(ocp=SimpleNamespace(at=lambda items: limited(state)))
    timing_law._search(planning, ("an item",), None, None, 0.0)
    assert asked == targets


def test_without_limits_there_is_nothing_to_smooth(monkeypatch):
    asked = []
    monkeypatch.setattr(
        timing_law, "_search_to", lambda *args: asked.append(args[-1]) or _searched([])
    )
    timing_law._search(SimpleNamespace(), (), None, None, 0.0)
    assert asked == [None]


@pytest.mark.slow
@LONG
def test_minimum_time_agrees_with_the_direct_method_within_its_error_estimate():
    from flexbvp import solve
    from flexbvp.examples import load_example

    reference = json.loads(REFERENCE.read_text(encoding="utf-8"))
    solution = solve(load_example("minimum-time"))
    assert solution.success, solution.message
    assert solution.free_time["path_speed"]["limited"] is True  # a state limit among them
    assert solution.smoothing["reached"] == EPS_STATE_TARGET
    for value, entry in ((solution.t_final, "t_final"), (solution.cost["total"], "cost")):
        expected, error = reference[entry]["value"], reference[entry]["error"]
        assert abs(value - expected) <= 2 * error, entry
