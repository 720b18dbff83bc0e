"""The built-in example problems load, and the paper's carry the values of section 5.

What the examples fix where the paper is silent is listed in docs/model.md.
"""

import math

import numpy as np
import pytest
import yaml
from numpy.testing import assert_allclose

from flexbvp.config import Problem, dump_problem, parse_problem
from flexbvp.examples import EXAMPLES, example_text, load_example
from flexbvp.exceptions import ConfigError

PAPER = ("paper-deflection", "paper-joint-velocity")


def test_example_names_and_descriptions():
    assert list(EXAMPLES) == [
        "paper-deflection",
        "paper-joint-velocity",
        "three-link",
        "three-link-1e-6",
        "four-link",
        "rest-to-rest",
        "elastic-tip",
        "paper-deflection-torque-limited",
        "three-link-joint-limits",
        "minimum-time",
    ]
    for description in EXAMPLES.values():
        assert isinstance(description, str) and description and "\n" not in description


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_every_example_loads_and_round_trips(name):
    problem = load_example(name)
    assert isinstance(problem, Problem)
    assert problem.name == name
    assert parse_problem(yaml.safe_load(example_text(name))) == problem
    assert parse_problem(yaml.safe_load(dump_problem(problem))) == problem


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_every_example_is_commented(name):
    text = example_text(name)
    assert text.startswith("#")
    assert sum(line.lstrip().startswith("#") for line in text.splitlines()) >= 5


def test_unknown_example_lists_the_names():
    with pytest.raises(
        ConfigError,
        match=r"^unknown example 'paper' \(examples: paper-deflection, paper-joint-velocity, "
        r"three-link, three-link-1e-6, four-link, rest-to-rest, elastic-tip, "
        r"paper-deflection-torque-limited, three-link-joint-limits, minimum-time, "
        r"sweep-initial-configuration, sweep-torque-limit\)$",
    ):
        example_text("paper")
    with pytest.raises(ConfigError, match=r"^unknown example '../config'"):
        load_example("../config")


@pytest.mark.parametrize("name", PAPER)
def test_paper_examples_have_the_spec_values(name):
    problem = load_example(name)
    robot = problem.robot
    assert robot.gravity == 0.0 and robot.num_joints == 2 and robot.num_elastic == 2
    assert (robot.payload.mass, robot.payload.inertia) == (0.0, 0.0)
    area = math.sqrt(12 * 50e-12)
    rigid, flexible = robot.links
    assert (rigid.length, rigid.density, rigid.flexible) == (2.0, 2710.0, False)
    assert_allclose(rigid.area, area, rtol=1e-15)
    assert_allclose(rigid.area, 2.449e-5, rtol=1e-3)
    assert (flexible.length, flexible.density, flexible.flexible) == (4.0, 2710.0, True)
    assert_allclose(flexible.area, area, rtol=1e-15)
    assert flexible.youngs_modulus == 71e9 and flexible.second_moment == 50e-12
    assert flexible.modes == 2 and flexible.discretization == "modes"
    assert flexible.damping_ratio == 0.0 and flexible.joint_damping == 0.0
    assert_allclose(flexible.mass_per_length, 2710.0 * area, rtol=1e-15)

    task = problem.task
    assert task.t_final == 2.0 and task.tip_point == "rigid" and task.redundant_joints == (1,)
    assert task.coordinates == ("x",) and task.tip[0][1].source == "2*cos(t)"
    t = np.linspace(0.0, 2.0, 5)
    X, Xd, Xdd = task.tip_jets(t)
    assert_allclose(X, [2 * np.cos(t)])
    assert_allclose(Xd, [-2 * np.sin(t)])
    assert_allclose(Xdd, [-2 * np.cos(t)])

    initial = problem.initial
    assert_allclose(initial.theta, [math.pi / 3, 0.27], rtol=1e-15)
    assert initial.theta_dot == (0.0, 0.0)
    assert initial.phi == (0.0, 0.0) and initial.phi_dot == (0.0, 0.0)
    assert initial.consistency == "project"
    assert problem.final.theta is None and problem.final.phi_dot is None

    objective = problem.objective
    assert objective.C == ((1.0, 0.0), (0.0, 1.0)) and objective.Q is None
    assert objective.R == ((1e-6,),)


