"""Problem files: defaults, every validation message, round trips, and random documents."""

import copy
import math

import numpy as np
import pytest
import yaml
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st
from numpy.testing import assert_allclose

from flexbvp.config import (
    Final,
    Link,
    Output,
    Payload,
    Problem,
    Solver,
    dump_problem,
    load_problem,
    parse_problem,
)
from flexbvp.examples import EXAMPLES, example_text
from flexbvp.exceptions import ConfigError

_PAPER = yaml.safe_load(example_text("paper-deflection"))


def paper() -> dict:
    """A fresh copy of the paper's problem 1 as a document."""
    return copy.deepcopy(_PAPER)


def minimal() -> dict:
    """The smallest valid document: everything else is a default."""
    return {
        "robot": {
            "links": [
                {"length": 2.0, "mass_per_length": 0.1},
                {
                    "length": 4.0,
                    "mass_per_length": 0.1,
                    "flexible": True,
                    "youngs_modulus": 71e9,
                    "second_moment": 50e-12,
                },
            ]
        },
        "task": {"t_final": 2, "tip": {"x": "2*cos(t)"}},
        "initial": {"theta": [1.0, 0.3]},
    }


def problems_of(document) -> list[str]:
    with pytest.raises(ConfigError) as info:
        parse_problem(document)
    assert str(info.value) == "\n".join(info.value.problems)
    return info.value.problems


def only_problem(document) -> str:
    problems = problems_of(document)
    assert len(problems) == 1, problems
    return problems[0]


# =========================================================================== defaults


def test_minimal_document_gets_every_default():
    problem = parse_problem(minimal())
    assert problem.name == "flexbvp-problem"
    robot = problem.robot
    assert robot.gravity == 0.0 and robot.payload == Payload(0.0, 0.0)
    assert robot.num_joints == 2 and robot.num_elastic == 2
    rigid, flexible = robot.links
    assert rigid == Link(length=2.0, mass_per_length=0.1)
    assert rigid.flexible is False and rigid.num_elastic == 0
    assert (flexible.modes, flexible.discretization, flexible.elements) == (2, "modes", 8)
    assert (flexible.damping_ratio, flexible.joint_damping) == (0.0, 0.0)
    assert flexible.density is None and flexible.area is None
    task = problem.task
    assert (task.t_final, task.tip_point, task.redundant_joints) == (2.0, "rigid", (1,))
    assert task.coordinates == ("x",) and task.dimension == 1
    initial = problem.initial
    assert initial.theta == (1.0, 0.3)
    assert initial.theta_dot == (0.0, 0.0) and initial.phi == (0.0, 0.0)
    assert initial.phi_dot == (0.0, 0.0) and initial.consistency == "project"
    assert problem.final == Final(None, None, None, None)
    objective = problem.objective
    assert objective.kind == "deflection" and objective.Q is None
    assert objective.C == ((1.0, 0.0), (0.0, 1.0))
    assert objective.R == ((1e-6,),)
    assert problem.solver == Solver("auto", 1e-6, 100000, "auto", None)
    assert problem.output == Output(None, True, False)


def test_dataclasses_are_frozen_and_use_tuples():
    problem = parse_problem(minimal())
    with pytest.raises(AttributeError):
        problem.name = "other"
    assert isinstance(problem.robot.links, tuple)
    assert isinstance(problem.initial.theta, tuple)
    assert isinstance(problem.objective.R, tuple) and isinstance(problem.objective.R[0], tuple)


def test_density_times_area_gives_the_mass_per_length():
    link = parse_problem(paper()).robot.links[1]
    assert_allclose(link.mass_per_length, 2710 * math.sqrt(12 * 50e-12))
    assert_allclose(link.area, 2.449489742783178e-05)


def test_default_redundant_joints_are_the_first_n_minus_s():
    document = minimal()
    document["robot"]["links"].insert(0, {"length": 1.0, "mass_per_length": 1.0})
    document["initial"]["theta"] = [0.1, 0.2, 0.3]
    assert parse_problem(document).task.redundant_joints == (1, 2)
    document["task"]["tip"] = {"y": "sin(t)", "x": "cos(t)"}
    task = parse_problem(document).task
    assert task.coordinates == ("x", "y")  # x before y, whatever the file's order
    assert task.redundant_joints == (1,)


def test_tip_jets_shapes_and_values():
    document = minimal()
    document["robot"]["links"].insert(0, {"length": 1.0, "mass_per_length": 1.0})
    document["initial"]["theta"] = [0.1, 0.2, 0.3]
    document["task"]["tip"] = {"x": "2*cos(t)", "y": 0.5}
    t = np.linspace(0.0, 2.0, 7)
    X, Xd, Xdd = parse_problem(document).task.tip_jets(t)
    for array in (X, Xd, Xdd):
        assert array.shape == (2, 7)
    assert_allclose(X, [2 * np.cos(t), np.full(7, 0.5)])
    assert_allclose(Xd, [-2 * np.sin(t), np.zeros(7)])
    assert_allclose(Xdd, [-2 * np.cos(t), np.zeros(7)])


