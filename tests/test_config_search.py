"""``solver.starts`` and ``solver.time_limit``: the search's paths and its time budget."""

from __future__ import annotations

import pytest

from flexbvp import ConfigError, SolveOptions, dump_problem
from flexbvp.config import parse_problem_text
from flexbvp.examples import example_text

BASE = example_text("paper-joint-velocity")


def parsed(extra: str):
    return parse_problem_text(BASE + extra + "\n")


def test_the_defaults_search_every_path_without_a_time_limit():
    problem = parsed("")
    assert problem.solver.starts == "auto" and problem.solver.time_limit is None
    options = SolveOptions.from_problem(problem)
    assert options.starts == "auto" and options.time_limit is None


def test_a_list_of_paths_and_a_time_limit_round_trip():
    problem = parsed("solver: {starts: [continuation, direct], time_limit: 30}")
    assert problem.solver.starts == ("continuation", "direct")
    assert problem.solver.time_limit == 30.0
    again = parse_problem_text(dump_problem(problem))
    assert again == problem
    options = SolveOptions.from_problem(problem)
    assert options.starts == ("continuation", "direct") and options.time_limit == 30.0


@pytest.mark.parametrize(
    "extra, message",
    [
        (
            "solver: {starts: [bogus]}",
            "solver.starts: unknown path 'bogus'; expected auto or a list of continuation, "
            "cautious, direct, raised, shooting, modes, homotopy",
        ),
        (
            "solver: {starts: 5}",
            "solver.starts must be auto or a list of continuation, cautious, direct, raised, "
            "shooting, modes, homotopy (got 5)",
        ),
        ("solver: {starts: [direct, direct]}", "solver.starts: lists a path twice"),
        ("solver: {time_limit: 0}", "solver.time_limit must be > 0 (seconds) (got 0.0)"),
    ],
)
def test_bad_values_are_refused_naming_the_field(extra, message):
    with pytest.raises(ConfigError) as error:
        parsed(extra)
    assert error.value.problems == [message]
