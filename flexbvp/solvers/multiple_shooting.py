"""Multiple shooting: the fallback and comparison method of ``flexbvp.solvers``.

The interval ``[a, b]`` is cut into ``K`` arcs ``[t_k, t_{k+1}]``. The unknowns are the values
``s_k = y(t_k)`` at the arc starts (``K * n`` numbers); each arc is integrated as an initial value
problem from ``s_k``, and the residuals are the continuity defects ``y_k(t_{k+1}) - s_{k+1}``
(``k = 0 .. K-2``) and the boundary conditions ``bc(s_0, y_{K-1}(b))``: ``K * n`` equations.
They are solved by ``scipy.optimize.least_squares`` with the exact Jacobian of the discrete
problem, from the variational equations ``Y' = df/dy(t, y) Y``, ``Y(t_k) = I``, integrated
alongside each arc (never finite differences of whole integrations).

Why many arcs: the optimal-control systems ``y = [x; lambda]`` are Hamiltonian, so every decaying
fast mode has a growing partner. A single shot amplifies errors by ``exp(g (b - a))`` for the
largest growth rate ``g``; an arc of length ``h`` only by ``exp(g h)``. The default arcs keep
``g h`` at about 3, and, for cost rather than conditioning, no more than about 20 radians of
the fastest oscillation in one arc (see :func:`solve` and ``RADIANS_PER_ARC``).

All arcs are integrated at once, as one system in an arc-local time ``tau in [0, 1]``
(``t = t_k + h_k tau``), so ``fun`` and ``fun_jac`` are called on ``K`` points per stage instead
of once per arc and stage. Measured against one ``solve_ivp`` per arc on the cases of
``tests/bvp_cases.py``: 1.6-2.3 times faster with 4 arcs, 6 times with 34, because the Python
overhead per call dominates small systems (and generated arm code is vectorised, so a call on
``K`` points costs little more than a call on one). The price is a common step sequence for all
arcs and an RMS error norm over all of them, which the tolerances account for
(``_ivp_tolerances``).

Nothing here imports SymPy (``flexbvp.solvers`` sees only NumPy callables).
"""

from __future__ import annotations

import math
import operator
import sys
import time
from collections.abc import Callable

import numpy as np
import scipy.sparse as sp
from scipy.integrate import solve_ivp
from scipy.optimize import least_squares
from scipy.sparse.linalg import LinearOperator, splu

from .base import BVP, BVPSolution

__all__ = ["solve"]

METHOD_NAME = "shooting"

EPS = np.finfo(float).eps

#: The default arcs keep ``g * h`` at about this, ``g`` the largest ``|Re eig(df/dy)|``: an arc
#: then amplifies errors by about ``exp(3) = 20``.
GROWTH_PER_ARC = 3.0
#: Bounds on the default number of arcs (``max_nodes`` may lower the upper one). The paper's
#: joint-velocity problem at R = 1e-6 has int g dt = 3550 over tf = 2 s: 1184 arcs. Clamped to
#: 400 (g h = 9, arcs amplifying by 8000) shooting failed three times at R = 1e-6 and finished
#: after 342 s of continuation, with 1184 arcs in 26 s. Memory is ``O(K n^2)``: 2000 arcs of a
#: 28-state system hold 1.6e6 numbers per integrator stage.
MIN_ARCS = 4
MAX_ARCS = 2000
#: ``g * h`` above which an arc is treated as stiff and integrated by Radau. Arcs chosen by the
#: default rule never are: in a Hamiltonian system a fast decaying mode comes with a fast growing
#: one, so shortening the arcs for conditioning also removes the stiffness. Only arcs forced long
#: (``arcs=`` given, or the ``MAX_ARCS`` clamp) reach this.
STIFF_GROWTH = 20.0
#: The default arcs also keep ``rho * h`` at about this, ``rho`` the spectral radius of
#: ``df/dy`` (oscillations included). Not for conditioning (oscillations do not amplify
#: errors) but for cost: all arcs share one step sequence in arc-local time, whose length the
#: fastest oscillation per arc sets, while a call of generated arm code costs about the same
#: on 4 points as on 100. On the three-link example at R = 1 (36 states, elastic modes up to
#: 344 rad/s, growth exponent 2.4, so 4 arcs by growth alone) one solve took 512 s with 4 arcs,
#: 61 s with 40, 51 s with the default 69 and 20 s with 120 (``benchmarks/bench_shooting_arcs.py``,
#: results/shooting_arcs.md, on a loaded machine). With 20 rad per arc the two-link problems keep
#: their growth-rule arcs (``int rho dt`` of 20-111 against ``int g dt / 3`` of 4-1184 on their
#: first guesses and solutions) except at the first steps of the 4-mode arm.
RADIANS_PER_ARC = 20.0
#: The growth rate is sampled at no more guess nodes than this (evenly by index, so that a
#: collocation mesh's clustering is kept).
GROWTH_SAMPLES = 200
#: The growth-rate density that places the arcs is floored at this fraction of its maximum, so
#: that an underestimate from a poor guess cannot make an arc arbitrarily long.
GROWTH_FLOOR = 0.25
#: Integration tolerance relative to ``tol`` (before the RMS correction of ``_ivp_tolerances``).
IVP_TOL_FACTOR = 1e-2
#: Up to this many unknowns the Newton systems are solved dense (an SVD per iteration); above,
#: by sparse LU (see ``_Problem._sparse_least_squares``). At 300 unknowns an SVD costs about
#: as much as one integration of the arcs; it grows as the cube.
DENSE_UNKNOWNS = 300
#: Output samples per arc, in addition to the integrator's own steps.
OUTPUT_POINTS_PER_ARC = 21
#: Largest augmented state (``K (n + 1) n`` numbers) for which the output may be integrated
#: again with sensitivities when it fails without them (see ``_Problem._output``). DOP853's
#: dense output keeps 7 coefficient vectors per step: at this size 2.8 MB a step.
SENSITIVITY_OUTPUT_STATES = 50_000

