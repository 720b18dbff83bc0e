"""One point of a sweep, solved and written where it runs (a pool process or a Dask worker).

:func:`solve_point` is the whole job of a worker: claim the point's output folder
(:mod:`flexbvp.output_folder`), solve -- from the neighbour's solution when there is one, by a
homotopy in the fields that differ (:func:`flexbvp.search.homotopy.solve_by_homotopy`), and from a
cold start when that fails or ends on an extremal that is not a minimum -- and write the usual
output folder (:func:`flexbvp.report.write_staged`) with ``sweep-point.json`` beside the results.
Its arguments and result are plain data, so that a process pool or a Dask cluster can move them.
"""

from __future__ import annotations

import json
import time
import traceback
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..output_folder import MARKER

__all__ = ["POINT_FILE", "Neighbour", "PointOutcome", "PointTask", "read_point", "solve_point"]

#: The file of a point's output folder that says how the sweep solved it.
POINT_FILE = "sweep-point.json"


@dataclass(frozen=True)
class Neighbour:
    """A converged neighbour: its id, its values of the swept fields and its solution mesh,
    and, for a problem with limits, its smoothing record (``summary.json["limits"]
    ["smoothing"]``; None when its plan is the optimum without limits)."""

    id: str
    values: dict[str, float]
    t: np.ndarray
    y: np.ndarray
    smoothing: dict | None = None


@dataclass(frozen=True)
class PointTask:
    """What a worker needs to solve one point (plain data)."""

    id: str
    values: dict[str, float]
    document: dict  # the point's problem, as Problem.to_dict() gives it
    folder: str  # absolute path of OUT/points/<id>
    neighbour: Neighbour | None = None
    plots: bool = False
    method: str | None = None


@dataclass
class PointOutcome:
    """What a worker sends back: the point's summary and record, or the error that stopped it.

    ``t`` and ``y`` are the solution's mesh when it is a converged local minimum (a start for
    the point's neighbours), else None; ``smoothing`` the limits' smoothing record of the
    summary (None without one).
    """

    id: str
    summary: dict | None
    record: dict
    error: str = ""
    t: np.ndarray | None = None
    y: np.ndarray | None = None
    lines: list[str] = field(default_factory=list)
    smoothing: dict | None = None

    @property
    def usable(self) -> bool:
        return self.t is not None


def solve_point(task: PointTask) -> PointOutcome:
    """Solve one point and write its output folder (see the module docstring).

    Never raises for what a point can get wrong (an invalid problem, a solve that cannot start,
    a folder that cannot be claimed): the outcome's ``error`` says what happened and nothing of
    the point is left on disk.
    """
    from ..config import parse_problem
    from ..exceptions import FlexbvpError
    from ..output_folder import claim
    from ..report import write_staged

    began = time.perf_counter()
    record = {"id": task.id, "values": task.values, "start": "cold", "neighbour": None}
    held = None
    try:
        problem = parse_problem(task.document, f"point {task.id}")
        # force: a folder there is an incomplete one (the driver skips complete ones), and only
        # a folder flexbvp wrote is ever replaced
        held = claim(
            task.folder, force=True, kind="sweep point", label=f"point {task.id}: output folder"
        )
        solution, record["start"], record["neighbour"] = _solve(problem, task)
        record["wall_time_s"] = time.perf_counter() - began
        write_staged(solution, held, plots=task.plots)
        record["wall_time_s"] = time.perf_counter() - began
        (held.staging / POINT_FILE).write_text(json.dumps(record, indent=2) + "\n", "utf-8")
        summary = json.loads((held.staging / "summary.json").read_text("utf-8"))
        held.commit()
    except FlexbvpError as error:
        return PointOutcome(task.id, None, record, error=_one_line(error))
    except Exception as error:  # an internal error: the sweep goes on, the point says why
        where = traceback.extract_tb(error.__traceback__)[-1]
        text = f"internal error: {type(error).__name__}: {error} ({Path(where.filename).name}:"
        return PointOutcome(task.id, None, record, error=f"{text}{where.lineno})")
    finally:
        if held is not None:
            held.release()
    usable = solution.success and solution.second_order.minimum
    return PointOutcome(
        task.id,
        summary,
        record,
        t=solution.mesh if usable else None,
        y=solution.y_mesh if usable else None,
        smoothing=limits_smoothing(summary),
    )


