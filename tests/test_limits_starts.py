"""A problem with limits is reached only by the limited search (flexbvp.search.limited), whatever
start it is given: a guess is a guess at the problem without limits, solve_by_homotopy to it is
refused (solver.homotopy on limits.* is the limited search's own), a planning must be the limited
one's; a sweep's neighbour start goes through the same search."""

from __future__ import annotations

import copy
import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
from flexbvp.exceptions import ConfigError
from flexbvp.planner import build
from flexbvp.report import write_output
from flexbvp.saved_solution import load_solution
from flexbvp.search.homotopy import solve_by_homotopy
from flexbvp.search.least_violation import ElasticOutcome

#: The direct method's optimum under |tau_1| <= 56.13 N m (benchmarks/bench_limits.py).
REFERENCE = Path(__file__).parent / "data" / "limits_reference.json"
CASE = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]["p1-torque-0.8"]


@pytest.fixture(scope="module")
def limited_problem():
    bound = CASE["limits"]["torque"][0]
    problem = load_example("paper-deflection")
    return dataclasses.replace(problem, limits=Limits(torque=(bound, None)))


def test_a_homotopy_to_a_problem_with_limits_is_refused(limited_problem):
    with pytest.raises(ConfigError, match="limits"):
        solve_by_homotopy(limited_problem, {"robot.payload.mass": 0.0})


def test_a_planning_without_the_limits_is_refused(limited_problem):
    free = dataclasses.replace(limited_problem, limits=Limits())
    with pytest.raises(ConfigError, match="planning"):
        solve(limited_problem, planning=build(free))


def test_a_guess_still_ends_on_the_constrained_optimum(limited_problem, paper_deflection):
    # the neighbour-like start: the unconstrained optimum itself as the guess
    guess = (paper_deflection.mesh, paper_deflection.y_mesh)
    solution = solve(limited_problem, guess=guess)
    assert solution.success, solution.message
    assert solution.smoothing["reached"] == solution.smoothing["target"]
    assert np.max(np.abs(solution.samples["tau"][0])) <= CASE["limits"]["torque"][0]
    assert solution.cost["total"] == pytest.approx(CASE["cost"], rel=1e-5)


# ------------------------------------------------------------------ the smoothing's record


def _rebuilt(problem, solution):
    """``solution`` with the control law built again from its smoothing record only."""
    record = solution.smoothing
    eps = record["reached"] if record["reached"] is not None else record["start"]
    ocp = build(problem).ocp
    solved = record["solved_limits"]
    items = tuple(
        dataclasses.replace(
            item,
            lower=-np.inf if solved[item.label][0] is None else solved[item.label][0],
            upper=np.inf if solved[item.label][1] is None else solved[item.label][1],
        )
        for item in ocp.items
    )
    again = copy.copy(solution)
    again.ocp = ocp.at(eps=eps, cost_scale=record["cost_scale"], items=items)
    return again


def test_the_record_rebuilds_the_solved_control_law(limited_problem):
    solution = solve(limited_problem)
    assert solution.success, solution.message
    again = _rebuilt(limited_problem, solution)
    t = np.linspace(0.0, solution.t_final, 2001)
    peak = np.max(np.abs(solution.evaluate(t)["tau"][0]))
    # the limit binds: the peak is the bound (56.13 N m) to a part in 1e4
    assert peak == pytest.approx(CASE["limits"]["torque"][0], rel=1e-4)
    np.testing.assert_allclose(again.evaluate(t)["tau"], solution.evaluate(t)["tau"], rtol=1e-12)


def test_a_move_stopped_short_records_the_widened_limits(limited_problem, monkeypatch, tmp_path):
    from flexbvp.search import limited

    real = limited.continuation
    monkeypatch.setattr(limited, "START", "walk")  # the walk in the limits is what stops short

    def short(family, start, end, t, y, settings, events=None):
        stopped = dataclasses.replace(settings, max_work=1)
        return real(family, start, end, t, y, stopped, events=events)

    monkeypatch.setattr(limited, "continuation", short)
    # and no least-violating plan to take its place (tests/test_least_violation.py)
    monkeypatch.setattr(
        limited, "elastic_plan", lambda *args: ElasticOutcome(None, None, "not sought")
    )
    solution = solve(limited_problem)
    assert not solution.success and "could not be moved" in solution.message
    lower, upper = solution.smoothing["solved_limits"]["limits.torque.0"]
    assert upper > CASE["limits"]["torque"][0] and lower == -upper  # wider than asked
    again = _rebuilt(limited_problem, solution)
    t = np.linspace(0.0, solution.t_final, 2001)
    np.testing.assert_allclose(again.evaluate(t)["tau"], solution.evaluate(t)["tau"], rtol=1e-12)
    # the folder says the same: reloaded, the plan is evaluated at the widened limits it solved
    # (at the asked ones its control law, so its torques, would differ)
    reloaded = load_solution(write_output(solution, tmp_path / "short"))
    np.testing.assert_allclose(
        reloaded.evaluate(t)["tau"], solution.evaluate(t)["tau"], rtol=1e-9, atol=1e-9
    )


def test_a_sweep_point_with_limits_starts_from_its_neighbour(limited_problem, paper_deflection):
    # only the limit differs, and the neighbour's plan is the optimum without limits: the
    # point's problem without limits is solved from it, then the limit reached as always
    from flexbvp.sweep.point import Neighbour, PointTask, _solve

    bound = CASE["limits"]["torque"][0]
    neighbour = Neighbour(
        "p0", {"limits.torque[0]": 1.3 * bound}, paper_deflection.mesh, paper_deflection.y_mesh
    )
    task = PointTask("p1", {"limits.torque[0]": bound}, limited_problem.to_dict(), "", neighbour)
    solution, start, neighbour_id = _solve(limited_problem, task)
    assert (start, neighbour_id) == ("neighbour", "p0")
    assert solution.success, solution.message
    assert solution.smoothing["reached"] == solution.smoothing["target"]
    assert solution.cost["total"] == pytest.approx(CASE["cost"], rel=1e-5)


def test_a_sweep_point_whose_other_fields_differ_too_is_solved_cold(
    limited_problem, paper_deflection
):
    from flexbvp.sweep.point import Neighbour, PointTask, _solve

    bound = CASE["limits"]["torque"][0]
    values = {"limits.torque[0]": 1.3 * bound, "robot.payload.mass": 0.0}
    neighbour = Neighbour("p0", values, paper_deflection.mesh, paper_deflection.y_mesh)
    asked = {"limits.torque[0]": bound, "robot.payload.mass": 0.01}
    problem = dataclasses.replace(
        limited_problem,
        robot=dataclasses.replace(
            limited_problem.robot,
            payload=dataclasses.replace(limited_problem.robot.payload, mass=0.01),
        ),
    )
    task = PointTask("p1", asked, problem.to_dict(), "", neighbour)
    solution, start, neighbour_id = _solve(problem, task)
    assert start == "cold (neighbour start: fields other than the limits differ)"
    assert neighbour_id == "p0" and solution.success, solution.message
