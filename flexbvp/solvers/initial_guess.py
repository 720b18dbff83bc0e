"""First guesses for the state/costate boundary-value problem.

The customary guess for an indirect solve is the motion under a fixed control (for the arm:
``u = 0``, the redundant joints coasting) with zero costates. :func:`forward_guess` integrates it.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.integrate import BDF, DOP853, LSODA, RK45, Radau

from ..exceptions import GuessTimeLimitError, IntegrationError, SingularReductionError

_METHODS = {"DOP853": DOP853, "RK45": RK45, "Radau": Radau, "BDF": BDF, "LSODA": LSODA}

# A singular time is located to this fraction of the interval, with at most this many restarts.
_SINGULAR_TIME_RESOLUTION = 1e-9
_MAX_RESTARTS = 40
# The guess is sampled on ~100 nodes and only starts Newton's iteration: 1e-6 is far below what
# that sampling resolves, and DOP853's steps are accuracy-limited on the coasting motion, so a
# tighter rtol only costs calls (benchmarks/results/search_design.md).
GUESS_RTOL = 1e-6
GUESS_ATOL = 1e-8
# seconds between progress lines of a long guess integration
_REPORT_EVERY_S = 2.0


def forward_guess(
    xdot,
    x0,
    a,
    b,
    *,
    n_costates,
    nodes=51,
    rtol=GUESS_RTOL,
    atol=GUESS_ATOL,
    method="DOP853",
    time_limit: float | None = None,
    progress=None,
):
    """Integrate ``x' = xdot(t, x)`` from ``x(a) = x0`` and append zero costates.

    Parameters
    ----------
    xdot : callable
        ``xdot(t, x)`` with ``x`` shape ``(n,)`` -> shape ``(n,)``: the state equation under the
        guessed control. It may raise :class:`~flexbvp.exceptions.SingularReductionError` where
        the reduction to ``xdot`` breaks down.
    x0 : array_like, shape (n,)
    a, b : float
        The interval, ``a < b``.
    n_costates : int
        Number of zero rows appended (the costates; ``n`` for a standard indirect problem).
    nodes : int
        Number of equispaced output nodes, ends included.
    rtol, atol : float
        Integration tolerances.
    time_limit : float, optional
        Seconds of processor time the integration may take (not wall time, so that a busy
        machine does not change the outcome); beyond them :class:`GuessTimeLimitError` is raised.
    progress : callable, optional
        Receives a one-line message about every two seconds of integration (how far it got).
    method : str
        The ``scipy.integrate`` solver class. The default ``"DOP853"`` suits the coasting motion
        of a lightly damped flexible arm: it is oscillatory (elastic modes), not stiff in the
        dissipative sense, and there an explicit 8th-order method at ``rtol = 1e-6`` is both
        accurate and cheap and needs no Jacobian, while BDF and Radau would damp the modes
        numerically. Use ``"Radau"`` or ``"LSODA"`` for a heavily damped (stiff) model.

    Returns
    -------
    t : ndarray, shape (nodes,)
    y : ndarray, shape (n + n_costates, nodes)
        ``x`` at ``t`` stacked over ``n_costates`` zero rows.

    Raises
    ------
    SingularReductionError
        When ``xdot`` raises it; ``time`` is the time ``xdot`` reported or, if it reported none,
        the first time it was called at and raised, after the integration has been restarted
        with shorter steps until the last good state is within ``1e-9 (b - a)`` of it.
    IntegrationError
        When the integrator stops before ``b`` (step size underflow, non-finite state).
    GuessTimeLimitError
        When ``time_limit`` ran out before ``b`` (a subclass of IntegrationError).
    ValueError
        For inconsistent input or an ``xdot`` of the wrong shape at ``(a, x0)``.

    Both runtime errors carry ``partial = (t, y)``: the guess on the output nodes reached before
    the failure, in the same layout as the return value (possibly with no columns).
    """
    x0 = np.asarray(x0, dtype=float)
    if x0.ndim != 1 or x0.size == 0:
        raise ValueError(f"`x0` must be 1 dimensional and non-empty, but has shape {x0.shape}.")
    if not np.all(np.isfinite(x0)):
        raise ValueError("`x0` must be finite.")
    a, b = float(a), float(b)
    if not (np.isfinite(a) and np.isfinite(b) and a < b):
        raise ValueError(f"`a` < `b` must hold with both finite, got a = {a}, b = {b}.")
    for name, value, least in (("n_costates", n_costates, 0), ("nodes", nodes, 2)):
        if isinstance(value, bool) or not isinstance(value, int | np.integer) or value < least:
            raise ValueError(f"`{name}` must be an integer >= {least}, got {value!r}.")
    if not (rtol > 0 and atol > 0):
        raise ValueError(f"`rtol` and `atol` must be > 0, got {rtol} and {atol}.")
    if method not in _METHODS:
        raise ValueError(f"unknown `method` {method!r}; expected one of {', '.join(_METHODS)}")
    n = x0.size
    f0 = np.asarray(xdot(a, x0))
    if f0.shape != (n,):
        raise ValueError(f"xdot returned shape {f0.shape}, expected {(n,)}")
    if not np.all(np.isfinite(f0)):
        raise ValueError(f"xdot returned non-finite values at t = {a}: {f0}")

    t_out = np.linspace(a, b, nodes)
    samples = [x0[:, None]]
    done = 1  # output nodes filled
    called_at = [a]
    restarts = 0

    def fun(t, x):
        called_at[0] = t
        return xdot(t, x)

    def partial():
        x = np.hstack(samples)
        return t_out[:done], np.vstack([x, np.zeros((n_costates, done))])

    solver = None
    t_good, x_good, step_bound = a, x0, np.inf
    # The budget is processor time: it exists to catch a final time far too long for the arm,
    # and that must not depend on how busy the machine is (wall time doubles under load). It is
    # this thread's: the process's other threads (a progress heartbeat, a client's event loop)
    # are not the integration's work.
    started, last_report = time.thread_time(), time.perf_counter()
    while done < nodes:
        now = time.perf_counter()
        used = time.thread_time() - started
        if solver is not None and time_limit is not None and used > time_limit:
            err = GuessTimeLimitError(
                f"the guess integration reached only t = {solver.t:.6g} of [{a:g}, {b:g}] "
                f"within its {time_limit:g} s budget of processor time",
                time=solver.t,
            )
            err.partial = partial()
            raise err
        if progress is not None and solver is not None and now - last_report > _REPORT_EVERY_S:
            progress(f"first guess: integrated to t = {solver.t:.4g} of {b:g} s")
            last_report = now
        try:
            if solver is None:
                # Constructing a solver already calls xdot (initial step selection), hence here.
                first = None if np.isinf(step_bound) else step_bound
                solver = _METHODS[method](
                    fun,
                    t_good,
                    x_good,
                    b,
                    rtol=rtol,
                    atol=atol,
                    max_step=step_bound,
                    first_step=first,
                )
            message = solver.step()
        except SingularReductionError as exc:
            if solver is not None:
                t_good, x_good = solver.t, solver.y
            failed_at = exc.time if exc.time is not None else called_at[0]
            # A step's trial stages reach past the accepted time, so the first failing call can
            # lie well beyond the last good state. Restart from that state with steps a quarter
            # of the gap: the bracket [last good, first failure] shrinks at least 4-fold per
            # restart, which recovers the guess up to (and locates) the singular time.
            gap = failed_at - t_good
            if gap > _SINGULAR_TIME_RESOLUTION * (b - a) and restarts < _MAX_RESTARTS:
                restarts += 1
                solver, step_bound = None, gap / 4
                continue
            err = SingularReductionError(
                f"the guess integration stopped at t = {failed_at:.6g} (of [{a:g}, {b:g}]): {exc}",
                time=failed_at,
            )
            err.partial = partial()
            raise err from exc
        if solver.status == "failed":
            err = IntegrationError(
                f"the guess integration stopped at t = {solver.t:.6g} (of [{a:g}, {b:g}]): "
                f"{message}",
                time=solver.t,
            )
            err.partial = partial()
            raise err
        if not np.all(np.isfinite(solver.y)):
            err = IntegrationError(
                f"the guess integration produced non-finite states at t = {solver.t:.6g} "
                f"(of [{a:g}, {b:g}])",
                time=solver.t,
            )
            err.partial = partial()
            raise err
        # Output nodes passed in this step come from its dense output; the last node is the end.
        reached = (
            nodes if solver.status == "finished" else np.searchsorted(t_out, solver.t, "right")
        )
        if reached > done:
            dense = solver.dense_output()
            x = dense(t_out[done:reached])
            if solver.status == "finished":
                x[:, -1] = solver.y
            samples.append(x.reshape(n, -1))
            done = reached
    return partial()
