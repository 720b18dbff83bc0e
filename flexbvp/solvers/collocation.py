"""Collocation: ``scipy.integrate.solve_bvp`` behind the ``flexbvp.solvers`` contract.

``solve_bvp`` is a 4th-order Lobatto IIIA collocation with residual control (Kierzenka and
Shampine). Its acceptance test on each mesh interval is the rms of the *relative* residual
``r / (1 + |f|)``; for a component whose magnitude is far below 1 (the arm's costates can be
~1e-6 while the joint angles are O(1)) that test is effectively absolute and lets the component be
wrong by 100 %. :func:`solve` therefore solves for ``yhat = y / scale`` when ``bvp.scale`` is set,
so every component is held to the same relative accuracy, and maps everything back.

Scaled problem, with ``s = bvp.scale`` and ``S = diag(s)``::

    yhat' = fun(t, S yhat) / s                      fun_hat
    d fun_hat / d yhat = S^-1 fun_jac(t, S yhat) S   jac_hat
    bc_hat(yhat_a, yhat_b) = bc(S yhat_a, S yhat_b) / r

Boundary-condition rows are divided by ``r``, one number per row: the largest ``s_j`` over the
components ``j`` that the row depends on (its non-zero pattern in ``[dbc/dya, dbc/dyb]`` at the
first guess). A row that is the condition on one component (``x_i(a) = x0_i``, ``lambda_i(b) = 0``:
every row of an optimal-control problem) is thereby expressed in that component's units, so
``bc_tol`` means the same relative accuracy as ``tol`` does for the differential equations. A row
mixing components is measured in the units of its largest one, and a row that depends on nothing
(not a well-posed problem anyway) is left unscaled. Without ``bvp.scale`` nothing is rescaled.
"""

from __future__ import annotations

import re
import time

import numpy as np
from scipy.integrate import solve_bvp
from scipy.interpolate import PPoly

from . import memory, work_status
from .base import BVP, BVPSolution, NonFiniteGuess, guess_result

_EPS = np.finfo(float).eps

# solve_bvp silently raises a `tol` below this to this value (with a warning); refuse instead.
_MIN_TOL = 100 * _EPS

# solve_bvp's own codes are 0-3; this one is ours.
_STATUS_NONFINITE = 4


