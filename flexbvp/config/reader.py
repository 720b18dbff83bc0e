"""The generic reader of a problem document: typed values out of nested mappings, every problem
collected.

Validation walks the whole document and collects every problem it finds in a :class:`Problems`,
one line each, prefixed with its path (``robot.links[1].youngs_modulus must be > 0 (got
-71000000000.0)``), and raises one :class:`~flexbvp.exceptions.ConfigError` at the end. A
:class:`Section` is one mapping of the document: it reports unknown keys (naming the closest
valid key) and hands out its fields as numbers, integers, booleans, choices and strings; the
converters read vectors and matrices. Every number goes through
:func:`~flexbvp.expressions.parse_expression`, which is also what makes PyYAML's YAML-1.1 reading
of ``71e9`` (a *string*, it has no dot) work.

Nothing here knows what a robot or a task is: the section parsers (:mod:`.robot`,
:mod:`.motion`, :mod:`.objective`, :mod:`.solver`, :mod:`.output`) do.
"""

from __future__ import annotations

import difflib
import numbers
from collections.abc import Callable
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..exceptions import ConfigError, ExpressionError
from ..expressions import decimal_digits, is_number, parse_expression
from .schema import Matrix, Vector

__all__ = [
    "POSITIVE",
    "REQUIRED",
    "Check",
    "OversizedInteger",
    "Problems",
    "Section",
    "between",
    "checked",
    "describe",
    "ge",
    "gt",
    "join_path",
    "keys_of",
    "plural",
    "read_number",
    "to_float",
    "to_int",
    "to_matrix",
    "to_vector",
]


@dataclass(frozen=True, repr=False)
class OversizedInteger:
    """An integer literal too long to convert, kept as its text (see ``yaml_io``).

    Validation reports it as too large wherever it appears, instead of Python refusing to
    convert it (more than 4300 digits) or spending quadratic time doing so.
    """

    text: str

    @property
    def digits(self) -> int:
        """How many digits it is written with (sign, base prefix, ``_`` and ``:`` not counted)."""
        body = self.text.lstrip("+-")
        if body[:2].lower() in ("0x", "0b", "0o"):
            body = body[2:]
        return sum(c not in "_:" for c in body)

    def __str__(self) -> str:
        return f"<an integer of {self.digits} digits>"

    __repr__ = __str__


# A Python integer key with more bits than this is not printed (str() refuses beyond 4300 digits).
_PRINTABLE_BITS = 10_000


def keys_of(cls: type) -> tuple[str, ...]:
    """The keys a section of the file accepts: the fields of its dataclass."""
    return tuple(field.name for field in fields(cls))


REQUIRED = object()  # default of a field that must be given


def describe(value: Any) -> str:
    """'a list', 'a bool', ... for 'expected X, got Y' messages."""
    if value is None:
        return "null"
    if isinstance(value, OversizedInteger):
        return "an integer"
    if isinstance(value, (bool, np.bool_)):
        return "a bool"
    if isinstance(value, numbers.Integral):
        return "an integer"
    if isinstance(value, numbers.Real):
        return "a number"
    if isinstance(value, str):
        return "a string"
    if isinstance(value, (list, tuple)):
        return "a list"
    if isinstance(value, dict):
        return "a mapping"
    return f"a {type(value).__name__}"


def join_path(path: str, key: Any) -> str:
    if isinstance(key, int) and abs(key).bit_length() > _PRINTABLE_BITS:
        key = f"<an integer of {decimal_digits(key)} digits>"
    return f"{path}.{key}" if path else str(key)


class Problems:
    """Collects problem lines; ``since(mark)`` tells whether a part of the document had any."""

    def __init__(self) -> None:
        self.lines: list[str] = []

    def add(self, path: str, message: str) -> None:
        # "x must be > 0" and "x is required" read as sentences; everything else after a colon.
        sep = " " if message.startswith(("must ", "is ")) else ": "
        self.lines.append(f"{path}{sep}{message}" if path else message)

    def add_line(self, line: str) -> None:
        self.lines.append(line)

    def mark(self) -> int:
        return len(self.lines)

    def since(self, mark: int) -> bool:
        return len(self.lines) > mark


# A check is ``(predicate, "must be ...")``, or a list of them applied in turn.
Check = tuple[Callable[[Any], bool], str]