def test_whole_float_integers_and_expression_integers_are_accepted():
    document = minimal()
    document["robot"]["links"][1]["modes"] = 3.0
    document["solver"] = {"max_nodes": "10**4", "arcs": "2*4"}
    problem = parse_problem(document)
    assert problem.robot.links[1].modes == 3 and isinstance(problem.robot.links[1].modes, int)
    assert problem.solver.max_nodes == 10000 and problem.solver.arcs == 8


def test_flexible_yes_is_a_bool():
    text = yaml.safe_dump(minimal()).replace("flexible: true", "flexible: yes")
    assert "flexible: yes" in text
    assert parse_problem(yaml.safe_load(text)).robot.links[1].flexible is True


def test_yaml_1_1_exponent_without_dot_is_read_as_an_expression(tmp_path):
    text = example_text("paper-deflection").replace('"71e9"', "71e9").replace('"50e-12"', "50e-12")
    assert "youngs_modulus: 71e9 " in text
    assert yaml.safe_load(text)["robot"]["links"][1]["youngs_modulus"] == "71e9"  # PyYAML 1.1
    path = tmp_path / "problem.yaml"
    path.write_text(text)
    link = load_problem(path).robot.links[1]
    assert link.youngs_modulus == 71e9 and link.second_moment == 50e-12


def test_scalar_broadcast_of_initial_and_final_values():
    document = minimal()
    document["initial"].update(theta_dot=0.5, phi="1e-3", phi_dot=[0.0, 0.1])
    document["final"] = {"theta_dot": [0, 0], "phi": 0, "phi_dot": 0}
    problem = parse_problem(document)
    assert problem.initial.theta_dot == (0.5, 0.5)
    assert problem.initial.phi == (1e-3, 1e-3) and problem.initial.phi_dot == (0.0, 0.1)
    assert problem.final == Final(None, (0.0, 0.0), (0.0, 0.0), (0.0, 0.0))


def test_all_rigid_arm_has_empty_elastic_vectors():
    document = minimal()
    document["robot"]["links"][1] = {"length": 4.0, "mass_per_length": 0.1}
    document["objective"] = {"kind": "joint_velocity"}
    problem = parse_problem(document)
    assert problem.robot.num_elastic == 0
    assert problem.initial.phi == () and problem.initial.phi_dot == ()


# =========================================================================== objective forms


@pytest.mark.parametrize(
    ("C", "expected"),
    [
        ("identity", [[1, 0], [0, 1]]),
        (2.5, [[2.5, 0], [0, 2.5]]),
        ("pi", [[math.pi, 0], [0, math.pi]]),
        ([1, "2"], [[1, 0], [0, 2]]),
        ([[2, 1], [1, 2]], [[2, 1], [1, 2]]),
        ([[1, 1], [1, 1]], [[1, 1], [1, 1]]),  # semidefinite is enough for C
        (0, [[0, 0], [0, 0]]),
    ],
)
def test_c_forms(C, expected):
    document = paper()
    document["objective"]["C"] = C
    assert_allclose(parse_problem(document).objective.C, expected)


@pytest.mark.parametrize(
    ("R", "expected"),
    [(1e-3, [[1e-3]]), ([2e-3], [[2e-3]]), ([[4.0]], [[4.0]]), ("1e-6", [[1e-6]])],
)
def test_r_forms(R, expected):
    document = paper()
    document["objective"]["R"] = R
    assert_allclose(parse_problem(document).objective.R, expected)


def test_joint_velocity_c_is_n_by_n():
    document = paper()
    document["objective"] = {"kind": "joint_velocity", "C": [1, 2]}
    objective = parse_problem(document).objective
    assert objective.C == ((1.0, 0.0), (0.0, 2.0)) and objective.Q is None


def test_custom_q_from_blocks_and_full_matrix():
    document = paper()
    document["objective"] = {"kind": "custom", "Q": {"theta_dot": [1, 2], "phi": "identity"}}
    Q = np.array(parse_problem(document).objective.Q)
    assert Q.shape == (8, 8)
    assert_allclose(np.diag(Q), [0, 0, 1, 2, 1, 1, 0, 0])
    assert_allclose(Q - np.diag(np.diag(Q)), 0)
    document["objective"] = {"kind": "custom", "Q": np.eye(8).tolist(), "R": 1}
    objective = parse_problem(document).objective
    assert objective.C is None and objective.Q == tuple(tuple(row) for row in np.eye(8))


def test_slightly_asymmetric_matrix_is_symmetrised():
    document = paper()
    document["objective"]["C"] = [[1.0, 0.5], [0.5 + 1e-15, 1.0]]
    C = parse_problem(document).objective.C
    assert C[0][1] == C[1][0]


# =========================================================================== error messages


