"""A tip path in s with a free final time, solved by flexbvp.solve (flexbvp.search.timing_law),
and what its output folder reports.

The problem: the paper's arm on the paper's path in s, ``x = 2 cos(2 s)``, from the paper's
start with the path speed ``s_dot(0) = 1/2``, to ``s(tf) = 1`` with everything else free; cost
``0.05 tf + int Phi^T Phi + R (u^2 + s_ddot^2) dt`` (``R = R_s = 1e-3``). The oracle is
independent of the search: ``w tf + J(tf)`` minimised over ``tf`` by Brent's method, ``J(tf)``
the optimum of fixed-time solves of the reduced dynamics (``flexbvp.ocp.timing`` with
``flexbvp.solvers.solve_problem``, no transversality, no smoothing). The motion runs forwards
all the way (``s_dot`` above 0.2), so the planner solves it without the limit ``s_dot >= 0``
(flexbvp.search.timing_law) and nothing is smoothed.
"""

from __future__ import annotations

import csv
import json

import numpy as np
import pytest
from numpy.testing import assert_allclose
from scipy.optimize import minimize_scalar

import flexbvp
from flexbvp.config import parse_problem_text
from flexbvp.exceptions import ConfigError
from flexbvp.ocp.costs import solution_integrals
from flexbvp.ocp.timing import autonomous_problem, problem_on_path
from flexbvp.planner import build
from flexbvp.report import write_output
from flexbvp.saved_solution import load_solution
from flexbvp.solvers import BVP, solve_problem

WEIGHT = 0.05
TOL = 1e-8

PROBLEM = """
name: free-time-deflection
robot:
  gravity: 0.0
  links:
    - {length: 2.0, density: 2710.0, area: "sqrt(12*50e-12)", flexible: false}
    - {length: 4.0, density: 2710.0, area: "sqrt(12*50e-12)", flexible: true,
       youngs_modulus: "71e9", second_moment: "50e-12", modes: 2, damping_ratio: 0.0}
task:
  t_final: free
  t_final_range: RANGE
  t_final_guess: 2.0
  tip: {x: "2*cos(2*s)"}
  s_dot: [0.5, null]
  tip_point: rigid
  redundant_joints: [1]
initial:
  theta: ["pi/3", 0.27]
  theta_dot: [0.0, 0.0]
  phi: 0.0
  phi_dot: 0.0
  consistency: project
objective: {kind: deflection, C: identity, R: 1.0e-3, R_s: 1.0e-3, time: 0.05}
solver: {tol: 1.0e-8}
"""


def problem(t_range=(1.5, 3.0)):
    return parse_problem_text(PROBLEM.replace("RANGE", f"[{t_range[0]}, {t_range[1]}]"))


def fixed_time_ocp(planning, t_final):
    """The reduced dynamics on the path in s at a given final time, without the limit
    ``s_dot >= 0`` (the planner's problem before its limits)."""
    base = planning.ocp
    ocp = problem_on_path(
        planning.problem, base.arm, base.module, base.x0[: base.layout.arm_N], base.final
    )
    ocp.t_final = float(t_final)
    return ocp


def fixed_time_solve(ocp, guess):
    t, y = guess
    bvp = BVP(
        lambda t, y: ocp.rhs(t, y),
        ocp.bc,
        0.0,
        ocp.t_final,
        2 * ocp.layout.N,
        fun_jac=lambda t, y: ocp.rhs_jacobian(t, y),
        bc_jac=ocp.bc_jacobian,
    )
    solution = solve_problem(bvp, t * ocp.t_final / t[-1], y, tol=TOL)
    assert solution.success, (ocp.t_final, solution.message)
    return solution


@pytest.fixture(scope="module")
def free():
    solution = flexbvp.solve(problem())
    assert solution.success, solution.message
    return solution