def solve(
    bvp: BVP,
    t,
    y,
    *,
    tol: float = 1e-6,
    max_nodes: int = 100000,
    verbose: int = 0,
    bc_tol: float | None = None,
    p=None,
    S=None,
    time_limit: float | None = None,
    memory_limit: int | None = None,
) -> BVPSolution:
    """Solve ``bvp`` by collocation from the guess ``(t, y)``.

    Parameters
    ----------
    bvp : BVP
        The problem. ``bvp.scale`` (shape ``(n,)``, all > 0), when set, is the typical magnitude
        of each component; see the module docstring for what is scaled and how.
    t : array_like, shape (m,)
        Initial mesh, strictly increasing, from ``bvp.a`` to ``bvp.b`` (end points may differ from
        them by rounding, ``1e-12 (b - a)``; they are then set to ``a`` and ``b`` exactly).
    y : array_like, shape (n, m)
        Initial guess at the mesh nodes.
    tol : float
        Tolerance on the rms relative residual of every mesh interval (``solve_bvp``'s ``tol``),
        in the scaled variables when ``bvp.scale`` is set.
    max_nodes : int
        The node budget; exceeding it ends the solve with ``status = 1``.
    verbose : {0, 1, 2}
        Passed to ``solve_bvp``.
    bc_tol : float or None
        Tolerance on the (scaled) boundary residuals; ``None`` means ``tol``.
    p : array_like, shape (k,), optional
        Initial values of unknown parameters, as in ``scipy.integrate.solve_bvp``: then
        ``bvp.fun(t, y, p)``, ``bvp.bc(ya, yb, p)`` (``n + k`` rows) and the Jacobians take
        ``p`` and return its derivatives too (``df_dp``, ``dbc_dp``). Not with ``bvp.scale``.
    S : array_like, shape (n, n), optional
        The singular term ``S y / (t - a)``, as in ``scipy.integrate.solve_bvp``. Not with
        ``bvp.scale``.
    time_limit : float or None
        Seconds the solve may take; checked at every call of ``fun``. When they run out the
        solve ends with ``status = 6`` and the guess (``solve_bvp`` keeps no iterate to return).
    memory_limit : int or None
        Bytes the solve may use (None: :func:`flexbvp.solvers.memory.default_limit`); never
        more than the address-space limit leaves (:func:`~flexbvp.solvers.memory.budget`).
        ``solve_bvp``'s meshes are held to the most nodes whose Newton solve
        :func:`~flexbvp.solvers.memory.newton_peak_bytes` predicts within it: a solve that would
        need a larger one ends with ``status = 7`` and the message names the limit and the mesh,
        before that Newton solve starts (a first mesh already too large: before anything runs).

    Returns
    -------
    BVPSolution
        ``status`` is ``solve_bvp``'s: 0 converged, 1 node budget exceeded, 2 singular collocation
        Jacobian, 3 boundary conditions not met in 10 iterations; ours: 4 a non-finite last
        iterate, 5 out of memory (an allocation failed all the same), 6 ``time_limit`` reached
        (5 and 6 return the guess), 7 the memory limit would be exceeded (the last iterate, or
        the guess when its mesh is already too large).
        ``niter`` is ``solve_bvp``'s iteration count (one Newton solve per mesh).
        ``max_residual`` is the largest of
        ``solve_bvp``'s per-interval rms relative residuals, in the scaled variables (NaN when
        the iterate is not finite).
        ``sol`` is ``solve_bvp``'s cubic :class:`~scipy.interpolate.PPoly` in the original
        variables (scale applied to its coefficients). ``nfev`` and ``njev`` count the points
        at which ``fun`` (its finite differences included) and ``fun_jac`` were evaluated; a
        repeated call that :class:`_Repeats` answers is not. ``extra`` holds ``yp`` (shape
        ``(n, m)``,
        ``fun`` at the nodes), ``rms_residuals`` (shape ``(m - 1,)``), ``scale`` and
        ``bc_row_scale`` (both shape ``(n,)``, ones when unscaled), and ``p`` (the found
        parameters, or None).

    Raises
    ------
    ValueError
        For inconsistent input, or callbacks that return the wrong shape or non-finite values at
        the first guess (then :class:`~flexbvp.solvers.base.NonFiniteGuess`). Never for
        non-convergence: that is ``success = False``, with the last iterate.
    """
    t_start = time.perf_counter()
    n = _check_problem(bvp)
    t, y = _check_guess(bvp, n, t, y)
    tol, bc_tol, max_nodes = _check_options(tol, bc_tol, max_nodes, verbose, t.size)
    special = p is not None or S is not None
    if special and bvp.scale is not None:
        raise ValueError("`p` and `S` cannot be combined with `bvp.scale`.")
    # solve_bvp checks the shapes itself when p or S is given, with its own messages;
    # otherwise fun and fun_jac are checked at their first calls, which are at the guess
    check = not special
    if check:
        _check_boundary_callbacks(bvp, n, y)
    params = () if p is None else (np.asarray(p, dtype=float),)
    deadline = None if time_limit is None else t_start + float(time_limit)

    budget = memory.budget(None if memory_limit is None else int(memory_limit))
    k = 0 if p is None else int(np.size(p))
    most = budget.largest_mesh(n, k)
    memory_nodes = max_nodes if most is None else most
    if t.size > memory_nodes:
        return guess_result(
            t,
            y,
            "collocation",
            _STATUS_MEMORY_LIMIT,
            _memory_message(budget, memory_nodes, t.size, n, k),
            time.perf_counter() - t_start,
        )
    mesh_cap = min(max_nodes, memory_nodes)

    s = np.ones(n) if bvp.scale is None else _check_scale(bvp.scale, n)
    r = np.ones(n) if bvp.scale is None else _bc_row_scale(bvp, s, y[:, 0], y[:, -1])

    counts = {"nfev": 0, "njev": 0, "mesh": 0}
    s_col = s[:, None]
    unchecked = {"fun": check, "fun_jac": check}

    # With p the callbacks take it as a third argument; without, as SciPy calls them. The
    # scale is 1 whenever p is given, so only the unscaled path has to carry p through.
    def evaluate_fun(x, yh, *q):
        if deadline is not None and time.perf_counter() > deadline:
            raise _TimeUp
        counts["nfev"] += x.size
        f = bvp.fun(x, s_col * yh, *q)
        if unchecked["fun"]:
            _check_fun(np.asarray(f), n, x)
            unchecked["fun"] = False
        return f / s_col

    fun_hat = _Repeats(evaluate_fun)

    def bc_hat(ya, yb, *q):
        return bvp.bc(s * ya, s * yb, *q) / (1.0 if q else r)

    fun_jac_hat = None
    if bvp.fun_jac is not None:
        # d(fun_i / s_i) / d(yhat_j) = J_ij s_j / s_i
        jac_factor = (s[None, :] / s[:, None])[:, :, None]

        def fun_jac_hat(x, yh, *q):
            counts["njev"] += x.size
            # solve_bvp takes the Jacobian at the mesh's nodes and at its midpoints, and only
            # adds nodes: the largest count so far is the mesh it is on
            if x.size > counts["mesh"]:
                counts["mesh"] = x.size
                work_status.note(f"collocation on a mesh of {x.size} nodes")
            if q:
                return bvp.fun_jac(x, yh, *q)
            jac = bvp.fun_jac(x, s_col * yh)
            if unchecked["fun_jac"]:
                _check_fun_jac(np.asarray(jac), n, x)
                unchecked["fun_jac"] = False
            return jac * jac_factor

    bc_jac_hat = None
    if bvp.bc_jac is not None:
        bc_factor = s[None, :] / r[:, None]

        def bc_jac_hat(ya, yb, *q):
            if q:
                return bvp.bc_jac(ya, yb, *q)
            dya, dyb = bvp.bc_jac(s * ya, s * yb)
            return np.asarray(dya) * bc_factor, np.asarray(dyb) * bc_factor

    # Newton iterates of a problem that does not converge from this guess can grow until they
    # overflow; that is non-convergence, reported through `success`, not a stream of
    # RuntimeWarnings (and not an exception where warnings are errors). The boundary
    # conditions were checked at the guess above, fun and fun_jac are at their first calls.
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        try:
            with work_status.noting():
                res = solve_bvp(
                    fun_hat,
                    bc_hat,
                    t,
                    y / s_col,
                    p=params[0] if params else None,
                    S=S,
                    fun_jac=fun_jac_hat,
                    bc_jac=bc_jac_hat,
                    tol=tol,
                    max_nodes=mesh_cap,
                    verbose=verbose,
                    bc_tol=bc_tol,
                )
        except MemoryError:
            # the prediction is conservative, but the machine's other processes take memory
            # too: an allocation that fails all the same is non-convergence with this memory,
            # reported, not a crash
            return _out_of_memory(t, y, budget.describe(n, k), time.perf_counter() - t_start)
        except RuntimeError as error:
            # SuperLU reports a failed allocation in its triangular solves (outside the
            # factorisation, whose failures SciPy turns into MemoryError or "singular") as a
            # RuntimeError "Malloc fails for ..."; any other RuntimeError is not ours to hide
            if not _SUPERLU_OUT_OF_MEMORY.search(str(error)):
                raise
            return _out_of_memory(t, y, budget.describe(n, k), time.perf_counter() - t_start)
        except _TimeUp:
            return guess_result(
                t,
                y,
                "collocation",
                _STATUS_TIME_LIMIT,
                f"time limit of {float(time_limit):g} s reached; the guess is returned",
                time.perf_counter() - t_start,
            )
    success, status, message = bool(res.success), int(res.status), res.message
    if status == 1 and mesh_cap < max_nodes:
        # solve_bvp stopped before a mesh over mesh_cap: the memory limit's, not max_nodes'
        status = _STATUS_MEMORY_LIMIT
        message = _memory_message(budget, memory_nodes, None, n, k)
    finite = bool(np.all(np.isfinite(res.y)) and np.all(np.isfinite(res.rms_residuals)))
    if not finite:
        # solve_bvp cannot report success on a non-finite iterate (its tests are then False),
        # but say why the last iterate is useless.
        success = False
        status = status if status != 0 else _STATUS_NONFINITE
        message = f"{message} The last iterate has non-finite values."

    ppoly = res.sol
    # PPoly stores its coefficients as (4, m - 1, n) whatever its `axis`: the last axis is the
    # component, so scaling the coefficients scales the interpolant exactly.
    sol = PPoly.construct_fast(ppoly.c * s, ppoly.x, ppoly.extrapolate, ppoly.axis)
    return BVPSolution(
        success=success,
        status=status,
        message=message,
        t=res.x,
        y=res.y * s_col,
        sol=sol,
        method="collocation",
        niter=int(res.niter),
        nodes=int(res.x.size),
        max_residual=float(np.max(res.rms_residuals)),
        nfev=counts["nfev"],
        njev=counts["njev"],
        time_s=time.perf_counter() - t_start,
        extra={
            "yp": res.yp * s_col,
            "rms_residuals": res.rms_residuals,
            "scale": s,
            "bc_row_scale": r,
            "p": None if res.p is None else np.asarray(res.p, dtype=float),
        },
    )


