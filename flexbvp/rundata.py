"""The data of one run as the figures and the comparison read it: a summary and a trajectory.

A :class:`Run` is what an output folder of ``flexbvp solve`` holds for the comparison and the
overlays (its ``summary.json`` and its ``trajectory.csv``, docs/outputs.md), read back from the
folder by :func:`load_run` or made from a solution in memory by :func:`run_from_solution`; both
give the same numbers. :mod:`flexbvp.plots` and :mod:`flexbvp.compare` both build on this module,
which imports neither of them.

Whatever is read from a folder is checked here: a file that is unreadable, not UTF-8 or not in the
form flexbvp writes is a :class:`~flexbvp.exceptions.ConfigError` with one line naming the file.
"""

from __future__ import annotations

import csv
import io
import json
import os
import re
import zipfile
import zlib
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from .exceptions import ConfigError
from .result_files import TIP_COLUMNS, summary, trajectory_table

if TYPE_CHECKING:
    from .solution import Solution

__all__ = [
    "MAX_FILE_BYTES",
    "REQUIRED_COLUMNS",
    "TRAJECTORY_POINTS",
    "Run",
    "load_run",
    "read_solution_mesh",
    "read_summary",
    "read_trajectory",
    "run_from_solution",
    "unique_names",
]

#: the default of ``output.samples``: the uniform samples of ``trajectory.csv`` over ``[0, tf]``
TRAJECTORY_POINTS = 401
#: the largest summary.json or trajectory.csv read (far above what flexbvp writes for any arm)
MAX_FILE_BYTES = 64 * 2**20
#: the columns every overlay needs; the indexed ones (theta_1, ...) are found by prefix
REQUIRED_COLUMNS = ("t", *TIP_COLUMNS)
# the objects of summary.json the comparison reads: the first two always, the rest when present
_SUMMARY_OBJECTS = ("cost", "metrics")
_SUMMARY_OPTIONAL_OBJECTS = ("solver",)


@dataclass
class Run:
    """One run as the comparison sees it: its summary and its sampled trajectory.

    Parameters
    ----------
    name : str
        The label of the run in tables and legends.
    summary : dict
        The content of ``summary.json``.
    columns : dict of str to ndarray, each shape (m,)
        The columns of ``trajectory.csv``.
    folder : Path or None
        Where the run was read from (``None`` for a run made from a solution in memory).
    """

    name: str
    summary: dict
    columns: dict[str, np.ndarray]
    folder: Path | None = None

    @property
    def t(self) -> np.ndarray:
        """The sample times, shape (m,)."""
        return self.columns["t"]

    def series(self, prefix: str) -> np.ndarray:
        """The indexed columns ``prefix_1, prefix_2, ...`` stacked: shape (k, m), k may be 0.

        ``theta`` does not pick up ``theta_dot_1``: the index must follow the prefix directly.
        """
        pattern = re.compile(rf"^{re.escape(prefix)}_(\d+)$")
        found = sorted(
            (int(match.group(1)), key) for key in self.columns if (match := pattern.match(key))
        )
        if not found:
            return np.zeros((0, self.t.size))
        return np.vstack([self.columns[key] for _, key in found])


# ------------------------------------------------------------------------------------ reading
def _read_text(path: Path) -> str:
    """The text of a UTF-8 file (a byte-order mark is dropped), or a ConfigError naming it."""
    try:
        size = path.stat().st_size
        if size > MAX_FILE_BYTES:
            raise ConfigError(
                [
                    f"{path}: {size} bytes, more than the {MAX_FILE_BYTES} a flexbvp output "
                    "file can have"
                ]
            )
        return path.read_text(encoding="utf-8-sig")
    except UnicodeDecodeError as error:
        raise ConfigError(
            [f"{path}: not a UTF-8 text file (byte {error.start} cannot be decoded)"]
        ) from None
    except OSError as error:
        raise ConfigError([f"{path}: cannot be read ({error.strerror or error})"]) from None


