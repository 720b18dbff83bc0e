"""Motions that end at rest: fixed final states, checked before solving and solved.

Oracles: a closed form (an undamped oscillator driven to rest with least control energy,
tests/bvp_cases.py), the task's own kinematics at tf for what final values it implies or
contradicts, and the free-end solution of the same task for the residual vibration.
"""

from __future__ import annotations

import dataclasses

import bvp_cases
import numpy as np
import pytest
from cli_helpers import run as run_cli
from numpy.testing import assert_allclose
from scipy.integrate import simpson

from flexbvp import load_example, parse_problem, solve
from flexbvp.config import Final, dump_problem
from flexbvp.exceptions import ConfigError
from flexbvp.options import SolveOptions
from flexbvp.planner import build, preflight, start_scaling
from flexbvp.search.final_values import ease_final_states, final_value_family
from flexbvp.solvers.conjugate_points import jacobi_check
from flexbvp.solvers.continuation import ContinuationSettings, continuation
from flexbvp.solvers.step_control import StepPolicy


# ------------------------------------------------------------------------- the closed form
def test_the_final_values_continued_from_the_free_end_reach_the_closed_form():
    # free end: u = 0, the oscillator swings freely (lambda = 0); its x(T) is where s = 0 starts
    w, T = 2.0, 3.0
    case, with_final = bvp_cases.oscillator_to_rest(w, T)
    t = np.linspace(0.0, T, 61)
    free = np.zeros((4, t.size))
    free[0], free[1] = np.cos(w * t), -w * np.sin(w * t)
    reached = {0: float(free[0, -1]), 1: float(free[1, -1])}
    family = final_value_family(with_final, reached, {0: 0.0, 1: 0.0})
    result = continuation(
        family,
        1.0,
        2.0,
        t,
        free,
        ContinuationSettings(tol=1e-8, policy=StepPolicy(initial_factor=1.2, max_factor=1.5)),
    )
    assert result.success
    s = np.linspace(0.0, T, 201)
    exact = case.exact(s)
    assert_allclose(result.solution.sol(s), exact, atol=1e-6 * np.max(np.abs(exact)))
    assert_allclose(result.solution.sol(np.array([T]))[:2, 0], [0.0, 0.0], atol=1e-10)


@pytest.mark.parametrize("w, T", [(2.0, 3.0), (1.0, 9.0)])
def test_a_convex_problem_to_rest_has_no_conjugate_point(w, T):
    # least control energy to a fixed end is convex: no conjugate point for any T, even with
    # w T beyond pi, where the free-end oscillator with a state cost would have one. X(T) is
    # singular (both states fixed) and X(t) ~ (T - t)^3 near T: its sign there is rounding.
    case, _ = bvp_cases.oscillator_to_rest(w, T)
    t = np.linspace(0.0, T, 401)
    result = jacobi_check(t, lambda s: case.bvp.fun_jac(s, case.exact(s)), fixed=[0, 1])
    assert result.minimum, result.describe()


@pytest.mark.parametrize("order", [3, 4, 5])
@pytest.mark.parametrize("nodes", [201, 2001])
def test_a_chain_of_integrators_brought_to_rest_has_no_conjugate_point(order, nodes):
    # x^(order) = u, least int u^2, every state fixed at T: convex, so no conjugate point. The
    # fixed states' perturbations grow like (T - t)^1, ^3, ^5, ... from T, so det X is below
    # rounding over the last nodes and its sign there is noise (a sign test that trusted it
    # reported conjugate points at 0.2 to 2 % of T before T on these meshes).
    A = np.diag(np.ones(order - 1), 1)
    b = np.zeros((order, 1))
    b[-1] = 1.0
    H = np.block([[A, -(b @ b.T) / 2], [np.zeros((order, order)), -A.T]])
    t = np.linspace(0.0, 2.0, nodes)
    result = jacobi_check(
        t, lambda s: np.repeat(H[:, :, None], s.size, axis=2), fixed=range(order)
    )
    assert result.minimum, result.describe()


# ------------------------------------------------------------------- requests against the task
@pytest.fixture(scope="module")
def rest_problem():
    return load_example("rest-to-rest")


def test_the_dependent_joint_rate_is_dropped_with_a_note(rest_problem):
    checked = preflight(rest_problem)
    # x = [theta (2), theta_dot (2), phi (2), phi_dot (2)]: theta_dot_2 (index 3) is implied by
    # theta_dot_1 = 0 and X'(tf) = -pi/16 sin(pi) = 0
    assert sorted(checked.final.fixed) == [2, 4, 5, 6, 7]
    assert checked.final.dropped == ("final.theta_dot[1]",)
    assert "final.theta_dot[1] dropped" in checked.final.notes()[0]


def _with_final(problem, **blocks):
    return dataclasses.replace(problem, final=Final(**blocks))


def _consistent_angles(theta1: float) -> tuple[float, float]:
    # the rigid tip's x = 2 cos(theta1) + 4 cos(theta1 + theta2) at X(tf) = 1.5 m
    return theta1, float(np.arccos((1.5 - 2 * np.cos(theta1)) / 4) - theta1)


def test_final_angles_on_the_path_keep_theta_1_and_drop_theta_2(rest_problem):
    angles = _consistent_angles(0.9)
    checked = preflight(_with_final(rest_problem, theta=angles))
    assert checked.final.fixed == {0: 0.9}
    assert checked.final.dropped == ("final.theta[1]",)