_STATUS_OUT_OF_MEMORY = 5
_STATUS_TIME_LIMIT = 6
_STATUS_MEMORY_LIMIT = 7

# SuperLU's messages for a failed allocation ("Malloc fails for work in dgstrs().", "Not
# enough memory ...").
_SUPERLU_OUT_OF_MEMORY = re.compile(r"malloc fail|not enough memory|out of memory", re.I)


class _TimeUp(Exception):
    """Raised from inside ``fun`` to end ``solve_bvp`` when the time limit has passed."""


def _out_of_memory(t, y, limit, elapsed):
    """A failed result holding the guess, for a solve whose allocation failed all the same."""
    return guess_result(
        t,
        y,
        "collocation",
        _STATUS_OUT_OF_MEMORY,
        f"out of memory: an allocation of the collocation solve failed within the {limit} (the "
        "machine's other processes use memory too); lower solver.memory_limit or loosen tol",
        elapsed,
    )


def _memory_message(budget, memory_nodes, nodes, n, k):
    """Why a solve was refused before a Newton solve that would exceed the memory limit;
    ``nodes``: the first mesh's, when it is the one refused (None: a refined mesh)."""
    if nodes is not None:
        predicted = memory.format_bytes(budget.predicted(nodes, n, k))
        what = f"the first mesh has {nodes} nodes (a Newton solve on it needs about {predicted})"
    else:
        what = "the residuals ask for a finer mesh than that"
    return (
        f"{budget.describe(n, k)} reached: it allows Newton solves on at most {memory_nodes} "
        f"nodes of {n + k} components, and {what}; {budget.remedy(n, k)}"
    )


