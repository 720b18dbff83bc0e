"""What a solution's ``summary.json`` and ``trajectory.csv`` hold (docs/outputs.md).

The layout of the trajectory table (its columns, in file order, and their units) belongs to the
files, not to the result: :class:`flexbvp.solution.Solution` evaluates the trajectory, and this
module lays it out. The writers (:mod:`flexbvp.report`) and the in-memory runs of the comparison
(:mod:`flexbvp.rundata`) both build on it, so a folder and a run in memory hold the same numbers.
"""

from __future__ import annotations

import math

import numpy as np

from .limits.activity import limits_summary

__all__ = [
    "json_ready",
    "COLUMN_UNITS",
    "TIMING_COLUMNS",
    "TIP_COLUMNS",
    "column_units",
    "summary",
    "trajectory_header",
    "trajectory_table",
]

#: The un-indexed columns of ``trajectory.csv`` (tip positions and errors), in file order.
TIP_COLUMNS = (
    "tip_x",
    "tip_y",
    "tip_x_rigid",
    "tip_y_rigid",
    "tip_deflection",
    "tracking_error",
)
#: The unit of each ``trajectory.csv`` column by its name without the index (docs/outputs.md).
#: Modes are normalised to a unit tip value, so elastic coordinates are in metres; "[J]" is the
#: unit of the cost (of ``x^T Q x`` integrated over time).
COLUMN_UNITS = {
    "t": "s",
    "theta": "rad",
    "theta_dot": "rad/s",
    "theta_ddot": "rad/s^2",
    "phi": "m",
    "phi_dot": "m/s",
    "u": "rad/s^2",
    "tau": "N m",
    **{name: "m" for name in TIP_COLUMNS},
    "lambda_theta": "[J]/rad",
    "lambda_theta_dot": "[J] s/rad",
    "lambda_phi": "[J]/m",
    "lambda_phi_dot": "[J] s/m",
    # a tip path in the path parameter s (dimensionless, in [0, 1]) and its timing law
    "t_final": "s",
    "s": "1",
    "s_dot": "1/s",
    "lambda_s": "[J]",
    "lambda_s_dot": "[J] s",
}
#: The columns of a tip path in s (its timing law), after the elastic rates.
TIMING_COLUMNS = ("s", "s_dot")


def column_units(header: list[str], layout) -> dict[str, str]:
    """``{column: unit}`` for a ``trajectory.csv`` header of an arm with ``layout``."""
    costate_units = []
    for name, block in layout.state_blocks.items():
        costate_units += [COLUMN_UNITS[f"lambda_{name}"]] * (block.stop - block.start)
    units = {}
    for column in header:
        stem, _, index = column.rpartition("_")
        if column in COLUMN_UNITS:
            units[column] = COLUMN_UNITS[column]
        elif stem == "lambda":
            units[column] = costate_units[int(index) - 1]
        else:
            units[column] = COLUMN_UNITS[stem]
    return units


def trajectory_header(layout) -> list[str]:
    """The column names of ``trajectory.csv`` for an arm with ``layout``: on a tip path in s
    also ``t_final`` (after ``t``) and ``s``, ``s_dot`` (after the elastic rates); ``u_i`` are
    the redundant joints' accelerations (the path's ``s_ddot`` is not among them)."""
    n, r, nu, N = layout.n, layout.r, len(layout.redundant), layout.N
    timing = layout.timing
    header = ["t", "t_final"] if timing else ["t"]
    header += [f"theta_{i}" for i in range(1, n + 1)]
    header += [f"theta_dot_{i}" for i in range(1, n + 1)]
    header += [f"theta_ddot_{i}" for i in range(1, n + 1)]
    header += [f"phi_{i}" for i in range(1, r + 1)] + [f"phi_dot_{i}" for i in range(1, r + 1)]
    header += list(TIMING_COLUMNS) if timing else []
    header += [f"u_{i}" for i in range(1, nu + 1)] + [f"tau_{i}" for i in range(1, n + 1)]
    header += list(TIP_COLUMNS)
    header += [f"lambda_{i}" for i in range(1, N + 1)]
    return header


def trajectory_table(solution, points: int | None = None) -> tuple[list[str], np.ndarray]:
    """Header and rows (shape (points, columns)) of ``trajectory.csv`` on ``points`` uniform
    times of ``[0, tf]`` (default ``output.samples`` of the problem).

    The joint accelerations are the reduced dynamics' (``qdd``: the redundant joints' ``u``,
    the dependent joints' from the task), not differences of the rates."""
    if points is None:
        points = solution.problem.output.samples
    s = solution.evaluate(np.linspace(0.0, solution.t_final, points))
    layout = solution.layout
    timing = layout.timing
    columns = [
        s["t"][None],
        *([np.full((1, points), solution.t_final)] if timing else []),
        s["theta"],
        s["theta_dot"],
        s["qdd"][: layout.n],
        s["phi"],
        s["phi_dot"],
        *([s["s"], s["s_dot"]] if timing else []),
        s["u"][: len(layout.redundant)],
        s["tau"],
        s["tip_elastic"],
        s["tip_rigid"],
        s["tip_deflection"][None],
        s["tracking_error"][None],
        s["lambda"],
    ]
    return trajectory_header(solution.layout), np.vstack(columns).T


def summary(solution) -> dict:
    """The content of ``summary.json``: the solution's own summary, the units of the
    trajectory table's columns and, when the problem has limits, what the result did with them
    (``limits``, :func:`flexbvp.limits.activity.limits_summary`; no such key otherwise)."""
    out = {
        **solution.summary(),
        "columns": column_units(trajectory_header(solution.layout), solution.layout),
    }
    # a tip path in s always has one: s_dot >= 0 (limits.path_speed.0)
    if solution.problem.limits.any or solution.problem.task.path_parameter == "s":
        out["limits"] = limits_summary(solution)
    return out


def json_ready(value):
    """``value`` with NaN and infinity as null (they are not JSON) and NumPy scalars as Python's:
    what every JSON file of flexbvp is written from."""
    if isinstance(value, np.generic):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    if isinstance(value, dict):
        return {k: json_ready(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [json_ready(v) for v in value]
    return value
