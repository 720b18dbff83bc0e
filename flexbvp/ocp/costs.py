"""The integrals a result reports, taken on the solution's own mesh (docs/outputs.md).

The cost ``int x^T Q x + u^T R u dt`` and the paper's ``J1 = int Phi^T Phi dt`` and
``J2 = int thetadot^T thetadot dt`` are integrated with a Gauss-Legendre rule of
:data:`GAUSS_POINTS` points inside every interval of the solution's mesh, evaluated through the
solution's own interpolant. The collocation mesh is where the solver resolved the solution: a
boundary layer of ``1e-4`` of ``tf`` gets intervals a hundred times shorter than that, where a
rule on uniform samples (Simpson's on 4001 points) steps across it and is off by ``1e-4`` relative
and more. On the mesh the integral is that of the interpolant itself, to round-off: collocation's
interpolant is a cubic on each interval, so ``x^T Q x`` is a polynomial of degree 6 there, which
the rule integrates exactly (degree ``2 GAUSS_POINTS - 1``); the control cost, a smooth function
of the cubic, is integrated to the rule's order ``h^10``. A shooting solution's mesh holds every
step of its integrator, on which its dense output is a polynomial too.

:func:`solution_integrals` is the one function that every reported cost comes from (the result's
``cost`` and ``metrics``, the search's table of extremals), so every number of an output folder
is the same number.
"""

from __future__ import annotations

import weakref
from typing import NamedTuple

import numpy as np

#: Gauss-Legendre points per mesh interval; exact for polynomials of degree 9.
GAUSS_POINTS = 5
#: Quadrature points evaluated at once (bounds the memory on fine meshes of large arms).
_CHUNK = 20000


class Integrals(NamedTuple):
    """``(total, state, J_deflection, J_joint_velocity)`` of one solution.

    A tuple of four, so that ``cost, state, j1, j2 = solution_integrals(ocp, solution)`` reads.
    """

    total: float  # int x^T Q x + u^T R u dt
    state: float  # int x^T Q x dt
    J_deflection: float  # int Phi^T Phi dt (m^2 s)
    J_joint_velocity: float  # int thetadot^T thetadot dt (rad^2/s)

    @property
    def control(self) -> float:
        """``int u^T R u dt``: ``total - state`` (both taken on the same points)."""
        return self.total - self.state


def quadrature(mesh, points: int = GAUSS_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Nodes and weights of the ``points``-point Gauss-Legendre rule on every interval of
    ``mesh`` (shape (m,), increasing): each shape ``((m - 1) points,)``, in time order.

    Intervals of zero length (a repeated node) get zero weight.
    """
    mesh = np.asarray(mesh, dtype=float)
    if mesh.ndim != 1 or mesh.size < 2:
        raise ValueError(
            f"the mesh must be a 1-d array of at least 2 times, got shape {mesh.shape}"
        )
    if np.any(np.diff(mesh) < 0):
        raise ValueError("the mesh must be non-decreasing")
    abscissae, weights = np.polynomial.legendre.leggauss(points)
    half = 0.5 * np.diff(mesh)
    middle = 0.5 * (mesh[1:] + mesh[:-1])
    nodes = middle[:, None] + half[:, None] * abscissae[None, :]
    return nodes.ravel(), (half[:, None] * weights[None, :]).ravel()


def integrate_on_mesh(mesh, interpolant, integrand, points: int = GAUSS_POINTS) -> np.ndarray:
    """``int integrand(t, interpolant(t)) dt`` over ``[mesh[0], mesh[-1]]``, shape (k,).

    Parameters
    ----------
    mesh : array_like, shape (m,)
        The solution's mesh (collocation nodes, or the output grid of shooting).
    interpolant : callable
        ``interpolant(t) -> y`` of shape (n, len(t)): the solution's own ``sol``.
    integrand : callable
        ``integrand(t, y) -> values`` of shape (k, len(t)): the ``k`` integrands at once.
    """
    nodes, weights = quadrature(mesh, points)
    total = None
    for start in range(0, nodes.size, _CHUNK):
        part = slice(start, start + _CHUNK)
        values = np.atleast_2d(integrand(nodes[part], np.asarray(interpolant(nodes[part]))))
        piece = values @ weights[part]
        total = piece if total is None else total + piece
    return total


def solution_integrals(ocp, solution, R_scale: float = 1.0) -> Integrals:
    """The cost and the paper's ``J1``, ``J2`` of ``solution`` on its own mesh.

    Parameters
    ----------
    ocp : flexbvp.ocp.problem.OptimalControlProblem
        Anything with ``running_cost(t, y, R_scale) -> (x^T Q x, u^T R u)`` and a ``layout``
        with ``N`` and ``state_parts``.
    solution : flexbvp.solvers.base.BVPSolution
        Anything with the mesh ``t`` and the interpolant ``sol``.
    R_scale : float
        The control weight the solution was solved at, as a multiple of the problem's R.
    """
    layout = ocp.layout

    def integrand(t, y):
        with np.errstate(all="ignore"):  # a failed iterate may be non-finite: NaN, not noise
            state, control = ocp.running_cost(t, y, R_scale)
        parts = layout.state_parts(y[: layout.N])
        return np.vstack(
            [
                state,
                control,
                np.sum(parts["phi"] ** 2, axis=0),
                np.sum(parts["theta_dot"] ** 2, axis=0),
            ]
        )

    known = _RECENT.get(ocp, solution, R_scale)
    if known is not None:
        return known
    state, control, j1, j2 = integrate_on_mesh(solution.t, solution.sol, integrand)
    integrals = Integrals(float(state + control), float(state), float(j1), float(j2))
    _RECENT.put(ocp, solution, R_scale, integrals)
    return integrals


class _RecentIntegrals:
    """The integrals of the solutions whose interpolant is still alive, found again by the
    problem, the mesh and the interpolant's coefficients: the search takes an extremal's
    costs, and the result then its own from the same interpolant on the same mesh. Only a
    piecewise polynomial (collocation's ``PPoly``) is remembered: its arrays are compared with
    copies, so that one changed in place is integrated afresh."""

    def __init__(self) -> None:
        self._by_interpolant: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()

    @staticmethod
    def _arrays(solution) -> tuple[np.ndarray, ...] | None:
        sol = solution.sol
        c, x = getattr(sol, "c", None), getattr(sol, "x", None)
        if not (isinstance(c, np.ndarray) and isinstance(x, np.ndarray)):
            return None
        return np.asarray(solution.t), c, x

    def get(self, ocp, solution, R_scale: float) -> Integrals | None:
        arrays = self._arrays(solution)
        try:
            entry = self._by_interpolant.get(solution.sol) if arrays is not None else None
        except TypeError:  # an interpolant without weak references
            return None
        if entry is None:
            return None
        known_ocp, known_scale, known_arrays, integrals = entry
        same = known_ocp is ocp and known_scale == R_scale
        if same and all(np.array_equal(a, b) for a, b in zip(arrays, known_arrays, strict=True)):
            return integrals
        return None

    def put(self, ocp, solution, R_scale: float, integrals: Integrals) -> None:
        arrays = self._arrays(solution)
        if arrays is None:
            return
        kept = tuple(np.array(a) for a in arrays)
        try:
            self._by_interpolant[solution.sol] = (ocp, R_scale, kept, integrals)
        except TypeError:
            pass


_RECENT = _RecentIntegrals()
