"""The least-peak plan of limits too tight to be met: the smallest excess a motion needs.

For the limits ``j`` that cannot be kept (each side of a limit one row per node of
:class:`flexbvp.direct.inequalities.TranscribedLimits`, ``g(w_k) <= 0`` in parts of the limit's
size), the NLP of the trapezoidal transcription (:mod:`flexbvp.direct.transcription`) with one
more unknown per limit, its **peak** ``p_j`` (in parts of the limit's size, shared by its
sides):

    minimise    sum_j p_j + delta J(z) / J_0
    subject to  the transcription's constraints (the dynamics, the ends),
                g(w_k) - p_j <= 0,   -p_j <= 0      at every node, for each side of limit j,
                g(w_k) <= 0                         at every node, for every other limit.

At a solution ``p_j`` is the limit's largest excess over the motion (zero where it is kept),
and the cost the sum of those peaks: with one limit, its least peak, the smallest bound a motion
along the task can keep (``min b s.t. |tau_2| <= b``). With several, a limit is given up only
where that lowers the others' peaks by more, each in parts of its size (the linear cost is an
exact penalty across the limits: a limit that can be kept at a price below one size of
another's peak is kept). The problem's own cost ``J``, weighted by ``delta``
(:data:`COST_SHARES`, driven down) relative to the start's ``J_0``, only chooses among the plans
of least peak; the optimum at the peaks found is the next solve's
(:func:`flexbvp.search.least_violation.least_peak_plan`).

**One copy of each peak per node.** ``p_j`` bounds every node's row, and one unknown shared by
every row would fill the band of the KKT matrix. As :mod:`flexbvp.direct.free_time` does with
``sigma = sqrt(tf)``, each node holds its own copy ``p_(j,k)``, and the equalities ``p_(j,k+1) -
p_(j,k) = 0`` join them: every row then touches one node's unknowns, its curvature is block
diagonal, and the band LU of :func:`flexbvp.direct.sqp.sqp` solves the system (one more
row and column per node and peak: the elimination of a bordered solve, done within the band).
The cost's peak term is ``sum_k (c_k / tf) p_(j,k)``, the trapezoid mean of the copies (equal
to ``p_j`` when they agree): every copy then has the same share of the cost, whatever the mesh.

**The solver** is :func:`flexbvp.direct.interior_point.interior_point` with its linear cost
term ``q``: the peaked rows always have a strictly feasible interior (the peak takes up any
excess), so the start may be any plan (the unconstrained optimum); the barrier is scaled by one
size of excess (the cost's unit). The rows' curvature is the limits' own: the peaks enter
linearly. Its line search is the l1 merit's by default; ``line_search="filter"`` takes the
interior point's filter line search with inertia correction instead (Waechter and Biegler
2006): on problem 1 under ``|tau_2| <= 0.05`` N m it converges at every cost share from every
start measured, where the merit's stalls, but from the unconstrained optimum at a higher least
peak (``benchmarks/results/joint2_edge.md``; docs/solver.md, "Two line searches"). The
search's least-peak plan takes the filter first, the merit where the filter converges at no
cost share (:data:`flexbvp.search.least_violation.PEAK_LINE_SEARCHES`).
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
import scipy.sparse as sp

from .inequalities import TranscribedLimits
from .interior_point import interior_point
from .transcription import DirectSolution, Transcription

__all__ = ["COST_SHARES", "LeastPeakSolution", "PeakTranscription", "solve_least_peak"]

#: ``delta``: the problem's cost in the least-peak NLP, relative to the start's. Small, so that
#: the peak found is the least one to well within the mesh's accuracy: the cost rises without
#: limit toward the least peak (the bound's multiplier is its slope), and the peak found lies
#: where that slope reaches ``J_0 / delta`` per size of excess.
COST_SHARES = (1e-2, 1e-4, 1e-6)
#: The step test of each solve, on the peaks alone (in sizes): the peak found is the bound
#: reported, not the plan written, which the direct method at the bounds found solves again.
PEAK_TOLERANCE = 1e-6
#: The start's peaks lie this far (in sizes) beyond the start's largest excess.
START_ROOM = 1e-2


class PeakTranscription:
    """The NLP of the module docstring: ``transcription`` with a peak on each limit of
    ``limits`` listed in ``peaked`` (LimitItems among ``limits.items``), shared by its sides.

    The unknowns are ``[w_k; p_k]`` node after node (``w_k = [x_k; u_k]``, ``p_k`` the node's
    copies of the peaks, in the order of ``peaked``).
    """

    def __init__(
        self,
        transcription: Transcription,
        limits: TranscribedLimits,
        peaked,
        cost_share: float,
    ) -> None:
        self.items = tuple(peaked)
        if not self.items or any(item not in limits.items for item in self.items):
            raise ValueError("peaked is expected to list some of the limits' items")
        self.nlp, self.limits = transcription, limits
        # each limit row's peak (-1: a limit kept as asked)
        self.row_peak = np.array(
            [self.items.index(r.item) if r.item in self.items else -1 for r in limits.rows]
        )
        self.n = len(self.items)
        self.m, self.physical_width = transcription.m, transcription.width
        self.width = self.physical_width + self.n
        m, W, n = self.m, self.physical_width, self.n
        # z = select @ z_peak: the transcription's unknowns among these
        columns = (np.arange(m)[:, None] * self.width + np.arange(W)[None, :]).ravel()
        self.select = sp.csr_matrix(
            (np.ones(m * W), (np.arange(m * W), columns)), shape=(m * W, m * self.width)
        )
        self.peak_columns = np.arange(m)[:, None] * self.width + W + np.arange(n)[None, :]
        self.hessian = (cost_share * (self.select.T @ transcription.hessian @ self.select)).tocsc()
        share = transcription.weights / float(transcription.t[-1] - transcription.t[0])
        self.linear = np.zeros(m * self.width)
        self.linear[self.peak_columns] = share[:, None]
        self._peak_jacobian = self._peak_rows()
        self._links = self._link_rows()

    # layout ---------------------------------------------------------------------------------
    def pack(self, z: np.ndarray, peaks: np.ndarray) -> np.ndarray:
        """The unknowns from the transcription's ``z`` and the peaks (n,)."""
        out = self.select.T @ z
        out[self.peak_columns] = np.asarray(peaks, dtype=float)[None, :]
        return out

    def physical(self, z_peak: np.ndarray) -> np.ndarray:
        return self.select @ z_peak

    def peaks(self, z_peak: np.ndarray) -> np.ndarray:
        """The peaks, their copies' mean (shape (n,))."""
        return np.mean(z_peak[self.peak_columns], axis=0)

    # constraints ----------------------------------------------------------------------------
    def _link_rows(self) -> sp.csr_matrix:
        """``p_(j,k+1) - p_(j,k)``, interval after interval, shape ((m - 1) n, m width)."""
        m, n = self.m, self.n
        rows = np.arange((m - 1) * n)
        left = self.peak_columns[:-1].ravel()
        right = self.peak_columns[1:].ravel()
        return sp.csr_matrix(
            (
                np.concatenate([-np.ones(rows.size), np.ones(rows.size)]),
                (np.concatenate([rows, rows]), np.concatenate([left, right])),
            ),
            shape=(rows.size, m * self.width),
        )

    def constraint_values(self, z_peak: np.ndarray) -> np.ndarray:
        return np.concatenate(
            [self.nlp.constraint_values(self.physical(z_peak)), self._links @ z_peak]
        )

    def constraints(self, z_peak: np.ndarray):
        c, A = self.nlp.constraints(self.physical(z_peak))
        return (
            np.concatenate([c, self._links @ z_peak]),
            sp.vstack([A @ self.select, self._links], format="csr"),
        )

    def curvature(self, z_peak: np.ndarray, multipliers: np.ndarray) -> sp.csc_matrix:
        own = self.nlp.curvature(self.physical(z_peak), multipliers[: self.nlp.num_constraints])
        return (self.select.T @ own @ self.select).tocsc()

    # inequalities ---------------------------------------------------------------------------
    def _peak_rows(self) -> sp.csr_matrix:
        """The peaks' part of every row: ``-p_j`` in each peaked limit row, then the rows
        ``-p_(j,k) <= 0``; shape ((count + n) m, m width)."""
        m, count, n = self.m, self.limits.count, self.n
        on = self.row_peak >= 0
        limit_rows = (np.arange(m)[:, None] * count + np.arange(count)[None, :])[:, on]
        limit_columns = self.peak_columns[:, self.row_peak[on]]
        sign_rows = m * count + np.arange(m * n)
        return sp.csr_matrix(
            (
                -np.ones(limit_rows.size + m * n),
                (
                    np.concatenate([limit_rows.ravel(), sign_rows]),
                    np.concatenate([limit_columns.ravel(), self.peak_columns.ravel()]),
                ),
            ),
            shape=((count + n) * m, m * self.width),
        )

    def inequality_values(self, z_peak: np.ndarray) -> np.ndarray:
        g = self.limits.values(self.physical(z_peak))
        return np.concatenate([g, np.zeros(self.m * self.n)]) + self._peak_jacobian @ z_peak

    def inequalities(self, z_peak: np.ndarray):
        g, G = self.limits.jacobian(self.physical(z_peak))
        G_peak = sp.vstack(
            [G @ self.select, sp.csr_matrix((self.m * self.n, self.m * self.width))], format="csr"
        )
        values = np.concatenate([g, np.zeros(self.m * self.n)]) + self._peak_jacobian @ z_peak
        return values, (G_peak + self._peak_jacobian).tocsr()

    def inequality_curvature(self, z_peak: np.ndarray, multipliers: np.ndarray) -> sp.csc_matrix:
        own = self.limits.curvature(
            self.physical(z_peak), multipliers[: self.m * self.limits.count]
        )
        return (self.select.T @ own @ self.select).tocsc()

    def inequality_weights(self) -> np.ndarray:
        """Each row's share of the time (the barrier's weights, as the limits' own)."""
        share = self.nlp.weights / float(self.nlp.t[-1] - self.nlp.t[0])
        return np.concatenate([self.limits.node_weights(), np.repeat(share, self.n)])

    # the solver's helpers -------------------------------------------------------------------
    def variable_scale(self, z_peak: np.ndarray) -> np.ndarray:
        """The magnitudes of the step test: one size of excess for the peaks, infinite for
        ``w`` (the test counts the peaks only: the plan among those of least peak is left to
        the second term, whose curvature is tiny, and is solved again at the peaks found)."""
        out = np.full(self.m * self.width, np.inf)
        out[self.peak_columns] = 1.0
        return out

    def kkt_order(self) -> np.ndarray:
        """As :meth:`flexbvp.direct.transcription.Transcription.kkt_order`, each node's peaks
        after its ``w_k`` and each interval's links after its defect: a band of half-width
        at most ``width + N + n - 1`` (``width = N + nu + n``)."""
        N, m, n, W = self.nlp.N, self.m, self.n, self.width
        nz = m * W
        mc = self.nlp.num_constraints
        node = np.arange(W)[None, :] + W * np.arange(m)[:, None]
        defect = nz + N + np.arange(N)[None, :] + N * np.arange(m)[:, None]
        link = nz + mc + np.arange(n)[None, :] + n * np.arange(m)[:, None]
        per_node = np.concatenate([node, defect, link], axis=1)
        per_node[-1, W:] = -1
        final = nz + N * m + np.arange(len(self.nlp.final))
        order = np.concatenate([nz + np.arange(N), per_node.ravel(), final])
        return order[order >= 0]


