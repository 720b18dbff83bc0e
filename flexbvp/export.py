"""``flexbvp export OUT``: a plan at a controller's rate, as CSV, NPZ, MAT or a joint trajectory.

The rows are evaluated from the solver's interpolant (:func:`flexbvp.saved_solution.load_solution`
rebuilds it from the folder), never resampled from ``trajectory.csv``: every joint's angle, rate
and acceleration (the dependent joints' accelerations from the task, as the reduced dynamics give
them, ``qdd`` of :meth:`Solution.evaluate`, not by differencing), the torques, the elastic
coordinates and the tip (docs/outputs.md, "flexbvp export").

The accuracy of the rows is measured on them and written with them (:func:`accuracy`): the
interpolant's residual ``r = y' - f(t, y)``, the amount by which the exported rates are not the
derivative of the exported angles (and the accelerations not that of the rates), and the tip's
distance from the path.
"""

from __future__ import annotations

import csv
import io
import json
import math
import os
import re
import sys
import tempfile
from pathlib import Path

import numpy as np

from .exceptions import ConfigError
from .result_files import COLUMN_UNITS, TIP_COLUMNS, json_ready

__all__ = [
    "DEFAULT_RATE",
    "FORMATS",
    "accuracy",
    "export",
    "export_header",
    "export_table",
    "joint_trajectory",
    "sample_times",
]

FORMATS = ("csv", "npz", "mat", "json")
#: Rows per second when neither a rate nor a time step is given: a drive's usual servo rate.
DEFAULT_RATE = 1000.0
#: The units of the columns only the export has (the others: :data:`COLUMN_UNITS`).
_UNITS = {**COLUMN_UNITS, "theta_ddot": "rad/s^2", "phi_ddot": "m/s^2"}
# Points per mesh interval at which the interpolant's residual is measured. It vanishes at the
# nodes and the midpoint (the collocation conditions) and has a bump in each half: 48 points, 24
# across a bump, find its top to within about 1 - cos(pi / 48), 0.2 %, of it.
_RESIDUAL_POINTS = 48


def export_header(layout, *, everything: bool = False) -> list[str]:
    """The columns of an export of an arm with ``layout``, in file order.

    The default: ``t``, each joint's angle, rate and acceleration, the torques, the elastic
    coordinates and their rates, and the tip. ``everything`` adds the elastic accelerations and
    the controls ``u``.
    """
    n, r, nu = layout.n, layout.r, len(layout.redundant)

    def indexed(stem, count):
        return [f"{stem}_{i}" for i in range(1, count + 1)]

    header = ["t", *indexed("theta", n), *indexed("theta_dot", n), *indexed("theta_ddot", n)]
    header += [*indexed("tau", n), *indexed("phi", r), *indexed("phi_dot", r)]
    if everything:
        header += [*indexed("phi_ddot", r), *indexed("u", nu)]
    return header + list(TIP_COLUMNS)


def chosen_columns(layout, asked: str | None) -> list[str]:
    """The columns named in ``asked`` (comma-separated; a name without its index, ``theta``,
    stands for all of them), in the order given; ``None``: :func:`export_header`.

    Raises ConfigError naming an unknown column and the known ones.
    """
    if asked is None:
        return export_header(layout)
    known = export_header(layout, everything=True)
    chosen, unknown = ["t"], []
    for name in (part.strip() for part in asked.split(",")):
        if not name:
            continue
        pattern = re.compile(rf"^{re.escape(name)}_\d+$")
        matches = [name] if name in known else [c for c in known if pattern.match(c)]
        if not matches:
            unknown.append(name)
        chosen += [c for c in matches if c not in chosen]
    if unknown:
        raise ConfigError(
            [
                f"--columns: unknown column{'s' if len(unknown) > 1 else ''} "
                f"{', '.join(unknown)}; known: {', '.join(known)}"
            ]
        )
    return chosen


def checked_step(rate: float | None, dt: float | None) -> tuple[float | None, float]:
    """``(rate, dt)`` with ``dt = 1 / rate`` (``rate`` None when a step was given); raises
    ConfigError when they are not positive finite numbers."""
    if rate is not None and dt is not None:
        raise ConfigError(["give --rate or --dt, not both"])
    if dt is None:
        rate = DEFAULT_RATE if rate is None else rate
        if not (math.isfinite(rate) and rate > 0):
            raise ConfigError([f"--rate must be a number of rows per second > 0 (got {rate:g})"])
        return rate, 1.0 / rate
    if not (math.isfinite(dt) and dt > 0):
        raise ConfigError([f"--dt must be a time step in seconds > 0 (got {dt:g})"])
    return None, dt


