"""``flexbvp verify``: plans replayed in Exudyn, a geometrically exact simulator (docs/verify.md).

The reference of each check is the independent simulator itself (ANCF cable elements, exact
kinematics, nothing of the planner's model but the link data and the planned joint angles):

- a slow, small plan (link rates below 0.2 of the first natural frequency), where the linear
  model is accurate: the replay agrees with the plan within 1 % of the peak tip deflection;
- the paper's problem-1 optimum, planned on the linear model: the replay deflects at least five
  times as much (the optimum exploits the linear model's centrifugal softening), and the plan's
  own trust estimate says so;
- a beam spun up past its first natural frequency: the stiffened model's tip deflection agrees
  with the replay within 1 %, where the linear model diverges;
- the problem-1 optimum planned with geometric stiffening: the stiffened model with six modes
  along its joint motion predicts the replay's peak within 2 %.
"""

from __future__ import annotations

import dataclasses
import json
import shutil

import numpy as np
import pytest
from cli_helpers import example_file, run
from numpy.testing import assert_allclose

from flexbvp import load_example, load_problem, solve, write_output
from flexbvp.config import Link, Payload, Robot
from flexbvp.model.arm import Arm
from flexbvp.model.prescribed import (
    JointMotion,
    elastic_response,
    stiffened_tip_deflection,
    tip_deflection,
)
from flexbvp.verify import verify
from flexbvp.verify.exudyn_model import replay

# the first clamped natural frequency of the paper's link 2, rad/s (docs/model.md)
FIRST_FREQUENCY = 1.607


def _paper_link(**extra):
    """The paper's link 2 (docs/model.md, "The paper's example")."""
    area = float(np.sqrt(12 * 50e-12))
    return Link(
        length=4.0,
        mass_per_length=2710.0 * area,
        density=2710.0,
        area=area,
        flexible=True,
        youngs_modulus=71e9,
        second_moment=50e-12,
        modes=2,
        **extra,
    )


def _robot(*links):
    return Robot(links=links, gravity=0.0, payload=Payload(0.0, 0.0))


def _planned(tmp_path, problem, name):
    solution = solve(problem)
    assert solution.success
    return solution, write_output(solution, tmp_path / name, plots=False)


def test_slow_small_plan_is_confirmed_by_the_replay(tmp_path):
    # the joint-velocity problem with the tip moving four times slower: its optimum does not
    # depend on the flexible model, so nothing in it is tuned to the model's modes
    path = example_file(tmp_path, replace=[('x: "2*cos(t)"', 'x: "2*cos(0.25*t)"')])
    solution, folder = _planned(tmp_path, load_problem(path), "slow")
    rates = np.max(np.abs(solution.samples["link_rates"]), axis=1)
    assert np.all(rates < 0.2 * FIRST_FREQUENCY), rates
    result = verify(folder, plots=True)
    peak = result["planned_max_tip_deflection"]
    assert peak > 0.05  # a deflection worth checking (m)
    assert result["max_tip_deflection_difference"] <= 0.01 * peak, result
    # the hub torques too, within 5 % of their peaks: the replay's beam also has the modes
    # above the plan's two, which the joints feel
    for difference, planned in zip(
        result["max_torque_difference"], result["planned_max_abs_torque"], strict=True
    ):
        assert difference <= 0.05 * planned, result
    written = json.loads((folder / "verify" / "verify.json").read_text(encoding="utf-8"))
    assert written == result
    assert (folder / "verify" / "tip_deflection.png").is_file()
    assert (folder / "verify" / "joint_torques.png").is_file()


def test_linear_optimum_of_problem_1_deflects_far_more_when_replayed(tmp_path):
    solution, folder = _planned(tmp_path, load_example("paper-deflection"), "linear")
    # the plan says it should not be trusted, and by how much, without a simulator
    estimate = solution.summary()["stiffening_estimate"]
    assert estimate is not None and estimate["links"] == [2]
    assert estimate["ratio"] >= 5.0, estimate
    code, _, err = run(["verify", str(folder), "--no-plots"])
    assert code == 0, err
    result = json.loads((folder / "verify" / "verify.json").read_text(encoding="utf-8"))
    assert result["replayed_max_tip_deflection"] >= 5.0 * result["planned_max_tip_deflection"]
    # one residual vibration: the folder's own and verify's planned one are the same number (the
    # joints braked at tf, the beam keeping its momentum; 0.775 m, far above the 0.020 m left
    # when the joints' impulse is dropped), measured over the same window as the replay's
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    residual = summary["metrics"]["residual_vibration"]
    assert residual > 0.5
    assert_allclose(result["planned_residual_tip_deflection"], residual, rtol=1e-6)
    periods = solution.problem.output.residual_periods
    assert_allclose(result["hold_time"], periods * solution.residual.period, rtol=1e-12)


