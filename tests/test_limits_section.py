"""The ``limits`` section of a problem file: every form it is read in, every refusal (one line
naming the field, by parse_problem and by ``flexbvp check``), round trips, and the homotopy
addressing a limit (docs/problem-file.md, "limits").

Oracle: the rules of the section as docs/problem-file.md states them; the counts of joints,
redundant joints and flexible links are those of the paper's arm (problem 1: two joints, joint 1
redundant, link 2 flexible).
"""

from __future__ import annotations

import copy
import os
import subprocess
import sys
from pathlib import Path

import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from flexbvp.config import dump_problem, parse_problem
from flexbvp.config.fields import field_value, with_field_values
from flexbvp.config.schema import Limits
from flexbvp.examples import example_text
from flexbvp.exceptions import ConfigError

ROOT = Path(__file__).resolve().parents[1]
_PAPER = yaml.safe_load(example_text("paper-deflection"))


def paper(limits=None, **solver) -> dict:
    """Problem 1 as a document, with ``limits`` (and ``solver`` keys) set."""
    document = copy.deepcopy(_PAPER)
    if limits is not None:
        document["limits"] = limits
    if solver:
        document["solver"] = solver
    return document


def rigid_arm(limits) -> dict:
    """Problem 2's arm made rigid throughout (no flexible link), with ``limits``."""
    document = yaml.safe_load(example_text("paper-joint-velocity"))
    flexible = document["robot"]["links"][1]
    for key in ("youngs_modulus", "second_moment", "modes", "damping_ratio"):
        flexible.pop(key, None)
    flexible["flexible"] = False
    document["initial"].pop("phi", None)
    document["initial"].pop("phi_dot", None)
    document["limits"] = limits
    return document


def problems_of(document) -> list[str]:
    with pytest.raises(ConfigError) as info:
        parse_problem(document)
    return info.value.problems


# =========================================================================== the forms


def test_every_form_of_an_item():
    limits = parse_problem(
        paper(
            {
                "torque": [5, [None, 3.5]],
                "joint_velocity": [[-1, None], None],
                "joint_angle": [None, ["-pi/2", "pi/2"]],
                "acceleration": ["2*5"],
                "tip_deflection": [0.05],
            }
        )
    ).limits
    assert limits.torque == (5.0, (None, 3.5))
    assert limits.joint_velocity == ((-1.0, None), None)
    assert limits.joint_angle == (None, (-1.5707963267948966, 1.5707963267948966))
    assert limits.acceleration == (10.0,)
    assert limits.tip_deflection == (0.05,)
    # a number means [-b, b], a pair with a null side is unbounded on that side
    assert limits.interval("torque", 0) == (-5.0, 5.0)
    assert limits.interval("torque", 1) == (float("-inf"), 3.5)
    assert limits.interval("joint_velocity", 1) == (float("-inf"), float("inf"))


def test_one_number_bounds_every_item_of_a_kind():
    limits = parse_problem(paper({"joint_velocity": 2.0, "torque": "3/2"})).limits
    assert limits.joint_velocity == (2.0, 2.0)
    assert limits.torque == (1.5, 1.5)


def test_no_section_a_null_section_and_null_kinds_mean_no_limits():
    for document in (paper(), paper(None), paper({"torque": None})):
        document.setdefault("limits", None)
        problem = parse_problem(document)
        assert problem.limits == Limits()
        assert not problem.limits.any


def test_the_form_is_kept_through_to_dict():
    problem = parse_problem(paper({"torque": [5, [None, 3.5]], "joint_angle": [[-1, 1], None]}))
    written = problem.to_dict()["limits"]
    assert written["torque"] == [5.0, [None, 3.5]]
    assert written["joint_angle"] == [[-1.0, 1.0], None]
    assert parse_problem(problem.to_dict()) == problem
    assert parse_problem(yaml.safe_load(dump_problem(problem))) == problem


# =========================================================================== refusals

ARM = "the arm has 2 joints (joint 1, joint 2)"
PER_JOINT = "one item per joint, base to tip, null for one without a limit"

