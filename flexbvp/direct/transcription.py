"""A trapezoidal direct transcription of the reduced optimal-control problem.

On a mesh ``t_0 = 0 < t_1 < ... < t_K = tf`` (``h_k = t_(k+1) - t_k``) the unknowns are the
states and controls at the nodes, ``w_k = [x_k; u_k]``, and the NLP is

    minimise    sum_k c_k L(x_k, u_k),   L = x^T Q x + u^T R u   (eq. 13 of the paper)
    subject to  x_0 = x0,
                x_(k+1) - x_k - h_k/2 (f_k + f_(k+1)) = 0,   k = 0..K-1   (the defects)
                x_K[i] = value   for every state fixed at tf,

with ``f_k = f(t_k, x_k, u_k)`` the reduced dynamics (eq. 8) and ``c_k`` the trapezoid weights
(``h_0/2, (h_0 + h_1)/2, ..., h_(K-1)/2``). The reduced dynamics, not the joint coordinates with
the task as a path constraint, is what is transcribed: in the joint coordinates the trapezoid
rule cancels a sawtooth mode of the dependent accelerations and the KKT matrix is nearly
singular. The cost is quadratic with a constant Hessian, which :func:`flexbvp.direct.sqp.sqp`
uses as a constrained Gauss-Newton far from the solution, adding the exact constraint
curvature (:meth:`Transcription.curvature`) near it.

**Costates** (the hybrid approach of von Stryk and Bulirsch). With the Lagrangian written as
``J + sum nu_k^T defect_k + mu_0^T (x_0 - x0) + mu_f^T (x_K - final)``, stationarity in an
interior ``x_k`` reads

    (nu_k - nu_(k-1)) / h = L_x - f_x^T (nu_(k-1) + nu_k) / 2,

a trapezoidal discretisation of Pontryagin's ``lambda' = -L_x - f_x^T lambda`` (eq. 19) for
``lambda = -nu``: ``-nu_k`` approximates the costate at the midpoint of interval ``k``. At the
ends the boundary multipliers give it: ``lambda(0) = -mu_0`` and ``lambda(tf) = mu_f`` in the
fixed components, 0 in the free ones (eq. 23). Stationarity in ``u_k`` is then the discrete
control law ``u_k = -R^{-1} f_u^T lambda_k / 2`` (eq. 21) with the node value
``lambda_k = -(h_(k-1) nu_(k-1) + h_k nu_k) / (h_(k-1) + h_k)``. See docs/solver.md.

**The indirect method's guess** (:meth:`DirectSolution.bvp_guess`). The law divides by R: at
the paper's ``R = 1e-6`` an error of ``1e-6`` in ``f_u^T lambda`` moves ``u`` by one. The
interior estimates satisfy it (it is the discrete stationarity in ``u_k``), but at ``t = 0``
the law holds for ``-nu_0``, not for ``lambda_0 = -mu_0``, which differs by ``O(h)``: on a
three-link arm (28 components, joint-velocity objective, 100 intervals) the law at ``-mu_0``
gave ``|u| = 1783`` where the direct control is 0.49, and the indirect refinement started from
it failed in one Newton iteration. So the guess's costates are the estimates changed, at every
node but the last (where ``lambda(tf)`` is the boundary condition), by the least amount that
makes the law give the direct control; in the interior that change is at round-off.
"""

from __future__ import annotations

import functools
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .dynamics import DirectProblem, dynamics_and_jacobians, weighted_curvature
from .inequalities import TranscribedLimits
from .interior_point import interior_point
from .sqp import sqp


def trapezoid_weights(t: np.ndarray) -> np.ndarray:
    """The trapezoid rule's weights on the nodes ``t``, shape (m,)."""
    h = np.diff(t)
    weights = np.zeros(t.size)
    weights[:-1] += h / 2
    weights[1:] += h / 2
    return weights


def _sparse_index_type(entries: int, size: int) -> type:
    """The index type SciPy gives a sparse matrix of ``entries`` stored entries and ``size``
    rows or columns: int32 while they fit. Index arrays made of it are taken as they are; others
    are searched for their largest value and converted at every construction."""
    return np.int32 if max(entries, size) <= np.iinfo(np.int32).max else np.int64


