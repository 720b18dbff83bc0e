"""A sparse SQP for equality-constrained NLPs with a quadratic cost.

    minimise  J(z) = 1/2 z^T H z      subject to  c(z) = 0

with ``H`` constant, symmetric positive semidefinite and positive definite on the null space of
the constraint Jacobian ``A`` near the solution (for the trapezoidal transcription the null
space is spanned by the control perturbations and ``H`` holds ``R > 0`` there). Each iteration
solves a KKT system

    [[W, A^T], [A, 0]] [p; lambda] = [-H z; -c(z)]

by one LU (one step of iterative refinement) and takes a step ``z + alpha p`` chosen by
backtracking on the l1 merit ``J(z) + rho |c(z)|_1``, with one second-order correction of a
rejected full step (against the Maratos effect). A refused full step is followed by the trial
at twice the last accepted length (at most 1/2), then by halvings when it is refused and by
doublings while they are accepted: when the lengths Armijo accepts form an interval, this finds
the same length as halvings from 1 (the largest accepted power of 1/2), without evaluating the
constraints at every refused length above it in a damped phase, where the accepted length
changes little from one iteration to the next. The LU is a sparse one
(``scipy.sparse.linalg.splu``), or, given an ordering of the KKT unknowns under which the matrix
is a band (a transcription's, node after node: ``kkt_order``), LAPACK's banded LU (``dgbtrf``,
partial pivoting within the band): the same pivoting as SuperLU's default, without its ordering
and supernodes, which on the direct meshes of the arms take three times longer.

Two Hessians ``W``. Far from the solution, ``W = H``: a constrained Gauss-Newton, whose every
direction is one of descent but which converges only linearly, at a rate set by the size of the
multipliers (it stalls on the paper's deflection problem). Once a step was taken in full, the
Lagrangian Hessian ``W = H + sum lambda_i c_i''`` (with the last multipliers, a Levenberg term
added if the step has negative curvature) is tried; its step is taken only if the full step
(or its correction) is accepted, otherwise the iteration falls back to Gauss-Newton. Near the
solution the convergence is then quadratic.

A trial point where the constraints cannot be evaluated (``c`` raises
:class:`flexbvp.exceptions.SingularReductionError` or returns non-finite values) counts as an
infinite merit, so the step is shortened. Non-convergence is a result (``success = False``),
never an exception.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack
from scipy.sparse.linalg import splu

from ..exceptions import SingularReductionError

#: ``constraints(z) -> (c, A)``: values shape (mc,) and the sparse Jacobian shape (mc, nz).
Constraints = Callable[[np.ndarray], tuple[np.ndarray, sp.spmatrix]]
#: ``values(z) -> c`` (no Jacobian): used on line-search trial points.
ConstraintValues = Callable[[np.ndarray], np.ndarray]


@dataclass
class SQPResult:
    """Outcome of :func:`sqp`.

    Attributes
    ----------
    z : ndarray, shape (nz,)
        The last accepted iterate.
    multipliers : ndarray, shape (mc,)
        ``lambda`` with ``H z + A^T lambda = 0`` at a solution (the Lagrangian is
        ``J + lambda^T c``).
    success : bool
    status : int
        0 converged, 1 iteration limit, 2 line search failed, 3 the start cannot be evaluated,
        4 singular KKT matrix.
    message : str
    iterations : int
    evaluations : int
        Calls of the constraint functions (with or without Jacobian).
    max_violation : float
        ``max |c(z)|``.
    time_s : float
    """

    z: np.ndarray
    multipliers: np.ndarray
    success: bool
    status: int
    message: str
    iterations: int
    evaluations: int
    max_violation: float
    time_s: float


def _safe_values(values: ConstraintValues, z: np.ndarray) -> np.ndarray | None:
    try:
        c = values(z)
    except SingularReductionError:
        return None
    return c if np.all(np.isfinite(c)) else None


class _Band:
    """Where the entries of the KKT matrix ``[[W, A^T], [A, 0]]`` go in LAPACK's band storage
    when its unknowns are taken in ``order``. The map of each sparsity pattern of ``W`` and
    ``A`` is kept: an SQP's iterations alternate between a few (the cost's Hessian, with the
    constraint curvature, with a Levenberg term), so that a factorization only places the
    values."""

    #: the patterns whose maps are kept (the least recently used forgotten first)
    REMEMBERED = 4

    def __init__(self, order: np.ndarray) -> None:
        self.order = order
        self.position = np.empty(order.size, dtype=np.intp)
        self.position[order] = np.arange(order.size)
        self._maps: list[tuple[tuple[np.ndarray, ...], _BandMap]] = []

    def _map(self, pattern: tuple[np.ndarray, ...]) -> _BandMap:
        for k, (known, band_map) in enumerate(self._maps):
            if all(np.array_equal(a, b) for a, b in zip(pattern, known, strict=True)):
                if k:  # the most recently used first: the next factorization's likely one
                    self._maps.insert(0, self._maps.pop(k))
                return band_map
        band_map = _BandMap(self.position, *pattern)
        self._maps.insert(0, (tuple(a.copy() for a in pattern), band_map))
        del self._maps[self.REMEMBERED :]
        return band_map

    def factor(self, W: sp.spmatrix, A: sp.spmatrix) -> _BandedLU:
        """The LU of the KKT matrix; RuntimeError, as ``splu``'s, when it is exactly singular."""
        W, A = sp.csr_matrix(W), sp.csr_matrix(A)  # no copy when they are CSR already
        W.sum_duplicates()  # no-ops on canonical matrices: each entry is then placed once
        A.sum_duplicates()
        band_map = self._map((W.indptr, W.indices, A.indptr, A.indices))
        kl, ku = band_map.kl, band_map.ku
        # LAPACK's band is column-major: built as its transpose in C order, it is handed to
        # dgbtrf as it is, which otherwise copies it into Fortran order first (that copy took
        # longer than the factorization); filled through a flat view, not ``band.flat``: the
        # same entries, a quarter of the time
        columns = np.zeros(band_map.shape[::-1])
        columns.reshape(-1)[band_map.flat] = np.concatenate([W.data, A.data, A.data])
        factors, pivots, info = lapack.dgbtrf(columns.T, kl, ku, overwrite_ab=1)
        if info > 0:
            raise RuntimeError(f"Factor is exactly singular (pivot {info})")
        return _BandedLU(factors, pivots, kl, ku, self.order)


