"""The search of a problem with limits: from the unconstrained optimum to the limited one.

The limits are smoothed by barriers weighted by ``eps`` (:mod:`flexbvp.ocp.limits`); the
constrained extremal is the limit ``eps -> 0`` (docs/solver.md, "Limits and free final time:
the design"). The path:

1. the problem without limits, solved as every problem is (:func:`flexbvp.solve`'s search);
2. when its optimum keeps every limit, it is the limited problem's optimum too (it is feasible
   and optimal for a larger set of motions), returned unchanged;
3. otherwise, at a moderate ``eps``, a continuation in the limits themselves, from just beyond
   what the unconstrained optimum reached down to the asked values, warm-started from it;
4. then :func:`~flexbvp.solvers.smoothing.smooth_out` in ``eps`` down to :data:`EPS_TARGET`.

A continuation that stopped short (the limits not reached, or ``eps`` not driven to its
target) is a failure: the result is the last plan solved (the least violating one the path
found), with :data:`~flexbvp.diagnostics.STATUS_LIMITS` and a message naming the limits.
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from ..config.schema import Limits
from ..diagnostics import STATUS_LIMITS
from ..events import Note, Sink, emit, note_sink
from ..ocp.costs import integrate_on_mesh
from ..ocp.limits import LimitedProblem, LimitItem
from ..options import SolveOptions
from ..planner import Planning, build
from ..solution import Solution, SolverStats
from ..solvers.continuation import continuation
from ..solvers.smoothing import SmoothingSchedule, smooth_out

#: The barriers' weight while the limits are moved (dimensionless: times the unconstrained
#: optimum's cost per second), and where the smoothing ends. At ``EPS_TARGET`` problem 1 under
#: a torque limit has its cost within 1e-6 relative of the limit eps -> 0 (docs/solver.md).
EPS_START = 1e-2
EPS_TARGET = 1e-7
#: The limits start this much further out than what the unconstrained optimum reached (in
#: parts of the excess), so the first limited solve has every limit inactive.
_START_MARGIN = 0.1
#: How far a state limit may be left, in parts of its size (the interpolant between the
#: nodes, the penalty's last digits): a plan beyond it is a failure.
STATE_TOLERANCE = 1e-4


def solve_with_limits(
    problem,
    options: SolveOptions,
    events: Sink | None,
    solve_free: Callable[[object], Solution],
) -> Solution:
    """The answer to ``problem`` (with ``problem.limits.any``), ``solve_free(problem)`` being
    the search of a problem without limits."""
    began = time.perf_counter()
    free = solve_free(dataclasses.replace(problem, limits=Limits()))
    planning = build(problem, note_sink(events))
    ocp: LimitedProblem = planning.ocp
    free.problem = problem
    free.smoothing = None
    if not free.success:
        free.message = (
            f"{free.message} (the problem without limits did not converge, so the limits "
            "were not applied)"
        )
        return free
    excess = {item: item.excess(values) for item, values in reached(ocp.items, free).items()}
    over = {item: value for item, value in excess.items() if value >= 0}
    if not over:
        emit(
            events,
            Note(
                "limits: the optimum without limits keeps every limit (it is the optimum with them)"
            ),
        )
        free.diagnostics = dataclasses.replace(
            free.diagnostics,
            notes=(
                *free.diagnostics.notes,
                "every limit holds on the optimum without limits, which is therefore the "
                "optimum with them",
            ),
        )
        return free
    named = ", ".join(f"{item.label} (by {value:.4g})" for item, value in over.items())
    emit(events, Note(f"limits: the optimum without limits goes beyond {named}"))
    widening = {
        item: 1.0 + (1.0 + _START_MARGIN) * value / item.size for item, value in over.items()
    }
    start = max(widening.values())

    def items_at(p: float) -> tuple[LimitItem, ...]:
        return tuple(
            item.widened(min(p, widening[item])) if item in widening else item for item in ocp.items
        )

    cost_scale = free.cost["total"] / ocp.t_final
    base = ocp.at(eps=EPS_START, cost_scale=cost_scale)
    deadline = None if options.time_limit is None else began + options.time_limit
    settings = options.continuation_settings(1.0, deadline).replace(schedule="auto", name="limits")

    def planned(limited: LimitedProblem) -> Planning:
        return dataclasses.replace(planning, ocp=limited)

    moved = continuation(
        lambda p: planned(base.at(items=items_at(p))).bvp(1.0),
        start,
        1.0,
        free.mesh,
        free.y_mesh,
        settings,
        events=events,
    )
    steps = list(moved.steps)
    if not (moved.success and moved.parameter == 1.0):
        p = moved.parameter
        final = base.at(items=items_at(p if p is not None else start))
        return _result(
            planned(final),
            moved.solution,
            steps,
            began,
            options,
            None,
            False,
            "the limits could not be moved to the asked values (the last reached: "
            + _where(ocp.items, items_at(p) if p is not None else None)
            + "); the limits may be too tight to be met",
        )
    limited = base.at(items=ocp.items)
    smoothing = smooth_out(
        lambda eps: planned(limited.at(eps=eps)).bvp(1.0),
        SmoothingSchedule(EPS_START, EPS_TARGET, name="eps"),
        moved.solution.t,
        moved.solution.y,
        settings,
        events=events,
    )
    steps += list(smoothing.continuation.steps)
    reached_eps = smoothing.reached
    record = {
        "parameter": "eps",
        "start": EPS_START,
        "target": EPS_TARGET,
        "reached": reached_eps,
        "steps": len(smoothing.continuation.steps),
    }
    solution = _result(
        planned(limited.at(eps=reached_eps or EPS_START)),
        smoothing.solution,
        steps,
        began,
        options,
        record,
        smoothing.success,
        "the smoothing of the limits "
        + ", ".join(item.label for item in ocp.items)
        + f" stopped at eps = {reached_eps if reached_eps is not None else EPS_START:.3g} "
        f"before its target {EPS_TARGET:g}: the plan does not meet the limits' optimality "
        "conditions",
    )
    if solution.success:
        beyond = _beyond(ocp.items, solution)
        if beyond:
            solution.success = False
            solution.status = STATUS_LIMITS
            solution.message = "the plan leaves " + ", ".join(
                f"{item.label} by {value:.3g} ({value / item.size:.2g} of its size)"
                for item, value in beyond.items()
            )
    return solution


def _beyond(items, solution: Solution) -> dict[LimitItem, float]:
    """The limits that ``solution`` leaves, with how far: a torque or acceleration limit by
    more than round-off, a state limit by more than :data:`STATE_TOLERANCE` of its size."""
    out = {}
    for item, values in reached(items, solution).items():
        allowed = (STATE_TOLERANCE if item.row is not None else 1e-12) * item.size
        excess = item.excess(values)
        if not excess <= allowed:
            out[item] = excess
    return out


def reached(items, solution: Solution) -> dict[LimitItem, np.ndarray]:
    """Each limited quantity of ``solution`` (any plan of the arm), at its mesh nodes and
    uniform samples: the torque ``tau_j``, the control ``u_i``, or the state row ``c^T x``."""
    out = {}
    for points in (solution.evaluate(solution.mesh), solution.samples):
        x = np.vstack([points[name] for name in ("theta", "theta_dot", "phi", "phi_dot")])
        for item in items:
            if item.kind == "torque":
                values = points["tau"][item.index]
            elif item.kind == "acceleration":
                values = points["u"][item.index]
            else:
                values = item.row @ x
            out[item] = np.concatenate([out.get(item, np.empty(0)), values])
    return out


def barrier_share(ocp: LimitedProblem, solution) -> float:
    """``int eps (barriers + penalties) dt`` on the solution's mesh: what the smoothing adds to
    the problem's own cost."""
    total = integrate_on_mesh(
        solution.t, solution.sol, lambda t, y: ocp.barrier_cost(t, y, 1.0)[None, :]
    )
    return float(total[0])


