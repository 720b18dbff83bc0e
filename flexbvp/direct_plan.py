"""A plan of the direct transcription as a :class:`~flexbvp.solution.Solution`: its own controls.

Every other result of flexbvp is an extremal: its control comes from the costates by the control
law (eq. 21, or its limited form), and the interpolant is the boundary-value method's. A plan of
the direct method (:func:`flexbvp.direct.solve_direct`) is not: its unknowns are the states and
controls at the nodes, tied by the trapezoidal defects, and its control is its own. Rebuilding
that control from costate estimates through a barrier law at some ``eps`` would give another
motion. So the plan keeps its controls, and everything is evaluated with them:

- the controls are linear between the nodes, the trapezoidal transcription's own interpolant
  (its defects hold the rule for a state derivative linear in time; Betts, Practical Methods
  for Optimal Control, 2nd ed., sec. 4.6);
- the states are the cubic Hermite spline through the nodes' states ``x_k`` and their
  derivatives ``f(t_k, x_k, u_k)``. Where the defects ``x_(k+1) - x_k - h_k (f_k + f_(k+1))/2``
  vanish, this cubic is the quadratic whose derivative is linear between ``f_k`` and
  ``f_(k+1)``, the transcription's state interpolant (Kelly, SIAM Review 59, 2017, sec. 3.4);
- the costate rows of ``y`` are the direct method's estimates (its defects' multipliers, von
  Stryk and Bulirsch), linear between the nodes, for information only: nothing is computed from
  them.

:class:`GivenControl` is the problem such a plan is evaluated with: the limited (or unlimited)
problem whose ``control`` is the plan's; costs, torques, limits and figures then follow as for
any result. Indirect-only diagnostics (Jacobi's check: the plan is not an extremal of the
boundary problem) are not made, and say so.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .solution import Solution, SolverStats
from .solvers import BVPSolution
from .solvers.conjugate_points import JacobiCheck

__all__ = ["DirectPlanInterpolant", "GivenControl", "NOT_AN_EXTREMAL", "direct_plan_solution"]

#: Why Jacobi's check says nothing about a direct plan.
NOT_AN_EXTREMAL = (
    "not applicable: the plan is the direct method's, with its own controls, not an extremal "
    "of the boundary problem"
)


class GivenControl:
    """The problem ``ocp`` whose control is given: ``u(t)``, linear between the nodes ``t``.

    Everything but the control (the arm, the reduced dynamics, the weights, the limits) is
    ``ocp``'s. What is computed from the control (the running cost, the accelerations the
    result evaluates) uses the given one; what only an extremal has (the costates' equations,
    their Jacobian) is refused.

    Parameters
    ----------
    ocp : flexbvp.ocp.problem.OptimalControlProblem
        Or a :class:`flexbvp.ocp.limits.LimitedProblem`.
    t : ndarray, shape (m,)
        The plan's nodes.
    u : ndarray, shape (nu, m)
        Its controls at the nodes.
    """

    def __init__(self, ocp, t, u) -> None:
        t = np.asarray(t, dtype=float)
        u = np.atleast_2d(np.asarray(u, dtype=float))
        if u.shape != (ocp.layout.controls, t.size):
            raise ValueError(
                f"u is expected to have shape ({ocp.layout.controls}, {t.size}), but actually "
                f"has shape {u.shape}"
            )
        self.base, self.t_nodes, self.u_nodes = ocp, t, u

    def __getattr__(self, name):
        # only reached for what this class does not define: the problem's own (not "base"
        # itself, which a copy or unpickling asks for before it is set)
        if name == "base":
            raise AttributeError(name)
        return getattr(self.base, name)

    def control(self, t, y=None, R_scale: float = 1.0) -> np.ndarray:
        """The given control at times ``t``, shape (nu, len(t)); ``y`` and ``R_scale`` are not
        used (the plan's control does not come from its costates)."""
        t = np.atleast_1d(np.asarray(t, dtype=float))
        return np.array([np.interp(t, self.t_nodes, row) for row in self.u_nodes])

    def running_cost(self, t, y, R_scale: float = 1.0) -> tuple[np.ndarray, np.ndarray]:
        """``x^T Q x`` and ``u^T R u`` along ``y`` with the given control, each shape (m,)."""
        x = y[: self.base.layout.N]
        u = self.control(t)
        return (
            np.einsum("im,ij,jm->m", x, self.base.Q, x),
            np.einsum("im,ij,jm->m", u, R_scale * self.base.R, u),
        )

    def state_derivative(self, t, x, u=None) -> np.ndarray:
        """``f(t, x, u)``, shape (N, m); ``u`` left out: the given control ``u(t)`` (the
        problem's own signature, so that a caller of either problem reads the same)."""
        return self.base.state_derivative(t, x, self.control(t) if u is None else u)

    def rhs(self, t, y, R_scale: float = 1.0) -> np.ndarray:
        """``[f(t, x, u(t)); NaN]``: the states' derivative under the given control; the
        costate rows have no equation of their own here."""
        N = self.base.layout.N
        out = np.full_like(np.asarray(y, dtype=float), np.nan)
        out[:N] = self.state_derivative(t, y[:N])
        return out

    def rhs_jacobian(self, t, y, R_scale: float = 1.0):
        raise NotImplementedError(f"the costates' equations of a given control: {NOT_AN_EXTREMAL}")


class DirectPlanInterpolant:
    """``y(t) = [x(t); lambda(t)]`` of a direct plan (module docstring): the states by the cubic
    Hermite spline through ``x`` and ``xp`` at the nodes, the costate estimates linear."""

    def __init__(self, t, x, xp, lam) -> None:
        self.t = np.asarray(t, dtype=float)
        self.states = CubicHermiteSpline(self.t, x, xp, axis=1)
        self.costates = np.asarray(lam, dtype=float)

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, dtype=float))
        lam = np.array([np.interp(t, self.t, row) for row in self.costates]).reshape(
            self.costates.shape[0], t.size
        )
        return np.vstack([self.states(t), lam])

    def derivative(self):
        """``y'(t)``: the states' spline's derivative, the costates' slopes."""
        states = self.states.derivative()
        slopes = np.diff(self.costates, axis=1) / np.diff(self.t)

        def evaluate(t):
            t = np.atleast_1d(np.asarray(t, dtype=float))
            k = np.clip(np.searchsorted(self.t, t, side="right") - 1, 0, self.t.size - 2)
            return np.vstack([states(t), slopes[:, k]])

        return evaluate