class _BandMap:
    """The band storage of one sparsity pattern (:class:`_Band`): its half-widths, its shape,
    and the flat index of each of ``W``'s, ``A``'s and ``A^T``'s entries, in CSR order."""

    def __init__(self, position, w_indptr, w_indices, a_indptr, a_indices) -> None:
        nz = w_indptr.size - 1
        w_rows = np.repeat(np.arange(nz), np.diff(w_indptr))
        a_rows = np.repeat(np.arange(a_indptr.size - 1) + nz, np.diff(a_indptr))
        rows = position[np.concatenate([w_rows, a_rows, a_indices])]
        cols = position[np.concatenate([w_indices, a_indices, a_rows])]
        self.kl = int(max(np.max(rows - cols), 0))
        self.ku = int(max(np.max(cols - rows), 0))
        # dgbtrf's layout: row kl + ku + i - j of column j holds entry (i, j); the first kl rows
        # are room for the fill of the row interchanges. ``flat`` indexes the band's columns
        # one after the other (column-major, LAPACK's order)
        self.shape = (2 * self.kl + self.ku + 1, position.size)
        self.flat = cols * self.shape[0] + (self.kl + self.ku + rows - cols)


class _BandedLU:
    """A factored band KKT matrix (:class:`_Band`): :meth:`solve` takes and returns vectors in
    the KKT's own order."""

    def __init__(self, factors, pivots, kl: int, ku: int, order: np.ndarray) -> None:
        self.factors, self.pivots, self.kl, self.ku, self.order = factors, pivots, kl, ku, order

    def solve(self, rhs: np.ndarray) -> np.ndarray:
        solved, _ = lapack.dgbtrs(self.factors, self.kl, self.ku, rhs[self.order], self.pivots)
        out = np.empty_like(solved)
        out[self.order] = solved
        return out


def _kkt_step(
    W: sp.spmatrix,
    A: sp.spmatrix,
    g: np.ndarray,
    c: np.ndarray,
    band: _Band | None,
):
    """``(p, multipliers, lu, failure)`` from one LU of the KKT matrix (module docstring)."""
    nz = W.shape[0]
    try:
        if band is None:
            lu = splu(sp.bmat([[W, A.T], [A, None]], format="csc"))
        else:
            lu = band.factor(W, A)
    except RuntimeError as error:  # "Factor is exactly singular"
        return None, None, None, f"singular KKT matrix: {error}"
    rhs = np.concatenate([-g, -c])
    solution = lu.solve(rhs)
    # one step of iterative refinement: small control weights make the KKT matrix badly
    # scaled, and the step is the convergence test
    p, lam = solution[:nz], solution[nz:]
    solution += lu.solve(rhs - np.concatenate([W @ p + A.T @ lam, A @ p]))
    if not np.all(np.isfinite(solution)):
        return None, None, None, "the KKT solve is not finite"
    return solution[:nz], solution[nz:], lu, None


