"""Sixth-order collocation: four-stage Lobatto IIIA with residual control (``collocation6``).

The method is the next member of the family ``scipy.integrate.solve_bvp`` belongs to. On each
mesh interval ``[t_i, t_i + h]`` the solution is a polynomial ``u`` of degree 4 that satisfies
``u' = f(t, u)`` at the four Lobatto points ``c = 0, (5 - sqrt 5)/10, (5 + sqrt 5)/10, 1``;
``solve_bvp``'s cubic is the three-point member (order 4). The values at the mesh nodes are of
order 6, the polynomial between them of order 5, and ``u`` is continuously differentiable.
In Runge-Kutta form, with stage values ``Y_0 = y_i``, ``Y_1``, ``Y_2``, ``Y_3 = y_{i+1}`` and
``F_k = f(t_i + c_k h, Y_k)``::

    Y_j = y_i + h sum_k A_jk F_k,   j = 1, 2, 3       (A: Lobatto IIIA, row 3 the weights b)

Unknowns are the node values ``y`` (``n`` per node), the two interior stages per interval and
the parameters ``p``. Newton's linear system is condensed interval by interval: the interior
stages' ``2n`` equations are solved for their ``2n`` unknowns in terms of the two node values
(one dense ``2n x 2n`` matrix per interval, inverted all at once by NumPy), which leaves per
interval one ``n x 2n`` block row in the node values, exactly the almost-block-diagonal system
of ``solve_bvp`` on the same number of nodes. With separated boundary conditions and no
parameters (the arms' fixed-time problems) that system, ordered as the conditions at ``a``, the
intervals, the conditions at ``b``, is a band matrix of ``n_a + n - 1`` sub- and
``2 n - 1 - n_a`` superdiagonals, factorised by LAPACK's banded LU
(:class:`~flexbvp.solvers.lobatto_equations.BandedLU`), whose memory is the band's and known in
advance; otherwise (with the boundary conditions' rows) by SuperLU, as ``solve_bvp`` does,
which first reserves address space for its factors by an estimate about ten times what it
uses. The alternative, the uncondensed system in ``3n`` unknowns per interval, would hand the
factorisation six times the non-zeros for the same mesh; condensed, it is as large as
``solve_bvp``'s on the same mesh, and the mesh is several times coarser.

Newton is damped by the affine-invariant test of ``solve_bvp`` (the step of the frozen
Jacobian at the trial point must shrink, Armijo-like), and the Jacobian is kept while full
steps are accepted. The exact Jacobian of the stage equations is the chain rule through
``fun_jac`` at the nodes and the interior stages (and ``df_dp``).

Residual control, as ``solve_bvp``'s: the residual ``r = u' - f(t, u)`` relative to
``1 + |f|``, components combined in the 2-norm, its rms over each interval by the six-point
Lobatto rule (``r`` vanishes at the rule's end points, so four evaluations of ``fun`` per
interval). ``r`` is ``O(h^4)``; an interval over ``tol`` is split into as many pieces as that
order predicts for ``tol / 2`` (two to five), and where pairs of neighbouring intervals are
both far below ``tol`` (predicted below ``tol / 5`` when merged) one node of the pair is removed.
A warm start's mesh (over :data:`_PRECOARSEN_NODES` nodes, as the continuation hands over
meshes made for the fourth-order method) is first thinned to what the same residual model
predicts from the guess's fifth derivative, never below a tenth of its nodes.

From a plain guess on a coarse mesh Newton may need many damped iterations, and a stiff
nonlinear problem (a shock) can have spurious discrete solutions on meshes far too coarse for
it, which refinement does not leave. Newton therefore runs while it makes progress and keeps
its best iterate; when it has not converged on two meshes in a row the solve ends (status 8)
rather than refining iterates that are no solution up to the node budget; and a solve that
fails from a cold guess (at most 200 nodes; node budget, singular Jacobian, boundary
conditions, non-finite iterate, no convergence) starts again from the fourth-order method's
solution from the same guess, when that one converges (``restart``).

The equations on one mesh (coefficients, residuals, the condensed system, the interpolant) are
:mod:`flexbvp.solvers.lobatto_equations`; splitting, merging and thinning the mesh,
:mod:`flexbvp.solvers.lobatto_mesh`; this module runs Newton and the residual control.

Scaling, ``bc_tol``, ``p``, the status codes, the memory limit and the time limit are those of
:mod:`flexbvp.solvers.collocation` (its docstring); ``S`` (a singular term) is not supported.
The memory of a Newton solve is predicted by :func:`newton_peak_bytes` (this method's arrays,
measured by ``benchmarks/bench_memory.py calibrate --method collocation6``) against the budget of
:func:`flexbvp.solvers.memory.budget`.
"""

