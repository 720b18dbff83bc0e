"""``flexbvp verify``: plans replayed in Exudyn, a geometrically exact simulator (docs/verify.md).

The reference of each check is the independent simulator itself (ANCF cable elements, exact
kinematics, nothing of the planner's model but the link data and the planned joint angles):

- a slow, small plan (link rates below 0.2 of the first natural frequency), where the linear
  model is accurate: the replay agrees with the plan within 1 % of the peak tip deflection;
- the paper's problem-1 optimum, planned on the linear model: the replay deflects at least five
  times as much (the optimum exploits the linear model's centrifugal softening), and the plan's
  own trust estimate says so;
- the same problem planned with geometric stiffening (and enough modes that no unmodelled one is
  left to exploit): planned and replayed peaks agree within 10 %.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from cli_helpers import example_file, run

from flexbvp import load_example, load_problem, solve, write_output
from flexbvp.verify import verify

# the first clamped natural frequency of the paper's link 2, rad/s (docs/model.md)
FIRST_FREQUENCY = 1.607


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


def test_stiffened_optimum_of_problem_1_holds_when_replayed(tmp_path):
    # four modes: with two, the stiffened optimum leans on the missing third mode instead
    # (README, "Plans that hold")
    path = example_file(
        tmp_path,
        name="paper-deflection",
        replace=[
            ("      modes: 2\n", "      modes: 4\n"),
            (
                "      damping_ratio: 0.0\n",
                "      damping_ratio: 0.0\n      geometric_stiffening: true\n",
            ),
        ],
    )
    solution, folder = _planned(tmp_path, load_problem(path), "stiffened")
    assert solution.summary()["stiffening_estimate"] is None
    result = verify(folder, plots=False)
    planned, replayed = result["planned_max_tip_deflection"], result["replayed_max_tip_deflection"]
    assert abs(replayed - planned) <= 0.10 * planned, result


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
