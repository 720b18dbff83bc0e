"""A direct plan as a result with its own controls (flexbvp.direct_plan), against the direct
method's own node values; and the least-violating path's direct solves kept to the deadline.

The independent source is the transcription itself: its torques at the nodes come from its
limit rows (flexbvp.direct.inequalities, the torque of the arm's inverse dynamics at the
node's state and control), its controls and states are its unknowns, and its cost is the
trapezoid sum of the running cost.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np
import pytest

from flexbvp import load_example
from flexbvp.config.schema import Limits
from flexbvp.direct import solve_direct, start_point, uniform_mesh
from flexbvp.direct_plan import NOT_AN_EXTREMAL, direct_plan_solution
from flexbvp.planner import build
from flexbvp.search.least_violation import elastic_plan
from flexbvp.solution import SolverStats

#: 0.8 of problem 1's unconstrained peak |tau_1| (tests/data/limits_reference.json): it binds.
BOUND = 56.13  # N m
INTERVALS = 60


@pytest.fixture(scope="module")
def plan():
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(BOUND, None))
    )
    planning = build(problem)
    t = uniform_mesh(planning.ocp.t_final, INTERVALS)
    direct = solve_direct(
        planning.ocp, t, *start_point(planning, t, "coasting"), limits=planning.ocp.items
    )
    assert direct.success, direct.message
    solution = direct_plan_solution(
        planning,
        direct.t,
        direct.x,
        direct.u,
        direct.costates(),
        stats=SolverStats("direct", 0.0, direct.t.size, direct.iterations, np.nan, 0),
        success=False,
        status=11,
        message="a direct plan",
    )
    return planning, direct, solution


def test_the_plan_at_its_nodes_is_the_direct_plan_its_torques_the_transcriptions(plan):
    _, direct, solution = plan
    nodes = solution.evaluate(direct.t)
    np.testing.assert_allclose(nodes["u"], direct.u, rtol=0, atol=1e-12)
    x = np.vstack([nodes[name] for name in ("theta", "theta_dot", "phi", "phi_dot")])
    np.testing.assert_allclose(x, direct.x, rtol=0, atol=1e-12)
    (torque,) = direct.limits.limit_values(direct.transcription.pack(direct.x, direct.u)).values()
    np.testing.assert_allclose(nodes["tau"][0], torque, rtol=1e-9, atol=1e-9 * BOUND)
    # the bound binds, and the plan keeps it at every node to round-off
    assert np.max(np.abs(torque)) == pytest.approx(BOUND, rel=1e-6)
    assert np.max(np.abs(nodes["tau"][0])) <= BOUND * (1 + 1e-9)


def test_the_controls_are_the_plans_own_not_the_control_law_of_its_costates(plan):
    planning, direct, solution = plan
    middle = 0.5 * (direct.t[:-1] + direct.t[1:])
    # linear between the nodes, the trapezoidal transcription's control
    np.testing.assert_allclose(
        solution.evaluate(middle)["u"], 0.5 * (direct.u[:, :-1] + direct.u[:, 1:]), atol=1e-12
    )
    # other costates, the same controls: nothing is computed from them
    other = direct_plan_solution(
        planning,
        direct.t,
        direct.x,
        direct.u,
        10.0 * direct.costates() + 1.0,
        stats=solution.stats,
        success=False,
        status=11,
        message="a direct plan",
    )
    np.testing.assert_array_equal(other.evaluate(middle)["u"], solution.evaluate(middle)["u"])
    np.testing.assert_array_equal(other.evaluate(middle)["tau"], solution.evaluate(middle)["tau"])


def test_the_states_follow_the_trapezoidal_dynamics_and_the_cost_is_the_plans(plan):
    _, direct, solution = plan
    # the states' derivative at the nodes is f(t_k, x_k, u_k) of the reduced dynamics
    derivative = solution._sol.derivative()(direct.t)[: direct.x.shape[0]]
    f = solution.ocp.base.state_derivative(direct.t, direct.x, direct.u)
    np.testing.assert_allclose(derivative, f, rtol=1e-10, atol=1e-10)
    # the control cost of a control linear between the nodes, in closed form: int_0^h (a + (b -
    # a) s / h)^2 ds = h (a^2 + a b + b^2) / 3 on each interval (R is 1 by 1 on problem 1)
    (R,) = solution.ocp.R.ravel()
    a, b, h = direct.u[0, :-1], direct.u[0, 1:], np.diff(direct.t)
    exact = float(np.sum(R * h * (a * a + a * b + b * b) / 3.0))
    assert solution.cost["control"] == pytest.approx(exact, rel=1e-12)
    # the state cost against the transcription's trapezoid sum of x^T Q x: the two rules differ
    # by O(h^2) of the integrand's second derivative, h = tf / 60
    assert solution.cost["state"] == pytest.approx(direct.cost_split["state"], rel=5e-3)


def test_jacobi_check_claims_nothing_about_a_direct_plan(plan):
    _, _, solution = plan
    assert not solution.second_order.checked
    assert solution.second_order.describe() == (
        f"second-order check: not available ({NOT_AN_EXTREMAL})"
    )
    with pytest.raises(NotImplementedError, match="not an extremal"):
        solution.ocp.rhs_jacobian(solution.mesh, solution.y_mesh)


def test_the_least_violating_direct_solves_stop_at_the_deadline(plan):
    planning, direct, solution = plan
    outcome = elastic_plan(
        planning.ocp, planning.ocp.items, solution, INTERVALS, deadline=time.perf_counter() - 1.0
    )
    assert outcome.direct is None
    # the plan keeps its limit: no least-peak plan, and the l1 one is stopped
    assert outcome.failure.endswith(
        "the elastic direct method was stopped: solver.time_limit was reached"
    )
    # at half the bound the plan leaves it: the least-peak solve, the first, is stopped
    (item,) = planning.ocp.items
    tighter = dataclasses.replace(item, lower=item.lower / 2, upper=item.upper / 2)
    outcome = elastic_plan(
        planning.ocp, (tighter,), solution, INTERVALS, deadline=time.perf_counter() - 1.0
    )
    assert outcome.direct is None
    assert outcome.failure == (
        "the least-peak direct method was stopped: solver.time_limit was reached"
    )


def test_a_saved_direct_plan_reloads_from_its_own_controls(plan, tmp_path):
    from flexbvp.report import write_files
    from flexbvp.saved_solution import load_solution

    _, direct, solution = plan
    solution.smoothing = {"plan": {"kind": "asked-direct", "nodes": int(direct.t.size)}}
    write_files(solution, tmp_path)
    with np.load(tmp_path / "solution.npz") as saved:
        np.testing.assert_array_equal(saved["u"], direct.u)
    again = load_solution(tmp_path)
    times = np.linspace(0.0, direct.t[-1], 997)  # between the nodes too
    first, second = solution.evaluate(times), again.evaluate(times)
    for name in ("u", "theta", "theta_dot", "phi", "tau", "tracking_error"):
        np.testing.assert_allclose(second[name], first[name], rtol=1e-12, atol=1e-12)
    assert again.smoothing["plan"]["kind"] == "asked-direct"
    assert not again.second_order.checked
    assert again.cost["total"] == pytest.approx(solution.cost["total"], rel=1e-12)
