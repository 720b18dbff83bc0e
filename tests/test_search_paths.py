"""The search as a list of paths, and what it reports: events to a sink and to ``logging``."""

from __future__ import annotations

import logging

import pytest

import flexbvp
import flexbvp.options
from flexbvp import SolveOptions, load_example
from flexbvp.events import Caution, Note, PathEnded, PathStarted, Step
from flexbvp.search import solve as solve_module
from flexbvp.search.state import SearchState
from flexbvp.solvers.auto import Outcome, continue_with_fallback


class ToyPath:
    """A path a user might add: the plain R-continuation from the first guess, under its own
    name. One class, one entry in the list of paths."""

    name = "toy"

    def __init__(self):
        self.runs = 0

    def wanted(self, state: SearchState) -> bool:
        return self.name in state.options.paths and not state.settled

    def run(self, state: SearchState):
        self.runs += 1
        start = state.start
        outcome = continue_with_fallback(
            state.family,
            start.start,
            start.t,
            start.y,
            state.settings,
            events=state.events,
            accept_step=state.guard,
        )
        return state.record("the toy path", Outcome(outcome.result, outcome.method))


def test_a_new_path_is_one_class_listed_and_named_in_solver_starts(monkeypatch):
    toy = ToyPath()
    monkeypatch.setattr(solve_module, "PATHS", (*solve_module.PATHS, toy))
    monkeypatch.setattr(flexbvp.options, "STARTS", (*flexbvp.options.STARTS, "toy"))
    problem = load_example("paper-deflection")
    events = []
    options = SolveOptions.from_problem(problem).replace(starts=("toy",))
    solution = flexbvp.solve(problem, options=options, events=events.append)
    assert toy.runs == 1
    assert solution.success
    # the only extremal, found by the toy path, is the paper's problem 1 optimum: J1 = 1.44e-3
    # (the paper's Table 2, and benchmarks/results/variations.md against a direct method)
    assert [e["how"] for e in solution.extremals] == ["the toy path"]
    assert solution.metrics["J_deflection"] == pytest.approx(1.4387e-3, rel=1e-3)
    assert PathStarted("toy") in events
    assert [e.path for e in events if isinstance(e, PathEnded)] == ["toy"]


def test_every_step_and_warning_reaches_a_sink_and_the_flexbvp_logger(caplog):
    # a node budget too small for collocation at the start: the shooting path then runs, after
    # a warning that collocation failed
    problem = load_example("paper-deflection")
    options = SolveOptions.from_problem(problem).replace(
        max_nodes=60, starts=("continuation", "shooting"), time_limit=5.0
    )
    received = []
    with caplog.at_level(logging.INFO, logger="flexbvp"):
        solution = flexbvp.solve(problem, options=options, events=received.append)
    logged = [record.event for record in caplog.records if record.name == "flexbvp"]
    steps = [e for e in received if isinstance(e, Step)]
    cautions = [e for e in received if isinstance(e, Caution)]
    assert steps and cautions
    # the sink gets every event; the logger every event of INFO weight or more, in order
    assert logged == [e for e in received if e.level >= logging.INFO]
    levels = {type(r.event): r.levelno for r in caplog.records if r.name == "flexbvp"}
    assert levels[Step] == logging.INFO and levels[Note] == logging.INFO
    assert levels[Caution] == logging.WARNING
    assert cautions[0].message.startswith("collocation failed")
    # the steps of the result are among the events, field for field (no text read back)
    reported = {(s.p, s.nodes, s.iterations) for s in steps}
    for step in solution.stats.steps:
        assert (step["R_scale"], step["nodes"], step["iterations"]) in reported
    assert all(s.outcome in ("converged", "refused", "failed") for s in steps)
    assert any(not s.converged and s.reason.startswith("The maximum number") for s in steps)


def test_a_progress_callable_still_gets_lines():
    problem = load_example("paper-deflection")
    options = SolveOptions.from_problem(problem).replace(
        max_nodes=60, starts=("continuation",), time_limit=5.0
    )
    lines = []
    flexbvp.solve(problem, options=options, progress=lines.append)
    assert "first guess: the coasting motion (u = 0)" in lines
    assert any(line.startswith("continuation step 1: R = 1 (start) converged") for line in lines)


def test_the_listed_paths_are_the_names_solver_starts_accepts():
    # every path a user can name is listed once, in the order the search runs them; the one
    # path with no name of its own (final values) runs with any path on the problem itself
    names = [path.name for path in solve_module.PATHS]
    assert len(set(names)) == len(names)
    assert set(names) - {"final_values"} == set(flexbvp.options.STARTS)
