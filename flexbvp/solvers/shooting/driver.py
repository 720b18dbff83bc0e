"""The Newton/least-squares driver: residuals, their Jacobian, and the iteration that solves them.

The unknowns ``x`` (shape ``(K * n,)``) are the scaled arc starts ``s_k / scale``. The residuals
are the scaled continuity defects ``(y_k(t_{k+1}) - s_{k+1}) / scale`` (``k = 0 .. K-2``) and the
weighted boundary conditions ``bc(s_0, y_{K-1}(b))``. The Jacobian is block bidiagonal (scaled
arc propagators ``G_k`` and ``-I``) plus the boundary-condition rows. How the two
linear-algebra paths (dense, sparse LU) work is in the Notes of
:func:`flexbvp.solvers.shooting.solve`.
"""

from __future__ import annotations

import sys
from typing import NamedTuple

import numpy as np
import scipy.sparse as sp
from scipy.linalg import LinAlgError, lu_factor, lu_solve
from scipy.optimize import OptimizeResult, least_squares
from scipy.sparse.linalg import splu

from ..base import BVPSolution
from .propagation import (
    ArcPropagator,
    IntegrationFailed,
    OutputIntegrationFailed,
    TimeLimitReached,
)
from .setup import ShootingSetup
from .sparse_path import sparse_least_squares

__all__ = [
    "METHOD_NAME",
    "STATUS_CONVERGED",
    "STATUS_INITIAL_INTEGRATION_FAILED",
    "STATUS_MAX_ITERATIONS",
    "STATUS_STALLED",
    "STATUS_TIME_LIMIT",
    "STATUS_ERROR_ESTIMATE",
    "GuessInterpolant",
    "ShootingProblem",
]

METHOD_NAME = "shooting"

#: ``BVPSolution.status`` codes.
STATUS_CONVERGED = 0
STATUS_MAX_ITERATIONS = 1
STATUS_STALLED = 2
STATUS_INITIAL_INTEGRATION_FAILED = 3
STATUS_TIME_LIMIT = 4
STATUS_ERROR_ESTIMATE = 5

#: Residual evaluations the error polish may add to ``max_iterations``
#: (see :meth:`ShootingProblem._polish`).
POLISH_EVALUATIONS = 10
POLISH_ROUNDS = 3

_EPS = float(np.finfo(float).eps)

#: The damped Newton iteration's smallest damping factor; below it the iteration hands over to
#: the trust region (``least_squares``).
LAMBDA_MIN = 1e-4
#: What :meth:`ShootingProblem._damped_newton` returns when it hands over.
STATUS_NEWTON_STALLED = 3

#: What :meth:`ShootingProblem.evaluate` returns: the residual (shape ``(K * n,)``, infinite
#: where the arcs cannot be integrated), its Jacobian (ndarray or CSR; None on failure), the
#: scaled propagators (shape ``(K, n, n)``; None on failure) and the failure message (or None).
Evaluation = tuple[np.ndarray, np.ndarray | sp.csr_matrix | None, np.ndarray | None, str | None]


class _Best(NamedTuple):
    """The lowest-residual iterate evaluated so far."""

    key: bytes  # the iterate's cache key
    evaluation: Evaluation
    cost: float  # |r|^2
    x: np.ndarray  # the iterate (scaled unknowns)