IVP_METHODS = ("BDF", "DOP853", "RK23", "RK45", "Radau")
_IMPLICIT = ("BDF", "Radau")

#: ``BVPSolution.status`` codes.
STATUS_CONVERGED = 0
STATUS_MAX_ITERATIONS = 1
STATUS_STALLED = 2
STATUS_INITIAL_INTEGRATION_FAILED = 3


class _IntegrationFailed(Exception):
    """Raised inside a residual evaluation when the arcs cannot be integrated.

    Private and always caught in this module: a failed trial point of the least-squares
    iteration gets a non-finite residual (``least_squares`` then shrinks its trust region); a
    failed initial point ends the solve with ``success = False``.
    """


def solve(
    bvp: BVP,
    t: np.ndarray,
    y: np.ndarray,
    *,
    tol: float = 1e-6,
    max_nodes: int = 100000,
    arcs: int | np.ndarray | None = None,
    ivp_method: str | None = None,
    max_iterations: int = 50,
    verbose: int = 0,
) -> BVPSolution:
    """Solve ``bvp`` by multiple shooting, starting from the guess ``(t, y)``.

    Parameters
    ----------
    bvp : BVP
        The problem. ``fun_jac`` and ``bc_jac`` are used when given; otherwise forward
        differences replace them and the message says so. With ``bvp.scale`` (shape ``(n,)``)
        the method works in ``y / scale``: unknowns, defects and integration tolerances.
    t : ndarray, shape (m,)
        The guess mesh, strictly increasing from ``bvp.a`` to ``bvp.b``. A collocation mesh can
        be passed as it is; it also decides where the growth rate is sampled.
    y : ndarray, shape (n, m)
        The guess at ``t``. The arc starts are interpolated linearly from it, so to warm-start
        from a previous solution pass a fine enough sampling, e.g. ``(sol.t, sol.y)`` of a
        collocation iterate.
    tol : float, optional
        Converged when the largest scaled residual is at most ``tol``: the continuity defects
        divided by ``scale`` and the boundary-condition rows, equilibrated (see Notes). The
        arcs are integrated at ``rtol = tol / (100 sqrt(K))`` so the defects are computed well
        below ``tol``.
    max_nodes : int, optional
        The largest number of arcs allowed (shooting's counterpart of collocation nodes).
        The default arc count is also capped at ``MAX_ARCS = 2000``.
    arcs : int or ndarray, shape (K + 1,), optional
        ``K`` uniform arcs, or the arc boundaries themselves (strictly increasing, from ``a``
        to ``b``; e.g. ``extra["t_arcs"]`` of a previous solve). Default: the boundaries
        equidistribute ``int g(t) dt`` with ``K = ceil(int_a^b g dt / 3)`` clamped to
        ``[4, min(2000, max_nodes)]``, where ``g(t)`` is the largest ``|Re|`` of an eigenvalue
        of ``fun_jac`` on the guess (at up to 200 guess nodes, linearly interpolated, floored
        at a quarter of its maximum). Each arc then has ``g h`` of about 3; constant ``g``
        gives uniform arcs. Real parts for conditioning: oscillations do not amplify errors.
        For cost, more arcs are placed where the spectral radius asks for more than
        ``int rho dt / 20`` (``RADIANS_PER_ARC``): then ``max(g / 3, rho / 20)`` is
        equidistributed instead, so that no arc holds more than about 20 radians of the
        fastest oscillation (all arcs share one step sequence).
    ivp_method : str, optional
        The ``solve_ivp`` method: "DOP853", "RK45", "RK23", "Radau" or "BDF". Default
        "DOP853", or "Radau" when some arc has ``g h > 20`` (stiff arcs; only when ``arcs``
        is given or the arc count was clamped).
    max_iterations : int, optional
        The budget of residual evaluations, each one integration of all arcs with their
        sensitivities (``least_squares``' ``max_nfev``).
    verbose : {0, 1, 2}, optional
        0 silent, 1 a summary line, 2 also the setup and one line per iteration; to stderr.

    Returns
    -------
    BVPSolution
        ``t`` is an output grid (the arc boundaries, the integrator's steps and 21 samples in
        every arc), ``y`` the solution there, ``sol`` an interpolant over ``[a, b]`` built
        arc by arc from the integrator's dense output (scalar ``t`` gives shape ``(n,)``).
        ``nodes`` is the number of arcs, ``niter`` the number of residual evaluations, the
        guess's included (each one integration with sensitivities; ``least_squares``' ``nfev``,
        summed over its runs on the sparse path),
        ``max_residual`` the largest scaled residual, ``nfev``/``njev`` the points ``fun`` and
        ``fun_jac`` were evaluated on. ``status``: 0 converged, 1 ``max_iterations``
        exhausted, 2 stalled (``least_squares`` stopped short of ``tol``, or a singular
        Jacobian), 3 the arcs cannot be integrated from the guess (the guess is returned).
        ``extra``: ``t_arcs`` (shape ``(K + 1,)``), ``arc_starts`` (shape ``(n, K)``),
        ``ivp_method``, ``ivp_rtol``, ``growth_rate`` (estimated ``max g``),
        ``growth_per_arc`` (estimated ``max g h``), ``arc_amplification`` (the largest 2-norm
        of a scaled arc propagator at the last iterate: the measured counterpart of
        ``exp(g h)``), ``linear_algebra`` ("dense" or "sparse"), ``lsq_status``,
        ``failed_integrations`` (rejected trial points) and ``jacobian`` ("analytic" or
        "finite-difference").

    Raises
    ------
    ValueError
        For malformed input: shapes, a ``t`` that is not increasing or does not span
        ``[a, b]``, callbacks returning the wrong shape or non-finite values on the guess,
        invalid options. Never for non-convergence.

    Notes
    -----
    The system is square; ``least_squares(method="trf")`` solves it, its trust region making
    the Newton step safe from a poor guess ("lm" would need a dense Jacobian always and has no
    callback). The Jacobian is block bidiagonal (scaled arc propagators ``G_k`` and ``-I``)
    plus the boundary-condition rows, assembled as a CSR matrix.

    - Up to ``DENSE_UNKNOWNS = 300`` unknowns it is passed dense with ``tr_solver="exact"``
      (``least_squares`` refuses "exact" with sparse matrices).
    - Above, ``tr_solver="lsmr"`` on the sparse matrix as it is would stall: shooting
      Jacobians have condition numbers of 1e5-1e10 and LSMR's inexact steps went nowhere (an
      arm-like 16-state system with 24 arcs: defect stuck at 5e-5 for 50 evaluations). Each
      iteration therefore factorises ``J_k = J(x_k)`` by sparse LU (``O(K n^3)``) and runs
      ``least_squares`` for one accepted step in ``w``, ``x = x_k + J_k^-1 w``, where the
      Jacobian is the identity at ``w = 0``: LSMR returns the Newton step exactly, and the
      trust region, on the unchanged merit ``|r(x)|``, bounds the predicted change of the
      residual. Both paths converge quadratically. From poor guesses neither is uniformly more
      robust (measured: an arm-like 16-state problem, 8 poor guesses: dense 4, sparse 6
      converged; Bratu's problem from ``y = 5``: only dense), and the sparse one is far cheaper
      at large ``K n`` (334 arcs: 27 ms against 670 ms).

    A residual and its Jacobian come from one integration and are cached per iterate, so
    accepting a step costs no second integration.

    Boundary-condition rows are equilibrated once, at the guess: each row is divided by the
    largest entry of its Jacobian with respect to the scaled unknowns, so that
    ``lambda(b) = 0`` is held to ``tol`` in units of ``scale``, like the defects.

    The implicit methods get the Jacobian of the augmented system ``[y; Y]`` as the sparse
    block diagonal ``diag(h_k J_k, ..., h_k J_k)``: the term ``(dJ/dy) Y`` of ``dY'/dy`` is left
    out, which only slows their Newton iteration, not the accuracy of the result.

    The iteration stops at the first iterate within ``tol``, so the solution is accurate to
    about ``tol`` times the conditioning of the problem (not to the integrator's ``rtol``).
    """
    started = time.perf_counter()
    problem = _Problem.from_inputs(
        bvp, t, y, tol, max_nodes, arcs, ivp_method, max_iterations, verbose
    )
    result = problem.run()
    result.time_s = time.perf_counter() - started
    if verbose >= 1:
        print(f"shooting: {result.message} [{result.time_s:.3g} s]", file=sys.stderr)
    return result