def sample_times(t_final: float, *, rate: float | None = None, dt: float | None = None):
    """``k dt`` for ``k = 0, 1, ...`` up to ``t_final`` (``dt = 1 / rate``), and ``t_final`` last
    when it is not on that grid (within ``1e-9 dt``).

    Raises ConfigError when the rate or the step is not a positive finite number, or gives more
    than ten million rows.
    """
    rate, dt = checked_step(rate, dt)
    steps = math.floor(t_final / dt * (1 + 1e-12) + 1e-9)
    if steps + 2 > 10_000_000:
        raise ConfigError([f"--rate/--dt: {steps + 1} rows (more than 10 000 000); choose fewer"])
    k = np.arange(steps + 1, dtype=float)
    times = k / rate if rate is not None else k * dt
    if t_final - times[-1] > 1e-9 * dt:
        times = np.append(times, t_final)
    return np.minimum(times, t_final)


def _values(solution, times: np.ndarray) -> dict[str, np.ndarray]:
    """Every exportable column at ``times``, by name."""
    s = solution.evaluate(times)
    n = solution.layout.n
    blocks = {
        "theta": s["theta"],
        "theta_dot": s["theta_dot"],
        "theta_ddot": s["qdd"][:n],
        "tau": s["tau"],
        "phi": s["phi"],
        "phi_dot": s["phi_dot"],
        "phi_ddot": s["qdd"][n:],
        "u": s["u"],
    }
    values = {"t": s["t"]}
    for stem, block in blocks.items():
        values.update({f"{stem}_{i}": row for i, row in enumerate(block, start=1)})
    tips = (s["tip_elastic"][0], s["tip_elastic"][1], s["tip_rigid"][0], s["tip_rigid"][1],
            s["tip_deflection"], s["tracking_error"])  # fmt: skip
    values.update(dict(zip(TIP_COLUMNS, tips, strict=True)))
    return values


def export_table(solution, times, columns: list[str]) -> np.ndarray:
    """The rows, shape (len(times), len(columns)), of the named columns at ``times``."""
    values = _values(solution, np.asarray(times, dtype=float))
    return np.column_stack([values[name] for name in columns])


def units(columns: list[str]) -> dict[str, str]:
    """``{column: unit}``."""
    return {c: _UNITS[c if c in _UNITS else c.rpartition("_")[0]] for c in columns}


def accuracy(solution, times: np.ndarray) -> dict:
    """How far the exported rows can be trusted, measured on them and on the solver's own test
    points.

    ``r = y' - f(t, y)`` is the interpolant's residual (its derivative against the dynamics),
    taken at ``times`` and at 48 points inside every mesh interval (it is zero at the nodes and
    midpoints by construction, and largest in between). Returned:
    its largest size on each state block, in that block's derivative's unit: for ``theta`` it
    is how far the exported rates are from the angles' own derivative (rad/s), for
    ``theta_dot`` how far the exported accelerations (``f``) are from the rates' derivative
    (rad/s^2); and ``int_0^tf |r| dt`` of each, the error in the angles (rad) and rates (rad/s)
    this residual makes over the motion before the dynamics amplify or damp it. Also the
    solver's own test (``max_residual`` against ``tol``: the rms residual of a mesh interval,
    relative to ``1 + |f|`` in scaled variables) and the largest tracking error (m).
    """
    mesh, lay = solution.mesh, solution.layout
    h = np.diff(mesh)
    fractions = (np.arange(_RESIDUAL_POINTS) + 0.5) / _RESIDUAL_POINTS
    inner = (mesh[:-1, None] + h[:, None] * fractions[None, :]).ravel()
    points = np.unique(np.concatenate([np.asarray(times, dtype=float), inner]))
    sol = solution._sol
    derivative = sol.derivative() if hasattr(sol, "derivative") else None
    blocks = {}
    if derivative is not None:
        y = np.asarray(sol(points))
        with np.errstate(all="ignore"):
            f = solution.ocp.rhs(points, y, solution.R_scale)
        residual = np.asarray(derivative(points)) - f
        steps = np.diff(points)
        weights = np.zeros(points.size)  # the trapezoid rule's on these points
        weights[:-1] += steps / 2
        weights[1:] += steps / 2
        for name, block in lay.state_blocks.items():
            size = np.max(np.abs(residual[block]), axis=1) if block.stop > block.start else []
            integral = np.abs(residual[block]) @ weights
            blocks[name] = {
                "max_residual": [float(v) for v in size],
                "residual_unit": _derivative_unit(name),
                "integrated_residual": [float(v) for v in integral],
                "integrated_unit": _UNITS[name],
            }
    stats = solution.stats
    return {
        "interpolant": (
            "the cubic Hermite spline through y = [x; lambda] and f(t, y) at the solver's "
            f"{mesh.size} mesh nodes (collocation's own interpolant)"
            if solution.control_nodes is None  # a direct plan's (flexbvp.direct_plan)
            else "the cubic Hermite spline through x and f(t, x, u) at the direct plan's "
            f"{mesh.size} nodes, u linear between them (the trapezoidal transcription's)"
        ),
        "solver_method": stats.method,
        "solver_tol": float(solution.problem.solver.tol),
        "solver_max_residual": float(stats.max_residual),
        "residual": blocks,
        "max_tracking_error": float(np.max(solution.evaluate(times)["tracking_error"])),
        "max_tracking_error_unit": "m",
    }


