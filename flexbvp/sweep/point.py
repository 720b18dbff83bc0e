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
    """A converged neighbour: its id, its values of the swept fields and its solution mesh."""

    id: str
    values: dict[str, float]
    t: np.ndarray
    y: np.ndarray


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
    the point's neighbours), else None.
    """

    id: str
    summary: dict | None
    record: dict
    error: str = ""
    t: np.ndarray | None = None
    y: np.ndarray | None = None
    lines: list[str] = field(default_factory=list)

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
    )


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
        if changed:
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