@dataclass
class LeastPeakSolution:
    """The result of :func:`solve_least_peak`.

    Attributes
    ----------
    t, x, u : ndarray
        The plan on the mesh, shapes (m,), (N, m), (nu, m).
    peaks : dict
        ``{item: p}``: each peaked limit's largest excess at the plan's nodes, in parts of its
        size (0 where it is kept).
    cost : float
        The problem's own trapezoidal cost of the plan.
    success : bool
        Solved at the last cost share asked.
    cost_share : float or None
        ``delta`` of the last converged solve (None: none converged).
    message : str
    iterations : int
    limits : TranscribedLimits
        The asked limits on the mesh.
    multipliers : ndarray, shape (mc,)
        The transcription's constraints' multipliers in the units of the problem's cost (the
        solve's, divided by ``delta / J_0``; zero where nothing converged): with them the plan
        is a KKT point of the direct problem at its own peaks (:meth:`as_direct`).
    limit_multipliers : ndarray, shape (limits.num_inequalities,)
        The limit rows' multipliers, in the same units.
    """

    t: np.ndarray
    x: np.ndarray
    u: np.ndarray
    peaks: dict
    cost: float
    success: bool
    cost_share: float | None
    message: str
    iterations: int
    limits: TranscribedLimits = field(repr=False)
    transcription: Transcription = field(repr=False)
    multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    limit_multipliers: np.ndarray = field(default_factory=lambda: np.zeros(0), repr=False)
    time_s: float = 0.0

    def limit_values(self) -> dict:
        """``{item: the limited quantity at the nodes}`` of the plan."""
        return self.limits.limit_values(self.transcription.pack(self.x, self.u))

    def as_direct(self) -> DirectSolution:
        """The plan as a plan of the direct method at its own peaks (each peaked limit widened
        to the bound the plan keeps).

        In ``w`` the least-peak NLP's Lagrangian is ``(delta / J_0)`` times the direct
        problem's at fixed bounds (the peaks enter only the peak rows, linearly), so a
        converged least-peak plan meets the direct problem's KKT conditions at the bounds of
        its peaks, with the multipliers above: its optimum there, as far as a local method
        tells (``success`` says whether a cost share converged)."""
        z = self.transcription.pack(self.x, self.u)
        split = self.transcription.cost_split(z)
        return DirectSolution(
            t=self.t,
            x=self.x,
            u=self.u,
            cost=split["total"],
            cost_split=split,
            success=self.cost_share is not None,
            status=0 if self.cost_share is not None else 1,
            message=f"the least-peak plan ({self.message})",
            iterations=self.iterations,
            time_s=self.time_s,
            multipliers=self.multipliers,
            R_scale=self.transcription.R_scale,
            transcription=self.transcription,
            start="least-peak",
            limits=self.limits,
            limit_multipliers=self.limit_multipliers,
        )


