"""A smoothing whose walk stalls is resumed from the plan it stalled at
(flexbvp.solvers.smoothing.smooth_out, ``SmoothingSchedule.resumes``).

The family is Bryson & Ho's state-constrained problem (closed form: ``tests/limit_problems.py``),
made to fail below a given ``eps`` until the smoothing announces a resumption. That stands in
for what the planner meets under a state limit: a walk whose every step past some ``eps``
fails, where a new walk from the same plan, its step factor back at the first step's and
without the old secant, gets through (docs/solver.md, "Where the smoothing ends").
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from limit_problems import bryson_denham, bryson_denham_cost, bryson_denham_guess
from numpy.testing import assert_allclose

from flexbvp.events import Note
from flexbvp.solvers.settings import ContinuationSettings
from flexbvp.solvers.smoothing import SmoothingSchedule, smooth_out

LIMIT = 0.1  # a boundary arc on [3 l, 1 - 3 l]
START, TARGET = 1e-2, 1e-6
#: Below this eps the family fails (until it is let through): the walk stalls just above it.
WALL = 3e-4


class _Walled:
    """``eps -> BVP`` of Bryson & Ho's problem that fails below :data:`WALL` until
    ``through`` (its right-hand side NaN there: no solve converges). ``sink`` is the
    smoothing's event sink: ``open_on_resume`` lets the family through from the first
    resumption on."""

    def __init__(self, open_on_resume: bool):
        self.open_on_resume = open_on_resume
        self.through = False
        self.notes: list[str] = []

    def __call__(self, eps: float):
        bvp = bryson_denham(LIMIT, eps)
        if eps >= WALL or self.through:
            return bvp

        def blocked(t, y):
            return np.full_like(np.asarray(y, dtype=float), np.nan)

        return dataclasses.replace(bvp, fun=blocked)

    def sink(self, event) -> None:
        if isinstance(event, Note):
            self.notes.append(event.message)
            if self.open_on_resume and "resumed" in event.message:
                self.through = True


def _smooth(family: _Walled, resumes: int):
    t, y = bryson_denham_guess(LIMIT)
    settings = ContinuationSettings(method="collocation", tol=1e-8)
    schedule = SmoothingSchedule(START, TARGET, resumes=resumes)
    return smooth_out(family, schedule, t, y, settings, events=family.sink)


def _cost(result) -> float:
    t = np.linspace(0.0, 1.0, 200001)
    return float(0.5 * np.trapezoid(result.solution.sol(t)[3] ** 2, t))


def test_without_resumptions_the_walk_stops_at_the_wall():
    family = _Walled(open_on_resume=True)
    result = _smooth(family, resumes=0)
    assert not result.success
    assert WALL <= result.reached < START
    assert family.notes == []  # nothing resumed
    # the deepest eps tried is a failed step's below the wall, not the reached one: what
    # smoothed_to_target reads to decide whether a looser target is worth a second smoothing
    failed = [step.p for step in result.continuation.steps if not step.success]
    assert result.deepest == min(failed) < WALL <= result.reached


def test_a_stalled_walk_resumed_from_its_plan_reaches_the_target_and_the_closed_form():
    family = _Walled(open_on_resume=True)
    result = _smooth(family, resumes=1)
    assert result.success, result.message
    assert result.reached == TARGET
    assert len(family.notes) == 1
    stalled = float(family.notes[0].split("eps = ")[1].split(";")[0])
    assert WALL <= stalled < START
    # the record holds both walks and the polish: the failed steps below the wall among them
    steps = result.continuation.steps
    assert any(step.p < WALL and not step.success for step in steps)
    assert min(step.p for step in steps) == TARGET == result.deepest
    # the resumed plan is the penalised extremal at the target: within the closed form's
    # 1e-4 that the plain smoothing to 1e-6 reaches (test_state_constraints.py measures
    # 2e-5 at eps = 1e-6 from the same start)
    expected = bryson_denham_cost(LIMIT)
    assert _cost(result) >= expected * (1 - 1e-9)
    assert_allclose(_cost(result), expected, rtol=1e-3)
    plain = smooth_out(
        lambda eps: bryson_denham(LIMIT, eps),
        SmoothingSchedule(START, TARGET),
        *bryson_denham_guess(LIMIT),
        ContinuationSettings(method="collocation", tol=1e-8),
    )
    assert_allclose(_cost(result), _cost(plain), rtol=1e-7)


@pytest.mark.parametrize("resumes", [1, 3])
def test_a_resumption_that_gets_no_further_is_tried_once_and_the_stall_is_reported(resumes):
    family = _Walled(open_on_resume=False)  # the wall stays
    result = _smooth(family, resumes=resumes)
    assert not result.success
    assert WALL <= result.reached < START
    # a resumption that ends where it began is not tried again
    assert len(family.notes) == 1
    # the plan is the first walk's, at the eps it stalled at
    stalled = float(family.notes[0].split("eps = ")[1].split(";")[0])
    assert result.reached == pytest.approx(stalled, rel=1e-3)


@pytest.mark.parametrize("resumes", [-1, 1.5, True])
def test_the_number_of_resumptions_is_a_whole_number(resumes):
    with pytest.raises(ValueError, match="resumes"):
        SmoothingSchedule(START, TARGET, resumes=resumes)