def _check_problem(bvp):
    for name in ("fun", "bc"):
        if not callable(getattr(bvp, name, None)):
            raise ValueError(f"`bvp.{name}` must be callable.")
    n = bvp.n
    if isinstance(n, bool) or not isinstance(n, int | np.integer) or n < 1:
        raise ValueError(f"`bvp.n` must be a positive integer, got {n!r}.")
    a, b = float(bvp.a), float(bvp.b)
    if not (np.isfinite(a) and np.isfinite(b) and a < b):
        raise ValueError(f"`bvp.a` < `bvp.b` must hold with both finite, got a = {a}, b = {b}.")
    return int(n)


def _check_guess(bvp, n, t, y):
    t = np.asarray(t, dtype=float)
    if t.ndim != 1:
        raise ValueError(f"`t` must be 1 dimensional, but has shape {t.shape}.")
    if t.size < 2:
        raise ValueError(f"`t` must have at least 2 nodes, but has {t.size}.")
    if not np.all(np.isfinite(t)):
        raise ValueError("`t` must be finite.")
    if np.any(np.diff(t) <= 0):
        raise ValueError("`t` must be strictly increasing.")
    a, b = float(bvp.a), float(bvp.b)
    slack = 1e-12 * (b - a)
    if abs(t[0] - a) > slack or abs(t[-1] - b) > slack:
        raise ValueError(f"`t` must span [bvp.a, bvp.b] = [{a}, {b}], but spans [{t[0]}, {t[-1]}].")
    t = t.copy()
    t[0], t[-1] = a, b

    if np.iscomplexobj(y):
        raise ValueError("`y` must be real; complex values are not supported.")
    y = np.asarray(y, dtype=float)
    if y.ndim != 2:
        raise ValueError(f"`y` must be 2 dimensional, but has shape {y.shape}.")
    if y.shape[0] != n:
        raise ValueError(f"`y` is expected to have {n} rows, but actually has {y.shape[0]}.")
    if y.shape[1] != t.size:
        raise ValueError(
            f"`y` is expected to have {t.size} columns, but actually has {y.shape[1]}."
        )
    if not np.all(np.isfinite(y)):
        raise ValueError("`y` must be finite.")
    return t, y


