"""Free final time: ``tf`` as an unknown parameter of the boundary problem.

For an autonomous Hamiltonian system ``y' = f(y)`` (``y = [x; lambda]``) on ``[0, tf]`` with
``tf`` free and a cost ``w tf + int L dt``, time is scaled, ``t = tf tau`` with ``tau`` in
``[0, 1]``, so that the interval is fixed and ``tf`` is the parameter ``p = [tf]``::

    dy/dtau = tf f(y)                      d/dy = tf df/dy,   d/dtf = f(y)          (1)
    bc(y(0), y(1)) = 0                     the n conditions of the fixed-time problem
    H(y(1)) + w = 0                        transversality (Bryson & Ho, Applied Optimal
                                           Control, sec. 2.7), the (n + 1)-th condition   (2)

``H`` is constant along an extremal of an autonomous problem, so (2) may be imposed at either
end. :func:`free_final_time` returns that problem in SciPy's ``p`` form, which
:func:`flexbvp.solvers.solve_problem` solves by collocation (``solve_bvp``'s ``p``) and by
shooting (``p`` appended to the unknowns of every arc).

A continuation warm-starts from ``(t, y)`` only, so it cannot carry ``p``;
:func:`parameters_as_states` poses the ``k`` parameters as constant components of the state
(``p' = 0``) for the continuation's family, and :class:`ParameterMethod` solves such a problem
by the ``p`` form again, so that every step is one ``p``-solve of the chosen method.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, replace

import numpy as np

from .api import solve_problem
from .base import BVP, BVPSolution

__all__ = ["AutonomousProblem", "ParameterMethod", "free_final_time", "parameters_as_states"]


@dataclass(frozen=True)
class AutonomousProblem:
    """The necessary conditions of an autonomous problem in physical time, ``tf`` left open.

    Attributes
    ----------
    fun : callable
        ``fun(y) -> (n, m)`` for ``y`` shape ``(n, m)``: the Hamiltonian system ``y' = f(y)``.
    fun_jac : callable
        ``fun_jac(y) -> (n, n, m)``.
    bc, bc_jac : callable
        ``bc(ya, yb) -> (n,)`` and ``bc_jac(ya, yb) -> (dbc_dya, dbc_dyb)``: the conditions of
        the fixed-time problem.
    hamiltonian : callable
        ``hamiltonian(y) -> (H, dH_dy)``, shapes ``(m,)`` and ``(n, m)``, with the control at
        its optimum (so ``dH/dy`` is the partial derivative: ``dH/du = 0`` there).
    n : int
    """

    fun: Callable
    fun_jac: Callable
    bc: Callable
    bc_jac: Callable
    hamiltonian: Callable
    n: int


def free_final_time(problem: AutonomousProblem, weight: float = 1.0) -> BVP:
    """The problem (1)-(2) on ``[0, 1]`` in ``p`` form, ``p = [tf]``, cost ``weight * tf``.

    Returns
    -------
    BVP
        Its callbacks take ``p``: ``fun(tau, y, p)``, ``fun_jac -> (df_dy, df_dp)``,
        ``bc(ya, yb, p)`` (``n + 1`` rows), ``bc_jac -> (dbc_dya, dbc_dyb, dbc_dp)``.
    """
    n, w = int(problem.n), float(weight)

    def fun(tau, y, p):
        return p[0] * np.asarray(problem.fun(y), dtype=float)

    def fun_jac(tau, y, p):
        f = np.asarray(problem.fun(y), dtype=float)
        return p[0] * np.asarray(problem.fun_jac(y), dtype=float), f[:, None, :]

    def bc(ya, yb, p):
        H, _ = problem.hamiltonian(yb[:, None])
        return np.concatenate([np.asarray(problem.bc(ya, yb), dtype=float), [H[0] + w]])

    def bc_jac(ya, yb, p):
        dya, dyb = (np.asarray(d, dtype=float) for d in problem.bc_jac(ya, yb))
        _, dH = problem.hamiltonian(yb[:, None])
        zeros = np.zeros((1, n))
        return (
            np.vstack([dya, zeros]),
            np.vstack([dyb, dH[:, 0][None, :]]),
            np.zeros((n + 1, 1)),
        )

    return BVP(fun, bc, 0.0, 1.0, n, fun_jac=fun_jac, bc_jac=bc_jac)


def parameters_as_states(bvp: BVP, k: int) -> BVP:
    """``bvp`` (``p`` form, ``k`` parameters) in ``z = [y; p]`` with ``p' = 0``.

    The ``n + k`` boundary conditions stay the same; the Jacobian of ``bc`` in ``p`` goes to
    the columns of ``z(a)`` (a constant component's two ends are the same unknown at a
    solution, and one column of the two is enough to make the problem square and regular).
    """
    n = bvp.n

    def fun(t, z):
        return np.vstack([bvp.fun(t, z[:n], z[n:, 0]), np.zeros((k, np.size(t)))])

    def fun_jac(t, z):
        df_dy, df_dp = bvp.fun_jac(t, z[:n], z[n:, 0])
        jac = np.zeros((n + k, n + k, np.size(t)))
        jac[:n, :n], jac[:n, n:] = df_dy, df_dp
        return jac

    def bc(za, zb):
        return bvp.bc(za[:n], zb[:n], za[n:])

    def bc_jac(za, zb):
        dya, dyb, dp = bvp.bc_jac(za[:n], zb[:n], za[n:])
        return np.hstack([dya, dp]), np.hstack([dyb, np.zeros((n + k, k))])

    return BVP(fun, bc, bvp.a, bvp.b, n + k, fun_jac=fun_jac, bc_jac=bc_jac)


def _parameter_form(bvp: BVP, k: int) -> BVP:
    """The inverse of :func:`parameters_as_states`: ``z = [y; p]`` with ``p' = 0`` in ``p``
    form (the last ``k`` components must be constants of the problem)."""
    n = bvp.n - k

    def stacked(t, y, p):
        return np.vstack([y, np.repeat(np.reshape(p, (k, 1)), np.size(t), axis=1)])

    def fun(t, y, p):
        return np.asarray(bvp.fun(t, stacked(t, y, p)), dtype=float)[:n]

    def fun_jac(t, y, p):
        jac = np.asarray(bvp.fun_jac(t, stacked(t, y, p)), dtype=float)
        return jac[:n, :n], jac[:n, n:]

    def bc(ya, yb, p):
        return np.asarray(bvp.bc(np.concatenate([ya, p]), np.concatenate([yb, p])), float)

    def bc_jac(ya, yb, p):
        za, zb = np.concatenate([ya, p]), np.concatenate([yb, p])
        dza, dzb = (np.asarray(d, dtype=float) for d in bvp.bc_jac(za, zb))
        return dza[:, :n], dzb[:, :n], dza[:, n:] + dzb[:, n:]

    return BVP(fun, bc, bvp.a, bvp.b, n, fun_jac=fun_jac, bc_jac=bc_jac)


@dataclass(frozen=True)
class ParameterMethod:
    """A method with the ``flexbvp.solvers`` contract for problems whose last ``k`` components
    are constant parameters: each solve is ``solve_problem(..., p=...)`` of ``method``.

    Pass it as ``ContinuationSettings(method=ParameterMethod("collocation", 1), scale=None)``:
    collocation takes no component scale together with ``p``.
    """

    method: str
    k: int

    def __call__(self, bvp: BVP, t, z, *, tol: float, max_nodes: int, **options) -> BVPSolution:
        z = np.asarray(z, dtype=float)
        n = bvp.n - self.k
        unscaled = replace(bvp, scale=None)
        solution = solve_problem(
            _parameter_form(unscaled, self.k),
            t,
            z[:n],
            method=self.method,
            tol=tol,
            max_nodes=max_nodes,
            p=z[n:, 0],
            **options,
        )
        found = solution.extra.get("p")
        # a solve that returned its guess (time limit, out of memory) found no parameters
        found = z[n:, 0] if found is None else np.asarray(found, dtype=float).reshape(self.k)
        column = found[:, None]
        sol = solution.sol

        def stacked_sol(x):
            y = np.asarray(sol(x), dtype=float)
            if y.ndim == 1:
                return np.concatenate([y, found])
            return np.vstack([y, np.repeat(column, y.shape[1], axis=1)])

        solution.y = np.vstack([solution.y, np.repeat(column, solution.y.shape[1], axis=1)])
        solution.sol = stacked_sol
        return solution
