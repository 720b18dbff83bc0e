"""The ``solver`` section: method, tolerance, node budget, continuation, homotopy and search.

Only the homotopy's form is checked here; what its paths name, and whether its start problem is
valid, needs the whole problem (:mod:`.validation`).
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np

from .paths import field_path, format_path
from .reader import (
    POSITIVE,
    Problems,
    Section,
    between,
    checked,
    describe,
    ge,
    join_path,
    keys_of,
    to_float,
)
from .schema import SEARCH_PATHS, Homotopy, HomotopyField, Solver

__all__ = [
    "MAX_HOMOTOPY_STEPS",
    "MEMORY_SIZE_PATTERN",
    "METHODS",
    "MIN_MEMORY_LIMIT",
    "MIN_NODES",
    "MIN_TOL",
    "parse_memory_size",
    "parse_solver",
]

#: The values of ``solver.method``.
METHODS = ("auto", "collocation", "collocation6", "shooting")

#: The most equal steps ``solver.homotopy.steps`` may ask for.
MAX_HOMOTOPY_STEPS = 1000
#: The smallest ``solver.tol``: 100 machine epsilons. Below it a residual is rounding error;
#: SciPy's ``solve_bvp`` raises such a tolerance to this with a warning, and both methods
#: (flexbvp/solvers/collocation.py, flexbvp/solvers/shooting/setup.py) refuse it.
MIN_TOL = 100 * float(np.finfo(float).eps)
# The solve's own meshes (flexbvp/planner.py, flexbvp/search/strategy.py,
# flexbvp/solvers/step_control.py): the first guess has SolveOptions.guess_nodes nodes and each
# direct start DIRECT_INTERVALS intervals, each at most half of max_nodes so that the solves
# refining it have room; each continuation step gets at least NODE_BUDGET_FLOOR nodes.
_FIRST_GUESS_NODES = 101
_DIRECT_NODES = 101
_STEP_NODES = 600
#: The smallest ``solver.max_nodes``: a continuation step's smallest budget, which also holds
#: the first meshes twice over. Below it the search starves (the paper's joint-velocity problem:
#: no result within 400 s at 100 nodes, an internal error at 200 and 202, converged at 600).
MIN_NODES = max(_STEP_NODES, 2 * _FIRST_GUESS_NODES, 2 * _DIRECT_NODES)
#: The smallest ``solver.memory_limit``, in bytes: a plain number below it is almost surely a size
#: meant in other units (``4`` for 4 GB).
MIN_MEMORY_LIMIT = 10**6
# The units of a memory size, case-insensitive: powers of 1000 and of 1024.
_MEMORY_UNITS = {
    "b": 1,
    "kb": 10**3,
    "mb": 10**6,
    "gb": 10**9,
    "tb": 10**12,
    "kib": 2**10,
    "mib": 2**20,
    "gib": 2**30,
    "tib": 2**40,
}
#: A memory size's form (a number and a unit), also the JSON Schema's pattern.
MEMORY_SIZE_PATTERN = r"^\s*([-+]?[0-9]+(?:\.[0-9]*)?(?:[eE][+-]?[0-9]+)?)\s*([a-zA-Z]+)\s*$"
_MEMORY_SIZE = re.compile(MEMORY_SIZE_PATTERN)
_TOL_CHECKS = [
    (lambda v: 0 < v < 1, "must be > 0 and < 1"),
    (
        lambda v: v >= MIN_TOL,
        f"must be at least {MIN_TOL:.3g}, 100 machine epsilons: below it the residual the "
        "boundary solvers measure is rounding error, and they refuse it",
    ),
]
_NODE_CHECK = (
    lambda v: v >= MIN_NODES,
    f"must be >= {MIN_NODES}: every step of the continuation in R is given at least "
    f"{_STEP_NODES} nodes, and the first guess ({_FIRST_GUESS_NODES} nodes) and the direct "
    "starts at most half of the budget",
)


def parse_solver(value: Any, problems: Problems) -> Solver | None:
    """The solver options; the homotopy's form only (module docstring)."""
    mark = problems.mark()
    sec = Section(value, "solver", keys_of(Solver), problems)
    method = sec.choice("method", METHODS, "auto")
    tol = sec.number("tol", 1e-6, _TOL_CHECKS)
    max_nodes = sec.integer("max_nodes", 100000, _NODE_CHECK)
    arcs = sec.integer("arcs", None, ge(1))
    continuation = _parse_continuation(sec, problems)
    homotopy = _parse_homotopy(sec.data.get("homotopy"), sec.path_of("homotopy"), problems)
    starts = _parse_starts(sec, problems)
    time_limit = sec.number("time_limit", None, (lambda v: v > 0, "must be > 0 (seconds)"))
    memory_limit = _parse_memory_limit(sec, problems)
    if problems.since(mark):
        return None
    return Solver(
        method, tol, max_nodes, continuation, arcs, homotopy, starts, time_limit, memory_limit
    )


def parse_memory_size(text: str) -> int | None:
    """``"4 GB"``, ``"512MiB"``, ``"2.5e9 B"`` -> bytes (int); None for a string that is not a
    number followed by one of the units B, kB, MB, GB, TB (powers of 1000) or KiB, MiB, GiB,
    TiB (powers of 1024), in any case."""
    match = _MEMORY_SIZE.match(text)
    if match is None or match.group(2).lower() not in _MEMORY_UNITS:
        return None
    return int(float(match.group(1)) * _MEMORY_UNITS[match.group(2).lower()])


