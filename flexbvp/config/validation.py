"""A parsed problem document -> a :class:`~flexbvp.config.Problem`, with every problem reported.

:func:`parse_problem` is the whole validation: every section (:mod:`.document`, read with
:mod:`.reader`), then, once the problem itself is valid, ``solver.homotopy``: each of its dotted
paths must name a real number of the problem (:mod:`.fields`) and the start problem -- the
problem with every listed field at its start value -- must pass the same validation, its
problems reported against the field they come from.

Physical inputs must lie in the ranges of :data:`RANGES` and the natural frequencies they imply
below :data:`MAX_NATURAL_FREQUENCY` (docs/problem-file.md, "Value ranges").

The names this module has always offered are kept here too (:func:`field_path`,
:func:`field_value`, :func:`with_field_values` live in :mod:`flexbvp.config.fields`).
"""

from __future__ import annotations

import re
from typing import Any

from ..exceptions import ConfigError
from .document import parse_document
from .fields import CONTINUABLE_SECTIONS, field_path, field_value, with_field_values
from .output import MAX_NAME_LENGTH
from .paths import locate, plain_document
from .ranges import MAX_NATURAL_FREQUENCY, RANGES
from .reader import OversizedInteger, Problems, read_number
from .robot import MAX_ELEMENTS, MAX_MODES
from .schema import Problem
from .solver import MAX_HOMOTOPY_STEPS

__all__ = [
    "CONTINUABLE_SECTIONS",
    "MAX_ELEMENTS",
    "MAX_HOMOTOPY_STEPS",
    "MAX_MODES",
    "MAX_NAME_LENGTH",
    "MAX_NATURAL_FREQUENCY",
    "RANGES",
    "OversizedInteger",
    "field_path",
    "field_value",
    "parse_problem",
    "read_number",
    "with_field_values",
]


def _line_prefixes(path: str) -> tuple[str, ...]:
    """How a validation line about the field ``path`` begins: with the field's path, or, for an
    entry of a list or matrix checked as a whole (``objective.R must be ... definite``), with
    the list's."""
    # every list around the field, innermost first: a side of a range (limits.joint_angle[1][0])
    # is checked with its pair (limits.joint_angle[1]), an entry of R with R
    around = [path]
    while re.search(r"\[[0-9]+\]$", around[-1]):
        around.append(re.sub(r"\[[0-9]+\]$", "", around[-1]))
    return tuple(f"{p}{sep}" for p in around for sep in (" ", ":"))


def _is_limit(path: str) -> bool:
    return path.split(".", 1)[0].split("[", 1)[0] == "limits"


def _check_homotopy(problem: Problem, problems: Problems, base: str) -> None:
    """What the paths of ``solver.homotopy`` name, and the start problem: each problem one line,
    naming the field of the homotopy it comes from."""
    homotopy = problem.solver.homotopy
    document = plain_document(problem)
    seen: dict[str, int] = {}
    starts: dict[str, float] = {}
    owner: dict[str, str] = {}
    for k, field in enumerate(homotopy.fields):
        where = f"{base}[{k}]"
        if field.path in seen:
            problems.add(
                f"{where}.path",
                f"{field.path} is listed twice (also at {base}[{seen[field.path]}])",
            )
            continue
        seen[field.path] = k
        if _is_limit(field.path) != _is_limit(homotopy.fields[0].path):
            # the limits are moved by the limited search from the plan without them, other
            # fields by a homotopy of their own (docs/problem-file.md, solver.homotopy)
            problems.add(
                f"{where}.path",
                "a homotopy in the limits cannot be combined with one in other fields "
                f"({homotopy.fields[0].path} is listed first)",
            )
            continue
        try:
            asked = locate(document, field_path(field.path))
        except ValueError as error:
            problems.add(f"{where}.path", str(error))
            continue
        if field.start is None:  # a limit's continuation from beyond the unconstrained optimum
            continue
        if field.start == asked:
            problems.add(
                f"{where}.from",
                f"equals the value of {field.path} in the problem ({asked!r}): nothing to continue",
            )
            continue
        starts[field.path] = field.start
        owner[field.path] = f"{where}.from"
    if problems.lines or not starts:
        return
    try:
        with_field_values(problem, starts, "<start problem>")
    except ConfigError as error:
        for line in error.problems:
            # a line about a homotopy field names that field's ``from``; any other says where
            named = [p for p in owner if line.startswith(_line_prefixes(p))]
            if named:
                problems.add(owner[named[0]], f"gives a start problem that is invalid: {line}")
            else:
                problems.add(
                    base.rsplit(".", 1)[0] if base.endswith(".fields") else base,
                    f"the start problem (every field at its from value) is invalid: {line}",
                )


def parse_problem(document: dict[str, Any], source: str = "<dict>") -> Problem:
    """Validate a problem document (the parsed YAML) and fill in every default.

    Parameters
    ----------
    document : dict
        The problem, as ``yaml.safe_load`` returns it (or written by hand, or by
        :meth:`Problem.to_dict`).
    source : str, optional
        Where it came from, kept on the :class:`ConfigError` (``error.source``).

    Returns
    -------
    Problem

    Raises
    ------
    ConfigError
        With every problem found, one per line, each prefixed with its path; this includes
        physical values outside :data:`RANGES` and flexible links whose natural frequencies
        exceed :data:`MAX_NATURAL_FREQUENCY`.
    """
    problems = Problems()
    problem = parse_document(document, source, problems)
    if problem is None:
        raise ConfigError(problems.lines, source)
    if problem.solver.homotopy is not None:
        listed = isinstance(document["solver"].get("homotopy"), (list, tuple))
        _check_homotopy(problem, problems, "solver.homotopy" + ("" if listed else ".fields"))
        if problems.lines:
            raise ConfigError(problems.lines, source)
    return problem