def direct_plan_solution(
    planning,
    t,
    x,
    u,
    lam,
    *,
    stats: SolverStats,
    success: bool,
    status: int,
    message: str,
) -> Solution:
    """The :class:`Solution` of the direct plan ``(t, x, u)`` (``lam``: its costate estimates,
    shape (N, m)) of ``planning``'s problem, evaluated with its own controls (module docstring).

    ``solution.ocp`` is a :class:`GivenControl`, ``solution.control_nodes`` is ``u`` (what an
    output folder saves to rebuild the plan), and Jacobi's check is not made
    (:data:`NOT_AN_EXTREMAL`)."""
    t, x = np.asarray(t, dtype=float), np.asarray(x, dtype=float)
    given = GivenControl(planning.ocp, t, u)
    with np.errstate(all="ignore"):
        xp = given.state_derivative(t, x)
    interpolant = DirectPlanInterpolant(t, x, xp, lam)
    result = BVPSolution(
        success=success,
        status=status,
        message=message,
        t=t,
        y=interpolant(t),
        sol=interpolant,
        method="direct",
        nodes=int(t.size),
    )
    return Solution(
        replace(planning, ocp=given),
        result,
        stats,
        second_order=JacobiCheck.not_available(NOT_AN_EXTREMAL),
        control_nodes=given.u_nodes,
    )
