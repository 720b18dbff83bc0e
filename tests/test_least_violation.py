"""Limits too tight for the search, end to end (flexbvp.search.limited, .least_violation).

- Problem 1 under ``|tau_1| <= 0.1`` N m (the example sweep's last point, 0.14 % of the
  unconstrained peak): the direct start's interior point used to stop in its line search and the
  walk in the limit values at 0.337 N m. Now the direct method converges, and so does the
  limited problem from it: exit 0 through the command line, the torque within the bound at every
  node, the cost the trapezoidal direct method's Richardson value over 400 and 800 intervals
  (an independent method: the transcription, not the indirect boundary problem).
- A bound the unconstrained optimum leaves but the search meets (0.8 of the peak) never calls
  the least-violating machinery: the result is the one of tests/data/limits_reference.json.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest
import yaml
from cli_helpers import solve_in_process

import flexbvp.search.limited as limited
from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
from flexbvp.direct import solve_direct, start_point, uniform_mesh
from flexbvp.examples import example_text
from flexbvp.planner import build

REFERENCE = Path(__file__).resolve().parent / "data" / "limits_reference.json"
BOUND = 0.1  # N m


def _direct_costs(meshes=(200, 400, 800)) -> list[float]:
    """The trapezoidal optimum under ``|tau_1| <= BOUND`` on each uniform mesh, the first from
    the unconstrained one, each next from the last interpolated."""
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(BOUND, None))
    )
    planning = build(problem)
    ocp = planning.ocp
    t = uniform_mesh(ocp.t_final, meshes[0])
    free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
    assert free.success, free.message
    start, costs = (t, free.x, free.u), []
    for intervals in meshes:
        t = uniform_mesh(ocp.t_final, intervals)
        x, u = (np.array([np.interp(t, start[0], row) for row in values]) for values in start[1:])
        plan = solve_direct(ocp, t, x, u, limits=ocp.items)
        assert plan.success, (intervals, plan.message)
        z = plan.transcription.pack(plan.x, plan.u)
        (torque,) = plan.limits.limit_values(z).values()
        assert np.max(np.abs(torque)) <= BOUND * (1 + 1e-9)
        start = (t, plan.x, plan.u)
        costs.append(plan.cost)
    return costs


def test_a_torque_bound_far_below_the_peak_converges_through_the_command_line(tmp_path):
    document = yaml.safe_load(example_text("paper-deflection-torque-limited"))
    document["limits"] = {"torque": [BOUND, None]}
    run = solve_in_process(tmp_path, document)
    assert run.returncode == 0, run.stderr
    summary = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is True
    (item,) = summary["limits"]["items"]
    assert item["bound"] == [-BOUND, BOUND]
    assert item["violation_at_nodes"] <= 1e-12 * BOUND
    assert summary["limits"]["smoothing"]["reached"] == limited.EPS_TARGET
    # the direct method's Richardson value (order 2, mesh ratio 2)
    _, coarse, fine = _direct_costs()
    extrapolated = fine + (fine - coarse) / 3.0
    assert summary["cost"]["total"] == pytest.approx(extrapolated, rel=1e-5)


def test_a_bound_the_search_meets_never_asks_for_the_least_violating_plan(monkeypatch):
    def refused(*args, **kwargs):
        raise AssertionError("the least-violating plan was asked for")

    monkeypatch.setattr(limited, "elastic_plan", refused)
    case = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]["p1-torque-0.8"]
    limits = Limits(torque=tuple(case["limits"]["torque"]))
    solution = solve(dataclasses.replace(load_example("paper-deflection"), limits=limits))
    assert solution.success, solution.message
    assert solution.cost["total"] == pytest.approx(case["cost"], rel=1e-5)
    assert "plan" not in solution.smoothing


def test_a_walk_stopped_short_of_limits_that_can_be_met_is_finished_from_the_elastic_plan(
    monkeypatch,
):
    # the walk in the limits made to stop at its first step (one unit of work): the elastic
    # direct plan at the asked limits keeps them all, so nothing is relaxed and the asked
    # problem is solved from it, to the reference's cost
    real = limited.continuation
    monkeypatch.setattr(limited, "START", "walk")

    def short(family, start, end, t, y, settings, events=None):
        if settings.name == "limits" and getattr(settings, "schedule", None) == "auto":
            settings = dataclasses.replace(settings, max_work=1)
        return real(family, start, end, t, y, settings, events=events)

    monkeypatch.setattr(limited, "continuation", short)
    case = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]["p1-torque-0.8"]
    limits = Limits(torque=tuple(case["limits"]["torque"]))
    solution = solve(dataclasses.replace(load_example("paper-deflection"), limits=limits))
    assert solution.success, solution.message
    plan = solution.smoothing["plan"]
    assert plan["kind"] == "asked" and plan["left"] == []
    assert plan["relaxed_limits"] == plan["asked_limits"]
    assert solution.cost["total"] == pytest.approx(case["cost"], rel=1e-5)
    phases = [step["phase"] for step in solution.stats.steps]
    assert "limits" in phases and "direct" in phases
