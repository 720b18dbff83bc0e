"""One entry point for every boundary-value method: :func:`solve_bvp`, SciPy's interface.

``solve_bvp(fun, bc, x, y, p, S, fun_jac, bc_jac, tol, max_nodes, verbose, bc_tol)`` means
what ``scipy.integrate.solve_bvp`` means by it, so code written for SciPy runs with
``method=`` added; the result has SciPy's fields and says which method produced it.
:func:`solve_problem` is the same entry point for a :class:`~flexbvp.solvers.base.BVP`
(the planner's continuation calls it through :func:`flexbvp.solvers.get_method`).

Unknown parameters ``p`` and the singular term ``S`` reach collocation as they are (SciPy
handles both). Shooting poses them itself: ``p`` as ``k`` extra components with ``p' = 0``,
unknown at every arc start like the state, so the continuity defects hold them constant and
the ``n + k`` boundary conditions fix them; ``S y / (x - a)`` is added to ``fun`` for
``x > a``, and at ``x = a`` the right-hand side is ``(I - S)^+ fun`` (the limit SciPy uses too,
valid when ``S y(a) = 0``).

``method="auto"`` is collocation, then, if it fails, shooting from the better of
collocation's last iterate (when its residuals are finite) and the guess (the smaller discrete
residual, below), then from the other one, the first given at most half of a time limit;
``result.method`` and ``result.start`` say what produced the answer.
"""

from __future__ import annotations

import time

import numpy as np
from scipy.optimize import OptimizeResult

from . import collocation, lobatto, memory
from .base import BVP, BVPSolution, guess_result

__all__ = ["METHOD_OPTIONS", "BVPResult", "check_options", "solve_bvp", "solve_problem"]

#: The options each method takes besides the shared arguments (``**options``).
METHOD_OPTIONS = {
    "collocation": ("memory_limit",),
    "collocation6": ("memory_limit",),
    "shooting": ("arcs", "ivp_method", "max_iterations", "dense_unknowns", "refinements"),
}
METHOD_OPTIONS["auto"] = METHOD_OPTIONS["collocation"] + METHOD_OPTIONS["shooting"]


class BVPResult(OptimizeResult):
    """The result of :func:`solve_bvp`: SciPy's fields and flexbvp's.

    SciPy's: ``sol``, ``p``, ``x``, ``y``, ``yp``, ``rms_residuals``, ``niter``, ``status``,
    ``message``, ``success``. flexbvp's: ``method`` (the method that produced the result),
    ``start`` (with ``method="auto"``: what shooting started from, else None),
    ``error_estimate``, ``nfev``, ``njev``, ``time_s`` and ``solution`` (the method's own
    :class:`~flexbvp.solvers.base.BVPSolution`, for its ``extra`` diagnostics). See
    :func:`solve_bvp` for what each means per method.
    """


def check_options(method: str, options: dict) -> None:
    """Refuse an unknown method or an option ``method`` does not take, with one clear line."""
    if method not in METHOD_OPTIONS:
        known = ", ".join(repr(name) for name in METHOD_OPTIONS)
        raise ValueError(f"`method` must be one of {known}, but is {method!r}.")
    unknown = sorted(set(options) - set(METHOD_OPTIONS[method]))
    if unknown:
        takes = ", ".join(METHOD_OPTIONS[method]) or "no options of its own"
        raise ValueError(
            f"method={method!r} does not take the option(s) {', '.join(unknown)}; it takes {takes}."
        )