# (the limits section, the one line parse_problem gives)
REFUSALS = [
    (
        {"torque": [5, 3, 1]},
        f"limits.torque: 3 items but {ARM}: limits.torque[2] would limit a joint that does not "
        f"exist (give {PER_JOINT})",
    ),
    ({"joint_velocity": [1]}, f"limits.joint_velocity: 1 item but {ARM}: give {PER_JOINT}"),
    (
        {"acceleration": [1, 2]},
        "limits.acceleration: 2 items but the task has 1 redundant joint (joint 1): "
        "limits.acceleration[1] would limit a redundant joint that does not exist (give one "
        "item per redundant joint, in task.redundant_joints' order, null for one without a "
        "limit)",
    ),
    (
        {"tip_deflection": [0.1, 0.1]},
        "limits.tip_deflection: 2 items but the arm has 1 flexible link (link 2): "
        "limits.tip_deflection[1] would limit a flexible link that does not exist (give one "
        "item per flexible link, base to tip, null for one without a limit)",
    ),
    (
        {"torque": [-5, None]},
        "limits.torque[0] must be > 0 (got -5.0): a number b is the range [-b, b]; write "
        "[lo, hi] for a range off zero",
    ),
    (
        {"torque": [None, 0]},
        "limits.torque[1] must be > 0 (got 0.0): a number b is the range [-b, b]; write "
        "[lo, hi] for a range off zero",
    ),
    (
        {"joint_velocity": -2},
        "limits.joint_velocity must be > 0 (got -2.0): a number b is the range [-b, b]; write "
        "[lo, hi] for a range off zero",
    ),
    (
        {"joint_angle": [None, [2, 1]]},
        "limits.joint_angle[1]: expected [lo, hi] with lo < hi, got [2.0, 1.0]",
    ),
    (
        {"joint_angle": [[1, 1], None]},
        "limits.joint_angle[0]: expected [lo, hi] with lo < hi, got [1.0, 1.0]",
    ),
    (
        {"joint_angle": [[None, None], None]},
        "limits.joint_angle[0]: [null, null] bounds neither side: write null for no limit",
    ),
    (
        {"joint_angle": [[0, 1, 2], None]},
        "limits.joint_angle[0]: expected a pair [lo, hi], got a list of 3",
    ),
    (
        {"torque": [True, None]},
        "limits.torque[0]: expected a number, a pair [lo, hi] or null, got a bool",
    ),
    (
        {"torque": [{"max": 3}, None]},
        "limits.torque[0]: expected a number, a pair [lo, hi] or null, got a mapping",
    ),
    (
        {"joint_angle": [[False, 1], None]},
        "limits.joint_angle[0][0]: expected a number or null, got a bool",
    ),
    (
        {"torque": {"joint 1": 3}},
        "limits.torque: expected a list with one item per joint (base to tip), or one number "
        "for all, got a mapping",
    ),
    ({"torque": [float("inf"), None]}, "limits.torque[0]: inf is not a finite number"),
    (
        {"torques": [1, 1]},
        "limits.torques: unknown key (did you mean 'torque'?)",
    ),
    ([1, 2], "limits: expected a mapping, got a list"),
]


@pytest.mark.parametrize(("limits", "line"), REFUSALS, ids=[line for _, line in REFUSALS])
def test_each_mistake_is_one_line_naming_the_field(limits, line):
    assert problems_of(paper(limits)) == [line]


def test_a_tip_deflection_limit_on_an_arm_without_a_flexible_link():
    assert problems_of(rigid_arm({"tip_deflection": [0.01]})) == [
        "limits.tip_deflection: the arm has no flexible link, so there is nothing to limit"
    ]


# one mistake in every kind of limit
EVERY_KIND = [REFUSALS[i] for i in (0, 1, 7, 2, 3)]


def test_every_mistake_of_a_section_is_reported_at_once():
    limits = {kind: value for limit, _ in EVERY_KIND for kind, value in limit.items()}
    assert set(limits) == set(Limits.KINDS)
    assert problems_of(paper(limits)) == [line for _, line in EVERY_KIND]


