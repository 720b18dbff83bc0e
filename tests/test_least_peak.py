"""The least-peak plan of limits too tight to be met (flexbvp.direct.least_peak): the smallest
excess a motion needs, each limit's in parts of its size.

Oracles:

- a linear program solved by SciPy's HiGHS (an independent method): the trapezoidal double
  integrator rest to rest (D = 1 in T = 1 s) with ``|u| <= 3``, whose least bound is the LP's
  ``min B s.t. |u_k| <= B``; and the continuous closed form ``4 D / T^2 = 4`` (bang-bang), which
  the meshes approach at second order;
- a closed form with two limits: rest to rest under ``|u| <= 3`` and ``|p'| <= 1.4``, both too
  tight. A plan with peaks ``U`` and ``V`` is at best the trapezoidal velocity profile (its
  distance ``V (1 - V / U) = 1``, so ``U = V^2 / (V - 1)``); the least sum of the scaled excesses
  ``(U - 3) / 3 + (V - 1.4) / 1.4`` is where ``dU/dV = -3 / 1.4``, i.e. ``V = 1 + 1 / sqrt(1 +
  a)``, ``a = 3 / 1.4``;
- problem 1 under ``|theta_dot_i| <= 0.01`` rad/s, which no motion keeps: the joint-2 limit is
  kept, and the joint-1 peak needs at least the closed form ``(2 - 4 * 0.01) / 6 = 0.3267`` rad/s
  (tests/test_limits_infeasible.py) and agrees with CasADi + IPOPT solving the same least-peak
  problem on Hermite-Simpson meshes of 100 and 200 intervals (benchmarks/direct_casadi.py,
  ``least_peak``; where the extra ``bench`` is installed).
"""

from __future__ import annotations

import dataclasses
import math
import sys
from pathlib import Path

import numpy as np
import pytest
from test_direct_inequalities import DoubleIntegrator, _box
from test_elastic_mode import _least_bound

from flexbvp import load_example
from flexbvp.config.schema import Limits
from flexbvp.direct import solve_direct, start_point, uniform_mesh
from flexbvp.direct.least_peak import solve_least_peak
from flexbvp.planner import build

BENCHMARKS = Path(__file__).resolve().parents[1] / "benchmarks"


def _rest_to_rest(t, items, peaked=None):
    problem = DoubleIntegrator()
    free = solve_direct(problem, t, np.zeros((2, t.size)), np.zeros((1, t.size)))
    assert free.success, free.message
    return solve_least_peak(problem, t, free.x, free.u, items, peaked)


@pytest.mark.parametrize("intervals", [20, 40, 80])
def test_the_least_peak_of_an_acceleration_box_is_the_linear_programs_least_bound(intervals):
    t = uniform_mesh(1.0, intervals)
    item = _box("acceleration", -3.0, 3.0)
    plan = _rest_to_rest(t, (item,))
    assert plan.success, plan.message
    least = _least_bound(t)
    assert 3.0 * (1.0 + plan.peaks[item]) == pytest.approx(least, rel=1e-7)
    assert np.max(np.abs(plan.u)) == pytest.approx(least, rel=1e-7)
    nlp = plan.transcription
    assert np.max(np.abs(nlp.constraint_values(nlp.pack(plan.x, plan.u)))) <= 1e-10
    # the continuous bang-bang bound 4 D / T^2, approached at second order in the mesh step
    assert abs(least - 4.0) <= 3.0 / intervals**2 * 4.0


def test_a_limit_the_plan_can_keep_is_kept_and_gets_no_peak():
    # |p'| <= 2.5 holds for the bang-bang plan (its peak speed U T / 2 = 2): the least-peak
    # plan keeps it, peaked or not, and the acceleration's least bound is the same
    t = uniform_mesh(1.0, 40)
    item = _box("acceleration", -3.0, 3.0)
    speed = _box("joint_velocity", -2.5, 2.5, np.array([0.0, 1.0]))
    plan = _rest_to_rest(t, (item, speed), peaked=(item, speed))
    assert plan.success, plan.message
    assert plan.peaks[speed] == 0.0
    assert np.max(np.abs(plan.x[1])) <= 2.5 + 1e-9
    assert 3.0 * (1.0 + plan.peaks[item]) == pytest.approx(_least_bound(t), rel=1e-7)


def test_two_limits_too_tight_share_the_excess_as_the_closed_form_does():
    a = 3.0 / 1.4
    speed_least = 1.0 + 1.0 / math.sqrt(1.0 + a)
    acceleration_least = speed_least**2 / (speed_least - 1.0)
    least_sum = (acceleration_least - 3.0) / 3.0 + (speed_least - 1.4) / 1.4
    item = _box("acceleration", -3.0, 3.0)
    speed = _box("joint_velocity", -1.4, 1.4, np.array([0.0, 1.0]))
    errors = []
    for intervals in (40, 160):
        plan = _rest_to_rest(uniform_mesh(1.0, intervals), (item, speed))
        assert plan.success, plan.message
        total = plan.peaks[item] + plan.peaks[speed]
        errors.append(abs(total - least_sum) / least_sum)
        # each peak is the plan's own largest excess
        assert np.max(np.abs(plan.u)) == pytest.approx(3.0 * (1 + plan.peaks[item]), rel=1e-9)
        assert np.max(np.abs(plan.x[1])) == pytest.approx(1.4 * (1 + plan.peaks[speed]), rel=1e-9)
    # the sum converges to the closed form as the mesh refines (the switching times fall
    # between nodes: each peak alone is within O(h), their optimal sum within O(h^2))
    assert errors[1] <= 5e-4
    assert errors[1] < errors[0]