def solve_least_peak(
    problem,
    t: np.ndarray,
    x: np.ndarray,
    u: np.ndarray,
    limits,
    peaked=None,
    *,
    cost_shares: tuple[float, ...] = COST_SHARES,
    tol: float = PEAK_TOLERANCE,
    constraint_tol: float = 1e-10,
    max_iterations: int = 500,
    warm_iterations: int | None = None,
    cost_unit: float | None = None,
    line_search: str = "merit",
    progress: Callable[[str], None] | None = None,
) -> LeastPeakSolution:
    """The least-peak plan (module docstring) of ``problem`` under ``limits`` (LimitItems) on
    the mesh ``t`` from the start ``x``, ``u``; ``peaked`` the limits that get a peak (by
    default every limit the start leaves), the others kept as asked.

    Solved at each ``delta`` of ``cost_shares`` in turn, each from the last plan (the first
    from the start), until one fails; ``max_iterations`` is the first solve's iteration limit,
    ``warm_iterations`` each later one's (default the same); ``J_0`` is ``cost_unit`` (default
    the start's cost). The result is the
    plan of the last converged solve (``cost_share`` says which; ``success`` whether it is the
    last of ``cost_shares``), or, where the first fails, its last iterate (``cost_share`` None).
    ``line_search`` is the interior point's (module docstring, "The solver").
    """
    nlp = Transcription(problem, t)
    transcribed = TranscribedLimits(nlp, limits)
    z = nlp.pack(np.asarray(x, dtype=float), np.asarray(u, dtype=float))
    start_excess = _excess(transcribed, z)
    if peaked is None:
        peaked = [item for item in transcribed.items if start_excess[item] > 0.0]
    peaked = tuple(peaked)
    if not peaked:
        raise ValueError("no limit to give a peak: the start keeps every limit")
    unit = cost_unit if cost_unit is not None else nlp.cost(z)
    unit = unit if unit > 0 else 1.0  # J_0 (1 for a start of no cost)
    peaks = np.array([max(start_excess[item], 0.0) + START_ROOM for item in peaked])
    iterations, reached, message = 0, None, ""
    multipliers = np.zeros(nlp.num_constraints)
    limit_multipliers = np.zeros(transcribed.num_inequalities)
    began = time.perf_counter()
    limit = max_iterations
    for share in cost_shares:
        peak_nlp = PeakTranscription(nlp, transcribed, peaked, share / unit)
        outcome = interior_point(
            peak_nlp.hessian,
            peak_nlp.constraints,
            peak_nlp.constraint_values,
            peak_nlp.inequalities,
            peak_nlp.inequality_values,
            peak_nlp.pack(z, peaks),
            weights=peak_nlp.inequality_weights(),
            curvature=peak_nlp.curvature,
            inequality_curvature=peak_nlp.inequality_curvature,
            scale=peak_nlp.variable_scale,
            tol=tol,
            constraint_tol=constraint_tol,
            barrier_scale=1.0,
            max_iterations=limit,
            kkt_order=peak_nlp.kkt_order(),
            linear=peak_nlp.linear,
            exact_every_step=True,
            line_search=line_search,
            progress=progress,
        )
        iterations += outcome.iterations
        if not outcome.success:
            message = f"at cost share {share:g}: {outcome.message}"
            if reached is None:  # nothing converged: the last iterate, for what it shows
                z = peak_nlp.physical(outcome.z)
            break
        z, reached = peak_nlp.physical(outcome.z), share
        # the Lagrangian's scale is delta / J_0 times the problem's cost (as_direct)
        multipliers = outcome.multipliers[: nlp.num_constraints] * (unit / share)
        limit_multipliers = outcome.inequality_multipliers[: transcribed.num_inequalities] * (
            unit / share
        )
        peaks = np.maximum(peak_nlp.peaks(outcome.z), 0.0) + START_ROOM
        limit = max_iterations if warm_iterations is None else warm_iterations
    else:
        message = "converged"
    x_opt, u_opt = nlp.unpack(z)
    excess = _excess(transcribed, z)
    return LeastPeakSolution(
        t=nlp.t,
        x=x_opt,
        u=u_opt,
        peaks={item: max(excess[item], 0.0) for item in peaked},
        cost=nlp.cost(z),
        success=reached == cost_shares[-1],
        cost_share=reached,
        message=message,
        iterations=iterations,
        limits=transcribed,
        transcription=nlp,
        multipliers=multipliers,
        limit_multipliers=limit_multipliers,
        time_s=time.perf_counter() - began,
    )


def _excess(limits: TranscribedLimits, z: np.ndarray) -> dict:
    """``{item: its largest row at the nodes}``: the limit's excess in parts of its size."""
    rows = limits.values(z).reshape(limits.nlp.m, limits.count)
    out: dict = {}
    for j, row in enumerate(limits.rows):
        out[row.item] = max(out.get(row.item, -np.inf), float(np.max(rows[:, j])))
    return out