def solve_problem(
    bvp: BVP,
    t,
    y,
    *,
    method: str = "collocation",
    tol: float = 1e-6,
    max_nodes: int = 100000,
    verbose: int = 0,
    bc_tol: float | None = None,
    p=None,
    S=None,
    time_limit: float | None = None,
    **options,
) -> BVPSolution:
    """Solve ``bvp`` from the guess ``(t, y)`` by ``method`` (the methods' common contract).

    ``p`` and ``S`` as in :func:`solve_bvp` (``bvp.fun``, ``bvp.bc`` and their Jacobians then
    take ``p``); the other arguments as in :func:`flexbvp.solvers.collocation.solve` and
    :func:`flexbvp.solvers.shooting.solve`. With ``p``, the found parameters are
    ``extra["p"]``; with ``method="auto"`` ``extra["start"]`` says where shooting started.
    """
    check_options(method, options)
    if time_limit is not None and not float(time_limit) > 0:
        raise ValueError(f"`time_limit` must be > 0 seconds or None, but is {time_limit}.")
    started = time.perf_counter()
    shared = {"tol": tol, "max_nodes": max_nodes, "verbose": verbose}
    if method == "collocation6":
        return lobatto.solve(
            bvp, t, y, bc_tol=bc_tol, p=p, S=S, time_limit=time_limit, **shared, **options
        )
    if method in ("collocation", "auto"):
        memory_limit = options.pop("memory_limit", None)
        result = collocation.solve(
            bvp,
            t,
            y,
            bc_tol=bc_tol,
            p=p,
            S=S,
            time_limit=time_limit,
            memory_limit=memory_limit,
            **shared,
        )
        if method == "collocation" or result.success:
            return result
        return _shooting_after(bvp, t, y, result, p, S, started, time_limit, shared, options)
    return _shoot(bvp, t, y, p, S, time_limit, shared, options)


#: Shooting's status when an allocation failed (its own codes are 0-5): a failed solve that
#: returns the guess, as collocation's status 5 is.
SHOOTING_OUT_OF_MEMORY = 6


def _shoot(bvp, t, y, p, S, time_limit, shared, options) -> BVPSolution:
    """Shooting, with ``p`` and ``S`` posed as the module docstring says; running out of
    memory is a failed solve (:data:`SHOOTING_OUT_OF_MEMORY`), not an exception."""
    started = time.perf_counter()
    try:
        return _shoot_posed(bvp, t, y, p, S, time_limit, shared, options)
    except MemoryError:
        # multiple shooting's memory is not predicted (its arcs' Jacobians are n x n each, its
        # linear algebra dense or sparse by size), but an allocation that fails is a step
        # that failed, for the continuation and the search to handle, not an internal error
        limit = memory.budget().describe(int(bvp.n))
        return guess_result(
            t,
            y,
            "shooting",
            SHOOTING_OUT_OF_MEMORY,
            f"out of memory: an allocation of multiple shooting failed within the {limit}",
            time.perf_counter() - started,
        )


def _shoot_posed(bvp, t, y, p, S, time_limit, shared, options) -> BVPSolution:
    """Shooting, with ``p`` and ``S`` posed as the module docstring says."""
    from . import shooting  # here: collocation's solves, the default, never load it

    if p is None and S is None:
        return shooting.solve(bvp, t, y, time_limit=time_limit, **shared, **options)
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    k = 0 if p is None else np.size(p)
    augmented = _augmented(bvp, y.shape[0], k, S)
    z = y if k == 0 else np.vstack([y, np.repeat(np.ravel(p)[:, None], t.size, axis=1)])
    result = shooting.solve(augmented, t, z, time_limit=time_limit, **shared, **options)
    return _split(result, bvp.n, k)


