"""A tip path in the path parameter s: the expression's variable, its derivatives up to the
fourth (closed forms and finite differences), the smoothness and reach checks over s in [0, 1],
and the start projected onto X(s = 0) with the tip velocity X'(0) s_dot(0)."""

from __future__ import annotations

import copy

import numpy as np
import pytest
import yaml
from cli_helpers import run
from numpy.testing import assert_allclose

from flexbvp.config import parse_problem
from flexbvp.config.schema import Limits
from flexbvp.examples import example_text
from flexbvp.exceptions import ConfigError, ExpressionError
from flexbvp.expressions import BinaryOp, Call, Number, Time, parse_expression
from flexbvp.limits.feasibility import path_problems
from flexbvp.model.arm import Arm
from flexbvp.ocp.task import check_reachable, consistent_initial_state, tip_at

S = np.linspace(0.0, 1.0, 11)


def _paper_in_s(**task) -> dict:
    """The paper's problem 1 with its tip path x = 2 cos(2 s) (the minimum-time case's path)."""
    document = copy.deepcopy(yaml.safe_load(example_text("paper-deflection")))
    document["task"].update({"tip": {"x": "2*cos(2*s)"}, **task})
    return document


# --------------------------------------------------------------------------- the variable s


def test_s_is_a_variable_like_t():
    expression = parse_expression("2*cos(2*s)", allow_t=True, allow_s=True)
    assert expression.tree == BinaryOp(
        "*", Number(2.0), Call("cos", (BinaryOp("*", Number(2.0), Time("s")),))
    )
    assert expression.variable == "s" and expression.depends_on_s
    assert not expression.depends_on_t
    assert parse_expression("2*cos(t)", allow_t=True, allow_s=True).variable == "t"
    assert parse_expression("1.5", allow_t=True, allow_s=True).variable is None


def test_s_is_refused_where_only_numbers_are_allowed():
    with pytest.raises(ExpressionError, match=r"^p: s is not allowed here: s is only allowed in"):
        parse_expression("2*s", allow_t=False, path="p")
    with pytest.raises(ExpressionError, match=r"^p: s is not allowed here"):
        parse_expression("2*s", allow_t=True, path="p")  # a path in t only


def test_one_expression_uses_t_or_s_never_both():
    with pytest.raises(ExpressionError, match=r"^task\.tip\.x: uses both t and s$"):
        parse_expression("s + t", allow_t=True, allow_s=True, path="task.tip.x")


def test_a_path_in_s_has_no_constant_value():
    with pytest.raises(ExpressionError, match=r"'2\*s' depends on s, so it has no constant value"):
        parse_expression("2*s", allow_t=True, allow_s=True).value()


# --------------------------------------------------------------------------- derivatives


def test_jets_of_the_minimum_time_path_are_its_closed_form():
    # d^k/ds^k 2 cos(2 s) = 2^(k+1) cos(2 s + k pi / 2)
    jets = parse_expression("2*cos(2*s)", allow_t=True, allow_s=True).jet(S, order=4)
    assert len(jets) == 5
    for k, values in enumerate(jets):
        assert_allclose(values, 2.0 ** (k + 1) * np.cos(2 * S + k * np.pi / 2), atol=1e-13)


@pytest.mark.parametrize(
    ("text", "derivatives"),
    [
        # closed forms of the first four derivatives
        ("s**4", lambda s: [4 * s**3, 12 * s**2, 24 * s, 24 + 0 * s]),
        ("exp(-s)*sin(3*s)", None),
        (
            "1/(2 + s)",
            lambda s: [-1 / (2 + s) ** 2, 2 / (2 + s) ** 3, -6 / (2 + s) ** 4, 24 / (2 + s) ** 5],
        ),  # fmt: skip
        (
            "log(1 + s)",
            lambda s: [1 / (1 + s), -1 / (1 + s) ** 2, 2 / (1 + s) ** 3, -6 / (1 + s) ** 4],
        ),  # fmt: skip
        ("sqrt(1 + s**2)", None),
        ("tan(s/2)", None),
        ("atan(s)", None),
        ("asin(s/2)", None),
        ("acos(s/2)", None),
        ("atan2(s, 2 - s)", None),
        ("sinh(s) - cosh(2*s) + tanh(s)", None),
        (
            "(1 + s)**1.5",
            lambda s: [
                1.5 * (1 + s) ** 0.5,
                0.75 * (1 + s) ** -0.5,
                -0.375 * (1 + s) ** -1.5,
                0.5625 * (1 + s) ** -2.5,
            ],
        ),  # fmt: skip
        ("(2 + s)**s", None),
        ("abs(s - 2)**3", None),
    ],
)
def test_fourth_order_jets_match_closed_forms_and_finite_differences(text, derivatives):
    expression = parse_expression(text, allow_t=True, allow_s=True)
    s = np.linspace(0.05, 0.95, 7)
    jets = expression.jet(s, order=4)
    if derivatives is not None:
        for k, exact in enumerate(derivatives(s), start=1):
            assert_allclose(jets[k], exact, rtol=1e-12, err_msg=f"{text} (d{k})")
    # each derivative against the central difference of the one below (step h: error h^2)
    h = 1e-4
    for k in range(1, 5):
        ahead = expression.jet(s + h, order=4)[k - 1]
        behind = expression.jet(s - h, order=4)[k - 1]
        scale = 1 + np.max(np.abs(jets[k]))
        assert_allclose(jets[k], (ahead - behind) / (2 * h), atol=1e-5 * scale, err_msg=text)