class Transcription:
    """The NLP of the module docstring on the mesh ``t`` for ``problem`` at weight ``R_scale R``.

    The unknown vector ``z`` holds ``w_k = [x_k; u_k]`` node after node (shape ``(m (N + nu),)``),
    so that the constraint Jacobian is block-banded.

    Parameters
    ----------
    problem : DirectProblem
    t : ndarray, shape (m,)
        Increasing, from 0 to ``problem.t_final``.
    R_scale : float
        The control weight used is ``R_scale * problem.R``.
    """

    def __init__(self, problem: DirectProblem, t: np.ndarray, R_scale: float = 1.0) -> None:
        t = np.asarray(t, dtype=float)
        if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
            raise ValueError("t is expected to be an increasing mesh of at least 2 nodes")
        tf = float(problem.t_final)
        if abs(t[0]) > 1e-12 * tf or abs(t[-1] - tf) > 1e-9 * tf:
            raise ValueError(
                f"t is expected to run from 0 to t_final = {tf:g}, got {t[0]:g}..{t[-1]:g}"
            )
        self.problem = problem
        self.t = t
        self.h = np.diff(t)
        self.R_scale = float(R_scale)
        self.Q = np.asarray(problem.Q, dtype=float)
        self.R = self.R_scale * np.asarray(problem.R, dtype=float)
        self.N = self.Q.shape[0]
        self.nu = self.R.shape[0]
        self.m = t.size
        self.final = dict(problem.final)
        self.weights = trapezoid_weights(t)
        self.hessian = self._cost_hessian()
        self._structure = self._jacobian_structure()

    # layout ---------------------------------------------------------------------------------
    @property
    def width(self) -> int:
        """Unknowns per node, ``N + nu``."""
        return self.N + self.nu

    def pack(self, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """``z`` from ``x`` shape (N, m) and ``u`` shape (nu, m)."""
        return np.vstack([x, u]).T.ravel()

    def unpack(self, z: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``x`` shape (N, m) and ``u`` shape (nu, m) from ``z``."""
        w = z.reshape(self.m, self.width).T
        return w[: self.N], w[self.N :]

    # cost -----------------------------------------------------------------------------------
    def _cost_hessian(self) -> sp.csc_matrix:
        block = 2.0 * np.block(
            [[self.Q, np.zeros((self.N, self.nu))], [np.zeros((self.nu, self.N)), self.R]]
        )
        return sp.block_diag([c * block for c in self.weights], format="csc")

    def cost(self, z: np.ndarray) -> float:
        """``sum_k c_k L(x_k, u_k) = 1/2 z^T H z``."""
        return float(0.5 * z @ (self.hessian @ z))

    def cost_split(self, z: np.ndarray) -> dict:
        """The trapezoid sums of ``x^T Q x`` and ``u^T R u`` and their total."""
        x, u = self.unpack(z)
        state = float(self.weights @ np.einsum("im,ij,jm->m", x, self.Q, x))
        control = float(self.weights @ np.einsum("im,ij,jm->m", u, self.R, u))
        return {"total": state + control, "state": state, "control": control}

    # constraints ----------------------------------------------------------------------------
    @property
    def num_constraints(self) -> int:
        return self.N * self.m + len(self.final)

    def _values_from(self, x: np.ndarray, f: np.ndarray) -> np.ndarray:
        defects = x[:, 1:] - x[:, :-1] - 0.5 * self.h * (f[:, :-1] + f[:, 1:])
        end = np.array([x[i, -1] - v for i, v in self.final.items()])
        return np.concatenate([x[:, 0] - self.problem.x0, defects.T.ravel(), end])

    def constraint_values(self, z: np.ndarray) -> np.ndarray:
        """The constraints (initial state, defects node after node, final states), shape (mc,).

        May raise :class:`flexbvp.exceptions.SingularReductionError` from ``f``.
        """
        x, u = self.unpack(z)
        return self._values_from(x, self.problem.state_derivative(self.t, x, u))

    def _jacobian_structure(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        N, w, K = self.N, self.width, self.m - 1
        # defect k: rows N + k N + i; columns of w_k and of w_(k+1)
        rows = N + np.arange(K)[:, None, None] * N + np.arange(N)[None, :, None]
        cols = np.arange(K)[:, None, None] * w + np.arange(w)[None, None, :]
        rows = np.broadcast_to(rows, (K, N, w))
        cols = np.broadcast_to(cols, (K, N, w))
        row_index = np.concatenate([rows.ravel(), rows.ravel()])
        col_index = np.concatenate([cols.ravel(), (cols + w).ravel()])
        return row_index, col_index, np.arange(N)

    def constraints(self, z: np.ndarray) -> tuple[np.ndarray, sp.csr_matrix]:
        """Values and the sparse Jacobian ``A`` shape (mc, m (N + nu))."""
        x, u = self.unpack(z)
        f, f_x, f_u = dynamics_and_jacobians(self.problem, self.t, x, u)
        N, w, K = self.N, self.width, self.m - 1
        df = np.concatenate([f_x, f_u], axis=2)  # (m, N, N + nu)
        half_h = 0.5 * self.h[:, None, None]
        eye = np.zeros((N, w))
        eye[:, :N] = np.eye(N)
        left = -eye[None] - half_h * df[:-1]
        right = eye[None] - half_h * df[1:]
        data = np.concatenate([left.ravel(), right.ravel(), np.ones(N), np.ones(len(self.final))])
        order, indices, indptr = self._csr_structure
        A = sp.csr_matrix((data[order], indices, indptr), shape=(self.num_constraints, self.m * w))
        del K
        return self._values_from(x, f), A

    @functools.cached_property
    def _csr_structure(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The Jacobian's entries as :meth:`constraints` lists them put in CSR order (each
        position once), their column indices and the row pointers: the mesh's pattern, sorted
        once rather than at every evaluation."""
        row_index, col_index, initial = self._structure
        final_rows = self.N * self.m + np.arange(len(self.final))
        final_cols = (self.m - 1) * self.width + np.array(list(self.final), dtype=int)
        rows = np.concatenate([row_index, initial, final_rows])
        cols = np.concatenate([col_index, initial, final_cols])
        order = np.lexsort((cols, rows))
        indptr = np.concatenate([[0], np.cumsum(np.bincount(rows, minlength=self.num_constraints))])
        index = _sparse_index_type(indptr[-1], self.m * self.width)
        return order, cols[order].astype(index), indptr.astype(index)

    @functools.cached_property
    def _curvature_structure(self) -> tuple[np.ndarray, np.ndarray]:
        """The row indices and column pointers of the block-diagonal curvature (CSC), one
        dense ``w x w`` block per node: the mesh's pattern, built once."""
        m, w = self.m, self.width
        index = _sparse_index_type(m * w * w, m * w)
        rows = np.arange(m * w, dtype=index).reshape(m, 1, w)
        indices = np.broadcast_to(rows, (m, w, w)).ravel()
        indptr = np.arange(0, m * w * w + 1, w, dtype=index)
        return indices, indptr

    def curvature(self, z: np.ndarray, multipliers: np.ndarray) -> sp.csc_matrix:
        """``sum_k nu_k^T d^2 defect_k / dz^2``: the constraint part of the Lagrangian Hessian.

        Node ``k`` carries ``omega_k^T f_k`` with ``omega_k = -(h_(k-1) nu_(k-1) + h_k nu_k) / 2``.
        """
        x, u = self.unpack(z)
        nu = multipliers[self.N : self.N * self.m].reshape(self.m - 1, self.N).T
        omega = np.zeros((self.N, self.m))
        omega[:, :-1] -= 0.5 * self.h * nu
        omega[:, 1:] -= 0.5 * self.h * nu
        blocks = weighted_curvature(self.problem, self.t, x, u, omega)
        # block-diagonal CSC from the dense (m, w, w) blocks: column j of block k holds rows
        # k w .. k w + w - 1 (a tenth of the time of sp.block_diag, which goes through COO)
        m, w = blocks.shape[0], blocks.shape[1]
        indices, indptr = self._curvature_structure
        data = np.swapaxes(blocks, 1, 2).ravel()
        return sp.csc_matrix((data, indices, indptr), shape=(m * w, m * w))

    # costates -------------------------------------------------------------------------------
    def costates(self, multipliers: np.ndarray) -> np.ndarray:
        """Costate estimates at the nodes from the NLP multipliers (module docstring), (N, m)."""
        N, m = self.N, self.m
        mu_0 = multipliers[:N]
        nu = multipliers[N : N * m].reshape(m - 1, N).T  # (N, K): one column per interval
        mu_f = multipliers[N * m :]
        lam = np.empty((N, m))
        h = self.h
        lam[:, 1:-1] = -(h[:-1] * nu[:, :-1] + h[1:] * nu[:, 1:]) / (h[:-1] + h[1:])
        lam[:, 0] = -mu_0
        lam[:, -1] = 0.0
        for j, (i, _) in enumerate(self.final.items()):
            lam[i, -1] = mu_f[j]
        return lam

    def midpoint_costates(self, multipliers: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """``(t_(k+1/2), -nu_k)``: the estimates at the interval midpoints, shapes (K,), (N, K)."""
        N, m = self.N, self.m
        nu = multipliers[N : N * m].reshape(m - 1, N).T
        return 0.5 * (self.t[:-1] + self.t[1:]), -nu

    def kkt_order(self) -> np.ndarray:
        """The KKT unknowns ``[z; multipliers]`` node after node: the initial constraints, then
        for each node its unknowns and the defect of the interval after it, then the final
        constraints. In that order the KKT matrix is a band of half-width ``N + nu + N - 1``
        (a defect ties the unknowns of its two nodes; the cost and the curvature are blocks of
        one node), whatever the number of nodes (:func:`flexbvp.direct.sqp.sqp`)."""
        N, w, m = self.N, self.width, self.m
        nz = m * w
        node = np.arange(w)[None, :] + w * np.arange(m)[:, None]  # (m, w)
        defect = nz + N + np.arange(N)[None, :] + N * np.arange(m)[:, None]  # (m, N); last: none
        per_node = np.concatenate([node, defect], axis=1)
        per_node[-1, w:] = -1
        order = np.concatenate(
            [nz + np.arange(N), per_node.ravel(), nz + N * m + np.arange(len(self.final))]
        )
        return order[order >= 0]

    def variable_scale(self, z: np.ndarray) -> np.ndarray:
        """Per-variable magnitudes for the step test: ``max_k |w_k[j]|``, floored."""
        w = np.abs(z.reshape(self.m, self.width))
        size = np.max(w, axis=0)
        floor = max(1e-12, 1e-8 * float(np.max(size)))
        return np.tile(np.maximum(size, floor), self.m)


@dataclass
class DirectSolution:
    """The result of :func:`solve_direct`.

    Attributes
    ----------
    t : ndarray, shape (m,)
    x : ndarray, shape (N, m)
    u : ndarray, shape (nu, m)
    cost : float
        The trapezoid sum of ``L``: the discrete cost.
    cost_split : dict
        ``total``, ``state`` and ``control`` parts.
    success : bool
    status : int
        As :class:`flexbvp.direct.sqp.SQPResult`.
    message : str
    iterations : int
    time_s : float
    multipliers : ndarray, shape (mc,)
    R_scale : float
    start : str
        How the start was made (``coasting``, ``rest``, ``random-<seed>``, ``given``).
    limits : TranscribedLimits or None
        The inequalities solved with (:func:`solve_direct`'s ``limits``), None without.
    limit_multipliers : ndarray, shape (limits.num_inequalities,)
        Their multipliers ``y >= 0`` (empty without limits): the Lagrangian is
        ``J + multipliers^T c + y^T g``.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    cost: float
    cost_split: dict
    success: bool
    status: int
    message: str
    iterations: int
    time_s: float
    multipliers: np.ndarray
    R_scale: float
    transcription: Transcription = field(repr=False)
    start: str = "given"
    limits: TranscribedLimits | None = field(default=None, repr=False)
    limit_multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)

    @property
    def time(self) -> float:
        """Seconds of the SQP."""
        return self.time_s

    def costates(self) -> np.ndarray:
        """Estimates of Pontryagin's ``lambda`` on the mesh, shape (N, m) (module docstring)."""
        return self.transcription.costates(self.multipliers)

    def bvp_guess(self) -> tuple[np.ndarray, np.ndarray]:
        """``(t, y = [x; lambda])`` for ``flexbvp.solve(problem, guess=...)``: the states, and
        the costate estimates made consistent with the control (module docstring, "The
        indirect method's guess")."""
        lam = self.costates()
        nodes = np.arange(self.t.size - 1)
        if self.limits is not None:
            # where a limit binds, the law is the limited one: the estimates already give the
            # direct control there (the discrete stationarity in u_k holds with the limits'
            # multipliers), and the unconstrained law's change would undo that
            nodes = nodes[~self.binding_nodes()[:-1]]
        lam[:, nodes] = consistent_costates(
            self.transcription.problem,
            self.t[nodes],
            self.x[:, nodes],
            self.u[:, nodes],
            lam[:, nodes],
            self.transcription.R,
        )
        return self.t.copy(), np.vstack([self.x, lam])

    def binding_nodes(self, threshold: float = 1e-4) -> np.ndarray:
        """Whether some limit binds at each node, shape (m,): a multiplier above ``threshold``
        times the cost and the node's share of the time (the last barrier parameter leaves the
        inactive rows' multipliers orders of magnitude below). All False without limits."""
        if self.limits is None:
            return np.zeros(self.t.size, dtype=bool)
        weights = self.limits.node_weights()
        y = self.limit_multipliers > threshold * abs(self.cost) * weights
        return y.reshape(self.t.size, self.limits.count).any(axis=1)


def consistent_costates(problem, t, x, u, lam, R) -> np.ndarray:
    """``lam`` (N, m) changed by the least amount (in the 2-norm, at each point) that makes the
    control law ``u = -R^{-1} f_u^T lam / 2`` (eq. 21) give ``u`` (nu, m) at ``x`` (N, m).

    Where a control does not act on the dynamics (``f_u`` rank-deficient) no costate can give
    it: the pseudo-inverse then makes the law as close as it can in the other controls."""
    _, _, f_u = dynamics_and_jacobians(problem, t, x, u)  # (m, N, nu)
    lam_points = np.asarray(lam, dtype=float).T
    miss = np.einsum("mnv,mn->mv", f_u, lam_points) + 2.0 * np.asarray(u, dtype=float).T @ R.T
    gram = np.einsum("mnv,mnw->mvw", f_u, f_u)
    step = np.einsum("mvw,mw->mv", np.linalg.pinv(gram, hermitian=True), miss)
    return (lam_points - np.einsum("mnv,mv->mn", f_u, step)).T


def solve_direct(
    problem: DirectProblem,
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    *,
    R_scale: float = 1.0,
    tol: float = 1e-8,
    constraint_tol: float = 1e-10,
    max_iterations: int | None = None,
    regularization: float = 0.0,
    hessian: str = "exact",
    start: str = "given",
    limits=None,
    barrier_target: float = 1e-10,
    elastic: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> DirectSolution:
    """Solve the trapezoidal transcription on the mesh ``t`` from the start ``x, u``.

    Parameters
    ----------
    problem : DirectProblem
        E.g. ``planning.ocp``; see :class:`flexbvp.direct.dynamics.DirectProblem`.
    t : ndarray, shape (m,)
        The mesh, from 0 to ``problem.t_final``.
    x : ndarray, shape (N, m)
    u : ndarray, shape (nu, m)
        The start on the mesh; it need not satisfy the dynamics.
    R_scale : float
        Solve at control weight ``R_scale * R``.
    hessian : {"exact", "gauss-newton"}
        ``exact``: Gauss-Newton steps, and the Lagrangian Hessian (the cost's plus the constraint
        curvature of :meth:`Transcription.curvature`) after full steps;
        ``gauss-newton``: the cost's Hessian alone (converges linearly, slowly on problem 1).
    tol, constraint_tol, max_iterations, regularization
        Passed to :func:`flexbvp.direct.sqp.sqp` (or the interior point); ``tol`` is relative to
        each unknown's magnitude along the start. ``max_iterations`` defaults to 200, 500 with
        ``limits`` (a tight limit's start, far beyond it, takes a few hundred).
    start : str
        A label kept in the result.
    limits : sequence of LimitItem, optional
        Limits imposed at every node (:class:`flexbvp.direct.inequalities.TranscribedLimits`),
        e.g. ``planning.ocp.items`` of a problem with ``limits:``: then the NLP is solved by
        :func:`flexbvp.direct.interior_point.interior_point` (the same Hessians, the barrier
        scaled by the start's cost and driven down to ``barrier_target``), from a start that
        need not keep them. A torque limit needs ``problem`` to be the arm's limited problem.
    barrier_target : float
        With ``limits``: the last barrier parameter, relative to the start's cost.
    elastic : float, optional
        With ``limits``: the interior point's elastic mode at this penalty, relative to the
        start's cost (:func:`flexbvp.direct.interior_point.interior_point`): the limits may be
        left, at a cost, and the plan is the least-violating one where they cannot be kept.
    progress : callable, optional
    """
    if hessian not in ("exact", "gauss-newton"):
        raise ValueError(f"hessian is expected to be 'exact' or 'gauss-newton', got {hessian!r}")
    nlp = Transcription(problem, t, R_scale)
    x = np.asarray(x, dtype=float)
    u = np.asarray(u, dtype=float)
    if x.shape != (nlp.N, nlp.m) or u.shape != (nlp.nu, nlp.m):
        raise ValueError(
            f"x and u are expected to have shapes {(nlp.N, nlp.m)} and {(nlp.nu, nlp.m)}, "
            f"but actually have {x.shape} and {u.shape}"
        )
    z0 = nlp.pack(x, u)
    transcribed = TranscribedLimits(nlp, limits) if limits else None
    if max_iterations is None:
        max_iterations = 200 if transcribed is None else 500
    common = dict(
        scale=nlp.variable_scale,
        tol=tol,
        constraint_tol=constraint_tol,
        max_iterations=max_iterations,
        regularization=regularization,
        curvature=nlp.curvature if hessian == "exact" else None,
        kkt_order=nlp.kkt_order(),
        progress=progress,
    )
    if transcribed is not None:
        outcome = interior_point(
            nlp.hessian,
            nlp.constraints,
            nlp.constraint_values,
            transcribed.jacobian,
            transcribed.values,
            z0,
            weights=transcribed.node_weights(),
            inequality_curvature=transcribed.curvature if hessian == "exact" else None,
            barrier_target=barrier_target,
            elastic=elastic,
            **common,
        )
        limit_multipliers = outcome.inequality_multipliers
    else:
        outcome = sqp(nlp.hessian, nlp.constraints, nlp.constraint_values, z0, **common)
        limit_multipliers = np.zeros(0)
    x_opt, u_opt = nlp.unpack(outcome.z)
    split = nlp.cost_split(outcome.z)
    multipliers = outcome.multipliers
    if multipliers.size != nlp.num_constraints:
        multipliers = np.zeros(nlp.num_constraints)
    return DirectSolution(
        t=nlp.t,
        x=x_opt,
        u=u_opt,
        cost=split["total"],
        cost_split=split,
        success=outcome.success,
        status=outcome.status,
        message=outcome.message,
        iterations=outcome.iterations,
        time_s=outcome.time_s,
        multipliers=multipliers,
        R_scale=nlp.R_scale,
        transcription=nlp,
        start=start,
        limits=transcribed,
        limit_multipliers=limit_multipliers,
    )
