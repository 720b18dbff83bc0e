"""A primal-dual interior-point method for NLPs with a quadratic cost, equalities and
inequalities:

    minimise  J(z) = 1/2 z^T H z + q^T z      subject to  c(z) = 0,   g(z) <= 0

(``q`` zero but for a least-peak problem, :mod:`flexbvp.direct.least_peak`, whose cost is
linear in its peaks).

**Why an interior point, not an active set.** The inequalities of a transcribed limit are one
per node and side: hundreds on problem 1, of which tens are active on arcs whose ends are not
known beforehand. An active-set SQP changes its working set by a few rows per iteration (a
QP subproblem each time, the KKT matrix's structure changing with it); the interior point keeps
every row in the system at once, through slacks ``s > 0`` with ``g(z) + s = 0`` and their
multipliers ``y > 0``, and eliminates both node by node. Its KKT matrix is then the SQP's
(:mod:`flexbvp.direct.sqp`) with a block-diagonal term added to ``W``, so the same band
factorisation solves it, and the number of iterations barely depends on how many rows are
active. A start that violates the limits (the unconstrained optimum, typically) is an iterate:
only the slacks must be positive, not ``-g(z)``.

**The barrier problem.** At the barrier parameter ``mu`` the iterates approach the solution of

    minimise  J(z) - mu sum_i w_i ln s_i   subject to  c(z) = 0,  g(z) + s = 0,

with weights ``w_i > 0`` (for a transcription, each node's share of the time, so that the
barrier is the trapezoid rule of an integral and ``mu`` means the same on every mesh). Newton's
method on its conditions ``H z + A^T lambda + G^T y = 0``, ``S y = mu w`` gives, after the
elimination of ``ds = -(g + s) - G p`` and ``y+ = (mu w - Y ds) / s``, the condensed system

    [[W + G^T S^-1 Y G, A^T], [A, 0]] [p; lambda] = [-H z - G^T (mu w / s + S^-1 Y (g + s)); -c].

``W`` is ``H`` (Gauss-Newton) or, after a full step, the Lagrangian Hessian ``H + sum lambda_i
c_i'' + sum y_i g_i''`` with a Levenberg term when its step has negative curvature, as in the
SQP. The steps keep ``s`` and ``y`` positive by the fraction-to-boundary rule (at most a part
``tau = max(0.99, 1 - mu)`` of the way to zero), ``z`` and ``s`` are taken by backtracking on
the l1 merit ``J - mu sum w ln s + rho (|c|_1 + |g + s|_1)`` (with a second-order correction
of each rejected trial: against the Maratos effect, which the merit suffers at every step length
under the large multipliers of a tight limit), ``y`` by its own fraction-to-boundary step,
then kept within a factor ``1e10`` of ``mu w / s``. A slack below ``-g`` after a step is raised
to it (both the barrier and the residual fall). ``W`` is the Lagrangian Hessian only after a
step taken in full (not one the fraction-to-boundary rule cut): from a start far beyond a limit,
its steps with the start's multipliers run wild, where the Gauss-Newton steps make way.

**The barrier parameter** ``mu = mu_rel * barrier_scale`` (``barrier_scale`` a typical cost:
``mu_rel`` is dimensionless, as are the rows of :mod:`flexbvp.direct.inequalities`; by default
the start's cost, raised to the current one each time ``mu_rel`` falls, since a tight limit may
multiply the cost many times over and a barrier left at the start's scale then pins the slacks to
the boundary). It starts
at ``barrier_start`` and falls (Fiacco-McCormick's monotone rule, as IPOPT takes it:
``mu_rel <- min(0.2 mu_rel, mu_rel^1.5)``) each time the barrier problem is solved to within
``10 mu_rel`` (the step, relative to the unknowns' magnitudes, and the largest residual),
down to ``barrier_target``. Converged: at the target, the relative step below ``tol`` and every
residual below ``constraint_tol``; then ``g <= constraint_tol`` everywhere, and the active rows
sit at ``s ~ mu w / y`` inside their bound.

A line search that fails at a point feasible to the barrier problem's tolerance (every residual
below ``10 mu_rel``) lowers ``mu`` instead of ending the solve: near a barrier problem's
solution the merit's terms, at the cost's scale, hide the last steps in round-off (problem 1's
direct start under a torque bound far below its peak stopped there, next to the answer).

**The elastic mode** (``elastic = rho_rel``; Gill, Murray and Saunders, SNOPT, SIAM Review 47,
2005, sec. 4.2, for an SQP; Fletcher, Practical Methods of Optimization, 1987, ch. 14, for the
l1 exact penalty). Each row may be left: ``g_i(z) - v_i <= 0`` with ``v_i >= 0`` and the cost
``J + rho sum_i w_i v_i``, ``rho = rho_rel`` times the start's cost. The problem then always has a
strictly feasible interior (``v`` takes up any excess), so the interior point starts anywhere,
and its solution keeps every row that some plan near it keeps as long as ``rho w_i`` exceeds the
row's multiplier (the penalty is exact; below, a row is given up where keeping it costs more
than ``rho``): a row left at the solution has ``v_i = g_i(z) > 0`` and ``y_i = rho w_i``, the
others ``v_i`` at the barrier's floor. ``v`` gets its own barrier ``-mu sum w_i ln v_i`` and
dual ``zeta = mu w / v``; the Newton equations ``y + zeta = rho w`` and ``dv = ds + r + G p``
(``r = g + s - v``) eliminate ``dv`` node by node like ``ds``: the rows enter the condensed
matrix with the series weight ``sigma_eff = sigma kappa / (sigma + kappa)`` (``sigma = y / s``,
``kappa = zeta / v``) and ``y+ = sigma_eff G p + b``, ``b = kappa / (sigma + kappa) (sigma r +
mu w / s) + sigma / (sigma + kappa) (rho w - mu w / v)``, so the band is the same. The start
takes ``v = max(g + s, floor)`` and the duals ``y + zeta = rho w``; the barrier's scale is the
penalty's (``rho``), not the start's cost: at the cost's scale the central path lies next to
the penalty's vertex and the fraction-to-boundary rule cuts every step to almost nothing (from
problem 1's unconstrained optimum under joint-rate limits too low for its path, the iterations
fall ninefold). The step test includes ``dv`` (in the rows' units), which may still move
where ``z`` does not, by at most its way down to 0; at the barrier's target a step stalled
(``alpha`` below :data:`STALLED`) within ten times ``tol`` is converged: the elastic variables of
the rows met sit at the barrier's floor, and the fraction-to-boundary rule stops their steps.

**The filter line search** (``line_search="filter"``; Waechter and Biegler, "On the
implementation of an interior-point filter line-search algorithm for large-scale nonlinear
programming", Math. Program. 106, 2006, sec. 2.3 and 3.1). The step is the Lagrangian Hessian's
at every iteration (``W = H + G^T S^-1 Y G + sum lambda_i c_i'' + sum y_i g_i''``), made of the
right inertia by their Algorithm IC: ``W + delta_w I`` with ``delta_w`` 0 first, then ``1e-4``
(or a third of the last one used), raised a hundredfold the first time and eightfold after,
until the inertia is right, and ``-delta_c I = -1e-8 mu_rel^(1/4) I`` in the multipliers' block
where the matrix is singular (``delta_w`` in units of the cost Hessian's largest diagonal entry,
1 where it has none). **The inertia** is read from the band LU, which gives no inertia of its
own (LAPACK has no banded symmetric-indefinite factorisation; a dense ``scipy.linalg.ldl`` of
problem 1's KKT matrix on 100 intervals takes seconds): the matrix ``[[W, A^T], [A, 0]]`` has
``nz`` positive and ``mc`` negative eigenvalues exactly when ``W`` is positive definite on the
null space of ``A`` (``A`` of full rank), and then the sign of its determinant is ``(-1)^mc``;
that sign comes from the LU (``U``'s diagonal and the row interchanges), so an odd count of
wrong eigenvalues is seen exactly. An even count is not: the step's curvature ``p^T W p >= 0``
is asked too (the SQP's test, as in inertia-free methods: Chiang and Zavala, Comput. Optim.
Appl. 64, 2016). The point ``(z, s)`` is then taken by their filter: the pairs ``(theta, phi)``,
``theta = |c|_1 + |g + s - v|_1`` and ``phi`` the barrier objective ``J - mu sum w ln s`` (with
the elastic terms), of the iterates kept; a trial must lie outside the filter and below
``theta_max = 1e4 max(1, theta_0)``, and either decrease ``theta`` by the part ``gamma_theta =
1e-5`` or ``phi`` by ``gamma_phi theta`` (``1e-8``), or, where ``theta <= theta_min = 1e-4
max(1, theta_0)`` and the switching condition ``alpha (-grad phi^T d)^2.3 > theta^1.1`` holds,
pass Armijo's test on ``phi`` (``eta = 1e-8``; then the filter is not augmented). A first trial
that raises ``theta`` gets their second-order correction (the one of the merit line search,
repeated up to four times while it removes a part ``0.01`` of ``theta``); the step is halved
down to their ``alpha_min`` (eq. 23). The equalities' multipliers step with ``z`` (their eq. 14;
taking the full step instead, the least peak of problem 1 under ``|tau_2| <= 0.05`` N m from the
unconstrained optimum came out at 0.1977 N m against 0.2315, but the joint-rate least peaks of
``tests/test_least_peak.py`` no longer converged), the inequalities' as in the merit line
search; the filter is emptied each time ``mu`` falls. Differences in ``phi`` below ten machine
epsilons of it are not told apart, and a step at round-off of the unknowns is taken without a
line search. **Where no step length passes** (where they enter their feasibility restoration
phase), the merit line search's Gauss-Newton step is taken instead and the filter emptied: a
fallback, not their restoration phase, which solves a problem of least infeasibility (one was
tried, the elastic mode with a proximal term as its cost: on problem 1 under ``|tau_2| <= 0.19``
N m it stalled at a point of locally least infeasibility, and it is not here).

Non-convergence is a result (``success = False``), never an exception; a trial point where the
constraints cannot be evaluated counts as an infinite merit.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp
from scipy.linalg import lapack
from scipy.sparse.linalg import splu

from ..exceptions import SingularReductionError
from .sqp import Constraints, ConstraintValues, _Band, _BandedLU, _kkt_step, _safe_values

#: The factor by which the duals may stray from ``mu w / s`` (IPOPT's ``kappa_sigma``).
DUAL_SPREAD = 1e10
#: A barrier problem is solved, and ``mu`` lowered, once its error is below this times ``mu``.
BARRIER_TOLERANCE = 10.0
#: The least slack of a row the start violates (in the rows' own units).
SLACK_FLOOR = 1e-2
#: A step this short (its length alpha) no longer moves the elastic mode's iterate.
STALLED = 1e-8

# The filter line search's constants (Waechter and Biegler 2006, sec. 2.3 and their
# recommended values, sec. 3): the filter's margins gamma_theta, gamma_phi; the switching
# condition's delta, s_theta, s_phi; Armijo's eta_phi; the least step's safety gamma_alpha;
# the second-order correction's kappa_soc and its most repeats p_max.
GAMMA_THETA, GAMMA_PHI = 1e-5, 1e-8
SWITCH_DELTA, SWITCH_S_THETA, SWITCH_S_PHI = 1.0, 1.1, 2.3
ETA_PHI = 1e-8
GAMMA_ALPHA = 0.05
KAPPA_SOC, SOC_REPEATS = 0.99, 4

# The inertia correction's constants (Waechter and Biegler 2006, sec. 3.1), delta_w relative
# to the largest diagonal entry of the cost's Hessian (its scale; IPOPT's are absolute, for
# problems scaled to 1): delta_w^0, delta_w^min, delta_w^max, kappa_w^-, kappa_w^+ and the
# first increase bar kappa_w^+; delta_c = DELTA_C mu_rel^KAPPA_C when the matrix is singular.
DELTA_W_FIRST, DELTA_W_LEAST, DELTA_W_MOST = 1e-4, 1e-20, 1e40
KAPPA_W_FALL, KAPPA_W_RISE, KAPPA_W_FIRST_RISE = 1.0 / 3.0, 8.0, 100.0
DELTA_C, KAPPA_C = 1e-8, 0.25


@dataclass
class InteriorPointResult:
    """Outcome of :func:`interior_point`.

    Attributes
    ----------
    z : ndarray, shape (nz,)
    multipliers : ndarray, shape (mc,)
        ``lambda`` of the equalities.
    inequality_multipliers : ndarray, shape (mi,)
        ``y >= 0``, with ``H z + A^T lambda + G^T y = 0`` at a solution.
    slacks : ndarray, shape (mi,)
    success : bool
    status : int
        0 converged, 1 iteration limit, 2 line search failed, 3 the start cannot be evaluated,
        4 singular KKT matrix.
    message : str
    iterations : int
    evaluations : int
    max_violation : float
        ``max |c(z)|``.
    max_inequality : float
        ``max g(z)``: at most ``constraint_tol`` at a solution.
    barrier : float
        The last ``mu_rel``.
    time_s : float
    elastic : ndarray, shape (mi,)
        The elastic variables ``v >= 0`` of the elastic mode (empty without it): at a solution
        ``g(z) <= v`` row by row, ``v`` at round-off (``~ mu w / zeta``) where the row is met
        and ``g(z)`` where it is not (module docstring, "The elastic mode").
    """

    z: np.ndarray
    multipliers: np.ndarray
    inequality_multipliers: np.ndarray
    slacks: np.ndarray
    success: bool
    status: int
    message: str
    iterations: int
    evaluations: int
    max_violation: float
    max_inequality: float
    barrier: float
    time_s: float
    elastic: np.ndarray = field(default_factory=lambda: np.zeros(0))


def fraction_to_boundary(v: np.ndarray, dv: np.ndarray, tau: float) -> float:
    """The largest ``alpha`` in (0, 1] with ``v + alpha dv >= (1 - tau) v`` (``v > 0``)."""
    falling = dv < 0
    if not np.any(falling):
        return 1.0
    return float(min(1.0, np.min(-tau * v[falling] / dv[falling])))


class _Elastic:
    """The elastic mode's terms (module docstring, "The elastic mode"): rows ``g - v + s = 0``,
    the penalty ``penalty . v`` (``penalty = rho w``) and the barrier ``-mu w ln v`` in the cost.

    Without the mode (``penalty`` None) ``v`` is held at 0 and every term below is the plain
    interior point's.
    """

    def __init__(self, penalty: np.ndarray | None) -> None:
        self.penalty = penalty

    @property
    def on(self) -> bool:
        return self.penalty is not None

    def merit_terms(self, v, w, mu: float) -> float:
        """The cost's elastic part, ``rho w . v - mu w . ln v``."""
        return float(self.penalty @ v - mu * (w @ np.log(v))) if self.on else 0.0

    def condensed(self, sigma, zeta, v, r, s, w, mu: float):
        """``(sigma_eff, b)``: the rows' weight in the condensed matrix ``G^T diag(sigma_eff)
        G`` and the vector with ``y+ = sigma_eff G p + b``."""
        base = sigma * r + mu * w / s
        if not self.on:
            return sigma, base
        kappa = zeta / v
        share = kappa / (kappa + sigma)
        return sigma * share, share * base + (1.0 - share) * (self.penalty - mu * w / v)

    def step(self, sigma, zeta, v, r, s, w, mu: float, Gp):
        """``dv`` of the Newton step (0 without the mode)."""
        if not self.on:
            return np.zeros_like(v)
        kappa = zeta / v
        return (sigma * (r + Gp) + mu * w / s + mu * w / v - self.penalty) / (kappa + sigma)