def test_a_beam_spun_up_past_its_first_frequency_deflects_as_the_stiffened_model_says():
    # the paper's link 2 alone, its hub spun up smoothly (rate W (10 s^3 - 15 s^4 + 6 s^5),
    # s = t / T) to 1.5 times its first natural frequency: the linear model, whose stiffness
    # K - Omega^2 M turns negative past omega_1, diverges; the stiffened one follows the beam
    t_final, top = 40.0, 2.4
    t = np.linspace(0.0, t_final, 801)
    s = t / t_final
    motion = JointMotion(t, (top * t_final * (2.5 * s**4 - 3 * s**5 + s**6))[None])
    peaks = {}
    for stiffening in (False, True):
        arm = Arm(_robot(_paper_link(geometric_stiffening=stiffening)))
        phi, _ = elastic_response(arm, motion, t, np.zeros(2), np.zeros(2))
        peaks[stiffening] = float(np.max(tip_deflection(arm, motion, t, phi)))
    assert top > 1.4 * arm.properties[0].natural_frequencies[0]
    replayed = replay(arm, motion, np.zeros(3), np.zeros(3), hold=0.01)
    rigid = arm.kinematics(np.vstack([motion(replayed.t)[0], np.zeros((2, replayed.t.size))]))
    exact = float(np.max(np.linalg.norm(replayed.tip - rigid["tip_rigid"], axis=0)))
    assert 0.1 < exact < 0.05 * 4.0  # a small deflection of the 4 m beam (m)
    assert abs(peaks[True] - exact) <= 0.01 * exact, (peaks, exact)
    assert peaks[False] > 100 * exact, (peaks, exact)


def test_stiffened_optimum_of_problem_1_is_replayed_as_the_stiffened_beam_predicts(tmp_path):
    # planned with two stiffened modes, the optimum leans on the third mode the plan leaves out
    # (README, "Plans that hold"); the stiffened model with six modes along the same joint
    # motion predicts the replay's peak
    path = example_file(
        tmp_path,
        name="paper-deflection",
        replace=[
            (
                "      damping_ratio: 0.0\n",
                "      damping_ratio: 0.0\n      geometric_stiffening: true\n",
            )
        ],
    )
    problem = load_problem(path)
    solution, folder = _planned(tmp_path, problem, "stiffened")
    assert solution.summary()["stiffening_estimate"] is None  # nothing left to warn about
    result = verify(folder, plots=False)
    six = dataclasses.replace(
        problem.robot,
        links=tuple(
            dataclasses.replace(link, modes=6) if link.flexible else link
            for link in problem.robot.links
        ),
    )
    s = solution.samples
    predicted = stiffened_tip_deflection(six, s["t"], s["theta"], np.zeros(6), np.zeros(6))
    replayed = result["replayed_max_tip_deflection"]
    assert abs(float(np.max(predicted)) - replayed) <= 0.02 * replayed, result


def test_without_exudyn_verify_says_how_to_install_it(tmp_path, monkeypatch):
    import flexbvp.verify

    monkeypatch.setattr(flexbvp.verify, "exudyn_available", lambda: False)
    code, out, err = run(["verify", str(tmp_path)])
    assert code == 2
    assert "pip install 'flexbvp[verify]'" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


@pytest.fixture(scope="module")
def small_plan(tmp_path_factory):
    """A short plan on a stiff arm: cheap to replay (its hold is two periods of 16 rad/s)."""
    folder = tmp_path_factory.mktemp("plan")
    path = example_file(
        folder,
        replace=[
            ('x: "2*cos(t)"', 'x: "2*cos(0.25*t)"'),
            ("t_final: 2.0", "t_final: 0.5"),
            ('youngs_modulus: "71e9"', 'youngs_modulus: "71e11"'),
        ],
    )
    return write_output(solve(load_problem(path)), folder / "out", plots=False)


def test_a_failed_replay_leaves_nothing_and_an_existing_one_needs_force(small_plan, monkeypatch):
    import flexbvp.verify

    def broken(*args, **kwargs):
        raise RuntimeError("the Exudyn replay did not converge")

    with monkeypatch.context() as patch:
        patch.setattr(flexbvp.verify, "replay", broken)
        code, _, err = run(["verify", str(small_plan)])
    assert code == 3 and "did not converge" in err
    leftovers = [p.name for p in small_plan.parent.iterdir()] + [
        p.name for p in small_plan.iterdir()
    ]
    assert not any(name.startswith((".verify", "verify")) for name in leftovers), leftovers
    assert run(["verify", str(small_plan), "--no-plots"])[0] == 0
    code, _, err = run(["verify", str(small_plan), "--no-plots"])
    assert code == 2 and "--force" in err
    assert run(["verify", str(small_plan), "--no-plots", "--force"])[0] == 0


def test_verify_refuses_a_folder_that_is_no_plan(tmp_path):
    code, _, err = run(["verify", str(tmp_path / "missing")])
    assert code == 2 and "no such output folder" in err
    code, _, err = run(["verify", str(tmp_path), "--elements", "1"])
    assert code == 2 and "--elements" in err


def test_verify_refuses_a_trajectory_whose_times_do_not_increase(small_plan, tmp_path):
    folder = tmp_path / "shuffled"
    shutil.copytree(small_plan, folder, ignore=shutil.ignore_patterns("verify"))
    table = folder / "trajectory.csv"
    lines = table.read_text(encoding="utf-8").splitlines()
    lines[5], lines[6] = lines[6], lines[5]  # two samples swapped: line 6 is later than line 7
    table.write_text("\n".join(lines) + "\n", encoding="utf-8")
    code, out, err = run(["verify", str(folder), "--no-plots"])
    assert code == 2, err
    assert f"{table}: line 7, column t: the times must increase from row to row" in err
    assert not (folder / "verify").exists()