def test_a_broken_arm_does_not_also_give_a_count_error():
    # without a valid robot the number of joints is not known: only the robot is reported
    document = paper({"torque": [1, 2, 3]})
    document["robot"]["links"][0]["length"] = -1.0
    lines = problems_of(document)
    assert lines == ["robot.links[0].length must be > 0 (got -1.0)"]


# ----------------------------------------------------------- the same lines from `flexbvp check`


def _check(tmp_path, document) -> tuple[int, str, str, list[str]]:
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    run = subprocess.run(
        [sys.executable, "-m", "flexbvp", "check", str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        check=False,
        timeout=600,
    )
    return run.returncode, run.stdout, run.stderr, sorted(p.name for p in tmp_path.iterdir())


def test_flexbvp_check_prints_each_refusal_and_writes_nothing(tmp_path):
    # one file with a mistake in every kind: every line at once, exit code 2, no folder
    limits = {kind: value for limit, _ in EVERY_KIND for kind, value in limit.items()}
    code, out, err, files = _check(tmp_path, paper(limits))
    assert (code, out) == (2, "")
    assert err.splitlines() == [f"error: {line}" for _, line in EVERY_KIND]
    assert files == ["problem.yaml"]


def test_flexbvp_check_refuses_a_deflection_limit_without_a_flexible_link(tmp_path):
    code, out, err, files = _check(tmp_path, rigid_arm({"tip_deflection": [0.01]}))
    assert (code, out, files) == (2, "", ["problem.yaml"])
    assert err == (
        "error: limits.tip_deflection: the arm has no flexible link, so there is nothing to limit\n"
    )


# =========================================================================== the homotopy


def test_a_limit_is_a_field_by_its_path():
    # a sweep varies a limit by its path, and solver.homotopy continues in it
    problem = parse_problem(paper({"torque": [5, None]}))
    assert field_value(problem, "limits.torque[0]") == 5.0
    # the limits' own labels (limits.torque.0) name the same field
    assert field_value(problem, "limits.torque.0") == 5.0
    assert with_field_values(problem, {"limits.torque[0]": 20.0}).limits.torque == (20.0, None)
    # one side of a range is a number of its own
    ranged = parse_problem(paper({"joint_angle": [None, [0.1, 2.0]]}))
    assert field_value(ranged, "limits.joint_angle[1][0]") == 0.1


@pytest.mark.parametrize(
    ("path", "start"),
    [("limits.torque[0]", 3.0), ("limits.torque.0", None), ("limits.joint_angle[1][0]", 0.0)],
)
def test_a_homotopy_in_a_limit_is_taken_with_or_without_from(path, start):
    limits = {"torque": [5, None], "joint_angle": [None, [0.1, 2.0]]}
    field = {"path": path} if start is None else {"path": path, "from": start}
    problem = parse_problem(paper(limits, homotopy=[field]))
    (taken,) = problem.solver.homotopy.fields
    assert (taken.start, field_value(problem, taken.path)) == (start, field_value(problem, path))
    # the document round-trips, ``from`` left out where it was
    assert parse_problem(problem.to_dict()) == problem


@pytest.mark.parametrize(
    ("homotopy", "line"),
    [
        (
            [{"path": "limits.torque[1]", "from": 3.0}],
            "solver.homotopy[0].path: limits.torque[1] is not set in this problem",
        ),
        (
            [{"path": "limits.torque", "from": 3.0}],
            "solver.homotopy[0].path: limits.torque is a list: name one entry, e.g. "
            "limits.torque[0]",
        ),
        (
            [{"path": "limits.torque[0]"}, {"path": "robot.payload.mass", "from": 0.1}],
            "solver.homotopy[1].path: a homotopy in the limits cannot be combined with one in "
            "other fields (limits.torque[0] is listed first)",
        ),
        (
            [{"path": "limits.torque[0]", "from": -3.0}],
            "solver.homotopy[0].from: gives a start problem that is invalid: limits.torque[0]",
        ),
        ([{"path": "robot.payload.mass"}], "solver.homotopy[0].from is required"),
    ],
)
def test_what_a_homotopy_in_a_limit_cannot_do_is_refused_naming_it(homotopy, line):
    limits = {"torque": [5, None], "joint_angle": [None, [0.1, 2.0]]}
    (found,) = problems_of(paper(limits, homotopy=homotopy))
    assert found.startswith(line), found


# =========================================================================== round trips

_SIDE = st.floats(min_value=-1e6, max_value=1e6, allow_nan=False, allow_infinity=False)
_POSITIVE = st.floats(min_value=1e-9, max_value=1e6, allow_nan=False, allow_infinity=False)


@st.composite
def _pair(draw):
    lo, hi = sorted(draw(st.lists(_SIDE, min_size=2, max_size=2, unique=True)))
    side = draw(st.sampled_from(["both", "lo", "hi"]))
    return [lo if side != "hi" else None, hi if side != "lo" else None]


_ITEM = st.one_of(st.none(), _POSITIVE, _pair())


def _kind(count: int):
    return st.one_of(st.none(), _POSITIVE, st.lists(_ITEM, min_size=count, max_size=count))


_LIMITS = st.fixed_dictionaries(
    {},
    optional={
        "torque": _kind(2),
        "joint_velocity": _kind(2),
        "joint_angle": _kind(2),
        "acceleration": _kind(1),
        "tip_deflection": _kind(1),
    },
)


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(_LIMITS)
def test_random_valid_limits_round_trip(limits):
    problem = parse_problem(paper(limits))
    for kind, given_value in limits.items():
        bounds = getattr(problem.limits, kind)
        if given_value is None:
            assert bounds is None
        elif isinstance(given_value, list):
            expected = tuple(tuple(b) if isinstance(b, list) else b for b in given_value)
            assert bounds == expected
        else:
            assert bounds == (given_value,) * len(bounds)
    assert parse_problem(problem.to_dict()) == problem
    assert parse_problem(yaml.safe_load(dump_problem(problem))) == problem


# =========================================================================== the docs


def _limits_section_of_the_docs() -> str:
    text = (ROOT / "docs" / "problem-file.md").read_text(encoding="utf-8")
    return " ".join(text.split("### `limits`", 1)[1].split("\n## ", 1)[0].split())


@pytest.mark.parametrize(
    ("extra", "replace", "count"),
    [
        (
            "limits:\n  torque: [5, null, 3]\n  joint_angle: [null, [2.8, 0.1]]\n"
            "  tip_deflection: [0]\n",
            [],
            3,
        ),
        ("limits: {joint_angle: [null, [-0.2, 0.2]]}\n", [], 1),
        (
            "limits: {joint_angle: [null, [1.6, 2.5]]}\n",
            [
                ('tip: {x: "2*cos(t)"}', 'tip: {x: "2 + 1.5*t"}'),
                ("redundant_joints: [1]", "redundant_joints: [2]"),
                ('theta: ["pi/3", 0.27]', "theta: [1.0, 1.7]"),
            ],
            1,
        ),
    ],
    ids=["section", "start", "path"],
)
def test_the_errors_quoted_in_the_limits_section_are_what_check_prints(
    tmp_path, extra, replace, count
):
    from cli_helpers import example_file, run

    problem = example_file(tmp_path, "paper-deflection", extra=extra, replace=replace)
    code, out, err = run(["check", str(problem)])
    assert (code, out) == (2, "")
    errors = [line for line in err.splitlines() if line.startswith("error: ")]
    assert len(errors) == count
    quoted = _limits_section_of_the_docs()
    for line in errors:
        assert line in quoted


def test_the_schema_lets_only_a_limits_field_leave_out_from():
    import jsonschema

    from flexbvp.config.json_schema import problem_schema

    validator = jsonschema.Draft202012Validator(problem_schema())
    limits = {"torque": [5, None]}
    assert validator.is_valid(paper(limits, homotopy=[{"path": "limits.torque[0]"}]))
    assert not validator.is_valid(paper(limits, homotopy=[{"path": "robot.payload.mass"}]))
    both = [{"path": "robot.payload.mass", "from": 0.1}]
    assert validator.is_valid(paper(limits, homotopy=both))