# --------------------------------------------------------------------------------------------
# Validation


def _positive_int(value, name):
    if isinstance(value, bool):
        raise ValueError(f"`{name}` must be a positive integer, but is {value!r}.")
    try:
        value = operator.index(value)
    except TypeError:
        raise ValueError(f"`{name}` must be a positive integer, but is {value!r}.") from None
    if value < 1:
        raise ValueError(f"`{name}` must be a positive integer, but is {value}.")
    return value


class _OutputIntegrationFailed(RuntimeError):
    """The accepted arc starts could not be integrated again with dense output."""


def _check_return(value, shape, name):
    value = np.asarray(value, dtype=float)
    if value.shape != shape:
        raise ValueError(
            f"`{name}` return is expected to have shape {shape}, but actually has {value.shape}."
        )
    if not np.all(np.isfinite(value)):
        raise ValueError(f"`{name}` returned non-finite values on the initial guess.")
    return value


def _check_span(values, a, b, name):
    """Snap the ends of ``values`` to ``a`` and ``b`` if within rounding, else raise."""
    span_tol = 1e-12 * (b - a)
    if abs(values[0] - a) > span_tol or abs(values[-1] - b) > span_tol:
        raise ValueError(
            f"`{name}` must span [a, b] = [{a:g}, {b:g}], but spans "
            f"[{values[0]:g}, {values[-1]:g}]."
        )
    values = values.copy()
    values[0], values[-1] = a, b
    return values


