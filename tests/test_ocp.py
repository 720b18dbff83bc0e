"""The reduced dynamics and the necessary conditions, checked without solving anything.

Oracles: the equations the reduction must satisfy (eqs. 2 and 9 evaluated with the arm's own
M, d, J), stationarity of the Hamiltonian in u (eq. 21) by finite differences, and the
analytic Jacobians of the boundary problem against central finite differences.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp.config import parse_problem
from flexbvp.examples import load_example
from flexbvp.planner import build


def _variant(name, **changes):
    document = load_example("paper-deflection").to_dict()
    for path, value in changes.items():
        target = document
        keys = path.split(".")
        for key in keys[:-1]:
            target = target[int(key)] if isinstance(target, list) else target[key]
        target[keys[-1]] = value
    document["name"] = name
    return parse_problem(document)


PROBLEMS = {
    "paper": lambda: load_example("paper-deflection"),
    # gravity, damping, payload and an elastic tip: every term of d and of the task constraint
    "loaded-elastic-tip": lambda: _variant(
        "loaded",
        **{
            "robot.gravity": 9.81,
            "robot.payload": {"mass": 0.2, "inertia": 0.01},
            "robot.links.1.damping_ratio": 0.05,
            "robot.links.0.joint_damping": 0.3,
            "task.tip_point": "elastic",
        },
    ),
}


@pytest.fixture(scope="module", params=sorted(PROBLEMS))
def planning(request):
    return build(PROBLEMS[request.param]())


def _random_y(planning, m, seed):
    rng = np.random.default_rng(seed)
    N = planning.ocp.layout.N
    y = np.zeros((2 * N, m))
    y[:N] = planning.ocp.x0[:, None] + 0.2 * rng.standard_normal((N, m))
    y[N:] = 0.3 * rng.standard_normal((N, m))
    return rng.uniform(0.0, 2.0, m), y


def test_reduced_dynamics_satisfy_the_elastic_equations_and_the_task(planning):
    ocp, arm = planning.ocp, planning.arm
    t, y = _random_y(planning, 7, seed=1)
    x = y[: ocp.layout.N]
    u = np.random.default_rng(2).standard_normal((len(ocp.layout.redundant), t.size))
    qdd = ocp.accelerations(t, x, u)
    q, qd = ocp.split(x)
    M, d = arm.dynamics(q, qd)
    n = arm.num_joints
    # eq. (2): the elastic rows of M qdd + d vanish
    elastic = np.einsum("ij...,j...->i...", M, qdd)[n:] + d[n:]
    assert_allclose(elastic, 0.0, atol=1e-9 * max(1.0, np.abs(d).max()))
    # eq. (9): J qdd + Jdot qd = Xdd on the constrained coordinates
    kin = arm.kinematics(q, qd)
    point = planning.problem.task.tip_point
    rows = [{"x": 0, "y": 1}[c] for c in planning.problem.task.coordinates]
    lhs = (
        np.einsum("ij...,j...->i...", kin[f"jacobian_{point}"][rows], qdd)
        + kin[f"jdot_qd_{point}"][rows]
    )
    _, _, xdd = planning.problem.task.tip_jets(t)
    assert_allclose(lhs, xdd, atol=1e-9)
    # the redundant joints' accelerations are the control itself (eq. 11)
    assert_allclose(qdd[list(ocp.layout.redundant)], u)


# R scaled to 1: the random costates then give controls of order 1, and finite differences of
# the Hamiltonian are not swamped by the rounding of u^T R u at u ~ 1e5
R_SCALE = 1e6


def test_control_law_makes_the_hamiltonian_stationary(planning):
    ocp = planning.ocp
    N = ocp.layout.N
    t, y = _random_y(planning, 5, seed=3)
    u = ocp.control(t, y, R_SCALE)

    def hamiltonian(v):
        xdot = ocp.state_derivative(t, y[:N], v)
        x = y[:N]
        return (
            np.einsum("im,ij,jm->m", x, ocp.Q, x)
            + R_SCALE * np.einsum("im,ij,jm->m", v, ocp.R, v)
            + np.sum(y[N:] * xdot, axis=0)
        )

    h = 1e-6
    for k in range(u.shape[0]):
        step = np.zeros_like(u)
        step[k] = h
        gradient = (hamiltonian(u + step) - hamiltonian(u - step)) / (2 * h)
        assert_allclose(gradient, 0.0, atol=1e-6)


def test_costate_equations_are_minus_dH_dx(planning):
    ocp = planning.ocp
    N = ocp.layout.N
    t, y = _random_y(planning, 4, seed=4)
    u = ocp.control(t, y, R_SCALE)
    rhs = ocp.rhs(t, y, R_SCALE)

    def hamiltonian(x):
        xdot = ocp.state_derivative(t, x, u)
        return np.einsum("im,ij,jm->m", x, ocp.Q, x) + np.sum(y[N:] * xdot, axis=0)

    h = 1e-6
    for k in range(N):
        step = np.zeros((N, t.size))
        step[k] = h
        dh_dx = (hamiltonian(y[:N] + step) - hamiltonian(y[:N] - step)) / (2 * h)
        assert_allclose(rhs[N + k], -dh_dx, rtol=1e-6, atol=1e-6)


def test_analytic_jacobian_equals_finite_differences(planning):
    ocp = planning.ocp
    t, y = _random_y(planning, 3, seed=5)
    for R_scale in (1.0, 1e3):
        analytic = ocp.rhs_jacobian(t, y, R_scale)
        numeric = np.zeros_like(analytic)
        h = 1e-6
        for k in range(y.shape[0]):
            step = np.zeros_like(y)
            step[k] = h
            numeric[:, k] = (ocp.rhs(t, y + step, R_scale) - ocp.rhs(t, y - step, R_scale)) / (
                2 * h
            )
        assert_allclose(analytic, numeric, rtol=1e-5, atol=1e-6 * np.abs(analytic).max())


@pytest.mark.parametrize("seed", range(5))
def test_one_point_gives_the_digits_of_the_same_point_among_others(planning, seed):
    """The generated code is called on NumPy scalars for a single point (an integrator's call)
    and on arrays otherwise (``flexbvp.ocp.problem._generated``): the right-hand side, its
    Jacobian and the accelerations at one point equal those of that point in a batch of 7, to
    rounding. Scalar and array sines, cosines and powers may differ in the last bit, and an
    entry that is a sum of large terms shows that relative to the largest entry, not to itself
    (measured: 2e-13 of the largest Jacobian entry, 1e9), hence the norm-wise test."""
    ocp = planning.ocp
    t, y = _random_y(planning, 7, seed)
    N = ocp.layout.N
    u = np.random.default_rng(seed).standard_normal((len(ocp.layout.redundant), 7))
    batch = (ocp.rhs(t, y), ocp.rhs_jacobian(t, y), ocp.accelerations(t, y[:N], u))
    for k in (0, 3, 6):
        one = (
            ocp.rhs(t[k : k + 1], y[:, k : k + 1]),
            ocp.rhs_jacobian(t[k : k + 1], y[:, k : k + 1]),
            ocp.accelerations(t[k : k + 1], y[:N, k : k + 1], u[:, k : k + 1]),
        )
        for single, many in zip(one, batch, strict=True):
            assert single.shape[-1] == 1
            scale = np.max(np.abs(many[..., k]))
            assert np.max(np.abs(single[..., 0] - many[..., k])) <= 1e-12 * scale


def test_boundary_conditions_and_their_jacobian(planning):
    ocp = planning.ocp
    N = ocp.layout.N
    rng = np.random.default_rng(6)
    ya, yb = rng.standard_normal(2 * N), rng.standard_normal(2 * N)
    residual = ocp.bc(ya, yb)
    assert_allclose(residual[:N], ya[:N] - ocp.x0)  # x(0) = x0
    assert_allclose(residual[N:], yb[N:])  # lambda(tf) = 0 (eq. 23)
    dya, dyb = ocp.bc_jacobian(ya, yb)
    h = 1e-7
    for k in range(2 * N):
        e = np.zeros(2 * N)
        e[k] = h
        assert_allclose((ocp.bc(ya + e, yb) - ocp.bc(ya - e, yb)) / (2 * h), dya[:, k], atol=1e-8)
        assert_allclose((ocp.bc(ya, yb + e) - ocp.bc(ya, yb - e)) / (2 * h), dyb[:, k], atol=1e-8)


def test_a_fixed_final_state_replaces_its_costate_condition():
    problem = _variant("rest", **{"final": {"phi": 0.0, "phi_dot": 0.0}})
    ocp = build(problem).ocp
    N, n, r = ocp.layout.N, ocp.layout.n, ocp.layout.r
    fixed = list(range(2 * n, 2 * n + 2 * r))
    assert sorted(ocp.final) == fixed
    rng = np.random.default_rng(7)
    ya, yb = rng.standard_normal(2 * N), rng.standard_normal(2 * N)
    residual = ocp.bc(ya, yb)
    assert_allclose(residual[N + np.array(fixed)], yb[fixed])  # Phi(tf) = 0, Phi_dot(tf) = 0
    free = [k for k in range(N) if k not in fixed]
    assert_allclose(residual[N + np.array(free)], yb[N + np.array(free)])


@pytest.mark.parametrize("name", sorted(PROBLEMS))
def test_a_motion_through_a_singular_configuration_is_found_between_nodes(name):
    """With the task in x and joint 2 dependent, ``E_z = dx_tip/dtheta_2`` is, at zero
    deflection, ``-L2 sin(theta_1 + theta_2)`` (the elastic tip adds terms in ``Phi`` only): it
    vanishes where the arm is straight. A motion with ``theta_1 + theta_2 = t - 1`` passes there
    at t = 1 s, between the nodes of a coarse mesh; linear interpolation of ``det E_z`` (odd in
    ``t - 1``) finds it to O(h^3)."""
    planning = build(PROBLEMS[name]())
    ocp = planning.ocp
    t = np.linspace(0.0, 2.0, 12)
    x = np.zeros((ocp.layout.N, t.size))
    x[0] = 0.3
    x[1] = t - 1.0 - 0.3
    x[3] = 1.0  # theta_2 rate
    crossing = ocp.singular_crossing(t, x)
    assert crossing == pytest.approx(1.0, abs=1e-3)
    bent = x.copy()
    bent[1] = 0.5 + 0.2 * t  # theta_1 + theta_2 from 0.8 to 1.2 rad: never straight
    assert ocp.singular_crossing(t, bent) is None