def _merit(cost: float, s, v, c, g, w, mu: float, rho: float, elastic: _Elastic) -> float:
    """The l1 merit of the barrier problem (module docstring) at cost ``cost``."""
    return (
        cost
        - mu * float(w @ np.log(s))
        + elastic.merit_terms(v, w, mu)
        + rho * (np.sum(np.abs(c)) + np.sum(np.abs(g + s - v)))
    )


def _second_order_correction(lu, G, sigma, least_slack, trial):
    """``(z, s, v)`` of the trial point ``(z, s, v, c, g)`` with its residuals removed by one
    more solve with the factors ``lu`` of the step (the slacks taking up the rows' part), or
    None when a slack falls below ``least_slack``."""
    z_trial, s_trial, v_trial, c_trial, g_trial = trial
    r_trial = g_trial + s_trial - v_trial
    q = lu.solve(np.concatenate([-(G.T @ (sigma * r_trial)), -c_trial]))[: z_trial.size]
    s_corrected = s_trial - r_trial - G @ q
    if not np.all(s_corrected >= least_slack):
        return None
    return z_trial + q, s_corrected, v_trial


def _evaluated(point, values, inequality_values):
    """``(z, s, v, c, g)`` at ``point = (z, s, v)``, or None where the constraints cannot be
    evaluated."""
    z = point[0]
    c = _safe_values(values, z)
    g = _safe_values(inequality_values, z)
    return None if c is None or g is None else (*point, c, g)