def test_three_mistakes_give_three_lines():
    document = paper()
    document["robot"]["links"][1]["youngs_modulus"] = -71e9
    document["task"]["t_final"] = [2.0]
    document["objective"]["R"] = 0
    assert problems_of(document) == [
        "robot.links[1].youngs_modulus must be > 0 (got -71000000000.0)",
        "task.t_final: expected a number or an expression, got a list",
        "objective.R must be symmetric positive definite (smallest eigenvalue 0)",
    ]


def test_unknown_key_suggests_the_closest():
    document = paper()
    document["robot"]["links"][0]["lenght"] = document["robot"]["links"][0].pop("length")
    assert problems_of(document) == [
        "robot.links[0].lenght: unknown key (did you mean 'length'?)",
        "robot.links[0].length is required",
    ]


def test_unknown_key_without_a_close_match_lists_the_valid_keys():
    document = paper()
    document["output"] = {"zzz": 1}
    assert only_problem(document) == (
        "output.zzz: unknown key (valid keys: dir, plots, animate, residual_periods, samples)"
    )


def test_unknown_top_level_and_non_string_keys():
    document = paper()
    document["robto"] = {}
    document[3] = 4
    assert problems_of(document) == [
        "robto: unknown key (did you mean 'robot'?)",
        "3: unknown key (valid keys: name, robot, task, initial, final, objective, solver, output, "
        "limits)",
    ]


def _set(document, path, value):
    """Set document[...path] = value; the path is a tuple of keys and indices."""
    target = document
    for key in path[:-1]:
        target = target[key]
    target[path[-1]] = value
    return document


