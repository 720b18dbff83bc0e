"""``s_dot >= 0`` on a tip path in s follows the rule of every limit (flexbvp.search.timing_law):
solved without it, added only when the plan runs backwards.

The problems: the paper's arm on the paper's path in s, ``x = 2 cos(2 s)``, at a given final
time, cost ``int Phi^T Phi + R (u^2 + s_ddot^2) dt`` (``R = R_s = 1e-3``).

- Rest to rest in 1 s (``s_dot = 0`` at both ends): the motion runs forwards throughout, so the
  plan is the extremal of the problem without the limit. The oracle is a fixed-time solve of
  the reduced dynamics on the path (``flexbvp.ocp.timing`` with ``flexbvp.solvers.solve_problem``,
  no limit, no smoothing), warm-started from the plan.

The case that needs the limit is the minimum-time example (tests/test_minimum_time.py): without
it the fastest motion overshoots ``s = 1`` before its end.
"""

from __future__ import annotations

import pytest
from numpy.testing import assert_allclose

import flexbvp
from flexbvp.config import parse_problem_text
from flexbvp.ocp.costs import solution_integrals
from flexbvp.ocp.timing import problem_on_path
from flexbvp.planner import build
from flexbvp.search.limited import STATE_TOLERANCE
from flexbvp.solvers import BVP, solve_problem

PROBLEM = """
name: path-speed
robot:
  gravity: 0.0
  links:
    - {length: 2.0, density: 2710.0, area: "sqrt(12*50e-12)", flexible: false}
    - {length: 4.0, density: 2710.0, area: "sqrt(12*50e-12)", flexible: true,
       youngs_modulus: "71e9", second_moment: "50e-12", modes: 2, damping_ratio: 0.0}
task:
  t_final: TF
  tip: {x: "2*cos(2*s)"}
  s_dot: SPEEDS
  tip_point: rigid
  redundant_joints: [1]
initial:
  theta: ["pi/3", 0.27]
  theta_dot: [0.0, 0.0]
  phi: 0.0
  phi_dot: 0.0
  consistency: project
objective: {kind: deflection, C: identity, R: 1.0e-3, R_s: 1.0e-3}
"""


def problem(t_final, speeds):
    speeds = "[" + ", ".join("null" if v is None else str(v) for v in speeds) + "]"
    return parse_problem_text(PROBLEM.replace("TF", str(t_final)).replace("SPEEDS", speeds))


def unlimited_solve(planning, guess, tol=1e-8):
    """The fixed-time problem on the path without ``s_dot >= 0``, solved from ``guess``."""
    base = planning.ocp
    ocp = problem_on_path(
        planning.problem, base.arm, base.module, base.x0[: base.layout.arm_N], base.final
    )
    bvp = BVP(
        lambda t, y: ocp.rhs(t, y),
        ocp.bc,
        0.0,
        ocp.t_final,
        2 * ocp.layout.N,
        fun_jac=lambda t, y: ocp.rhs_jacobian(t, y),
        bc_jac=ocp.bc_jacobian,
    )
    t, y = guess
    solution = solve_problem(bvp, t, y, tol=tol)
    assert solution.success, solution.message
    return ocp, solution


@pytest.mark.slow
def test_a_motion_that_runs_forwards_is_the_extremal_without_the_limit():
    rest = problem(1.0, (0.0, 0.0))
    plan = flexbvp.solve(rest)
    assert plan.success, plan.message
    record = plan.free_time["path_speed"]
    assert record["limited"] is False and record["bound"] == [0.0, None]
    assert plan.smoothing is None  # nothing was smoothed
    assert record["min"] >= -STATE_TOLERANCE * record["size"]
    ocp, oracle = unlimited_solve(build(rest), (plan.mesh, plan.y_mesh))
    # the same extremal: the unpenalised problem's, to the solves' tolerance
    assert_allclose(plan.evaluate(oracle.t)["theta"], oracle.y[:2], atol=1e-7)
    assert_allclose(plan.cost["total"], solution_integrals(ocp, oracle).total, rtol=1e-7)
    # at rest at both ends, exactly as the boundary conditions ask (no penalty's layer)
    assert_allclose(plan.samples["s_dot"][0, [0, -1]], 0.0, atol=1e-12)