# problem 1 under joint rates no motion keeps ----------------------------------------------------
JOINT_1_LEAST = (2.0 - 4 * 0.01) / 6.0
RATE = 0.01


@pytest.fixture(scope="module")
def joint_rates():
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(joint_velocity=(RATE, RATE))
    )
    planning = build(problem)
    ocp = planning.ocp
    t = uniform_mesh(ocp.t_final, 200)
    free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
    assert free.success, free.message
    plan = solve_least_peak(ocp, t, free.x, free.u, ocp.items)
    return problem, plan


def test_joint_rates_too_low_keep_joint_2_and_need_the_least_joint_1_rate(joint_rates):
    _, plan = joint_rates
    assert plan.cost_share is not None, plan.message
    first, second = plan.limits.items
    assert plan.peaks[second] <= 1e-8
    least = RATE * (1.0 + plan.peaks[first])
    assert JOINT_1_LEAST <= least <= 1.01 * JOINT_1_LEAST
    assert np.max(np.abs(plan.x[2])) == pytest.approx(least, rel=1e-9)


def test_joint_rates_least_peak_agrees_with_casadi_on_two_meshes(joint_rates):
    ca = pytest.importorskip("casadi")
    sys.path.insert(0, str(BENCHMARKS))
    try:
        from direct_casadi import ChainArm, DirectProblem
    finally:
        sys.path.remove(str(BENCHMARKS))
    problem, plan = joint_rates
    arm = ChainArm(ca, problem)
    found = []
    for intervals in (100, 200):
        direct = DirectProblem(ca, arm, problem, intervals, least_peak=1e-7)
        result = direct.solve()
        assert result["success"], result["status"]
        found.append(RATE * (1.0 + result["peaks"]))
    (coarse_1, coarse_2), (fine_1, fine_2) = found
    assert abs(fine_2 - RATE) <= 1e-8 * RATE  # joint 2 kept there too
    mesh_accuracy = max(abs(fine_1 - coarse_1), 1e-6 * fine_1)
    ours = RATE * (1.0 + plan.peaks[plan.limits.items[0]])
    # the trapezoid on 200 intervals against Hermite-Simpson: within 5e-5 relative (measured
    # 1.6e-5; 9e-7 on 400 intervals, benchmarks/results/least_peak.md)
    assert ours == pytest.approx(fine_1, rel=5e-5)
    assert mesh_accuracy <= 5e-5 * fine_1


def test_a_least_peak_relaxation_names_the_least_bound_and_keeps_its_margin():
    from flexbvp.ocp.limits import LimitItem
    from flexbvp.search.least_violation import LEAST_PEAK_MARGIN, Relaxation

    item = LimitItem("torque", 1, -0.05, 0.05, 0.05)
    relaxation = Relaxation.of_plan(
        (item,), {item: np.array([-0.18, 0.0, 0.04])}, sense="least-peak"
    )
    (left,) = relaxation.left  # the lower side alone: the plan keeps the upper one
    assert left.side == "lower" and left.found == -0.18
    assert left.relaxed == pytest.approx(-0.18 - LEAST_PEAK_MARGIN * 0.13, rel=1e-12)
    assert relaxation.describe({"torque": "N m"}) == (
        "limits.torque.1: asked at least -0.05 N m, the least bound a plan keeps is -0.18 N m"
    )
    record = relaxation.record()
    assert record["sense"] == "least-peak"
    assert record["left"][0]["least"] == -0.18


def test_the_least_peak_plan_is_a_kkt_point_of_the_direct_problem_at_its_own_peaks():
    # in the unknowns w the least-peak NLP's Lagrangian is delta / J_0 times the direct
    # problem's at fixed bounds (the peaks enter the peak rows alone, linearly): with its
    # multipliers divided by delta / J_0 the plan meets the direct problem's stationarity,
    # grad J + A^T lambda + G^T y = 0, at the bounds of its peaks (the rows' Jacobian does not
    # depend on the bound), as the search writes it where the direct solve at them fails
    t = uniform_mesh(1.0, 40)
    items = (
        _box("acceleration", -3.0, 3.0),
        _box("joint_velocity", -1.4, 1.4, np.array([0.0, 1.0])),
    )
    plan = _rest_to_rest(t, items)
    assert plan.success, plan.message
    direct = plan.as_direct()
    assert direct.success and direct.start == "least-peak"
    nlp = direct.transcription
    z = nlp.pack(direct.x, direct.u)
    _, A = nlp.constraints(z)
    _, G = direct.limits.jacobian(z)
    gradient = nlp.hessian @ z
    residual = gradient + A.T @ direct.multipliers + G.T @ direct.limit_multipliers
    # the multipliers are of the cost's scale divided by delta = 1e-6: a wrong factor would
    # leave a residual of the gradient's size, or of theirs
    assert np.max(np.abs(A.T @ direct.multipliers)) >= 1e3 * np.max(np.abs(gradient))
    assert np.max(np.abs(residual)) <= 1e-6 * np.max(np.abs(gradient))
    assert np.min(direct.limit_multipliers) >= 0.0
    # the plan keeps the bounds of its peaks, both left (the test above)
    for item in items:
        assert plan.peaks[item] > 0.0
        values = direct.limits.limit_values(z)[item]
        assert np.max(np.abs(values)) <= item.upper * (1 + plan.peaks[item]) * (1 + 1e-12)
    assert direct.cost == pytest.approx(plan.cost, rel=1e-14)
