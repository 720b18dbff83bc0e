"""Sweep files: a base problem, the fields to vary and how to combine them (docs/sweep.md).

A sweep file is YAML::

    base: p2.yaml                 # a problem file, relative to the sweep file (or an example name)
    vary:
      task.t_final: [1.5, 2, 2.5]                   # a list of numbers or expressions
      objective.R[0][0]: {start: 1e-6, stop: 1e-5, num: 4}
    mode: grid                    # grid: every combination; zip: the lists side by side
    neighbours: true              # start each point from a converged neighbour's solution

:func:`load_sweep` reads and validates it as a problem file is validated
(flexbvp/config/validation.py): every problem of the file, one line each, naming the field, and
every point's problem validated as a problem file before anything is solved.
"""

from __future__ import annotations

import difflib
import itertools
import math
from collections.abc import Callable
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Any

import numpy as np

from ..config import Problem, parse_problem
from ..config.validation import field_path, field_value, read_number, with_field_values
from ..config.yaml_io import parse_yaml_text, read_text_file
from ..exceptions import ConfigError
from .progress import StageCounter

__all__ = [
    "MAX_POINTS",
    "MODES",
    "Sweep",
    "SweepPoint",
    "is_sweep_document",
    "is_sweep_file",
    "load_sweep",
    "parse_sweep",
    "with_neighbours",
]

#: The keys of a sweep file.
KEYS = ("name", "base", "vary", "mode", "neighbours")
MODES = ("grid", "zip")
#: Most points one sweep may have: a sweep of more is almost surely a typo in ``num``.
MAX_POINTS = 100_000
_RANGE_KEYS = ("start", "stop", "num")
#: The top-level keys of a problem file: a base that sets none of them is not one.
_PROBLEM_KEYS = frozenset(field.name for field in fields(Problem))


@dataclass(frozen=True)
class SweepPoint:
    """One point of a sweep: its number, folder name, place in the grid, values and problem."""

    index: int
    id: str
    grid: tuple[int, ...]
    values: dict[str, float]
    problem: Problem

    def describe(self) -> str:
        """``task.t_final = 2.5, robot.payload.mass = 0.01``: the point as progress shows it."""
        return ", ".join(f"{path} = {value:.6g}" for path, value in self.values.items())


@dataclass(frozen=True)
class Sweep:
    """A validated sweep file.

    Attributes
    ----------
    name : str
    source : str
        The sweep file (as given).
    base : Problem
        The problem every point varies.
    base_source : str
        Where the base came from (a path, or ``example NAME``).
    paths : tuple of str
        The varied fields, in the order of the file.
    axes : tuple of tuple of float
        The values of each field.
    mode : {"grid", "zip"}
    neighbours : bool
    shape : tuple of int
        The grid's shape (``grid``), or ``(number of points,)`` (``zip``).
    points : tuple of SweepPoint
        In the order of the grid (the last field varies fastest) or of the lists.
    """

    name: str
    source: str
    base: Problem
    base_source: str
    paths: tuple[str, ...]
    axes: tuple[tuple[float, ...], ...]
    mode: str
    neighbours: bool
    shape: tuple[int, ...]
    points: tuple[SweepPoint, ...]

    def to_dict(self) -> dict:
        """What ``sweep.json`` records of the sweep: enough to tell a rerun of it from another."""
        return {
            "name": self.name,
            "base": self.base.to_dict(),
            "mode": self.mode,
            "paths": list(self.paths),
            "points": [{"id": p.id, "values": p.values} for p in self.points],
        }


def load_sweep(path, progress: Callable[[str], None] | None = None) -> Sweep:
    """Read and validate a sweep file; ConfigError lists every problem, one per line.

    ``progress`` receives a line now and then while a large sweep's points are built."""
    source = str(path)
    text = read_text_file(path, "a sweep file")
    return parse_sweep(parse_yaml_text(text, source), Path(path).parent, source, progress)


def is_sweep_document(document: Any) -> bool:
    """Whether a parsed YAML document is a sweep file (it has ``vary``) rather than a problem."""
    return isinstance(document, dict) and "vary" in document


def is_sweep_file(path) -> bool:
    """Whether ``path`` is a readable YAML file holding a sweep (else: treat it as a problem)."""
    try:
        return is_sweep_document(parse_yaml_text(read_text_file(path), str(path)))
    except ConfigError:
        return False


