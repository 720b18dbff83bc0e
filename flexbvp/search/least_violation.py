"""The least-violating plan of limits too tight to be met (docs/solver.md, "The least-violating
plan" and "The least-peak plan").

When the limited search cannot move the limits to the asked values
(:meth:`flexbvp.search.limited._LimitedPath.stopped_moving`), the plan it stopped at is the
start of three more solves, the first two here:

1. the **least-peak plan** (:func:`flexbvp.direct.least_peak.solve_least_peak`): the direct
   transcription at the asked limits with one peak per limit the start leaves, the sum of the
   peaks (each limit's largest excess, in parts of its size) minimised; its plan keeps every
   limit that can be kept and needs the least excess of the others. Where it does not converge
   at its first cost share, the **l1 plan** instead: the interior point's elastic mode at the
   asked limits (:func:`flexbvp.direct.interior_point.interior_point`, ``elastic``), each row
   left by ``v_i >= 0`` at the cost ``rho w_i v_i`` (an l1 exact penalty, Gill, Murray and
   Saunders, SNOPT, SIAM Review 47 (2005), sec. 4.2; Fletcher, Practical Methods of
   Optimization, ch. 14): the least time integral of the excess;
2. the **relaxed limits** (:class:`Relaxation`): each side that plan leaves moved out to the
   plan's peak beyond it, the others as asked; the plan keeps them by construction, and the
   direct method at the relaxed limits, started from it, gives their optimum and the
   multipliers of their own problem. Where that solve fails after a least-peak plan, the
   least-peak plan itself takes its place
   (:meth:`flexbvp.direct.least_peak.LeastPeakSolution.as_direct`): a direct plan that keeps
   the least bounds, a KKT point of the direct problem at them;
3. (in :mod:`flexbvp.search.limited`) the limited indirect problem at the relaxed limits from
   that plan, its smoothing driven to the end: a converged constrained extremal at the
   least-violating limits. Where it fails, the plan written is step 2's direct plan itself,
   with its own controls (:mod:`flexbvp.direct_plan`).

Where the plan of step 1 keeps every asked limit, nothing is relaxed: the search had failed,
not the limits, and step 3 solves the asked problem.

The direct solves keep to the search's deadline (``solver.time_limit``): a solve still
running when it passes is stopped at its next iteration (:class:`PastDeadline`), and the search
answers with the plan it has.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..direct import solve_direct, uniform_mesh
from ..direct.least_peak import solve_least_peak
from ..limits.activity import KIND_UNITS
from ..ocp.limits import LimitItem

#: ``rho`` of the elastic mode, relative to the start's cost: the multipliers of a limit row, in
#: the rows' units (parts of the limit's size, weighted by the node's share of the time), are
#: the cost's rate of change with the bound, a few times the cost on problem 1 at its tightest
#: feasible torque bounds; ``rho`` well above them makes the penalty exact (a limit that can be
#: kept is kept) without making the steps of the violated rows those of a linear program.
ELASTIC_PENALTY = 1e4
#: The elastic solve's iteration limit: its start may leave a limit by hundreds of its sizes.
ELASTIC_ITERATIONS = 1000
#: A side counts as left by the elastic plan beyond this part of the limit's size (the interior
#: point's own floor, ``v ~ mu w / zeta``, is orders of magnitude below).
LEFT_TOLERANCE = 1e-6
#: Each relaxed side lies beyond the elastic plan's peak by this part of the excess, so that the
#: plan starts the barriers of the indirect solve strictly inside.
RELAXATION_MARGIN = 1e-3
#: The same after a least-peak plan, whose peak is the edge of the plans that exist: at 1e-3 of
#: the excess the direct method at the relaxed limits crawled (problem 1 under joint rates of
#: 0.01 rad/s: 485 iterations on 200 intervals, its refinement on 400 failing in its line
#: search); at 1e-2 it converges in 25, and 22 and 25 on 400 and 800 (docs/solver.md).
LEAST_PEAK_MARGIN = 1e-2
#: The least-peak solve's iteration limits: its first cost share from the search's plan (problem
#: 1 under |tau_2| <= 0.05 N m: about 1100 iterations on 200 intervals), each next one from the
#: last plan.
PEAK_ITERATIONS = 1500
PEAK_WARM_ITERATIONS = 300
#: The interior point's line searches of the least-peak solve, each tried where the one before
#: converged at no cost share: the filter's first, for the starts measured below the elbow
#: torque's edge (docs/solver.md, "Two line searches"; benchmarks/results/least_violation.md).
PEAK_LINE_SEARCHES = ("filter", "merit")


@dataclass(frozen=True)
class LeftSide:
    """One side of one limit that the elastic plan leaves: the asked bound and the relaxed one."""

    item: LimitItem
    side: str  # "lower" or "upper"
    asked: float
    relaxed: float
    found: float = np.nan  # what the plan of step 1 reaches on this side


@dataclass(frozen=True)
class Relaxation:
    """The asked limits and the relaxed ones (module docstring, step 2), item by item."""

    asked: tuple[LimitItem, ...]
    relaxed: tuple[LimitItem, ...]
    left: tuple[LeftSide, ...]
    sense: str = "l1"  # of the plan it was made from: "least-peak" or "l1"

    @classmethod
    def of_plan(cls, asked, values: dict[LimitItem, np.ndarray], sense: str = "l1") -> Relaxation:
        """The relaxation that ``values`` (each item's limited quantity at the plan's nodes)
        call for; ``sense`` the plan's (module docstring, step 1)."""
        margin = LEAST_PEAK_MARGIN if sense == "least-peak" else RELAXATION_MARGIN
        relaxed, left = [], []
        for item in asked:
            lower, upper = item.lower, item.upper
            peak, least = float(np.max(values[item])), float(np.min(values[item]))
            if np.isfinite(upper) and peak - upper > LEFT_TOLERANCE * item.size:
                upper = peak + margin * (peak - item.upper)
                left.append(LeftSide(item, "upper", item.upper, upper, peak))
            if np.isfinite(lower) and lower - least > LEFT_TOLERANCE * item.size:
                lower = least - margin * (item.lower - least)
                left.append(LeftSide(item, "lower", item.lower, lower, least))
            relaxed.append(dataclasses.replace(item, lower=lower, upper=upper))
        return cls(tuple(asked), tuple(relaxed), tuple(left), sense)

    @property
    def any(self) -> bool:
        return bool(self.left)

    def reached(self, values: dict[LimitItem, np.ndarray]) -> dict[LimitItem, float]:
        """What a plan whose limited quantities are ``values`` (keyed by the asked items, as
        :meth:`of_plan` takes them) reaches on each side left: its peak beyond the bound."""
        out = {}
        for left in self.left:
            extreme = np.max if left.side == "upper" else np.min
            out[(left.item, left.side)] = float(extreme(values[left.item]))
        return out

    def describe(self, units: dict[str, str], reached: dict | None = None) -> str:
        """For every side left, ``; ``-separated (``units``: a kind's unit): in the least-peak
        sense ``limits.torque.1: asked at most 0.05 N m, the least bound a plan keeps is 0.18 N
        m`` (the least-peak plan's peak on that side); in the l1 sense ``limits.torque.0: asked
        at most 0.1 N m, the least-violating plan reaches 0.29 N m``, what the plan reaches
        being the relaxed bound, or ``reached[(item, side)]`` (:meth:`reached`)."""
        parts = []
        for left in self.left:
            unit = units.get(left.item.kind, "")
            word = "at most" if left.side == "upper" else "at least"
            if self.sense == "least-peak":
                what, value = "the least bound a plan keeps is", left.found
            else:
                what = "the least-violating plan reaches"
                value = left.relaxed if reached is None else reached[(left.item, left.side)]
            parts.append(
                f"{left.item.label}: asked {word} {left.asked:.6g} {unit}, {what} {value:.6g} "
                f"{unit}".replace("  ", " ").rstrip()
            )
        return "; ".join(parts)

    def record(self, reached: dict | None = None) -> dict:
        """``summary.json["limits"]["plan"]`` of a plan at these limits (docs/outputs.md);
        ``reached`` as for :meth:`describe`."""

        def sides(items):
            return {
                item.label: [float(v) if np.isfinite(v) else None for v in (item.lower, item.upper)]
                for item in items
            }

        return {
            "kind": "least-violating" if self.any else "asked",
            "sense": self.sense,
            "asked_limits": sides(self.asked),
            "relaxed_limits": sides(self.relaxed),
            "left": [
                {
                    "limit": s.item.label,
                    "side": s.side,
                    "asked": s.asked,
                    "reached": s.relaxed if reached is None else reached[(s.item, s.side)],
                    **({"least": s.found} if self.sense == "least-peak" else {}),
                }
                for s in self.left
            ],
        }