@pytest.mark.parametrize(
    ("path", "value", "match"),
    [
        # numbers and types
        (
            ("robot", "links", 0, "length"),
            True,
            r"^robot\.links\[0\]\.length: expected a number or an expression, got a bool$",
        ),
        (
            ("robot", "links", 0, "length"),
            -2,
            r"^robot\.links\[0\]\.length must be > 0 \(got -2\.0\)$",
        ),
        (
            ("robot", "links", 0, "length"),
            "2*foo",
            r"^robot\.links\[0\]\.length: 'foo' is not allowed in an expression \(allowed: ",
        ),
        (
            ("robot", "links", 0, "length"),
            "2*t",
            r"^robot\.links\[0\]\.length: t is not allowed here: t is"
            r" only allowed in task\.tip expressions$",
        ),
        (
            ("robot", "links", 0, "length"),
            "1/0",
            r"^robot\.links\[0\]\.length: '1/0' is not a finite number \(division by zero\)$",
        ),
        (
            ("robot", "links", 0, "length"),
            math.nan,
            r"^robot\.links\[0\]\.length: nan is not a finite number$",
        ),
        (("robot", "links", 0, "length"), {"a": 1}, r"got a mapping$"),
        (
            ("robot", "links", 1, "modes"),
            2.5,
            r"^robot\.links\[1\]\.modes: expected a whole number, got 2\.5$",
        ),
        (
            ("robot", "links", 1, "modes"),
            0,
            r"^robot\.links\[1\]\.modes must be between 1 and 20 \(got 0\)$",
        ),
        (("robot", "links", 1, "modes"), 10**6, r"must be between 1 and 20 \(got 1000000\)$"),
        (
            ("robot", "links", 1, "flexible"),
            "yes please",
            r"^robot\.links\[1\]\.flexible: expected true or false, got a string$",
        ),
        (
            ("robot", "links", 1, "discretization"),
            "fd",
            r"^robot\.links\[1\]\.discretization: expected one of modes, fem, got 'fd'$",
        ),
        (
            ("robot", "links", 1, "damping_ratio"),
            1,
            r"^robot\.links\[1\]\.damping_ratio must be >= 0 and < 1 \(got 1\.0\)$",
        ),
        (
            ("robot", "links", 1, "joint_damping"),
            -1,
            r"^robot\.links\[1\]\.joint_damping must be >= 0 \(got -1\.0\)$",
        ),
        (
            ("robot", "links", 1, "elements"),
            4,
            r"^robot\.links\[1\]\.elements: only for discretization: fem$",
        ),
        (
            ("robot", "links", 0, "modes"),
            2,
            r"^robot\.links\[0\]\.modes: only for flexible links \(this one is rigid\)$",
        ),
        (
            ("robot", "links", 0, "damping_ratio"),
            0.1,
            r"^robot\.links\[0\]\.damping_ratio: only for flexible links",
        ),
        (
            ("robot", "links", 0, "mass_per_length"),
            1,
            r"^robot\.links\[0\]: give either density and area or mass_per_length, not both$",
        ),
        (("robot", "links"), [], r"^robot\.links must have at least one link$"),
        (
            ("robot", "links"),
            {"length": 1},
            r"^robot\.links: expected a list of links, got a mapping$",
        ),
        (("robot", "links", 0), 3, r"^robot\.links\[0\]: expected a mapping, got an integer$"),
        (("robot", "gravity"), -9.81, r"^robot\.gravity must be >= 0 \(got -9\.81\)$"),
        (("robot", "payload"), {"mass": -1}, r"^robot\.payload\.mass must be >= 0 \(got -1\.0\)$"),
        (("robot", "payload"), {"inertia": "x"}, r"^robot\.payload\.inertia: 'x' is not allowed"),
        (("robot",), [1], r"^robot: expected a mapping, got a list$"),
        # task
        (("task", "t_final"), 0, r"^task\.t_final must be > 0 \(got 0\.0\)$"),
        (
            ("task", "t_final"),
            [2],
            r"^task\.t_final: expected a number or an expression, got a list$",
        ),
        (("task", "tip"), "2*cos(t)", r"^task\.tip: expected a mapping, got a string$"),
        (("task", "tip"), {}, r"^task\.tip must constrain at least one of x, y$"),
        (
            ("task", "tip"),
            {"x": "2*cos(t)", "y": "sin(t)"},
            r"^task\.tip: the arm has 2 joints and the task constrains"
            r" 2 coordinates: there is no redundancy$",
        ),
        (
            ("task", "tip"),
            {
                "x": "2*cos(t",
            },
            r"^task\.tip\.x: '2\*cos\(t' is not a valid expression",
        ),
        (
            ("task", "tip"),
            {"x": "os.system(t)"},
            r"^task\.tip\.x: attribute access 'os\.system' is not allowed",
        ),
        (
            ("task", "tip"),
            {"x": "log(t)"},
            r"^task\.tip\.x: its value is not finite at t = 0 \(on \[0, t_final\]\)$",
        ),
        (
            ("task", "tip"),
            {"x": "sqrt(t)"},
            r"^task\.tip\.x: its first derivative is not finite at t = 0",
        ),
        (("task", "tip"), {"x": "1/(t - 1)"}, r"^task\.tip\.x: its value is not finite at t = 1 "),
        (("task", "tip"), {"z": "t"}, r"^task\.tip\.z: unknown key \(valid keys: x, y\)"),
        (
            ("task", "tip_point"),
            "soft",
            r"^task\.tip_point: expected one of rigid, elastic, got 'soft'$",
        ),
        (
            ("task", "redundant_joints"),
            [3],
            r"^task\.redundant_joints\[0\] must be between 1 and 2 \(got 3\)$",
        ),
        (
            ("task", "redundant_joints"),
            [1, 2],
            r"^task\.redundant_joints: expected 1 index \(n - s = 1\), got 2$",
        ),
        (
            ("task", "redundant_joints"),
            [1.5],
            r"^task\.redundant_joints\[0\]: expected a whole number, got 1\.5$",
        ),
        (
            ("task", "redundant_joints"),
            [],
            r"^task\.redundant_joints: expected 1 index \(n - s = 1\), got 0$",
        ),
        # initial and final
        (
            ("initial", "theta"),
            [1.0],
            r"^initial\.theta: expected 2 values \(one per joint\), got 1$",
        ),
        (("initial", "theta"), 1.0, r"^initial\.theta: expected a list of numbers, got a number$"),
        (("initial", "theta"), [1.0, "t"], r"^initial\.theta\[1\]: t is not allowed here"),
        (
            ("initial", "phi"),
            [0.0],
            r"^initial\.phi: expected 2 values \(one per elastic coordinate\), got 1$",
        ),
        (
            ("initial", "phi_dot"),
            {"a": 0},
            r"^initial\.phi_dot: expected a list of numbers or one number for all, got a mapping$",
        ),
        (
            ("initial", "consistency"),
            "loose",
            r"^initial\.consistency: expected one of project, strict, got 'loose'$",
        ),
        (
            ("final",),
            {"theta_dot": [0, 0, 0]},
            r"^final\.theta_dot: expected 2 values \(one per joint\), got 3$",
        ),
        (
            ("final",),
            {"phi": [True, 0]},
            r"^final\.phi\[0\]: expected a number or an expression, got a bool$",
        ),
        (
            ("final",),
            {"theta_ddot": 0},
            r"^final\.theta_ddot: unknown key \(did you mean 'theta_dot'\?\)$",
        ),
        (("final",), [0], r"^final: expected a mapping, got a list$"),
        # objective
        (
            ("objective", "kind"),
            "energy",
            r"^objective\.kind: expected one of deflection, joint_velocity, custom, time, "
            r"got 'energy'$",
        ),
        (
            ("objective", "C"),
            [[1, 2], [0, 1]],
            r"^objective\.C must be symmetric \(positive semidefinite\)$",
        ),
        (
            ("objective", "C"),
            [[1, 2], [2, 1]],
            r"^objective\.C must be symmetric positive semidefinite \(smallest eigenvalue -1\)$",
        ),
        (
            ("objective", "C"),
            -1,
            r"^objective\.C must be symmetric positive semidefinite \(smallest eigenvalue -1\)$",
        ),
        (("objective", "C"), [1, 2, 3], r"^objective\.C: expected 2 diagonal values, got 3$"),
        (("objective", "C"), [[1, 0]], r"^objective\.C: expected a 2x2 matrix, got 1 rows$"),
        (("objective", "C"), [[1, 0], [0]], r"^objective\.C\[1\]: expected 2 values, got 1$"),
        (("objective", "C"), [[1, 0], [0, "q"]], r"^objective\.C\[1\]\[1\]: 'q' is not allowed"),
        (
            ("objective", "C"),
            [1, [0]],
            r"^objective\.C: expected a diagonal list or a full"
            r" matrix \(a list of rows\), got a mix$",
        ),
        (
            ("objective", "C"),
            {"theta": 1},
            r"^objective\.C: expected 'identity', a number, a diagonal"
            r" list or a full matrix, got a mapping$",
        ),
        (("objective", "C"), "eye", r"^objective\.C: 'eye' is not allowed in an expression"),
        (
            ("objective", "Q"),
            [[1]],
            r"^objective\.Q: only for kind: custom \(kind is deflection; use C\)$",
        ),
        (
            ("objective", "R"),
            0,
            r"^objective\.R must be symmetric positive definite \(smallest eigenvalue 0\)$",
        ),
        (
            ("objective", "R"),
            -1e-6,
            r"^objective\.R must be symmetric positive definite \(smallest eigenvalue -1e-06\)$",
        ),
        (("objective", "R"), [1, 1], r"^objective\.R: expected 1 diagonal values, got 2$"),
        (
            ("objective", "R"),
            [[1e308, 1e308], [1e308, 1e308]],
            r"^objective\.R: expected a 1x1 matrix, got 2 rows$",
        ),
        # solver, output, name
        (
            ("solver",),
            {"method": "newton"},
            r"^solver\.method: expected one of auto, collocation, shooting, got 'newton'$",
        ),
        (("solver",), {"tol": 1}, r"^solver\.tol must be > 0 and < 1 \(got 1\.0\)$"),
        (
            ("solver",),
            {"max_nodes": 5},
            r"^solver\.max_nodes must be >= 600: every step of the continuation in R is given at "
            r"least 600 nodes, .* \(got 5\)$",
        ),
        (
            ("solver",),
            {"tol": 1e-15},
            r"^solver\.tol must be at least 2\.22e-14, 100 machine epsilons: .* \(got 1e-15\)$",
        ),
        (("solver",), {"arcs": 0}, r"^solver\.arcs must be >= 1 \(got 0\)$"),
        (
            ("solver",),
            {"continuation": "sometimes"},
            r"^solver\.continuation: expected auto, off or a"
            r" non-empty list of R scalings, got a string$",
        ),
        (
            ("solver",),
            {"continuation": []},
            r"^solver\.continuation: expected auto, off or a non-empty list",
        ),
        (
            ("solver",),
            {"continuation": [1e3, -1]},
            r"^solver\.continuation\[1\] must be > 0 \(got -1\.0\)$",
        ),
        (
            ("solver",),
            {"metod": "auto"},
            r"^solver\.metod: unknown key \(did you mean 'method'\?\)$",
        ),
        (("output",), {"dir": 3}, r"^output\.dir: expected a string, got an integer$"),
        (
            ("output",),
            {"dir": " "},
            r"^output\.dir must not be empty \(use null for the default\)$",
        ),
        (("output",), {"plots": "no"}, r"^output\.plots: expected true or false, got a string$"),
        (("output",), {"animate": 1}, r"^output\.animate: expected true or false, got an integer$"),
        (
            ("name",),
            "my problem",
            r"^name must be a folder name of letters, digits, '-',"
            r" '_' and '\.' \(got 'my problem'\)$",
        ),
        (("name",), "../up", r"^name must be a folder name"),
        (("name",), "..", r"^name must be a folder name"),
        (("name",), 12, r"^name: expected a string, got an integer$"),
    ],
)
def test_one_mistake_one_message(path, value, match):
    with pytest.raises(ConfigError, match=match) as info:
        parse_problem(_set(paper(), path, value))
    assert len(info.value.problems) == 1, info.value.problems


