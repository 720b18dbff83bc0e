"""Dotted paths into a problem document: their syntax, and the number a path names.

A path is written as validation messages write fields: keys joined by dots, 0-based list
indices in brackets (``robot.links[1].youngs_modulus``, ``objective.R[0][0]``) or after a dot,
as the limits' labels write them (``limits.torque.0`` is ``limits.torque[0]``). The public
interface is :mod:`flexbvp.config.fields`; this module is what the section parsers share with
it.
"""

from __future__ import annotations

import numbers
import re
from collections.abc import Sequence
from typing import Any

from .reader import describe, join_path
from .schema import Problem

__all__ = [
    "CONTINUABLE_SECTIONS",
    "MATRICES",
    "assign",
    "field_path",
    "format_path",
    "locate",
    "plain_document",
]

#: The sections of a problem whose numeric fields a homotopy may continue in.
CONTINUABLE_SECTIONS = ("robot", "task", "initial", "final", "objective", "limits")
# an index may also be written after a dot, as the limits' labels are (limits.torque.0)
_PATH_PART = re.compile(r"\.([A-Za-z_][A-Za-z0-9_]*)|\[([0-9]+)\]|\.([0-9]+)(?![A-Za-z_])")
_PATH_HEAD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# Matrices of the document: a path into one names an entry by row and column, and a homotopy
# moves the entry and its mirror image together, so that the matrix stays symmetric.
MATRICES = (("objective", "C"), ("objective", "Q"), ("objective", "R"))
# Whole numbers of the document: they choose the model's size and layout, not a value in it.
_COUNTS = "modes, elements and redundant_joints"


def field_path(path: str) -> tuple[str | int, ...]:
    """The keys and 0-based indices of a dotted path, e.g. ``"robot.links[1].youngs_modulus"``
    -> ``("robot", "links", 1, "youngs_modulus")``; a ValueError says what does not parse."""
    if not isinstance(path, str):
        raise ValueError(f"expected a dotted path, got {describe(path)}")
    text = path.strip()
    head = _PATH_HEAD.match(text)
    if head is None:
        raise ValueError(f"expected a dotted path such as robot.payload.mass, got {path!r}")
    parts: list[str | int] = [head.group()]
    position = head.end()
    while position < len(text):
        part = _PATH_PART.match(text, position)
        if part is None:
            raise ValueError(
                f"cannot read {path!r} from {text[position:]!r} on (expected .key or [index], "
                "e.g. robot.links[1].youngs_modulus)"
            )
        key, index, dotted_index = part.groups()
        parts.append(key if key is not None else int(index or dotted_index))
        position = part.end()
    # A symmetric matrix's entry [i][j] is also [j][i]: one name for both, row <= column.
    if (
        tuple(parts[:2]) in MATRICES
        and len(parts) == 4
        and all(isinstance(p, int) for p in parts[2:])
    ):
        parts[2:] = sorted(parts[2:])
    return tuple(parts)


def format_path(parts: Sequence[str | int]) -> str:
    text = ""
    for part in parts:
        text = f"{text}[{part}]" if isinstance(part, int) else join_path(text, part)
    return text


def locate(document: dict[str, Any], parts: tuple[str | int, ...]) -> float:
    """The number at ``parts`` in a resolved document; a ValueError says why there is none."""
    if parts[0] not in CONTINUABLE_SECTIONS:
        raise ValueError(
            f"{format_path(parts)} is not a field a homotopy can continue in (only the numbers "
            f"of {', '.join(CONTINUABLE_SECTIONS)})"
        )
    value: Any = document
    for depth, part in enumerate(parts):
        where = format_path(parts[:depth])
        if isinstance(part, str):
            if not isinstance(value, dict):
                raise ValueError(f"{where} is a list, not a section: index it, e.g. {where}[0]")
            if part not in value or value[part] is None:
                hint = " (the link's mass is given by density and area)" * (
                    part == "mass_per_length"
                )
                raise ValueError(f"{join_path(where, part)} is not set in this problem{hint}")
        else:
            if not isinstance(value, list):
                raise ValueError(f"{where} is not a list")
            if part >= len(value):
                count = f"{len(value)} entr{'y' if len(value) == 1 else 'ies'}"
                raise ValueError(
                    f"{where} has {count} (indices 0 to {len(value) - 1}), so there is no "
                    f"{where}[{part}]"
                )
        value = value[part]
    path = format_path(parts)
    if value is None:  # an entry of a list left open (limits.torque[1]: null)
        raise ValueError(f"{path} is not set in this problem")
    if isinstance(value, dict):
        raise ValueError(f"{path} is a section, not a number")
    if isinstance(value, list):
        return_hint = f"{path}[0][0]" if value and isinstance(value[0], list) else f"{path}[0]"
        raise ValueError(f"{path} is a list: name one entry, e.g. {return_hint}")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{path} is not a number (it is {describe(value)})")
    if isinstance(value, numbers.Integral):
        raise ValueError(
            f"{path} is a whole number ({_COUNTS} set the model's size and layout, which a "
            "homotopy cannot change)"
        )
    return float(value)


def assign(document: dict[str, Any], parts: tuple[str | int, ...], value: float) -> None:
    container: Any = document
    for part in parts[:-1]:
        container = container[part]
    container[parts[-1]] = value


def plain_document(problem: Problem) -> dict[str, Any]:
    document = problem.to_dict()
    document["solver"]["homotopy"] = None
    return document