def _check_options(tol, bc_tol, max_nodes, verbose, m):
    tol = float(tol)
    if not tol >= _MIN_TOL:
        raise ValueError(f"`tol` must be at least {_MIN_TOL:.2e}, got {tol}.")
    if bc_tol is not None:
        bc_tol = float(bc_tol)
        if not bc_tol > 0:
            raise ValueError(f"`bc_tol` must be > 0, got {bc_tol}.")
    if isinstance(max_nodes, bool) or not isinstance(max_nodes, int | np.integer):
        raise ValueError(f"`max_nodes` must be an integer, got {max_nodes!r}.")
    if max_nodes < m:
        raise ValueError(
            f"`max_nodes` ({max_nodes}) is smaller than the number of nodes in `t` ({m})."
        )
    if verbose not in (0, 1, 2):
        raise ValueError(f"`verbose` must be 0, 1 or 2, got {verbose!r}.")
    return tol, bc_tol, int(max_nodes)


def _check_scale(scale, n):
    s = np.asarray(scale, dtype=float)
    if s.shape != (n,):
        raise ValueError(f"`bvp.scale` is expected to have shape ({n},), but has shape {s.shape}.")
    if not np.all(np.isfinite(s) & (s > 0)):
        raise ValueError(f"`bvp.scale` must be finite and > 0, got {s}.")
    return s


def _first_nonfinite(values, t):
    """Describe where ``values`` (shape (n, m) or (n, n, m)) first is not finite."""
    bad = np.argwhere(~np.isfinite(values))[0]
    where = ", ".join(str(i) for i in bad[:-1])
    return f"entry [{where}] at t = {t[bad[-1]]:.6g}"


class _Repeats:
    """``fun(x, y)``, answered from its last two calls when called again with the same
    arguments (equal values): ``solve_bvp`` evaluates ``fun`` at the guess's nodes before its
    Newton iteration does so again, and at the solution's nodes and midpoints after the
    iteration's last trial point was evaluated there; each repeat is as dear as a Newton
    iteration's residual. The values are the same: ``fun`` is a function of its arguments."""

    def __init__(self, fun) -> None:
        self._fun = fun
        self._last: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []

    def __call__(self, x, y, *q):
        if q:  # with parameters: not remembered (p changes with every iterate)
            return self._fun(x, y, *q)
        for known_x, known_y, value in self._last:
            if np.array_equal(x, known_x) and np.array_equal(y, known_y):
                return value.copy()
        value = self._fun(x, y)
        # copies: solve_bvp may change its arrays in place afterwards
        self._last = [(np.array(x), np.array(y), np.array(value)), *self._last[:1]]
        return value