@pytest.mark.parametrize(
    ("edit", "match"),
    [
        (
            lambda d: d["robot"]["links"][1].pop("area"),
            r"^robot\.links\[1\]\.area is required with density \(or give mass_per_length\)$",
        ),
        (
            lambda d: d["robot"]["links"][1].pop("density"),
            r"^robot\.links\[1\]\.density is required with area",
        ),
        (
            lambda d: [d["robot"]["links"][1].pop(k) for k in ("area", "density")],
            r"^robot\.links\[1\]: the mass is missing: give density and area, or mass_per_length$",
        ),
        (
            lambda d: d["robot"]["links"][1].pop("second_moment"),
            r"^robot\.links\[1\]\.second_moment is required for a flexible link$",
        ),
        (
            lambda d: d["robot"]["links"][1].update(discretization="fem", elements=1, modes=3),
            r"^robot\.links\[1\]\.modes must be <= 2 \* elements = 2"
            r" with discretization: fem \(got 3\)$",
        ),
        (
            lambda d: d["robot"]["links"][0].update(area="1e4", density="1e6"),
            r"^robot\.links\[0\]: density \* area must be between 1e-18 kg/m and 1e\+08 kg/m"
            r" \(the range of mass_per_length; got 10000000000\.0\)$",
        ),
        (lambda d: d.pop("task"), r"^task is required$"),
        (lambda d: d["task"].pop("t_final"), r"^task\.t_final is required$"),
        (lambda d: d["task"].pop("tip"), r"^task\.tip is required$"),
        (lambda d: d["initial"].pop("theta"), r"^initial\.theta is required$"),
        (
            lambda d: d["objective"].update(kind="custom", Q=0),
            r"^objective\.C: only for kinds deflection and joint_velocity \(use Q\)$",
        ),
        (
            lambda d: d["objective"].update(kind="custom", C=None),
            r"^objective\.Q is required for kind: custom$",
        ),
        (
            lambda d: d["objective"].update(kind="custom", C=None, Q={"phi": [1, -1]}),
            r"^objective\.Q\.phi must be symmetric positive"
            r" semidefinite \(smallest eigenvalue -1\)$",
        ),
        (
            lambda d: d["objective"].update(kind="custom", C=None, Q={"tehta": 1}),
            r"^objective\.Q\.tehta: unknown key \(did you mean 'theta'\?\)$",
        ),
        (
            lambda d: d["objective"].update(kind="custom", C=None, Q=[1, 2]),
            r"^objective\.Q: expected 8 diagonal values, got 2$",
        ),
        (
            lambda d: d["robot"]["links"][1].update(
                flexible=False,
                youngs_modulus=None,
                second_moment=None,
                modes=None,
                damping_ratio=None,
            ),
            r"^objective\.kind: deflection needs a flexible link \(the arm has none\)$",
        ),
    ],
)
def test_one_edit_one_message(edit, match):
    document = paper()
    edit(document)
    with pytest.raises(ConfigError, match=match) as info:
        parse_problem(document)
    assert len(info.value.problems) == 1, info.value.problems


