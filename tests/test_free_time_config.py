"""The problem file's free final time, path speeds and the minimum-time objective: the fields,
their defaults, one message per mistake (naming the field), round trips, and ``flexbvp check``
refusing with exit 2 and nothing written."""

from __future__ import annotations

import copy

import pytest
import yaml
from cli_helpers import run
from hypothesis import given
from hypothesis import strategies as st

from flexbvp.config import dump_problem, parse_problem
from flexbvp.examples import example_text
from flexbvp.exceptions import ConfigError

_PAPER = yaml.safe_load(example_text("paper-deflection"))


def _document(task=None, objective=None) -> dict:
    """The paper's problem 1 with the path x = 2 cos(2 s) and the changes given."""
    document = copy.deepcopy(_PAPER)
    document["task"]["tip"] = {"x": "2*cos(2*s)"}
    document["task"].update(task or {})
    if objective is not None:
        document["objective"] = objective
    return document


def _minimum_time() -> dict:
    return _document(
        {"t_final": "free", "t_final_range": [0.5, 10.0], "s_dot": [0.0, 0.0]},
        {"kind": "time", "R": 1e-4},
    )


def _only_problem(document) -> str:
    with pytest.raises(ConfigError) as refused:
        parse_problem(document)
    assert len(refused.value.problems) == 1, refused.value.problems
    return refused.value.problems[0]


# --------------------------------------------------------------------------- the fields


def test_the_minimum_time_problem_with_every_default():
    problem = parse_problem(_minimum_time())
    task, objective = problem.task, problem.objective
    assert task.t_final_free and task.t_final_range == (0.5, 10.0)
    assert task.t_final == 10.0  # the first guess: the range's upper end
    assert task.path_parameter == "s" and task.s_dot == (0.0, 0.0)
    assert objective.kind == "time" and objective.C is None and objective.Q is None
    assert objective.R == ((1e-4,),)
    assert objective.R_s == 1e-4  # R's mean diagonal entry
    assert objective.time_weight == 1.0


def test_the_guess_the_weights_and_the_speeds_as_given():
    document = _minimum_time()
    document["task"].update(t_final_guess=3.0, s_dot=[0.0, None])
    document["objective"].update(R=[[2e-4]], R_s=5e-5, time=2.5)
    problem = parse_problem(document)
    assert problem.task.t_final == 3.0 and problem.task.s_dot == (0.0, None)
    assert problem.objective.R_s == 5e-5 and problem.objective.time_weight == 2.5


def test_a_path_in_s_with_a_fixed_final_time_and_the_default_speeds():
    problem = parse_problem(_document({"t_final": 2.0}))
    assert not problem.task.t_final_free and problem.task.t_final_range is None
    assert problem.task.s_dot == (0.0, None)
    assert problem.objective.kind == "deflection" and problem.objective.time_weight == 0.0
    assert problem.objective.R_s == 1e-6  # the paper's R


def test_a_weight_of_tf_on_another_objective():
    document = _minimum_time()
    document["objective"] = {"kind": "deflection", "R": 1e-6, "time": 0.1}
    objective = parse_problem(document).objective
    assert objective.kind == "deflection" and objective.time_weight == 0.1


def test_the_existing_files_keep_their_fields():
    problem = parse_problem(copy.deepcopy(_PAPER))
    assert problem.task.path_parameter == "t" and not problem.task.t_final_free
    assert problem.task.t_final_range is None
    assert problem.objective.R_s is None and problem.objective.time_weight == 0.0
    # and their resolved files have no new keys
    text = dump_problem(problem)
    for key in ("t_final_range", "t_final_guess", "s_dot", "R_s", "time:"):
        assert key not in text


