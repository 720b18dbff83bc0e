"""The arm with a timing law, solved (flexbvp.ocp.timing with flexbvp.solvers).

The paper's arm (link 2 flexible, two modes) on the paper's path in s, ``x = 2 cos(2 s)``
(eq. 24 at ``s = t / 2``), from the paper's start (eq. 27) with the path speed ``s_dot(0) =
1/2``, to ``s(tf) = 1`` with everything else free; cost ``int Phi^T Phi + R (u^2 + s_ddot^2)
dt`` (eq. 14, ``R = R_s = 1e-3``). Oracles: ``H`` is constant along an extremal of an
autonomous problem, and the tip stays on the path (the arm's own kinematics at ``s(t)``); the
free final time of ``w tf + J`` agrees with the minimum over ``tf`` of ``w tf + J(tf)``, ``J(tf)``
the optimum of fixed-time solves (Brent's method on those alone, no transversality).
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.optimize import minimize_scalar
from timing_problems import cosine_path

from flexbvp.config.schema import Limits
from flexbvp.examples import load_example
from flexbvp.ocp.costs import solution_integrals
from flexbvp.ocp.limits import limited_problem
from flexbvp.ocp.timing import autonomous_problem, timing_law_problem
from flexbvp.planner import build
from flexbvp.solvers import BVP, solve_problem
from flexbvp.solvers.free_time import free_final_time

R = 1e-3
TOL = 1e-8


@pytest.fixture(scope="module")
def paper():
    return build(load_example("paper-deflection"))


def problem(paper, t_final):
    base = paper.ocp
    x0 = np.concatenate([base.x0, [0.0, 0.5]])  # at rest on the path, s = 0, s_dot = 1/2
    return timing_law_problem(
        paper.arm,
        base.module,
        cosine_path,
        base.layout.redundant,
        base.Q,
        np.eye(1) * R,
        R,
        x0,
        t_final,
        {8: 1.0},  # s(tf) = 1, s_dot(tf) free
    )


def fixed_time_bvp(ocp):
    return BVP(
        lambda t, y: ocp.rhs(t, y),
        ocp.bc,
        0.0,
        ocp.t_final,
        2 * ocp.layout.N,
        fun_jac=lambda t, y: ocp.rhs_jacobian(t, y),
        bc_jac=ocp.bc_jacobian,
    )


@pytest.fixture(scope="module")
def fixed_time(paper, paper_deflection):
    """The extremal for ``tf = 2`` from the guess ``s = t / 2`` with the arm moving as in the
    paper's problem 1 (the same path at that timing), costates zero."""
    ocp = problem(paper, 2.0)
    t = np.linspace(0.0, 2.0, 41)
    y = np.zeros((2 * ocp.layout.N, t.size))
    y[:8] = paper_deflection.y(t)[:8]
    y[8], y[9] = t / 2, 0.5
    solution = solve_problem(fixed_time_bvp(ocp), t, y, tol=TOL)
    assert solution.success, solution.message
    return ocp, solution


def test_the_hamiltonian_is_constant_along_the_extremal(fixed_time):
    ocp, solution = fixed_time
    t = np.linspace(0.0, 2.0, 401)
    H, _ = autonomous_problem(ocp).hamiltonian(solution.sol(t))
    assert np.ptp(H) <= 1e-8 * np.abs(H).max()
    assert np.abs(H).max() > 1e-3  # not trivially constant: the motion costs something


def test_the_tip_follows_the_path_in_s(fixed_time):
    ocp, solution = fixed_time
    t = np.linspace(0.0, 2.0, 401)
    y = solution.sol(t)
    q, qd = ocp.split(y[: ocp.layout.N])
    tip = ocp.arm.kinematics(q, qd)["tip_rigid"][0]
    assert np.max(np.abs(tip - 2 * np.cos(2 * y[8]))) < 1e-8
    assert y[8, 0] == pytest.approx(0.0, abs=1e-12)
    assert y[8, -1] == pytest.approx(1.0, abs=1e-12)
    # s_dot(tf) is free: its costate vanishes there
    assert abs(y[ocp.layout.N + 9, -1]) < 1e-10


@pytest.mark.slow
def test_the_free_final_time_is_the_minimum_of_fixed_time_solves(paper, fixed_time):
    # w tf + J(tf): J(tf) from fixed-time solves, each warm-started from the last, minimised by
    # Brent's method (bounded); then tf free with the transversality H(tf) + w = 0. J(tf) is
    # accurate to ~1e-13 relative at this tolerance (a solve at 1e-10 changes it by 2e-13), so
    # Brent's minimiser carries ~sqrt(1e-13) of tf, below the 1e-6 asked.
    weight = 0.05  # H = -0.0442 at tf = 2, so the optimum is a little shorter
    ocp, start = fixed_time
    last = {"solution": start}

    def total(tf):
        fixed = problem(paper, tf)
        previous = last["solution"]
        solution = solve_problem(
            fixed_time_bvp(fixed), previous.t * tf / previous.t[-1], previous.y, tol=TOL
        )
        assert solution.success, (tf, solution.message)
        last["solution"] = solution
        return solution_integrals(fixed, solution).total + weight * tf

    brent = minimize_scalar(total, bounds=(1.8, 2.05), method="bounded", options={"xatol": 1e-7})
    assert brent.success and 1.85 < brent.x < 2.0

    free = free_final_time(autonomous_problem(ocp), weight)
    solution = solve_problem(free, start.t / 2.0, start.y, p=[2.0], tol=TOL)
    assert solution.success, solution.message
    tf = solution.extra["p"][0]
    assert tf == pytest.approx(brent.x, rel=1e-6)
    # the cost of the free solve on its own mesh (physical time t = tf tau) is Brent's minimum
    physical = SimpleNamespace(t=solution.t * tf, sol=lambda t: solution.sol(np.asarray(t) / tf))
    assert solution_integrals(ocp, physical).total + weight * tf == pytest.approx(
        brent.fun, rel=1e-9
    )