def test_flexible_only_keys_on_a_rigid_link_are_each_reported():
    document = paper()
    document["robot"]["links"][1]["flexible"] = False
    assert problems_of(document) == [
        f"robot.links[1].{key}: only for flexible links (this one is rigid)"
        for key in ("youngs_modulus", "second_moment", "modes", "damping_ratio")
    ]


def test_length_true_is_not_a_number_but_flexible_yes_is_a_bool():
    text = example_text("paper-deflection").replace("length: 2.0", "length: yes")
    with pytest.raises(
        ConfigError,
        match=r"^robot\.links\[0\]\.length: expected a number or an expression, got a bool$",
    ):
        parse_problem(yaml.safe_load(text))


def test_missing_sections_are_reported_once_each():
    assert problems_of({}) == ["robot is required", "task is required", "initial is required"]


def test_no_cascade_from_a_broken_robot():
    document = paper()
    document["robot"]["links"] = "two links"
    assert problems_of(document) == ["robot.links: expected a list of links, got a string"]


def test_problems_in_every_section_are_all_reported():
    document = paper()
    document["name"] = "a/b"
    document["robot"]["gravity"] = -1
    document["task"]["tip_point"] = "tip"
    document["initial"]["consistency"] = "maybe"
    document["final"] = {"phi": [1]}
    document["objective"]["kind"] = "energy"
    document["solver"] = {"tol": 0}
    document["output"] = {"plots": "sure"}
    problems = problems_of(document)
    assert [line.split(" ")[0].split(":")[0] for line in problems] == [
        "name",
        "robot.gravity",
        "task.tip_point",
        "initial.consistency",
        "final.phi",
        "objective.kind",
        "solver.tol",
        "output.plots",
    ]


@pytest.mark.parametrize("document", [None, [], "robot", 3])
def test_document_must_be_a_mapping(document):
    with pytest.raises(ConfigError, match=r"^<dict>: expected a mapping with robot, task, initial"):
        parse_problem(document)


def test_continuation_off_from_yaml_1_1_bool():
    document = paper()
    document["solver"] = yaml.safe_load("continuation: off")
    assert document["solver"]["continuation"] is False
    assert parse_problem(document).solver.continuation == "off"
    document["solver"] = {"continuation": [1e4, "1e2", 1]}
    assert parse_problem(document).solver.continuation == (1e4, 1e2, 1.0)


# =========================================================================== files


def test_load_problem_missing_file(tmp_path):
    path = tmp_path / "nope.yaml"
    with pytest.raises(ConfigError, match=r"nope\.yaml: no such file$") as info:
        load_problem(path)
    assert info.value.source == str(path)


def test_load_problem_folder(tmp_path):
    with pytest.raises(ConfigError, match=r": is a folder, not a problem file$"):
        load_problem(tmp_path)


