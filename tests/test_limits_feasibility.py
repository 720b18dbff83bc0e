"""The limits against what is known before a solve (flexbvp.limits.feasibility, run by
``preflight``): a start or an asked final state outside a limit, and a tip path the rigid arm
cannot follow inside the joint ranges, each refused with one line naming the limit and the time.

Oracles, each in closed form:

- the start of problem 1 projected onto ``x = 2``: ``2 cos(pi/3) + 4 cos(pi/3 + theta_2) = 2``,
  so ``theta_2 = acos(1/4) - pi/3``; its modes are normalised to a unit tip value
  (docs/model.md), so the tip deflection of link 2 is the sum of its elastic coordinates;
- a chain whose elbow angles are held in ``[a, b]`` (0 <= a < b <= pi) with joint 1 free reaches
  every direction up to the distance its straightest allowed shape gives,
  ``|L_1 + L_2 e^{i a}|`` for two links and ``|1 + e^{i a} + e^{2 i a}|`` for three unit links
  (each term of ``|.|^2`` is a cosine largest at the smallest angle), so a tip path moving
  outwards leaves the ranges when it crosses that distance;
- two unit links with ``|theta_1| <= a`` and ``|theta_2| <= b`` (a + b <= pi/2) reach
  ``y <= sin a + sin(a + b)`` at most.
"""

from __future__ import annotations

import copy
import math
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from flexbvp.config import parse_problem
from flexbvp.config.schema import Limits
from flexbvp.examples import example_text
from flexbvp.exceptions import ConfigError
from flexbvp.limits.feasibility import closest_rigid_configurations, path_problems, rigid_tip
from flexbvp.model.arm import Arm
from flexbvp.planner import preflight

ROOT = Path(__file__).resolve().parents[1]
_PAPER = yaml.safe_load(example_text("paper-deflection"))
SAMPLES = 2001  # the times of [0, tf] the path check samples


def paper(limits, **changes) -> dict:
    document = copy.deepcopy(_PAPER)
    document["limits"] = limits
    for section, values in changes.items():
        document.setdefault(section, {}).update(values)
    return document


def refusals(document) -> list[str]:
    with pytest.raises(ConfigError) as info:
        preflight(parse_problem(document))
    return info.value.problems


def first_time(line: str) -> float:
    return float(re.search(r"at t = ([0-9.e+-]+) s", line)[1])


# =========================================================================== the start and the end


def test_a_start_outside_a_joint_range_names_the_limit_the_value_and_the_time():
    projected = math.acos(0.25) - math.pi / 3  # theta_2 once on x(0) = 2 (see the module doc)
    assert refusals(paper({"joint_angle": [None, [-0.2, 0.2]]})) == [
        f"limits.joint_angle[1]: the start projected onto the path has theta_2 = "
        f"{projected:.6g} rad at t = 0 s, outside [-0.2, 0.2] rad"
    ]


def test_a_start_outside_a_velocity_and_a_deflection_limit():
    document = paper(
        {"joint_velocity": [[0.1, 1.0], None], "tip_deflection": [0.02]},
        initial={"phi": [0.03, 0.01]},
    )
    assert refusals(document) == [
        "limits.joint_velocity[0]: the start projected onto the path has theta_dot_1 = 0 rad/s "
        "at t = 0 s, outside [0.1, 1] rad/s",
        # unit-tip modes: w_2(L_2) = 0.03 + 0.01
        "limits.tip_deflection[0]: the start projected onto the path has the tip deflection of "
        "link 2 = 0.04 m at t = 0 s, outside [-0.02, 0.02] m",
    ]


def test_a_start_on_the_bound_is_inside():
    projected = math.acos(0.25) - math.pi / 3
    document = paper({"joint_angle": [None, [-1.0, projected]], "joint_velocity": [[0, 1], None]})
    preflight(parse_problem(document))


def test_an_asked_final_state_outside_a_limit():
    document = paper({"tip_deflection": [[None, 0.05]]}, final={"phi": 0.03})
    assert refusals(document) == [
        "limits.tip_deflection[0]: final.phi asks for the tip deflection of link 2 = 0.06 m at "
        "t_final = 2 s, outside (-inf, 0.05] m"
    ]


