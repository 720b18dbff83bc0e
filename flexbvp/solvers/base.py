"""The contract every boundary-value method in ``flexbvp.solvers`` follows.

Nothing in ``flexbvp.solvers`` imports SymPy: a method sees only NumPy callables, so it can be
tested on hand-written problems with known answers (linear-quadratic regulators, the Mazzia-Cash
test set) exactly as on the arm.

A problem is ``y' = fun(t, y)`` on ``[a, b]`` with ``bc(y(a), y(b)) = 0`` (``n`` equations),
in SciPy's shape convention:

- ``fun(t, y)``: ``t`` shape ``(m,)``, ``y`` shape ``(n, m)`` -> ``(n, m)``
- ``fun_jac(t, y)`` -> ``df_dy`` shape ``(n, n, m)``
- ``bc(ya, yb)``: ``ya, yb`` shape ``(n,)`` -> ``(n,)``
- ``bc_jac(ya, yb)`` -> ``(dbc_dya, dbc_dyb)``, each shape ``(n, n)``

A method is a function ``solve(bvp, t, y, *, tol, max_nodes, **options) -> BVPSolution``
registered in ``flexbvp.solvers.METHODS``. It never raises for non-convergence: it returns a
solution with ``success = False`` and its best iterate.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np


class NonFiniteGuess(ValueError):
    """A callback (``fun``, ``fun_jac``, ``bc``, ``bc_jac``) returned non-finite values at the
    guess. A :class:`ValueError` for a caller who passed that guess; for a continuation, whose
    predicted guesses may leave the problem's domain (a barrier's argument below zero), a step
    that failed."""


@dataclass(frozen=True)
class BVP:
    """A two-point boundary value problem ``y' = fun(t, y)``, ``bc(y(a), y(b)) = 0``.

    Attributes
    ----------
    fun, bc : callable
        See the module docstring for shapes.
    fun_jac, bc_jac : callable or None
        Analytic Jacobians; ``None`` lets a method fall back to finite differences.
    a, b : float
        The interval.
    n : int
        The number of components of ``y``.
    scale : ndarray, shape (n,) or None
        Typical magnitude of each component. Methods solve for ``y / scale`` so that small
        components (tiny costates) are held to the same relative accuracy as large ones.
    """

    fun: Callable
    bc: Callable
    a: float
    b: float
    n: int
    fun_jac: Callable | None = None
    bc_jac: Callable | None = None
    scale: np.ndarray | None = None


@dataclass
class BVPSolution:
    """What a method returns, converged or not.

    Attributes
    ----------
    success : bool
    status : int
        0 converged; anything else is the method's own failure code.
    message : str
    t : ndarray, shape (m,)
        Mesh nodes (collocation) or arc boundaries refined for output (shooting).
    y : ndarray, shape (n, m)
        The solution at ``t``.
    sol : callable
        ``sol(t) -> (n, len(t))``: an interpolant valid on ``[a, b]``.
    method : str
    niter : int
        Newton / least-squares iterations.
    nodes : int
        Collocation nodes, or shooting arcs.
    max_residual : float
        The largest scaled residual at exit (collocation: relative residual on the mesh;
        shooting: continuity and boundary defect).
    nfev, njev : int
        Evaluations of ``fun`` and ``fun_jac``, counted in points (one call on m points counts m).
    time_s : float
    """

    success: bool
    status: int
    message: str
    t: np.ndarray
    y: np.ndarray
    sol: Callable
    method: str
    niter: int = 0
    nodes: int = 0
    max_residual: float = float("nan")
    nfev: int = 0
    njev: int = 0
    time_s: float = 0.0
    extra: dict = field(default_factory=dict)


def guess_result(t, y, method, status, message, elapsed) -> BVPSolution:
    """A failed result holding the guess, linearly interpolated."""
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)

    def sol(x):
        x = np.atleast_1d(np.asarray(x, dtype=float))
        return np.vstack([np.interp(x, t, row) for row in y])

    return BVPSolution(
        success=False,
        status=status,
        message=message,
        t=t,
        y=y,
        sol=sol,
        method=method,
        nodes=int(t.size),
        time_s=elapsed,
    )