def test_load_problem_not_utf8(tmp_path):
    path = tmp_path / "latin.yaml"
    path.write_bytes(b"name: caf\xe9\n")
    with pytest.raises(ConfigError, match=r"latin\.yaml: is not UTF-8 text$"):
        load_problem(path)


def test_yaml_syntax_error_has_file_and_line(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text("robot:\n  links:\n    - length: 2.0\n   bad: [\n")
    with pytest.raises(ConfigError, match=r"bad\.yaml:4:\d+: invalid YAML: "):
        load_problem(path)


def test_duplicate_yaml_key_is_an_error(tmp_path):
    path = tmp_path / "dup.yaml"
    path.write_text(example_text("paper-deflection") + "task: {t_final: 3}\n")
    with pytest.raises(ConfigError, match=r"dup\.yaml:\d+:1: invalid YAML: duplicate key 'task'$"):
        load_problem(path)


def test_yaml_merge_keys_still_work(tmp_path):
    # ``<<:`` overrides a merged key on purpose: that is not a duplicate.
    path = tmp_path / "merge.yaml"
    path.write_text(
        "robot:\n"
        "  links:\n"
        "    - &link {length: 2.0, density: 2710.0, area: 1.0e-4}\n"
        "    - {<<: *link, length: 4.0}\n"
        "task: {t_final: 2, tip: {x: 2*cos(t)}}\n"
        "initial: {theta: [1.0, 0.3]}\n"
        "objective: {kind: joint_velocity}\n"
    )
    links = load_problem(path).robot.links
    assert (links[0].length, links[1].length) == (2.0, 4.0)
    assert links[1].area == 1.0e-4


def test_empty_file_is_reported(tmp_path):
    path = tmp_path / "empty.yaml"
    path.write_text("# nothing\n")
    with pytest.raises(ConfigError, match=r"empty\.yaml: expected a mapping .* got null$"):
        load_problem(path)


def test_error_source_is_the_file(tmp_path):
    path = tmp_path / "p.yaml"
    document = paper()
    document["task"]["t_final"] = -1
    path.write_text(yaml.safe_dump(document))
    with pytest.raises(ConfigError, match=r"^task\.t_final must be > 0 \(got -1\.0\)$") as info:
        load_problem(path)
    assert info.value.source == str(path)


# =========================================================================== round trips


def _variants():
    yield "minimal", minimal()
    for name in EXAMPLES:
        yield name, yaml.safe_load(example_text(name))
    document = paper()
    document["objective"] = {"kind": "custom", "Q": {"phi": [1, 2], "theta": 1e-3}, "R": [[2e-6]]}
    document["final"] = {"theta_dot": 0, "phi": [0, 0]}
    document["solver"] = {"continuation": [1e3, 1], "arcs": 5, "method": "shooting"}
    document["output"] = {"dir": "out/here", "plots": False, "animate": True}
    document["robot"]["links"][1].update(discretization="fem", elements=3, modes=2)
    document["robot"]["payload"] = {"mass": 0.5, "inertia": "1e-3"}
    document["task"]["tip_point"] = "elastic"
    document["limits"] = {
        "torque": [5, [None, 3.5]],
        "joint_velocity": 2.0,
        "joint_angle": [[-1, "pi"], None],
        "acceleration": [None],
        "tip_deflection": [0.05],
    }
    yield "everything", document


@pytest.mark.parametrize(("label", "document"), list(_variants()))
def test_round_trip_through_dict_and_yaml(label, document):
    problem = parse_problem(document)
    again = parse_problem(problem.to_dict())
    assert again == problem
    assert load_yaml_problem(dump_problem(problem)) == problem
    assert dump_problem(again) == dump_problem(problem)


def load_yaml_problem(text):
    return parse_problem(yaml.safe_load(text))


def _assert_builtin(value, path="document"):
    if isinstance(value, dict):
        for key, item in value.items():
            assert type(key) is str, path
            _assert_builtin(item, f"{path}.{key}")
    elif isinstance(value, list):
        for i, item in enumerate(value):
            _assert_builtin(item, f"{path}[{i}]")
    else:
        assert value is None or type(value) in (bool, int, float, str), (path, type(value))


@pytest.mark.parametrize(("label", "document"), list(_variants()))
def test_to_dict_holds_only_builtin_types(label, document):
    _assert_builtin(parse_problem(document).to_dict())


def test_dump_keeps_tip_expressions_as_text():
    text = dump_problem(parse_problem(paper()))
    assert "x: 2*cos(t)" in text
    assert text.startswith("# flexbvp problem with every default filled in\n")
    assert "theta: [1.0471975511965976, 0.27]" in text


def test_problem_is_a_kw_only_dataclass():
    problem = parse_problem(minimal())
    rebuilt = Problem(
        name=problem.name,
        robot=problem.robot,
        task=problem.task,
        initial=problem.initial,
        objective=problem.objective,
    )
    assert rebuilt == problem


# =========================================================================== random documents

_KEYS = [
    "name",
    "robot",
    "task",
    "initial",
    "final",
    "objective",
    "solver",
    "output",
    "links",
    "gravity",
    "payload",
    "mass",
    "inertia",
    "length",
    "mass_per_length",
    "density",
    "area",
    "flexible",
    "youngs_modulus",
    "second_moment",
    "modes",
    "discretization",
    "elements",
    "damping_ratio",
    "joint_damping",
    "t_final",
    "tip",
    "tip_point",
    "redundant_joints",
    "x",
    "y",
    "theta",
    "theta_dot",
    "phi",
    "phi_dot",
    "consistency",
    "kind",
    "C",
    "Q",
    "R",
    "method",
    "tol",
    "max_nodes",
    "continuation",
    "arcs",
    "dir",
    "plots",
    "animate",
    "lenght",
    "",
]
_WORDS = [
    "71e9",
    "pi/3",
    "2*cos(t)",
    "t",
    "identity",
    "auto",
    "off",
    "fem",
    "modes",
    "custom",
    "deflection",
    "joint_velocity",
    "project",
    "strict",
    "rigid",
    "elastic",
    "1e400",
    "9**9**9",
    "__import__('os')",
    "log(0)",
    "sqrt(t)",
    "x",
    "",
]
_SCALARS = st.one_of(
    st.none(),
    st.booleans(),
    st.integers(),
    st.floats(),
    st.sampled_from(_WORDS),
    st.text(max_size=12),
)
_VALUES = st.recursive(
    _SCALARS,
    lambda children: (
        st.lists(children, max_size=4)
        | st.dictionaries(
            st.sampled_from(_KEYS) | st.integers() | st.text(max_size=6), children, max_size=5
        )
    ),
    max_leaves=25,
)

_RANDOM = settings(
    derandomize=True,
    max_examples=200,
    deadline=None,
    suppress_health_check=[HealthCheck.too_slow, HealthCheck.data_too_large],
)


def _parse_or_config_error(document):
    try:
        problem = parse_problem(document)
    except ConfigError as error:
        assert error.problems and all(isinstance(line, str) and line for line in error.problems)
        return None
    assert isinstance(problem, Problem)
    assert parse_problem(problem.to_dict()) == problem
    return problem


@_RANDOM
@given(_VALUES)
def test_random_values_parse_or_raise_config_error(document):
    _parse_or_config_error(document)


@_RANDOM
@given(st.fixed_dictionaries({}, optional={key: _VALUES for key in _KEYS[:8]}))
def test_random_sections_parse_or_raise_config_error(document):
    _parse_or_config_error(document)


def _paths(value, prefix=()):
    """Every (path, container) position in a document, for mutating it."""
    yield prefix
    if isinstance(value, dict):
        for key, item in value.items():
            yield from _paths(item, (*prefix, key))
    elif isinstance(value, list):
        for i, item in enumerate(value):
            yield from _paths(item, (*prefix, i))


@_RANDOM
@given(st.data())
def test_random_mutations_of_the_paper_example(data):
    document = paper()
    for _ in range(data.draw(st.integers(1, 3))):
        positions = [p for p in _paths(document) if p]
        path = data.draw(st.sampled_from(positions))
        parent = document
        for key in path[:-1]:
            parent = parent[key]
        action = data.draw(st.sampled_from(["replace", "delete", "insert"]))
        if action == "replace":
            parent[path[-1]] = data.draw(_VALUES)
        elif action == "delete":
            del parent[path[-1]]
        elif isinstance(parent, dict):
            parent[data.draw(st.sampled_from(_KEYS))] = data.draw(_VALUES)
        else:
            parent.insert(path[-1], data.draw(_VALUES))
    _parse_or_config_error(document)


@_RANDOM
@given(st.data())
def test_random_numbers_in_the_paper_example(data):
    document = paper()
    numeric = [
        p
        for p in _paths(document)
        if p
        and isinstance(_get(document, p), (int, float, str))
        and not isinstance(_get(document, p), bool)
    ]
    for path in data.draw(st.lists(st.sampled_from(numeric), min_size=1, max_size=4)):
        _set(document, path, data.draw(st.floats() | st.integers() | st.sampled_from(_WORDS)))
    _parse_or_config_error(document)


def _get(document, path):
    for key in path:
        document = document[key]
    return document


def test_public_names():
    import flexbvp.config

    assert sorted(flexbvp.config.__all__) == [
        "Final", "Initial", "Link", "MAX_ELEMENTS", "MAX_FILE_BYTES", "MAX_MODES",
        "MAX_NATURAL_FREQUENCY", "Objective", "Output", "Payload", "Problem", "RANGES", "Robot",
        "Solver", "Task", "dump_problem", "load_problem", "parse_problem", "parse_problem_text",
    ]  # fmt: skip
    for name in flexbvp.config.__all__:
        assert getattr(flexbvp.config, name) is not None