@pytest.mark.parametrize(
    "document",
    [
        _minimum_time(),
        _document({"t_final": 2.0, "s_dot": [None, 0.5]}),
        _document(
            {"t_final": "free", "t_final_range": [1, 4], "t_final_guess": "pi"},
            {"kind": "joint_velocity", "R": 1e-5, "R_s": 1e-3, "time": 0.5},
        ),
    ],
    ids=["minimum time", "fixed time in s", "free time with a state cost"],
)
def test_round_trip_through_dict_and_yaml(document):
    problem = parse_problem(document)
    assert parse_problem(problem.to_dict()) == problem
    assert parse_problem(yaml.safe_load(dump_problem(problem))) == problem


def test_the_free_final_time_is_written_back_as_free():
    out = parse_problem(_minimum_time()).to_dict()
    assert out["task"]["t_final"] == "free"
    assert out["task"]["t_final_range"] == [0.5, 10.0]
    assert out["task"]["t_final_guess"] == 10.0
    assert out["objective"]["time"] == 1.0 and out["objective"]["R_s"] == 1e-4


# --------------------------------------------------------------------------- refusals


@pytest.mark.parametrize(
    ("task", "objective", "expected"),
    [
        (
            {"tip": {"x": "2*cos(t) + s"}},
            None,
            "task.tip.x: uses both t and s",
        ),
        (
            {"tip": {"x": "2*cos(2*s)", "y": "t"}},
            None,
            "task.tip: x uses s and y uses t: a tip path uses t or s, never both",
        ),
        (
            {"t_final": "free", "t_final_range": [0.5, 10.0], "tip": {"x": "2*cos(t)"}},
            None,
            "task.t_final: free needs a tip path in s (a path in t fixes the timing: write the "
            "tip as a function of the path parameter s in [0, 1])",
        ),
        ({"t_final": "free"}, None, "task.t_final_range is required"),
        ({"t_final_range": [0.5, 10.0]}, None, "task.t_final_range: only with t_final: free"),
        ({"t_final_guess": 3.0}, None, "task.t_final_guess: only with t_final: free"),
        (
            {"t_final": "free", "t_final_range": [10.0, 0.5]},
            None,
            "task.t_final_range must have min < max (got [10.0, 0.5])",
        ),
        (
            {"t_final": "free", "t_final_range": [0.0, 1.0]},
            None,
            "task.t_final_range[0] must be > 0 (got 0.0)",
        ),
        (
            {"t_final": "free", "t_final_range": [1.0]},
            None,
            "task.t_final_range: expected 2 values ([min, max] in s), got 1",
        ),
        (
            {"t_final": "free", "t_final_range": [0.5, 10.0], "t_final_guess": 20.0},
            None,
            "task.t_final_guess must be between 0.5 and 10 (got 20.0)",
        ),
        (
            {"tip": {"x": "2*cos(t)"}, "s_dot": [0.0, 0.0]},
            None,
            "task.s_dot: only for a tip path in s (a path in t fixes its speed)",
        ),
        ({"s_dot": [-1.0, 0.0]}, None, "task.s_dot[0] must be >= 0 (got -1.0)"),
        (
            {"s_dot": [0.0]},
            None,
            "task.s_dot: expected [at t = 0, at t_final], a number >= 0 or null each, got 1 values",
        ),
        ({"t_final": 2.0}, {"kind": "time"}, "objective.kind: time needs task.t_final: free"),
        (
            {"t_final": 2.0},
            {"kind": "deflection", "time": 1.0},
            "objective.time: a weight of tf needs task.t_final: free",
        ),
        (
            {"tip": {"x": "2*cos(t)"}},
            {"R_s": 1e-4},
            "objective.R_s: only for a tip path in s (it weights s_ddot^2)",
        ),
        ({"t_final": 2.0}, {"R_s": -1.0}, "objective.R_s must be > 0 (got -1.0)"),
        (
            {"t_final": "free", "t_final_range": [0.5, 10.0]},
            {"kind": "time", "C": "identity"},
            "objective.C: not for kind: time (its only state cost is tf)",
        ),
        (
            {"t_final": "free", "t_final_range": [0.5, 10.0]},
            {"kind": "time", "time": 0},
            "objective.time must be > 0 (got 0.0)",
        ),
        (
            {"t_final": "free", "t_final_range": [0.5, 10.0]},
            {"kind": "deflection", "time": -1},
            "objective.time must be >= 0 (got -1.0)",
        ),
    ],
)
def test_one_mistake_one_message(task, objective, expected):
    assert _only_problem(_document(task, objective)) == expected


