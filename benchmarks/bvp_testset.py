"""The Mazzia-Cash BVP test set, solved by each method of ``flexbvp.solvers.solve_bvp``.

    python benchmarks/bvp_testset.py [--methods scipy,collocation,collocation6,shooting,auto]
                                     [--only T2]
                                     [--tol 1e-3] [--max-nodes 5000] [--time-limit 120]

The problems are T1-T33 of F. Mazzia and J. R. Cash, "A Fortran test set for boundary value
problem solvers", AIP Conf. Proc. 1648, 020009 (2015), restated here as first-order systems on
their own intervals with their closed-form solutions where the set gives one (T1-T18, T20,
T21). Most are singularly perturbed: ``eps`` sets the layer width, and each problem is posed at
the ``eps`` values of :data:`INSTANCES` (75 instances in all). Each instance starts from a plain
guess on two nodes: the boundary values joined by a straight line, derivatives zero. An
instance marked ``sweep`` is reached the way a user reaches a hard ``eps``: ten solves with
``eps`` from ``10 eps`` (or ``100 eps``) down to ``eps``, each from the previous answer of the
same method.

Every instance is solved by plain ``scipy.integrate.solve_bvp`` ("scipy") and by
``flexbvp.solvers.solve_bvp`` with ``method`` "collocation", "collocation6" (the sixth-order
Lobatto collocation), "shooting" and "auto", all with the exact Jacobians, the same ``tol`` and
``max_nodes``. A cell gives the time, the error and, for the collocation methods, the final
mesh's nodes; the totals sum the nodes over the instances every collocation method solved. A
solve is **ok** when it reports success and its answer is within ``ACCURACY = 1e-3`` of the
reference at 401 points, in every component relative to that component's size (``|y_i - ref_i| /
max(1, max |ref_i|)``). The reference is the closed form, or else a tight solve (plain
``solve_bvp`` at ``tol = 1e-8`` with up to 10^6 nodes, swept in ``eps`` like the instance;
instances whose tight solve fails have no reference and count as ok on success alone; the table
marks them).

The table and totals go to ``benchmarks/results/bvp_testset.md`` (``--output``).
"""

from __future__ import annotations

import argparse
import math
import platform
import sys
import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy
from scipy.integrate import solve_bvp as scipy_solve_bvp
from scipy.special import airy, erf

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent))

from flexbvp.solvers import solve_bvp  # noqa: E402

ACCURACY = 1e-3
METHODS = ("scipy", "collocation", "collocation6", "shooting", "auto")
#: The methods whose final mesh is a collocation mesh (their node counts are compared).
MESH_METHODS = ("scipy", "collocation", "collocation6")
PI = np.pi


@dataclass(frozen=True)
class Problem:
    """One test problem: ``y' = fun(x, y, eps)``, ``bc(ya, yb, eps) = 0`` on ``[a, b]``.

    ``guess(eps)`` gives the values at ``a`` and ``b`` of the two-node guess (shape (n, 2));
    ``exact(x, eps)`` the closed form (shape (n, len(x))) or None.
    """

    name: str
    a: float
    b: float
    fun: Callable
    jac: Callable
    bc: Callable
    bc_jac: Callable
    guess: Callable
    exact: Callable | None = None


def scalar(name, a, b, F, Fu, Fv, ua, ub, exact=None, dexact=None):
    """A problem ``u'' = F(x, u, v, eps)``, ``v = u'``, with ``u(a) = ua(eps)``, ``u(b) = ub(eps)``.

    ``Fu`` and ``Fv`` are its partial derivatives; ``exact``/``dexact`` the closed form of ``u``
    and ``u'``.
    """

    def fun(x, y, eps):
        return np.vstack([y[1], F(x, y[0], y[1], eps)])

    def jac(x, y, eps):
        m = np.size(x)
        J = np.zeros((2, 2, m))
        J[0, 1] = 1.0
        J[1, 0] = Fu(x, y[0], y[1], eps) * np.ones(m)
        J[1, 1] = Fv(x, y[0], y[1], eps) * np.ones(m)
        return J

    def bc(ya, yb, eps):
        return np.array([ya[0] - ua(eps), yb[0] - ub(eps)])

    def bc_jac(ya, yb, eps):
        return np.array([[1.0, 0.0], [0.0, 0.0]]), np.array([[0.0, 0.0], [1.0, 0.0]])

    def guess(eps):
        return np.array([[ua(eps), ub(eps)], [0.0, 0.0]])

    closed = None
    if exact is not None:

        def closed(x, eps):
            return np.vstack([exact(x, eps), dexact(x, eps)])

    return Problem(name, a, b, fun, jac, bc, bc_jac, guess, closed)