def _derivative_unit(name: str) -> str:
    unit = _UNITS[name]
    return {"rad": "rad/s", "rad/s": "rad/s^2", "m": "m/s", "m/s": "m/s^2"}[unit]


def _metadata(solution, folder: Path, columns: list[str], times: np.ndarray) -> dict:
    return {
        "source": str(folder),
        "problem": solution.problem.name,
        "success": solution.success,
        "t_final": solution.t_final,
        "rows": int(times.size),
        "time_step": float(times[1] - times[0]) if times.size > 1 else None,
        "columns": units(columns),
        "accuracy": accuracy(solution, times),
    }


def _accuracy_lines(meta: dict) -> list[str]:
    """The header lines of a CSV export: what the rows are and how accurate."""
    acc = meta["accuracy"]
    lines = [
        f"flexbvp export of {meta['source']} ({meta['problem']}, success {meta['success']}): "
        f"{meta['rows']} rows, from the solver's interpolant ({acc['interpolant']})",
        "units: " + ", ".join(f"{c} [{u}]" for c, u in meta["columns"].items()),
        f"solver: {acc['solver_method']}, max_residual {acc['solver_max_residual']:.3g} "
        f"against tol {acc['solver_tol']:.3g} (rms residual of a mesh interval relative to "
        "1 + |f|, scaled variables)",
    ]
    for name, block in acc["residual"].items():
        if not block["max_residual"]:
            continue
        lines.append(
            f"residual d/dt({name}) - f: at most "
            + ", ".join(f"{v:.3g}" for v in block["max_residual"])
            + f" {block['residual_unit']}; integrated over [0, tf]: "
            + ", ".join(f"{v:.3g}" for v in block["integrated_residual"])
            + f" {block['integrated_unit']}"
        )
    lines.append(f"tracking error at most {acc['max_tracking_error']:.3g} m")
    return lines


