"""The torque limit's affine form ``tau = a(x) u + c(x)`` in long double.

Where a torque bound binds, ``c`` (the torque at ``u = 0``) is a small difference of large
terms, and the barrier's multiplier ``nu = w / (B - a u - c)`` carries its round-off amplified
by ``1 / eps`` (docs/solver.md, "The elbow's torque"). The oracle here is an evaluation of the
same chain (the arm's ``M``, ``d`` and tip kinematics, the reduced system ``E qdd + e =
[Xdd; 0]``, its solve, ``M_1 qdd + d_1``) from the symbolic derivation by mpmath at 40 digits:
independent of the printer, the generated code and LAPACK.
"""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexbvp import load_example
from flexbvp.config.schema import Limits
from flexbvp.planner import build

mpmath = pytest.importorskip("mpmath")
sp = pytest.importorskip("sympy")

#: long double's unit round-off on this platform (a 64-bit mantissa on x86-64)
LONG_EPS = float(np.finfo(np.longdouble).eps)
DOUBLE_EPS = float(np.finfo(float).eps)
pytestmark = pytest.mark.skipif(
    LONG_EPS > 1e-3 * DOUBLE_EPS, reason="numpy.longdouble is no wider than a double here"
)


@pytest.fixture(scope="module")
def limited():
    problem = load_example("paper-deflection")
    return build(dataclasses.replace(problem, limits=Limits(torque=(None, 0.25)))).ocp


@pytest.fixture(scope="module")
def exact(limited):
    """The mpmath functions of the arm's terms (``M``, ``d``, the rigid tip's Jacobian and
    ``Jdot qd``), from the symbolic derivation."""
    from flexbvp.model.lagrangian import derive_arm

    arm = derive_arm(limited.arm.structure)
    q, qd = sp.Matrix(arm.q), sp.Matrix(arm.qd)
    tip = arm.tip_rigid if limited.module.TIP_POINT == "rigid" else arm.tip_elastic
    jacobian = tip.jacobian(q)
    jdot_qd = (jacobian * qd).jacobian(q) * qd
    symbols = (*arm.q, *arm.qd, *arm.params)
    terms = [arm.mass_matrix, arm.forcing, jacobian, jdot_qd]
    return [sp.lambdify(symbols, term, "mpmath") for term in terms]


def _exact_torque_form(limited, exact, t, x, joint):
    """``a`` and ``c`` of ``tau_joint`` at one state ``x`` (N,) and time ``t``, at 40 digits."""
    lay = limited.layout
    n, arm_nq = lay.n, lay.arm_nq
    rows = [{"x": 0, "y": 1}[c] for c in limited.module.TASK_COORDINATES]
    with mpmath.workdps(40):
        q, qd = limited.split(x[:, None])
        values = [mpmath.mpf(float(v)) for v in (*q[:, 0], *qd[:, 0], *limited.arm.params)]
        mass, forcing, jacobian, jdot_qd = (mpmath.matrix(f(*values)) for f in exact)
        xdd = limited._tip_acceleration(np.array([t]))[:, 0]
        E = mpmath.matrix(lay.constraints, arm_nq)
        e = mpmath.matrix(lay.constraints, 1)
        for i, row in enumerate(rows):
            for j in range(arm_nq):
                E[i, j] = jacobian[row, j]
            e[i] = jdot_qd[row] - mpmath.mpf(float(xdd[i]))
        for i in range(lay.r):
            for j in range(arm_nq):
                E[len(rows) + i, j] = mass[n + i, j]
            e[len(rows) + i] = forcing[n + i]
        zc, (uc,) = list(lay.z_columns), list(lay.u_columns)
        E_z = mpmath.matrix([[E[i, j] for j in zc] for i in range(lay.constraints)])
        E_u = mpmath.matrix([E[i, uc] for i in range(lay.constraints)])
        P_z = -mpmath.lu_solve(E_z, E_u)
        p0_z = -mpmath.lu_solve(E_z, e)
        a = mass[joint, uc] + sum(mass[joint, j] * P_z[k] for k, j in enumerate(zc))
        c = forcing[joint] + sum(mass[joint, j] * p0_z[k] for k, j in enumerate(zc))
        terms = max(abs(forcing[joint]), *(abs(mass[joint, j] * p0_z[k]) for k, j in enumerate(zc)))
        return float(a), float(c), float(terms)