def read_summary(path: str | os.PathLike[str]) -> dict:
    """The content of a ``summary.json``, checked to be one flexbvp writes.

    Raises
    ------
    ConfigError
        If the file cannot be read, is not UTF-8 JSON, or lacks the objects ``cost`` and
        ``metrics`` (or has a ``solver`` that is not an object, or ``warnings`` that are not a
        list of strings).
    """
    path = Path(path)
    text = _read_text(path)
    try:
        summary = json.loads(text)
    except json.JSONDecodeError as error:
        raise ConfigError([f"{path}: not valid JSON ({error})"]) from None
    except RecursionError:
        raise ConfigError([f"{path}: not a flexbvp summary (nested too deeply)"]) from None
    if not isinstance(summary, dict) or any(key not in summary for key in _SUMMARY_OBJECTS):
        raise ConfigError([f"{path}: not a flexbvp summary (no 'cost' and 'metrics')"])
    wrong = [
        key
        for key in (*_SUMMARY_OBJECTS, *_SUMMARY_OPTIONAL_OBJECTS)
        if key in summary and not isinstance(summary[key], dict)
    ]
    if wrong:
        raise ConfigError(
            [
                f"{path}: not a flexbvp summary ({' and '.join(map(repr, wrong))} must be "
                + ("an object)" if len(wrong) == 1 else "objects)")
            ]
        )
    warnings = summary.get("warnings", [])
    if not isinstance(warnings, list) or not all(isinstance(w, str) for w in warnings):
        raise ConfigError([f"{path}: not a flexbvp summary ('warnings' must be a list of text)"])
    torques = summary["metrics"].get("max_abs_torque", [])
    if not isinstance(torques, list) or not all(
        v is None or (isinstance(v, int | float) and not isinstance(v, bool)) for v in torques
    ):
        raise ConfigError(
            [f"{path}: not a flexbvp summary ('metrics.max_abs_torque' must be a list of numbers)"]
        )
    return summary


def read_trajectory(path: str | os.PathLike[str]) -> dict[str, np.ndarray]:
    """The columns of a ``trajectory.csv``, checked to be one flexbvp writes.

    Returns
    -------
    dict of str to ndarray, each shape (m,)
        In the file's column order.

    Raises
    ------
    ConfigError
        If the file cannot be read or is not UTF-8; if its header lacks a required column
        (``t`` and the tip columns, docs/outputs.md), names a column twice or has an empty name;
        if a row has another number of cells than the header or a cell is not a number; if it
        has fewer than two samples; if its times do not increase from row to row.
    """
    path = Path(path)
    text = _read_text(path)
    try:
        rows = list(csv.reader(io.StringIO(text, newline="")))
    except csv.Error as error:
        raise ConfigError([f"{path}: not a CSV file ({error})"]) from None
    if not rows:
        raise ConfigError([f"{path}: empty, expected a header and at least two rows of samples"])
    header = rows[0]
    missing = [name for name in REQUIRED_COLUMNS if name not in header]
    if missing:
        raise ConfigError(
            [f"{path}: not a flexbvp trajectory.csv (missing columns: {', '.join(missing)})"]
        )
    repeated = sorted({name for name in header if header.count(name) > 1})
    if repeated or "" in header:
        what = "an empty column name" if "" in header else f"columns named twice: {repeated}"
        raise ConfigError([f"{path}: not a flexbvp trajectory.csv ({what})"])
    samples = rows[1:]
    if len(samples) < 2:
        raise ConfigError(
            [f"{path}: expected a header and at least two rows of samples, found {len(rows)} lines"]
        )
    for line, row in enumerate(samples, start=2):
        if len(row) != len(header):
            raise ConfigError(
                [f"{path}: line {line} has {len(row)} values, the header {len(header)} columns"]
            )
    values = np.empty((len(samples), len(header)))
    for line, row in enumerate(samples, start=2):
        for column, cell in enumerate(row):
            try:
                values[line - 2, column] = float(cell)
            except ValueError:
                raise ConfigError(
                    [f"{path}: line {line}, column {header[column]}: {cell!r} is not a number"]
                ) from None
    times = values[:, header.index("t")]
    later = np.diff(times) > 0  # False for a NaN too
    if not np.all(later):
        k = int(np.flatnonzero(~later)[0])
        raise ConfigError(
            [
                f"{path}: line {k + 3}, column t: the times must increase from row to row "
                f"(got {times[k]:g} s, then {times[k + 1]:g} s)"
            ]
        )
    return {name: values[:, k] for k, name in enumerate(header)}