def _validate(bvp, t, y, tol, max_nodes, arcs, ivp_method, max_iterations, verbose):
    """Check every input at the public boundary; return normalised copies."""
    if not isinstance(bvp, BVP):
        raise ValueError(
            f"`bvp` is expected to be a flexbvp.solvers.BVP, but actually is {type(bvp).__name__}."
        )
    n = _positive_int(bvp.n, "bvp.n")
    a, b = float(bvp.a), float(bvp.b)
    if not (math.isfinite(a) and math.isfinite(b) and a < b):
        raise ValueError(f"`bvp.a` < `bvp.b` must be finite, but [a, b] = [{a}, {b}].")

    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"`t` must be 1-dimensional, but has shape {t.shape}.")
    m = t.size
    if m < 2:
        raise ValueError(f"`t` must contain at least 2 points, but has {m}.")
    if not np.all(np.isfinite(t)):
        raise ValueError("`t` must be finite.")
    if np.any(np.diff(t) <= 0):
        raise ValueError("`t` must be strictly increasing.")
    t = _check_span(t, a, b, "t")

    y = np.asarray(y, dtype=float)
    if y.ndim != 2:
        raise ValueError(f"`y` must be 2-dimensional, but has shape {y.shape}.")
    if y.shape[0] != n:
        raise ValueError(f"`y` is expected to have {n} rows, but actually has {y.shape[0]}.")
    if y.shape[1] != m:
        raise ValueError(f"`y` is expected to have {m} columns, but actually has {y.shape[1]}.")
    if not np.all(np.isfinite(y)):
        raise ValueError("`y` must be finite.")

    if bvp.scale is None:
        scale = np.ones(n)
    else:
        scale = np.asarray(bvp.scale, dtype=float)
        if scale.shape != (n,):
            raise ValueError(
                f"`bvp.scale` is expected to have shape {(n,)}, but actually has {scale.shape}."
            )
        if not np.all(np.isfinite(scale) & (scale > 0)):
            raise ValueError("`bvp.scale` must be finite and positive.")

    tol = float(tol)
    if not (math.isfinite(tol) and tol > 0):
        raise ValueError(f"`tol` must be positive and finite, but is {tol}.")
    if tol < 100 * EPS:
        raise ValueError(
            f"`tol` must be at least 100 * machine epsilon ({100 * EPS:.1e}), but is {tol:g}."
        )
    max_nodes = _positive_int(max_nodes, "max_nodes")
    max_iterations = _positive_int(max_iterations, "max_iterations")
    if isinstance(verbose, bool) or verbose not in (0, 1, 2):
        raise ValueError(f"`verbose` must be 0, 1 or 2, but is {verbose!r}.")
    if ivp_method is not None and ivp_method not in IVP_METHODS:
        known = ", ".join(repr(name) for name in IVP_METHODS)
        raise ValueError(f"`ivp_method` must be one of {known} or None, but is {ivp_method!r}.")

    t_arcs = None
    if arcs is not None:
        if np.ndim(arcs) == 0:
            t_arcs = np.linspace(a, b, _positive_int(arcs, "arcs") + 1)
        else:
            t_arcs = np.asarray(arcs, dtype=float)
            if t_arcs.ndim != 1 or t_arcs.size < 2:
                raise ValueError(
                    "`arcs` must be a positive integer or a 1-dimensional array of at least 2 "
                    f"arc boundaries, but has shape {t_arcs.shape}."
                )
            if not np.all(np.isfinite(t_arcs)) or np.any(np.diff(t_arcs) <= 0):
                raise ValueError("`arcs` boundaries must be finite and strictly increasing.")
            t_arcs = _check_span(t_arcs, a, b, "arcs")
        if t_arcs.size - 1 > max_nodes:
            raise ValueError(
                f"`arcs` asks for {t_arcs.size - 1} arcs, more than `max_nodes` = {max_nodes}."
            )
    return n, a, b, t, y, scale, tol, max_nodes, t_arcs, max_iterations


# --------------------------------------------------------------------------------------------
# Callbacks: counted, and finite differences where no Jacobian is given


class _Counted:
    """A ``fun(t, y)``-style callable that counts the points it is evaluated on."""

    def __init__(self, func: Callable):
        self.func = func
        self.points = 0

    def __call__(self, t, y):
        self.points += np.size(t)
        return self.func(t, y)


def _fd_fun_jac(fun: Callable, scale: np.ndarray) -> Callable:
    """Forward-difference ``df/dy`` of a vectorised ``fun`` (n + 1 calls of ``fun`` per use)."""

    def fun_jac(t, y):
        f0 = np.asarray(fun(t, y), dtype=float)
        n, m = y.shape
        # Steps relative to each component's typical size, so tiny costates get steps of their
        # own order rather than sqrt(eps).
        step = np.sqrt(EPS) * np.maximum(np.abs(y), scale[:, None])
        jac = np.empty((n, n, m))
        for j in range(n):
            y_step = y.copy()
            y_step[j] += step[j]
            jac[:, j, :] = (np.asarray(fun(t, y_step), dtype=float) - f0) / (y_step[j] - y[j])
        return jac

    return fun_jac


def _fd_bc_jac(bc: Callable, scale: np.ndarray) -> Callable:
    """Forward-difference ``(dbc/dya, dbc/dyb)``."""

    def bc_jac(ya, yb):
        r0 = np.asarray(bc(ya, yb), dtype=float)
        n = ya.size
        jacs = (np.empty((r0.size, n)), np.empty((r0.size, n)))
        for end, out in enumerate(jacs):
            for j in range(n):
                point = [ya.copy(), yb.copy()]
                point[end][j] += np.sqrt(EPS) * max(abs(point[end][j]), scale[j])
                out[:, j] = (np.asarray(bc(*point), dtype=float) - r0) / (
                    point[end][j] - (ya, yb)[end][j]
                )
        return jacs

    return bc_jac


# --------------------------------------------------------------------------------------------
# Arc placement


def _growth_rates(fun_jac, t, y):
    """Largest ``|Re eig(df/dy)|`` and ``|eig(df/dy)|`` at (up to ``GROWTH_SAMPLES``) guess nodes.

    Returns
    -------
    t_samples : ndarray, shape (p,)
        Includes ``t[0]`` and ``t[-1]``.
    growth : ndarray, shape (p,)
        The growth rate ``g`` (real parts).
    radius : ndarray, shape (p,)
        The spectral radius ``rho`` (oscillations included).
    """
    idx = np.unique(np.linspace(0, t.size - 1, min(t.size, GROWTH_SAMPLES)).round().astype(int))
    jac = _check_return(fun_jac(t[idx], y[:, idx]), (y.shape[0],) * 2 + (idx.size,), "fun_jac")
    eigenvalues = np.linalg.eigvals(np.moveaxis(jac, 2, 0))
    return t[idx], np.max(np.abs(eigenvalues.real), axis=1), np.max(np.abs(eigenvalues), axis=1)


def _place_arcs(t_samples, growth, radius, max_arcs):
    """Arc boundaries for the default rule (see :func:`solve`); shape (K + 1,), and the wish.

    The growth rule: boundaries equidistributing ``int g dt`` (``g`` floored at
    ``GROWTH_FLOOR`` of its maximum), ``K = ceil(int g dt / GROWTH_PER_ARC)``. Only when the
    oscillation rule ``ceil(int rho dt / RADIANS_PER_ARC)`` asks for more arcs, the density
    ``max(g / GROWTH_PER_ARC, rho / RADIANS_PER_ARC)`` places them instead; otherwise the
    arcs are those of the growth rule exactly.
    """
    g_max = float(growth.max())
    if g_max > 0:
        density = np.maximum(growth, GROWTH_FLOOR * g_max)
        cumulative = _integral(t_samples, density)
        wanted = math.ceil(cumulative[-1] / GROWTH_PER_ARC)
    else:
        density, wanted = np.ones_like(growth), MIN_ARCS
        cumulative = _integral(t_samples, density)
    oscillation = radius / RADIANS_PER_ARC
    if math.ceil(_integral(t_samples, oscillation)[-1]) > max(wanted, MIN_ARCS):
        growth_part = density / GROWTH_PER_ARC if g_max > 0 else 0.0
        cumulative = _integral(t_samples, np.maximum(growth_part, oscillation))
        wanted = math.ceil(cumulative[-1])
    count = min(max(wanted, MIN_ARCS), max_arcs)
    t_arcs = np.interp(np.linspace(0.0, cumulative[-1], count + 1), cumulative, t_samples)
    t_arcs[0], t_arcs[-1] = t_samples[0], t_samples[-1]
    return t_arcs, wanted


