"""The planner end to end on the paper's example (section 5) and its optimality evidence.

Reference values: J2 = 0.0959 is the paper's published cost of problem 2 (section 5); the
consistent start theta2(0) = acos(1/4) - pi/3 = 0.270919 follows from eq. (25) at t = 0. The
optimality checks compare the solver's cost with costs of other admissible controls, computed
by forward simulation of the same reduced dynamics (an independent integrator, solve_ivp).
"""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.integrate import solve_ivp

from flexbvp import build, solve
from flexbvp.config import parse_problem
from flexbvp.examples import load_example
from flexbvp.exceptions import ConfigError

PAPER_J2 = 0.0959  # the paper, section 5, problem 2


@pytest.fixture(scope="module")
def joint_velocity(paper_joint_velocity):
    return paper_joint_velocity


@pytest.fixture(scope="module")
def deflection(paper_deflection):
    return paper_deflection


def test_problem_2_reproduces_the_paper(joint_velocity):
    sol = joint_velocity
    assert sol.success, sol.message
    # the paper quotes 3 significant digits: 0.5 % covers its rounding
    assert abs(sol.metrics["J_joint_velocity"] - PAPER_J2) <= 0.005 * PAPER_J2
    assert sol.metrics["max_tracking_error"] <= 1e-6
    theta2 = sol.ocp.x0[1]
    assert_allclose(theta2, math.acos(0.25) - math.pi / 3, atol=1e-12)
    assert sol.projection.changed
    assert any("projected" in w for w in sol.warnings)


@pytest.mark.slow
def test_problem_1_converges_and_beats_problem_2_on_deflection(deflection, joint_velocity):
    p1, p2 = deflection, joint_velocity
    assert p1.success, p1.message
    assert p1.metrics["max_tracking_error"] <= 1e-6
    # the paper's qualitative result (section 5): J1(p1) << J1(p2) and J2(p1) > J2(p2)
    assert p1.metrics["J_deflection"] < p2.metrics["J_deflection"] / 100
    assert p1.metrics["J_joint_velocity"] > p2.metrics["J_joint_velocity"]
    # the R term is a sizeable share of the deflection optimum, and the optimum drives link 2
    # faster than half its first natural frequency; both must be reported (docs/solver.md): the
    # first as a note (it asks the user for nothing), the second as a warning
    assert any("control term" in n for n in p1.notes)
    assert not any("control term" in w for w in p1.warnings)
    rate = next(w for w in p1.warnings if "natural frequency" in w)
    # the threshold compared to is printed as such: half of link 2's first frequency
    first = p1.arm.properties[1].natural_frequencies[0]
    assert f"above {0.5 * first:.3g} rad/s (half its first natural frequency, {first:.3g}" in rate


def test_costs_add_up(joint_velocity):
    cost = joint_velocity.cost
    assert_allclose(cost["total"], cost["state"] + cost["control"], rtol=1e-12)
    # joint_velocity with C = I: the state cost is J2 itself
    assert_allclose(cost["state"], joint_velocity.metrics["J_joint_velocity"], rtol=1e-9)


def _simulate_cost(solution, control):
    """Cost of the open-loop control ``control(t)`` by forward simulation from x0."""
    ocp = solution.ocp

    def rhs(t, x):
        u = np.atleast_1d(control(t))[:, None]
        return ocp.state_derivative(np.atleast_1d(t), x[:, None], u)[:, 0]

    def running(t, x):
        u = np.atleast_1d(control(t))
        return x @ ocp.Q @ x + u @ ocp.R @ u

    def augmented(t, z):
        return np.concatenate([rhs(t, z[:-1]), [running(t, z[:-1])]])

    z0 = np.concatenate([ocp.x0, [0.0]])
    out = solve_ivp(augmented, (0.0, ocp.t_final), z0, method="DOP853", rtol=1e-10, atol=1e-12)
    assert out.success
    return out.y[-1, -1]