def test_paper_examples_differ_only_in_objective_and_name():
    deflection, velocity = (load_example(name) for name in PAPER)
    assert deflection.objective.kind == "deflection"
    assert velocity.objective.kind == "joint_velocity"
    for field in ("robot", "task", "initial", "final", "solver", "output"):
        assert getattr(deflection, field) == getattr(velocity, field)


@pytest.mark.parametrize("name", PAPER)
def test_paper_examples_say_what_the_paper_leaves_out(name):
    text = example_text(name)
    for phrase in (
        "t_final",
        "2 s",
        "0.0959",
        "sqrt(12 I)",
        "2.449e-5",
        "clamped-free",
        "no damping",
        "horizontal plane",
        "0.270919",
    ):
        assert phrase in text, phrase


def test_paper_initial_state_is_off_the_path_by_3_6_mm():
    # theta2(0) = 0.27 puts the rigid tip 3.6 mm off x = 2, hence `project`
    # (docs/problem-file.md, initial.consistency).
    problem = load_example("paper-deflection")
    theta1, theta2 = problem.initial.theta
    l1, l2 = (link.length for link in problem.robot.links)
    x = l1 * math.cos(theta1) + l2 * math.cos(theta1 + theta2)
    assert_allclose(abs(x - 2.0), 3.6e-3, atol=1e-4)
    x_projected = l1 * math.cos(theta1) + l2 * math.cos(theta1 + 0.270919)
    assert_allclose(x_projected, 2.0, atol=1e-5)


def test_three_link_example():
    problem = load_example("three-link")
    robot = problem.robot
    assert [link.length for link in robot.links] == [1.0, 1.2, 1.0]
    assert [link.flexible for link in robot.links] == [False, True, True]
    assert [link.num_elastic for link in robot.links] == [0, 3, 3]
    assert robot.num_elastic == 6
    task = problem.task
    assert task.coordinates == ("x", "y") and task.redundant_joints == (1,)
    assert problem.objective.kind == "deflection" and len(problem.objective.C) == 6
    assert len(problem.initial.phi) == 6

    # The start is on the path to 1e-3 m, at rest, and the whole circle is within reach.
    X = _starts_on_a_closed_circle(problem, (2.2, 1.0), 1e-3)
    lengths = np.array([link.length for link in robot.links])
    radius = np.hypot(*X)
    assert radius.max() < 0.9 * lengths.sum() and radius.min() > lengths.max()


def _starts_on_a_closed_circle(problem, centre, atol) -> np.ndarray:
    """Check that the rigid tip of ``problem``'s start is on its path (to ``atol``), the path a
    circle of 0.2 m about ``centre`` starting and ending at rest; return the path (2, 401)."""
    task = problem.task
    t = np.linspace(0.0, task.t_final, 401)
    X, Xd, _ = task.tip_jets(t)
    lengths = np.array([link.length for link in problem.robot.links])
    angles = np.cumsum(problem.initial.theta)
    tip0 = [np.sum(lengths * np.cos(angles)), np.sum(lengths * np.sin(angles))]
    assert_allclose(tip0, X[:, 0], atol=atol)
    assert_allclose(Xd[:, [0, -1]], 0.0, atol=1e-12)
    assert_allclose(X[:, -1], X[:, 0], atol=1e-12)  # a closed circle
    assert_allclose(np.hypot(X[0] - centre[0], X[1] - centre[1]), 0.2, rtol=1e-12)
    return X


def test_public_names():
    import flexbvp.examples

    assert flexbvp.examples.__all__ == [
        "EXAMPLES",
        "SWEEP_EXAMPLES",
        "example_text",
        "load_example",
    ]


@pytest.mark.parametrize(
    "name, links, redundant, centre",
    [("three-link-1e-6", 3, (1,), (1.35, 0.9)), ("four-link", 4, (1, 2), (1.8, 1.2))],
)
def test_the_examples_at_the_papers_settings(name, links, redundant, centre):
    problem = load_example(name)
    robot = problem.robot
    assert_allclose(problem.objective.R, 1e-6 * np.eye(len(redundant)))
    assert problem.solver.tol == 1e-6
    assert [link.flexible for link in robot.links] == [False] + [True] * (links - 1)
    assert [link.num_elastic for link in robot.links] == [0] + [2] * (links - 1)
    task = problem.task
    assert task.coordinates == ("x", "y") and task.redundant_joints == redundant
    _starts_on_a_closed_circle(problem, centre, 1e-4)