def _parse_memory_limit(sec: Section, problems: Problems) -> int | None:
    """``solver.memory_limit``: null (the default, a fraction of the machine's memory), a
    number of bytes (or an expression) or a size with its unit (``"4 GB"``)."""
    raw = sec.data.get("memory_limit")
    if raw is None:
        return None
    path = sec.path_of("memory_limit")
    size = parse_memory_size(raw) if isinstance(raw, str) else None
    if size is None:
        if isinstance(raw, str) and _MEMORY_SIZE.match(raw):
            unit = _MEMORY_SIZE.match(raw).group(2)
            problems.add(
                path,
                f"unknown unit {unit!r}; expected B, kB, MB, GB, TB, KiB, MiB, GiB or TiB "
                f"(got {raw!r})",
            )
            return None
        size = to_float(raw, path, problems)
        if size is None:
            return None
    if not (np.isfinite(size) and size >= MIN_MEMORY_LIMIT):
        problems.add(
            path,
            f"must be at least {MIN_MEMORY_LIMIT} bytes (1 MB), a number of bytes or a size "
            f"such as '4 GB' (got {raw!r})",
        )
        return None
    return int(size)


def _parse_starts(sec: Section, problems: Problems):
    raw = sec.data.get("starts", "auto")
    path = sec.path_of("starts")
    if raw == "auto":
        return "auto"
    names = [raw] if isinstance(raw, str) else raw
    if (
        not isinstance(names, list | tuple)
        or not names
        or not all(isinstance(name, str) for name in names)
    ):
        problems.add(path, f"must be auto or a list of {', '.join(SEARCH_PATHS)} (got {raw!r})")
        return None
    unknown = [name for name in names if name not in SEARCH_PATHS]
    if unknown:
        problems.add(
            path,
            f"unknown path {unknown[0]!r}; expected auto or a list of {', '.join(SEARCH_PATHS)}",
        )
        return None
    if len(set(names)) != len(names):
        problems.add(path, "lists a path twice")
        return None
    return tuple(names)


def _parse_continuation(sec: Section, problems: Problems):
    raw = sec.data.get("continuation", "auto")
    path = sec.path_of("continuation")
    # YAML 1.1 reads an unquoted ``off`` (and ``on``) as a bool.
    if isinstance(raw, bool):
        raw = "auto" if raw else "off"
    if isinstance(raw, str) and raw in ("auto", "off"):
        return raw
    if isinstance(raw, (list, tuple)) and raw:
        scalings = [
            checked(problems, f"{path}[{i}]", to_float(v, f"{path}[{i}]", problems), POSITIVE)
            for i, v in enumerate(raw)
        ]
        return tuple(scalings)
    problems.add(path, f"expected auto, off or a non-empty list of R scalings, got {describe(raw)}")
    return None


def _parse_homotopy(raw: Any, path: str, problems: Problems) -> Homotopy | None:
    """``solver.homotopy``: a list of ``{path, from}`` fields, or a mapping with ``fields`` and
    ``steps``. Only the form is checked here; what the paths name, and whether the start problem
    is valid, needs the whole problem (:func:`_check_homotopy`)."""
    if raw is None:
        return None
    if isinstance(raw, (list, tuple)):
        raw, fields_path = {"fields": raw}, path
    else:
        fields_path = join_path(path, "fields")
    if not isinstance(raw, dict):
        problems.add(
            path,
            "expected a list of fields ({path: ..., from: ...}) or a mapping with fields and "
            f"steps, got {describe(raw)}",
        )
        return None
    mark = problems.mark()
    sec = Section(raw, path, ("fields", "steps"), problems)
    steps = sec.data.get("steps", "auto")
    if steps != "auto":
        if isinstance(steps, (bool, str, list, tuple, dict)):
            shown = repr(steps) if isinstance(steps, str) else describe(steps)
            problems.add(sec.path_of("steps"), f"expected auto or a number of steps, got {shown}")
            steps = None
        else:
            steps = sec.integer("steps", "auto", between(1, MAX_HOMOTOPY_STEPS))
    raw_fields = sec.data.get("fields")
    entries: list[HomotopyField | None] = []
    if raw_fields is None:
        sec.require("fields")
    elif not isinstance(raw_fields, (list, tuple)):
        problems.add(
            fields_path, f"expected a list of fields ({{path, from}}), got {describe(raw_fields)}"
        )
    elif not raw_fields:
        problems.add(fields_path, "must list at least one field")
    else:
        entries = [
            _parse_homotopy_field(item, f"{fields_path}[{k}]", problems)
            for k, item in enumerate(raw_fields)
        ]
    if problems.since(mark):
        return None
    return Homotopy(tuple(entries), steps)


def _parse_homotopy_field(value: Any, path: str, problems: Problems) -> HomotopyField | None:
    mark = problems.mark()
    sec = Section(value, path, ("path", "from"), problems)
    field = sec.string("path", None)
    if field is None:
        sec.require("path")
    else:
        try:
            field = format_path(field_path(field))
        except ValueError as error:
            problems.add(sec.path_of("path"), str(error))
    # a limit's field may leave out ``from``: its continuation then starts just beyond what the
    # optimum without limits reached (flexbvp.search.limited); any other field needs it
    start = sec.number("from", None)
    if start is None and "from" not in sec.data and sec.is_mapping:
        if field is not None and not str(field).startswith("limits."):
            sec.require("from")
    if problems.since(mark):
        return None
    return HomotopyField(field, start)