def test_perturbed_controls_never_cost_less(joint_velocity):
    sol = joint_velocity

    def optimal(t):
        return sol.evaluate(np.atleast_1d(t))["u"][:, 0]

    base = _simulate_cost(sol, optimal)
    # the re-simulated optimum reproduces the reported cost (same dynamics, other integrator)
    assert_allclose(base, sol.cost["total"], rtol=1e-5)
    tf = sol.t_final
    for k, amplitude in [(1, 0.05), (2, -0.05), (3, 0.02), (1, 0.005)]:

        def perturbed(t, k=k, amplitude=amplitude):
            return optimal(t) + amplitude * np.sin(k * np.pi * t / tf)

        assert _simulate_cost(sol, perturbed) > base


def test_tightening_the_tolerance_changes_the_cost_as_tol_implies():
    problem = load_example("paper-joint-velocity")
    planning = build(problem)
    costs = {}
    for tol in (1e-4, 1e-6, 1e-8):
        p = dataclasses.replace(problem, solver=dataclasses.replace(problem.solver, tol=tol))
        sol = solve(p, planning=planning)
        assert sol.success
        costs[tol] = sol.cost["total"]
    # a relative residual of tol moves a quadratic cost by O(tol) relative at most
    assert abs(costs[1e-4] - costs[1e-8]) <= 1e-4 * costs[1e-8]
    assert abs(costs[1e-6] - costs[1e-8]) <= 1e-6 * costs[1e-8]


def test_non_convergence_is_a_result_not_an_exception():
    problem = load_example("paper-joint-velocity")
    problem = dataclasses.replace(
        problem, solver=dataclasses.replace(problem.solver, max_nodes=10, method="collocation")
    )
    sol = solve(problem)
    assert not sol.success
    assert sol.message
    assert any("did not converge" in w for w in sol.warnings)


def test_a_path_leaving_the_workspace_is_reported_with_its_time():
    document = load_example("paper-joint-velocity").to_dict()
    # reach is 6 m; x = 2 + 6 t leaves it at t = 2/3 s
    document["task"]["tip"] = {"x": "2 + 6*t"}
    problem = parse_problem(document)
    with pytest.raises(
        ConfigError, match=r"task.tip: the path leaves the workspace at t = 0\.667 s"
    ):
        solve(problem)


def test_custom_weights_equal_to_a_preset_give_the_preset_optimum():
    # Q given by blocks {phi: I} is eq. (14) with C = I: the same boundary problem
    document = load_example("paper-deflection").to_dict()
    document["objective"] = {"kind": "deflection", "C": "identity", "R": 1e-3}
    preset = solve(parse_problem(document))
    document["objective"] = {"kind": "custom", "Q": {"phi": "identity"}, "R": 1e-3}
    custom = solve(parse_problem(document))
    assert preset.success and custom.success
    assert_allclose(custom.cost["total"], preset.cost["total"], rtol=1e-10)
    assert_allclose(custom.y_mesh, preset.y_mesh, rtol=1e-10, atol=1e-14)


def test_a_guess_with_a_nan_is_refused_by_name():
    # SciPy's own message for a non-finite guess names neither the guess nor where it is
    problem = load_example("paper-deflection")
    planning = build(problem)
    t = np.linspace(0.0, problem.task.t_final, 11)
    y = np.zeros((2 * planning.ocp.layout.N, t.size))
    y[3, 4] = np.nan
    with pytest.raises(ConfigError, match=r"guess: y must be finite, but y\[3, 4\] is nan \(1 "):
        solve(problem, planning=planning, guess=(t, y))



def test_a_planning_holds_nothing_a_solve_could_append_to():
    # a solve reuses a built planning and must not change it: no list, dict or set in it (the
    # singular configurations the iterates meet are the search's, returned in its outcome)
    planning = build(load_example("paper-deflection"))
    held = {name: type(value) for name, value in vars(planning).items()}
    assert not {name for name, kind in held.items() if kind in (list, dict, set)}, held