from __future__ import annotations

import re
import time

import numpy as np
from scipy.interpolate import PPoly

from . import collocation, memory, work_status
from .base import BVP, BVPSolution, guess_result
from .collocation import (
    _bc_row_scale,
    _check_callbacks,
    _check_guess,
    _check_options,
    _check_problem,
    _check_scale,
)
from .lobatto_equations import A, C, Mesh, ScaledProblem, TimeUp, separated_ends
from .lobatto_mesh import merged, refined, thinned

__all__ = ["A", "C", "METHOD", "newton_address_space_bytes", "newton_peak_bytes", "solve"]

METHOD = "collocation6"

# ---- the solve's constants -----------------------------------------------------------------

_STATUS_SINGULAR = 2
_STATUS_BC = 3
_STATUS_NONFINITE = 4
_STATUS_OUT_OF_MEMORY = 5
_STATUS_TIME_LIMIT = 6
_STATUS_MEMORY_LIMIT = 7
_STATUS_NO_CONVERGENCE = 8
#: The failures after which the solve starts again from the fourth-order solution, from a
#: guess of at most this many nodes (a cold start). A warm start on a larger mesh is not
#: restarted: a continuation answers its failure with a shorter step, and the fourth-order
#: solve on such a mesh would cost the time and memory this method saves.
_RESTARTED = (1, _STATUS_SINGULAR, _STATUS_BC, _STATUS_NONFINITE, _STATUS_NO_CONVERGENCE)
_RESTART_MOST_NODES = 200

#: Newton iterations per mesh: at most this many, and no more once this many in a row have
#: not lowered the smallest defects. From a plain guess on a coarse mesh of a stiff nonlinear
#: problem Newton can need 12 to 27 damped iterations (T26 of the test set at eps = 0.01:
#: converged on every mesh of 6 to 400 nodes within 27), and a mesh refined from an iterate that
#: has not converged starts no nearer; warm starts converge in one to three.
_NEWTON_ITERATIONS = 30
_NEWTON_STALL = 10
#: The solve ends once Newton has not converged on this many meshes in a row. Refining an
#: iterate Newton could not converge triples the mesh (``refined``) without bringing Newton
#: nearer: from a guess far from any solution (the four-link arm's coasting motion at R = 1,
#: whose residuals stay at 1e2 to 1e3 on 101, 301 and 901 nodes) the meshes would grow to
#: the node budget, each with its full count of Newton iterations.
_UNCONVERGED_MESHES = 2
#: The affine-invariant line search's parameters (those of ``solve_bvp``: sufficient decrease
#: sigma, step factor tau, at most four trials).
_SIGMA = 0.2
_TAU = 0.5
_TRIALS = 4
#: Newton stops when every stage defect is below this fraction of ``h tol (1 + |F|)``: the
#: residual it leaves is then a few per cent of ``tol`` (``solve_bvp`` uses 2/3 * 0.05).
_NEWTON_FRACTION = 0.03
#: Meshes solved before giving up on the boundary conditions (``solve_bvp``: 10).
_BC_ITERATIONS = 10
#: Passes of merging after a converged mesh (flexbvp.solvers.lobatto_mesh.merged).
_MERGE_PASSES = 3
#: Warm starts with more nodes than this are first thinned (module docstring).
_PRECOARSEN_NODES = 400

# Memory of one Newton solve, per entry n^2 m, per component and node, and fixed: the
# Jacobians at three points per interval, the inverted 2n x 2n stage blocks and the condensed
# blocks, the condensed system and its factors. Measured by ``benchmarks/bench_memory.py
# --method collocation6`` (results/memory.md): resident memory above the process's, 225 to 272
# bytes per entry with SuperLU on the three-link arm at 1000 to 6000 nodes, and less with the
# banded factorisation; rounded up, so that the prediction errs towards refusing. Address
# space: with SuperLU 1600 to 1700 bytes per entry (its reservation for the factors, as for
# solve_bvp's system of the same structure); the banded factorisation reserves nothing beyond
# what it touches (200 to 220 bytes per entry in results/memory.md), so there the resident
# model bounds it.
_RESIDENT_PER_ENTRY = 280
_RESIDENT_PER_VALUE = 400
_RESIDENT_FIXED = 128 * 2**20
_ADDRESS_PER_ENTRY = 2000
_ADDRESS_FIXED = 48 * 2**20