@pytest.mark.slow
def test_the_free_final_time_is_brents_minimum_of_fixed_time_solves(free):
    planning = build(problem())
    last = {"guess": (free.mesh, free.y_mesh)}

    def total(tf):
        ocp = fixed_time_ocp(planning, tf)
        solution = fixed_time_solve(ocp, last["guess"])
        last["guess"] = (solution.t, solution.y)
        return solution_integrals(ocp, solution).total + WEIGHT * tf

    brent = minimize_scalar(total, bounds=(1.7, 2.1), method="bounded", options={"xatol": 1e-7})
    assert brent.success
    assert_allclose(free.t_final, brent.x, rtol=1e-5)
    # the cost reported is the one minimised, w tf included: Brent's minimum value
    assert_allclose(free.cost["time"], WEIGHT * free.t_final, rtol=1e-15)
    assert_allclose(free.cost["total"], brent.fun, rtol=1e-6)
    assert free.free_time["bound"] is None
    assert abs(free.free_time["stationarity"]) <= 1e-6 * WEIGHT
    # the plan is in physical time on [0, tf], on the path, ending at s = 1
    s = free.samples
    assert s["t"][-1] == free.t_final
    assert_allclose(s["s"][0, [0, -1]], [0.0, 1.0], atol=1e-10)
    assert_allclose(s["s_dot"][0, 0], 0.5, atol=1e-10)
    assert np.all(s["s_dot"] > 0)
    assert free.metrics["max_tracking_error"] < 1e-8


@pytest.mark.slow
def test_an_optimum_below_the_range_is_its_lower_bound_with_the_kkt_sign():
    # the optimum (1.92 s) lies below [2, 3]: the plan is the problem at tf = 2, and
    # w + H(2) > 0 there, H from an independent fixed-time solve at tf = 2
    solution = flexbvp.solve(problem((2.0, 3.0)))
    assert solution.success, solution.message
    assert solution.t_final == 2.0
    assert solution.free_time["bound"] == "lower"
    ocp = fixed_time_ocp(build(problem((2.0, 3.0))), 2.0)
    fixed = fixed_time_solve(ocp, (solution.mesh, solution.y_mesh))
    H, _ = autonomous_problem(ocp).hamiltonian(fixed.y)
    assert WEIGHT + H[-1] > 0
    assert_allclose(solution.free_time["stationarity"], WEIGHT + H[-1], rtol=1e-4)
    assert "at the lower bound" in solution.message


@pytest.mark.slow
def test_the_output_folder_reports_the_free_final_time(free, tmp_path):
    folder = write_output(free, tmp_path / "out", plots=False)
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    assert summary["t_final"] == free.t_final
    assert summary["t_final_free"] is True
    assert summary["t_final_range"] == [1.5, 3.0]
    assert summary["t_final_search"]["bound"] is None
    assert [p["name"] for p in summary["t_final_search"]["phases"]][0] == "fixed"
    assert summary["columns"]["t_final"] == "s" and summary["columns"]["s_dot"] == "1/s"
    # nothing smoothed: s_dot >= 0 held without its limit, as the record says
    assert summary["limits"]["smoothing"] is None
    speed = summary["t_final_search"]["path_speed"]
    assert speed["limited"] is False and speed["bound"] == [0.0, None]
    assert 0.2 < speed["min"] <= np.min(free.samples["s_dot"])
    with open(folder / "trajectory.csv", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    header, values = rows[0], np.array(rows[1:], dtype=float)
    assert header[:3] == ["t", "t_final", "theta_1"]
    assert header[header.index("phi_dot_2") + 1 : header.index("u_1")] == ["s", "s_dot"]
    assert header[-1] == "lambda_10"
    assert_allclose(values[:, 1], free.t_final, rtol=1e-11)
    assert_allclose(values[[0, -1], header.index("s")], [0.0, 1.0], atol=1e-10)
    report = (folder / "report.md").read_text(encoding="utf-8")
    assert f"tf = {free.t_final:.8g} s, inside the range" in report
    # the folder reloads at its own final time (the problem file holds the guess)
    again = load_solution(folder)
    assert again.t_final == free.t_final
    t = np.linspace(0.0, free.t_final, 7)
    assert_allclose(again.evaluate(t)["theta"], free.evaluate(t)["theta"], atol=1e-8)


def test_a_guess_is_refused_on_a_path_in_s():
    with pytest.raises(ConfigError, match="guess: not taken on a tip path in s"):
        flexbvp.solve(problem(), guess=(np.zeros(2), np.zeros((20, 2))))