def _double_form(limited, t, x, joints):
    """``P``, ``p0`` of the law in double (what ``_law`` hands to ``_limited_torques``) and
    ``a``, ``c`` formed from them in double by the double generated code."""
    from flexbvp.ocp.problem import _points_first

    lay = limited.layout
    m = x.shape[1]
    _, e_z, e_u, offset, jets = limited._system_and_jets(t, x)
    P = np.zeros((m, lay.nq, lay.controls))
    P[:, lay.u_columns, np.arange(lay.controls)] = 1.0
    P[:, lay.z_columns] = -np.linalg.solve(e_z, e_u)
    p0 = np.zeros((m, lay.nq))
    p0[:, lay.z_columns] = -np.linalg.solve(e_z, offset[..., None])[..., 0]
    mass, forcing = limited.arm.dynamics(*limited.split(x))
    M1 = np.zeros((m, len(joints), lay.nq))  # s_ddot (on a path in s) moves no torque
    M1[:, :, : lay.arm_nq] = _points_first(mass)[:, joints, :]
    a = M1 @ P
    c = np.einsum("mtq,mq->mt", M1, p0) + _points_first(forcing)[:, joints]
    return P, p0, jets, a, c


def _states_on_the_bound(limited, bound, count, seed=0):
    """States of fast motions (velocities of several rad/s, the torque's terms large) moved
    along ``theta_dot_2`` until the elbow's ``c`` is the bound: where the limit binds, the
    cancellation is as large as the terms allow."""
    rng = np.random.default_rng(seed)
    N = limited.layout.N
    x = limited.x0[:, None] + rng.uniform(-1.0, 1.0, (N, count))
    x[limited.layout.velocity_index] *= 6.0
    t = rng.uniform(0.0, limited.t_final, count)
    column = limited.layout.velocity_index[1]
    for _ in range(30):  # Newton on theta_dot_2 in double, the slope by differences
        c = _double_form(limited, t, x, [1])[4][:, 0]
        shifted = x.copy()
        shifted[column] += 1e-6
        slope = (_double_form(limited, t, shifted, [1])[4][:, 0] - c) / 1e-6
        x[column] -= (c - bound) / slope
    # those that reached the bound (c is quadratic in theta_dot_2: some states have no root)
    reached = np.abs(_double_form(limited, t, x, [1])[4][:, 0] - bound) < 1e-9
    return t[reached], x[:, reached]


def test_the_limited_torque_is_formed_to_its_own_rounding_where_the_bound_binds(limited, exact):
    bound = 0.25
    t, x = _states_on_the_bound(limited, bound, 40)
    P, p0, jets, a_double, c_double = _double_form(limited, t, x, [1])
    a, c = limited._limited_torques(t, x, [1], jets, P, p0, np.arange(t.size))
    worst_double, worst, large = 0.0, 0.0, 0
    for i in range(t.size):
        a_exact, c_exact, terms = _exact_torque_form(limited, exact, t[i], x[:, i], 1)
        assert abs(c_exact - bound) < 1e-6
        large += terms > 10 * bound  # a large cancellation
        # rounded once to double: half an ulp of c, plus long double's round-off of the terms
        assert abs(c[i, 0] - c_exact) <= 0.5 * np.spacing(bound) + 64 * LONG_EPS * terms
        assert a[i, 0, 0] == pytest.approx(a_exact, rel=4 * DOUBLE_EPS, abs=64 * LONG_EPS * terms)
        worst = max(worst, abs(c[i, 0] - c_exact))
        worst_double = max(worst_double, abs(c_double[i, 0] - c_exact))
    assert large >= 8
    # the double formation is no oracle: its round-off is what the long double removes
    assert worst_double > 8 * worst


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1))
def test_the_long_double_terms_are_the_double_codes_to_its_round_off(limited, seed):
    # the generated long-double function is the arm module's dynamics and kinematics printed
    # again: on random states they agree to the double code's round-off, output by output
    rng = np.random.default_rng(seed)
    arm = limited.arm
    nq = limited.layout.arm_nq
    q, qd = rng.uniform(-3.0, 3.0, (nq, 7)), rng.uniform(-5.0, 5.0, (nq, 7))
    module = limited.torque_module
    extended = (
        *module.extended_dynamics(q, qd, arm.params),
        *module.extended_kinematics_rigid(q, qd, arm.params),
        *module.extended_kinematics_elastic(q, qd, arm.params),
    )
    assert all(term.dtype == np.longdouble for term in extended)
    mass, forcing = arm.dynamics(q, qd)
    kinematics = arm.kinematics(q, qd)
    double = (
        mass,
        forcing,
        kinematics["jacobian_rigid"],
        kinematics["jdot_qd_rigid"],
        kinematics["jacobian_elastic"],
        kinematics["jdot_qd_elastic"],
    )
    for long_term, term in zip(extended, double, strict=True):
        size = np.max(np.abs(term))
        assert np.max(np.abs(long_term.astype(float) - term)) <= 1e-15 * size