def _augmented(bvp: BVP, n: int, k: int, S) -> BVP:
    """The problem in ``z = [y; p]`` with ``p' = 0``, and the singular term in ``fun``."""
    a = float(bvp.a)
    zone = SINGULAR_ZONE * (float(bvp.b) - a)
    with_p = k > 0
    if S is not None:
        S = np.asarray(S, dtype=float)
        if S.shape != (n, n):
            raise ValueError(f"`S` is expected to have shape {(n, n)}, but has shape {S.shape}.")
        D = np.linalg.pinv(np.eye(n) - S)

    def split(z):
        return z[:n], z[n:]

    def grouped(call, x, y, q):
        """``call(x, y, p)`` per distinct ``p`` column: the arcs of a shooting iterate carry
        their own copy of ``p`` (equal only at convergence), while ``fun(x, y, p)`` takes one
        ``p``, as in SciPy."""
        values, which = np.unique(q, axis=1, return_inverse=True)
        which = np.ravel(which)
        parts = [
            call(x[which == j], y[:, which == j], values[:, j]) for j in range(values.shape[1])
        ]
        return parts, which

    def fun(x, z):
        y, q = split(z)
        if with_p:
            parts, which = grouped(lambda *args: np.asarray(bvp.fun(*args), float), x, y, q)
            f = np.empty((n, np.size(x)))
            for j, part in enumerate(parts):
                f[:, which == j] = part
        else:
            f = np.asarray(bvp.fun(x, y), dtype=float)
        if S is not None:
            f = _singular(f, S, D, x, y, a, zone)
        return np.vstack([f, np.zeros((k, np.size(x)))]) if with_p else f

    fun_jac = None
    if bvp.fun_jac is not None:

        def fun_jac(x, z):
            y, q = split(z)
            m = np.size(x)
            if with_p:
                parts, which = grouped(bvp.fun_jac, x, y, q)
                df_dy, df_dp = np.empty((n, n, m)), np.empty((n, k, m))
                for j, (dy, dp) in enumerate(parts):
                    df_dy[:, :, which == j] = dy
                    df_dp[:, :, which == j] = dp
            else:
                df_dy, df_dp = np.asarray(bvp.fun_jac(x, y), dtype=float), np.zeros((n, 0, m))
            if S is not None:
                df_dy, df_dp = _singular_jacobian(df_dy, df_dp, S, D, x - a, zone)
            jac = np.zeros((n + k, n + k, m))
            jac[:n, :n] = df_dy
            jac[:n, n:] = df_dp
            return jac

    def bc(za, zb):
        (ya, qa), (yb, _) = split(za), split(zb)
        return np.asarray(bvp.bc(ya, yb, qa) if with_p else bvp.bc(ya, yb), dtype=float)

    bc_jac = None
    if bvp.bc_jac is not None:

        def bc_jac(za, zb):
            (ya, qa), (yb, _) = split(za), split(zb)
            if not with_p:
                return bvp.bc_jac(ya, yb)
            dya, dyb, dp = (np.asarray(d, dtype=float) for d in bvp.bc_jac(ya, yb, qa))
            # bc depends on p through its value at a only: at b the p-columns are zero
            return np.hstack([dya, dp]), np.hstack([dyb, np.zeros((n + k, k))])

    return BVP(fun, bc, bvp.a, bvp.b, n + k, fun_jac=fun_jac, bc_jac=bc_jac)


#: Within this fraction of the interval from ``a`` the singular right-hand side is taken at its
#: limit ``D f``: an integrator's first stage can land at ``x - a = 1e-307``, where
#: ``S y / (x - a)`` overflows for any ``y`` not exactly on the solution.
SINGULAR_ZONE = float(np.sqrt(np.finfo(float).eps))


def _singular(f, S, D, x, y, a, zone=0.0):
    """``f + S y / (x - a)`` for ``x > a + zone``, ``D f`` nearer ``a`` (``D = (I - S)^+``)."""
    near = np.asarray(x, dtype=float) - a
    inside = near > zone
    return np.where(inside, f + (S @ y) / np.where(inside, near, 1.0), D @ f)


def _singular_jacobian(df_dy, df_dp, S, D, near, zone):
    """The derivatives of :func:`_singular`'s right-hand side, ``near = x - a``."""
    inside = near > zone
    df_dy = np.where(
        inside,
        df_dy + S[:, :, None] / np.where(inside, near, 1.0),
        np.einsum("ij,jkm->ikm", D, df_dy),
    )
    return df_dy, np.where(inside, df_dp, np.einsum("ij,jkm->ikm", D, df_dp))


def _split(result: BVPSolution, n: int, k: int) -> BVPSolution:
    """The augmented shooting result back in ``y``, with ``p`` in ``extra["p"]``."""
    if k == 0:
        result.extra["p"] = None
        return result
    full = result.sol
    result.extra["p"] = np.asarray(result.y[n:, 0], dtype=float).copy()
    result.y = result.y[:n]
    result.sol = lambda x: np.asarray(full(x))[:n]
    return result