def test_the_first_derivatives_are_those_of_the_second_order_jet():
    expression = parse_expression("1.0 + 0.2*sin(pi*(1 - cos(pi*s/4)))", allow_t=True, allow_s=True)
    assert_allclose(np.array(expression.jet(S, order=4)[:3]), np.array(expression.jet(S)))


def test_jets_are_vectorised_over_ten_thousand_points():
    s = np.linspace(0.0, 1.0, 10_000)
    jets = parse_expression("2*cos(2*s)", allow_t=True, allow_s=True).jet(s, order=4)
    assert all(values.shape == (10_000,) for values in jets)


def test_an_order_must_be_a_whole_number():
    with pytest.raises(ValueError, match="order must be a whole number >= 0, got -1"):
        parse_expression("s", allow_t=True, allow_s=True).jet(S, order=-1)


# --------------------------------------------------------------------------- the task


def test_path_jets_are_the_paths_derivatives_in_s():
    document = _paper_in_s()
    document["robot"]["links"].insert(0, {"length": 1.0, "mass_per_length": 1.0})
    document["initial"].update(theta=[0.1, "pi/3", 0.27], theta_dot=0.0)
    document["task"]["tip"] = {"x": "2*cos(2*s)", "y": "0.5 + s**2"}
    document["task"]["redundant_joints"] = [1]
    task = parse_problem(document).task
    assert task.path_parameter == "s"
    jets = task.path_jets(S)
    assert len(jets) == 5 and all(values.shape == (2, 11) for values in jets)
    assert_allclose(jets[0], [2 * np.cos(2 * S), 0.5 + S**2])
    assert_allclose(jets[2], [-8 * np.cos(2 * S), np.full(11, 2.0)])
    assert_allclose(jets[4], [32 * np.cos(2 * S), np.zeros(11)], atol=1e-12)
    assert len(task.path_jets(S, order=2)) == 3


def test_a_path_in_s_has_no_tip_jets_in_t():
    task = parse_problem(_paper_in_s()).task
    with pytest.raises(ValueError, match=r"given in s, not in t: use Task\.path_jets\(s\)"):
        task.tip_jets(S)


def test_a_path_in_t_keeps_its_parameter_and_jets():
    task = parse_problem(yaml.safe_load(example_text("paper-deflection"))).task
    assert task.path_parameter == "t"
    assert_allclose(task.path_jets(S, order=2)[2], task.tip_jets(S)[2])


# --------------------------------------------------------------------------- checks over s


def test_smoothness_is_checked_over_s_in_zero_one():
    # a kink at s = 0.5, named in s; and one at t = 1.5 (outside [0, 1]) is no kink in s
    with pytest.raises(ConfigError) as refused:
        parse_problem(_paper_in_s(tip={"x": "1.5 + 0.1*abs(s - 0.5)"}))
    assert refused.value.problems == [
        "task.tip.x: has a kink at s = 0.5 (its first derivative jumps by 0.2 m, from -0.1 to "
        "0.1): a tip path must be twice continuously differentiable on [0, 1], since the solver "
        "follows it through its second derivative only"
    ]
    parse_problem(_paper_in_s(tip={"x": "1.5 + 0.1*abs(s - 1.5)"}))


def test_a_path_in_s_needs_four_finite_derivatives():
    # s**2.5 is twice continuously differentiable, but its third derivative is infinite at 0
    with pytest.raises(ConfigError) as refused:
        parse_problem(_paper_in_s(tip={"x": "1.5 + 0.1*s**2.5"}))
    assert refused.value.problems == [
        "task.tip.x: its third derivative is not finite at s = 0 (on [0, 1])"
    ]


def test_reach_is_checked_over_s():
    # the paper's arm reaches 6 m; x = 7 s leaves it at s = 6/7
    task = parse_problem(_paper_in_s(tip={"x": "7*s - 0.5"})).task
    with pytest.raises(ConfigError, match=r"leaves the workspace at s = 0\.929 \(\|X\| = 6\.003 m"):
        check_reachable(task, [2.0, 4.0])
    check_reachable(parse_problem(_paper_in_s()).task, [2.0, 4.0])