def _infeasibility(c, g, s, v) -> float:
    """``theta``, the filter's measure of infeasibility: ``|c|_1 + |g + s - v|_1``."""
    return float(np.sum(np.abs(c)) + np.sum(np.abs(g + s - v)))


def _barrier_objective(cost: float, s, v, w, mu: float, elastic: _Elastic) -> float:
    """``phi``, the barrier problem's objective, which the filter weighs against ``theta``."""
    return cost - mu * float(w @ np.log(s)) + elastic.merit_terms(v, w, mu)


class _Filter:
    """The filter of Waechter and Biegler (2006, sec. 2.3): the pairs ``(theta, phi)`` a
    trial point must improve on in one of the two, and the wall ``theta < theta_max``."""

    def __init__(self, theta_max: float) -> None:
        self.theta_max = theta_max
        self.entries: list[tuple[float, float]] = []

    def reset(self) -> None:
        self.entries.clear()

    def acceptable(self, theta: float, phi: float) -> bool:
        return theta < self.theta_max and all(
            theta < theta_j or phi < phi_j for theta_j, phi_j in self.entries
        )

    def augment(self, theta: float, phi: float) -> None:
        """Add the corner ``((1 - gamma_theta) theta, phi - gamma_phi theta)`` of an iterate
        that was not an Armijo step on ``phi`` (those it dominates dropped)."""
        corner = ((1.0 - GAMMA_THETA) * theta, phi - GAMMA_PHI * theta)
        self.entries = [e for e in self.entries if e[0] < corner[0] or e[1] < corner[1]]
        self.entries.append(corner)


