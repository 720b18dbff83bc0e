"""The direct plan of the least-violating path as the answer, where the indirect solve from it
fails (docs/solver.md, "The least-violating plan").

In the least-peak sense (the relaxation's ``sense``, :mod:`.least_violation`) the plan is the
direct method's optimum at the least bounds found, and the message names, per limit left, the
asked bound and the least bound a plan keeps.

Step 2 of :mod:`.least_violation` gives a converged plan of the direct method at the relaxed
limits (or, where nothing was relaxed, at the asked ones). When the limited indirect problem
from it does not converge (step 3), that plan is written as it is, with its own controls
(:mod:`flexbvp.direct_plan`): a failure (:data:`~flexbvp.diagnostics.STATUS_LIMITS`) whose
message names each side left, the asked bound and what the plan reaches at its nodes.

Where the direct method at the relaxed limits failed after a least-peak plan, the plan is the
least-peak plan itself (``outcome.is_least_peak_plan``): it keeps the least bounds the message
names, and is written as it is; the message says so, and why the optimum at those bounds is
not the one written. No indirect solve is tried from it (its costate estimates are those of
the direct problem at its own peaks, whose solve from it has just failed).

The trapezoidal plan leaves the path by ``O(h^2)`` (the task enters the reduced dynamics
through the accelerations only): it is solved again on meshes of twice as many intervals, each
from the last, until its tip is within the tracking bound, up to
:data:`DIRECT_PLAN_MAX_INTERVALS`, each solve kept to the search's deadline. The least-peak
plan is not: the direct method at its bounds, which would refine it, failed from it.
"""

from __future__ import annotations

import time

import numpy as np

from ..diagnostics import STATUS_LIMITS
from ..direct import solve_direct, uniform_mesh
from ..direct_plan import direct_plan_solution
from ..events import Note, emit
from ..limits.activity import KIND_UNITS
from ..solution import Solution, SolverStats
from .least_violation import PastDeadline, deadline_watch

#: The finest mesh (intervals) the written direct plan is refined to: the tip's drift falls by
#: a quarter at each doubling, and problem 1 under joint-rate limits needs 800 (docs/solver.md).
DIRECT_PLAN_MAX_INTERVALS = 3200


def direct_plan_answer(path, outcome, steps: list[dict], why: str) -> Solution:
    """The answer of the module docstring on the limited search's ``path``
    (:class:`flexbvp.search.limited._LimitedPath`: its ``planning``, ``began``, ``events`` and
    ``settings.deadline``, :func:`time.perf_counter` times); ``outcome`` is step 2's
    :class:`~.least_violation.ElasticOutcome` (its ``direct`` converged), ``steps`` the search's
    continuation steps so far (as ``SolverStats.steps`` holds them), ``why`` why the indirect
    solve failed."""
    planning, began, deadline, events = (
        path.planning,
        path.began,
        path.settings.deadline,
        path.events,
    )
    direct, relaxation = outcome.direct, outcome.relaxation
    solution = _solution(planning, outcome, direct, steps, why, began)
    stopped = ""
    if outcome.is_least_peak_plan and solution.diagnostics.tracking.off_path:
        stopped = "; not refined to the tracking bound"
    while solution.diagnostics.tracking.off_path and not outcome.is_least_peak_plan:
        intervals = 2 * (direct.t.size - 1)
        if intervals > DIRECT_PLAN_MAX_INTERVALS:
            stopped = f"; not refined beyond {direct.t.size - 1} intervals"
            break
        t = uniform_mesh(direct.t[-1], intervals)
        x, u = (np.array([np.interp(t, direct.t, row) for row in v]) for v in (direct.x, direct.u))
        try:
            finer = solve_direct(
                planning.ocp,
                t,
                x,
                u,
                limits=relaxation.relaxed,
                progress=deadline_watch(deadline),
            )
        except PastDeadline as stop:
            stopped = f"; its refinement was stopped ({stop})"
            break
        if not finer.success:
            stopped = f"; its refinement on {t.size} nodes failed ({finer.message})"
            break
        emit(events, Note(f"limits: the direct plan on {t.size} nodes, cost {finer.cost:.8g}"))
        direct = finer
        solution = _solution(planning, outcome, direct, steps, why, began)
    if stopped:  # said in the message, and so in the warnings drawn up with it
        solution = _solution(planning, outcome, direct, steps, why, began, stopped)
    return solution


def _solution(planning, outcome, direct, steps, why, began, stopped: str = "") -> Solution:
    """The :class:`Solution` of the direct plan ``direct`` (``outcome``'s, or its refinement)
    at ``outcome.relaxation``'s limits, its message ending in ``stopped`` (why the plan was not
    refined further)."""
    relaxation = outcome.relaxation
    z = direct.transcription.pack(direct.x, direct.u)
    by_label = {item.label: v for item, v in direct.limits.limit_values(z).items()}
    # the relaxed items' values, keyed by the asked ones
    reached = relaxation.reached({asked: by_label[asked.label] for asked in relaxation.asked})
    stats = SolverStats(
        method="direct",
        time_s=time.perf_counter() - began,
        nodes=int(direct.t.size),
        iterations=int(direct.iterations),
        max_residual=float("nan"),
        continuation_steps=len(steps),
        steps=list(steps),
    )
    where = f"on {direct.t.size} nodes, with its own controls ({why}){stopped}"
    if outcome.is_least_peak_plan:
        message = (
            f"the limits cannot be met: {relaxation.describe(KIND_UNITS, reached)}; the plan "
            f"written is the least-peak plan itself, which keeps those least bounds, on "
            f"{direct.t.size} nodes, with its own controls (no optimum at them was found: "
            f"{why}){stopped}"
        )
    elif relaxation.any:
        plan = (
            "optimum at those least bounds"
            if relaxation.sense == "least-peak"
            else "least-violating plan"
        )
        message = (
            f"the limits cannot be met: {relaxation.describe(KIND_UNITS, reached)}; the plan "
            f"written is the direct method's {plan} {where}"
        )
    else:
        message = (
            "the limited indirect search did not converge; the plan written is the direct "
            f"method's optimum within the limits {where}"
        )
    solution = direct_plan_solution(
        planning,
        direct.t,
        direct.x,
        direct.u,
        direct.costates(),
        stats=stats,
        success=False,
        status=STATUS_LIMITS,
        message=message,
    )
    kind = "least-violating" if relaxation.any else "asked"
    # no smoothing made this plan: the record holds only which plan it is
    solution.smoothing = {
        "plan": {
            **relaxation.record(reached=reached),
            "kind": f"{kind}-direct",
            # which direct plan: the optimum at the relaxed limits, or the least-peak plan
            # itself (keeping the least bounds, each side's "least") where that failed
            "direct_plan": "least-peak" if outcome.is_least_peak_plan else "optimum",
            "nodes": int(direct.t.size),
            "direct_cost": float(direct.cost),
            **(
                {"direct_failure": why} if outcome.is_least_peak_plan else {"indirect_failure": why}
            ),
        }
    }
    return solution
