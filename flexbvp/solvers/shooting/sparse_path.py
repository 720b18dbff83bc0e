"""The sparse path of multiple shooting's iteration: Newton steps by sparse LU, each globalised
by one ``least_squares`` run in the mapped unknowns ``w`` (``x = x_k + J_k^-1 w``; the Notes of
:func:`flexbvp.solvers.shooting.solve`)."""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.optimize import OptimizeResult, least_squares
from scipy.sparse.linalg import LinearOperator, SuperLU, splu


def sparse_least_squares(problem, x0: np.ndarray) -> tuple[int, str]:
    """Newton steps by sparse LU, each globalised by one ``least_squares`` run.

    Run ``k`` solves for ``w`` with ``x = x_k + J_k^-1 w`` from ``w = 0`` (see
    :func:`flexbvp.solvers.shooting.solve`, Notes) and stops after its first accepted
    step. Returns ``(status, message)`` with ``least_squares``' status codes (-2:
    converged); the iterate it ends on is ``problem._best``.
    """
    x, iteration = x0, 0
    cost = None
    radius = None
    while True:
        r, jac, _, _ = problem.evaluate(x)
        new_cost = float(np.dot(r, r))
        if np.max(np.abs(r)) <= problem.tol:
            return -2, "converged"
        if problem.integrations >= problem.budget:
            return 0, "max_iterations reached"
        if cost is not None and new_cost > (1.0 - 1e-8) * cost:
            # What ftol detects inside one run, here across runs.
            return 2, "no decrease of the residual"
        cost = new_cost
        try:
            lu = splu(jac.tocsc())
        except RuntimeError as error:
            return 2, f"singular shooting Jacobian: {error}"
        iteration += 1
        if radius is None:
            # The first trial step may be the full Newton step (|w| = |r|).
            radius = float(np.linalg.norm(r))
        result = least_squares(
            _mapped_residual(problem, lu, x),
            np.zeros_like(x),
            jac=_mapped_jacobian(problem, lu, x),
            method="trf",
            tr_solver="lsmr",
            # No Tikhonov term: with J(x) J_k^-1 = I it would only shorten the Newton step.
            tr_options={"regularize": False},
            # From w = 0 trf's first radius is 1 in units of x_scale: x_scale carries the
            # radius from run to run.
            ftol=1e-8,
            xtol=1e-15,
            gtol=1e-15,
            x_scale=radius,
            max_nfev=problem.budget - problem.integrations + 1,
            callback=_stop_after_accepted_step,
        )
        problem._print_iteration(iteration, result.fun)
        if result.status != -2:
            # Ended without accepting a step (budget, or xtol on a rejected one).
            return result.status, result.message
        x = _mapped_point(lu, x, result.x)
        # Twice the accepted step, as trf doubles after a good one. In the Newton regime
        # |w| = |r_k| >= |r_{k+1}|, so the next full Newton step always fits.
        radius = 2.0 * float(np.linalg.norm(result.x))


def _mapped_residual(problem, lu: SuperLU, x_ref: np.ndarray) -> Callable[[np.ndarray], np.ndarray]:
    def residual(w: np.ndarray) -> np.ndarray:
        return problem.residual(_mapped_point(lu, x_ref, w))

    return residual


def _mapped_jacobian(
    problem, lu: SuperLU, x_ref: np.ndarray
) -> Callable[[np.ndarray], LinearOperator]:
    size = problem.K * problem.n

    def jacobian(w: np.ndarray) -> LinearOperator:
        jac = problem.jacobian(_mapped_point(lu, x_ref, w))
        return LinearOperator(
            (size, size),
            dtype=float,
            matvec=lambda v: jac @ lu.solve(np.ravel(v)),
            rmatvec=lambda u: lu.solve(jac.T @ np.ravel(u), trans="T"),
        )

    return jacobian


def _mapped_point(lu: SuperLU, x_ref: np.ndarray, w: np.ndarray) -> np.ndarray:
    # w = 0 must give x_ref bit for bit (x_ref + 0.0 turns -0.0 into 0.0), or the cached
    # evaluation at x_ref would be missed and the arcs integrated again.
    return x_ref if not np.any(w) else x_ref + lu.solve(w)


def _stop_after_accepted_step(intermediate_result: OptimizeResult) -> None:
    """``least_squares`` callback of the sparse path: stop after each accepted step."""
    raise StopIteration