def test_final_rates_consistent_with_the_path_are_accepted(rest_problem):
    theta1, theta2 = _consistent_angles(0.9)
    # rigid tip x velocity: -(2 sin t1 + 4 sin(t1 + t2)) t1' - 4 sin(t1 + t2) t2' = X'(tf) = 0
    rate1 = 0.1
    rate2 = -rate1 * (2 * np.sin(theta1) + 4 * np.sin(theta1 + theta2)) / (
        4 * np.sin(theta1 + theta2)
    )
    checked = preflight(
        _with_final(rest_problem, theta=(theta1, theta2), theta_dot=(rate1, float(rate2)))
    )
    assert checked.final.fixed == {0: 0.9, 2: 0.1}


@pytest.mark.parametrize(
    "blocks, message",
    [
        (
            {"theta_dot": (0.0, 0.1)},
            r"final: theta_dot / phi_dot fix every rate the tip velocity depends on",
        ),
        (
            # 2 cos(0.9) + 4 cos(1.2) = 2.693 m against 1.5 m
            {"theta": (0.9, 0.3)},
            r"final: theta / phi put the rigid tip 1\.19 m from the path's end X\(tf\) = "
            r"\(1\.5\) m \(final\.theta\[1\] would have to differ\)",
        ),
        (
            # the arm stretched along x: 2 + 4 = 6 m against 1.5 m, at a configuration where
            # the task Jacobian is zero (so no fixed angle is implied by the others there)
            {"theta": (0.0, 0.0), "phi": (0.0, 0.0)},
            r"final: theta / phi put the rigid tip 4\.5 m from the path's end X\(tf\) = "
            r"\(1\.5\) m \(final\.theta\[0\]",
        ),
        (
            {"theta": _consistent_angles(0.9), "theta_dot": (0.1, 0.0)},
            r"final: theta_dot / phi_dot give the rigid tip a velocity 0\.\d+ m/s off the "
            r"path's X'\(tf\)",
        ),
    ],
)
def test_final_states_that_contradict_the_task_are_refused(rest_problem, blocks, message):
    with pytest.raises(ConfigError, match=message):
        preflight(_with_final(rest_problem, **blocks))


def test_check_refuses_a_contradiction_with_exit_2(rest_problem, tmp_path):
    problem = _with_final(rest_problem, theta=(0.9, 0.3))
    path = tmp_path / "contradiction.yaml"
    path.write_text(dump_problem(problem), encoding="utf-8")
    code, _, err = run_cli(["check", str(path)])
    assert code == 2
    assert err.startswith("error: final: theta / phi put the rigid tip")
    assert "Traceback" not in err


# ------------------------------------------------------------------------------ solved to rest
def _at_rest(solution):
    end = solution.evaluate(np.array([solution.t_final]))
    return max(
        float(np.max(np.abs(end[name][:, -1]))) for name in ("theta_dot", "phi", "phi_dot")
    )


@pytest.fixture(scope="module")
def rest_and_free(rest_problem):
    free = dataclasses.replace(rest_problem, final=Final())
    return solve(rest_problem), solve(free)


def test_rest_to_rest_ends_at_rest_with_a_fraction_of_the_free_end_vibration(rest_and_free):
    rest, free = rest_and_free
    assert rest.success and free.success
    assert _at_rest(rest) <= 1e-6
    # the free end leaves the link vibrating: centimetres (measured 1.4e-2 m)
    assert free.metrics["residual_vibration"] > 1e-3
    assert rest.metrics["residual_vibration"] < 1e-2 * free.metrics["residual_vibration"]
    assert rest.metrics["residual_energy"] < 1e-4 * free.metrics["residual_energy"]
    # the second-order check with five states fixed at tf: a local minimum
    assert rest.second_order.checked and rest.second_order.minimum
    assert any("final.theta_dot[1] dropped" in w for w in rest.warnings)
    # fixing the end costs something: dearer than the free end
    assert rest.cost["total"] > free.cost["total"]


def test_rest_to_rest_at_the_paper_weight(rest_problem):
    # R = 1e-6 by the R-continuation alone (the default search adds direct starts: about a
    # minute, benchmarks/variations.py)
    document = rest_problem.to_dict()
    document["objective"]["R"] = 1e-6
    document["solver"]["starts"] = ["continuation"]
    solution = solve(parse_problem(document))
    assert solution.success
    assert _at_rest(solution) <= 1e-6
    assert solution.second_order.minimum
    free = solve(parse_problem({**document, "final": {}}))
    assert solution.metrics["residual_vibration"] < 1e-2 * free.metrics["residual_vibration"]


def test_the_final_value_continuation_reaches_the_same_rest_to_rest_optimum(rest_and_free):
    # the path the search takes when the plain continuation does not end on a minimum, run on
    # its own: free end at R = 1e-4 first, then the final values moved to rest
    rest, _ = rest_and_free
    planning = build(rest.problem)
    options = SolveOptions.from_problem(rest.problem)
    R_max, start = start_scaling(planning.ocp.R, options)
    t, y = planning.first_guess(options)
    settings = options.continuation_settings(R_max)
    result = ease_final_states(planning, start, t, y, settings, options.guard)
    assert result.success and result.parameter == 1.0
    s = np.linspace(0.0, rest.t_final, 401)
    state, control = planning.ocp.running_cost(s, result.solution.sol(s), 1.0)
    assert_allclose(simpson(state + control, x=s), rest.cost["total"], rtol=1e-5)
    end = result.solution.sol(np.array([rest.t_final]))[:8, 0]
    assert np.max(np.abs(end[[2, 3, 4, 5, 6, 7]])) <= 1e-6