def parse_sweep(
    document: Any,
    folder: Path | str = ".",
    source: str = "<sweep>",
    progress: Callable[[str], None] | None = None,
) -> Sweep:
    """Validate a sweep document; ``base`` paths are relative to ``folder``."""
    lines: list[str] = []
    if not isinstance(document, dict):
        raise ConfigError([f"{source}: expected a mapping with base, vary and mode"], source)
    for key in document:
        if key not in KEYS:
            close = difflib.get_close_matches(str(key), KEYS, n=1)
            hint = f"; did you mean {close[0]}?" if close else f" (keys: {', '.join(KEYS)})"
            lines.append(f"{key}: unknown key{hint}")
    base, base_source = _base(document.get("base"), Path(folder), lines)
    mode = document.get("mode", "grid")
    if mode not in MODES:
        lines.append(f"mode must be grid or zip (got {mode!r})")
    neighbours = document.get("neighbours", True)
    if not isinstance(neighbours, bool):
        lines.append(f"neighbours must be true or false (got {neighbours!r})")
    name = document.get("name", Path(source).stem or "sweep")
    if not isinstance(name, str) or not name.strip():
        lines.append(f"name must be a non-empty string (got {name!r})")
    axes = _vary(document.get("vary"), base, lines)
    shape: tuple[int, ...] = ()
    if axes and mode in MODES:
        shape = _shape(axes, mode, lines)
    if lines:
        raise ConfigError(lines, source)
    paths = tuple(axes)
    values = tuple(tuple(v) for v in axes.values())
    points = _points(base, paths, values, mode, shape, source, progress)
    return Sweep(
        name=name,
        source=source,
        base=base,
        base_source=base_source,
        paths=paths,
        axes=values,
        mode=mode,
        neighbours=neighbours,
        shape=shape,
        points=points,
    )


def _base(value: Any, folder: Path, lines: list[str]) -> tuple[Problem | None, str]:
    """The base problem. A file named as ``base`` that is not a problem file is named, never
    quoted: a sweep file from elsewhere could point its base at a file of secrets, and the
    messages of a check are made to be shown."""
    from ..examples import EXAMPLES, load_example

    if value is None:
        lines.append("base is required (a problem file, relative to the sweep file)")
        return None, ""
    if not isinstance(value, str) or not value.strip():
        lines.append(f"base must be the path of a problem file (got {_short(value)})")
        return None, ""
    path = folder / value
    if not path.exists() and value in EXAMPLES:
        return load_example(value), f"example {value}"
    try:
        # what these messages say is about the file (missing, a folder, too large), not in it
        text = read_text_file(path, "a problem file")
    except ConfigError as error:
        lines.extend(f"base: {line}" for line in error.problems)
        return None, ""
    try:
        document = parse_yaml_text(text, str(path))
    except ConfigError:
        lines.append(f"base: {path} is not valid YAML (flexbvp check {path} shows where)")
        return None, ""
    if not isinstance(document, dict) or not _PROBLEM_KEYS.intersection(map(str, document)):
        lines.append(
            f"base: {path} is not a problem file (it sets none of robot, task, initial, ...)"
        )
        return None, ""
    try:
        return parse_problem(document, str(path)), str(path)
    except ConfigError as error:
        lines.extend(f"base: {line}" for line in error.problems)
        return None, ""


def _vary(value: Any, base: Problem | None, lines: list[str]) -> dict[str, list[float]]:
    if not isinstance(value, dict) or not value:
        lines.append(
            "vary must map problem-file fields (e.g. task.t_final) to lists of values or to "
            f"{{start, stop, num}} (got {_short(value)})"
        )
        return {}
    axes: dict[str, list[float]] = {}
    canonical: dict[tuple, str] = {}
    for path, spec in value.items():
        where = f"vary.{path}"
        if not isinstance(path, str):
            lines.append(f"{where}: a field must be a dotted path such as task.t_final")
            continue
        try:
            parts = field_path(path)
        except ValueError as error:
            lines.append(f"{where}: {error}")
            continue
        if parts in canonical:
            lines.append(f"{where}: the same field as vary.{canonical[parts]}")
            continue
        canonical[parts] = path
        if base is not None:
            try:
                field_value(base, path)
            except ValueError as error:
                lines.append(f"{where}: {str(error).replace('a homotopy', 'a sweep')}")
                continue
        numbers = _values(spec, where, lines)
        if numbers is not None:
            axes[path] = numbers
    return axes


