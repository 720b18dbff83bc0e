"""Batched propagation: all arcs integrated at once, with their variational sensitivities.

All arcs are integrated as one system in an arc-local time ``tau in [0, 1]``
(``t = t_k + h_k tau``), so ``fun`` and ``fun_jac`` are called on ``K`` points per stage instead
of once per arc and stage. Against one ``solve_ivp`` per arc this wins because the Python
overhead per call dominates small systems, and generated arm code is vectorised: a call on ``K``
points costs little more than a call on one (measured in ``benchmarks/bench_shooting_arcs.py``).
The price is a common step sequence for all arcs and an RMS error norm over all of them, which
the tolerances account for (:func:`ivp_tolerances`).

Alongside each arc's state the variational equations ``Y' = df/dy(t, y) Y``, ``Y(t_k) = I`` are
integrated: their end values are the arc propagators ``G_k = d y_k(t_{k+1}) / d s_k``, the
exact derivatives of the discrete problem (never finite differences of whole integrations).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import scipy.sparse as sp
from scipy.integrate import OdeSolution, solve_ivp

from .tolerances import IMPLICIT_METHODS, IVP_METHODS, IVP_TOL_FACTOR, ivp_tolerances

if TYPE_CHECKING:
    from .setup import ShootingSetup

__all__ = [
    "IMPLICIT_METHODS",
    "IVP_METHODS",
    "IVP_TOL_FACTOR",
    "OUTPUT_POINTS_PER_ARC",
    "SENSITIVITY_OUTPUT_STATES",
    "ArcInterpolant",
    "ArcOutput",
    "ArcPropagator",
    "IntegrationFailed",
    "OutputIntegrationFailed",
    "Propagation",
    "TimeLimitReached",
    "ivp_tolerances",
]

_EPS = np.finfo(float).eps

#: Output samples per arc, in addition to the integrator's own steps.
OUTPUT_POINTS_PER_ARC = 21
#: Largest augmented state (``K (n + 1) n`` numbers) for which the output may be integrated
#: again with sensitivities when it fails without them (see :meth:`ArcPropagator.output`).
#: DOP853's dense output keeps 7 coefficient vectors per step: at this size 2.8 MB a step.
SENSITIVITY_OUTPUT_STATES = 50_000


class IntegrationFailed(Exception):
    """The arcs cannot be integrated: a non-finite derivative or a failed ``solve_ivp``.

    Always caught inside the shooting package: a failed trial point of the least-squares
    iteration gets a non-finite residual (``least_squares`` then shrinks its trust region); a
    failed initial point ends the solve with ``success = False``.
    """


class TimeLimitReached(Exception):
    """The setup's deadline passed during an integration (checked in the right-hand side).

    Not an :class:`IntegrationFailed`: the trial point is not bad, the time is up, so it ends
    the whole solve (with its best iterate) instead of shrinking a trust region.
    """


class OutputIntegrationFailed(RuntimeError):
    """The accepted arc starts could not be integrated again with dense output."""


@dataclass(frozen=True, eq=False)
class Propagation:
    """One integration of all arcs.

    Attributes
    ----------
    ends : ndarray, shape (K, n)
        ``y_k(t_{k+1})``.
    propagators : ndarray, shape (K, n, n) or None
        ``G_k = d y_k(t_{k+1}) / d s_k``, when sensitivities were integrated.
    ode : OdeSolution or None
        Dense output in ``tau`` of the flattened state, shape ``(K * cols * n,)`` with
        ``cols = n + 1`` with sensitivities and 1 without, when requested.
    """

    ends: np.ndarray
    propagators: np.ndarray | None
    ode: OdeSolution | None


@dataclass(frozen=True, eq=False)
class ArcOutput:
    """The trajectory of accepted arc starts, integrated for output.

    Attributes
    ----------
    interpolant : ArcInterpolant
        ``sol(t)`` over ``[a, b]``.
    t : ndarray, shape (p,)
        The output grid: the arc boundaries, the integrator's steps and
        ``OUTPUT_POINTS_PER_ARC`` samples in every arc.
    y : ndarray, shape (n, p)
        The trajectory at ``t``.
    note : str or None
        Set when the output had to be integrated with sensitivities.
    """

    interpolant: ArcInterpolant
    t: np.ndarray
    y: np.ndarray
    note: str | None


class ArcPropagator:
    """Integrates all arcs of ``setup`` at once, and counts the integrations."""

    def __init__(self, setup: ShootingSetup) -> None:
        self.setup = setup
        self.integrations = 0

    def integrate(
        self, starts: np.ndarray, sensitivities: bool = True, dense_output: bool = False
    ) -> Propagation:
        """Integrate every arc from its start.

        Parameters
        ----------
        starts : ndarray, shape (K, n)
            ``y(t_k)``, unscaled.
        sensitivities : bool
            Also integrate ``Y' = J Y``, ``Y(t_k) = I``.
        dense_output : bool
            Return the dense output. Only the output of accepted starts asks for it, and that
            integration is not stopped by ``setup.deadline``: it repeats one that succeeded.

        Raises
        ------
        IntegrationFailed
            On a non-finite derivative or a failed ``solve_ivp``.
        TimeLimitReached
            When ``setup.deadline`` passes during an integration without dense output.
        """
        setup = self.setup
        K, n = setup.K, setup.n
        cols = n + 1 if sensitivities else 1
        # State layout (K, cols, n): row 0 is y_k, row 1 + j is column j of Y_k. The Jacobian of
        # the augmented system is then block diagonal with n x n blocks h_k J_k.
        w0 = np.zeros((K, cols, n))
        w0[:, 0, :] = starts
        if sensitivities:
            w0[:, 1:, :] = np.eye(n)
        h, t0 = setup.h, setup.t_arcs[:-1]
        fun, fun_jac = setup.fun, setup.fun_jac
        deadline = None if dense_output else setup.deadline

        def rhs(tau: float, w: np.ndarray) -> np.ndarray:
            # checked here, not between integrations: one integration alone can run away
            # (a stiff arc taken by an explicit method crawls at tiny steps)
            if deadline is not None and time.perf_counter() > deadline:
                raise TimeLimitReached(f"time limit reached at tau = {tau:.6g} of an integration")
            w = w.reshape(K, cols, n)
            tk = t0 + h * tau
            yk = w[:, 0, :].T
            out = np.empty_like(w)
            out[:, 0, :] = (np.asarray(fun(tk, yk), dtype=float) * h).T
            if sensitivities:
                jac = np.asarray(fun_jac(tk, yk), dtype=float)
                out[:, 1:, :] = h[:, None, None] * np.einsum("ilk,kjl->kji", jac, w[:, 1:, :])
            out = out.ravel()
            if not np.all(np.isfinite(out)):
                raise IntegrationFailed(f"non-finite derivative at tau = {tau:.6g}")
            return out

        options = {}
        if setup.ivp_method in IMPLICIT_METHODS:
            options["jac"] = _augmented_jacobian(fun_jac, t0, h, (K, cols, n))

        atol = np.empty((K, cols, n))
        atol[:, 0, :] = setup.atol_y
        if sensitivities:
            # Y_ij = dy_i / ds_j has the units scale_i / scale_j.
            atol[:, 1:, :] = setup.atol_y[None, :] / setup.scale[:, None]
        self.integrations += 1
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            # Trial points far from the solution may overflow: rhs turns that into a counted,
            # reported failure rather than a RuntimeWarning from inside the user's fun.
            try:
                result = solve_ivp(
                    rhs,
                    (0.0, 1.0),
                    w0.ravel(),
                    method=setup.ivp_method,
                    rtol=setup.rtol,
                    atol=atol.ravel(),
                    dense_output=dense_output,
                    **options,
                )
            except (RuntimeError, np.linalg.LinAlgError) as error:
                # an implicit method's Newton matrix can be exactly singular at a trial point
                # (SuperLU raises): that trial cannot be integrated, like any other failure
                raise IntegrationFailed(f"the implicit integrator failed: {error}") from None
        if result.status != 0:
            raise IntegrationFailed(result.message)
        w_end = result.y[:, -1].reshape(K, cols, n)
        return Propagation(
            ends=w_end[:, 0, :].copy(),
            propagators=np.swapaxes(w_end[:, 1:, :], 1, 2).copy() if sensitivities else None,
            ode=result.sol if dense_output else None,
        )

    def output(self, starts: np.ndarray) -> ArcOutput:
        """The interpolant and the output grid, from one dense-output integration of ``y``.

        The accepted starts were integrated with their sensitivities, whose error estimates
        keep the steps short. Without them the steps are longer and, near a singular
        configuration, a trial stage can land where ``fun`` is not finite (seen on the
        three-link arm). Then the accepted integration is repeated as it was, sensitivities
        included: deterministic, it takes the same steps and succeeds again. Its dense output
        holds ``n + 1`` times the states, so this is done only up to
        ``SENSITIVITY_OUTPUT_STATES`` of them.

        Raises
        ------
        OutputIntegrationFailed
            When neither integration succeeds (or the second would be too large).
        """
        setup = self.setup
        K, n = setup.K, setup.n
        note = None
        try:
            ode = self.integrate(starts, sensitivities=False, dense_output=True).ode
            cols = 1
        except IntegrationFailed as failure:
            cols = n + 1
            if K * cols * n > SENSITIVITY_OUTPUT_STATES:
                raise OutputIntegrationFailed(
                    f"the final arcs could not be integrated for output ({failure}), and "
                    f"repeating the integration with sensitivities ({K * cols * n} "
                    f"states) would exceed {SENSITIVITY_OUTPUT_STATES}"
                ) from None
            try:
                ode = self.integrate(starts, sensitivities=True, dense_output=True).ode
            except IntegrationFailed as repeated:
                raise OutputIntegrationFailed(
                    f"the final arcs could not be integrated for output ({failure}; with "
                    f"sensitivities: {repeated})"
                ) from None
            note = f"output integrated with sensitivities (without them: {failure})"
        interpolant = ArcInterpolant(setup.t_arcs, ode, n, cols)
        tau = np.union1d(ode.ts, np.linspace(0.0, 1.0, OUTPUT_POINTS_PER_ARC))
        values = interpolant.arc_values(tau)
        # tau = 1 is dropped on every arc but the last: the next arc starts there.
        t_out = np.append(
            (setup.t_arcs[:-1, None] + setup.h[:, None] * tau[None, :-1]).ravel(), setup.b
        )
        y_out = np.concatenate(
            [np.moveaxis(values[:, :, :-1], 0, 1).reshape(n, -1), values[-1, :, -1:]],
            axis=1,
        )
        return ArcOutput(interpolant=interpolant, t=t_out, y=y_out, note=note)


class ArcInterpolant:
    """``sol(t)``: the integrator's dense output, arc by arc, valid on ``[a, b]``.

    ``ode`` is the dense output in ``tau in [0, 1]`` of all arc states, laid out
    ``(K, cols, n)`` as in :meth:`ArcPropagator.integrate` (row 0 of each arc is ``y``;
    ``cols > 1`` when sensitivities were integrated too). ``t`` maps to its arc ``k`` and
    ``tau = (t - t_k) / h_k``. Arc ``k`` owns ``[t_k, t_{k+1})``, the last arc also ``b``.
    Outside ``[a, b]`` the first and last arcs extrapolate.
    """

    def __init__(self, t_arcs: np.ndarray, ode: OdeSolution, n: int, cols: int = 1) -> None:
        self.t_arcs = t_arcs
        self.h = np.diff(t_arcs)
        self.ode = ode
        self.n = n
        self.cols = cols
        self.K = t_arcs.size - 1

    def arc_values(self, tau: np.ndarray) -> np.ndarray:
        """``y`` of every arc at the arc-local times ``tau``, shape (K, n, p)."""
        return self.ode(tau).reshape(self.K, self.cols, self.n, -1)[:, 0]

    def __call__(self, t: float | np.ndarray) -> np.ndarray:
        """Evaluate at ``t``: scalar -> shape (n,), shape (p,) -> shape (n, p)."""
        t = np.asarray(t, dtype=float)
        scalar = t.ndim == 0
        t = np.atleast_1d(t)
        k = np.clip(np.searchsorted(self.t_arcs, t, side="right") - 1, 0, self.K - 1)
        tau = (t - self.t_arcs[k]) / self.h[k]
        out = np.empty((self.n, t.size))
        # Each dense-output call returns every arc; chunks bound the memory on big problems.
        chunk = max(1, 2**20 // (self.K * self.cols * self.n))
        for start in range(0, t.size, chunk):
            part = slice(start, start + chunk)
            values = self.arc_values(tau[part])
            out[:, part] = values[k[part], :, np.arange(values.shape[2])].T
        return out[:, 0] if scalar else out


def _augmented_jacobian(fun_jac, t0: np.ndarray, h: np.ndarray, shape: tuple[int, int, int]):
    """The implicit integrator's Jacobian of the arcs' augmented system (``K`` arcs of ``cols``
    columns of ``n``): diag(h_k J_k, ..., h_k J_k). The term (dJ/dy) Y of dY'/dy is left out,
    which only slows the implicit method's Newton iteration, not the result's accuracy."""
    K, cols, n = shape
    blocks = K * cols
    indices, indptr = np.arange(blocks), np.arange(blocks + 1)

    def jac_augmented(tau: float, w: np.ndarray) -> sp.csc_matrix:
        w = w.reshape(K, cols, n)
        jac = np.asarray(fun_jac(t0 + h * tau, w[:, 0, :].T), dtype=float)
        per_arc = np.moveaxis(jac, 2, 0) * h[:, None, None]
        data = np.repeat(per_arc, cols, axis=0)
        return sp.bsr_matrix((data, indices, indptr), shape=(blocks * n,) * 2).tocsc()

    return jac_augmented