def _where(items, moved) -> str:
    if moved is None:
        return "none"
    return ", ".join(
        f"{item.label} [{m.lower:.6g}, {m.upper:.6g}]" for item, m in zip(items, moved, strict=True)
    )


def _result(planning, bvp_solution, steps, began, options, smoothing, success, failure):
    """The :class:`Solution` of the limited path: a failure keeps its plan, and says why."""
    bvp_solution.success = bool(success and bvp_solution.success)
    if not bvp_solution.success:
        bvp_solution.status = STATUS_LIMITS
        bvp_solution.message = failure
    stats = SolverStats(
        method="shooting" if options.method == "shooting" else "collocation",
        time_s=time.perf_counter() - began,
        nodes=int(np.size(bvp_solution.t)),
        iterations=int(sum(step.niter for step in steps)),
        max_residual=float(getattr(bvp_solution, "max_residual", np.nan)),
        continuation_steps=len(steps),
        steps=[
            {
                "R_scale": 1.0,
                "parameter": float(step.p),
                "success": bool(step.success),
                "nodes": int(step.nodes),
                "iterations": int(step.niter),
                "time_s": float(step.time_s),
                "message": str(step.message),
                "refused": str(step.refused),
            }
            for step in steps
        ],
    )
    ocp = planning.ocp
    notes = [
        f"limits: smoothed by barriers at eps = {ocp.eps:.3g} (their share of the cost: "
        f"{barrier_share(ocp, bvp_solution):.3g})"
    ]
    solution = Solution(planning, bvp_solution, stats, notes=notes)
    solution.smoothing = smoothing
    return solution