def joint_trajectory(solution, times: np.ndarray, metadata: dict | None = None) -> dict:
    """The plan as a joint trajectory message (ROS ``trajectory_msgs/JointTrajectory``):
    ``joint_names`` and ``points`` with ``positions`` (rad), ``velocities`` (rad/s),
    ``accelerations`` (rad/s^2), ``effort`` (N m) and ``time_from_start`` ``{sec, nanosec}``."""
    values = _values(solution, times)
    n = solution.layout.n
    joints = [f"joint_{i}" for i in range(1, n + 1)]

    def row(stem, k):
        return [float(values[f"{stem}_{i}"][k]) for i in range(1, n + 1)]

    points = []
    for k, t in enumerate(times):
        nanoseconds = int(round(float(t) * 1e9))
        points.append(
            {
                "positions": row("theta", k),
                "velocities": row("theta_dot", k),
                "accelerations": row("theta_ddot", k),
                "effort": row("tau", k),
                "time_from_start": {"sec": nanoseconds // 10**9, "nanosec": nanoseconds % 10**9},
            }
        )
    message = {
        "header": {"stamp": {"sec": 0, "nanosec": 0}, "frame_id": ""},
        "joint_names": joints,
        "points": points,
    }
    if metadata is not None:
        message["flexbvp"] = metadata
    return message


def _format_of(fmt: str | None, output: str | None) -> str:
    if fmt is None:
        suffix = Path(output).suffix.lstrip(".").lower() if output else ""
        fmt = suffix if suffix in FORMATS else "csv"
    if fmt not in FORMATS:
        raise ConfigError([f"--format must be one of {', '.join(FORMATS)} (got {fmt!r})"])
    if output is None and fmt in ("npz", "mat"):
        raise ConfigError([f"--format {fmt} is binary: give the file to write with -o"])
    return fmt


def _csv_text(columns, rows, meta) -> str:
    # the column names first, then the notes: numpy.genfromtxt(names=True), numpy.loadtxt
    # (skiprows=1) and pandas.read_csv(comment="#") then all read the file as it is
    stream = io.StringIO(newline="")
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(columns)
    for line in _accuracy_lines(meta):
        stream.write(f"# {line}\n")
    writer.writerows([[f"{v:.12g}" for v in row] for row in rows])
    return stream.getvalue()


def _write_atomically(path: Path, write) -> None:
    """``write(temporary_path)``, then the file renamed into place: never half a file."""
    folder = path.parent if str(path.parent) else Path(".")
    if not folder.is_dir():
        raise ConfigError([f"-o {path}: the folder {folder} does not exist"])
    handle, temporary = tempfile.mkstemp(prefix=f".{path.name}.", dir=folder)
    os.close(handle)
    try:
        write(temporary)
        os.replace(temporary, path)
    finally:
        if os.path.exists(temporary):
            os.unlink(temporary)


def export(
    folder,
    output: str | None = None,
    *,
    rate: float | None = None,
    dt: float | None = None,
    fmt: str | None = None,
    columns: str | None = None,
    stdout=None,
    progress=None,
) -> int:
    """Write the export of the output folder ``folder`` to ``output`` (or ``stdout``: csv and
    json only); returns the number of rows.

    Parameters
    ----------
    folder : path-like
        An output folder of ``flexbvp solve``.
    output : str, optional
        The file to write; its suffix gives the format when ``fmt`` is None.
    rate, dt : float, optional
        Rows per second, or the time step in seconds (one of them; default
        :data:`DEFAULT_RATE`).
    fmt : {"csv", "npz", "mat", "json"}, optional
    columns : str, optional
        Comma-separated column names (:func:`chosen_columns`); not for json, whose fields are
        those of the message.

    Raises
    ------
    ConfigError
        One line naming what is wrong: the folder, the rate or step, a column, the format.
    """
    from .saved_solution import load_solution

    fmt = _format_of(fmt, output)
    if fmt == "json" and columns is not None:
        raise ConfigError(["--columns does not apply to --format json (a joint trajectory)"])
    checked_step(rate, dt)  # before the folder is read
    folder = Path(folder)
    solution = load_solution(folder, progress)
    times = sample_times(solution.t_final, rate=rate, dt=dt)
    names = chosen_columns(solution.layout, columns)
    meta = _metadata(solution, folder, names, times)
    stdout = stdout or sys.stdout
    if fmt == "json":
        text = json.dumps(json_ready(joint_trajectory(solution, times, meta))) + "\n"
        return _emit_text(text, output, stdout, times.size)
    rows = export_table(solution, times, names)
    if fmt == "csv":
        return _emit_text(_csv_text(names, rows, meta), output, stdout, times.size)
    arrays = {name: rows[:, k] for k, name in enumerate(names)}
    described = json.dumps(json_ready(meta))
    if fmt == "npz":

        def write(path):
            with open(path, "wb") as stream:
                np.savez_compressed(stream, **arrays, metadata=np.array(described))
    else:
        from scipy.io import savemat

        def write(path):
            savemat(path, {**arrays, "columns": np.array(names, dtype=object),
                           "metadata": described}, do_compression=True)  # fmt: skip

    _write_atomically(Path(output), write)
    return int(times.size)


def _emit_text(text: str, output, stdout, count: int) -> int:
    if output is None:
        stdout.write(text)
    else:
        _write_atomically(Path(output), lambda path: Path(path).write_text(text, encoding="utf-8"))
    return int(count)