def _values(spec: Any, where: str, lines: list[str]) -> list[float] | None:
    if isinstance(spec, list):
        if not spec:
            lines.append(f"{where} must list at least one value")
            return None
        numbers = [_number(v, f"{where}[{k}]", lines) for k, v in enumerate(spec)]
        return None if any(v is None for v in numbers) else numbers
    if isinstance(spec, dict):
        bad = [k for k in spec if k not in _RANGE_KEYS]
        missing = [k for k in _RANGE_KEYS if k not in spec]
        for key in bad:
            lines.append(f"{where}.{key}: unknown key (a range has start, stop and num)")
        for key in missing:
            lines.append(f"{where}.{key} is required (a range has start, stop and num)")
        if bad or missing:
            return None
        start = _number(spec["start"], f"{where}.start", lines)
        stop = _number(spec["stop"], f"{where}.stop", lines)
        num = spec["num"]
        if isinstance(num, bool) or not isinstance(num, int) or not 1 <= num <= MAX_POINTS:
            lines.append(f"{where}.num must be a whole number from 1 to {MAX_POINTS} (got {num!r})")
            return None
        if start is None or stop is None:
            return None
        return [float(v) for v in np.linspace(start, stop, num)]
    lines.append(f"{where} must be a list of values or {{start, stop, num}} (got {_short(spec)})")
    return None


def _number(value: Any, where: str, lines: list[str]) -> float | None:
    try:
        number = read_number(value, where)
    except ConfigError as error:
        lines.extend(error.problems)
        return None
    if not math.isfinite(number):
        lines.append(f"{where} must be finite (got {value!r})")
        return None
    return float(number)


def _shape(axes: dict[str, list[float]], mode: str, lines: list[str]) -> tuple[int, ...]:
    sizes = [len(v) for v in axes.values()]
    if mode == "zip":
        if len(set(sizes)) > 1:
            listed = ", ".join(f"{p}: {len(v)}" for p, v in axes.items())
            lines.append(f"vary: mode zip needs lists of one length (got {listed})")
            return ()
        shape = (sizes[0],)
    else:
        shape = tuple(sizes)
    total = math.prod(shape)
    if total > MAX_POINTS:
        lines.append(f"vary: {total} points, more than the {MAX_POINTS} a sweep may have")
        return ()
    return shape


def _points(base, paths, axes, mode, shape, source, progress) -> tuple[SweepPoint, ...]:
    """Every point's problem, validated; ConfigError lists every invalid point's problems."""
    total = math.prod(shape)
    counter = StageCounter("reading the points", total, progress or (lambda line: None))
    width = max(4, len(str(total - 1)))
    if mode == "zip":
        grids = [(k,) for k in range(total)]
        combos = [tuple(axis[k] for axis in axes) for k in range(total)]
    else:
        grids = list(itertools.product(*(range(n) for n in shape)))
        combos = [tuple(axes[j][i] for j, i in enumerate(grid)) for grid in grids]
    points, lines = [], []
    for index, (grid, combo) in enumerate(zip(grids, combos, strict=True)):
        counter.count(index)
        values = dict(zip(paths, combo, strict=True))
        point_id = f"{index:0{width}d}"
        try:
            problem = point_problem(base, values, f"{source} point {point_id}")
        except ConfigError as error:
            shown = ", ".join(f"{p} = {v:.6g}" for p, v in values.items())
            lines.extend(f"point {point_id} ({shown}): {line}" for line in error.problems)
            continue
        points.append(SweepPoint(index, point_id, grid, values, problem))
    if lines:
        raise ConfigError(lines, source)
    return tuple(points)


def point_problem(base: Problem, values: dict[str, float], source: str) -> Problem:
    """``base`` with the fields ``values`` set, validated as a problem file (its
    ``solver.homotopy``, if any, kept)."""
    problem = with_field_values(base, values, source)
    if base.solver.homotopy is None:
        return problem
    document = problem.to_dict()
    document["solver"]["homotopy"] = base.to_dict()["solver"]["homotopy"]
    return parse_problem(document, source)


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def with_neighbours(sweep: Sweep, neighbours: bool) -> Sweep:
    """The sweep with neighbour starts switched on or off."""
    return replace(sweep, neighbours=neighbours)