def _zero(x, u, v, eps):
    return 0.0


def _const(value):
    return lambda eps: value


def _log_cosh(z):
    z = np.abs(z)
    return z + np.log1p(np.exp(-2.0 * z)) - math.log(2.0)


def _layers(eps, ua, ub, particular, dparticular):
    """The closed form of ``eps u'' = u + g`` with a particular solution and the two layer
    exponentials ``exp((x - 1)/sqrt(eps))``, ``exp(-(x + 1)/sqrt(eps))`` on ``[-1, 1]``, their
    weights fixed by ``u(-1) = ua``, ``u(1) = ub`` (T11-T14)."""
    r = 1.0 / math.sqrt(eps)
    e2 = math.exp(-2.0 * r)
    # [u(-1); u(1)] = particular + M [A; B]
    M = np.array([[e2, 1.0], [1.0, e2]])
    A, B = np.linalg.solve(M, [ua - particular(-1.0), ub - particular(1.0)])

    def u(x):
        return particular(x) + A * np.exp((x - 1.0) * r) + B * np.exp(-(x + 1.0) * r)

    def du(x):
        return dparticular(x) + r * (A * np.exp((x - 1.0) * r) - B * np.exp(-(x + 1.0) * r))

    return u, du


def _cos(x):
    return np.cos(PI * x)


def _dcos(x):
    return -PI * np.sin(PI * x)


def _t11_family(name, ua, ub):
    def F(x, u, v, eps):
        return (u - (eps * PI**2 + 1.0) * np.cos(PI * x)) / eps

    def exact(x, eps):
        return _layers(eps, ua, ub, _cos, _dcos)[0](x)

    def dexact(x, eps):
        return _layers(eps, ua, ub, _cos, _dcos)[1](x)

    return scalar(
        name, -1.0, 1.0, F, lambda x, u, v, e: 1.0 / e, _zero, _const(ua), _const(ub), exact, dexact
    )


def _t7_exact(x, eps):
    s = math.sqrt(2.0 * eps)
    c = math.sqrt(2.0 * eps / PI)
    den = erf(1.0 / s) + c * math.exp(-1.0 / (2.0 * eps))
    return np.cos(PI * x) + x + (x * erf(x / s) + c * np.exp(-(x**2) / (2.0 * eps))) / den


def _t7_dexact(x, eps):
    s = math.sqrt(2.0 * eps)
    c = math.sqrt(2.0 * eps / PI)
    den = erf(1.0 / s) + c * math.exp(-1.0 / (2.0 * eps))
    return -PI * np.sin(PI * x) + 1.0 + erf(x / s) / den


def _t15_closed(eps):
    k = eps ** (-1.0 / 3.0)
    ai_m, aip_m, bi_m, bip_m = airy(-k)
    ai_p, aip_p, bi_p, bip_p = airy(k)
    c1, c2 = np.linalg.solve([[ai_m, bi_m], [ai_p, bi_p]], [1.0, 1.0])

    def u(x):
        ai, aip, bi, bip = airy(k * x)
        return np.vstack([c1 * ai + c2 * bi, k * (c1 * aip + c2 * bip)])

    return u


def _erf_ratio(x, eps):
    s = math.sqrt(2.0 * eps)
    return erf(x / s) / erf(1.0 / s)


def _derf_ratio(x, eps):
    s = math.sqrt(2.0 * eps)
    return 2.0 / (math.sqrt(PI) * s) * np.exp(-((x / s) ** 2)) / erf(1.0 / s)


