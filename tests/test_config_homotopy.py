"""``solver.homotopy`` in problem files: the accepted forms, every message, the round trip."""

import copy

import pytest
import yaml

from flexbvp.config import dump_problem, parse_problem, parse_problem_text
from flexbvp.config.schema import Homotopy, HomotopyField
from flexbvp.config.validation import field_path, field_value, with_field_values
from flexbvp.examples import example_text
from flexbvp.exceptions import ConfigError

_PAPER = yaml.safe_load(example_text("paper-deflection"))


def paper(homotopy=None, **changes) -> dict:
    """The paper's problem 1 as a document, with ``solver.homotopy`` set."""
    document = copy.deepcopy(_PAPER)
    document.setdefault("solver", {})["homotopy"] = homotopy
    for dotted, value in changes.items():
        section, key = dotted.split("__")
        document[section][key] = value
    return document


def problems_of(document) -> list[str]:
    with pytest.raises(ConfigError) as info:
        parse_problem(document)
    return info.value.problems


def test_absent_by_default():
    assert "solver" not in _PAPER
    assert parse_problem(copy.deepcopy(_PAPER)).solver.homotopy is None
    assert parse_problem(paper(None)).solver.homotopy is None  # null: absent


def test_a_list_of_fields_and_the_mapping_with_steps():
    listed = parse_problem(paper([{"path": "robot.payload.mass", "from": 0.01}]))
    assert listed.solver.homotopy == Homotopy((HomotopyField("robot.payload.mass", 0.01),), "auto")
    mapping = {
        "fields": [
            {"path": "robot.links[1].youngs_modulus", "from": "30e9"},
            {"path": " task.t_final ", "from": "3/2"},
            {"path": "objective.R[0][0]", "from": 1},
        ],
        "steps": 8,
    }
    homotopy = parse_problem(paper(mapping)).solver.homotopy
    assert homotopy.steps == 8
    assert homotopy.fields == (
        HomotopyField("robot.links[1].youngs_modulus", 30e9),
        HomotopyField("task.t_final", 1.5),
        HomotopyField("objective.R[0][0]", 1.0),
    )


def test_matrix_entries_are_named_row_first_and_move_with_their_mirror():
    document = paper([{"path": "objective.C[1][0]", "from": 0.5}])
    problem = parse_problem(document)
    assert problem.solver.homotopy.fields[0].path == "objective.C[0][1]"
    start = with_field_values(problem, {"objective.C[1][0]": 0.5})
    assert start.objective.C == ((1.0, 0.5), (0.5, 1.0))
    assert start.solver.homotopy is None


def test_derived_values_are_recomputed_at_the_start():
    start = with_field_values(parse_problem(paper()), {"robot.links[1].density": 1000.0})
    assert start.robot.links[1].mass_per_length == pytest.approx(1000.0 * (12 * 50e-12) ** 0.5)


