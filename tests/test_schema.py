"""The JSON Schema of the problem file: shipped up to date, printed by ``flexbvp schema``, named
by the examples, met by every example and documented snippet, and in agreement with the
validator on valid and invalid files."""

from __future__ import annotations

import copy
import json
import re
import subprocess
import sys
from pathlib import Path

import jsonschema  # the test extra
import pytest
import yaml

import flexbvp.examples
from flexbvp.cli import main
from flexbvp.config import parse_problem
from flexbvp.config.json_schema import SCHEMA_FILE, problem_schema, schema_text
from flexbvp.examples import EXAMPLES, SWEEP_EXAMPLES, example_text
from flexbvp.exceptions import ConfigError

ROOT = Path(__file__).resolve().parents[1]
# the examples' folder of the flexbvp imported (an installed one holds the schema too)
EXAMPLES_DIR = Path(flexbvp.examples.__file__).parent
EDITOR_COMMENT = re.compile(r"# yaml-language-server: \$schema=(\S+)")


@pytest.fixture(scope="module")
def schema_validator():
    schema = json.loads(SCHEMA_FILE.read_text(encoding="utf-8"))
    return jsonschema.Draft202012Validator(schema)


def test_the_shipped_schema_is_what_the_generator_gives_now():
    assert SCHEMA_FILE.read_text(encoding="utf-8") == schema_text(), (
        "regenerate it: python -m flexbvp.config.json_schema"
    )


def test_the_schema_is_a_valid_draft_2020_12_schema():
    jsonschema.Draft202012Validator.check_schema(problem_schema())


def test_flexbvp_schema_prints_the_shipped_schema(capsys):
    assert main(["schema"]) == 0
    assert capsys.readouterr().out == SCHEMA_FILE.read_text(encoding="utf-8")


def test_flexbvp_schema_needs_no_jsonschema():
    # jsonschema is a test dependency only: the command runs with it hidden
    code = (
        "import sys; sys.modules['jsonschema'] = None\n"
        "from flexbvp.cli import main; sys.exit(main(['schema']))"
    )
    run = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    assert run.returncode == 0, run.stderr
    assert json.loads(run.stdout)["$id"] == "problem.schema.json"


@pytest.mark.parametrize("name", sorted(EXAMPLES))
def test_every_example_names_the_schema_and_meets_it(name, schema_validator):
    text = example_text(name)
    match = EDITOR_COMMENT.fullmatch(text.splitlines()[0])
    assert match, "the first line is the comment editors read"
    assert (EXAMPLES_DIR / match[1]).resolve() == SCHEMA_FILE.resolve()
    errors = [error.message for error in schema_validator.iter_errors(yaml.safe_load(text))]
    assert errors == []


@pytest.mark.parametrize("name", sorted(SWEEP_EXAMPLES))
def test_sweep_files_do_not_claim_the_problem_schema(name):
    # a sweep file is another format (docs/sweep.md)
    assert not EDITOR_COMMENT.match(example_text(name).splitlines()[0])


def _documented_snippets() -> list[tuple[int, dict]]:
    """The YAML blocks of docs/problem-file.md that are problem files or sections of one (a
    mapping whose keys are all top-level keys of a problem file), with their line numbers."""
    text = (ROOT / "docs" / "problem-file.md").read_text(encoding="utf-8")
    top_level = set(problem_schema()["properties"])
    snippets = []
    for match in re.finditer(r"^```yaml\n(.*?)^```", text, flags=re.MULTILINE | re.DOTALL):
        try:
            document = yaml.safe_load(match[1])
        except yaml.YAMLError as error:
            document = f"not YAML: {error}"  # a snippet a reader cannot use fails below
        if not isinstance(document, dict) or set(document) <= top_level:
            snippets.append((text.count("\n", 0, match.start()) + 1, document))
    return snippets


def test_docs_have_yaml_snippets_to_check():
    # the complete example and at least one section (solver.homotopy)
    documents = [document for _, document in _documented_snippets()]
    assert any("robot" in document for document in documents)
    assert any(set(document) == {"solver"} for document in documents)


@pytest.mark.parametrize(
    "line, document",
    _documented_snippets(),
    ids=lambda v: f"line {v}" if isinstance(v, int) else "",
)
def test_documented_snippets_meet_the_schema(line, document, schema_validator):
    # a section alone is checked as a problem file without its required sections
    assert isinstance(document, dict), document
    partial = {**schema_validator.schema, "required": []}
    validator = jsonschema.Draft202012Validator(partial)
    errors = [error.message for error in validator.iter_errors(document)]
    assert errors == [], f"docs/problem-file.md line {line}"
    if {"robot", "task", "initial"} <= set(document):
        parse_problem(document)  # and the validator accepts a whole one