def _t1():
    def exact(x, e):
        r = 1.0 / math.sqrt(e)
        return (np.exp(-x * r) - np.exp((x - 2.0) * r)) / (1.0 - math.exp(-2.0 * r))

    def dexact(x, e):
        r = 1.0 / math.sqrt(e)
        return -r * (np.exp(-x * r) + np.exp((x - 2.0) * r)) / (1.0 - math.exp(-2.0 * r))

    return scalar(
        "T1",
        0.0,
        1.0,
        lambda x, u, v, e: u / e,
        lambda x, u, v, e: 1.0 / e,
        _zero,
        _const(1.0),
        _const(0.0),
        exact,
        dexact,
    )


def _t2():
    def exact(x, e):
        return -np.expm1((x - 1.0) / e) / -math.expm1(-1.0 / e)

    def dexact(x, e):
        return -np.exp((x - 1.0) / e) / e / -math.expm1(-1.0 / e)

    return scalar(
        "T2",
        0.0,
        1.0,
        lambda x, u, v, e: v / e,
        _zero,
        lambda x, u, v, e: 1.0 / e,
        _const(1.0),
        _const(0.0),
        exact,
        dexact,
    )


def _t3():
    def F(x, u, v, e):
        p = 2.0 + np.cos(PI * x)
        rhs = -(1.0 + e * PI**2) * np.cos(PI * x) - PI * p * np.sin(PI * x)
        return (rhs - p * v + u) / e

    return scalar(
        "T3",
        -1.0,
        1.0,
        F,
        lambda x, u, v, e: 1.0 / e,
        lambda x, u, v, e: -(2.0 + np.cos(PI * x)) / e,
        _const(-1.0),
        _const(-1.0),
        lambda x, e: _cos(x),
        lambda x, e: _dcos(x),
    )


def _t4():
    def exact(x, e):
        return np.exp(x - 1.0) + np.exp(-(1.0 + e) * (1.0 + x) / e)

    def dexact(x, e):
        return np.exp(x - 1.0) - (1.0 + e) / e * np.exp(-(1.0 + e) * (1.0 + x) / e)

    return scalar(
        "T4",
        -1.0,
        1.0,
        lambda x, u, v, e: ((1.0 + e) * u - v) / e,
        lambda x, u, v, e: (1.0 + e) / e,
        lambda x, u, v, e: -1.0 / e,
        lambda e: 1.0 + math.exp(-2.0),
        lambda e: 1.0 + math.exp(-2.0 * (1.0 + e) / e),
        exact,
        dexact,
    )


def _turning(name, ua, ub, exact, dexact, with_u=True, forcing=True):
    """``eps u'' + x u' - c u = g`` (T5, T6, T7, T10): ``c = 1`` with ``with_u``;
    ``g = -(c + eps pi^2) cos(pi x) - pi x sin(pi x)`` with ``forcing``, else 0."""
    c = 1.0 if with_u else 0.0

    def F(x, u, v, e):
        g = -(c + e * PI**2) * np.cos(PI * x) - PI * x * np.sin(PI * x) if forcing else 0.0
        return (g - x * v + c * u) / e

    return scalar(
        name,
        -1.0,
        1.0,
        F,
        lambda x, u, v, e: c / e,
        lambda x, u, v, e: -x / e,
        _const(ua),
        _const(ub),
        exact,
        dexact,
    )


def _convection(name, ub, exact, dexact):
    """``eps u'' + u' = 0``, ``u(0) = 1``, ``u(1) = ub(eps)`` (T8, T18)."""
    return scalar(
        name,
        0.0,
        1.0,
        lambda x, u, v, e: -v / e,
        _zero,
        lambda x, u, v, e: -1.0 / e,
        _const(1.0),
        ub,
        exact,
        dexact,
    )


def _t8():
    def exact(x, e):
        return (2.0 - math.exp(-1.0 / e) - np.exp(-x / e)) / -math.expm1(-1.0 / e)

    def dexact(x, e):
        return np.exp(-x / e) / e / -math.expm1(-1.0 / e)

    return _convection("T8", _const(2.0), exact, dexact)