_SUPERLU_OUT_OF_MEMORY = re.compile(r"malloc fail|not enough memory|out of memory", re.I)


def newton_peak_bytes(m: int, n: int, k: int = 0) -> int:
    """Predicted peak resident memory of one Newton solve on ``m`` nodes, in bytes."""
    w = n + k
    return int(_RESIDENT_FIXED + (_RESIDENT_PER_ENTRY * w * w + _RESIDENT_PER_VALUE * w) * m)


def newton_address_space_bytes(m: int, n: int, k: int = 0, banded: bool = False) -> int:
    """Predicted peak address space of the same solve, in bytes: SuperLU's reservation, or,
    ``banded`` (separated boundary conditions, no parameters), the resident prediction."""
    if banded:
        return newton_peak_bytes(m, n, k)
    w = n + k
    return int(_ADDRESS_FIXED + _ADDRESS_PER_ENTRY * w * w * m)


def _largest_mesh(
    budget: memory.MemoryBudget, n: int, k: int, banded: bool
) -> tuple[int | None, str]:
    """The most nodes whose Newton solve fits the budget, and the binding limit in words."""
    w = n + k
    fits = []
    per_node = _RESIDENT_PER_ENTRY * w * w + _RESIDENT_PER_VALUE * w
    if budget.resident is not None:
        most = max(0, int((budget.resident - _RESIDENT_FIXED) // per_node))
        fits.append(
            (most, f"memory limit of {memory.format_bytes(budget.resident)} (solver.memory_limit)")
        )
    if budget.address_space is not None:
        if banded:
            most = max(0, int((budget.address_space - _RESIDENT_FIXED) // per_node))
        else:
            most = max(
                0, int((budget.address_space - _ADDRESS_FIXED) // (_ADDRESS_PER_ENTRY * w * w))
            )
        fits.append(
            (
                most,
                f"memory limit of {memory.format_bytes(budget.address_space)} of "
                "address space (what ulimit -v leaves)",
            )
        )
    if not fits:
        return None, ""
    return min(fits)


# ---- the solve -----------------------------------------------------------------------------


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
    restart: bool = True,
) -> BVPSolution:
    """Solve ``bvp`` by sixth-order Lobatto IIIA collocation from the guess ``(t, y)``.

    The arguments, the result's fields and the status codes are those of
    :func:`flexbvp.solvers.collocation.solve` (1 node budget exceeded, 2 singular Jacobian,
    3 boundary conditions not met, 4 non-finite iterate, 5 out of memory, 6 time limit,
    7 memory limit), and 8: Newton did not converge on two meshes in a row
    (:data:`_UNCONVERGED_MESHES`); except: ``S`` is refused (``ValueError``); ``sol`` is the
    piecewise quartic (a :class:`~scipy.interpolate.PPoly`); a failed solve returns its last iterate
    (status 5 and 6 included, once one Newton step was taken); ``niter`` counts Newton
    iterations over all meshes; the memory limit uses this method's own prediction
    (:func:`newton_peak_bytes`). ``extra`` holds ``yp``, ``rms_residuals``, ``scale``,
    ``bc_row_scale`` and ``p`` as collocation's, and ``meshes`` (the node count of every mesh
    solved).

    ``restart``: when the solve from a guess of at most 200 nodes fails with status 1 to 4 or 8,
    solve again from the fourth-order collocation's solution
    (:func:`flexbvp.solvers.collocation.solve` from the same guess, with the same tolerances
    and limits), if that converges; the result then says so in
    ``extra["start"]`` and counts the work of all three solves.
    """
    started = time.perf_counter()
    if S is not None:
        raise ValueError(f"method {METHOD!r} does not take a singular term `S`.")
    n = _check_problem(bvp)
    t, y = _check_guess(bvp, n, t, y)
    tol, bc_tol, max_nodes = _check_options(tol, bc_tol, max_nodes, verbose, t.size)
    bc_tol = tol if bc_tol is None else bc_tol
    if p is not None and bvp.scale is not None:
        raise ValueError("`p` cannot be combined with `bvp.scale`.")
    if p is None:
        _check_callbacks(bvp, n, t, y)
    q = np.zeros(0) if p is None else np.atleast_1d(np.asarray(p, dtype=float)).copy()
    k = q.size

    s = np.ones(n) if bvp.scale is None else _check_scale(bvp.scale, n)
    r = np.ones(n + k) if bvp.scale is None else _bc_row_scale(bvp, s, y[:, 0], y[:, -1])
    deadline = None if time_limit is None else started + float(time_limit)
    problem = ScaledProblem(bvp, s, r, k, deadline)
    # which factorisation the Newton solves will use decides what they reserve
    dya, dyb, _ = problem.bc_jac(y[:, 0] / s, y[:, -1] / s, q)
    banded = k == 0 and separated_ends(dya, dyb) is not None

    budget = memory.budget(None if memory_limit is None else int(memory_limit))
    most, limit_words = _largest_mesh(budget, n, k, banded)
    try:
        # a warm start's mesh is thinned first (the continuation hands over meshes made for
        # the fourth-order method, several times finer): the limit applies to the thinned one
        state = _State(problem, t, y / s[:, None], q, tol)
    except MemoryError:
        return guess_result(
            t,
            y,
            METHOD,
            _STATUS_OUT_OF_MEMORY,
            _out_of_memory(budget, n, k),
            time.perf_counter() - started,
        )
    if most is not None and state.mesh.m > most:
        return guess_result(
            t,
            y,
            METHOD,
            _STATUS_MEMORY_LIMIT,
            _memory_message(limit_words, most, n, k, state.mesh.m),
            time.perf_counter() - started,
        )
    mesh_cap = max_nodes if most is None else min(max_nodes, most)
    with np.errstate(over="ignore", invalid="ignore", divide="ignore", under="ignore"):
        try:
            with work_status.noting():
                status, message = _run(state, tol, bc_tol, max_nodes, mesh_cap, verbose)
        except TimeUp:
            status = _STATUS_TIME_LIMIT
            message = f"time limit of {float(time_limit):g} s reached; the last iterate is returned"
        except MemoryError:
            status, message = _STATUS_OUT_OF_MEMORY, _out_of_memory(budget, n, k)
        except RuntimeError as error:
            if not _SUPERLU_OUT_OF_MEMORY.search(str(error)):
                raise
            status, message = _STATUS_OUT_OF_MEMORY, _out_of_memory(budget, n, k)
    if status == 1 and mesh_cap < max_nodes:
        status = _STATUS_MEMORY_LIMIT
        message = _memory_message(limit_words, most, n, k, None)
    result = state.result(status, message, started)
    if status not in _RESTARTED or not restart or t.size > _RESTART_MOST_NODES:
        return result
    # Newton from a plain guess can settle on meshes too coarse for the solution, where the
    # sixth-order equations have spurious solutions that refinement never leaves (T26 of the
    # test set, a shock, from its straight line). The fourth-order method's solution from the
    # same guess is a start near the true one.
    left = None if deadline is None else deadline - time.perf_counter()
    if left is not None and left <= 0:
        return result
    fourth = collocation.solve(
        bvp,
        t,
        y,
        tol=tol,
        max_nodes=max_nodes,
        bc_tol=bc_tol,
        p=p,
        time_limit=left,
        memory_limit=memory_limit,
    )
    if not fourth.success:
        result.message += (
            " A start from the fourth-order collocation's solution was not found either: "
            + fourth.message
        )
        return result
    left = None if deadline is None else deadline - time.perf_counter()
    again = solve(
        bvp,
        fourth.t,
        fourth.y,
        tol=tol,
        max_nodes=max_nodes,
        bc_tol=bc_tol,
        p=fourth.extra["p"],
        time_limit=left,
        memory_limit=memory_limit,
        restart=False,
        verbose=verbose,
    )
    again.extra["start"] = "fourth-order collocation"
    again.niter += result.niter + fourth.niter
    again.nfev += result.nfev + fourth.nfev
    again.njev += result.njev + fourth.njev
    again.time_s = time.perf_counter() - started
    return again


def _memory_message(words, most, n, k, nodes):
    what = (
        f"the first mesh has {nodes} nodes"
        if nodes is not None
        else "the residuals ask for a finer mesh than that"
    )
    return (
        f"{words} reached: it allows {METHOD} Newton solves on at most {most} nodes of "
        f"{n + k} components, and {what}; raise the limit or loosen tol"
    )


def _out_of_memory(budget, n, k):
    return (
        f"out of memory: an allocation of the {METHOD} solve failed within the "
        f"{budget.describe(n, k)} (the machine's other processes use memory too); lower "
        "solver.memory_limit or loosen tol"
    )


class _State:
    """The iterate and its mesh, with what the result needs."""

    def __init__(self, problem, t, Y, q, tol):
        self.problem, self.q = problem, q
        self.niter = 0
        self.meshes = []
        self.rms = None
        self.F = None
        start = thinned(problem, t, Y, q, tol) if t.size > _PRECOARSEN_NODES else None
        if start is None:
            self.mesh = Mesh(t, problem)
            n = Y.shape[0]
            self.Y = Y
            self.Z = np.stack(
                [np.vstack([np.interp(self.mesh.tz[j::2], t, row) for row in Y]) for j in range(2)],
                axis=-1,
            ).reshape(n, t.size - 1, 2)
        else:
            self.mesh, self.Y, self.Z = start

    def move_to(self, t_new):
        """Interpolate the iterate onto the mesh ``t_new`` (by the current quartic)."""
        sol = self.mesh.interpolant(self.Y, self.F)
        mesh = Mesh(t_new, self.problem)
        Y = sol(t_new)
        n = Y.shape[0]
        Z = sol(mesh.tz).reshape(n, t_new.size - 1, 2)
        self.mesh, self.Y, self.Z, self.F, self.rms = mesh, Y, Z, None, None

    def result(self, status, message, started):
        pr, s_col = self.problem, self.problem.s[:, None]
        mesh = self.mesh
        success = status == 0
        if self.F is None:
            try:
                with np.errstate(all="ignore"):
                    self.F, _ = mesh.stage_values(self.Y, self.Z, self.q)
            except TimeUp:
                self.F = None
        finite = self.F is not None and bool(
            np.all(np.isfinite(self.Y)) and np.all(np.isfinite(self.F))
        )
        if finite:
            sol_hat = mesh.interpolant(self.Y, self.F)
            sol = PPoly.construct_fast(sol_hat.c * pr.s, sol_hat.x, True, 1)
            yp = np.concatenate([self.F[:, :, 0], self.F[:, -1:, 3]], axis=1) * s_col
        else:
            success = False
            if status == 0:
                status = _STATUS_NONFINITE
            message = f"{message} The last iterate has non-finite values."
            Yc = self.Y * s_col
            tc = mesh.t

            def sol(x):
                x = np.atleast_1d(np.asarray(x, dtype=float))
                return np.vstack([np.interp(x, tc, row) for row in Yc])

            yp = np.full_like(Yc, np.nan)
        rms = self.rms if self.rms is not None else np.full(mesh.m - 1, np.nan)
        return BVPSolution(
            success=success,
            status=int(status),
            message=message,
            t=mesh.t,
            y=self.Y * s_col,
            sol=sol,
            method=METHOD,
            niter=int(self.niter),
            nodes=int(mesh.m),
            max_residual=float(np.max(rms)) if np.all(np.isfinite(rms)) else float("nan"),
            nfev=pr.nfev,
            njev=pr.njev,
            time_s=time.perf_counter() - started,
            extra={
                "yp": yp,
                "rms_residuals": rms,
                "scale": pr.s,
                "bc_row_scale": pr.r,
                "p": None if pr.k == 0 else self.q.copy(),
                "meshes": list(self.meshes),
            },
        )


def _run(state, tol, bc_tol, max_nodes, mesh_cap, verbose):
    """Newton on each mesh, then residual control; returns ``(status, message)``."""
    bc_misses = 0
    merges = 0
    refined_after_merge = False
    unconverged = 0
    started = time.perf_counter()
    while True:
        mesh = state.mesh
        state.meshes.append(mesh.m)
        iterations = state.niter
        singular, converged = _newton(state, tol, bc_tol)
        if singular:
            return (
                _STATUS_SINGULAR,
                "A singular Jacobian encountered when solving the collocation system.",
            )
        unconverged = 0 if converged else unconverged + 1
        state.rms = mesh.rms_residuals(state.Y, state.F, state.q)
        if not np.all(np.isfinite(state.rms)):
            return _STATUS_NONFINITE, "The iterate has non-finite residuals."
        g = state.problem.bc(state.Y[:, 0], state.Y[:, -1], state.q)
        bc_ok = bool(np.all(np.abs(g) < bc_tol))
        over = state.rms > tol
        work_status.note(
            f"{METHOD} on a mesh of {mesh.m} nodes, largest rms residual "
            f"{np.max(state.rms):.1e} (tol {tol:.3g})"
        )
        if verbose == 2:
            print(
                f"{METHOD}: {mesh.m} nodes, {state.niter - iterations} Newton iterations"
                f"{'' if converged else ' (not converged)'}, max rms residual "
                f"{np.max(state.rms):.2e}, {np.count_nonzero(over)} intervals over tol, max bc "
                f"residual {np.max(np.abs(g)):.2e}, {time.perf_counter() - started:.2f} s"
            )
        if np.any(over):
            if unconverged >= _UNCONVERGED_MESHES:
                return _STATUS_NO_CONVERGENCE, (
                    f"Newton did not converge on {unconverged} meshes in a row (the last of "
                    f"{mesh.m} nodes, max rms residual {np.max(state.rms):.2e})."
                )
            t_new = refined(mesh.t, state.rms, tol, converged)
            if t_new.size > mesh_cap:
                return 1, f"The maximum number of mesh nodes is exceeded (a mesh of {t_new.size})."
            if merges:
                refined_after_merge = True
            state.move_to(t_new)
            continue
        if not bc_ok:
            bc_misses += 1
            if bc_misses >= _BC_ITERATIONS:
                return _STATUS_BC, (
                    f"The solver was unable to satisfy boundary conditions tolerance on "
                    f"iteration {bc_misses}."
                )
            continue
        if merges < _MERGE_PASSES and not refined_after_merge:
            t_new = merged(mesh.t, state.rms, tol)
            if t_new is not None:
                merges += 1
                state.move_to(t_new)
                continue
        if verbose >= 1:
            print(
                f"{METHOD}: solved in {state.niter} iterations, {mesh.m} nodes, max rms "
                f"residual {np.max(state.rms):.2e}"
            )
        return 0, "The algorithm converged to the desired accuracy."


def _newton(state, tol, bc_tol) -> tuple[bool, bool]:
    """Damped Newton on the current mesh (module docstring): ``(singular, converged)``.

    Not converged, the state keeps the iterate of the smallest defects (the start included):
    on a mesh too coarse for the solution the iterates can run far off, and the refined mesh
    is better started from where the defects were smallest."""
    mesh = state.mesh
    Y, Z, q = state.Y, state.Z, state.q
    R_int, R_end, g, F, _ = mesh.residuals(Y, Z, q)
    best, since_best = None, 0
    recompute = True
    converged = False
    try:
        for iteration in range(_NEWTON_ITERATIONS + 1):
            defects = mesh.defects(R_int, R_end, g, F)
            converged = defects[0] < _NEWTON_FRACTION * tol and defects[1] < bc_tol
            if best is None or max(defects) < max(best[0]):
                best = (defects, Y, Z, q, F)
                since_best = 0
            else:
                since_best += 1
            if converged or iteration == _NEWTON_ITERATIONS or since_best >= _NEWTON_STALL:
                break
            if recompute:
                mesh.release()
                try:
                    mesh.factorise(Y, Z, q)
                except (np.linalg.LinAlgError, RuntimeError) as error:
                    if isinstance(error, RuntimeError) and "singular" not in str(error).lower():
                        raise
                    return True, False
                step = mesh.step(R_int, R_end, g)
                cost = _norm2(step)
            state.niter += 1
            alpha = 1.0
            for _trial in range(_TRIALS):
                Y_new = Y + alpha * step[0]
                Z_new = Z + alpha * step[1]
                q_new = q + alpha * step[2]
                R_int, R_end, g, F, _ = mesh.residuals(Y_new, Z_new, q_new)
                step_new = mesh.step(R_int, R_end, g)
                cost_new = _norm2(step_new)
                if cost_new < (1.0 - 2.0 * alpha * _SIGMA) * cost:
                    break
                alpha *= _TAU
            Y, Z, q = Y_new, Z_new, q_new
            if not np.all(np.isfinite(cost_new)):
                break
            if alpha == 1.0:
                step, cost, recompute = step_new, cost_new, False
            else:
                recompute = True
    finally:
        mesh.release()
        if not converged and best is not None:
            _, Y, Z, q, F = best
        state.Y, state.Z, state.q, state.F = Y, Z, q, F
    return False, converged


def _norm2(step) -> float:
    return float(sum(np.sum(part**2) for part in step))