class ShootingProblem:
    """The discrete shooting problem of one setup, with its residual/Jacobian cache.

    A residual and its Jacobian come from one integration and are cached per iterate, so
    accepting a step costs no second integration. :meth:`run` solves it.

    Parameters
    ----------
    setup : ShootingSetup
    propagator : ArcPropagator, optional
        What integrates the arcs; default ``ArcPropagator(setup)``. Another one (e.g. a
        subclass that fails on purpose) must integrate ``setup``'s arcs.
    """

    def __init__(self, setup: ShootingSetup, propagator: ArcPropagator | None = None) -> None:
        self.setup = setup
        self.K, self.n = setup.K, setup.n
        self.tol = setup.tol
        # residual evaluations allowed to the least-squares iteration
        self.budget = setup.max_iterations
        self.propagator = ArcPropagator(setup) if propagator is None else propagator
        self.notes = list(setup.notes)
        self.failed_integrations = 0
        self._cache: dict[bytes, Evaluation] = {}
        self._best: _Best | None = None
        self._pattern = self._jacobian_pattern()

    @property
    def integrations(self) -> int:
        """Integrations of the arcs so far (each residual evaluation is one)."""
        return self.propagator.integrations

    # ---- residual and Jacobian, cached ---------------------------------------------------------

    def _jacobian_pattern(self) -> tuple[np.ndarray, np.ndarray]:
        """Rows and columns of the Jacobian entries, in the order ``evaluate`` fills them."""
        K, n = self.K, self.n
        ii, jj = (index.ravel() for index in np.meshgrid(np.arange(n), np.arange(n), indexing="ij"))
        arcs = np.arange(K - 1)[:, None] * n
        bc_row = (K - 1) * n
        rows = [(arcs + ii).ravel(), (arcs + np.arange(n)).ravel(), bc_row + ii, bc_row + ii]
        cols = [(arcs + jj).ravel(), (arcs + n + np.arange(n)).ravel(), jj, bc_row + jj]
        return np.concatenate(rows), np.concatenate(cols)

    def starts(self, x: np.ndarray) -> np.ndarray:
        """Unscaled arc starts, shape (K, n), from the unknowns, shape (K * n,)."""
        return x.reshape(self.K, self.n) * self.setup.scale

    def x_guess(self) -> np.ndarray:
        """Unknowns interpolated from the guess, shape (K * n,)."""
        setup = self.setup
        starts = np.stack(
            [np.interp(setup.t_arcs[:-1], setup.t_guess, row) for row in setup.y_guess], axis=1
        )
        return (starts / setup.scale).ravel()

    def evaluate(self, x: np.ndarray) -> Evaluation:
        """``(r, J, scaled propagators, failure message)`` at ``x``, integrating once."""
        key = x.tobytes()
        if key in self._cache:
            return self._cache[key]
        if self._best is not None and key == self._best.key:
            return self._best.evaluation
        setup = self.setup
        K, n, scale = self.K, self.n, setup.scale
        s = self.starts(x)
        try:
            arcs = self.propagator.integrate(s)
        except IntegrationFailed as failure:
            self.failed_integrations += 1
            entry: Evaluation = (np.full(K * n, np.inf), None, None, str(failure))
        else:
            ends, props = arcs.ends, arcs.propagators
            defects = ((ends[:-1] - s[1:]) / scale).ravel()
            r_bc = np.asarray(setup.bvp.bc(s[0], ends[-1]), dtype=float) * setup.bc_weight
            dbc_dya, dbc_dyb = (np.asarray(m, dtype=float) for m in setup.bc_jac(s[0], ends[-1]))
            # d(defect_k / scale) / d(s_k / scale) = D^-1 G_k D.
            scaled_props = props * scale[None, None, :] / scale[None, :, None]
            w = setup.bc_weight[:, None]
            data = np.concatenate(
                [
                    scaled_props[:-1].ravel(),
                    np.full((K - 1) * n, -1.0),
                    (w * dbc_dya * scale).ravel(),
                    (w * (dbc_dyb @ props[-1]) * scale).ravel(),
                ]
            )
            # COO sums duplicates, which K = 1 (both bc blocks on s_0) needs.
            jac = sp.coo_matrix((data, self._pattern), shape=(K * n, K * n)).tocsr()
            entry = (
                np.concatenate([defects, r_bc]),
                jac.toarray() if setup.dense else jac,
                scaled_props,
                None,
            )
        # Two entries suffice: least_squares differentiates at the point it has just accepted.
        if len(self._cache) >= 2:
            self._cache.pop(next(iter(self._cache)))
        self._cache[key] = entry
        # Both least-squares paths accept every trial point that lowers |r|, so the lowest
        # |r| evaluated is the current iterate: kept apart so that rejected trials cannot evict
        # it, and returned at the end as the best iterate.
        if entry[3] is None:
            cost = float(np.dot(entry[0], entry[0]))
            if self._best is None or cost < self._best.cost:
                self._best = _Best(key, entry, cost, x.copy())
        return entry

    def residual(self, x: np.ndarray) -> np.ndarray:
        """Scaled residuals, shape (K * n,); infinite where the arcs cannot be integrated."""
        return self.evaluate(x)[0]

    def jacobian(self, x: np.ndarray) -> np.ndarray | sp.csr_matrix:
        """The residual Jacobian, shape (K * n, K * n): ndarray (dense) or CSR (sparse)."""
        _, jac, _, failure = self.evaluate(x)
        if jac is None:
            raise RuntimeError(f"internal error: Jacobian requested at a failed point ({failure})")
        return jac

    # ---- the solve ------------------------------------------------------------------------------

    def run(self) -> BVPSolution:
        """Iterate from the guess; the result, converged or not (``time_s`` not set)."""
        setup = self.setup
        if setup.verbose >= 2:
            print(
                f"shooting: {self.K} arcs, growth rate {setup.growth_rate:.3g}, "
                f"g*h <= {setup.growth_per_arc:.3g}, {setup.ivp_method} at rtol "
                f"{setup.rtol:.2g}, {'dense' if setup.dense else 'sparse'} linear algebra",
                file=sys.stderr,
            )
        x0 = self.x_guess()
        try:
            r0, _, _, failure = self.evaluate(x0)
        except TimeLimitReached as stop:
            result = self._failed_start(stop)
            result.status = STATUS_TIME_LIMIT
            result.message = f"{stop} on the guess; the guess is returned"
            return result
        if failure is not None:
            return self._failed_start(failure)

        lsq_status, lsq_message = None, "the guess is within tol"
        timed_out = None
        try:
            if np.max(np.abs(r0)) > self.tol:
                lsq_status, lsq_message = self._damped_newton(x0)
                if lsq_status == STATUS_NEWTON_STALLED:
                    # the trust region from the best point, with what is left of the budget
                    solver = (
                        self._dense_least_squares if setup.dense else self._sparse_least_squares
                    )
                    lsq_status, lsq_message = solver(self._best.x)
            error_estimate = self._polish()
        except TimeLimitReached as stop:
            timed_out = stop
            error_estimate = self.error_estimate()
        (r, _, scaled_props, _), x = self._best.evaluation, self._best.x
        max_residual = float(np.max(np.abs(r)))
        niter = self.integrations

        status, message = self._verdict(
            max_residual, error_estimate, timed_out, lsq_status, lsq_message
        )
        message += f" ({self.K} arcs, {setup.ivp_method}, {niter} residual evaluations)"

        amplification = float(np.max(np.linalg.norm(scaled_props, ord=2, axis=(1, 2))))
        starts = self.starts(x)
        try:
            output = self.propagator.output(starts)
        except OutputIntegrationFailed as failure:
            # a trajectory that cannot be integrated end to end is no result: report the
            # failure and hand back the guess, as for a guess that cannot be integrated
            result = self._failed_start(failure)
            result.status = STATUS_STALLED
            result.message = f"{message}; {failure}; the guess is returned"
            return result
        if output.note is not None:
            self.notes.append(output.note)
        if self.notes:
            message += "; " + "; ".join(self.notes)
        return BVPSolution(
            success=status == STATUS_CONVERGED,
            status=status,
            message=message,
            t=output.t,
            y=output.y,
            sol=output.interpolant,
            method=METHOD_NAME,
            niter=niter,
            nodes=self.K,
            max_residual=max_residual,
            nfev=setup.fun.points,
            njev=setup.fun_jac.points,
            extra={
                **self._extra(starts, amplification, lsq_status),
                "error_estimate": error_estimate,
                # per arc: its continuity defect (the last arc: the boundary conditions)
                "arc_residuals": np.max(np.abs(r.reshape(self.K, self.n)), axis=1),
            },
        )

    def _verdict(
        self,
        max_residual: float,
        error_estimate: float,
        timed_out: TimeLimitReached | None,
        lsq_status: int | None,
        lsq_message: str,
    ) -> tuple[int, str]:
        """The run's status and message from where the iteration ended."""
        setup = self.setup
        if max_residual <= self.tol and error_estimate <= self.tol:
            status = STATUS_CONVERGED
            message = (
                f"converged: max scaled residual {max_residual:.2e} <= tol {self.tol:g}, "
                f"error estimate {error_estimate:.2e}"
            )
        elif timed_out is not None:
            status = STATUS_TIME_LIMIT
            message = f"{timed_out}; max scaled residual {max_residual:.2e}"
        elif max_residual <= self.tol:
            status = STATUS_ERROR_ESTIMATE
            message = (
                f"the residual is within tol ({max_residual:.2e}) but the error estimate "
                f"{error_estimate:.2e} is not (tol {self.tol:g})"
            )
        elif lsq_status == 0:
            status = STATUS_MAX_ITERATIONS
            message = (
                f"max_iterations = {setup.max_iterations} residual evaluations used up; "
                f"max scaled residual {max_residual:.2e} > tol {self.tol:g}"
            )
        else:
            status = STATUS_STALLED
            message = (
                f"stalled ({lsq_message}) at max scaled residual {max_residual:.2e} > "
                f"tol {self.tol:g}: a better guess (continuation) or shorter arcs "
                "may help"
            )
        return status, message

    # ---- the error estimate ----------------------------------------------------------------------

    def newton_step(self) -> np.ndarray | None:
        """``J^-1 r`` at the best iterate (scaled units), or None for a singular Jacobian."""
        r, jac, _, _ = self._best.evaluation
        try:
            if self.setup.dense:
                step = np.linalg.solve(jac, r)
            else:
                step = splu(jac.tocsc()).solve(r)
        except (np.linalg.LinAlgError, RuntimeError):
            return None
        return step if np.all(np.isfinite(step)) else None

    def error_estimate(self) -> float:
        """The Newton correction at the best iterate, relative: to first order how far its arc
        starts are from the zero of the discrete residual, ``max |dx| / (1 + |x|)`` over the
        scaled unknowns (as collocation's residual is relative to ``1 + |f|``; infinite for a
        singular Jacobian)."""
        return self._relative(self.newton_step())

    def _relative(self, step: np.ndarray | None) -> float:
        if step is None:
            return float("inf")
        return float(np.max(np.abs(step) / (1.0 + np.abs(self._best.x))))

    def _polish(self) -> float:
        """Iterate on while the residual is within tol but the error estimate is not.

        A small defect does not bound the error when the shooting matrix is ill-conditioned:
        the error is about ``|J^-1 r|``, which can exceed ``|r|`` by the condition number.
        First the correction ``-J^-1 r`` is taken whole or, when that does not lower the
        residual, halved up to twice (each try one integration; factorising ``J`` is cheap
        next to it). When none lowers it (a large correction along a nearly singular
        direction, where the linear model does not hold), the least-squares iteration runs on
        asking for a residual as much smaller as the estimate exceeds ``tol``, for up to
        ``POLISH_ROUNDS`` rounds. At most ``POLISH_EVALUATIONS`` residual evaluations go to the
        corrections and to each round. Returns the error estimate at the final iterate.
        """
        spent, tol = 0, self.tol
        while True:
            step = self.newton_step()
            estimate = self._relative(step)
            r = self._best.evaluation[0]
            if step is None or estimate <= tol or np.max(np.abs(r)) > tol:
                return estimate
            key, x = self._best.key, self._best.x
            for fraction in (1.0, 0.5, 0.25):
                if spent >= POLISH_EVALUATIONS:
                    break
                spent += 1
                self.evaluate(x - fraction * step)
                if self._best.key != key:
                    break
            if self._best.key == key:
                break
        # the trust region's turn: rounds asking for ever smaller residuals
        try:
            for _ in range(POLISH_ROUNDS):
                r = self._best.evaluation[0]
                if not np.isfinite(estimate) or estimate <= tol or np.max(np.abs(r)) > tol:
                    break
                self.tol = max(float(np.max(np.abs(r))) * tol / (4.0 * estimate), 100 * _EPS)
                self.budget = self.integrations + POLISH_EVALUATIONS
                key = self._best.key
                dense = self.setup.dense
                (self._dense_least_squares if dense else self._sparse_least_squares)(self._best.x)
                if self._best.key == key:
                    break
                estimate = self.error_estimate()
        finally:
            self.tol = tol
        return self.error_estimate()

    def _print_iteration(self, iteration: int, residual: np.ndarray) -> None:
        if self.setup.verbose >= 2:
            print(
                f"shooting: iteration {iteration:3d}, residual evaluations "
                f"{self.integrations:3d}, max scaled residual "
                f"{np.max(np.abs(residual)):.3e}",
                file=sys.stderr,
            )

    def _factorise(self, jac):
        """A solver ``v -> J^-1 v`` for the Jacobian (dense LU or sparse LU), or None."""
        try:
            if self.setup.dense:
                factors = lu_factor(jac, check_finite=True)
                if not np.all(np.isfinite(factors[0])) or np.min(np.abs(np.diag(factors[0]))) == 0:
                    return None
                return lambda v: lu_solve(factors, v)
            lu = splu(jac.tocsc())
            return lu.solve
        except (LinAlgError, RuntimeError, ValueError):
            return None

    def _damped_newton(self, x0: np.ndarray) -> tuple[int, str]:
        """Damped Newton with the natural monotonicity test (Deuflhard's global Newton method).

        The least-squares merit ``|r|^2`` is a poor guide when the shooting matrix is
        ill-conditioned: a trust region on it crawls along the curved valley (measured: the
        Mazzia-Cash T32 at eps = 1e-2 from a straight line, 0.3 % decrease per step for 50
        steps). This iteration measures progress by the simplified Newton correction
        ``J_k^-1 r(x_k + lambda dx_k)``, which is affine invariant, takes the full step where it
        is good and damps by Deuflhard's prediction from the last two corrections. Returns
        ``(status, message)`` as the least-squares paths do, ``STATUS_NEWTON_STALLED`` when
        the damping falls below ``LAMBDA_MIN`` or the Jacobian is singular (then the trust
        region takes over).
        """
        x, lam = x0, 1.0
        previous = None  # (|dx_{k-1}|, lambda_{k-1}) and the simplified correction at x_k
        iteration = 0
        while True:
            r, jac, _, _ = self.evaluate(x)
            if np.max(np.abs(r)) <= self.tol:
                return -2, "converged"
            if self.integrations >= self.budget:
                return 0, "max_iterations reached"
            solve = self._factorise(jac)
            if solve is None:
                return STATUS_NEWTON_STALLED, "singular shooting Jacobian"
            dx = -solve(r)
            norm_dx = float(np.linalg.norm(dx))
            if not np.isfinite(norm_dx):
                return STATUS_NEWTON_STALLED, "non-finite Newton step"
            if previous is not None:
                (norm_prev, lam_prev), dx_bar = previous
                gap = float(np.linalg.norm(dx_bar - dx))
                mu = norm_prev * float(np.linalg.norm(dx_bar)) / max(gap * norm_dx, 1e-300)
                lam = min(1.0, mu * lam_prev)
            iteration += 1
            while True:
                if lam < LAMBDA_MIN:
                    return STATUS_NEWTON_STALLED, f"damping factor below {LAMBDA_MIN:g}"
                if self.integrations >= self.budget:
                    return 0, "max_iterations reached"
                trial = x + lam * dx
                r_trial, _, _, failure = self.evaluate(trial)
                if failure is not None:
                    lam *= 0.25
                    continue
                dx_bar = -solve(r_trial)
                theta = float(np.linalg.norm(dx_bar)) / norm_dx
                if theta < 1.0 - lam / 4.0 or np.max(np.abs(r_trial)) <= self.tol:
                    break
                # the monotonicity test failed: Deuflhard's correction of the damping
                gap = float(np.linalg.norm(dx_bar - (1.0 - lam) * dx))
                mu = 0.5 * norm_dx * lam**2 / max(gap, 1e-300)
                lam = min(0.5 * lam, mu)
            self._print_iteration(iteration, r_trial)
            previous = ((norm_dx, lam), dx_bar)
            x = trial

    def _dense_least_squares(self, x0: np.ndarray) -> tuple[int, str]:
        """One ``least_squares`` run on the dense Jacobian. Returns ``(status, message)``.

        The iterate it ends on is ``self._best``.
        """
        tol = self.tol
        counter = {"iteration": 0}

        # least_squares passes the OptimizeResult only to a callback whose one parameter is
        # named ``intermediate_result``.
        def callback(intermediate_result: OptimizeResult) -> None:
            counter["iteration"] += 1
            self._print_iteration(counter["iteration"], intermediate_result.fun)
            if np.max(np.abs(intermediate_result.fun)) <= tol:
                # The criterion is met; another Newton step would cost another integration.
                raise StopIteration

        result = least_squares(
            self.residual,
            x0,
            jac=self.jacobian,
            method="trf",
            tr_solver="exact",
            # ftol detects stagnation. xtol and gtol sit just above eps (below it least_squares
            # warns) so that they cannot stop the iteration while residuals exceed tol: with an
            # ill-conditioned shooting matrix a needed step can be tiny.
            ftol=1e-8,
            xtol=1e-15,
            gtol=1e-15,
            x_scale=1.0,
            # + 1: least_squares' first evaluation, at x0, is the cached one.
            max_nfev=self.budget - self.integrations + 1,
            callback=callback,
        )
        return result.status, result.message

    def _sparse_least_squares(self, x0: np.ndarray) -> tuple[int, str]:
        """The sparse path (:func:`~flexbvp.solvers.shooting.sparse_path.sparse_least_squares`);
        the iterate it ends on is ``self._best``."""
        return sparse_least_squares(self, x0)

    # ---- results ---------------------------------------------------------------------------------

    def _failed_start(self, failure: Exception | str) -> BVPSolution:
        setup = self.setup
        message = (
            f"the arcs cannot be integrated from the initial guess ({failure}); the guess "
            f"is returned ({self.K} arcs, {setup.ivp_method})"
        )
        if self.notes:
            message += "; " + "; ".join(self.notes)
        return BVPSolution(
            success=False,
            status=STATUS_INITIAL_INTEGRATION_FAILED,
            message=message,
            t=setup.t_guess.copy(),
            y=setup.y_guess.copy(),
            sol=GuessInterpolant(setup.t_guess, setup.y_guess),
            method=METHOD_NAME,
            niter=self.integrations,
            nodes=self.K,
            max_residual=float("inf"),
            nfev=setup.fun.points,
            njev=setup.fun_jac.points,
            extra=self._extra(self.starts(self.x_guess()), float("nan"), None),
        )

    def _extra(self, starts: np.ndarray, amplification: float, lsq_status: int | None) -> dict:
        setup = self.setup
        return {
            "t_arcs": setup.t_arcs.copy(),
            "arc_starts": starts.T.copy(),
            "ivp_method": setup.ivp_method,
            "ivp_rtol": setup.rtol,
            "growth_rate": setup.growth_rate,
            "growth_per_arc": setup.growth_per_arc,
            "arc_amplification": amplification,
            "linear_algebra": "dense" if setup.dense else "sparse",
            "lsq_status": lsq_status,
            "failed_integrations": self.failed_integrations,
            "jacobian": setup.jacobian_source,
        }


class GuessInterpolant:
    """Linear interpolation of the guess, returned when the arcs cannot even be integrated."""

    def __init__(self, t: np.ndarray, y: np.ndarray) -> None:
        self.t, self.y = t, y

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        t = np.asarray(t, dtype=float)
        out = np.stack([np.interp(np.atleast_1d(t), self.t, row) for row in self.y])
        return out[:, 0] if t.ndim == 0 else out