def _t9():
    return scalar(
        "T9",
        -1.0,
        1.0,
        lambda x, u, v, e: -(4.0 * x * v + 2.0 * u) / (e + x**2),
        lambda x, u, v, e: -2.0 / (e + x**2),
        lambda x, u, v, e: -4.0 * x / (e + x**2),
        lambda e: 1.0 / (1.0 + e),
        lambda e: 1.0 / (1.0 + e),
        lambda x, e: 1.0 / (e + x**2),
        lambda x, e: -2.0 * x / (e + x**2) ** 2,
    )


def _t15():
    return scalar(
        "T15",
        -1.0,
        1.0,
        lambda x, u, v, e: x * u / e,
        lambda x, u, v, e: x / e,
        _zero,
        _const(1.0),
        _const(1.0),
        lambda x, e: _t15_closed(e)(x)[0],
        lambda x, e: _t15_closed(e)(x)[1],
    )


def _t16():
    # the set's eps^2 u'' + (pi^2 / 4) u = 0 with eps^2 written eps, as the sweep of eps uses it
    return scalar(
        "T16",
        0.0,
        1.0,
        lambda x, u, v, e: -(PI**2) * u / (4.0 * e),
        lambda x, u, v, e: -(PI**2) / (4.0 * e),
        _zero,
        _const(0.0),
        lambda e: math.sin(PI / (2.0 * math.sqrt(e))),
        lambda x, e: np.sin(PI * x / (2.0 * math.sqrt(e))),
        lambda x, e: PI / (2.0 * math.sqrt(e)) * np.cos(PI * x / (2.0 * math.sqrt(e))),
    )


def _t17():
    return scalar(
        "T17",
        -0.1,
        0.1,
        lambda x, u, v, e: -3.0 * e * u / (e + x**2) ** 2,
        lambda x, u, v, e: -3.0 * e / (e + x**2) ** 2,
        _zero,
        lambda e: -0.1 / math.sqrt(e + 0.01),
        lambda e: 0.1 / math.sqrt(e + 0.01),
        lambda x, e: x / np.sqrt(e + x**2),
        lambda x, e: e / (e + x**2) ** 1.5,
    )


def _t18():
    return _convection(
        "T18",
        lambda e: math.exp(-1.0 / e),
        lambda x, e: np.exp(-x / e),
        lambda x, e: -np.exp(-x / e) / e,
    )


def _t19():
    # eps u'' + exp(u) u' - (pi / 2) sin(pi x / 2) exp(2 u) = 0
    def F(x, u, v, e):
        return (0.5 * PI * np.sin(0.5 * PI * x) * np.exp(2.0 * u) - np.exp(u) * v) / e

    def Fu(x, u, v, e):
        return (PI * np.sin(0.5 * PI * x) * np.exp(2.0 * u) - np.exp(u) * v) / e

    return scalar(
        "T19", 0.0, 1.0, F, Fu, lambda x, u, v, e: -np.exp(u) / e, _const(0.0), _const(0.0)
    )


def _t20():
    def exact(x, e):
        return 1.0 + e * _log_cosh((x - 0.745) / e)

    return scalar(
        "T20",
        0.0,
        1.0,
        lambda x, u, v, e: (1.0 - v**2) / e,
        _zero,
        lambda x, u, v, e: -2.0 * v / e,
        lambda e: 1.0 + e * _log_cosh(-0.745 / e),
        lambda e: 1.0 + e * _log_cosh(0.255 / e),
        exact,
        lambda x, e: np.tanh((x - 0.745) / e),
    )


def _t21():
    return scalar(
        "T21",
        0.0,
        1.0,
        lambda x, u, v, e: (u + u**2 - np.exp(-2.0 * x / math.sqrt(e))) / e,
        lambda x, u, v, e: (1.0 + 2.0 * u) / e,
        _zero,
        _const(1.0),
        lambda e: math.exp(-1.0 / math.sqrt(e)),
        lambda x, e: np.exp(-x / math.sqrt(e)),
        lambda x, e: -np.exp(-x / math.sqrt(e)) / math.sqrt(e),
    )