def _least_step(theta: float, slope: float) -> float:
    """``alpha_min`` of Waechter and Biegler (2006, eq. 23): below it no step length can pass
    the filter's tests, and the line search gives up."""
    if slope < 0.0:
        return GAMMA_ALPHA * min(
            GAMMA_THETA,
            GAMMA_PHI * theta / -slope,
            SWITCH_DELTA * theta**SWITCH_S_THETA / (-slope) ** SWITCH_S_PHI,
        )
    return GAMMA_ALPHA * GAMMA_THETA


def _determinant_sign(lu) -> float:
    """The sign of the factored KKT matrix's determinant, from its LU (a band LU of
    :class:`flexbvp.direct.sqp._BandedLU` or SciPy's ``splu``): the product of ``U``'s
    diagonal's signs and the row (and column) interchanges' parities."""
    if isinstance(lu, _BandedLU):
        diagonal = lu.factors[lu.kl + lu.ku]
        # the row interchanged with row i at step i (SciPy's dgbtrf numbers them from 0)
        swaps = int(np.count_nonzero(lu.pivots != np.arange(lu.pivots.size)))
    else:
        diagonal = lu.U.diagonal()
        swaps = _permutation_parity(lu.perm_r) + _permutation_parity(lu.perm_c)
    negative = int(np.count_nonzero(diagonal < 0.0))
    return -1.0 if (negative + swaps) % 2 else 1.0


def _permutation_parity(permutation: np.ndarray) -> int:
    """0 for an even permutation, 1 for an odd one (its cycles' lengths less one, summed)."""
    seen = np.zeros(permutation.size, dtype=bool)
    transpositions = 0
    for start in range(permutation.size):
        length = 0
        k = start
        while not seen[k]:
            seen[k] = True
            k = permutation[k]
            length += 1
        transpositions += max(length - 1, 0)
    return transpositions % 2


def _regularized_kkt_step(W, A, rhs_grad, c, band: _Band | None, delta_c: float):
    """``(p, multipliers, lu, failure)`` as :func:`flexbvp.direct.sqp._kkt_step` of the KKT
    matrix ``[[W, A^T], [A, -delta_c I]]`` (``delta_c > 0`` where ``A`` is rank deficient,
    Waechter and Biegler 2006, sec. 3.1)."""
    if delta_c == 0.0:
        return _kkt_step(W, A, rhs_grad, c, band)
    nz, mc = W.shape[0], A.shape[0]
    try:
        if band is None:
            lower_right = -delta_c * sp.identity(mc, format="csc")
            lu = splu(sp.bmat([[W, A.T], [A, lower_right]], format="csc"))
        else:
            W, A = sp.csr_matrix(W), sp.csr_matrix(A)
            W.sum_duplicates()
            A.sum_duplicates()
            band_map = band._map((W.indptr, W.indices, A.indptr, A.indices))
            kl, ku = band_map.kl, band_map.ku
            columns = np.zeros(band_map.shape[::-1])
            columns.reshape(-1)[band_map.flat] = np.concatenate([W.data, A.data, A.data])
            # the (2, 2) block's diagonal: band row kl + ku of the multipliers' columns
            diagonal = band.position[nz + np.arange(mc)] * band_map.shape[0] + kl + ku
            columns.reshape(-1)[diagonal] = -delta_c
            factors, pivots, info = lapack.dgbtrf(columns.T, kl, ku, overwrite_ab=1)
            if info > 0:
                raise RuntimeError(f"Factor is exactly singular (pivot {info})")
            lu = _BandedLU(factors, pivots, kl, ku, band.order)
    except RuntimeError as error:
        return None, None, None, f"singular KKT matrix: {error}"
    rhs = np.concatenate([-rhs_grad, -c])
    solution = lu.solve(rhs)
    p, lam = solution[:nz], solution[nz:]
    solution += lu.solve(rhs - np.concatenate([W @ p + A.T @ lam, A @ p - delta_c * lam]))
    if not np.all(np.isfinite(solution)):
        return None, None, None, "the KKT solve is not finite"
    return solution[:nz], solution[nz:], lu, None