def checked(problems: Problems, path: str, value, check: Check | list[Check] | None) -> Any:
    """Apply ``check``; return value, or None after reporting the first check it fails."""
    if value is None or check is None:
        return value
    for predicate, text in check if isinstance(check, list) else [check]:
        if not predicate(value):
            problems.add(path, f"{text} (got {value!r})")
            return None
    return value


def gt(bound: float) -> Check:
    return (lambda v: v > bound, f"must be > {bound:g}")


def ge(bound: float) -> Check:
    return (lambda v: v >= bound, f"must be >= {bound:g}")


def between(low: float, high: float) -> Check:
    return (lambda v: low <= v <= high, f"must be between {low:g} and {high:g}")


POSITIVE = gt(0)


def to_float(value: Any, path: str, problems: Problems) -> float | None:
    """A number or a constant expression string -> float, or None after reporting."""
    if isinstance(value, OversizedInteger):
        problems.add(path, f"the integer ({value.digits} digits) is too large for a float")
        return None
    if not is_number(value) and not isinstance(value, str):
        problems.add(path, f"expected a number or an expression, got {describe(value)}")
        return None
    try:
        expression = parse_expression(value, allow_t=False, path=path)
    except ExpressionError as error:
        problems.add_line(str(error))  # already prefixed with the path
        return None
    try:
        return expression.value()
    except ExpressionError as error:
        problems.add(path, str(error))
        return None


def read_number(value: Any, path: str) -> float:
    """A number or a constant expression (``"pi/3"``) -> float, read as a problem file's numbers
    are; ConfigError with one line naming ``path`` if it is neither."""
    problems = Problems()
    number = to_float(value, path, problems)
    if problems.lines:
        raise ConfigError(problems.lines)
    return number


def to_int(value: Any, path: str, problems: Problems) -> int | None:
    number = to_float(value, path, problems)
    if number is None:
        return None
    if not number.is_integer():
        problems.add(path, f"expected a whole number, got {number!r}")
        return None
    return int(number)


def to_vector(
    value: Any, path: str, problems: Problems, length: int | None, what: str, broadcast: bool
) -> Vector | None:
    """A list of numbers (or, with ``broadcast``, one number for all) of the given length."""
    if isinstance(value, (list, tuple)):
        entries = [to_float(v, f"{path}[{i}]", problems) for i, v in enumerate(value)]
        if length is not None and len(entries) != length:
            problems.add(path, f"expected {plural(length, 'value')} ({what}), got {len(entries)}")
            return None
        if any(entry is None for entry in entries) or length is None:
            return None
        return tuple(entries)
    if broadcast and not isinstance(value, dict):
        number = to_float(value, path, problems)
        if number is None or length is None:
            return None
        return (number,) * length
    expected = "a list of numbers" + (" or one number for all" if broadcast else "")
    problems.add(path, f"expected {expected}, got {describe(value)}")
    return None


def to_matrix(
    value: Any, path: str, problems: Problems, size: int | None, definite: bool
) -> Matrix | None:
    """'identity', a number c (c I), a diagonal list or a full matrix, checked (semi)definite."""
    if size is None:
        return None  # the size depends on a part of the document that already failed
    if isinstance(value, str) and value.strip() == "identity":
        matrix = np.eye(size)
    elif isinstance(value, (list, tuple)):
        matrix = _matrix_from_list(value, path, problems, size)
        if matrix is None:
            return None
    else:
        if isinstance(value, dict):
            problems.add(
                path,
                "expected 'identity', a number, a diagonal list or a full matrix, got a mapping",
            )
            return None
        number = to_float(value, path, problems)
        if number is None:
            return None
        matrix = number * np.eye(size)
    return _check_definite(matrix, path, problems, definite)


def _matrix_from_list(value, path: str, problems: Problems, size: int) -> np.ndarray | None:
    rows = [isinstance(row, (list, tuple)) for row in value]
    if not any(rows):
        entries = [to_float(v, f"{path}[{i}]", problems) for i, v in enumerate(value)]
        if len(entries) != size:
            problems.add(path, f"expected {size} diagonal values, got {len(entries)}")
            return None
        return None if None in entries else np.diag(entries)
    if not all(rows):
        problems.add(path, "expected a diagonal list or a full matrix (a list of rows), got a mix")
        return None
    if len(value) != size:
        problems.add(path, f"expected a {size}x{size} matrix, got {len(value)} rows")
        return None
    matrix = np.zeros((size, size))
    failed = False
    for i, row in enumerate(value):
        if len(row) != size:
            problems.add(f"{path}[{i}]", f"expected {plural(size, 'value')}, got {len(row)}")
            failed = True
            continue
        for j, entry in enumerate(row):
            number = to_float(entry, f"{path}[{i}][{j}]", problems)
            failed = failed or number is None
            matrix[i, j] = 0.0 if number is None else number
    return None if failed else matrix