def _t22():
    return scalar(
        "T22",
        0.0,
        1.0,
        lambda x, u, v, e: -(v + u**2) / e,
        lambda x, u, v, e: -2.0 * u / e,
        lambda x, u, v, e: -1.0 / e,
        _const(0.0),
        _const(0.5),
    )


def _t23():
    # Troesch's problem u'' = mu sinh(mu u) with mu = 1 / eps
    return scalar(
        "T23",
        0.0,
        1.0,
        lambda x, u, v, e: np.sinh(u / e) / e,
        lambda x, u, v, e: np.cosh(u / e) / e**2,
        _zero,
        _const(0.0),
        _const(1.0),
    )


def _t24():
    # gas flow in a nozzle of area A = 1 + x^2, gamma = 1.4
    g = 1.4

    def F(x, u, v, e):
        A, dA = 1.0 + x**2, 2.0 * x
        top = ((1.0 + g) / 2.0 - e * dA) * u * v - v / u - (dA / A) * (1.0 - (g - 1.0) / 2.0 * u**2)
        return top / (e * A * u)

    def Fu(x, u, v, e):
        A, dA = 1.0 + x**2, 2.0 * x
        # F = c v / (e A) - v / (e A u^2) - dA / (e A^2 u) + dA (g - 1) u / (2 e A^2)
        return 2.0 * v / (e * A * u**3) + dA / (e * A**2 * u**2) + dA * (g - 1.0) / (2.0 * e * A**2)

    def Fv(x, u, v, e):
        A, dA = 1.0 + x**2, 2.0 * x
        return (((1.0 + g) / 2.0 - e * dA) * u - 1.0 / u) / (e * A * u)

    return scalar("T24", 0.0, 1.0, F, Fu, Fv, _const(0.9129), _const(0.375))


def _t25_family(name, ua, ub):
    # eps u'' + u u' - u = 0
    return scalar(
        name,
        0.0,
        1.0,
        lambda x, u, v, e: u * (1.0 - v) / e,
        lambda x, u, v, e: (1.0 - v) / e,
        lambda x, u, v, e: -u / e,
        _const(ua),
        _const(ub),
    )


def _t31():
    def fun(x, y, e):
        c = np.cos(y[1])
        return np.vstack(
            [
                np.sin(y[1]),
                y[2],
                -y[3] / e,
                ((y[0] - 1.0) * c - y[2] / c - e * y[3] * np.tan(y[1])) / e,
            ]
        )

    def jac(x, y, e):
        m = np.size(x)
        J = np.zeros((4, 4, m))
        c, s = np.cos(y[1]), np.sin(y[1])
        J[0, 1] = c
        J[1, 2] = 1.0
        J[2, 3] = -1.0 / e
        J[3, 0] = c / e
        J[3, 1] = (-(y[0] - 1.0) * s - y[2] * s / c**2 - e * y[3] / c**2) / e
        J[3, 2] = -1.0 / (e * c)
        J[3, 3] = -np.tan(y[1])
        return J

    def bc(ya, yb, e):
        return np.array([ya[0], ya[2], yb[0], yb[2]])

    def bc_jac(ya, yb, e):
        A, B = np.zeros((4, 4)), np.zeros((4, 4))
        A[0, 0] = A[1, 2] = B[2, 0] = B[3, 2] = 1.0
        return A, B

    return Problem("T31", 0.0, 1.0, fun, jac, bc, bc_jac, lambda e: np.zeros((4, 2)))


