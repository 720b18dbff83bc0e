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
the fastest oscillation in one arc (see :func:`solve`).

The package follows the method's seams:

- :mod:`.arcs`: arc placement (the growth rule and the oscillation rule);
- :mod:`.propagation`: all arcs integrated at once, with their variational sensitivities, and
  the dense output of the result;
- :mod:`.setup`: :class:`ShootingSetup`, the validated inputs and everything fixed before the
  first integration;
- :mod:`.driver`: the residuals, their Jacobian and the Newton/least-squares iteration.

Nothing here imports SymPy (``flexbvp.solvers`` sees only NumPy callables).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from ..base import BVP, BVPSolution
from .arcs import MAX_ARCS
from .driver import (
    STATUS_CONVERGED,
    STATUS_INITIAL_INTEGRATION_FAILED,
    STATUS_MAX_ITERATIONS,
    STATUS_STALLED,
    STATUS_TIME_LIMIT,
    ShootingProblem,
)
from .setup import DENSE_UNKNOWNS, ShootingSetup, non_negative_int

#: Default of the ``refinements`` option of :func:`solve`.
REFINEMENTS = 3

__all__ = [
    "DENSE_UNKNOWNS",
    "STATUS_CONVERGED",
    "STATUS_INITIAL_INTEGRATION_FAILED",
    "STATUS_MAX_ITERATIONS",
    "STATUS_STALLED",
    "STATUS_TIME_LIMIT",
    "REFINEMENTS",
    "ShootingSetup",
    "solve",
]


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
    dense_unknowns: int = DENSE_UNKNOWNS,
    verbose: int = 0,
    refinements: int = REFINEMENTS,
    time_limit: float | None = None,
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
        fastest oscillation (all arcs share one step sequence). See :mod:`.arcs`.
    ivp_method : str, optional
        The ``solve_ivp`` method: "DOP853", "RK45", "RK23", "Radau" or "BDF". Default
        "DOP853", or "Radau" when some arc has ``g h > 20`` (stiff arcs; only when ``arcs``
        is given or the arc count was clamped).
    max_iterations : int, optional
        The budget of residual evaluations, each one integration of all arcs with their
        sensitivities (``least_squares``' ``max_nfev``).
    dense_unknowns : int, optional
        The linear-algebra path: up to this many unknowns ``K * n`` the Newton systems are
        solved dense, above by sparse LU (see Notes). Default ``DENSE_UNKNOWNS = 300``. 0
        always takes the sparse path; ``max_nodes * n`` or more always the dense one.
    verbose : {0, 1, 2}, optional
        0 silent, 1 a summary line, 2 also the setup and one line per iteration; to stderr.
    refinements : int, optional
        How many times a failed solve is repeated with twice the arcs (default
        ``REFINEMENTS = 3``; 0: never), each time with a fresh ``max_iterations``: from its best
        iterate after a stall, from the guess when the arcs could not be integrated. When the
        arcs cannot be doubled any more (``max_nodes``) or twice doubling did not help the
        integration, the arcs are integrated by "Radau" instead (see Notes).
    time_limit : float or None, optional
        Seconds the solve may take, refinements included. Checked at every evaluation of the
        right-hand side, so a single runaway integration is stopped too; the best iterate so
        far is returned with ``status = 4``.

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
        Jacobian), 3 the arcs cannot be integrated from the guess (the guess is returned),
        4 ``time_limit`` reached, 5 the residual is within ``tol`` but the error estimate is
        not. ``niter``, ``nfev`` and ``njev`` add up over the refinements.
        ``extra``: ``t_arcs`` (shape ``(K + 1,)``), ``arc_starts`` (shape ``(n, K)``),
        ``ivp_method``, ``ivp_rtol``, ``growth_rate`` (estimated ``max g``),
        ``growth_per_arc`` (estimated ``max g h``), ``arc_amplification`` (the largest 2-norm
        of a scaled arc propagator at the last iterate: the measured counterpart of
        ``exp(g h)``), ``linear_algebra`` ("dense" or "sparse"), ``lsq_status``,
        ``failed_integrations`` (rejected trial points), ``jacobian`` ("analytic" or
        "finite-difference"), ``error_estimate`` (see Notes) and ``refinements`` (the
        repeated solves, each ``(arcs, ivp_method, message)``).

    Raises
    ------
    ValueError
        For malformed input: shapes, a ``t`` that is not increasing or does not span
        ``[a, b]``, callbacks returning the wrong shape or non-finite values on the guess,
        invalid options. Never for non-convergence.

    Notes
    -----
    The system is square. A damped Newton iteration with the natural monotonicity test
    (Deuflhard; :meth:`.driver.ShootingProblem._damped_newton`) solves it first; when its
    damping falls below ``LAMBDA_MIN`` or the Jacobian is singular, ``least_squares(method=
    "trf")`` goes on from the best point, its trust region making the step safe from a poor
    guess ("lm" would need a dense Jacobian always and has no callback). The Jacobian is block
    bidiagonal (scaled arc propagators ``G_k`` and ``-I``) plus the boundary-condition rows,
    assembled as a CSR matrix. The two paths below are the trust region's.

    - Up to ``dense_unknowns`` unknowns it is passed dense with ``tr_solver="exact"``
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
      at large ``K n`` (an SVD grows as the cube of the unknowns, the LU linearly in ``K``).

    A residual and its Jacobian come from one integration and are cached per iterate, so
    accepting a step costs no second integration.

    Boundary-condition rows are equilibrated once, at the guess: each row is divided by the
    largest entry of its Jacobian with respect to the scaled unknowns, so that
    ``lambda(b) = 0`` is held to ``tol`` in units of ``scale``, like the defects.

    The implicit methods get the Jacobian of the augmented system ``[y; Y]`` as the sparse
    block diagonal ``diag(h_k J_k, ..., h_k J_k)``: the term ``(dJ/dy) Y`` of ``dY'/dy`` is left
    out, which only slows their Newton iteration, not the accuracy of the result.

    Stopping rule. A residual within ``tol`` alone does not bound the error: the error of the
    arc starts is about ``J^-1 r``, which exceeds ``r`` by up to the condition number of the
    shooting matrix. Once the residual is within ``tol``, Newton corrections ``-J^-1 r``
    (halved when the whole one does not lower the residual), then, if they stop, the
    least-squares iteration with a tighter target (up to ``POLISH_ROUNDS`` rounds) go on, at
    most ``POLISH_EVALUATIONS`` residual evaluations each beyond ``max_iterations``, until
    ``max |J^-1 r| / (1 + |x|)`` (``x`` the unknowns, in units of ``scale``) is within ``tol``
    too; that number is ``extra["error_estimate"]``. It bounds the relative error of the
    discrete problem's solution to first order; the integration error (``rtol`` above, two
    orders below ``tol``) comes on top, amplified by the same conditioning.

    Refinements. A stall from a plain guess is mostly a Newton step that is poor over long arcs
    (the linearisation holds over a shorter distance the larger ``exp(g h)``); halving every
    arc makes the residual closer to linear in the unknowns, and the new solve starts from
    the best trajectory found, integrated across the old arc boundaries.
    """
    started = time.perf_counter()
    if time_limit is not None:
        time_limit = float(time_limit)
        if not time_limit > 0:
            raise ValueError(f"`time_limit` must be > 0 seconds or None, but is {time_limit}.")
    refinements = non_negative_int(refinements, "refinements")
    deadline = None if time_limit is None else started + time_limit
    options = {
        "tol": tol,
        "max_nodes": max_nodes,
        "max_iterations": max_iterations,
        "dense_unknowns": dense_unknowns,
        "verbose": verbose,
        "deadline": deadline,
    }
    setup = ShootingSetup.from_inputs(bvp, t, y, arcs=arcs, ivp_method=ivp_method, **options)
    result = ShootingProblem(setup).run()
    history = []
    totals = [result.niter, result.nfev, result.njev]
    integration_failures = 0
    while not result.success and len(history) < refinements:
        if result.status == STATUS_TIME_LIMIT:
            break
        step = _refinement(setup, result, t, y, max_nodes, integration_failures)
        if step is None:
            break
        history.append((setup.K, setup.ivp_method, result.message))
        integration_failures += result.status == STATUS_INITIAL_INTEGRATION_FAILED
        t_next, y_next, t_arcs, method = step
        if verbose >= 1:
            print(
                f"shooting: {result.message}; again with {t_arcs.size - 1} arcs by {method}",
                file=sys.stderr,
            )
        setup = ShootingSetup.from_inputs(
            bvp, t_next, y_next, arcs=t_arcs, ivp_method=method, **options
        )
        result = ShootingProblem(setup).run()
        counts = (result.niter, result.nfev, result.njev)
        totals = [a + b for a, b in zip(totals, counts, strict=True)]
    result.niter, result.nfev, result.njev = totals
    result.extra["refinements"] = history
    if history:
        result.message += f" (after {len(history)} refinement(s) of the arcs)"
    result.time_s = time.perf_counter() - started
    if verbose >= 1:
        print(f"shooting: {result.message} [{result.time_s:.3g} s]", file=sys.stderr)
    return result


def _refinement(setup, result, t, y, max_nodes, integration_failures):
    """The next attempt after the failed ``result``: ``(t, y, t_arcs, ivp_method)`` or None.

    A guess whose arcs could not be integrated is retried from the guess with arcs of half the
    length (a blow-up needs time to develop), and by Radau after two such failures (a stiff
    arc, or one the explicit method cannot step through); any other failure is retried from
    the best iterate with halved arcs.
    """
    doubled = np.sort(np.concatenate([setup.t_arcs, 0.5 * (setup.t_arcs[1:] + setup.t_arcs[:-1])]))
    can_double = doubled.size - 1 <= min(max_nodes, MAX_ARCS)
    radau = setup.ivp_method == "Radau"
    if result.status == STATUS_INITIAL_INTEGRATION_FAILED:
        if can_double and integration_failures < 2:
            return t, y, doubled, setup.ivp_method
        return None if radau else (t, y, setup.t_arcs, "Radau")
    usable = np.all(np.isfinite(result.y)) and result.t.size >= 2
    t_next, y_next = (result.t, result.y) if usable else (t, y)
    if can_double:
        return t_next, y_next, doubled, setup.ivp_method
    return None if radau else (t_next, y_next, setup.t_arcs, "Radau")