def _paper_problem() -> dict:
    return yaml.safe_load(example_text("paper-deflection"))


def _changed(change) -> dict:
    document = copy.deepcopy(_paper_problem())
    change(document)
    return document


def _link(k: int):
    return lambda document: document["robot"]["links"][k]


def _set(path: str, value):
    """A change that sets the dotted ``path`` (``robot.links.1.modes``) to ``value``."""
    *parents, last = path.split(".")

    def change(document):
        target = document
        for key in parents:
            target = target[int(key)] if isinstance(target, list) else target.setdefault(key, {})
        target[int(last) if isinstance(target, list) else last] = value

    return change


def _drop(path: str):
    *parents, last = path.split(".")

    def change(document):
        target = document
        for key in parents:
            target = target[int(key)] if isinstance(target, list) else target[key]
        del target[last]

    return change


def _both(*changes):
    def change(document):
        for each in changes:
            each(document)

    return change


# (what is wrong, the change to problem 1's file, the field the validator's message names).
# Each is refused by parse_problem (docs/problem-file.md says why); the schema must refuse it too.
INVALID = [
    ("misspelt top-level key", _set("robt", {}), "robt"),
    ("a required section missing", _drop("initial"), "initial"),
    ("negative length", _set("robot.links.0.length", -1.0), "robot.links[0].length"),
    ("length beyond its range", _set("robot.links.0.length", 1e7), "robot.links[0].length"),
    ("negative gravity", _set("robot.gravity", -9.81), "robot.gravity"),
    ("payload beyond its range", _set("robot.payload.mass", 1e10), "robot.payload.mass"),
    ("no links", _set("robot.links", []), "robot.links"),
    ("both mass forms", _set("robot.links.0.mass_per_length", 1.0), "robot.links[0]"),
    ("a rigid link with modes", _set("robot.links.0.modes", 2), "robot.links[0].modes"),
    (
        "a flexible link without E",
        _drop("robot.links.1.youngs_modulus"),
        "robot.links[1].youngs_modulus",
    ),
    ("too many modes", _set("robot.links.1.modes", 21), "robot.links[1].modes"),
    (
        "unknown discretization",
        _set("robot.links.1.discretization", "fe"),
        "robot.links[1].discretization",
    ),
    (
        "damping ratio of 1",
        _set("robot.links.1.damping_ratio", 1.0),
        "robot.links[1].damping_ratio",
    ),
    ("a flag as a string", _set("robot.links.1.flexible", "yes"), "robot.links[1].flexible"),
    ("zero t_final", _set("task.t_final", 0.0), "task.t_final"),
    ("no tip path", _drop("task.tip"), "task.tip"),
    ("a tip coordinate z", _set("task.tip.z", "t"), "task.tip.z"),
    ("unknown tip point", _set("task.tip_point", "deflected"), "task.tip_point"),
    ("unknown consistency", _set("initial.consistency", "loose"), "initial.consistency"),
    ("unknown objective", _set("objective.kind", "energy"), "objective.kind"),
    (
        "custom cost without Q",
        _both(_set("objective.kind", "custom"), _drop("objective.C")),
        "objective.Q",
    ),
    ("Q with a preset cost", _set("objective.Q", "identity"), "objective.Q"),
    ("unknown method", _set("solver.method", "newton"), "solver.method"),
    ("tol below 100 epsilons", _set("solver.tol", 1e-20), "solver.tol"),
    ("tol of 1", _set("solver.tol", 1.0), "solver.tol"),
    ("too few nodes", _set("solver.max_nodes", 100), "solver.max_nodes"),
    ("a zero time limit", _set("solver.time_limit", 0), "solver.time_limit"),
    ("unknown start path", _set("solver.starts", ["random"]), "solver.starts"),
    ("a start path twice", _set("solver.starts", ["direct", "direct"]), "solver.starts"),
    (
        "zero homotopy steps",
        _set(
            "solver.homotopy", {"fields": [{"path": "robot.payload.mass", "from": 0}], "steps": 0}
        ),
        "solver.homotopy.steps",
    ),
    ("a negative R scaling", _set("solver.continuation", [-1.0]), "solver.continuation[0]"),
    ("plots as a string", _set("output.plots", "yes"), "output.plots"),
    ("an empty output dir", _set("output.dir", ""), "output.dir"),
    ("a name with a space", _set("name", "my problem"), "name"),
    ("a name too long", _set("name", "a" * 300), "name"),
    ("a negative torque bound", _set("limits", {"torque": [-5, None]}), "limits.torque[0]"),
    ("a zero velocity bound for all", _set("limits", {"joint_velocity": 0}), "limits"),
    ("a range of three", _set("limits", {"joint_angle": [[0, 1, 2], None]}), "limits"),
    ("a range of one", _set("limits", {"joint_angle": [[0], None]}), "limits"),
    (
        "a range bounding neither side",
        _set("limits", {"joint_angle": [[None, None], None]}),
        "limits.joint_angle[0]",
    ),  # fmt: skip
    ("a bound as a flag", _set("limits", {"torque": [True, None]}), "limits.torque[0]"),
    ("a bound as a mapping", _set("limits", {"torque": [{"max": 1}, None]}), "limits"),
    ("limits by joint name", _set("limits", {"torque": {"joint 1": 1}}), "limits.torque"),
    ("an unknown kind of limit", _set("limits", {"speed": [1, 1]}), "limits.speed"),
    ("a free final time without its range", _set("task.t_final", "free"), "task"),
    ("a range of a fixed final time", _set("task.t_final_range", [1, 2]), "task.t_final_range"),
    ("a guess of a fixed final time", _set("task.t_final_guess", 1), "task.t_final_guess"),
    (
        "a final-time range of three",
        _both(_set("task.t_final", "free"), _set("task.t_final_range", [1, 2, 3])),
        "task.t_final_range",
    ),
    (
        "a negative path speed",
        _both(_set("task.tip.x", "2*cos(2*s)"), _set("task.s_dot", [-1, 0])),
        "task.s_dot[0]",
    ),
    ("a C with the minimum-time objective", _set("objective.kind", "time"), "objective"),
    ("a negative weight of tf", _set("objective.time", -1), "objective.time"),
]