# ----------------------------------------------------------------------- a closed form


def test_with_no_cost_on_the_arm_the_timing_is_the_double_integrators(paper):
    # Q = 0 and the arm's end free: lambda_arm = 0 solves the arm's costate equations (with
    # lambda_z = 0 the adjoint mu vanishes, and with it G), so u = 0 (joint 1 stays at rest) and
    # s is a double integrator of cost R_s int v^2 from rest at 0 to rest at 1, whatever the
    # flexible arm does: for a fixed tf the cubic s = 3 tau^2 - 2 tau^3 with R_s int v^2 =
    # 12 R_s / tf^3, so w tf + 12 R_s / tf^3 is least at tf^4 = 36 R_s / w, with H = -w.
    # w is chosen for tf = 6 s, slower than the flexible link's first period (~4 s): a faster
    # motion bends it by metres in this linear model
    expected = 6.0
    R_s = 1e-2
    weight = 36 * R_s / expected**4
    base = paper.ocp
    ocp = timing_law_problem(
        paper.arm,
        base.module,
        cosine_path,
        base.layout.redundant,
        np.zeros((8, 8)),
        np.eye(1) * 1e-3,
        R_s,
        np.concatenate([base.x0, [0.0, 0.0]]),
        1.0,
        {8: 1.0, 9: 0.0},
    )
    # the guess: the extremal above for a final time 10 % short (joint 1 at rest, s the cubic,
    # the flexible arm integrated along it; the arm's costates zero, the path's those of the
    # cubic: v = -lambda_s_dot / (2 R_s), lambda_s' = 0, lambda_s_dot' = -lambda_s)
    guess_tf = 0.9 * expected

    def motion(t, x):
        tau = t / guess_tf
        v = 6 * (1 - 2 * tau) / guess_tf**2
        return ocp.state_derivative(np.atleast_1d(t), x[:, None], np.array([[0.0], [v]]))[:, 0]

    tau = np.linspace(0.0, 1.0, 41)
    moved = solve_ivp(
        motion, (0.0, guess_tf), ocp.x0, t_eval=tau * guess_tf, rtol=1e-10, atol=1e-12
    )
    assert moved.success
    N = ocp.layout.N
    y = np.zeros((2 * N, tau.size))
    y[:N] = moved.y
    y[N + 8] = 24 * R_s / guess_tf**3
    y[N + 9] = -12 * R_s * (1 - 2 * tau) / guess_tf**2
    free = free_final_time(autonomous_problem(ocp), weight)
    solution = solve_problem(free, tau, y, p=[guess_tf], tol=TOL)
    assert solution.success, solution.message
    tf = solution.extra["p"][0]
    assert tf == pytest.approx(expected, rel=1e-8)
    check = np.linspace(0.0, 1.0, 101)
    states = solution.sol(check)
    assert np.max(np.abs(states[8] - (3 * check**2 - 2 * check**3))) < 1e-8
    assert np.max(np.abs(ocp.control(check, states)[0])) < 1e-8 * np.max(np.abs(states[9]))
    H, _ = autonomous_problem(ocp).hamiltonian(states)
    np.testing.assert_allclose(H, -weight, rtol=1e-8)


# ----------------------------------------------------------------------- torque limits


@pytest.mark.slow
def test_under_torque_limits_the_hamiltonian_with_its_barriers_is_constant(paper, fixed_time):
    # both joints' torques limited at 0.8 of the free extremal's peaks (4.865 and 0.592 N m):
    # the control [theta_1'', s''] of the law under two torque limits, solved at eps = 0.1 from
    # the free extremal; H with the barriers' terms (autonomous_problem) is constant along it
    ocp, free = fixed_time
    x = free.y[: ocp.layout.N]
    q, qd = ocp.split(x)
    qdd = ocp.accelerations(free.t, x, ocp.control(free.t, free.y))[: ocp.layout.arm_nq]
    peaks = np.max(np.abs(ocp.arm.torques(q, qd, qdd)), axis=1)
    bounds = 0.8 * peaks
    limited = limited_problem(ocp, Limits(torque=tuple(bounds))).at(eps=0.1, cost_scale=0.05)
    solution = solve_problem(fixed_time_bvp(limited), free.t, free.y, tol=1e-6)
    assert solution.success, solution.message
    H, _ = autonomous_problem(limited).hamiltonian(solution.sol(np.linspace(0.0, 2.0, 401)))
    assert np.ptp(H) <= 1e-6 * np.abs(H).max()
    values = limited.limit_values(solution.t, solution.y)
    for item, value in values.items():
        if item.kind == "torque":
            # inside, and pressed against by the barrier's law (without it the peak was 1.25x)
            assert np.max(np.abs(value)) < bounds[item.index]
            assert np.max(np.abs(value)) > 0.9 * bounds[item.index]