def read_solution_mesh(path: str | os.PathLike[str]) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` of a ``solution.npz``: the mesh, shape (m,), and the values, shape (N, m).

    Raises
    ------
    ConfigError
        If the file cannot be read, is not an ``.npz`` archive, lacks ``t`` or ``y``, or they do
        not fit (``t`` one-dimensional, ``y`` with one column per time, both numbers).
    """
    path = Path(path)
    try:
        # our own stream: np.load leaves the file it opened open when the archive is broken
        with open(path, "rb") as stream:
            data = np.load(stream, allow_pickle=False)
            if not isinstance(data, np.lib.npyio.NpzFile):
                raise ConfigError([f"{path}: not a flexbvp solution.npz (not an .npz archive)"])
            with data:
                missing = [key for key in ("t", "y") if key not in data.files]
                if missing:
                    raise ConfigError(
                        [f"{path}: not a flexbvp solution.npz (no {' or '.join(missing)})"]
                    )
                t, y = np.array(data["t"]), np.array(data["y"])
    except ConfigError:
        raise
    except (OSError, ValueError, EOFError, zipfile.BadZipFile, zlib.error) as error:
        raise ConfigError([f"{path}: not a readable solution.npz ({error})"]) from None
    if (
        t.ndim != 1
        or t.size < 2
        or not np.issubdtype(t.dtype, np.number)
        or not np.issubdtype(y.dtype, np.number)
        or y.ndim != 2
        or y.shape[1] != t.size
    ):
        raise ConfigError(
            [
                f"{path}: not a flexbvp solution.npz (t has shape {t.shape}, y {y.shape}; "
                "expected (m,) and (N, m) with m >= 2)"
            ]
        )
    return t.astype(float), y.astype(float)


def load_run(folder: str | os.PathLike[str], name: str | None = None) -> Run:
    """Read an output folder of ``flexbvp solve``.

    Parameters
    ----------
    folder : path-like
        A folder holding ``summary.json`` and ``trajectory.csv`` (docs/outputs.md). Nothing else
        in it is read.
    name : str, optional
        The label of the run; default the problem's name from ``summary.json``.

    Returns
    -------
    Run

    Raises
    ------
    ConfigError
        If the folder does not exist, is not a flexbvp output folder, or one of the two files is
        unreadable or malformed (see :func:`read_summary` and :func:`read_trajectory`).
    """
    folder = Path(folder)
    if not folder.is_dir():
        raise ConfigError([f"{folder}: no such output folder"])
    summary_path, trajectory_path = folder / "summary.json", folder / "trajectory.csv"
    missing = [p.name for p in (summary_path, trajectory_path) if not p.is_file()]
    if missing:
        raise ConfigError([f"{folder}: not a flexbvp output folder (no {' or '.join(missing)})"])
    summary = read_summary(summary_path)
    columns = read_trajectory(trajectory_path)
    return Run(name or str(summary.get("name") or folder.name), summary, columns, folder)


def run_from_solution(solution: Solution, name: str | None = None) -> Run:
    """The :class:`Run` of a solution in memory: the same numbers its output folder would hold.

    Parameters
    ----------
    solution : flexbvp.solution.Solution
    name : str, optional
        The label of the run; default the problem's name.
    """
    header, rows = trajectory_table(solution)
    columns = {key: rows[:, k] for k, key in enumerate(header)}
    return Run(name or solution.problem.name, summary(solution), columns, None)


def unique_names(runs: Sequence[Run]) -> None:
    """Give runs that share a label distinct ones, in place: the folder's name, then a count.

    Two runs of the same problem read from ``a/p`` and ``b/q`` become ``p-name (p)`` and
    ``p-name (q)``; what is still shared after that gets `` #2``, `` #3``, ... in order.
    """
    names = [run.name for run in runs]
    for run in runs:
        if names.count(run.name) > 1 and run.folder is not None:
            run.name = f"{run.name} ({run.folder.name})"
    seen: dict[str, int] = {}
    for run in runs:
        seen[run.name] = seen.get(run.name, 0) + 1
        if seen[run.name] > 1:
            run.name = f"{run.name} #{seen[run.name]}"