@dataclass
class ElasticOutcome:
    """The direct plans of steps 1 and 2, or why there are none (``failure``)."""

    relaxation: Relaxation | None
    direct: object | None  # flexbvp.direct.DirectSolution at the relaxed limits
    failure: str | None
    cost: float = np.nan  # step 1's plan's cost (without its peaks or penalty)
    peak_failure: str | None = None  # why the least-peak plan was not the one taken
    # why the direct method at the relaxed limits gave no plan, where ``direct`` is the
    # least-peak plan itself instead (module docstring, step 2)
    direct_failure: str | None = None

    @property
    def is_least_peak_plan(self) -> bool:
        """``direct`` is the least-peak plan, not the optimum at the relaxed limits."""
        return self.direct_failure is not None


class PastDeadline(RuntimeError):
    """A direct solve of the least-violating path was stopped: the search's deadline passed."""


def deadline_watch(deadline: float | None):
    """A ``progress`` callback for :func:`flexbvp.direct.solve_direct` that stops the solve
    (raises :class:`PastDeadline`) at the first iteration past ``deadline`` (a
    :func:`time.perf_counter` time; None: never). The solver's own loop has no deadline; its
    progress report, made every iteration, is where it can be stopped."""

    def watch(message: str) -> None:
        if deadline is not None and time.perf_counter() > deadline:
            raise PastDeadline("solver.time_limit was reached")

    return watch