def _t32():
    def fun(x, y, e):
        return np.vstack([y[1], y[2], y[3], (y[1] * y[2] - y[0] * y[3]) / e])

    def jac(x, y, e):
        J = np.zeros((4, 4, np.size(x)))
        J[0, 1] = J[1, 2] = J[2, 3] = 1.0
        J[3] = np.array([-y[3], y[2], y[1], -y[0]]) / e
        return J

    def bc(ya, yb, e):
        return np.array([ya[0], ya[1], yb[0] - 1.0, yb[1]])

    def bc_jac(ya, yb, e):
        A, B = np.zeros((4, 4)), np.zeros((4, 4))
        A[0, 0] = A[1, 1] = B[2, 0] = B[3, 1] = 1.0
        return A, B

    def guess(e):
        return np.array([[0.0, 1.0], [0.0, 0.0], [0.0, 0.0], [0.0, 0.0]])

    return Problem("T32", 0.0, 1.0, fun, jac, bc, bc_jac, guess)


def _t33():
    def fun(x, y, e):
        return np.vstack(
            [
                y[1],
                (y[0] * y[3] - y[2] * y[1]) / e,
                y[3],
                y[4],
                y[5],
                (-y[2] * y[5] - y[0] * y[1]) / e,
            ]
        )

    def jac(x, y, e):
        J = np.zeros((6, 6, np.size(x)))
        J[0, 1] = J[2, 3] = J[3, 4] = J[4, 5] = 1.0
        z = np.zeros(np.size(x))
        J[1] = np.array([y[3], -y[2], -y[1], y[0], z, z]) / e
        J[5] = np.array([-y[1], -y[0], -y[5], z, z, -y[2]]) / e
        return J

    def bc(ya, yb, e):
        return np.array([ya[0] + 1.0, ya[2], ya[3], yb[0] - 1.0, yb[2], yb[3]])

    def bc_jac(ya, yb, e):
        A, B = np.zeros((6, 6)), np.zeros((6, 6))
        A[0, 0] = A[1, 2] = A[2, 3] = 1.0
        B[3, 0] = B[4, 2] = B[5, 3] = 1.0
        return A, B

    def guess(e):
        g = np.zeros((6, 2))
        g[0] = [-1.0, 1.0]
        return g

    return Problem("T33", 0.0, 1.0, fun, jac, bc, bc_jac, guess)


def _t10_exact(x, e):
    return 1.0 + _erf_ratio(x, e)


PROBLEMS = {
    p.name: p
    for p in [
        _t1(),
        _t2(),
        _t3(),
        _t4(),
        _turning("T5", -1.0, -1.0, lambda x, e: _cos(x), lambda x, e: _dcos(x)),
        _turning(
            "T6",
            -2.0,
            0.0,
            lambda x, e: _cos(x) + _erf_ratio(x, e),
            lambda x, e: _dcos(x) + _derf_ratio(x, e),
            with_u=False,
        ),
        _turning("T7", -1.0, 1.0, _t7_exact, _t7_dexact),
        _t8(),
        _t9(),
        _turning("T10", 0.0, 2.0, _t10_exact, _derf_ratio, with_u=False, forcing=False),
        _t11_family("T11", -1.0, -1.0),
        _t11_family("T12", -1.0, 0.0),
        _t11_family("T13", 0.0, -1.0),
        _t11_family("T14", 0.0, 0.0),
        _t15(),
        _t16(),
        _t17(),
        _t18(),
        _t19(),
        _t20(),
        _t21(),
        _t22(),
        _t23(),
        _t24(),
        _t25_family("T25", -1.0 / 3.0, 1.0 / 3.0),
        _t25_family("T26", 1.0, -1.0 / 3.0),
        _t25_family("T27", 1.0, 1.0 / 3.0),
        _t25_family("T28", 1.0, 1.5),
        _t25_family("T29", 0.0, 1.5),
        _t25_family("T30", -7.0 / 6.0, 1.5),
        _t31(),
        _t32(),
        _t33(),
    ]
}