def _check_definite(
    matrix: np.ndarray, path: str, problems: Problems, definite: bool
) -> Matrix | None:
    if matrix.size == 0:
        return ()
    wanted = "positive definite" if definite else "positive semidefinite"
    with np.errstate(all="ignore"):  # entries near the float limit overflow; checked below
        scale = float(np.max(np.abs(matrix)))
        if np.max(np.abs(matrix - matrix.T)) > 1e-12 * scale:
            problems.add(path, f"must be symmetric ({wanted})")
            return None
        matrix = 0.5 * matrix + 0.5 * matrix.T
        eigenvalues = np.linalg.eigvalsh(matrix) if np.all(np.isfinite(matrix)) else [np.nan]
    if not np.all(np.isfinite(eigenvalues)):
        problems.add(path, "has entries too large to check")
        return None
    smallest = float(np.min(eigenvalues))
    tolerance = 1e-12 * float(np.max(np.abs(eigenvalues)))
    if (smallest <= tolerance) if definite else (smallest < -tolerance):
        problems.add(path, f"must be symmetric {wanted} (smallest eigenvalue {smallest:.6g})")
        return None
    return tuple(tuple(float(x) for x in row) for row in matrix)


class Section:
    """One mapping of the document: reports unknown keys, then hands out typed fields.

    ``null`` counts as absent, so ``dir: null`` and a missing ``dir`` both mean the default.
    """

    def __init__(self, value: Any, path: str, keys: tuple[str, ...], problems: Problems):
        self.path, self.problems, self.data = path, problems, {}
        # A section that is not a mapping is reported once; its fields are then not also
        # reported as missing.
        self.is_mapping = value is None or isinstance(value, dict)
        if value is None:
            return
        if not isinstance(value, dict):
            problems.add(path, f"expected a mapping, got {describe(value)}")
            return
        for key, item in value.items():
            if key in keys:
                if item is not None:
                    self.data[key] = item
                continue
            close = difflib.get_close_matches(key, keys, n=1) if isinstance(key, str) else []
            hint = f"did you mean {close[0]!r}?" if close else "valid keys: " + ", ".join(keys)
            problems.add(join_path(path, key), f"unknown key ({hint})")

    def has(self, key: str) -> bool:
        return key in self.data

    def path_of(self, key: str) -> str:
        return join_path(self.path, key)

    def require(self, key: str) -> None:
        """Report ``key`` as missing if it is (and the section itself is a mapping)."""
        if key not in self.data and self.is_mapping:
            self.problems.add(self.path_of(key), "is required")

    def _read(self, key: str, default: Any, convert, check):
        if key not in self.data:
            if default is REQUIRED:
                self.require(key)
                return None
            return default
        path = self.path_of(key)
        return checked(self.problems, path, convert(self.data[key], path, self.problems), check)

    def number(self, key: str, default: Any = REQUIRED, check=None) -> float | None:
        return self._read(key, default, to_float, check)

    def integer(self, key: str, default: Any = REQUIRED, check=None) -> int | None:
        return self._read(key, default, to_int, check)

    def boolean(self, key: str, default: bool) -> bool | None:
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            self.problems.add(self.path_of(key), f"expected true or false, got {describe(value)}")
            return None
        return value

    def choice(self, key: str, options: tuple[str, ...], default: str) -> str | None:
        value = self.data.get(key, default)
        if value not in options:
            shown = repr(value) if isinstance(value, str) else describe(value)
            self.problems.add(
                self.path_of(key), f"expected one of {', '.join(options)}, got {shown}"
            )
            return None
        return value

    def string(self, key: str, default: str | None) -> str | None:
        value = self.data.get(key, default)
        if value is not None and not isinstance(value, str):
            self.problems.add(self.path_of(key), f"expected a string, got {describe(value)}")
            return None
        return value


def plural(count: int, word: str) -> str:
    return f"{count} {word}" + ("" if count == 1 else "s")