def test_the_rigid_path_in_the_joint_ranges_is_checked_over_s():
    task = parse_problem(_paper_in_s()).task
    # both joints kept in narrow ranges: x = 2 cos(2 s) falls below what the arm reaches so
    # (about 1.59 m) at s of about 0.33
    limits = Limits(joint_angle=((0.9, 1.1), (0.2, 0.3)))
    lines = path_problems(limits, task, np.array([2.0, 4.0]), np.array([1.0, 0.25]))
    assert len(lines) == 1
    assert lines[0].startswith(
        "limits.joint_angle: no configuration of the rigid arm inside the joint ranges puts the "
        "tip on the path at s = "
    )


# --------------------------------------------------------------------------- the start


@pytest.fixture(scope="module")
def paper_arm():
    return Arm(parse_problem(_paper_in_s()).robot)


@pytest.mark.parametrize("speed", [0.0, 0.5])
def test_the_start_is_projected_onto_x_of_zero_with_velocity_x_prime_times_s_dot(paper_arm, speed):
    problem = parse_problem(_paper_in_s(s_dot=[speed, None]))
    redundant = (0,)
    x0, projection = consistent_initial_state(paper_arm, problem.task, problem.initial, redundant)
    n, r = 2, 2
    q, qd = (
        np.concatenate([x0[:n], x0[2 * n : 2 * n + r]]),
        np.concatenate([x0[n : 2 * n], x0[2 * n + r :]]),
    )
    kin = paper_arm.kinematics(q, qd)
    tip, jacobian = kin["tip_rigid"][[0]], kin["jacobian_rigid"][[0]]
    # X(0) = 2 cos 0 = 2 m; X'(0) = -4 sin 0 = 0, so the tip is at rest whatever s_dot(0)
    assert_allclose(tip, [2.0], atol=1e-12)
    assert_allclose(jacobian @ qd, [0.0], atol=1e-12)
    assert projection.changed  # the paper's theta = (pi/3, 0.27) is 3.6 mm off x = 2
    assert x0[0] == pytest.approx(np.pi / 3)  # the redundant joint is kept


def test_the_start_speed_along_the_path_moves_the_tip(paper_arm):
    # x = 2 - s: X'(0) = -1 m, so s_dot(0) = 0.5 /s asks a tip velocity of -0.5 m/s
    problem = parse_problem(_paper_in_s(tip={"x": "2 - s"}, s_dot=[0.5, 0.0]))
    x0, _ = consistent_initial_state(paper_arm, problem.task, problem.initial, (0,))
    q, qd = np.concatenate([x0[:2], x0[4:6]]), np.concatenate([x0[2:4], x0[6:]])
    kin = paper_arm.kinematics(q, qd)
    assert_allclose(kin["tip_rigid"][0], 2.0, atol=1e-12)
    assert_allclose(kin["jacobian_rigid"][[0]] @ qd, [-0.5], atol=1e-12)


def test_a_free_start_speed_accepts_any_velocity_along_the_path(paper_arm):
    # s_dot(0) free: a start moving along X'(0) is on the task as it is
    problem = parse_problem(_paper_in_s(tip={"x": "2 - s"}, s_dot=[None, 0.0]))
    X, Xd, along = tip_at(problem.task, "start")
    assert_allclose(X, [2.0])
    assert_allclose(Xd, [0.0])
    assert_allclose(along, [[-1.0]])
    X1, Xd1, along1 = tip_at(problem.task, "end")
    assert_allclose(X1, [1.0])
    assert_allclose(Xd1, [0.0])
    assert along1.shape == (1, 0)
    # a start moving along X'(0) needs no projection of its velocity
    moving = copy.deepcopy(_paper_in_s(tip={"x": "2 - s"}, s_dot=[None, 0.0]))
    problem = parse_problem(moving)
    x0, _ = consistent_initial_state(paper_arm, problem.task, problem.initial, (0,))
    q, qd = np.concatenate([x0[:2], x0[4:6]]), np.concatenate([x0[2:4], x0[6:]])
    assert_allclose(paper_arm.kinematics(q, qd)["tip_rigid"][0], 2.0, atol=1e-12)


def test_flexbvp_check_accepts_the_minimum_time_problem_file(tmp_path):
    document = _paper_in_s(t_final="free", t_final_range=[0.5, 10.0], s_dot=[0.0, 0.0])
    document["objective"] = {"kind": "time", "R": 1e-4}
    path = tmp_path / "minimum-time.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    code, out, err = run(["check", str(path)])
    assert code == 0, err
    assert "valid" in out