#: (problem, eps, sweep): ``sweep`` is the factor the ten-step sweep starts at (None: a single
#: solve from the plain guess). The linear problems T1-T18 at eps = 1e-1, 1e-2, 1e-3, except
#: where that eps makes the problem singular (T16 and T17 at 1e-2 are resonant: the
#: homogeneous problem has a non-zero solution; 2e-2 and 1e-4 instead); the nonlinear ones at
#: the hardest eps of common use (1e-3, swept where a plain guess cannot reach it; T24 at
#: 1e-2, where its shock still fits 5000 nodes) and T25-T30
#: also at 1e-1 from the plain guess.
LINEAR_EPS = {"T16": (1e-1, 2e-2, 1e-3), "T17": (1e-1, 1e-3, 1e-4)}
INSTANCES = (
    [(f"T{k}", e, None) for k in range(1, 19) for e in LINEAR_EPS.get(f"T{k}", (1e-1, 1e-2, 1e-3))]
    + [("T19", 1e-2, 10.0), ("T20", 1e-2, 10.0), ("T21", 1e-2, None), ("T22", 1e-1, None)]
    + [("T23", 0.1, 10.0), ("T24", 1e-2, 10.0)]
    + [(f"T{k}", 1e-3, 10.0) for k in (25, 26, 27, 29)]
    + [("T28", 1e-3, 100.0), ("T30", 1e-2, 10.0)]
    + [("T31", 1e-3, None), ("T32", 1e-3, 10.0), ("T33", 1e-3, None)]
    + [(f"T{k}", 1e-1, None) for k in range(25, 31)]
)


# ---- running --------------------------------------------------------------------------------


def _bound(problem: Problem, eps: float):
    """The problem's callbacks with ``eps`` fixed (SciPy's signatures)."""
    return (
        lambda x, y: problem.fun(x, y, eps),
        lambda ya, yb: problem.bc(ya, yb, eps),
        lambda x, y: problem.jac(x, y, eps),
        lambda ya, yb: problem.bc_jac(ya, yb, eps),
    )


def _solve(method, problem, eps, x, y, tol, max_nodes, time_limit):
    fun, bc, fun_jac, bc_jac = _bound(problem, eps)
    with np.errstate(all="ignore"):
        if method == "scipy":
            res = scipy_solve_bvp(
                fun, bc, x, y, fun_jac=fun_jac, bc_jac=bc_jac, tol=tol, max_nodes=max_nodes
            )
            return bool(res.success), res.message, res.sol, res.x, res.y, float("nan")
        res = solve_bvp(
            fun,
            bc,
            x,
            y,
            fun_jac=fun_jac,
            bc_jac=bc_jac,
            tol=tol,
            max_nodes=max_nodes,
            method=method,
            time_limit=time_limit,
        )
        return bool(res.success), res.message, res.sol, res.x, res.y, res.error_estimate


def run_instance(method, name, eps, sweep, tol, max_nodes, time_limit):
    """Solve one instance by one method: ``(success, message, sol, seconds, nodes)`` (the
    last solve's final mesh)."""
    problem = PROBLEMS[name]
    x = np.array([problem.a, problem.b])
    y = problem.guess(eps if sweep is None else sweep * eps)
    path = [eps] if sweep is None else list(np.linspace(sweep * eps, eps, 10))
    started = time.perf_counter()
    ok, message, sol, nodes = False, "", None, 0
    for value in path:
        left = None if time_limit is None else time_limit - (time.perf_counter() - started)
        if left is not None and left <= 0:
            ok, message = False, "time limit reached in the sweep"
            break
        ok, message, sol, x_new, y_new, _ = _solve(
            method, problem, value, x, y, tol, max_nodes, left
        )
        if not ok:
            message = f"at eps = {value:.3g}: {message}"
            break
        nodes = x_new.size
        x, y = _thin(x_new, y_new)
    return ok, message, sol, time.perf_counter() - started, nodes


def _thin(x, y, most=2000):
    """A warm start of at most ``most`` nodes (a shooting output grid can be long)."""
    if x.size <= most:
        return x, y
    keep = np.unique(np.linspace(0, x.size - 1, most).round().astype(int))
    return x[keep], y[:, keep]


def reference(name, eps, sweep):
    """The closed form, or a tight plain ``solve_bvp`` (None when that fails)."""
    problem = PROBLEMS[name]
    if problem.exact is not None:
        return lambda x: problem.exact(x, eps), "closed form"
    ok, message, sol, _, _ = run_instance("scipy", name, eps, sweep or 10.0, 1e-8, 10**6, None)
    return (sol, "tight solve") if ok else (None, f"none ({message})")