def sqp(
    H: sp.spmatrix,
    constraints: Constraints,
    values: ConstraintValues,
    z0: np.ndarray,
    *,
    scale: Callable[[np.ndarray], np.ndarray] | None = None,
    tol: float = 1e-8,
    constraint_tol: float = 1e-10,
    max_iterations: int = 200,
    regularization: float = 0.0,
    curvature: Callable[[np.ndarray, np.ndarray], sp.spmatrix] | None = None,
    kkt_order: np.ndarray | None = None,
    progress: Callable[[str], None] | None = None,
    backtrack_from_last: bool = True,
) -> SQPResult:
    """Solve ``min 1/2 z^T H z  s.t.  c(z) = 0`` from ``z0`` (module docstring).

    Parameters
    ----------
    H : sparse matrix, shape (nz, nz)
        The constant cost Hessian.
    constraints : callable
        ``constraints(z) -> (c, A)``.
    values : callable
        ``values(z) -> c``, cheaper when the Jacobian is not needed.
    z0 : ndarray, shape (nz,)
    scale : callable, optional
        ``scale(z)`` -> shape (nz,): typical magnitudes of the unknowns near ``z``, for the step
        test (default 1).
    tol : float
        Converged when ``max |p_i| / scale_i <= tol`` for the full step ``p`` and
        ``max |c| <= constraint_tol``.
    constraint_tol : float
    max_iterations : int
    regularization : float
        ``delta`` added to the diagonal of ``H`` (a Levenberg term), 0 by default.
    curvature : callable, optional
        ``curvature(z, multipliers)`` -> sparse (nz, nz): ``sum_i lambda_i c_i''(z)``. Given,
        the Lagrangian Hessian is tried after every full step (module docstring); without
        it, every step is Gauss-Newton.
    kkt_order : ndarray of int, shape (nz + mc,), optional
        An ordering of the KKT unknowns ``[p; lambda]`` under which the KKT matrix is a band:
        then it is factored as one (module docstring). The steps are the same.
    progress : callable, optional
        Receives one line per iteration.
    backtrack_from_last : bool
        After a refused full step, start from twice the last accepted length (module
        docstring); False: halvings from 1 only.
    """
    started = time.perf_counter()
    say = progress or (lambda message: None)
    z = np.array(z0, dtype=float)
    nz = z.size
    H = sp.csc_matrix(H)
    H_reg = H + regularization * sp.identity(nz, format="csc") if regularization else H
    evaluations = 0
    diagonal = sp.identity(nz, format="csc")
    diagonal_size = max(float(np.max(np.abs(H.diagonal()))), 1e-300)
    band = _Band(np.asarray(kkt_order)) if kkt_order is not None else None

    def result(status: int, message: str, multipliers, iterations, violation) -> SQPResult:
        return SQPResult(
            z=z,
            multipliers=multipliers,
            success=status == 0,
            status=status,
            message=message,
            iterations=iterations,
            evaluations=evaluations,
            max_violation=violation,
            time_s=time.perf_counter() - started,
        )

    try:
        c, A = constraints(z)
        evaluations += 1
    except SingularReductionError as error:
        return result(3, f"the start cannot be evaluated: {error}", np.zeros(0), 0, np.inf)
    mc = c.size
    multipliers = np.zeros(mc)
    if not np.all(np.isfinite(c)):
        return result(3, "the constraints are not finite at the start", multipliers, 0, np.inf)
    rho = 0.0
    last_alpha = 1.0

    def newton_step(W, g):
        """The KKT step with Hessian ``W``, a Levenberg term added until its curvature is
        positive (needed for an indefinite Lagrangian Hessian, never for ``H``)."""
        delta = 0.0
        while True:
            W_delta = W + delta * diagonal if delta else W
            p, lam, lu, failure = _kkt_step(W_delta, A, g, c, band)
            if failure is not None or W is H_reg or p @ (W_delta @ p) >= 0.0:
                return p, lam, lu, failure
            delta = max(1e-8 * diagonal_size, 10.0 * delta)
            if delta > 1e8 * diagonal_size:
                return None, None, None, "no positive curvature"

    def line_search(p, lu, merit, slope, rho, full_only: bool):
        """``(point, alpha)`` accepted by Armijo on the l1 merit, or ``(None, alpha)``: the
        largest of ``1, 1/2, 1/4, ...`` accepted when the accepted lengths form an interval
        (module docstring), found from twice the last accepted length."""

        def accepted(alpha):
            """The trial point at ``alpha`` when Armijo accepts it, else None."""
            nonlocal evaluations
            trial = z + alpha * p
            c_trial = _safe_values(values, trial)
            evaluations += 1
            if c_trial is None:
                return None
            merit_trial = 0.5 * trial @ (H @ trial) + rho * np.sum(np.abs(c_trial))
            if merit_trial <= merit + 1e-4 * alpha * min(slope, 0.0):
                return trial
            if alpha < 1.0:
                return None
            # second-order correction: the full step's curvature error in c, removed by one
            # more solve with the same factors (against the Maratos effect)
            corrected = trial + lu.solve(np.concatenate([np.zeros(nz), -c_trial]))[:nz]
            c_corrected = _safe_values(values, corrected)
            evaluations += 1
            if c_corrected is None:
                return None
            merit_corrected = 0.5 * corrected @ (H @ corrected) + rho * np.sum(np.abs(c_corrected))
            return corrected if merit_corrected <= merit + 1e-4 * min(slope, 0.0) else None

        point = accepted(1.0)
        if point is not None or full_only:
            return point, 1.0
        alpha = min(0.5, 2.0 * last_alpha) if backtrack_from_last else 0.5
        point = accepted(alpha)
        if point is not None:
            # the accepted length may have grown more than twofold since the last iteration
            while alpha < 0.5:
                longer = accepted(2.0 * alpha)
                if longer is None:
                    break
                point, alpha = longer, 2.0 * alpha
            return point, alpha
        while 0.5 * alpha >= 1e-10:
            alpha *= 0.5
            point = accepted(alpha)
            if point is not None:
                return point, alpha
        return None, alpha

    for iteration in range(1, max_iterations + 1):
        g = H @ z
        magnitudes = scale(z) if scale is not None else np.ones(nz)
        violation = float(np.max(np.abs(c)))
        # The Lagrangian Hessian needs multipliers near the solution's: it is tried after a
        # full step only, and only its full step is taken; otherwise Gauss-Newton steps.
        exact = curvature is not None and iteration > 1 and last_alpha == 1.0
        candidates = [H_reg + curvature(z, multipliers)] if exact else []
        candidates.append(H_reg)
        for W in candidates:
            p, lam, lu, failure = newton_step(W, g)
            if failure is not None:
                if W is H_reg:
                    return result(4, failure, multipliers, iteration, violation)
                continue
            step = float(np.max(np.abs(p) / magnitudes))
            if W is candidates[0]:
                say(
                    f"sqp {iteration:3d}: J = {0.5 * z @ g:.10g}, max|c| = {violation:.3g}, "
                    f"step {step:.3g}, last alpha {last_alpha:.3g}"
                    + (", Lagrangian Hessian" if exact else "")
                )
            if step <= tol and violation <= constraint_tol:
                return result(0, "converged", lam, iteration - 1, violation)
            # l1 merit with rho above the multipliers (p is then a descent direction); rho
            # may fall again, by halves, so that one large estimate does not stall the search
            trial_rho = max(0.5 * rho, 1.1 * float(np.max(np.abs(lam))) + 1e-12)
            merit = 0.5 * z @ g + trial_rho * np.sum(np.abs(c))
            slope = g @ p - trial_rho * np.sum(np.abs(c))
            trial, alpha = line_search(p, lu, merit, slope, trial_rho, W is not H_reg)
            if trial is not None:
                multipliers, rho = lam, trial_rho
                break
        else:
            trial = None
        if trial is None:
            if step <= 10 * tol and violation <= 10 * constraint_tol:
                return result(0, "converged (no further decrease)", lam, iteration, violation)
            return result(2, "the line search failed", multipliers, iteration, violation)
        z = trial
        last_alpha = alpha
        c, A = constraints(z)
        evaluations += 1
    violation = float(np.max(np.abs(c)))
    return result(
        1, f"no convergence in {max_iterations} iterations", multipliers, max_iterations, violation
    )