@pytest.mark.parametrize(
    ("homotopy", "message"),
    [
        (
            "payload",
            "solver.homotopy: expected a list of fields ({path: ..., from: ...}) or a mapping "
            "with fields and steps, got a string",
        ),
        ([], "solver.homotopy must list at least one field"),
        ({"steps": 3}, "solver.homotopy.fields is required"),
        (
            {"fields": {"path": "task.t_final", "from": 1}},
            "solver.homotopy.fields: expected a list of fields ({path, from}), got a mapping",
        ),
        (
            {"fields": [{"path": "task.t_final", "from": 1}], "steps": "fast"},
            "solver.homotopy.steps: expected auto or a number of steps, got 'fast'",
        ),
        (
            {"fields": [{"path": "task.t_final", "from": 1}], "steps": 0},
            "solver.homotopy.steps must be between 1 and 1000 (got 0)",
        ),
        (
            {"fields": [{"path": "task.t_final", "from": 1}], "stpes": 3},
            "solver.homotopy.stpes: unknown key (did you mean 'steps'?)",
        ),
        ([{"path": "robot.payload.mass"}], "solver.homotopy[0].from is required"),
        ([{"from": 1}], "solver.homotopy[0].path is required"),
        (
            [{"path": "robot.payload.mass", "to": 1, "from": 1}],
            "solver.homotopy[0].to: unknown key (valid keys: path, from)",
        ),
        (
            [{"path": "robot..mass", "from": 0}],
            "solver.homotopy[0].path: cannot read 'robot..mass' from '..mass' on (expected .key "
            "or [index], e.g. robot.links[1].youngs_modulus)",
        ),
        (
            [{"path": "robot.payload.mass", "from": "heavy"}],
            "solver.homotopy[0].from: 'heavy' is not allowed in an expression (allowed: numbers, "
            "+ - * / **, parentheses, pi, E, t, sin, cos, tan, asin, acos, atan, atan2, sinh, "
            "cosh, tanh, exp, log, sqrt, abs)",
        ),
        (
            [{"path": "robot.links[2].youngs_modulus", "from": 1e9}],
            "solver.homotopy[0].path: robot.links has 2 entries (indices 0 to 1), so there is no "
            "robot.links[2]",
        ),
        (
            [{"path": "robot.links[1].modes", "from": 1}],
            "solver.homotopy[0].path: robot.links[1].modes is a whole number (modes, elements "
            "and redundant_joints set the model's size and layout, which a homotopy cannot "
            "change)",
        ),
        (
            [{"path": "objective.kind", "from": 1}],
            "solver.homotopy[0].path: objective.kind is not a number (it is a string)",
        ),
        (
            [{"path": "objective.R", "from": 1}],
            "solver.homotopy[0].path: objective.R is a list: name one entry, e.g. "
            "objective.R[0][0]",
        ),
        (
            [{"path": "robot.payload", "from": 1}],
            "solver.homotopy[0].path: robot.payload is a section, not a number",
        ),
        (
            [{"path": "solver.tol", "from": 1e-3}],
            "solver.homotopy[0].path: solver.tol is not a field a homotopy can continue in (only "
            "the numbers of robot, task, initial, final, objective, limits)",
        ),
        (
            [{"path": "robot.links[0].youngs_modulus", "from": 1e9}],
            "solver.homotopy[0].path: robot.links[0].youngs_modulus is not set in this problem",
        ),
        (
            [{"path": "robot.links[1].mass_per_length", "from": 0.1}],
            "solver.homotopy[0].path: robot.links[1].mass_per_length is not set in this problem "
            "(the link's mass is given by density and area)",
        ),
        (
            [{"path": "robot.payload.mass", "from": 0.0}],
            "solver.homotopy[0].from: equals the value of robot.payload.mass in the problem "
            "(0.0): nothing to continue",
        ),
        (
            [{"path": "robot.links[1].youngs_modulus", "from": -1}],
            "solver.homotopy[0].from: gives a start problem that is invalid: "
            "robot.links[1].youngs_modulus must be > 0 (got -1.0)",
        ),
        (
            [{"path": "task.t_final", "from": 1e7}],
            "solver.homotopy[0].from: gives a start problem that is invalid: task.t_final must "
            "be between 1e-06 s and 1e+06 s (got 10000000.0)",
        ),
        (
            [{"path": "objective.R[0][0]", "from": 0}],
            "solver.homotopy[0].from: gives a start problem that is invalid: objective.R must be "
            "symmetric positive definite (smallest eigenvalue 0)",
        ),
        (
            # (4.694 / L)^2 sqrt(EI / mu) with L = 1e-6 m: 1.61e14 rad/s
            {"fields": [{"path": "robot.links[1].length", "from": 1e-6}]},
            "solver.homotopy: the start problem (every field at its from value) is invalid: "
            "robot.links[1]: natural frequency of mode 2 is about 1.61e+14 rad/s, more than "
            "1e+12 rad/s (check length, youngs_modulus, second_moment and the mass)",
        ),
    ],
)
def test_one_message_per_problem_naming_the_field(homotopy, message):
    assert problems_of(paper(homotopy)) == [message]


def test_a_field_listed_twice():
    document = paper(
        [
            {"path": "objective.C[0][1]", "from": 0.5},
            {"path": "objective.C[1][0]", "from": 0.2},
            {"path": "robot.payload.mass", "from": 0.1},
            {"path": "robot.payload.mass", "from": 0.2},
        ]
    )
    assert problems_of(document) == [
        "solver.homotopy[1].path: objective.C[0][1] is listed twice (also at solver.homotopy[0])",
        "solver.homotopy[3].path: robot.payload.mass is listed twice (also at solver.homotopy[2])",
    ]


def test_the_start_problem_is_checked_only_once_the_problem_itself_is_valid():
    document = paper([{"path": "robot.payload.mass", "from": -1}], task__t_final=-2)
    assert problems_of(document) == ["task.t_final must be > 0 (got -2.0)"]


def test_dump_round_trip():
    homotopy = {
        "fields": [
            {"path": "robot.payload.mass", "from": 0.0},
            {"path": "objective.R[0][0]", "from": 1.0},
        ],
        "steps": 5,
    }
    document = paper(homotopy)
    document["robot"]["payload"] = {"mass": 0.05, "inertia": 1e-4}
    problem = parse_problem(document)
    text = dump_problem(problem)
    assert "homotopy:\n    fields:\n    - path: robot.payload.mass\n      from: 0.0\n" in text
    assert parse_problem_text(text) == problem
    assert parse_problem_text(dump_problem(parse_problem(paper()))).solver.homotopy is None


def test_field_paths():
    assert field_path("robot.links[1].youngs_modulus") == ("robot", "links", 1, "youngs_modulus")
    assert field_path("objective.Q[5][2]") == ("objective", "Q", 2, 5)
    assert field_path("initial.theta[1]") == ("initial", "theta", 1)
    problem = parse_problem(paper())
    assert field_value(problem, "robot.links[1].youngs_modulus") == 71e9
    assert field_value(problem, "initial.theta[1]") == 0.27
    assert field_value(problem, "objective.R[0][0]") == 1e-6
    with pytest.raises(ValueError, match="is not a number"):
        field_value(problem, "task.tip.x")