def _shooting_after(bvp, t, y, failed, p, S, started, time_limit, shared, options):
    """``method="auto"`` after a failed collocation: shooting from the better start, then from
    the other. Collocation's iterate is a start only when its residuals are finite (a diverged
    iterate sends shooting's integrations where they crawl), and with a time limit the first
    start gets at most half of what is left, so that the second is tried too."""
    starts = [("guess", np.asarray(t, dtype=float), np.asarray(y, dtype=float), p)]
    usable = np.all(np.isfinite(failed.y)) and np.isfinite(failed.max_residual)
    if failed.y.shape[1] >= 2 and usable:
        q = p if failed.extra.get("p") is None else failed.extra["p"]
        starts.append(("collocation iterate", failed.t, failed.y, q))
    starts.sort(key=lambda start: _discrete_residual(bvp, start[1], start[2], start[3], S))
    best = None
    for k, (name, t_start, y_start, q) in enumerate(starts):
        left = None if time_limit is None else time_limit - (time.perf_counter() - started)
        if left is not None and left <= 0:
            break
        if left is not None and k < len(starts) - 1:
            left /= 2.0
        shot = _shoot(bvp, t_start, y_start, q, S, left, shared, options)
        shot.extra["start"] = name
        shot.extra["collocation_message"] = failed.message
        if best is None or shot.success or _worse(best, shot):
            best = shot
        if shot.success:
            break
    return failed if best is None else best


def _worse(one: BVPSolution, other: BVPSolution) -> bool:
    return not np.isfinite(one.max_residual) or one.max_residual > other.max_residual


def _discrete_residual(bvp, t, y, p, S) -> float:
    """How far ``(t, y)`` is from solving the problem: the largest trapezoidal defect
    ``|y_{i+1} - y_i - h (f_i + f_{i+1}) / 2|`` relative to ``1 + |y|``, and the largest
    boundary residual (infinite when either is not finite)."""
    q = () if p is None else (np.asarray(p, dtype=float),)
    with np.errstate(all="ignore"):
        try:
            f = np.asarray(bvp.fun(t, y, *q), dtype=float)
            if S is not None:
                n = y.shape[0]
                S_ = np.asarray(S, dtype=float)
                f = _singular(f, S_, np.linalg.pinv(np.eye(n) - S_), t, y, float(bvp.a))
            g = np.asarray(bvp.bc(y[:, 0], y[:, -1], *q), dtype=float)
        except (ValueError, FloatingPointError, ArithmeticError):
            return float("inf")
        h = np.diff(t)
        defect = np.diff(y, axis=1) - 0.5 * h * (f[:, 1:] + f[:, :-1])
        value = max(
            float(np.max(np.abs(defect) / (1.0 + np.abs(y[:, 1:])))), float(np.max(np.abs(g)))
        )
    return value if np.isfinite(value) else float("inf")