def test_torque_and_acceleration_limits_are_left_to_the_solve():
    # both depend on the control, which only the solve chooses: however tight, not refused here
    document = paper({"torque": [1e-9, 1e-9], "acceleration": [1e-9]})
    assert preflight(parse_problem(document)).x0.shape == (8,)


# =========================================================================== the path in the ranges


def _outward(elbow_range, speed=1.5) -> dict:
    """Problem 1's arm with its tip on ``x = 2 + speed t`` and the elbow in ``elbow_range``;
    joint 2 kept as given (redundant) and joint 1 projected, so the start is inside."""
    return paper(
        {"joint_angle": [None, elbow_range]},
        task={"tip": {"x": f"2 + {speed}*t"}, "redundant_joints": [2]},
        initial={"theta": [1.0, 1.7]},
    )


def test_a_path_the_rigid_arm_cannot_follow_inside_the_elbow_range():
    # x reaches |L_1 + L_2 e^{1.6 i}| = sqrt(20 + 16 cos 1.6) when theta_2 = 1.6, its lowest
    reach = math.sqrt(20 + 16 * math.cos(1.6))
    crossing = (reach - 2) / 1.5
    (line,) = refusals(_outward([1.6, 2.5]))
    assert line.startswith(
        "limits.joint_angle: no configuration of the rigid arm inside the joint ranges puts the "
        "tip on the path at t = "
    )
    assert line.endswith("m off")
    assert "with theta_2 at its bound 1.6 rad (limits.joint_angle[1])" in line
    assert crossing <= first_time(line) <= crossing + 2.0 / (SAMPLES - 1) + 1e-4  # one sample


def test_a_path_inside_the_elbow_range_is_accepted():
    # sqrt(20 + 16 cos 1.0) = 5.35 m > 5 m, the farthest point of the path
    preflight(parse_problem(_outward([1.0, 2.5])))


def _flexbvp_check(folder: Path, document: dict) -> subprocess.CompletedProcess:
    """``flexbvp check problem.yaml`` as a user runs it, in ``folder``, on ``document``."""
    path = folder / "problem.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "flexbvp", "check", str(path)],
        capture_output=True,
        text=True,
        cwd=folder,
        env=env,
        check=False,
        timeout=600,
    )


def test_flexbvp_check_refuses_the_path_and_writes_nothing(tmp_path):
    run = _flexbvp_check(tmp_path, _outward([1.6, 2.5]))
    assert (run.returncode, run.stdout) == (2, "")
    lines = [line for line in run.stderr.splitlines() if line.startswith("error: ")]
    assert len(lines) == 1 and lines[0].startswith("error: limits.joint_angle: no configuration")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["problem.yaml"]


def _limits(joint_angle) -> Limits:
    return Limits(joint_angle=tuple(joint_angle))


class _Task:
    """A task as path_problems reads it: coordinates, t_final and the tip path's values."""

    path_parameter = "t"

    def __init__(self, t_final, **paths):
        self.t_final = t_final
        self.coordinates = tuple(c for c in ("x", "y") if c in paths)
        self._paths = [paths[c] for c in self.coordinates]

    def tip_jets(self, t):
        X = np.stack([path(t) for path in self._paths])
        return X, None, None


def test_three_links_on_both_coordinates_leave_their_elbow_ranges():
    # two elbows in [0.5, pi], joint 1 free; the straightest shape reaches
    # D = |1 + e^{0.5 i} + e^{i}| and the tip moves out along a turning ray
    reach = math.sqrt(3 + 4 * math.cos(0.5) + 2 * math.cos(1.0))
    task = _Task(
        1.0,
        x=lambda t: (2.5 + 0.4 * t) * np.cos(2 * t),
        y=lambda t: (2.5 + 0.4 * t) * np.sin(2 * t),
    )
    (line,) = path_problems(_limits([None, (0.5, math.pi), (0.5, math.pi)]), task, [1, 1, 1])
    crossing = (reach - 2.5) / 0.4
    assert crossing <= first_time(line) <= crossing + 1.0 / (SAMPLES - 1) + 1e-4
    assert "theta_2 at its bound 0.5 rad" in line and "theta_3 at its bound 0.5 rad" in line
    # the same path, ending before the crossing, is accepted
    shorter = _Task(0.6, x=task._paths[0], y=task._paths[1])
    assert path_problems(_limits([None, (0.5, math.pi), (0.5, math.pi)]), shorter, [1, 1, 1]) == []