def test_a_path_in_s_that_breaks_is_named_in_s():
    message = _only_problem(_document({"tip": {"x": "1.5 + (s - 0.25)/abs(s - 0.25)"}}))
    assert message.startswith("task.tip.x: jumps at s = 0.25 (by 2 m, from 0.5 to 2.5)")


@pytest.mark.parametrize(
    ("task", "objective", "field"),
    [
        ({"tip": {"x": "2*cos(t) + s"}}, None, "task.tip.x: uses both t and s"),
        ({"t_final": "free"}, None, "task.t_final_range is required"),
        ({"s_dot": [-1.0, 0.0]}, None, "task.s_dot[0]"),
        ({"t_final": 2.0}, {"kind": "time"}, "objective.kind: time needs task.t_final: free"),
    ],
)
def test_flexbvp_check_refuses_with_exit_2_and_writes_nothing(tmp_path, task, objective, field):
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(_document(task, objective)), encoding="utf-8")
    before = sorted(tmp_path.iterdir())
    code, out, err = run(["check", str(path)])
    assert code == 2 and out == ""
    lines = err.strip().splitlines()
    assert any(line.startswith(field) or f": {field}" in line for line in lines), err
    assert "Traceback" not in err
    assert sorted(tmp_path.iterdir()) == before


_SPEED = st.one_of(st.none(), st.floats(0.0, 1e3, allow_nan=False))


@given(
    low=st.floats(1e-3, 1e3),
    span=st.floats(1e-3, 1e3),
    where=st.floats(0.0, 1.0),
    speeds=st.tuples(_SPEED, _SPEED),
    R_s=st.one_of(st.none(), st.floats(1e-12, 1e3)),
    weight=st.one_of(st.none(), st.floats(1e-6, 1e6)),
    kind=st.sampled_from(["time", "deflection", "joint_velocity"]),
)
def test_random_free_time_problems_round_trip(low, span, where, speeds, R_s, weight, kind):
    high = low + span
    task = {
        "t_final": "free",
        "t_final_range": [low, high],
        "t_final_guess": min(max(low + where * span, low), high),
        "s_dot": list(speeds),
    }
    objective = {"kind": kind, "R": 1e-4}
    if R_s is not None:
        objective["R_s"] = R_s
    if weight is not None:
        objective["time"] = weight
    problem = parse_problem(_document(task, objective))
    assert problem.task.t_final_range == (low, high)
    assert problem.task.s_dot == speeds
    assert problem.objective.time_weight == (weight if weight is not None else kind == "time")
    assert parse_problem(problem.to_dict()) == problem
    assert parse_problem(yaml.safe_load(dump_problem(problem))) == problem


def test_a_free_final_time_is_checked_for_the_mesh_at_the_upper_end_of_its_range():
    from flexbvp.model.arm import Arm
    from flexbvp.ocp.task import check_resolvable

    document = _minimum_time()
    document["task"]["t_final_range"] = [0.5, 1e5]
    document["task"]["t_final_guess"] = 2.0
    problem = parse_problem(document)
    # the paper's slowest mode, 1.607 rad/s: 1e5 s are 2.56e4 periods, beyond 1e5 / 10 nodes
    with pytest.raises(ConfigError, match=r"^task\.t_final_range\[1\] = 100000 s spans 2\.56e\+04"):
        check_resolvable(problem.task, Arm(problem.robot), problem.solver.max_nodes)