def interior_point(
    H: sp.spmatrix,
    constraints: Constraints,
    values: ConstraintValues,
    inequalities: Callable[[np.ndarray], tuple[np.ndarray, sp.spmatrix]],
    inequality_values: ConstraintValues,
    z0: np.ndarray,
    *,
    weights: np.ndarray | None = None,
    curvature: Callable[[np.ndarray, np.ndarray], sp.spmatrix] | None = None,
    inequality_curvature: Callable[[np.ndarray, np.ndarray], sp.spmatrix] | None = None,
    scale: Callable[[np.ndarray], np.ndarray] | None = None,
    tol: float = 1e-8,
    constraint_tol: float = 1e-10,
    barrier_start: float = 0.1,
    barrier_target: float = 1e-10,
    barrier_scale: float | None = None,
    max_iterations: int = 500,
    regularization: float = 0.0,
    kkt_order: np.ndarray | None = None,
    elastic: float | None = None,
    linear: np.ndarray | None = None,
    exact_every_step: bool = False,
    line_search: str = "merit",
    progress: Callable[[str], None] | None = None,
) -> InteriorPointResult:
    """Solve ``min 1/2 z^T H z + q^T z  s.t.  c(z) = 0, g(z) <= 0`` from ``z0`` (module
    docstring).

    Parameters
    ----------
    H : sparse matrix, shape (nz, nz)
    constraints, values : callable
        ``constraints(z) -> (c, A)`` and ``values(z) -> c``, as for
        :func:`flexbvp.direct.sqp.sqp`.
    inequalities : callable
        ``inequalities(z) -> (g, G)``: values shape (mi,) and the sparse Jacobian (mi, nz).
    inequality_values : callable
        ``inequality_values(z) -> g``.
    z0 : ndarray, shape (nz,)
        Need not satisfy either kind of constraint.
    weights : ndarray, shape (mi,), optional
        The barrier's weight of each row (default 1).
    curvature, inequality_curvature : callable, optional
        ``(z, multipliers) -> sum_i lambda_i c_i''`` and ``sum_i y_i g_i''`` (sparse, nz x nz).
        With ``curvature``, the Lagrangian Hessian is tried after every full step (a missing
        ``inequality_curvature`` counts as zero: exact for bounds linear in ``z``).
    scale : callable, optional
        ``scale(z)`` -> shape (nz,): magnitudes for the step test (default 1).
    tol, constraint_tol : float
        The convergence test (module docstring).
    barrier_start, barrier_target : float
        ``mu_rel`` at the start and at the end.
    barrier_scale : float, optional
        A typical cost: ``mu = mu_rel * barrier_scale`` (default ``J(z0)``, 1 where that is 0,
        times ``elastic`` in the elastic mode, raised to ``J(z)`` each time ``mu_rel`` falls).
    max_iterations : int
    regularization : float
        ``delta`` added to the diagonal of ``H``.
    kkt_order : ndarray of int, shape (nz + mc,), optional
        An ordering of the KKT unknowns under which the matrix is a band (as for the SQP; the
        inequalities' term must keep it, e.g. be block diagonal per node).
    elastic : float, optional
        The elastic mode (module docstring) with ``rho = elastic`` times the start's
        ``barrier_scale`` (``J(z0)`` by default): each row may be left by ``v_i >= 0`` at the
        cost ``rho w_i v_i``. Without it, the rows are kept.
    linear : ndarray, shape (nz,), optional
        ``q`` of the cost (default 0).
    exact_every_step : bool
        Try the Lagrangian Hessian's step at every iteration, not only after a full step (the
        Gauss-Newton step still where it fails): where the cost has almost no curvature of its
        own (a least-peak problem), the Gauss-Newton steps alone do not see the constraints'.
        (The filter line search takes the Lagrangian Hessian at every step.)
    line_search : {"filter", "merit"}
        ``filter``: the filter line search on the inertia-corrected Lagrangian Hessian's steps
        (module docstring, "The filter line search"); ``merit``: backtracking on the l1 merit.
    progress : callable, optional
        Receives one line per iteration.
    """
    if line_search not in ("filter", "merit"):
        raise ValueError(f"line_search is expected to be 'filter' or 'merit', got {line_search!r}")
    started = time.perf_counter()
    say = progress or (lambda message: None)
    z = np.array(z0, dtype=float)
    nz = z.size
    H = sp.csc_matrix(H)
    H_reg = H + regularization * sp.identity(nz, format="csc") if regularization else H
    diagonal = sp.identity(nz, format="csc")
    diagonal_size = max(float(np.max(np.abs(H.diagonal()))), 1e-300)
    # the inertia correction's unit: the cost's curvature, 1 where it has none on the diagonal
    inertia_unit = diagonal_size if diagonal_size > 1e-300 else 1.0
    band = _Band(np.asarray(kkt_order)) if kkt_order is not None else None
    evaluations = 0

    q = np.zeros(nz) if linear is None else np.asarray(linear, dtype=float)
    if q.shape != (nz,):
        raise ValueError(f"linear is expected to have shape {(nz,)}, got {q.shape}")

    def cost(point) -> float:
        return float(0.5 * point @ (H @ point) + q @ point)

    def result(status, message, lam, y, s, iterations, c, g, mu_rel, v=None) -> InteriorPointResult:
        return InteriorPointResult(
            z=z,
            multipliers=lam,
            inequality_multipliers=y,
            slacks=s,
            success=status == 0,
            status=status,
            message=message,
            iterations=iterations,
            evaluations=evaluations,
            max_violation=float(np.max(np.abs(c), initial=0.0)) if c is not None else np.inf,
            max_inequality=float(np.max(g, initial=-np.inf)) if g is not None else np.inf,
            barrier=mu_rel,
            time_s=time.perf_counter() - started,
            elastic=v.copy() if v is not None and mode.on else np.zeros(0),
        )

    mode = _Elastic(None)
    try:
        c, A = constraints(z)
        g, G = inequalities(z)
        evaluations += 1
    except SingularReductionError as error:
        empty = np.zeros(0)
        message = f"the start cannot be evaluated: {error}"
        return result(3, message, empty, empty, empty, 0, None, None, barrier_start)
    mi = g.size
    w = np.ones(mi) if weights is None else np.asarray(weights, dtype=float)
    if w.shape != (mi,) or np.any(w <= 0):
        raise ValueError(f"weights are expected to be {mi} positive numbers")
    lam = np.zeros(c.size)
    if not (np.all(np.isfinite(c)) and np.all(np.isfinite(g))):
        message = "the constraints are not finite at the start"
        return result(3, message, lam, np.zeros(mi), np.ones(mi), 0, c, g, barrier_start)
    unit = float(barrier_scale) if barrier_scale is not None else cost(z)
    unit = unit if unit > 0 else 1.0
    mu_rel = max(float(barrier_start), float(barrier_target))
    s = np.maximum(-g, SLACK_FLOOR)
    y = mu_rel * unit * w / s
    if elastic is not None:
        if not elastic > 0:
            raise ValueError(f"elastic is expected to be a positive penalty, got {elastic!r}")
        mode = _Elastic(float(elastic) * unit * w)
        if barrier_scale is None:
            # the penalty, not the start's cost, is the elastic problem's scale: a barrier at
            # the start's cost leaves the central path next to the penalty's vertex, and the
            # steps there are cut to nothing by the fraction-to-boundary rule
            unit *= float(elastic)
        # every row met with room to spare: v takes up what the slack cannot
        v = np.maximum(g + s, SLACK_FLOOR)
        # the duals consistent with the penalty (y + zeta = rho w at a solution)
        y = np.minimum(y, 0.5 * mode.penalty)
        zeta = mode.penalty - y
    else:
        v = np.zeros(mi)
        zeta = np.zeros(mi)
    rho = 0.0
    last_alpha = 1.0
    use_filter = line_search == "filter"
    theta_start = _infeasibility(c, g, s, v)
    filter_ = _Filter(1e4 * max(1.0, theta_start))
    theta_min = 1e-4 * max(1.0, theta_start)
    delta_w_last = 0.0

    def newton_step(W, rhs_grad, exact: bool):
        delta = 0.0
        while True:
            W_delta = W + delta * diagonal if delta else W
            p, lam_new, lu, failure = _kkt_step(W_delta, A, rhs_grad, c, band)
            if failure is not None or not exact or p @ (W_delta @ p) >= 0.0:
                return p, lam_new, lu, failure
            delta = max(1e-8 * diagonal_size, 10.0 * delta)
            if delta > 1e8 * diagonal_size:
                return None, None, None, "no positive curvature"

    def inertia_corrected_step(W, rhs_grad):
        """The step of ``W + delta_w I`` (and ``-delta_c I`` where the matrix is singular),
        ``delta_w`` by Waechter and Biegler's rule (2006, sec. 3.1, Algorithm IC), the
        inertia told by the determinant's sign and the step's curvature (module docstring,
        "The filter line search")."""
        nonlocal delta_w_last
        delta_w, delta_c = 0.0, 0.0
        while True:
            W_delta = W + delta_w * diagonal if delta_w else W
            p, lam_new, lu, failure = _regularized_kkt_step(W_delta, A, rhs_grad, c, band, delta_c)
            if (
                failure is None
                and p @ (W_delta @ p) >= 0.0
                and _determinant_sign(lu) == (-1.0) ** A.shape[0]
            ):
                if delta_w:
                    delta_w_last = delta_w
                return p, lam_new, lu, None
            if failure is not None and not failure.startswith("singular"):
                return None, None, None, failure
            if failure is not None and delta_c == 0.0:
                delta_c = DELTA_C * mu_rel**KAPPA_C  # A rank deficient, or W singular on it
                continue
            if delta_w == 0.0:
                delta_w = (
                    DELTA_W_FIRST * inertia_unit
                    if delta_w_last == 0.0
                    else max(DELTA_W_LEAST * inertia_unit, KAPPA_W_FALL * delta_w_last)
                )
            else:
                delta_w *= KAPPA_W_FIRST_RISE if delta_w_last == 0.0 else KAPPA_W_RISE
            if delta_w > DELTA_W_MOST * inertia_unit:
                return None, None, None, failure or "no positive curvature"

    def lower_barrier() -> None:
        nonlocal mu_rel, unit
        mu_rel = max(float(barrier_target), min(0.2 * mu_rel, mu_rel**1.5))
        if barrier_scale is None:  # the cost may have risen far above the start's
            unit = max(unit, cost(z))
        filter_.reset()  # a new barrier problem (Waechter and Biegler 2006, sec. 2.3)

    def verdict(step, violation, lam_new, y_full):
        """The convergence test of the step just computed: a result, "lowered" when the
        barrier problem is solved (``mu`` lowered), or None to go on."""
        error = max(step, violation)
        if mu_rel > barrier_target and error <= BARRIER_TOLERANCE * mu_rel:
            lower_barrier()
            return "lowered"
        if mu_rel <= barrier_target and step <= tol and violation <= constraint_tol:
            return result(0, "converged", lam_new, y_full, s, iteration, c, g, mu_rel, v)
        if (
            mode.on
            and mu_rel <= barrier_target
            and step <= 10 * tol
            and violation <= constraint_tol
            and last_alpha < STALLED
        ):
            # the elastic variables of rows met at the barrier's floor stop the steps
            # at the boundary, within ten times the tolerance of the answer
            message = "converged (no further progress)"
            return result(0, message, lam_new, y_full, s, iteration, c, g, mu_rel, v)
        return None

    def filter_search(p, ds, dv, lu, sigma_eff, tau, alpha_max, slope, tiny: bool):
        """``(z, s, v, alpha)`` accepted by the filter (Waechter and Biegler 2006, sec. 2.3,
        Algorithm A steps 5-6, with their second-order correction), or None below
        ``alpha_min``."""
        nonlocal evaluations
        theta = _infeasibility(c, g, s, v)
        phi = _barrier_objective(cost(z), s, v, w, mu, mode)
        # differences in phi at round-off are not told apart (ten machine epsilons of phi)
        noise = 10.0 * np.finfo(float).eps * max(abs(phi), 1.0)
        alpha_min = 0.0 if tiny else _least_step(theta, slope)

        def accepted(point, alpha):
            """Whether the evaluated trial ``point`` passes, and whether by Armijo on phi."""
            theta_t = _infeasibility(point[3], point[4], point[1], point[2])
            phi_t = _barrier_objective(cost(point[0]), point[1], point[2], w, mu, mode)
            if not filter_.acceptable(theta_t, phi_t - noise):
                return False, False, theta_t
            switching = (
                slope < 0.0
                and alpha * (-slope) ** SWITCH_S_PHI > SWITCH_DELTA * theta**SWITCH_S_THETA
            )
            if theta <= theta_min and switching:
                return phi_t <= phi + ETA_PHI * alpha * slope + noise, True, theta_t
            passes = (
                theta_t <= (1.0 - GAMMA_THETA) * theta or phi_t <= phi - GAMMA_PHI * theta + noise
            )
            return passes, False, theta_t

        alpha = alpha_max
        first = True
        while alpha >= alpha_min:
            point = _evaluated(
                (z + alpha * p, s + alpha * ds, v + alpha * dv), values, inequality_values
            )
            evaluations += 1
            if point is not None:
                passes, armijo, theta_t = accepted(point, alpha)
                if passes or tiny:
                    if not armijo:
                        filter_.augment(theta, phi)
                    return (*point[:3], alpha)
                if first and theta_t >= theta:
                    # the second-order correction, repeated while it removes the residual
                    for _ in range(SOC_REPEATS):
                        corrected = _second_order_correction(
                            lu, G, sigma_eff, (1.0 - tau) * s, point
                        )
                        corrected = corrected and _evaluated(corrected, values, inequality_values)
                        evaluations += 1
                        if corrected is None:
                            break
                        passes, armijo, theta_c = accepted(corrected, alpha)
                        if passes:
                            if not armijo:
                                filter_.augment(theta, phi)
                            return (*corrected[:3], alpha)
                        if theta_c > KAPPA_SOC * theta_t:
                            break
                        point, theta_t = corrected, theta_c
            first = False
            alpha *= 0.5
        return None

    def directions(p):
        """``(Gp, dv, ds, y_full, zeta_full, step)`` of the step ``p`` of ``z``."""
        Gp = G @ p
        dv = mode.step(sigma, zeta, v, r, s, w, mu, Gp)
        ds = -r - Gp + dv
        y_full = (mu * w - y * ds) / s
        zeta_full = (mu * w - zeta * dv) / v if mode.on else zeta
        step = float(np.max(np.abs(p) / magnitudes))
        if mode.on:  # v may still move where z does not (rows in parts of their size),
            # by at most its way down to 0 (a v the step would take below it is at round-off)
            moved_v = np.abs(np.maximum(v + dv, 0.0) - v)
            step = max(step, float(np.max(moved_v, initial=0.0)))
        return Gp, dv, ds, y_full, zeta_full, step

    def report(iteration, violation, step, exact):
        say(
            f"interior point {iteration:3d}: J = {cost(z):.10g}, mu {mu_rel:.2g}, "
            f"max residual {violation:.3g}, max g {float(np.max(g, initial=-np.inf)):.3g}, "
            f"step {step:.3g}, last alpha {last_alpha:.3g}"
            + (f", max v {float(np.max(v, initial=0.0)):.3g}" if mode.on else "")
            + (", Lagrangian Hessian" if exact else "")
            + (f", delta_w {delta_w_last:.2g}" if use_filter and exact else "")
        )

    iteration = 0
    while iteration < max_iterations:
        mu = mu_rel * unit
        tau = max(0.99, 1.0 - mu_rel)
        r = g + s - v
        sigma = y / s
        sigma_eff, b = mode.condensed(sigma, zeta, v, r, s, w, mu)
        grad = H @ z + q
        condensed = H_reg + (G.T @ sp.diags(sigma_eff) @ G).tocsc()
        rhs_grad = grad + G.T @ b
        magnitudes = scale(z) if scale is not None else np.ones(nz)
        violation = max(
            float(np.max(np.abs(c), initial=0.0)), float(np.max(np.abs(r), initial=0.0))
        )
        trial = None
        lowered = False
        checked = False
        if use_filter:
            W = condensed
            exact = curvature is not None or inequality_curvature is not None
            if curvature is not None:
                W = W + curvature(z, lam)
            if inequality_curvature is not None:
                W = W + inequality_curvature(z, y)
            p, lam_new, lu, failure = inertia_corrected_step(W.tocsc(), rhs_grad)
            if failure is not None:
                return result(4, failure, lam, y, s, iteration, c, g, mu_rel, v)
            Gp, dv, ds, y_full, zeta_full, step = directions(p)
            report(iteration, violation, step, exact)
            checked = True
            outcome = verdict(step, violation, lam_new, y_full)
            if outcome == "lowered":
                continue
            if outcome is not None:
                return outcome
            alpha_max = fraction_to_boundary(s, ds, tau)
            if mode.on:
                alpha_max = min(alpha_max, fraction_to_boundary(v, dv, tau))
            slope = grad @ p - mu * float(w @ (ds / s))
            if mode.on:
                slope += float(mode.penalty @ dv) - mu * float(w @ (dv / v))
            # a step at round-off of the unknowns is taken without a line search (the
            # filter's tests cannot tell its point from this one)
            tiny = step < 10.0 * np.finfo(float).eps
            trial = filter_search(p, ds, dv, lu, sigma_eff, tau, alpha_max, slope, tiny)
            if trial is not None:  # the multipliers step with z (their eq. 14)
                lam = lam + trial[3] * (lam_new - lam)
        exact = curvature is not None and iteration > 0 and (last_alpha == 1.0 or exact_every_step)
        candidates = []
        if trial is None:
            # the merit line search: the method itself, or the filter's fallback where no step
            # length passes the filter (its Gauss-Newton step, then a fresh filter)
            if exact and not use_filter:
                W_exact = condensed + curvature(z, lam)
                if inequality_curvature is not None:
                    W_exact = W_exact + inequality_curvature(z, y)
                candidates.append((W_exact.tocsc(), True))
            candidates.append((condensed, False))
        for k, (W, is_exact) in enumerate(candidates):
            p, lam_new, lu, failure = newton_step(W, rhs_grad, is_exact)
            if failure is not None:
                if not is_exact:
                    return result(4, failure, lam, y, s, iteration, c, g, mu_rel, v)
                continue
            Gp, dv, ds, y_full, zeta_full, step = directions(p)
            if k == 0 and not checked:
                report(iteration, violation, step, exact)
                outcome = verdict(step, violation, lam_new, y_full)
                if outcome == "lowered":
                    lowered = True
                    break
                if outcome is not None:
                    return outcome
            alpha_max = fraction_to_boundary(s, ds, tau)
            if mode.on:
                alpha_max = min(alpha_max, fraction_to_boundary(v, dv, tau))
            trial_rho = max(
                0.5 * rho,
                1.1
                * max(
                    float(np.max(np.abs(lam_new), initial=0.0)), float(np.max(y_full, initial=0.0))
                ),
            )
            merit_here = _merit(cost(z), s, v, c, g, w, mu, trial_rho, mode)
            slope = (
                grad @ p
                - mu * float(w @ (ds / s))
                - trial_rho * (np.sum(np.abs(c)) + np.sum(np.abs(r)))
            )
            if mode.on:
                slope += float(mode.penalty @ dv) - mu * float(w @ (dv / v))
            alpha = alpha_max
            while alpha >= 1e-10 * alpha_max:
                z_trial, s_trial, v_trial = z + alpha * p, s + alpha * ds, v + alpha * dv
                c_trial = _safe_values(values, z_trial)
                g_trial = _safe_values(inequality_values, z_trial)
                evaluations += 1
                if c_trial is not None and g_trial is not None:
                    bound = merit_here + 1e-4 * alpha * min(slope, 0.0)
                    merit_trial = _merit(
                        cost(z_trial), s_trial, v_trial, c_trial, g_trial, w, mu, trial_rho, mode
                    )
                    if merit_trial <= bound:
                        trial = (z_trial, s_trial, v_trial, alpha)
                        break
                    # a second-order correction of every rejected trial (against the
                    # Maratos effect, which the l1 merit with the large multipliers of a tight
                    # limit suffers at every step length)
                    corrected = _second_order_correction(
                        lu,
                        G,
                        sigma_eff,
                        (1.0 - tau) * s,
                        (z_trial, s_trial, v_trial, c_trial, g_trial),
                    )
                    corrected = corrected and _evaluated(corrected, values, inequality_values)
                    evaluations += 1
                    if (
                        corrected is not None
                        and _merit(cost(corrected[0]), *corrected[1:], w, mu, trial_rho, mode)
                        <= bound
                    ):
                        trial = (*corrected[:3], alpha)
                        break
                if is_exact:
                    break  # the Lagrangian Hessian's step is taken in full, or not at all
                alpha *= 0.5
            if trial is not None:
                lam, rho = lam_new, trial_rho
                if use_filter:
                    filter_.reset()  # the merit's point need not pass the old filter
                    say(
                        f"interior point {iteration:3d}: the filter's fallback, "
                        f"alpha {trial[3]:.3g}"
                    )
                break
        if lowered:
            continue
        iteration += 1
        if trial is None:
            if step <= 10 * tol and violation <= 10 * constraint_tol and mu_rel <= barrier_target:
                message = "converged (no further decrease)"
                return result(0, message, lam_new, y_full, s, iteration, c, g, mu_rel, v)
            if mu_rel > barrier_target and violation <= BARRIER_TOLERANCE * mu_rel:
                # feasible to the barrier problem's tolerance and no decrease the merit can
                # tell from round-off (its terms, at the cost's scale, hide steps this small):
                # the barrier problem is solved as far as it can be
                lower_barrier()
                continue
            return result(2, "the line search failed", lam, y, s, iteration, c, g, mu_rel, v)
        z, s, v, alpha = trial
        last_alpha = alpha  # a step cut by the fraction-to-boundary rule is not a full one
        # the duals: their own fraction-to-boundary step, then kept near mu w / s
        alpha_y = fraction_to_boundary(y, y_full - y, tau)
        if mode.on:
            alpha_y = min(alpha_y, fraction_to_boundary(zeta, zeta_full - zeta, tau))
            zeta = zeta + alpha_y * (zeta_full - zeta)
        y = y + alpha_y * (y_full - y)
        c, A = constraints(z)
        g, G = inequalities(z)
        evaluations += 1
        s = np.maximum(s, v - g)  # a slack below the margin: raised to it
        target = mu * w / s
        y = np.clip(y, target / DUAL_SPREAD, target * DUAL_SPREAD)
        if mode.on:
            target = mu * w / v
            zeta = np.clip(zeta, target / DUAL_SPREAD, target * DUAL_SPREAD)
    return result(
        1, f"no convergence in {max_iterations} iterations", lam, y, s, iteration, c, g, mu_rel, v
    )