def test_a_y_path_beyond_what_both_bounded_joints_allow():
    # |theta_1| <= 0.4, |theta_2| <= 0.6: y <= sin 0.4 + sin 1.0
    highest = math.sin(0.4) + math.sin(1.0)
    task = _Task(2.0, y=lambda t: 0.8 * t)
    (line,) = path_problems(_limits([0.4, 0.6]), task, [1, 1])
    crossing = highest / 0.8
    assert crossing <= first_time(line) <= crossing + 2.0 / (SAMPLES - 1) + 1e-4
    assert "y = " in line


def test_closest_configurations_lie_in_the_box_and_on_the_reachable_targets():
    # a ring of targets at 1.5 m around a two-unit-link arm, elbow in [0.3, 2.0], shoulder in
    # [-1, 2]: the targets whose direction the shoulder range can turn to are on the path
    rng = np.random.default_rng(1)
    angles = rng.uniform(-np.pi, np.pi, 200)
    targets = 1.5 * np.stack([np.cos(angles), np.sin(angles)], axis=1)
    lo, hi = np.array([-1.0, 0.3]), np.array([2.0, 2.0])
    best, miss = closest_rigid_configurations(targets[:50], lo, hi, [1.0, 1.0], [0, 1])
    assert np.all(best >= lo) and np.all(best <= hi)
    # elbow for |X| = 1.5: cos theta_2 = (1.5^2 - 2) / 2; the tip direction is
    # theta_1 + theta_2 / 2, so the reachable directions are [-1, 2] + theta_2 / 2
    elbow = math.acos((1.5**2 - 2) / 2)
    direction = np.angle(np.exp(1j * (angles[:50] - elbow / 2)))  # theta_1 that is needed
    reachable = (direction >= -1 + 1e-6) & (direction <= 2 - 1e-6)
    solved = miss <= 1e-6 * 2
    # up to the first target off the path (the rest are not searched), the two agree
    first_off = int(np.argmax(~reachable)) if not reachable.all() else len(reachable)
    assert np.array_equal(solved[:first_off], reachable[:first_off])
    assert not solved[first_off] if first_off < len(reachable) else True


def test_the_rigid_tip_is_the_arm_models_undeflected_tip():
    # the generated kinematics of the three-link example (SymPy-derived) at Phi = 0
    problem = parse_problem(yaml.safe_load(example_text("three-link")))
    arm = Arm(problem.robot)
    lengths = np.array([link.length for link in problem.robot.links])
    rng = np.random.default_rng(2)
    for theta in rng.uniform(-3, 3, (5, 3)):
        q = np.concatenate([theta, np.zeros(arm.num_elastic)])
        kinematics = arm.kinematics(q)
        tip, jacobian = rigid_tip(theta, lengths, [0, 1])
        np.testing.assert_allclose(tip, kinematics["tip_rigid"], atol=1e-12)
        np.testing.assert_allclose(jacobian, kinematics["jacobian_rigid"][:, :3], atol=1e-12)


def test_the_three_link_circle_with_its_elbow_kept_bent_is_accepted():
    # the example starts with theta_3 = -1.48; a range that keeps the elbow bent holds the path
    document = yaml.safe_load(example_text("three-link"))
    document["limits"] = {"joint_angle": [None, None, [-3.0, -0.3]]}
    preflight(parse_problem(document))