def error_of(sol, ref, problem):
    """The largest component-relative error at 401 points (module docstring)."""
    x = np.linspace(problem.a, problem.b, 401)
    with np.errstate(all="ignore"):
        got = np.asarray(sol(x), dtype=float)
        want = np.asarray(ref(x), dtype=float)
    size = np.maximum(1.0, np.max(np.abs(want), axis=1, keepdims=True))
    err = float(np.max(np.abs(got - want) / size))
    return err if np.isfinite(err) else float("inf")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--methods", default=",".join(METHODS))
    parser.add_argument("--only", default=None, help="problem names, comma separated")
    parser.add_argument("--tol", type=float, default=1e-3)
    parser.add_argument("--max-nodes", type=int, default=5000)
    parser.add_argument("--time-limit", type=float, default=120.0)
    parser.add_argument("--output", default=str(HERE / "results" / "bvp_testset.md"))
    args = parser.parse_args(argv)
    methods = args.methods.split(",")
    only = None if args.only is None else set(args.only.split(","))
    rows, totals, seconds = [], dict.fromkeys(methods, 0), dict.fromkeys(methods, 0.0)
    meshed = [m for m in methods if m in MESH_METHODS]
    node_totals = dict.fromkeys(meshed, 0)
    instances = [i for i in INSTANCES if only is None or i[0] in only]
    for name, eps, sweep in instances:
        problem = PROBLEMS[name]
        ref, ref_kind = reference(name, eps, sweep)
        cells, goods, nodes_of = [], {}, {}
        for method in methods:
            ok, message, sol, elapsed, nodes = run_instance(
                method, name, eps, sweep, args.tol, args.max_nodes, args.time_limit
            )
            err = error_of(sol, ref, problem) if ok and ref is not None else float("nan")
            good = ok and (ref is None or err <= ACCURACY)
            goods[method], nodes_of[method] = good, nodes
            totals[method] += good
            seconds[method] += elapsed
            mesh = f", {nodes} nodes" if method in MESH_METHODS else ""
            if good:
                cells.append(
                    f"ok {elapsed:.2f} s" + ("" if ref is None else f", {err:.0e}") + mesh
                )
            elif ok:
                cells.append(f"**off {err:.1e}**")
            else:
                cells.append(f"**fail**: {message[:90]}")
            print(f"{name} eps={eps:g} {method}: {cells[-1]}", flush=True)
        if all(goods[m] for m in meshed):
            for m in meshed:
                node_totals[m] += nodes_of[m]
        label = f"{name} eps={eps:g}" + ("" if sweep is None else f" (sweep from {sweep:g} eps)")
        rows.append(f"| {label} | {ref_kind} | " + " | ".join(cells) + " |")
    header = [
        "# The Mazzia-Cash test set",
        "",
        f"Written by `python benchmarks/bvp_testset.py` (tol {args.tol:g}, max_nodes "
        f"{args.max_nodes}, time limit {args.time_limit:g} s per instance; SciPy "
        f"{scipy.__version__}, Python {platform.python_version()}). A cell is ok (time, error "
        f"against the reference, final nodes) when the solve succeeded within {ACCURACY:g} of "
        "the reference. Final nodes: the sum over the instances that every collocation method "
        "solved (for a sweep, the last solve's mesh).",
        "",
        "| method | ok | of | solving time | final nodes |",
        "|---|---|---|---|---|",
    ]
    header += [
        f"| {m} | {totals[m]} | {len(instances)} | {seconds[m]:.1f} s | "
        f"{node_totals[m] if m in node_totals else '–'} |"
        for m in methods
    ]
    header += [
        "",
        "| instance | reference | " + " | ".join(methods) + " |",
        "|---|---|" + "---|" * len(methods),
    ]
    text = "\n".join(header + rows) + "\n"
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    Path(args.output).write_text(text)
    print("\n".join(header[4 : 6 + len(methods)]))


if __name__ == "__main__":
    main()