def least_peak_plan(ocp, items, t, x, u, watch):
    """Step 1's least-peak plan on the mesh ``t`` from ``x, u``: ``(plan, None)`` with the plan's
    ``(x, u, cost, relaxation)``, or ``(None, why not)``. It is taken where its first cost
    share converged (docs/solver.md, "The least-peak plan"): a later one that fails leaves the
    plan of the last that converged, whose peaks a plan keeps. Each line search of
    :data:`PEAK_LINE_SEARCHES` is tried in turn until one converges at a cost share."""
    failures = []
    for line_search in PEAK_LINE_SEARCHES:
        try:
            peak = solve_least_peak(
                ocp,
                t,
                x,
                u,
                items,
                max_iterations=PEAK_ITERATIONS,
                warm_iterations=PEAK_WARM_ITERATIONS,
                line_search=line_search,
                progress=watch,
            )
        except PastDeadline as stop:
            return None, f"the least-peak direct method was stopped: {stop}"
        except ValueError as error:  # the start keeps every limit: nothing to give a peak
            return None, f"the least-peak direct method: {error}"
        if peak.cost_share is not None:
            break
        failures.append(f"with the {line_search} line search {peak.message}")
    else:
        return None, f"the least-peak direct method: {'; '.join(failures)}"
    relaxation = Relaxation.of_plan(items, peak.limit_values(), sense="least-peak")
    return (peak.x, peak.u, peak.cost, relaxation, peak), None


def l1_plan(ocp, items, t, x, u, watch):
    """Step 1's l1 plan (the elastic mode) on the mesh ``t`` from ``x, u``, as
    :func:`least_peak_plan` returns its plan."""
    try:
        elastic = solve_direct(
            ocp,
            t,
            x,
            u,
            limits=items,
            elastic=ELASTIC_PENALTY,
            max_iterations=ELASTIC_ITERATIONS,
            progress=watch,
        )
    except PastDeadline as stop:
        return None, f"the elastic direct method was stopped: {stop}"
    if not elastic.success:
        return None, f"the elastic direct method: {elastic.message}"
    z = elastic.transcription.pack(elastic.x, elastic.u)
    relaxation = Relaxation.of_plan(items, elastic.limits.limit_values(z))
    return (elastic.x, elastic.u, elastic.cost, relaxation, None), None


def elastic_plan(
    ocp, items, start, intervals: int, deadline: float | None = None
) -> ElasticOutcome:
    """Steps 1 and 2 of the module docstring on the limited problem ``ocp``, from the plan
    ``start`` (a :class:`flexbvp.solution.Solution` of the arm), on a uniform mesh of
    ``intervals``; each solve stopped where it runs past ``deadline`` (a
    :func:`time.perf_counter` time), the outcome's ``failure`` then saying so."""
    t = uniform_mesh(ocp.t_final, intervals)
    x = start.y(t)[: ocp.layout.N]
    u = start.evaluate(t)["u"]
    watch = deadline_watch(deadline)
    plan, peak_failure = least_peak_plan(ocp, items, t, x, u, watch)
    if plan is None and "was stopped" in peak_failure:
        return ElasticOutcome(None, None, peak_failure)
    if plan is None:
        plan, failure = l1_plan(ocp, items, t, x, u, watch)
        if plan is None:
            return ElasticOutcome(None, None, f"{peak_failure}; {failure}", np.nan, peak_failure)
    x_plan, u_plan, cost, relaxation, peak = plan
    try:
        direct = solve_direct(ocp, t, x_plan, u_plan, limits=relaxation.relaxed, progress=watch)
    except PastDeadline as stop:
        why = f"the direct method at the relaxed limits was stopped: {stop}"
    else:
        if direct.success:
            return ElasticOutcome(relaxation, direct, None, cost, peak_failure)
        why = f"the direct method at the relaxed limits: {direct.message}"
    if peak is not None and relaxation.any:
        # the least-peak plan keeps the least bounds: it is the plan at them (step 2)
        return ElasticOutcome(relaxation, peak.as_direct(), None, cost, peak_failure, why)
    # what step 1 found is still worth saying: a plan keeps those bounds
    found = f" (from a plan where {relaxation.describe(KIND_UNITS)})" if relaxation.any else ""
    return ElasticOutcome(relaxation, None, f"{why}{found}", cost, peak_failure)
