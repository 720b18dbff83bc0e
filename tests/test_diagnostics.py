"""What a result says about itself (flexbvp.diagnostics): the tracking bound, the messages."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from cli_helpers import example_file
from cli_helpers import run as run_cli
from numpy.testing import assert_allclose

import flexbvp.search.solve
from flexbvp import build
from flexbvp.diagnostics import (
    _describe_stiffening,
    _stiffening_matters,
    singular_distance,
    tracking_bound,
)
from flexbvp.solution import STATUS_OFF_PATH, Solution
from flexbvp.solvers import BVPSolution


def _shifted(solution, planning, shift: float) -> Solution:
    """``solution``'s trajectory with the dependent joint's angle moved by ``shift`` rad: a
    result that satisfies the solver (it says converged) but puts the tip off the path."""
    joint = solution.layout.dependent[0]
    offset = np.zeros((solution.y_mesh.shape[0], 1))
    offset[joint] = shift
    interpolant = solution._sol
    moved = BVPSolution(
        success=True,
        status=0,
        message="The algorithm converged to the desired accuracy.",
        t=solution.mesh,
        y=solution.y_mesh + offset,
        sol=lambda t: interpolant(t) + offset,
        method="collocation",
    )
    return Solution(planning, moved, solution.stats, R_scale=1.0)


@pytest.fixture(scope="module")
def deflection_planning(paper_deflection):
    return build(paper_deflection.problem)


def test_the_paper_problems_track_far_inside_the_bound(paper_deflection, paper_joint_velocity):
    for solution in (paper_deflection, paper_joint_velocity):
        tracking = solution.diagnostics.tracking
        reach = sum(link.length for link in solution.problem.robot.links)
        assert tracking.bound == pytest.approx(solution.problem.solver.tol * reach)
        # measured 2e-10 m and 2e-12 m against a bound of 6e-6 m
        assert tracking.max_error < 1e-3 * tracking.bound
        assert solution.success and not tracking.off_path


def test_a_converged_result_off_the_path_is_not_a_success(paper_deflection, deflection_planning):
    off = _shifted(paper_deflection, deflection_planning, 1e-3)
    # link 2 is 2 m long (reach 6 m): a 1e-3 rad error moves the tip by up to 2e-3 m
    assert off.metrics["max_tracking_error"] > 1e-4
    assert not off.success
    assert off.status == STATUS_OFF_PATH
    assert off.message.startswith("the tip is off the path: tracking error up to ")
    assert "above the bound 6e-06 m" in off.message
    assert off.message in off.warnings
    assert off.summary()["tracking"]["off_path"] is True


def test_a_result_within_the_bound_stays_a_success(paper_deflection, deflection_planning):
    near = _shifted(paper_deflection, deflection_planning, 1e-8)
    assert 0 < near.metrics["max_tracking_error"] < near.diagnostics.tracking.bound
    assert near.success and near.status == 0
    assert not any("the tip is off the path" in w for w in near.warnings)


def test_solve_exits_1_naming_the_tracking_error(
    tmp_path, monkeypatch, paper_deflection, deflection_planning
):
    off = _shifted(paper_deflection, deflection_planning, 1e-3)
    monkeypatch.setattr(flexbvp.search.solve, "solve", lambda *args, **kwargs: off)
    path = example_file(tmp_path, "paper-deflection")
    code, _, err = run_cli(["solve", str(path), "-o", str(tmp_path / "out"), "--no-plots"])
    assert code == 1
    assert "warning: the tip is off the path: tracking error up to " in err


def test_the_tracking_bound_never_goes_below_round_off():
    assert tracking_bound(1e-6, 2.0) == pytest.approx(2e-6)
    assert tracking_bound(1e-20, 2.0) == pytest.approx(2e3 * np.finfo(float).eps)


def test_the_stiffening_advice_only_when_the_stiffened_deflection_is_materially_larger():
    def estimate(ratio):
        return {
            "planned_max_tip_deflection": 0.1,
            "stiffened_max_tip_deflection": 0.1 * ratio,
            "ratio": ratio,
        }

    for ratio in (0.5, 0.96, 1.04):  # smaller, or larger by a few per cent: no reason to advise
        assert not _stiffening_matters(estimate(ratio))
        assert "plan with geometric_stiffening" not in _describe_stiffening(estimate(ratio))
    for ratio in (1.2, 3.0):
        assert _stiffening_matters(estimate(ratio))
        assert "plan with geometric_stiffening: true" in _describe_stiffening(estimate(ratio))


def test_singular_distance_of_the_papers_arm_is_the_sine_of_its_second_links_angle(
    paper_deflection,
):
    """x tracked by joint 2: ``dx/dtheta_2 = -l_2 sin(theta_1 + theta_2)``, reach ``l_2``."""
    theta = np.vstack([np.linspace(0.0, 1.0, 50), np.linspace(0.5, -2.0, 50)])
    samples = {
        "t": np.linspace(0.0, 1.0, 50),
        "theta": theta,
        "phi": np.zeros((paper_deflection.arm.num_elastic, 50)),
    }
    distance, time = singular_distance(paper_deflection, samples)
    expected = np.abs(np.sin(theta[0] + theta[1]))
    assert_allclose(distance, np.min(expected), atol=1e-12)
    assert time == samples["t"][np.argmin(expected)]


def test_a_motion_that_presses_on_a_singular_configuration_is_named(paper_deflection):
    # the paper's optimum keeps far from it
    distance, _ = singular_distance(paper_deflection)
    assert distance > 0.3
    assert not any("singular configuration" in w for w in paper_deflection.warnings)
    # the same check on a motion through theta_1 + theta_2 = pi (link 2 along -x)
    through = SimpleNamespace(**vars(paper_deflection))
    samples = dict(paper_deflection.samples)
    samples["theta"] = np.vstack([samples["theta"][0], np.pi - samples["theta"][0]])
    through.samples = samples
    from flexbvp.diagnostics import _singular_warning

    said = _singular_warning(through, samples)
    assert said.startswith("the motion comes close to a singular configuration (distance ")
    assert "add joint limits" in said


def test_the_control_share_is_a_note_not_a_warning(paper_deflection):
    # at the paper's R the control term is a sizeable share of problem 1's cost
    share = paper_deflection.cost["control"] / paper_deflection.cost["total"]
    assert share > 0.1
    assert any(
        n.startswith(f"the control term u^T R u is {100 * share:.0f} % of")
        for n in paper_deflection.notes
    )
    assert not any("control term" in w for w in paper_deflection.warnings)
    assert paper_deflection.summary()["notes"] == paper_deflection.notes


def test_reading_a_solution_runs_nothing(paper_deflection, monkeypatch):
    """The diagnostics were computed by the solve: reading them simulates nothing."""
    import flexbvp.diagnostics
    import flexbvp.model.prescribed

    def reached(*args, **kwargs):
        raise AssertionError("a property ran a simulation")

    monkeypatch.setattr(flexbvp.model.prescribed, "stiffened_tip_deflection", reached)
    monkeypatch.setattr(flexbvp.diagnostics, "jacobi_check", reached)
    monkeypatch.setattr(flexbvp.diagnostics, "braked_vibration", reached)
    assert paper_deflection.warnings and paper_deflection.second_order.checked
    assert paper_deflection.stiffening_estimate is not None
    assert paper_deflection.metrics["residual_vibration"] > 0


def test_the_folder_reports_the_notes_apart_from_the_warnings(tmp_path, paper_deflection):
    import json

    from flexbvp import write_output

    folder = write_output(paper_deflection, tmp_path / "p1", plots=False)
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    assert summary["notes"] == paper_deflection.notes and summary["notes"]
    assert summary["tracking"]["off_path"] is False
    assert summary["tracking"]["bound"] == pytest.approx(6e-6)
    report = (folder / "report.md").read_text(encoding="utf-8")
    warnings, notes = report.split("## Warnings")[1].split("## Notes")
    assert "the control term" not in warnings and "the control term" in notes.split("## ")[0]
    # the units of the table's columns come with the writers, as before
    assert summary["columns"]["theta_1"] == "rad" and summary["columns"]["tip_x"] == "m"
