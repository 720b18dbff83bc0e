"""The elastic response to a prescribed joint motion, by collocation over the whole motion
(flexbvp.model.prescribed.collocated_response), against an independent method: the forward
integration of the same equations by DOP853 at a tolerance four or five orders tighter."""

from __future__ import annotations

import numpy as np
import pytest

from flexbvp.config.schema import Link, Payload, Robot
from flexbvp.model import prescribed
from flexbvp.model.arm import Arm
from flexbvp.model.prescribed import (
    ESTIMATE_RTOL,
    JointMotion,
    collocated_response,
    elastic_response,
    stiffened_robot,
    stiffened_tip_deflection,
    tip_deflection,
)

#: The estimate's stated accuracy (flexbvp/model/prescribed.py): the peak within 3e-4 of a tight
#: integration, what DOP853 at ESTIMATE_RTOL reached on the paper's problem 1.
STATED = 3e-4


def _paper_link():
    """The paper's link 2 (docs/model.md, "The paper's example"), with geometric stiffening."""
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
        geometric_stiffening=True,
    )


def _spun_up(top: float, t_final: float) -> tuple[np.ndarray, JointMotion]:
    """The hub spun up smoothly to the rate ``top`` (rad/s), ``W (10 s^3 - 15 s^4 + 6 s^5)``."""
    t = np.linspace(0.0, t_final, 801)
    s = t / t_final
    return t, JointMotion(t, (top * t_final * (2.5 * s**4 - 3 * s**5 + s**6))[None])


@pytest.mark.parametrize(
    "top, t_final",
    [
        (2.4, 40.0),  # past the first natural frequency: a deflection of 0.18 m
        (1e-4, 10.0),  # barely turning: 4e-5 m, where an absolute residual test would be loose
    ],
)
def test_the_collocated_response_is_the_integrated_one(top, t_final):
    arm = Arm(Robot(links=(_paper_link(),), gravity=0.0, payload=Payload(0.0, 0.0)))
    t, motion = _spun_up(top, t_final)
    reference, _ = elastic_response(arm, motion, t, np.zeros(2), np.zeros(2), rtol=1e-9)
    collocated, _ = collocated_response(arm, motion, t, np.zeros(2), np.zeros(2))
    expected = tip_deflection(arm, motion, t, reference)
    found = tip_deflection(arm, motion, t, collocated)
    peak = np.max(expected)
    assert abs(np.max(found) - peak) <= STATED * peak
    assert np.max(np.abs(found - expected)) <= STATED * peak


def test_the_stiffening_estimate_of_problem_1_is_unchanged_to_its_accuracy(paper_deflection):
    s = paper_deflection.samples
    robot = paper_deflection.problem.robot
    phi0, phi_dot0 = s["phi"][:, 0], s["phi_dot"][:, 0]
    estimate = stiffened_tip_deflection(robot, s["t"], s["theta"], phi0, phi_dot0)
    arm = Arm(stiffened_robot(robot))
    motion = JointMotion(s["t"], s["theta"])
    tight, _ = elastic_response(arm, motion, s["t"], phi0, phi_dot0, rtol=1e-8)
    peak = float(np.max(tip_deflection(arm, motion, s["t"], tight)))
    assert 0.34 < peak < 0.35  # README: the stiffened model deflects the tip by 0.346 m
    assert abs(float(np.max(estimate)) - peak) <= STATED * peak
    # and what the solve reported is this estimate
    reported = paper_deflection.stiffening_estimate["stiffened_max_tip_deflection"]
    assert reported == pytest.approx(float(np.max(estimate)), rel=1e-12)


def test_a_response_collocation_cannot_follow_is_integrated_instead(monkeypatch):
    robot = Robot(links=(_paper_link(),), gravity=0.0, payload=Payload(0.0, 0.0))
    t, motion = _spun_up(2.4, 40.0)
    monkeypatch.setattr(prescribed, "_MAX_NODES", 10)  # below the first mesh: never converges
    arm = Arm(robot)
    with pytest.raises(RuntimeError, match="collocated"):
        collocated_response(arm, motion, t, np.zeros(2), np.zeros(2))
    theta = motion(t)[0]
    estimate = stiffened_tip_deflection(robot, t, theta, np.zeros(2), np.zeros(2))
    sampled = JointMotion(t, theta)  # the motion the estimate sees: its samples, splined
    integrated, _ = elastic_response(arm, sampled, t, np.zeros(2), np.zeros(2), rtol=ESTIMATE_RTOL)
    assert np.array_equal(estimate, tip_deflection(arm, sampled, t, integrated))
