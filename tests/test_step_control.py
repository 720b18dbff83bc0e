"""flexbvp.solvers.step_control: the step rule on its own, with no solver.

Every expected value is worked out by hand from the rule in the module docstring (factors 10,
10^1.5, square roots, ...), not taken from a run.
"""

import math

import numpy as np
import pytest

from flexbvp.solvers.base import BVP, BVPSolution
from flexbvp.solvers.continuation import ContinuationSettings, continuation
from flexbvp.solvers.step_control import (
    INTERMEDIATE_TOL,
    NODE_BUDGET_FLOOR,
    StepController,
    StepPolicy,
    Trial,
)

TOL = 1e-6


def begin(start=1.0, target=1e-6, schedule="auto", **policy):
    return StepController.begin(StepPolicy(**policy), start, target, TOL, schedule)


def test_first_trial_is_the_initial_factor_towards_the_target():
    controller = begin()
    trial = controller.next_trial()
    assert trial == Trial(
        p=0.1, factor=pytest.approx(10.0), log_step=math.log(10.0), tol=1e-3, tol_from=1e-3
    )
    assert not controller.done and controller.current == 1.0
    # upwards as well
    up = begin(start=1e-3, target=2.0).next_trial()
    assert up.p == 1e-2 and up.factor == pytest.approx(10.0)


def test_easy_successes_grow_the_factor_up_to_max_factor():
    controller = begin(target=1e-12)
    factors = []
    for _ in range(4):
        trial = controller.next_trial()
        factors.append(trial.factor)
        controller = controller.accept(trial, easy=True)
    # 10, 10^1.5, 10^2.25 capped at 100, 100
    assert factors == pytest.approx([10.0, 10**1.5, 100.0, 100.0], rel=1e-12)
    assert controller.current == pytest.approx(1e-1 / 10**1.5 / 1e4, rel=1e-11)


def test_a_hard_success_keeps_the_factor():
    controller = begin()
    trial = controller.next_trial()
    controller = controller.accept(trial, easy=False)
    assert controller.next_trial().factor == pytest.approx(10.0)
    assert controller.next_trial().p == pytest.approx(1e-2)


def test_failure_takes_the_square_root_and_the_next_success_holds_it():
    controller = begin()
    failed = controller.next_trial()
    controller = controller.reject(failed)
    assert controller.recovering and controller.current == 1.0
    retry = controller.next_trial()
    assert retry.factor == pytest.approx(math.sqrt(10.0)) and retry.p == pytest.approx(10**-0.5)
    # easy, but the first success after a failure keeps its factor ...
    controller = controller.accept(retry, easy=True)
    assert not controller.recovering
    held = controller.next_trial()
    assert held.factor == pytest.approx(math.sqrt(10.0))
    # ... and the one after it grows again
    controller = controller.accept(held, easy=True)
    assert controller.next_trial().factor == pytest.approx(10**0.75)
    # without hold_after_failure an easy success after a failure grows at once
    controller = begin(hold_after_failure=False)
    controller = controller.reject(controller.next_trial())
    controller = controller.accept(controller.next_trial(), easy=True)
    assert controller.next_trial().factor == pytest.approx(10**0.75)


def test_the_controller_is_a_value_and_outcomes_can_be_replayed():
    controller = begin()
    trial = controller.next_trial()
    after = controller.accept(trial, easy=True)
    # the controller asked is left as it was: the same trial again, the other outcome
    assert controller.next_trial() == trial and controller.current == 1.0
    assert after.current == 0.1
    assert controller.reject(trial).next_trial().factor == pytest.approx(math.sqrt(10.0))
    with pytest.raises(AttributeError):
        controller.current = 2.0


def test_the_last_step_lands_on_the_target_at_tol():
    controller = begin(target=5e-2)
    first = controller.next_trial()
    controller = controller.accept(first, easy=True)  # factor 10^1.5 next, 2 left
    last = controller.next_trial()
    assert last.p == 5e-2 and last.factor == pytest.approx(2.0)
    # the target is solved to tol, from a solution solved to the loose tolerance
    assert (last.tol, last.tol_from) == (TOL, INTERMEDIATE_TOL)
    controller = controller.accept(last, easy=True)
    assert controller.done and controller.current == 5e-2
    with pytest.raises(RuntimeError, match="reached its target"):
        controller.next_trial()


def test_stall_and_last_chance():
    controller = begin(target=0.99)
    # 1 -> 0.99 is a factor 1.0101: its square root is below 1.02, so it is a last chance
    trial = controller.next_trial()
    assert trial.p == 0.99
    assert controller.is_last_chance(trial)
    rejected = controller.reject(trial)
    assert rejected.stalled and rejected.next_factor == pytest.approx(math.sqrt(1 / 0.99))
    # a factor 10 is not
    wide = begin()
    assert not wide.is_last_chance(wide.next_trial())
    assert not wide.reject(wide.next_trial()).stalled


