"""The search of a problem on a tip path in ``s``: the timing law planned, ``t_final`` free or
given (docs/minimum-time.md).

On a path in s the problem is autonomous, so it is solved as a family of autonomous problems in
the barriers' weight ``eps`` (:func:`flexbvp.search.free_time.solve_free_time`), in this order:

1. the problem built with the file's ``limits`` (none: no smoothing at all), the barriers
   weighted by ``eps * cost_scale``, ``cost_scale = w`` (the time weight: along the free-time
   optimum ``H = -w``, so ``w`` is the problem's own cost per second; 1 when ``w = 0``);
2. the fixed-time problem at ``t_final_guess`` and :data:`~flexbvp.search.limited.EPS_START`,
   by the R-continuation of ``solver.continuation`` from the timing law's first guess (the
   redundant joints coasting while ``s`` follows a cubic from its start to ``s = 1``,
   :meth:`flexbvp.planner.Planning.first_guess_and_kind`). The limits are in from the start: a
   torque or control limit is met by the control law at every state, and a slow guess keeps
   the state limits' margins;
3. ``t_final`` released at that ``eps`` (the transversality ``H(tf) + w = 0``, reached by a
   continuation in the time weight), or kept at a bound of ``t_final_range`` that the optimum
   lies beyond (the KKT sign of ``w + H``);
4. ``eps`` driven to its target with ``t_final`` free (or at its bound, or given):
   :data:`~flexbvp.search.smoothing_end.EPS_STATE_TARGET` under a state limit, ``s_dot >= 0``
   included, else :data:`~flexbvp.search.smoothing_end.EPS_TARGET`
   (:mod:`flexbvp.search.smoothing_end`), the walk resumed once where it stalls; where the
   deeper target is still not reached, steps 2 to 4 are made again to ``EPS_TARGET`` (unless
   every step in ``eps`` stayed above it: they would be the same steps).

The motion must never run backwards along the path, ``s_dot >= 0`` (``limits.path_speed.0``),
and that limit follows the rule of every limit (:mod:`flexbvp.search.limited`): solved without
it, added only when the plan breaks it. A rest-to-rest motion meets ``s_dot = 0`` at both ends
by its boundary conditions; a penalty of the bound there would leave layers at ``t = 0`` and
``t_final`` of a width that falls with ``eps``, which collocation cannot resolve at tight
tolerances, and would bias the plan where nothing needs it. When the plan runs backwards
(``s_dot`` below ``-STATE_TOLERANCE`` of the limit's size somewhere), the whole path above is
taken again with ``s_dot >= 0`` among the limits, smoothed with them.

**The direct start** (:data:`START`): with ``t_final`` free and limits in the file, first the
direct transcription with ``tf`` free within every limit, ``s_dot >= 0`` included
(:func:`flexbvp.direct.free_time.solve_direct_free_time`, an interior point on
:data:`~flexbvp.search.limited.DIRECT_INTERVALS` intervals from the timing law's first guess at
``t_final_guess``). Its multipliers say whether ``s_dot >= 0`` binds inside ``(0, tf)``:

- where it binds, the search takes it among its limits from the start (steps 2 to 4 from the
  guess, whose R-continuation builds the penalty's layers at the rest ends), instead of
  solving the whole path without it first and finding the motion running backwards;
- where it does not, steps 2 and 3 are replaced by the direct plan within the other limits at
  the barrier of ``EPS_START`` and one solve with ``t_final`` free from it and its costate
  estimates (:func:`~flexbvp.search.free_time.solve_free_time` from a ``Plan``); step 4 follows.
  Where that solve fails, steps 2 and 3 follow as above.

The result is a :class:`~flexbvp.solution.Solution` in physical time on ``[0, tf]``;
``solution.free_time`` records where ``t_final`` ended (a bound, ``w + H``), each phase and
the path speed (``path_speed``: its bound, the least value, whether it was limited);
``solution.smoothing`` the smoothing as for any problem with limits (None when there was
nothing to smooth).
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..diagnostics import STATUS_LIMITS
from ..direct.free_time import FreeTimeDirectSolution, solve_direct_free_time
from ..events import Note, Sink, emit, note_sink
from ..ocp.limits import PATH_SPEED
from ..ocp.timing import autonomous_problem
from ..options import SolveOptions
from ..planner import Planning, build, start_of, timing_law
from ..solution import Solution, SolverStats
from ..solver_steps import solver_step
from ..solvers.auto import continue_with_fallback
from ..solvers.base import BVPSolution
from ..solvers.smoothing import SmoothingSchedule
from .free_time import STATUS_FIXED_TIME, FreeTimeResult, Plan, solve_free_time
from .limit_records import barrier_share, solved_limits
from .limited import DIRECT_INTERVALS, EPS_START, STATE_TOLERANCE
from .smoothing_end import SMOOTHING_RESUMES, smoothed_to_target

__all__ = ["least_path_speed", "solve_on_path"]

#: How a search with ``t_final`` free and limits starts (module docstring): ``"direct"`` (the
#: direct plan with tf free within the limits, the phases from the guess where it fails) or
#: ``"guess"`` (the phases from the guess alone); the two measured against each other by
#: ``benchmarks/bench_min_time_start.py`` (benchmarks/results/min_time_start.md).
START = "direct"
#: A limit binds at a node of the direct plan when its multiplier is above this times the
#: plan's cost and the node's share of the time (as ``DirectSolution.binding_nodes``).
BINDING = 1e-4


def solve_on_path(
    problem, options: SolveOptions, events: Sink | None, planning: Planning | None = None
) -> Solution:
    """The answer to ``problem`` (a tip path in s), by the order of the module docstring."""
    began = time.perf_counter()
    planning = planning or build(problem, note_sink(events))
    items = planning.ocp.items
    (speed,) = (item for item in items if item.kind == PATH_SPEED)
    forward = tuple(item for item in items if item is not speed)
    found = None
    if START == "direct" and forward and planning.problem.task.t_final_free:
        found = _direct_plan(planning, items, speed, options, events)
    if found is not None and found[1]:
        emit(
            events,
            Note(
                f"limits: {speed.label} (s_dot >= 0) binds in the direct plan: solved with it "
                "from the guess"
            ),
        )
        return _with_path_speed(planning, items, speed, options, events, began)
    direct = None if found is None else found[0]
    allowed = STATE_TOLERANCE * speed.size
    solution = _search(planning, forward, options, events, began, direct)
    least = least_path_speed(solution)
    if not least < -allowed:  # forwards all the way (or not measurable: a failure says so)
        _record_path_speed(solution, speed, least, limited=False)
        return solution
    emit(
        events,
        Note(
            f"limits: the plan runs backwards along the path (s_dot down to {least:.4g} 1/s); "
            f"solved again with {speed.label} (s_dot >= 0)"
        ),
    )
    # the whole path again, the R-continuation included: the penalty's layers at the rest ends
    # are built along it (a start without them, solved at once, needs a mesh far finer)
    return _with_path_speed(planning, items, speed, options, events, began)


def _with_path_speed(planning, items, speed, options, events, began) -> Solution:
    """The search with ``s_dot >= 0`` among the limits ``items``, from the guess (the
    R-continuation builds the penalty's layers at the rest ends), checked."""
    allowed = STATE_TOLERANCE * speed.size
    solution = _search(planning, items, options, events, began)
    least = least_path_speed(solution)
    if solution.success and least < -allowed:
        solution.success = False
        solution.status = STATUS_LIMITS
        solution.message = (
            f"the plan leaves {speed.label} by {-least:.3g} 1/s ({-least / speed.size:.2g} of "
            "its size): it runs backwards along the path"
        )
    _record_path_speed(solution, speed, least, limited=True)
    return solution


def least_path_speed(solution: Solution) -> float:
    """The least ``s_dot`` (1/s) of ``solution`` at its mesh nodes and uniform samples (the
    interpolant between nodes, where a state limit can be crossed)."""
    at_nodes = solution.evaluate(solution.mesh)["s_dot"]
    return float(min(np.min(at_nodes), np.min(solution.samples["s_dot"])))


def _record_path_speed(solution: Solution, speed, least: float, *, limited: bool) -> None:
    """``solution.free_time["path_speed"]``: the bound ``s_dot >= 0``, the least value reached
    and whether the plan was solved with the limit (only when it ran backwards without)."""
    record = {
        "limit": speed.label,
        "bound": [speed.lower, None],
        "size": speed.size,
        "min": least,
        "limited": limited,
    }
    if solution.free_time is not None:  # None: the search stopped before t_final's phases
        solution.free_time["path_speed"] = record


def _direct_plan(planning, items, speed, options, events):
    """The direct start (module docstring): ``(plan, binds)``, or None when the direct method
    does not converge.

    First the sharp optimum within every limit (the barrier driven to its end), whose
    multipliers say whether ``s_dot >= 0`` binds (a multiplier of a barrier left at ``EPS_START``
    cannot: a rest end brings ``s_dot`` near 0 whether or not the limit is needed). Where it
    binds, ``(None, True)``: the search with the limit starts from the guess, whose
    R-continuation builds the penalty's layers at the rest ends (from a plan without them, the
    solve with tf free on the minimum-time example ran into the node limit). Otherwise, from
    the sharp optimum, the optimum within the other limits at the barrier ``eps cost_scale int
    b dt`` of ``EPS_START`` (``solve_direct_free_time``'s ``barrier_scale``): the direct
    counterpart of the smoothed problem the indirect solve starts at (from that plan without
    ``s_dot >= 0``, the example's solve with tf free converges in one Newton iteration on the
    plan's mesh; from the sharp plan it ran into the node limit)."""
    task, ocp = planning.problem.task, planning.ocp
    weight = float(planning.problem.objective.time_weight)
    tau = np.linspace(0.0, 1.0, DIRECT_INTERVALS + 1)
    t_guess = float(task.t_final)
    t, y = planning.first_guess(options)
    x = np.array([np.interp(tau * t_guess, t, row) for row in y[: ocp.layout.N]])
    u = np.zeros((ocp.layout.controls, tau.size))
    u[-1] = timing_law(ocp)(tau * t_guess)  # the redundant joints coast, s on the cubic
    common = dict(weight=weight, t_range=task.t_final_range)
    sharp = solve_direct_free_time(ocp, tau, x, u, t_guess, limits=items, **common)
    emit(
        events,
        Note(
            f"limits: the direct method with t_final free within the limits on {tau.size} "
            f"nodes: {sharp.message}, t_final {sharp.t_final:.8g} s, cost {sharp.cost:.8g}, "
            f"{sharp.iterations} iterations"
        ),
    )
    if not sharp.success:
        return None
    binds = _binds(sharp, speed)
    if binds:
        return None, True
    kept = tuple(item for item in items if item is not speed)
    cost_scale = weight if weight > 0 else 1.0
    plan = solve_direct_free_time(
        ocp,
        tau,
        sharp.x,
        sharp.u,
        sharp.t_final,
        limits=kept,
        barrier_target=EPS_START,
        barrier_scale=cost_scale * sharp.t_final,
        **common,
    )
    emit(
        events,
        Note(
            f"limits: the direct plan at the barrier of eps = {EPS_START:g}: {plan.message}, "
            f"t_final {plan.t_final:.8g} s, {plan.iterations} iterations"
        ),
    )
    return (plan, False) if plan.success else None


def _binds(direct: FreeTimeDirectSolution, item) -> bool:
    """Whether ``item`` binds at some node of the direct plan (:data:`BINDING`)."""
    limits = direct.limits
    columns = [j for j, row in enumerate(limits.rows) if row.item is item]
    y = direct.limit_multipliers.reshape(direct.t.size, limits.count)[:, columns]
    weights = limits.node_weights().reshape(direct.t.size, limits.count)[:, columns]
    return bool(np.any(y > BINDING * abs(direct.cost) * weights))


def _search(planning, items, options: SolveOptions, events, began, direct=None) -> Solution:
    """Steps 1 to 4 of the module docstring with the limits ``items`` (no smoothing without
    any); from the direct plan ``direct`` when given and its solve converges. The smoothing
    ends where :mod:`flexbvp.search.smoothing_end` says (deeper under a state limit,
    ``s_dot >= 0`` included); where it stops short of a deeper target, the search is made
    again to ``EPS_TARGET``."""
    if not items:
        return _search_to(planning, items, options, events, began, direct, None)

    def search_to(target):
        solution = _search_to(planning, items, options, events, began, direct, target)
        return solution, _stopped_short(solution), _deepest_eps(solution)

    return smoothed_to_target(planning.ocp.at(items=items), search_to, events)


def _stopped_short(solution: Solution) -> str | None:
    """Why the smoothing of ``solution``'s search stopped short of its target (its phase
    ``smoothing`` or ``polish`` failed), or None."""
    phases = (solution.free_time or {}).get("phases", [])
    failed = [p for p in phases if p["name"] in ("smoothing", "polish") and not p["success"]]
    return failed[0]["message"] if failed else None


def _deepest_eps(solution: Solution) -> float | None:
    """The smallest ``eps`` a step of ``solution``'s smoothing tried (None: it took none):
    the fixed-time search's ``SmoothingResult.deepest``, read here from the record, since the
    smoothing runs inside :func:`~flexbvp.search.free_time.solve_free_time`."""
    steps = solution.stats.steps
    tried = [step["fields"]["eps"] for step in steps if step.get("phase") == "smoothing"]
    return min(tried, default=None)


def _search_to(planning, items, options, events, began, direct, target) -> Solution:
    """:func:`_search` with the smoothing ending at ``target`` (None: no limits, no
    smoothing)."""
    task, problem = planning.problem.task, planning.problem
    weight = float(problem.objective.time_weight)
    base = planning.ocp.at(eps=EPS_START, cost_scale=weight if weight > 0 else 1.0, items=items)
    at_start = dataclasses.replace(planning, ocp=base)
    start = start_of(at_start, options, progress=note_sink(events))
    deadline = None if options.time_limit is None else began + options.time_limit
    settings = options.continuation_settings(start.R_max, deadline).replace(schedule=start.schedule)
    schedule = settings.replace(schedule="auto", display_scale=1.0, fallback_options=None)
    smoothing = (
        SmoothingSchedule(EPS_START, target, name="eps", resumes=SMOOTHING_RESUMES)
        if items
        else None
    )

    def family(eps):
        return autonomous_problem(base if eps is None else base.at(eps=eps), 1.0)

    if direct is not None:
        t, y = direct.bvp_guess()
        result = solve_free_time(
            family,
            task.t_final,
            task.t_final_range,
            weight,
            start=Plan(t / direct.t_final, y, direct.t_final),
            options=schedule,
            smoothing=smoothing,
            events=events,
        )
        if result.phases[0].success:
            return _solution(planning, base, result, [], began, target)
        emit(
            events,
            Note(
                "t_final: the solve from the direct plan did not converge "
                f"({result.phases[0].message}); from the guess"
            ),
        )
    fixed = continue_with_fallback(
        lambda p: at_start.bvp(p), start.start, start.t, start.y, settings, events=events
    ).result
    if not fixed.success:
        fixed.solution.status = STATUS_FIXED_TIME
        fixed.solution.message = (
            f"the problem with t_final held at the guess {task.t_final:g} s did not converge "
            f"({fixed.message}), so t_final was never released"
        )
        return _fixed_failure(at_start, fixed, began)
    result = solve_free_time(
        family,
        task.t_final,
        task.t_final_range if task.t_final_free else None,
        weight,
        start=(fixed.solution.t, fixed.solution.y),
        options=schedule,
        smoothing=smoothing,
        events=events,
    )
    return _solution(planning, base, result, list(fixed.steps), began, target)


def _at_final_time(ocp, t_final: float):
    """A copy of ``ocp`` on ``[0, t_final]`` (the problem is autonomous: only its interval
    changes)."""
    other = ocp.at()
    other.t_final = float(t_final)
    return other


def _physical(result: FreeTimeResult) -> BVPSolution:
    """``result``'s solution in physical time on ``[0, tf]``."""
    scaled, tf = result.solution, result.t_final
    return BVPSolution(
        success=result.success,
        status=result.status,
        message=result.message,
        t=result.mesh,
        y=np.asarray(scaled.y),
        sol=result.sol,
        method=scaled.method,
        niter=int(sum(step.niter for step in result.steps)),
        nodes=int(np.size(scaled.t)),
        max_residual=float(getattr(scaled, "max_residual", np.nan)),
        time_s=float(sum(phase.time_s for phase in result.phases)),
        extra={"t_final": tf},
    )


def _solution(planning, base, result: FreeTimeResult, r_steps, began, target) -> Solution:
    """The :class:`Solution` of the path, with its ``free_time`` and ``smoothing`` records."""
    eps = result.eps if result.eps is not None else EPS_START
    limited = _at_final_time(base.at(eps=eps), result.t_final)
    planned = dataclasses.replace(planning, ocp=limited)
    physical = _physical(result)
    steps = [_step_dict("R", step) for step in r_steps]
    steps += [_step_dict(phase.name, step) for phase in result.phases for step in phase.steps]
    stats = SolverStats(
        method=physical.method,
        time_s=time.perf_counter() - began,
        nodes=physical.nodes,
        iterations=int(sum(step["iterations"] for step in steps)),
        max_residual=physical.max_residual,
        continuation_steps=len(steps),
        steps=steps,
    )
    solution = Solution(planned, physical, stats)
    # nothing smoothed without limits: the plan is the problem's own extremal
    solution.smoothing = (
        _smoothing_record(limited, result, physical, target) if limited.items else None
    )
    solution.free_time = {
        "bound": result.bound,
        "stationarity": result.stationarity,
        "hamiltonian_spread": result.hamiltonian_spread,
        "weight": result.weight,
        "phases": [
            {
                "name": phase.name,
                "success": phase.success,
                "t_final": phase.t_final,
                "eps": phase.eps,
                "steps": len(phase.steps),
                "time_s": phase.time_s,
                "message": phase.message,
            }
            for phase in result.phases
        ],
    }
    return solution


def _smoothing_record(limited, result: FreeTimeResult, physical, target: float) -> dict:
    """``solution.smoothing`` of a path with limits (as :mod:`flexbvp.search.limited` has it)."""
    smoothing = [phase for phase in result.phases if phase.name == "smoothing"]
    return {
        "parameter": "eps",
        "start": EPS_START,
        "target": target,
        "reached": result.eps,
        "steps": len(smoothing[-1].steps) if smoothing else 0,
        "cost_scale": limited.cost_scale,
        "solved_limits": solved_limits(limited.items),
        "barrier_cost": barrier_share(limited, physical),
    }


def _fixed_failure(planning, fixed, began) -> Solution:
    steps = [_step_dict("R", step) for step in fixed.steps]
    stats = SolverStats(
        method=fixed.solution.method,
        time_s=time.perf_counter() - began,
        nodes=int(np.size(fixed.solution.t)),
        iterations=int(sum(step["iterations"] for step in steps)),
        max_residual=float(getattr(fixed.solution, "max_residual", np.nan)),
        continuation_steps=len(steps),
        steps=steps,
    )
    fixed.solution.success = False
    R_scale = fixed.parameter if fixed.parameter is not None else 1.0
    return Solution(planning, fixed.solution, stats, R_scale=R_scale)


def _step_dict(phase: str, step) -> dict:
    """A step as ``SolverStats.steps`` holds it: the R-continuation's at its R scale, the later
    phases' at the requested R with their own parameter (``fields``)."""
    if phase == "R":
        return solver_step(step, R_scale=step.p)
    return solver_step(step, phase=phase, fields={_FIELD[phase]: float(step.p)})


#: What each phase's step parameter is (flexbvp.search.free_time).
_FIELD = {
    "direct": "t_final",
    "fixed": "t_final",
    "walk": "t_final",
    "release": "time weight",
    "smoothing": "eps",
    "polish": "eps",
    "bound": "t_final",
}