def limits_smoothing(summary: dict) -> dict | None:
    """The limits' smoothing record of a point's ``summary.json`` (None without one)."""
    limits = summary.get("limits")
    smoothing = limits.get("smoothing") if isinstance(limits, dict) else None
    return smoothing if isinstance(smoothing, dict) else None


def _solve(problem, task: PointTask):
    """``(solution, how it started, the neighbour's id or None)``."""
    from ..exceptions import FlexbvpError
    from ..options import SolveOptions
    from ..search.homotopy import solve_by_homotopy
    from ..search.solve import solve

    # the sweep's workers use every core already: a point's direct starts are solved in turn
    options = SolveOptions.from_problem(problem, method=task.method).replace(parallel=False)
    neighbour = task.neighbour
    if neighbour is not None:
        changed = {
            path: value for path, value in neighbour.values.items() if value != task.values[path]
        }
        why = "no field differs"
        if changed and problem.limits.any:
            solution, why, _ = from_limited_neighbour(problem, options, neighbour, changed)
            if solution is not None:
                return solution, "neighbour", neighbour.id
        elif changed:
            try:
                solution = solve_by_homotopy(
                    problem, changed, options=options, start_mesh=(neighbour.t, neighbour.y)
                )
            except FlexbvpError as error:  # e.g. a singular reduction on the way
                why = _one_line(error)
            else:
                if solution.success and solution.second_order.minimum:
                    return solution, "neighbour", neighbour.id
                why = "not a minimum" if solution.success else "did not converge"
        return solve(problem, options=options), f"cold (neighbour start: {why})", neighbour.id
    return solve(problem, options=options), "cold", None


def from_limited_neighbour(problem, options, neighbour: Neighbour, changed):
    """``(solution, None, route)`` of a point with limits reached from its neighbour, or
    ``(None, why not, route)``; ``route`` is "moved" or "without limits first" (below).

    Only limits may differ: the problem without them is then the neighbour's. When the
    neighbour's plan is that problem's optimum (no smoothing record), or the point's limits
    are all at least as wide as the neighbour's, the problem without limits is solved from the
    neighbour's plan and the limits reached from its optimum as always; otherwise the limits
    move from the neighbour's to the point's
    (:func:`flexbvp.search.limited.solve_limits_from_plan`)."""
    from ..exceptions import FlexbvpError
    from ..search.limited import EPS_TARGET, is_limit, solve_limits_from_plan
    from ..search.solve import solve

    if not all(is_limit(path) for path in changed):
        why = "fields other than the limits differ"
        return None, why, ""
    smoothing = neighbour.smoothing
    plan = (neighbour.t, neighbour.y)
    route = "without limits first"
    try:
        if smoothing is None or _all_wider(problem, smoothing):
            solution = solve(problem, options=options, guess=plan)
        elif smoothing.get("reached") != EPS_TARGET or "cost_scale" not in smoothing:
            return None, "the neighbour's smoothing did not reach its target", "moved"
        else:
            route = "moved"
            solution = solve_limits_from_plan(problem, options, None, plan, smoothing)
    except FlexbvpError as error:
        return None, _one_line(error), route
    if solution.success and solution.second_order.minimum:
        return solution, None, route
    return None, "not a minimum" if solution.success else "did not converge", route


def _all_wider(problem, smoothing: dict) -> bool:
    """Whether each of the point's limits contains the neighbour's solved one."""
    solved = smoothing.get("solved_limits") or {}
    for kind in ("torque", "joint_velocity", "joint_angle", "acceleration", "tip_deflection"):
        for index, lower, upper in problem.limits.intervals(kind):
            theirs = solved.get(f"limits.{kind}.{index}")
            if theirs is None:
                continue
            low = -np.inf if theirs[0] is None else theirs[0]
            high = np.inf if theirs[1] is None else theirs[1]
            if lower > low or upper < high:
                return False
    return True


def _one_line(error: Exception) -> str:
    problems = getattr(error, "problems", None)
    return "; ".join(problems) if problems else str(error)


def read_point(folder: Path) -> tuple[dict, dict] | None:
    """``(summary, record)`` of a complete point folder, or None if it is not complete."""
    folder = Path(folder)
    if not (folder / MARKER).is_file():
        return None
    try:
        summary = json.loads((folder / "summary.json").read_text("utf-8"))
        record = json.loads((folder / POINT_FILE).read_text("utf-8"))
    except (OSError, ValueError):
        return None
    return summary, record