def _integral(t, values):
    """Cumulative trapezoid integral of ``values`` over ``t``, starting at 0."""
    return np.concatenate([[0.0], np.cumsum(0.5 * (values[1:] + values[:-1]) * np.diff(t))])


def _growth_per_arc(t_samples, growth, t_arcs):
    """The largest ``g(t) h`` over the samples, ``h`` the length of the arc holding ``t``."""
    k = np.clip(np.searchsorted(t_arcs, t_samples, side="right") - 1, 0, t_arcs.size - 2)
    return float(np.max(growth * np.diff(t_arcs)[k]))


def _ivp_tolerances(tol, count, scale):
    """``rtol`` and the state ``atol`` (shape (n,)) for ``solve_ivp`` on all arcs at once.

    ``solve_ivp`` bounds the RMS of the weighted error over all ``count`` arcs, so one arc may
    be off by ``sqrt(count)`` times the tolerance while the others are exact: the tolerance is
    divided by that. It is floored at ``100 eps``, below which ``solve_ivp`` warns and clips.
    """
    rtol = max(IVP_TOL_FACTOR * tol / math.sqrt(count), 100 * EPS)
    return rtol, rtol * scale


# --------------------------------------------------------------------------------------------
# The discrete problem


class _Problem:
    """Arcs, scaling, tolerances and the cached residual/Jacobian of one shooting solve.

    The unknowns ``x`` (shape ``(K * n,)``) are the scaled arc starts ``s_k / scale``.
    """

    def __init__(
        self,
        bvp,
        t,
        y,
        scale,
        tol,
        t_arcs,
        ivp_method,
        max_iterations,
        verbose,
        fun,
        fun_jac,
        bc_jac,
        bc_weight,
        notes,
        growth_rate,
        growth_per_arc,
    ):
        self.n = bvp.n
        self.b = float(bvp.b)
        self.bc = bvp.bc
        self.t_guess, self.y_guess = t, y
        self.scale, self.tol = scale, tol
        self.t_arcs = t_arcs
        self.h = np.diff(t_arcs)
        self.K = t_arcs.size - 1
        self.ivp_method = ivp_method
        self.rtol, self.atol_y = _ivp_tolerances(tol, self.K, scale)
        self.max_iterations, self.verbose = max_iterations, verbose
        self.fun, self.fun_jac, self.bc_jac = fun, fun_jac, bc_jac
        self.bc_weight = bc_weight
        self.notes = notes
        self.growth_rate, self.growth_per_arc = growth_rate, growth_per_arc
        self.jacobian_source = "finite-difference" if bvp.fun_jac is None else "analytic"
        self.dense = self.K * self.n <= DENSE_UNKNOWNS
        self.integrations = 0
        self.failed_integrations = 0
        self._cache = {}
        self._best = None  # (key, entry, |r|^2, x) of the lowest |r| evaluated
        self._pattern = self._jacobian_pattern()

    @classmethod
    def from_inputs(cls, bvp, t, y, tol, max_nodes, arcs, ivp_method, max_iterations, verbose):
        n, a, b, t, y, scale, tol, max_nodes, t_arcs, max_iterations = _validate(
            bvp, t, y, tol, max_nodes, arcs, ivp_method, max_iterations, verbose
        )
        notes = []
        fun = _Counted(bvp.fun)
        _check_return(fun(t, y), (n, t.size), "fun")
        if bvp.fun_jac is None:
            fun_jac = _Counted(_fd_fun_jac(fun, scale))
            notes.append("fun_jac not given: forward-difference df/dy in the variational equations")
        else:
            fun_jac = _Counted(bvp.fun_jac)
        _check_return(fun_jac(t, y), (n, n, t.size), "fun_jac")
        _check_return(bvp.bc(y[:, 0], y[:, -1]), (n,), "bc")
        if bvp.bc_jac is None:
            bc_jac = _fd_bc_jac(bvp.bc, scale)
            notes.append("bc_jac not given: forward-difference bc Jacobian")
        else:
            bc_jac = bvp.bc_jac
        jacs = bc_jac(y[:, 0], y[:, -1])
        if len(jacs) != 2:
            raise ValueError(
                f"`bc_jac` is expected to return (dbc_dya, dbc_dyb), but returned {len(jacs)} "
                "items."
            )
        dbc_dya = _check_return(jacs[0], (n, n), "bc_jac[0]")
        dbc_dyb = _check_return(jacs[1], (n, n), "bc_jac[1]")

        t_samples, growth, radius = _growth_rates(fun_jac, t, y)
        if t_arcs is None:
            k_max = min(MAX_ARCS, max_nodes)
            t_arcs, wanted = _place_arcs(t_samples, growth, radius, k_max)
            if wanted > k_max:
                notes.append(f"the growth rate asks for {wanted} arcs, clamped to {k_max}")
        growth_per_arc = _growth_per_arc(t_samples, growth, t_arcs)
        if ivp_method is None:
            ivp_method = "Radau" if growth_per_arc > STIFF_GROWTH else "DOP853"

        # Each bc row divided by its largest entry with respect to the scaled unknowns.
        row_size = np.max(np.abs(np.hstack([dbc_dya * scale, dbc_dyb * scale])), axis=1)
        bc_weight = 1.0 / np.where(row_size > 0, row_size, 1.0)

        return cls(
            bvp,
            t,
            y,
            scale,
            tol,
            t_arcs,
            ivp_method,
            max_iterations,
            verbose,
            fun,
            fun_jac,
            bc_jac,
            bc_weight,
            notes,
            float(growth.max()),
            growth_per_arc,
        )

    # ---- all arcs at once, in arc-local time tau in [0, 1] -----------------------------------

    def integrate(self, starts, sensitivities=True, dense_output=False):
        """Integrate every arc from its start.

        Parameters
        ----------
        starts : ndarray, shape (K, n)
            ``y(t_k)``, unscaled.
        sensitivities : bool
            Also integrate ``Y' = J Y``, ``Y(t_k) = I``.
        dense_output : bool
            Return the dense output.

        Returns
        -------
        ends : ndarray, shape (K, n)
            ``y_k(t_{k+1})``.
        propagators : ndarray, shape (K, n, n) or None
            ``G_k = d y_k(t_{k+1}) / d s_k``.
        ode : OdeSolution or None
            Dense output in ``tau`` of the flattened state, shape ``(K * cols * n,)``.

        Raises
        ------
        _IntegrationFailed
            On a non-finite derivative or a failed ``solve_ivp``.
        """
        K, n = self.K, self.n
        cols = n + 1 if sensitivities else 1
        # State layout (K, cols, n): row 0 is y_k, row 1 + j is column j of Y_k. The Jacobian of
        # the augmented system is then block diagonal with n x n blocks h_k J_k.
        w0 = np.zeros((K, cols, n))
        w0[:, 0, :] = starts
        if sensitivities:
            w0[:, 1:, :] = np.eye(n)
        h, t0 = self.h, self.t_arcs[:-1]
        fun, fun_jac = self.fun, self.fun_jac

        def rhs(tau, w):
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
                raise _IntegrationFailed(f"non-finite derivative at tau = {tau:.6g}")
            return out

        options = {}
        if self.ivp_method in _IMPLICIT:
            blocks = K * cols
            indices, indptr = np.arange(blocks), np.arange(blocks + 1)

            def jac_augmented(tau, w):
                w = w.reshape(K, cols, n)
                jac = np.asarray(fun_jac(t0 + h * tau, w[:, 0, :].T), dtype=float)
                per_arc = np.moveaxis(jac, 2, 0) * h[:, None, None]
                data = np.repeat(per_arc, cols, axis=0)
                return sp.bsr_matrix((data, indices, indptr), shape=(blocks * n,) * 2).tocsc()

            options["jac"] = jac_augmented

        atol = np.empty((K, cols, n))
        atol[:, 0, :] = self.atol_y
        if sensitivities:
            # Y_ij = dy_i / ds_j has the units scale_i / scale_j.
            atol[:, 1:, :] = self.atol_y[None, :] / self.scale[:, None]
        self.integrations += 1
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
            # Trial points far from the solution may overflow: rhs turns that into a counted,
            # reported failure rather than a RuntimeWarning from inside the user's fun.
            result = solve_ivp(
                rhs,
                (0.0, 1.0),
                w0.ravel(),
                method=self.ivp_method,
                rtol=self.rtol,
                atol=atol.ravel(),
                dense_output=dense_output,
                **options,
            )
        if result.status != 0:
            raise _IntegrationFailed(result.message)
        w_end = result.y[:, -1].reshape(K, cols, n)
        ends = w_end[:, 0, :].copy()
        propagators = np.swapaxes(w_end[:, 1:, :], 1, 2).copy() if sensitivities else None
        return ends, propagators, (result.sol if dense_output else None)

    # ---- residual and Jacobian, cached ---------------------------------------------------------

    def _jacobian_pattern(self):
        """Rows and columns of the Jacobian entries, in the order ``_evaluate`` fills them."""
        K, n = self.K, self.n
        ii, jj = (index.ravel() for index in np.meshgrid(np.arange(n), np.arange(n), indexing="ij"))
        arcs = np.arange(K - 1)[:, None] * n
        bc_row = (K - 1) * n
        rows = [(arcs + ii).ravel(), (arcs + np.arange(n)).ravel(), bc_row + ii, bc_row + ii]
        cols = [(arcs + jj).ravel(), (arcs + n + np.arange(n)).ravel(), jj, bc_row + jj]
        return np.concatenate(rows), np.concatenate(cols)

    def starts(self, x):
        """Unscaled arc starts, shape (K, n), from the unknowns, shape (K * n,)."""
        return x.reshape(self.K, self.n) * self.scale

    def _evaluate(self, x):
        """``(r, J, scaled propagators, failure message)`` at ``x``, integrating once."""
        key = x.tobytes()
        if key in self._cache:
            return self._cache[key]
        if self._best is not None and key == self._best[0]:
            return self._best[1]
        K, n, scale = self.K, self.n, self.scale
        s = self.starts(x)
        try:
            ends, props, _ = self.integrate(s)
        except _IntegrationFailed as failure:
            self.failed_integrations += 1
            entry = (np.full(K * n, np.inf), None, None, str(failure))
        else:
            defects = ((ends[:-1] - s[1:]) / scale).ravel()
            r_bc = np.asarray(self.bc(s[0], ends[-1]), dtype=float) * self.bc_weight
            dbc_dya, dbc_dyb = (np.asarray(m, dtype=float) for m in self.bc_jac(s[0], ends[-1]))
            # d(defect_k / scale) / d(s_k / scale) = D^-1 G_k D.
            scaled_props = props * scale[None, None, :] / scale[None, :, None]
            w = self.bc_weight[:, None]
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
                jac.toarray() if self.dense else jac,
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
            if self._best is None or cost < self._best[2]:
                self._best = (key, entry, cost, x.copy())
        return entry

    def residual(self, x):
        """Scaled residuals, shape (K * n,); infinite where the arcs cannot be integrated."""
        return self._evaluate(x)[0]

    def jacobian(self, x):
        """The residual Jacobian, shape (K * n, K * n): ndarray (dense) or CSR (sparse)."""
        _, jac, _, failure = self._evaluate(x)
        if jac is None:
            raise RuntimeError(f"internal error: Jacobian requested at a failed point ({failure})")
        return jac

    def x_guess(self):
        """Unknowns interpolated from the guess, shape (K * n,)."""
        starts = np.stack(
            [np.interp(self.t_arcs[:-1], self.t_guess, row) for row in self.y_guess], axis=1
        )
        return (starts / self.scale).ravel()

    # ---- the solve ------------------------------------------------------------------------------

    def run(self):
        if self.verbose >= 2:
            print(
                f"shooting: {self.K} arcs, growth rate {self.growth_rate:.3g}, "
                f"g*h <= {self.growth_per_arc:.3g}, {self.ivp_method} at rtol {self.rtol:.2g}, "
                f"{'dense' if self.dense else 'sparse'} linear algebra",
                file=sys.stderr,
            )
        x0 = self.x_guess()
        r0, _, _, failure = self._evaluate(x0)
        if failure is not None:
            return self._failed_start(failure)

        lsq_status, lsq_message = None, "the guess is within tol"
        if np.max(np.abs(r0)) > self.tol:
            solver = self._dense_least_squares if self.dense else self._sparse_least_squares
            lsq_status, lsq_message = solver(x0)
        _, (r, _, scaled_props, _), _, x = self._best
        max_residual = float(np.max(np.abs(r)))
        niter = self.integrations

        if max_residual <= self.tol:
            status = STATUS_CONVERGED
            message = f"converged: max scaled residual {max_residual:.2e} <= tol {self.tol:g}"
        elif lsq_status == 0:
            status = STATUS_MAX_ITERATIONS
            message = (
                f"max_iterations = {self.max_iterations} residual evaluations used up; "
                f"max scaled residual {max_residual:.2e} > tol {self.tol:g}"
            )
        else:
            status = STATUS_STALLED
            message = (
                f"stalled ({lsq_message}) at max scaled residual {max_residual:.2e} > "
                f"tol {self.tol:g}: a better guess (continuation) or shorter arcs "
                "may help"
            )
        message += f" ({self.K} arcs, {self.ivp_method}, {niter} residual evaluations)"

        amplification = float(np.max(np.linalg.norm(scaled_props, ord=2, axis=(1, 2))))
        starts = self.starts(x)
        try:
            interpolant, t_out, y_out = self._output(starts)
        except _OutputIntegrationFailed as failure:
            # a trajectory that cannot be integrated end to end is no result: report the
            # failure and hand back the guess, as for a guess that cannot be integrated
            result = self._failed_start(failure)
            result.status = STATUS_STALLED
            result.message = f"{message}; {failure}; the guess is returned"
            return result
        if self.notes:
            message += "; " + "; ".join(self.notes)
        return BVPSolution(
            success=status == STATUS_CONVERGED,
            status=status,
            message=message,
            t=t_out,
            y=y_out,
            sol=interpolant,
            method=METHOD_NAME,
            niter=niter,
            nodes=self.K,
            max_residual=max_residual,
            nfev=self.fun.points,
            njev=self.fun_jac.points,
            extra=self._extra(starts, amplification, lsq_status),
        )

    def _print_iteration(self, iteration, residual):
        if self.verbose >= 2:
            print(
                f"shooting: iteration {iteration:3d}, residual evaluations "
                f"{self.integrations:3d}, max scaled residual "
                f"{np.max(np.abs(residual)):.3e}",
                file=sys.stderr,
            )

    def _dense_least_squares(self, x0):
        """One ``least_squares`` run on the dense Jacobian. Returns ``(status, message)``.

        The iterate it ends on is ``self._best``.
        """
        tol = self.tol
        counter = {"iteration": 0}

        # least_squares passes the OptimizeResult only to a callback whose one parameter is
        # named ``intermediate_result``.
        def callback(intermediate_result):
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
            max_nfev=self.max_iterations - self.integrations + 1,
            callback=callback,
        )
        return result.status, result.message

    def _sparse_least_squares(self, x0):
        """Newton steps by sparse LU, each globalised by one ``least_squares`` run.

        Run ``k`` solves for ``w`` with ``x = x_k + J_k^-1 w`` from ``w = 0`` (see
        :func:`solve`, Notes) and stops after its first accepted step. Returns
        ``(status, message)`` with ``least_squares``' status codes (-2: converged); the
        iterate it ends on is ``self._best``.
        """
        x, iteration = x0, 0
        cost = None
        radius = None
        while True:
            r, jac, _, _ = self._evaluate(x)
            new_cost = float(np.dot(r, r))
            if np.max(np.abs(r)) <= self.tol:
                return -2, "converged"
            if self.integrations >= self.max_iterations:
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
                self._mapped_residual(lu, x),
                np.zeros_like(x),
                jac=self._mapped_jacobian(lu, x),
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
                max_nfev=self.max_iterations - self.integrations + 1,
                callback=_stop_after_accepted_step,
            )
            self._print_iteration(iteration, result.fun)
            if result.status != -2:
                # Ended without accepting a step (budget, or xtol on a rejected one).
                return result.status, result.message
            x = self._mapped_point(lu, x, result.x)
            # Twice the accepted step, as trf doubles after a good one. In the Newton regime
            # |w| = |r_k| >= |r_{k+1}|, so the next full Newton step always fits.
            radius = 2.0 * float(np.linalg.norm(result.x))

    @staticmethod
    def _mapped_point(lu, x_ref, w):
        # w = 0 must give x_ref bit for bit (x_ref + 0.0 turns -0.0 into 0.0), or the cached
        # evaluation at x_ref would be missed and the arcs integrated again.
        return x_ref if not np.any(w) else x_ref + lu.solve(w)

    def _mapped_residual(self, lu, x_ref):
        def residual(w):
            return self.residual(self._mapped_point(lu, x_ref, w))

        return residual

    def _mapped_jacobian(self, lu, x_ref):
        size = self.K * self.n

        def jacobian(w):
            jac = self.jacobian(self._mapped_point(lu, x_ref, w))
            return LinearOperator(
                (size, size),
                dtype=float,
                matvec=lambda v: jac @ lu.solve(np.ravel(v)),
                rmatvec=lambda u: lu.solve(jac.T @ np.ravel(u), trans="T"),
            )

        return jacobian

    # ---- results ---------------------------------------------------------------------------------

    def _failed_start(self, failure):
        message = (
            f"the arcs cannot be integrated from the initial guess ({failure}); the guess "
            f"is returned ({self.K} arcs, {self.ivp_method})"
        )
        if self.notes:
            message += "; " + "; ".join(self.notes)
        return BVPSolution(
            success=False,
            status=STATUS_INITIAL_INTEGRATION_FAILED,
            message=message,
            t=self.t_guess.copy(),
            y=self.y_guess.copy(),
            sol=_GuessInterpolant(self.t_guess, self.y_guess),
            method=METHOD_NAME,
            niter=self.integrations,
            nodes=self.K,
            max_residual=float("inf"),
            nfev=self.fun.points,
            njev=self.fun_jac.points,
            extra=self._extra(self.starts(self.x_guess()), float("nan"), None),
        )

    def _extra(self, starts, amplification, lsq_status):
        return {
            "t_arcs": self.t_arcs.copy(),
            "arc_starts": starts.T.copy(),
            "ivp_method": self.ivp_method,
            "ivp_rtol": self.rtol,
            "growth_rate": self.growth_rate,
            "growth_per_arc": self.growth_per_arc,
            "arc_amplification": amplification,
            "linear_algebra": "dense" if self.dense else "sparse",
            "lsq_status": lsq_status,
            "failed_integrations": self.failed_integrations,
            "jacobian": self.jacobian_source,
        }

    def _output(self, starts):
        """The interpolant and the output grid, from one dense-output integration of ``y``.

        The accepted starts were integrated with their sensitivities, whose error estimates
        keep the steps short. Without them the steps are longer and, near a singular
        configuration, a trial stage can land where ``fun`` is not finite (seen on the
        three-link arm). Then the accepted integration is repeated as it was, sensitivities
        included: deterministic, it takes the same steps and succeeds again. Its dense output
        holds ``n + 1`` times the states, so this is done only up to
        ``SENSITIVITY_OUTPUT_STATES`` of them.
        """
        try:
            _, _, ode = self.integrate(starts, sensitivities=False, dense_output=True)
            cols = 1
        except _IntegrationFailed as failure:
            cols = self.n + 1
            if self.K * cols * self.n > SENSITIVITY_OUTPUT_STATES:
                raise _OutputIntegrationFailed(
                    f"the final arcs could not be integrated for output ({failure}), and "
                    f"repeating the integration with sensitivities ({self.K * cols * self.n} "
                    f"states) would exceed {SENSITIVITY_OUTPUT_STATES}"
                ) from None
            try:
                _, _, ode = self.integrate(starts, sensitivities=True, dense_output=True)
            except _IntegrationFailed as repeated:
                raise _OutputIntegrationFailed(
                    f"the final arcs could not be integrated for output ({failure}; with "
                    f"sensitivities: {repeated})"
                ) from None
            self.notes.append(f"output integrated with sensitivities (without them: {failure})")
        interpolant = _ArcInterpolant(self.t_arcs, ode, self.n, cols)
        tau = np.union1d(ode.ts, np.linspace(0.0, 1.0, OUTPUT_POINTS_PER_ARC))
        values = interpolant.arc_values(tau)
        # tau = 1 is dropped on every arc but the last: the next arc starts there.
        t_out = np.append(
            (self.t_arcs[:-1, None] + self.h[:, None] * tau[None, :-1]).ravel(), self.b
        )
        y_out = np.concatenate(
            [np.moveaxis(values[:, :, :-1], 0, 1).reshape(self.n, -1), values[-1, :, -1:]],
            axis=1,
        )
        return interpolant, t_out, y_out