VALID = [
    ("problem 1 as shipped", lambda document: None),
    (
        "the minimum-time problem along a path in s",
        _both(
            _set("task.t_final", "free"),
            _set("task.t_final_range", [0.5, 10.0]),
            _set("task.t_final_guess", 3.0),
            _set("task.tip.x", "2*cos(2*s)"),
            _set("task.s_dot", [0.0, None]),
            _set("objective", {"kind": "time", "R": 1e-4, "R_s": 1e-4, "time": 1.0}),
        ),
    ),
    (
        "mass per length instead of density and area",
        _both(
            _drop("robot.links.0.density"),
            _drop("robot.links.0.area"),
            _set("robot.links.0.mass_per_length", 0.0066),
        ),
    ),
    (
        "finite-element modes",
        _both(_set("robot.links.1.discretization", "fem"), _set("robot.links.1.elements", 4)),
    ),
    ("numbers as expressions", _set("task.t_final", "2*1")),
    ("nulls for defaults", _both(_set("output", None), _set("solver.arcs", None))),
    ("YAML's off for continuation", _set("solver.continuation", False)),
    ("one start path as a string", _set("solver.starts", "direct")),
    ("a homotopy as a list", _set("solver.homotopy", [{"path": "objective.R[0][0]", "from": 1}])),
    ("final rates at rest", _set("final.theta_dot", 0.0)),
    (
        "every form of limit",
        _set(
            "limits",
            {
                "torque": [5, [None, 3.5]],
                "joint_velocity": 2.0,
                "joint_angle": [None, ["-pi/2", "pi/2"]],
                "acceleration": [None],
                "tip_deflection": [[-0.01, 0.05]],
            },
        ),
    ),
    (
        "a custom cost in blocks",
        _both(
            _set("objective.kind", "custom"),
            _drop("objective.C"),
            _set("objective.Q", {"phi": "identity"}),
        ),
    ),
]


@pytest.mark.parametrize("what, change, field", INVALID, ids=[case[0] for case in INVALID])
def test_what_the_validator_refuses_the_schema_refuses(what, change, field, schema_validator):
    document = _changed(change)
    with pytest.raises(ConfigError) as refused:
        parse_problem(document)
    assert any(line.startswith(field) for line in refused.value.problems), refused.value.problems
    errors = list(schema_validator.iter_errors(document))
    assert errors, f"the schema accepts {what}"
    # at least one of the schema's complaints is about the same part of the file
    section = re.split(r"[.\[]", field)[0]
    assert any(list(error.absolute_path)[:1] in ([section], []) for error in errors)


def test_enough_invalid_files():
    assert len(INVALID) >= 10


@pytest.mark.parametrize("what, change", VALID, ids=[case[0] for case in VALID])
def test_what_the_validator_accepts_the_schema_accepts(what, change, schema_validator):
    document = _changed(change)
    parse_problem(document)
    assert [error.message for error in schema_validator.iter_errors(document)] == []