@pytest.mark.parametrize("seed", range(12))
def test_a_path_made_from_configurations_inside_the_box_is_always_found(seed):
    # the oracle: targets are the rigid tips of configurations chosen inside the box (some held
    # at its bounds), so every one of them is on the path; any arm of 2 to 5 links, x, y or both
    rng = np.random.default_rng(seed)
    n = int(rng.integers(2, 6))
    rows = [[0], [1], [0, 1]][seed % 3]
    lengths = rng.uniform(0.3, 2.0, n)
    lo = rng.uniform(-3.0, 1.0, n)
    hi = lo + rng.uniform(0.05, 3.0, n)
    unbounded = rng.random(n) < 0.3
    lo[unbounded], hi[unbounded] = -np.inf, np.inf
    low, high = np.where(unbounded, -3.0, lo), np.where(unbounded, 3.0, hi)
    share = np.clip(1.4 * np.linspace(rng.random(n), rng.random(n), 300) - 0.2, 0.0, 1.0)
    targets = rigid_tip(low + (high - low) * share, lengths, rows)[0]
    best, miss = closest_rigid_configurations(targets, lo, hi, lengths, rows)
    assert np.all(miss <= 1e-6 * lengths.sum())
    assert np.all((best >= lo) & (best <= hi))
    np.testing.assert_allclose(rigid_tip(best, lengths, rows)[0], targets, atol=1e-5)


@pytest.mark.parametrize(
    ("limits", "field", "words"),
    [
        # problem 1 has one flexible link (link 2): a second entry limits a link that is not
        (Limits(tip_deflection=(None, 0.03)), "limits.tip_deflection", "link 2"),
        # two joints, three torques
        (Limits(torque=(50.0, 5.0, 1.0)), "limits.torque", "joint 1, joint 2"),
        # one redundant joint (joint 1), two boxes
        (Limits(acceleration=(10.0, 10.0)), "limits.acceleration", "joint 1"),
    ],
)
def test_limits_built_in_code_with_the_wrong_count_are_refused_naming_the_field(
    limits, field, words
):
    """A Limits made in a script skips the reader's count check: the preflight refuses it
    with the reader's message (one line, the field first), never an IndexError."""
    import dataclasses

    problem = dataclasses.replace(
        parse_problem(yaml.safe_load(example_text("paper-deflection"))), limits=limits
    )
    with pytest.raises(ConfigError) as caught:
        preflight(problem)
    lines = caught.value.problems
    assert len(lines) == 1
    assert lines[0].startswith(field + ": ")
    assert words in lines[0]


# =========================================================================== `flexbvp check`

_PROJECTED = math.acos(0.25) - math.pi / 3  # theta_2 once on x(0) = 2 (see the module doc)

#: issue 23's refusals by `flexbvp check`, each its one line (the forms docs/problem-file.md
#: states; the start's value in closed form, see the module doc)
CHECK_REFUSALS = {
    "start outside a limit": (
        paper({"joint_angle": [None, [-0.2, 0.2]]}),
        f"limits.joint_angle[1]: the start projected onto the path has theta_2 = "
        f"{_PROJECTED:.6g} rad at t = 0 s, outside [-0.2, 0.2] rad",
    ),
    "negative bound": (
        paper({"torque": [-5, None]}),
        "limits.torque[0] must be > 0 (got -5.0): a number b is the range [-b, b]; write "
        "[lo, hi] for a range off zero",
    ),
    "reversed bound": (
        paper({"joint_angle": [None, [2, 1]]}),
        "limits.joint_angle[1]: expected [lo, hi] with lo < hi, got [2.0, 1.0]",
    ),
    "a joint that does not exist": (
        paper({"joint_velocity": [1, 1, 1]}),
        "limits.joint_velocity: 3 items but the arm has 2 joints (joint 1, joint 2): "
        "limits.joint_velocity[2] would limit a joint that does not exist (give one item per "
        "joint, base to tip, null for one without a limit)",
    ),
}


@pytest.mark.parametrize("case", list(CHECK_REFUSALS))
def test_flexbvp_check_refuses_each_with_one_line_and_writes_nothing(tmp_path, case):
    document, line = CHECK_REFUSALS[case]
    run = _flexbvp_check(tmp_path, document)
    assert (run.returncode, run.stdout) == (2, "")
    assert run.stderr == f"error: {line}\n"  # one message, no traceback
    assert sorted(p.name for p in tmp_path.iterdir()) == ["problem.yaml"]