def _stop_after_accepted_step(intermediate_result):
    """``least_squares`` callback of the sparse path: stop after each accepted step."""
    raise StopIteration


class _ArcInterpolant:
    """``sol(t)``: the integrator's dense output, arc by arc, valid on ``[a, b]``.

    ``ode`` is the dense output in ``tau in [0, 1]`` of all arc states, laid out
    ``(K, cols, n)`` as in :meth:`_Problem.integrate` (row 0 of each arc is ``y``; ``cols > 1``
    when sensitivities were integrated too). ``t`` maps to its arc ``k`` and
    ``tau = (t - t_k) / h_k``. Arc ``k`` owns ``[t_k, t_{k+1})``, the last arc also ``b``.
    Outside ``[a, b]`` the first and last arcs extrapolate.
    """

    def __init__(self, t_arcs, ode, n, cols=1):
        self.t_arcs = t_arcs
        self.h = np.diff(t_arcs)
        self.ode = ode
        self.n = n
        self.cols = cols
        self.K = t_arcs.size - 1

    def arc_values(self, tau):
        """``y`` of every arc at the arc-local times ``tau``, shape (K, n, p)."""
        return self.ode(tau).reshape(self.K, self.cols, self.n, -1)[:, 0]

    def __call__(self, t):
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


class _GuessInterpolant:
    """Linear interpolation of the guess, returned when the arcs cannot even be integrated."""

    def __init__(self, t, y):
        self.t, self.y = t, y

    def __call__(self, t):
        t = np.asarray(t, dtype=float)
        out = np.stack([np.interp(np.atleast_1d(t), self.t, row) for row in self.y])
        return out[:, 0] if t.ndim == 0 else out
