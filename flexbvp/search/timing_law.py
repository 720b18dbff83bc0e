"""The search of a problem on a tip path in ``s``: the timing law planned, ``t_final`` free or
given (docs/minimum-time.md).

On a path in s the problem is autonomous and always has a limit, ``s_dot >= 0`` (the motion
never runs backwards), so it is solved as a family of autonomous problems in the barriers'
weight ``eps`` (:func:`flexbvp.search.free_time.solve_free_time`), in this order:

1. the problem built with every limit (``s_dot >= 0`` and the file's ``limits``), the barriers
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
4. ``eps`` driven to :data:`~flexbvp.search.limited.EPS_TARGET` with ``t_final`` free (or at
   its bound, or given).

The result is a :class:`~flexbvp.solution.Solution` in physical time on ``[0, tf]``;
``solution.free_time`` records where ``t_final`` ended (a bound, ``w + H``) and each phase,
``solution.smoothing`` the smoothing as for any problem with limits.
"""

from __future__ import annotations

import dataclasses
import time

import numpy as np

from ..events import Sink, note_sink
from ..ocp.timing import autonomous_problem
from ..options import SolveOptions
from ..planner import Planning, build, start_of
from ..solution import Solution, SolverStats
from ..solvers.auto import continue_with_fallback
from ..solvers.base import BVPSolution
from ..solvers.smoothing import SmoothingSchedule
from .free_time import STATUS_FIXED_TIME, FreeTimeResult, solve_free_time
from .limited import EPS_START, EPS_TARGET, barrier_share, solved_limits

__all__ = ["solve_on_path"]


def solve_on_path(
    problem, options: SolveOptions, events: Sink | None, planning: Planning | None = None
) -> Solution:
    """The answer to ``problem`` (a tip path in s), by the order of the module docstring."""
    began = time.perf_counter()
    planning = planning or build(problem, note_sink(events))
    task = problem.task
    weight = float(problem.objective.time_weight)
    base = planning.ocp.at(eps=EPS_START, cost_scale=weight if weight > 0 else 1.0)
    at_start = dataclasses.replace(planning, ocp=base)
    start = start_of(at_start, options, progress=note_sink(events))
    deadline = None if options.time_limit is None else time.perf_counter() + options.time_limit
    settings = options.continuation_settings(start.R_max, deadline).replace(schedule=start.schedule)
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
    schedule = settings.replace(schedule="auto", display_scale=1.0, fallback_options=None)
    result = solve_free_time(
        lambda eps: autonomous_problem(base.at(eps=eps), 1.0),
        task.t_final,
        task.t_final_range if task.t_final_free else None,
        weight,
        start=(fixed.solution.t, fixed.solution.y),
        options=schedule,
        smoothing=SmoothingSchedule(EPS_START, EPS_TARGET, name="eps"),
        events=events,
    )
    return _solution(planning, base, result, list(fixed.steps), began)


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


def _solution(planning, base, result: FreeTimeResult, r_steps, began) -> Solution:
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
    smoothing = [phase for phase in result.phases if phase.name == "smoothing"]
    solution.smoothing = {
        "parameter": "eps",
        "start": EPS_START,
        "target": EPS_TARGET,
        "reached": result.eps,
        "steps": len(smoothing[-1].steps) if smoothing else 0,
        "cost_scale": limited.cost_scale,
        "solved_limits": solved_limits(limited.items),
        "barrier_cost": barrier_share(limited, physical),
    }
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
    at_R = phase == "R"
    return {
        "R_scale": float(step.p) if at_R else 1.0,
        **({} if at_R else {"phase": phase, "fields": {_FIELD[phase]: float(step.p)}}),
        "success": bool(step.success),
        "nodes": int(step.nodes),
        "iterations": int(step.niter),
        "time_s": float(step.time_s),
        "message": str(step.message),
        "refused": str(step.refused),
    }


#: What each phase's step parameter is (flexbvp.search.free_time).
_FIELD = {
    "fixed": "t_final",
    "walk": "t_final",
    "release": "time weight",
    "smoothing": "eps",
    "polish": "eps",
    "bound": "t_final",
}
