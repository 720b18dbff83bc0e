"""The least-violating plan of limits too tight to be met (docs/solver.md, "The least-violating
plan").

When the limited search cannot move the limits to the asked values
(:meth:`flexbvp.search.limited._LimitedPath.stopped_moving`), the plan it stopped at is the
start of three more solves, the first two here:

1. the direct transcription at the **asked** limits in the interior point's elastic mode
   (:func:`flexbvp.direct.interior_point.interior_point`, ``elastic``): each limit row may be
   left by ``v_i >= 0`` at the cost ``rho w_i v_i``; with ``rho`` above every multiplier the
   limits allow (:data:`ELASTIC_PENALTY`) its plan keeps every limit that can be kept and leaves
   the others by the least time integral of the excess (an l1 exact penalty, Gill, Murray and
   Saunders, SNOPT, SIAM Review 47 (2005), sec. 4.2; Fletcher, Practical Methods of
   Optimization, ch. 14);
2. the **relaxed limits** (:class:`Relaxation`): each side the elastic plan leaves moved out to
   the plan's peak beyond it, the others as asked; the elastic plan keeps them by construction,
   and the direct method at the relaxed limits, started from it, gives their optimum and the
   multipliers of their own problem (the elastic plan's rows that leave a bound carry the
   penalty ``rho w_i`` instead);
3. (in :mod:`flexbvp.search.limited`) the limited indirect problem at the relaxed limits from
   that plan, its smoothing driven to the end: a converged constrained extremal at the
   least-violating limits. Where it fails, the plan written is step 2's direct plan itself,
   with its own controls (:mod:`flexbvp.direct_plan`).

Where the elastic plan keeps every asked limit, nothing is relaxed: the search had failed, not
the limits, and step 3 solves the asked problem.

The two direct solves keep to the search's deadline (``solver.time_limit``): a solve still
running when it passes is stopped at its next iteration (:class:`PastDeadline`), and the search
answers with the plan it has.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass

import numpy as np

from ..direct import solve_direct, uniform_mesh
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


@dataclass(frozen=True)
class LeftSide:
    """One side of one limit that the elastic plan leaves: the asked bound and the relaxed one."""

    item: LimitItem
    side: str  # "lower" or "upper"
    asked: float
    relaxed: float


@dataclass(frozen=True)
class Relaxation:
    """The asked limits and the relaxed ones (module docstring, step 2), item by item."""

    asked: tuple[LimitItem, ...]
    relaxed: tuple[LimitItem, ...]
    left: tuple[LeftSide, ...]

    @classmethod
    def of_plan(cls, asked, values: dict[LimitItem, np.ndarray]) -> Relaxation:
        """The relaxation that ``values`` (each item's limited quantity at the plan's nodes)
        call for."""
        relaxed, left = [], []
        for item in asked:
            lower, upper = item.lower, item.upper
            peak, least = float(np.max(values[item])), float(np.min(values[item]))
            if np.isfinite(upper) and peak - upper > LEFT_TOLERANCE * item.size:
                upper = peak + RELAXATION_MARGIN * (peak - item.upper)
                left.append(LeftSide(item, "upper", item.upper, upper))
            if np.isfinite(lower) and lower - least > LEFT_TOLERANCE * item.size:
                lower = least - RELAXATION_MARGIN * (item.lower - least)
                left.append(LeftSide(item, "lower", item.lower, lower))
            relaxed.append(dataclasses.replace(item, lower=lower, upper=upper))
        return cls(tuple(asked), tuple(relaxed), tuple(left))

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
        """``limits.torque.0: asked at most 0.1 N m, the least-violating plan reaches 0.29 N
        m`` for every side left, ``; ``-separated (``units``: a kind's unit); what the plan
        reaches is the relaxed bound, or ``reached[(item, side)]`` (:meth:`reached`)."""
        parts = []
        for left in self.left:
            unit = units.get(left.item.kind, "")
            word = "at most" if left.side == "upper" else "at least"
            value = left.relaxed if reached is None else reached[(left.item, left.side)]
            parts.append(
                f"{left.item.label}: asked {word} {left.asked:.6g} {unit}, the least-violating "
                f"plan reaches {value:.6g} {unit}".replace("  ", " ")
            )
        return "; ".join(parts)

    def record(self, sense: str = "l1", reached: dict | None = None) -> dict:
        """``summary.json["limits"]["plan"]`` of a plan at these limits (docs/outputs.md);
        ``reached`` as for :meth:`describe`."""

        def sides(items):
            return {
                item.label: [float(v) if np.isfinite(v) else None for v in (item.lower, item.upper)]
                for item in items
            }

        return {
            "kind": "least-violating" if self.any else "asked",
            "sense": sense,
            "asked_limits": sides(self.asked),
            "relaxed_limits": sides(self.relaxed),
            "left": [
                {
                    "limit": s.item.label,
                    "side": s.side,
                    "asked": s.asked,
                    "reached": s.relaxed if reached is None else reached[(s.item, s.side)],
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
    cost: float = np.nan  # the elastic plan's cost (without the penalty)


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


def elastic_plan(
    ocp, items, start, intervals: int, deadline: float | None = None
) -> ElasticOutcome:
    """Steps 1 and 2 of the module docstring on the limited problem ``ocp``, from the plan
    ``start`` (a :class:`flexbvp.solution.Solution` of the arm), on a uniform mesh of
    ``intervals``; each solve stopped where it runs past ``deadline`` (a
    :func:`time.perf_counter` time), the outcome's ``failure`` then saying so."""
    t = uniform_mesh(ocp.t_final, intervals)
    x = start.y(t)[: ocp.layout.N]
    watch = deadline_watch(deadline)
    try:
        elastic = solve_direct(
            ocp,
            t,
            x,
            start.evaluate(t)["u"],
            limits=items,
            elastic=ELASTIC_PENALTY,
            max_iterations=ELASTIC_ITERATIONS,
            progress=watch,
        )
    except PastDeadline as stop:
        return ElasticOutcome(None, None, f"the elastic direct method was stopped: {stop}")
    if not elastic.success:
        return ElasticOutcome(None, None, f"the elastic direct method: {elastic.message}")
    z = elastic.transcription.pack(elastic.x, elastic.u)
    relaxation = Relaxation.of_plan(items, elastic.limits.limit_values(z))
    try:
        direct = solve_direct(
            ocp, t, elastic.x, elastic.u, limits=relaxation.relaxed, progress=watch
        )
    except PastDeadline as stop:
        return ElasticOutcome(
            relaxation,
            None,
            f"the direct method at the relaxed limits was stopped: {stop}",
            elastic.cost,
        )
    if not direct.success:
        return ElasticOutcome(
            relaxation,
            None,
            f"the direct method at the relaxed limits: {direct.message}",
            elastic.cost,
        )
    return ElasticOutcome(relaxation, direct, None, elastic.cost)