def _check_fun(f, n, t):
    """``fun``'s value ``f`` at its first call, on the guess's nodes ``t``."""
    if f.shape != (n, t.size):
        raise ValueError(f"fun returned shape {f.shape}, expected {(n, t.size)}")
    if not np.all(np.isfinite(f)):
        raise NonFiniteGuess(
            f"fun returned non-finite values at the guess: {_first_nonfinite(f, t)}"
        )


def _check_fun_jac(jac, n, t):
    """``fun_jac``'s value at its first call, on the guess's nodes ``t``."""
    if jac.shape != (n, n, t.size):
        raise ValueError(f"fun_jac returned shape {jac.shape}, expected {(n, n, t.size)}")
    if not np.all(np.isfinite(jac)):
        raise NonFiniteGuess(
            f"fun_jac returned non-finite values at the guess: {_first_nonfinite(jac, t)}"
        )


def _check_callbacks(bvp, n, t, y):
    """Call every callback once on the guess and check shapes and finiteness."""
    _check_fun(np.asarray(bvp.fun(t, y)), n, t)
    if bvp.fun_jac is not None:
        _check_fun_jac(np.asarray(bvp.fun_jac(t, y)), n, t)
    _check_boundary_callbacks(bvp, n, y)


def _check_boundary_callbacks(bvp, n, y):
    """Call ``bc`` and ``bc_jac`` once on the guess and check shapes and finiteness."""
    g = np.asarray(bvp.bc(y[:, 0], y[:, -1]))
    if g.shape != (n,):
        raise ValueError(f"bc returned shape {g.shape}, expected {(n,)}")
    if not np.all(np.isfinite(g)):
        raise NonFiniteGuess(f"bc returned non-finite values at the guess: {g}")
    if bvp.bc_jac is not None:
        pair = bvp.bc_jac(y[:, 0], y[:, -1])
        if not (isinstance(pair, tuple | list) and len(pair) == 2):
            raise ValueError("bc_jac must return a pair (dbc_dya, dbc_dyb)")
        for name, d in zip(("dbc_dya", "dbc_dyb"), pair, strict=True):
            d = np.asarray(d)
            if d.shape != (n, n):
                raise ValueError(f"bc_jac returned {name} of shape {d.shape}, expected {(n, n)}")
            if not np.all(np.isfinite(d)):
                raise NonFiniteGuess(f"bc_jac returned non-finite {name} at the guess")


def _bc_row_scale(bvp, s, ya, yb):
    """One divisor per boundary-condition row: the largest scale among the components it uses.

    The dependence pattern comes from ``bc_jac`` at the guess, or, without it, from which rows
    change when one end value is perturbed (a row that does not depend on a component does not
    change at all, so the test is exact).
    """
    n = s.size
    if bvp.bc_jac is not None:
        dya, dyb = (np.asarray(d, dtype=float) for d in bvp.bc_jac(ya, yb))
        uses = (dya != 0) | (dyb != 0)
    else:
        g0 = np.asarray(bvp.bc(ya, yb), dtype=float)
        uses = np.zeros((n, n), dtype=bool)
        for j in range(n):
            e = np.zeros(n)
            e[j] = np.sqrt(_EPS) * max(1.0, abs(ya[j]), abs(yb[j]))
            uses[:, j] = (np.asarray(bvp.bc(ya + e, yb)) != g0) | (
                np.asarray(bvp.bc(ya, yb + e)) != g0
            )
    r = np.where(uses, s[None, :], 0.0).max(axis=1)
    return np.where(r > 0, r, 1.0)
