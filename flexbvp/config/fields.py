"""Numeric fields of a problem addressed by dotted path: read one, or change several and
validate the result.

A path is written as validation messages write fields: keys joined by dots, list indices
0-based in brackets, e.g. ``robot.links[1].youngs_modulus``, ``robot.payload.mass``,
``objective.R[0][0]``, ``limits.torque[0]`` (a limit's number; ``limits.joint_angle[1][0]``, the
low side of a range). An entry of a symmetric matrix has one name for both of its positions
(``objective.C[1][0]`` is ``objective.C[0][1]``), and changing it changes both. Only the real
numbers of the sections in :data:`CONTINUABLE_SECTIONS` can be addressed: whole numbers
(``modes``, ``elements``, ``redundant_joints``) set the model's size and layout, not a value in
it.

This is what ``solver.homotopy`` (a continuation from a start problem in some fields) and a
sweep's ``vary`` (docs/sweep.md) are built on::

    >>> from flexbvp import load_example
    >>> from flexbvp.config.fields import field_value, with_field_values
    >>> problem = load_example("paper-deflection")
    >>> field_value(problem, "robot.payload.mass")
    0.0
    >>> heavier = with_field_values(problem, {"robot.payload.mass": 0.5})
    >>> heavier.robot.payload.mass
    0.5
"""

from __future__ import annotations

from ..exceptions import ConfigError
from .document import parse_document
from .paths import CONTINUABLE_SECTIONS, MATRICES, assign, field_path, locate, plain_document
from .reader import Problems
from .schema import Problem

__all__ = ["CONTINUABLE_SECTIONS", "field_path", "field_value", "with_field_values"]


def field_value(problem: Problem, path: str) -> float:
    """The value of the numeric field ``path`` (:func:`field_path`) of ``problem``.

    Raises
    ------
    ValueError
        If ``path`` does not parse or names no number a homotopy can continue in (the message
        says why).
    """
    return locate(plain_document(problem), field_path(path))


def with_field_values(problem: Problem, values: dict[str, float], source: str = "<homotopy>"):
    """``problem`` with the numeric fields ``values`` (``{path: value}``) changed, validated
    anew (every derived value recomputed, e.g. ``mass_per_length`` from ``density``), and without
    ``solver.homotopy``. A matrix entry and its mirror image change together.

    Raises
    ------
    ValueError
        If a path names no number a homotopy can continue in.
    ConfigError
        If the changed problem is invalid (the lines name the fields as ``parse_problem`` does).
    """
    document = plain_document(problem)
    for path, value in values.items():
        parts = field_path(path)
        locate(document, parts)
        assign(document, parts, float(value))
        if tuple(parts[:2]) in MATRICES and len(parts) == 4:
            assign(document, parts[:2] + (parts[3], parts[2]), float(value))
    problems = Problems()
    problem = parse_document(document, source, problems)
    if problems.lines:
        raise ConfigError(problems.lines, source)
    return problem