def test_the_refined_solve_reaches_long_double_round_off():
    from flexbvp.ocp.limits import _refined_solve

    rng = np.random.default_rng(3)
    a = rng.standard_normal((20, 4, 4)).astype(np.longdouble)
    x_exact = rng.standard_normal((20, 4, 2)).astype(np.longdouble)
    b = a @ x_exact  # in long double: x_exact solves it to long double's round-off
    guess = np.linalg.solve(a.astype(float), b.astype(float))
    x = _refined_solve(a, b, guess)
    assert np.array_equal(x, _refined_solve(a, b, guess, np.linalg.inv(a.astype(float))))
    assert x.dtype == np.longdouble
    condition = np.linalg.cond(a.astype(float))[:, None, None]
    error = np.abs(x - x_exact) / np.max(np.abs(x_exact), axis=(1, 2), keepdims=True)
    assert np.all(error <= 16 * condition * LONG_EPS)
    assert np.max(np.abs(guess - x_exact.astype(float))) > 100 * np.max(np.abs(x - x_exact))


def test_on_a_path_in_s_the_long_double_form_is_the_double_ones_to_its_round_off():
    # the minimum-time example (a tip path in s, torque bounds on both joints): the reduced
    # system gains the path's column and term (OptimalControlProblem._timing_system), which
    # the long-double assembly repeats
    ocp = build(load_example("minimum-time")).ocp
    lay = ocp.layout
    assert lay.timing
    rng = np.random.default_rng(5)
    m = 40
    x = ocp.x0[:, None] + 0.1 * rng.standard_normal((lay.N, m))
    x[lay.path_index] = rng.uniform(0.05, 0.95, m)
    x[lay.path_index + 1] = rng.uniform(0.1, 2.0, m)
    t = np.zeros(m)
    joints = [0, 1]
    P, p0, jets, a_double, c_double = _double_form(ocp, t, x, joints)
    a, c = ocp._limited_torques(t, x, joints, jets, P, p0, np.arange(m))
    assert a.shape == (m, 2, lay.controls)
    terms = np.max(np.abs(c_double)) + np.max(np.abs(p0)) * np.max(np.abs(a_double))
    assert np.max(np.abs(c - c_double)) <= 1e-14 * terms
    assert np.max(np.abs(a - a_double)) <= 1e-14 * np.max(np.abs(a_double))


def test_an_extended_function_computes_in_long_double_throughout():
    # the printer's long-double mode: arguments, intermediates, rationals and outputs, against
    # mpmath at 40 digits; the same function printed in double is off by a double's round-off
    from flexbvp.codegen.printer import (
        Argument,
        FunctionSpec,
        Output,
        compile_source,
        generate_module,
    )

    x, p = sp.symbols("x p_1", real=True)
    value = sp.sin(x) ** 2 * sp.Rational(1, 3) + sp.cos(x + p) * x - sp.sqrt(x) / 7
    functions = {}
    for extended in (False, True):
        spec = FunctionSpec(
            "f",
            (Argument("q", (x,)), Argument("p", (p,))),
            (Output("out", [value]),),
            extended=extended,
        )
        functions[extended] = compile_source(generate_module([spec]))["f"]
    points = np.linspace(0.1, 3.0, 50)
    long_out = functions[True](points[None, :], [0.75])[0]
    double_out = functions[False](points[None, :], [0.75])[0]
    assert long_out.dtype == np.longdouble and double_out.dtype == float
    exact = sp.lambdify((x, p), value, "mpmath")

    def error(v, t):
        # a long double is exactly the sum of two doubles: its head and the rest
        head = float(v)
        rest = float(np.longdouble(v) - np.longdouble(head))
        return abs(mpmath.mpf(head) + mpmath.mpf(rest) - exact(mpmath.mpf(t), mpmath.mpf(0.75)))

    with mpmath.workdps(40):
        long_error = max(float(error(v, t)) for v, t in zip(long_out, points, strict=True))
        double_error = max(float(error(v, t)) for v, t in zip(double_out, points, strict=True))
    assert long_error <= 16 * LONG_EPS
    assert double_error > 8 * long_error