def test_a_listed_schedule_tries_each_value_directly():
    controller = begin(schedule=[1.0, 0.5, 1e-3])
    assert controller.waypoints == (0.5, 1e-3, 1e-6) and not controller.adaptive
    trial = controller.next_trial()
    assert trial.p == 0.5 and trial.factor == pytest.approx(2.0)
    controller = controller.accept(trial, easy=True)
    # the next value in one step, however easy the last one was
    trial = controller.next_trial()
    assert trial.p == 1e-3 and trial.factor == pytest.approx(500.0)
    # a failure is subdivided by the rule, never past the listed value
    controller = controller.reject(trial)
    trial = controller.next_trial()
    assert trial.factor == pytest.approx(math.sqrt(500.0))
    assert trial.p == pytest.approx(0.5 / math.sqrt(500.0))
    controller = controller.accept(trial, easy=True)  # held after the failure
    trial = controller.next_trial()
    assert trial.p == 1e-3  # the rest, sqrt(500), lands on it exactly
    controller = controller.accept(trial, easy=True)
    assert controller.waypoints == (1e-6,)
    assert controller.next_trial().factor == pytest.approx(1000.0)


def test_schedule_off_has_nothing_to_step():
    controller = begin(schedule="off")
    assert controller.done and controller.current == 1e-6
    assert controller.tol_at(controller.current) == TOL


def test_policy_rules():
    policy = StepPolicy()
    assert policy.loose_tol(1e-6) == INTERMEDIATE_TOL
    assert policy.loose_tol(1e-2) == 1e-2  # a looser tol throughout
    assert StepPolicy(intermediate_tol=1e-5).loose_tol(1e-8) == 1e-5
    assert policy.is_easy(3, 200, 100) and not policy.is_easy(4, 10, 100)
    assert not policy.is_easy(1, 201, 100)
    # node budget: 5 m, at least 600, at most max_nodes; times (1e-3 / 1e-6)^(1/4) = 5.62 on the
    # step that also tightens the tolerance
    assert policy.node_budget(11, 1e-3, 1e-3, 100000) == NODE_BUDGET_FLOOR
    assert policy.node_budget(1001, 1e-3, 1e-3, 100000) == 5005
    assert policy.node_budget(1001, 1e-3, 1e-6, 100000) == math.ceil(5005 * 1000**0.25)
    assert policy.node_budget(1001, 1e-3, 1e-6, 20000) == 20000
    # a looser step tolerance never lowers the budget below 5 m
    assert policy.node_budget(1001, 1e-6, 1e-3, 100000) == 5005


@pytest.mark.parametrize(
    ("fields", "match"),
    [
        ({"min_factor": 1.0}, r"^`min_factor` must be a finite number > 1, got 1\.0\.$"),
        ({"min_factor": math.nan}, r"^`min_factor` must be a finite number > 1, got nan\.$"),
        ({"initial_factor": 0.5}, r"^`initial_factor` must be a finite number > 1, got 0\.5\.$"),
        ({"max_factor": 5.0}, r"^`max_factor` must be a finite number >= 10, got 5\.0\.$"),
        ({"shrink_power": 1.0}, r"^`shrink_power` must lie in \(0, 1\), got 1\.0\.$"),
        ({"max_steps": 0}, r"^`max_steps` must be a positive integer, got 0\.$"),
        ({"max_steps": True}, r"^`max_steps` must be a positive integer, got True\.$"),
        ({"intermediate_tol": 0.0}, r"^`intermediate_tol` must be a finite number > 0 or None"),
        ({"growth_power": "2"}, r"^`growth_power` must be a number, got '2'\.$"),
    ],
)
def test_policy_validation(fields, match):
    with pytest.raises(ValueError, match=match):
        StepPolicy(**fields)


def test_policy_accepts_numpy_integers():
    assert StepPolicy(max_steps=np.int64(5)).max_steps == 5


# --- the driver follows the controller ---------------------------------------------------------


class Tag:
    def __init__(self, p):
        self.p = p

    def __call__(self, t, y):
        return np.zeros_like(y)


def family(p):
    return BVP(fun=Tag(p), bc=lambda ya, yb: ya, a=0.0, b=1.0, n=1)


def converges_up_to(limit):
    """A method that converges iff the step from its last success is at most ``limit``."""
    last = []

    def method(bvp, t, y, *, tol, max_nodes):
        p = bvp.fun.p
        ok = not last or max(p / last[-1], last[-1] / p) <= limit * (1 + 1e-12)
        if ok:
            last.append(p)
        return BVPSolution(
            ok, 0 if ok else 1, "ok" if ok else "too far", t, y, None, "fake", 1, t.size
        )

    return method


def test_the_driver_solves_exactly_what_the_controller_proposes():
    # replay the rule by hand, with the outcome "converges iff the factor is at most 4"
    policy = StepPolicy(initial_factor=3.0, growth_power=2.0, max_factor=50.0)
    controller = StepController.begin(policy, 1.0, 1e-5, TOL)
    expected = [1.0]
    while not controller.done:
        trial = controller.next_trial()
        expected.append(trial.p)
        if trial.factor <= 4.0 * (1 + 1e-12):
            controller = controller.accept(trial, easy=True)  # one iteration, same nodes
        else:
            controller = controller.reject(trial)
    t, y = np.linspace(0.0, 1.0, 11), np.ones((1, 11))
    settings = ContinuationSettings(method=converges_up_to(4.0), policy=policy)
    res = continuation(family, 1.0, 1e-5, t, y, settings)
    assert res.success
    assert [s.p for s in res.steps] == expected
    # 3 (ok), 9 (fails), 3 (held), 9 fails, 3, ...: never more than 4 once 9 has failed
    assert [round(s.factor, 6) for s in res.steps[1:4]] == [3.0, 9.0, 3.0]