def solve_bvp(
    fun,
    bc,
    x,
    y,
    p=None,
    S=None,
    fun_jac=None,
    bc_jac=None,
    tol=1e-3,
    max_nodes=1000,
    verbose=0,
    bc_tol=None,
    *,
    method="collocation",
    time_limit=None,
    **options,
) -> BVPResult:
    """Solve a boundary value problem, with ``scipy.integrate.solve_bvp``'s interface.

    Every positional argument and keyword up to ``bc_tol`` means what it means for
    ``scipy.integrate.solve_bvp`` (shapes, the optional ``p`` argument of the callbacks, the
    Jacobians' return values, defaults); docs/solver.md, "The library interface", says what
    ``tol``, ``max_nodes`` and ``bc_tol`` become for shooting.

    Parameters
    ----------
    method : {"collocation", "shooting", "auto"}
        Collocation is SciPy's own solver (4th-order Lobatto IIIA with residual control);
        shooting is flexbvp's multiple shooting; "auto" runs collocation, and shooting when
        collocation fails (module docstring).
    time_limit : float or None
        Seconds the solve may take. Shooting checks it at every evaluation of its right-hand
        side and returns its best iterate; collocation at every call of ``fun`` and returns the
        guess (SciPy keeps no iterate).
    **options
        Method-specific: for "shooting" (and "auto") ``arcs``, ``ivp_method``,
        ``max_iterations``, ``dense_unknowns`` and ``refinements``
        (:func:`flexbvp.solvers.shooting.solve`); for "collocation" (and "auto")
        ``memory_limit``, the bytes its meshes' Newton solves may use
        (:func:`flexbvp.solvers.collocation.solve`). Any other name is refused with a
        ``ValueError`` naming it.

    Returns
    -------
    BVPResult
        SciPy's fields: ``sol`` (callable, ``sol(x) -> (n, len(x))``), ``p`` (None without
        unknown parameters), ``x`` (collocation: the final mesh; shooting: its output grid),
        ``y``, ``yp`` (``fun`` at ``x``, the singular term included), ``rms_residuals``
        (collocation: SciPy's per-interval rms relative residuals; shooting: the largest
        scaled continuity defect of each arc, the last arc's entry being the boundary
        conditions), ``niter``, ``status`` (the method's code, see its ``solve``),
        ``message``, ``success``. Added: ``method``, ``start``, ``error_estimate``
        (shooting: the largest Newton correction at the answer relative to ``1 + |y|``,
        ``max |J^-1 r| / (1 + |x|)``, which bounds the relative error to first order;
        collocation: the largest rms relative residual, a bound on the defect only, since SciPy
        estimates no error), ``nfev``, ``njev``, ``time_s``, ``solution``.

    Raises
    ------
    ValueError
        For malformed input or options, with one line naming the argument. Never for
        non-convergence: that is ``success = False`` with the best iterate.
    """
    x = np.asarray(x, dtype=float)
    if x.ndim != 1 or x.size < 2:
        raise ValueError(
            f"`x` must be 1-dimensional with at least 2 nodes, but has shape {x.shape}."
        )
    y = np.asarray(y, dtype=float)
    if y.ndim != 2:
        raise ValueError(f"`y` must be 2-dimensional, but has shape {y.shape}.")
    bvp = BVP(fun, bc, float(x[0]), float(x[-1]), int(y.shape[0]), fun_jac=fun_jac, bc_jac=bc_jac)
    solution = solve_problem(
        bvp,
        x,
        y,
        method=method,
        tol=tol,
        max_nodes=max_nodes,
        verbose=verbose,
        bc_tol=bc_tol,
        p=p,
        S=S,
        time_limit=time_limit,
        **options,
    )
    return _result(solution, fun, S, float(x[0]))


def _result(solution: BVPSolution, fun, S, a: float) -> BVPResult:
    extra = solution.extra
    q = extra.get("p")
    if solution.method in ("collocation", "collocation6") and "rms_residuals" in extra:
        yp, residuals = extra["yp"], extra["rms_residuals"]
        estimate = float(np.max(residuals))
    else:
        args = () if q is None else (q,)
        with np.errstate(all="ignore"):
            yp = np.asarray(fun(solution.t, solution.y, *args), dtype=float)
            if S is not None:
                S_ = np.asarray(S, dtype=float)
                D = np.linalg.pinv(np.eye(S_.shape[0]) - S_)
                yp = _singular(yp, S_, D, solution.t, solution.y, a)
        residuals = extra.get("arc_residuals", np.full(max(solution.t.size - 1, 1), np.nan))
        estimate = float(extra.get("error_estimate", np.nan))
    return BVPResult(
        sol=solution.sol,
        p=q,
        x=solution.t,
        y=solution.y,
        yp=yp,
        rms_residuals=residuals,
        niter=solution.niter,
        status=solution.status,
        message=solution.message,
        success=solution.success,
        method=solution.method,
        start=extra.get("start"),
        error_estimate=estimate,
        nfev=solution.nfev,
        njev=solution.njev,
        time_s=solution.time_s,
        solution=solution,
    )
