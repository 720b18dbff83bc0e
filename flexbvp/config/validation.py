"""A parsed problem document -> a :class:`~flexbvp.config.Problem`, with every problem reported.

Validation walks the whole document and collects every problem it finds, one line each, prefixed
with its path (``robot.links[1].youngs_modulus must be > 0 (got -71000000000.0)``), and raises one
:class:`~flexbvp.exceptions.ConfigError` at the end; unknown keys name the closest valid key.
Every numeric field goes through :func:`~flexbvp.expressions.parse_expression`, which is also what
makes PyYAML's YAML-1.1 reading of ``71e9`` (a *string*, it has no dot) work.

``solver.homotopy`` names numeric fields by their dotted paths (``robot.links[1].youngs_modulus``,
indices 0-based as in the messages) with start values; once the problem itself is valid, each path
must name a real number of the problem (:func:`field_value`) and the start problem -- the problem
with every listed field at its start value (:func:`with_field_values`) -- must pass the same
validation, its problems reported against the field they come from.

Physical inputs must lie in the ranges of :data:`RANGES` and the natural frequencies they imply
below :data:`MAX_NATURAL_FREQUENCY` (docs/problem-file.md, "Limits"): the ranges are far wider than
any real arm, and narrow enough that nothing the model derives from them (link masses and moments,
EI, modal stiffnesses, frequencies, gravity torques) can overflow.
"""

from __future__ import annotations

import difflib
import math
import numbers
import re
from collections.abc import Callable, Sequence
from dataclasses import dataclass, fields
from typing import Any

import numpy as np

from ..exceptions import ConfigError, ExpressionError
from ..expressions import Expression, decimal_digits, is_number, parse_expression
from .schema import (
    FLEXIBLE_ONLY,
    SEARCH_PATHS,
    Final,
    Homotopy,
    HomotopyField,
    Initial,
    Link,
    Matrix,
    Objective,
    Output,
    Payload,
    Problem,
    Robot,
    Solver,
    Task,
    Vector,
)

__all__ = [
    "CONTINUABLE_SECTIONS",
    "MAX_ELEMENTS",
    "MAX_HOMOTOPY_STEPS",
    "MAX_MODES",
    "MAX_NATURAL_FREQUENCY",
    "RANGES",
    "OversizedInteger",
    "field_path",
    "field_value",
    "parse_problem",
    "with_field_values",
]

# Limits that keep a typo from asking for a model nobody can derive (and from building huge
# tuples while validating): assumed-mode shapes beyond ~20 are numerically meaningless anyway.
MAX_MODES = 20
MAX_ELEMENTS = 200
#: The most equal steps ``solver.homotopy.steps`` may ask for.
MAX_HOMOTOPY_STEPS = 1000
#: The sections of a problem whose numeric fields a homotopy may continue in.
CONTINUABLE_SECTIONS = ("robot", "task", "initial", "final", "objective")

#: The physically sane range ``(low, high, unit)`` of every physical input, in SI units. Each
#: is wide beyond real arms on both sides (a 1 mm micro arm to a 1 km boom; foams to osmium;
#: gels to diamond), and together they keep every quantity the model derives (``mu L^3``,
#: ``EI (beta L)^4 / L^3``, gravity torques, ...) far inside floating-point range. A low of 0
#: means "at most ``high``" (the value may be 0).
RANGES: dict[str, tuple[float, float, str]] = {
    "length": (1e-6, 1e6, "m"),
    "density": (1e-3, 1e6, "kg/m^3"),
    "area": (1e-18, 1e4, "m^2"),
    "mass_per_length": (1e-18, 1e8, "kg/m"),  # also the range of density * area
    "youngs_modulus": (1e2, 1e13, "Pa"),
    "second_moment": (1e-40, 1e4, "m^4"),
    "joint_damping": (0.0, 1e12, "N m s/rad"),
    "gravity": (0.0, 1e3, "m/s^2"),
    "payload.mass": (0.0, 1e9, "kg"),
    "payload.inertia": (0.0, 1e15, "kg m^2"),
    "t_final": (1e-6, 1e6, "s"),
}
#: Highest natural frequency (rad/s) a flexible link may have, estimated from the clamped-free
#: beam, ``omega_k = (beta_k L)^2 sqrt(EI / (mu L^4))``: far above a 1 mm micro arm's 20th mode
#: (about 1e8 rad/s).
MAX_NATURAL_FREQUENCY = 1e12

# beta_k L of the first two clamped-free modes; beyond, (k - 1/2) pi to better than 1e-3.
_CANTILEVER_ROOTS = (1.8751040687119611, 4.6940911329741746)
# Tip paths are checked for finite values and derivatives on this many points of [0, t_final].
_TIP_CHECK_POINTS = 201
_NAME_PATTERN = re.compile(r"[A-Za-z0-9._-]+")
# A Python integer key with more bits than this is not printed (str() refuses beyond 4300 digits).
_PRINTABLE_BITS = 10_000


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


def _keys(cls: type) -> tuple[str, ...]:
    """The keys a section of the file accepts: the fields of its dataclass."""
    return tuple(field.name for field in fields(cls))


# =========================================================================== reading helpers

_REQUIRED = object()  # default of a field that must be given


def _describe(value: Any) -> str:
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


def _join(path: str, key: Any) -> str:
    if isinstance(key, int) and abs(key).bit_length() > _PRINTABLE_BITS:
        key = f"<an integer of {decimal_digits(key)} digits>"
    return f"{path}.{key}" if path else str(key)


class _Problems:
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
_Check = tuple[Callable[[Any], bool], str]


def _check(problems: _Problems, path: str, value, check: _Check | list[_Check] | None) -> Any:
    """Apply ``check``; return value, or None after reporting the first check it fails."""
    if value is None or check is None:
        return value
    for predicate, text in check if isinstance(check, list) else [check]:
        if not predicate(value):
            problems.add(path, f"{text} (got {value!r})")
            return None
    return value


def _gt(bound: float) -> _Check:
    return (lambda v: v > bound, f"must be > {bound:g}")


def _ge(bound: float) -> _Check:
    return (lambda v: v >= bound, f"must be >= {bound:g}")


def _between(low: float, high: float) -> _Check:
    return (lambda v: low <= v <= high, f"must be between {low:g} and {high:g}")


def _range_text(name: str) -> str:
    low, high, unit = RANGES[name]
    if low == 0:
        return f"must be at most {high:g} {unit}"
    return f"must be between {low:g} {unit} and {high:g} {unit}"


def _physical(name: str) -> list[_Check]:
    """The sign check of a physical input (> 0, or >= 0 if it may vanish), then its range."""
    low, high, _ = RANGES[name]
    sign = _ge(0) if low == 0 else _gt(0)
    return [sign, (lambda v: low <= v <= high, _range_text(name))]


_POSITIVE = _gt(0)


def _to_float(value: Any, path: str, problems: _Problems) -> float | None:
    """A number or a constant expression string -> float, or None after reporting."""
    if isinstance(value, OversizedInteger):
        problems.add(path, f"the integer ({value.digits} digits) is too large for a float")
        return None
    if not is_number(value) and not isinstance(value, str):
        problems.add(path, f"expected a number or an expression, got {_describe(value)}")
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
    problems = _Problems()
    number = _to_float(value, path, problems)
    if problems.lines:
        raise ConfigError(problems.lines)
    return number


def _to_int(value: Any, path: str, problems: _Problems) -> int | None:
    number = _to_float(value, path, problems)
    if number is None:
        return None
    if not number.is_integer():
        problems.add(path, f"expected a whole number, got {number!r}")
        return None
    return int(number)


def _to_vector(
    value: Any, path: str, problems: _Problems, length: int | None, what: str, broadcast: bool
) -> Vector | None:
    """A list of numbers (or, with ``broadcast``, one number for all) of the given length."""
    if isinstance(value, (list, tuple)):
        entries = [_to_float(v, f"{path}[{i}]", problems) for i, v in enumerate(value)]
        if length is not None and len(entries) != length:
            problems.add(path, f"expected {_plural(length, 'value')} ({what}), got {len(entries)}")
            return None
        if any(entry is None for entry in entries) or length is None:
            return None
        return tuple(entries)
    if broadcast and not isinstance(value, dict):
        number = _to_float(value, path, problems)
        if number is None or length is None:
            return None
        return (number,) * length
    expected = "a list of numbers" + (" or one number for all" if broadcast else "")
    problems.add(path, f"expected {expected}, got {_describe(value)}")
    return None


def _to_matrix(
    value: Any, path: str, problems: _Problems, size: int | None, definite: bool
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
        number = _to_float(value, path, problems)
        if number is None:
            return None
        matrix = number * np.eye(size)
    return _check_definite(matrix, path, problems, definite)


def _matrix_from_list(value, path: str, problems: _Problems, size: int) -> np.ndarray | None:
    rows = [isinstance(row, (list, tuple)) for row in value]
    if not any(rows):
        entries = [_to_float(v, f"{path}[{i}]", problems) for i, v in enumerate(value)]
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
            problems.add(f"{path}[{i}]", f"expected {_plural(size, 'value')}, got {len(row)}")
            failed = True
            continue
        for j, entry in enumerate(row):
            number = _to_float(entry, f"{path}[{i}][{j}]", problems)
            failed = failed or number is None
            matrix[i, j] = 0.0 if number is None else number
    return None if failed else matrix


def _check_definite(
    matrix: np.ndarray, path: str, problems: _Problems, definite: bool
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


class _Section:
    """One mapping of the document: reports unknown keys, then hands out typed fields.

    ``null`` counts as absent, so ``dir: null`` and a missing ``dir`` both mean the default.
    """

    def __init__(self, value: Any, path: str, keys: tuple[str, ...], problems: _Problems):
        self.path, self.problems, self.data = path, problems, {}
        # A section that is not a mapping is reported once; its fields are then not also
        # reported as missing.
        self.is_mapping = value is None or isinstance(value, dict)
        if value is None:
            return
        if not isinstance(value, dict):
            problems.add(path, f"expected a mapping, got {_describe(value)}")
            return
        for key, item in value.items():
            if key in keys:
                if item is not None:
                    self.data[key] = item
                continue
            close = difflib.get_close_matches(key, keys, n=1) if isinstance(key, str) else []
            hint = f"did you mean {close[0]!r}?" if close else "valid keys: " + ", ".join(keys)
            problems.add(_join(path, key), f"unknown key ({hint})")

    def has(self, key: str) -> bool:
        return key in self.data

    def path_of(self, key: str) -> str:
        return _join(self.path, key)

    def require(self, key: str) -> None:
        """Report ``key`` as missing if it is (and the section itself is a mapping)."""
        if key not in self.data and self.is_mapping:
            self.problems.add(self.path_of(key), "is required")

    def _read(self, key: str, default: Any, convert, check):
        if key not in self.data:
            if default is _REQUIRED:
                self.require(key)
                return None
            return default
        path = self.path_of(key)
        return _check(self.problems, path, convert(self.data[key], path, self.problems), check)

    def number(self, key: str, default: Any = _REQUIRED, check=None) -> float | None:
        return self._read(key, default, _to_float, check)

    def integer(self, key: str, default: Any = _REQUIRED, check=None) -> int | None:
        return self._read(key, default, _to_int, check)

    def boolean(self, key: str, default: bool) -> bool | None:
        value = self.data.get(key, default)
        if not isinstance(value, bool):
            self.problems.add(self.path_of(key), f"expected true or false, got {_describe(value)}")
            return None
        return value

    def choice(self, key: str, options: tuple[str, ...], default: str) -> str | None:
        value = self.data.get(key, default)
        if value not in options:
            shown = repr(value) if isinstance(value, str) else _describe(value)
            self.problems.add(
                self.path_of(key), f"expected one of {', '.join(options)}, got {shown}"
            )
            return None
        return value

    def string(self, key: str, default: str | None) -> str | None:
        value = self.data.get(key, default)
        if value is not None and not isinstance(value, str):
            self.problems.add(self.path_of(key), f"expected a string, got {_describe(value)}")
            return None
        return value


# =========================================================================== sections


def _parse_link(value: Any, path: str, problems: _Problems) -> Link | None:
    mark = problems.mark()
    sec = _Section(value, path, _keys(Link), problems)
    length = sec.number("length", check=_physical("length"))
    density = sec.number("density", None, _physical("density"))
    area = sec.number("area", None, _physical("area"))
    mass_per_length = sec.number("mass_per_length", None, _physical("mass_per_length"))
    flexible = sec.boolean("flexible", False)
    youngs_modulus = sec.number("youngs_modulus", None, _physical("youngs_modulus"))
    second_moment = sec.number("second_moment", None, _physical("second_moment"))
    modes = sec.integer("modes", 2, _between(1, MAX_MODES))
    discretization = sec.choice("discretization", ("modes", "fem"), "modes")
    elements = sec.integer("elements", 8, _between(1, MAX_ELEMENTS))
    damping_ratio = sec.number("damping_ratio", 0.0, (lambda v: 0 <= v < 1, "must be >= 0 and < 1"))
    joint_damping = sec.number("joint_damping", 0.0, _physical("joint_damping"))
    geometric_stiffening = sec.boolean("geometric_stiffening", False)

    # The mass comes from exactly one of density * area or mass_per_length.
    if sec.has("mass_per_length"):
        if sec.has("density") or sec.has("area"):
            problems.add(path, "give either density and area or mass_per_length, not both")
    elif sec.has("density") != sec.has("area"):
        missing = "area" if sec.has("density") else "density"
        given = "density" if missing == "area" else "area"
        problems.add(sec.path_of(missing), f"is required with {given} (or give mass_per_length)")
    elif not sec.has("density") and sec.is_mapping:
        problems.add(path, "the mass is missing: give density and area, or mass_per_length")

    if flexible is True:
        for key in ("youngs_modulus", "second_moment"):
            if not sec.has(key):
                problems.add(sec.path_of(key), "is required for a flexible link")
        if discretization == "modes" and sec.has("elements"):
            problems.add(sec.path_of("elements"), "only for discretization: fem")
        if discretization == "fem" and modes is not None and elements is not None:
            if modes > 2 * elements:
                problems.add(
                    sec.path_of("modes"),
                    f"must be <= 2 * elements = {2 * elements} with discretization: fem "
                    f"(got {modes})",
                )
    elif flexible is False:
        for key in FLEXIBLE_ONLY:
            if sec.has(key):
                problems.add(sec.path_of(key), "only for flexible links (this one is rigid)")

    if problems.since(mark):
        return None
    if mass_per_length is None:
        mass_per_length = density * area
        low, high, _ = RANGES["mass_per_length"]
        if not low <= mass_per_length <= high:
            problems.add(
                path,
                f"density * area {_range_text('mass_per_length')} (the range of mass_per_length; "
                f"got {mass_per_length!r})",
            )
            return None
    if flexible:
        omega = _highest_frequency(length, mass_per_length, youngs_modulus * second_moment, modes)
        if not omega <= MAX_NATURAL_FREQUENCY:
            problems.add(
                path,
                f"natural frequency of mode {modes} is about {omega:.3g} rad/s, more than "
                f"{MAX_NATURAL_FREQUENCY:g} rad/s (check length, youngs_modulus, second_moment "
                "and the mass)",
            )
            return None
    return Link(
        length=length,
        mass_per_length=mass_per_length,
        density=density,
        area=area,
        flexible=flexible,
        youngs_modulus=youngs_modulus,
        second_moment=second_moment,
        modes=modes,
        discretization=discretization,
        elements=elements,
        damping_ratio=damping_ratio,
        joint_damping=joint_damping,
        geometric_stiffening=geometric_stiffening,
    )


def _highest_frequency(
    length: float, mass_per_length: float, flexural_rigidity: float, modes: int
) -> float:
    """Natural frequency (rad/s) of mode ``modes`` of the clamped-free Euler-Bernoulli beam."""
    beta_l = _CANTILEVER_ROOTS[modes - 1] if modes <= 2 else (modes - 0.5) * math.pi
    return (beta_l / length) ** 2 * math.sqrt(flexural_rigidity / mass_per_length)


def _parse_robot(value: Any, problems: _Problems) -> tuple[Robot | None, int | None, int | None]:
    """The robot, and n and r when they are known (for checking the sections that use them)."""
    mark = problems.mark()
    sec = _Section(value, "robot", _keys(Robot), problems)
    gravity = sec.number("gravity", 0.0, _physical("gravity"))
    payload_sec = _Section(sec.data.get("payload"), "robot.payload", _keys(Payload), problems)
    payload = Payload(
        payload_sec.number("mass", 0.0, _physical("payload.mass")),
        payload_sec.number("inertia", 0.0, _physical("payload.inertia")),
    )
    raw_links = sec.data.get("links")
    links: list[Link | None] = []
    if raw_links is None:
        sec.require("links")
    elif not isinstance(raw_links, (list, tuple)):
        problems.add("robot.links", f"expected a list of links, got {_describe(raw_links)}")
    elif not raw_links:
        problems.add("robot.links", "must have at least one link")
    else:
        links = [_parse_link(v, f"robot.links[{i}]", problems) for i, v in enumerate(raw_links)]
    n = len(links) if links else None
    r = sum(link.num_elastic for link in links) if links and None not in links else None
    if problems.since(mark):
        return None, n, r
    return Robot(tuple(links), gravity, payload), n, r


def _plural(count: int, word: str) -> str:
    return f"{count} {word}" + ("" if count == 1 else "s")


def _parse_task(value: Any, n: int | None, problems: _Problems) -> tuple[Task | None, int | None]:
    """The task, and s when it is known."""
    mark = problems.mark()
    sec = _Section(value, "task", _keys(Task), problems)
    t_final = sec.number("t_final", check=_physical("t_final"))
    tip_point = sec.choice("tip_point", ("rigid", "elastic"), "rigid")
    tip = _parse_tip(sec, t_final, problems)
    s = len(tip) if tip else None

    redundancy = None
    if n is not None and s is not None:
        redundancy = n - s
        if redundancy < 1:
            problems.add(
                "task.tip",
                f"the arm has {_plural(n, 'joint')} and the task constrains "
                f"{_plural(s, 'coordinate')}: there is no redundancy",
            )
            redundancy = None
    joints = _parse_redundant_joints(sec, n, redundancy, problems)
    if problems.since(mark) or tip is None or t_final is None:
        return None, s
    return Task(t_final, tip, tip_point, joints), s


def _parse_tip(sec: _Section, t_final: float | None, problems: _Problems):
    if not sec.has("tip"):
        sec.require("tip")
        return None
    mark = problems.mark()
    tip_sec = _Section(sec.data["tip"], "task.tip", ("x", "y"), problems)
    if not tip_sec.data:
        if not problems.since(mark):  # an unknown key or a non-mapping says enough
            problems.add("task.tip", "must constrain at least one of x, y")
        return None
    pairs = []
    for coordinate in ("x", "y"):  # x before y, whatever the order in the file
        if coordinate not in tip_sec.data:
            continue
        path = f"task.tip.{coordinate}"
        try:
            expression = parse_expression(tip_sec.data[coordinate], allow_t=True, path=path)
        except ExpressionError as error:
            problems.add_line(str(error))
            continue
        if t_final is not None and not _tip_is_finite(expression, t_final, path, problems):
            continue
        pairs.append((coordinate, expression))
    return tuple(pairs) if len(pairs) == len(tip_sec.data) and pairs else None


def _tip_is_finite(expression: Expression, t_final: float, path: str, problems: _Problems) -> bool:
    """The solver needs X, X' and X'' everywhere on [0, t_final]: check a fine grid."""
    t = np.linspace(0.0, t_final, _TIP_CHECK_POINTS)
    for order, values in enumerate(expression.jet(t)):
        bad = ~np.isfinite(values)
        if bad.any():
            what = ("its value", "its first derivative", "its second derivative")[order]
            problems.add(
                path, f"{what} is not finite at t = {t[np.argmax(bad)]:.6g} (on [0, t_final])"
            )
            return False
    return True


def _parse_redundant_joints(sec, n, redundancy, problems) -> tuple[int, ...]:
    if not sec.has("redundant_joints"):
        return tuple(range(1, redundancy + 1)) if redundancy else ()
    path = sec.path_of("redundant_joints")
    raw = sec.data["redundant_joints"]
    if not isinstance(raw, (list, tuple)):
        raw = [raw]  # a single index is a one-element list
    joints = []
    for i, value in enumerate(raw):
        index = _check(
            problems,
            f"{path}[{i}]",
            _to_int(value, f"{path}[{i}]", problems),
            _between(1, n) if n is not None else None,
        )
        if index is None:
            continue
        if index in joints:
            problems.add(path, f"joint {index} is listed twice")
        joints.append(index)
    if redundancy is not None and len(raw) != redundancy:
        expected = "1 index" if redundancy == 1 else f"{redundancy} indices"
        problems.add(path, f"expected {expected} (n - s = {redundancy}), got {len(raw)}")
    return tuple(joints)


def _parse_initial(value: Any, n: int | None, r: int | None, problems: _Problems):
    mark = problems.mark()
    sec = _Section(value, "initial", _keys(Initial), problems)
    per_joint, per_elastic = "one per joint", "one per elastic coordinate"
    theta = None
    if sec.has("theta"):
        theta = _to_vector(sec.data["theta"], "initial.theta", problems, n, per_joint, False)
    else:
        sec.require("theta")
    vectors = {}
    for key, length, what in (
        ("theta_dot", n, per_joint),
        ("phi", r, per_elastic),
        ("phi_dot", r, per_elastic),
    ):
        raw = sec.data.get(key, 0.0)
        vectors[key] = _to_vector(raw, sec.path_of(key), problems, length, what, True)
    consistency = sec.choice("consistency", ("project", "strict"), "project")
    if problems.since(mark):
        return None
    return Initial(theta, vectors["theta_dot"], vectors["phi"], vectors["phi_dot"], consistency)


def _parse_final(value: Any, n: int | None, r: int | None, problems: _Problems):
    mark = problems.mark()
    sec = _Section(value, "final", _keys(Final), problems)
    vectors = {}
    for key, length, what in (
        ("theta", n, "one per joint"),
        ("theta_dot", n, "one per joint"),
        ("phi", r, "one per elastic coordinate"),
        ("phi_dot", r, "one per elastic coordinate"),
    ):
        if sec.has(key):
            vectors[key] = _to_vector(sec.data[key], sec.path_of(key), problems, length, what, True)
    return None if problems.since(mark) else Final(**vectors)


def _parse_objective(value: Any, n, r, s, problems: _Problems) -> Objective | None:
    mark = problems.mark()
    sec = _Section(value, "objective", _keys(Objective), problems)
    kind = sec.choice("kind", ("deflection", "joint_velocity", "custom"), "deflection")
    C = Q = None
    if kind in ("deflection", "joint_velocity"):
        if sec.has("Q"):
            problems.add("objective.Q", f"only for kind: custom (kind is {kind}; use C)")
        if kind == "deflection" and r == 0:
            problems.add("objective.kind", "deflection needs a flexible link (the arm has none)")
        else:
            size = r if kind == "deflection" else n
            C = _to_matrix(sec.data.get("C", "identity"), "objective.C", problems, size, False)
    elif kind == "custom":
        if sec.has("C"):
            problems.add("objective.C", "only for kinds deflection and joint_velocity (use Q)")
        if sec.has("Q"):
            Q = _parse_q(sec.data["Q"], n, r, problems)
        else:
            problems.add("objective.Q", "is required for kind: custom")
    redundancy = n - s if n is not None and s is not None and n > s else None
    R = _to_matrix(sec.data.get("R", 1e-6), "objective.R", problems, redundancy, True)
    if problems.since(mark) or R is None:
        return None
    return Objective(kind, C, Q, R)


def _parse_q(value: Any, n, r, problems: _Problems) -> Matrix | None:
    if n is None or r is None:
        return None
    if not isinstance(value, dict):
        return _to_matrix(value, "objective.Q", problems, 2 * (n + r), False)
    blocks = {"theta": n, "theta_dot": n, "phi": r, "phi_dot": r}
    sec = _Section(value, "objective.Q", tuple(blocks), problems)
    full = np.zeros((2 * (n + r), 2 * (n + r)))
    start, failed = 0, False
    for key, size in blocks.items():
        if sec.has(key):
            block = _to_matrix(sec.data[key], sec.path_of(key), problems, size, False)
            if block is None:
                failed = True
            elif size:
                full[start : start + size, start : start + size] = block
        start += size
    return None if failed else tuple(tuple(float(x) for x in row) for row in full)


def _parse_solver(value: Any, problems: _Problems) -> Solver | None:
    mark = problems.mark()
    sec = _Section(value, "solver", _keys(Solver), problems)
    method = sec.choice("method", ("auto", "collocation", "shooting"), "auto")
    tol = sec.number("tol", 1e-6, (lambda v: 0 < v < 1, "must be > 0 and < 1"))
    max_nodes = sec.integer("max_nodes", 100000, _ge(10))
    arcs = sec.integer("arcs", None, _ge(1))
    continuation = _parse_continuation(sec, problems)
    homotopy = _parse_homotopy(sec.data.get("homotopy"), sec.path_of("homotopy"), problems)
    starts = _parse_starts(sec, problems)
    time_limit = sec.number("time_limit", None, (lambda v: v > 0, "must be > 0 (seconds)"))
    if problems.since(mark):
        return None
    return Solver(method, tol, max_nodes, continuation, arcs, homotopy, starts, time_limit)


def _parse_starts(sec: _Section, problems: _Problems):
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


def _parse_continuation(sec: _Section, problems: _Problems):
    raw = sec.data.get("continuation", "auto")
    path = sec.path_of("continuation")
    # YAML 1.1 reads an unquoted ``off`` (and ``on``) as a bool.
    if isinstance(raw, bool):
        raw = "auto" if raw else "off"
    if isinstance(raw, str) and raw in ("auto", "off"):
        return raw
    if isinstance(raw, (list, tuple)) and raw:
        scalings = [
            _check(problems, f"{path}[{i}]", _to_float(v, f"{path}[{i}]", problems), _POSITIVE)
            for i, v in enumerate(raw)
        ]
        return tuple(scalings)
    problems.add(
        path, f"expected auto, off or a non-empty list of R scalings, got {_describe(raw)}"
    )
    return None


def _parse_homotopy(raw: Any, path: str, problems: _Problems) -> Homotopy | None:
    """``solver.homotopy``: a list of ``{path, from}`` fields, or a mapping with ``fields`` and
    ``steps``. Only the form is checked here; what the paths name, and whether the start problem
    is valid, needs the whole problem (:func:`_check_homotopy`)."""
    if raw is None:
        return None
    if isinstance(raw, (list, tuple)):
        raw, fields_path = {"fields": raw}, path
    else:
        fields_path = _join(path, "fields")
    if not isinstance(raw, dict):
        problems.add(
            path,
            "expected a list of fields ({path: ..., from: ...}) or a mapping with fields and "
            f"steps, got {_describe(raw)}",
        )
        return None
    mark = problems.mark()
    sec = _Section(raw, path, ("fields", "steps"), problems)
    steps = sec.data.get("steps", "auto")
    if steps != "auto":
        if isinstance(steps, (bool, str, list, tuple, dict)):
            shown = repr(steps) if isinstance(steps, str) else _describe(steps)
            problems.add(sec.path_of("steps"), f"expected auto or a number of steps, got {shown}")
            steps = None
        else:
            steps = sec.integer("steps", "auto", _between(1, MAX_HOMOTOPY_STEPS))
    raw_fields = sec.data.get("fields")
    entries: list[HomotopyField | None] = []
    if raw_fields is None:
        sec.require("fields")
    elif not isinstance(raw_fields, (list, tuple)):
        problems.add(
            fields_path, f"expected a list of fields ({{path, from}}), got {_describe(raw_fields)}"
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


def _parse_homotopy_field(value: Any, path: str, problems: _Problems) -> HomotopyField | None:
    mark = problems.mark()
    sec = _Section(value, path, ("path", "from"), problems)
    field = sec.string("path", None)
    if field is None:
        sec.require("path")
    else:
        try:
            field = _format_path(field_path(field))
        except ValueError as error:
            problems.add(sec.path_of("path"), str(error))
    start = sec.number("from")
    if problems.since(mark):
        return None
    return HomotopyField(field, start)


# =========================================================================== field paths

_PATH_PART = re.compile(r"\.([A-Za-z_][A-Za-z0-9_]*)|\[([0-9]+)\]")
_PATH_HEAD = re.compile(r"[A-Za-z_][A-Za-z0-9_]*")
# Matrices of the document: a path into one names an entry by row and column, and a homotopy
# moves the entry and its mirror image together, so that the matrix stays symmetric.
_MATRICES = (("objective", "C"), ("objective", "Q"), ("objective", "R"))
# Whole numbers of the document: they choose the model's size and layout, not a value in it.
_COUNTS = "modes, elements and redundant_joints"


def field_path(path: str) -> tuple[str | int, ...]:
    """The keys and 0-based indices of a dotted path, e.g. ``"robot.links[1].youngs_modulus"``
    -> ``("robot", "links", 1, "youngs_modulus")``; a ValueError says what does not parse."""
    if not isinstance(path, str):
        raise ValueError(f"expected a dotted path, got {_describe(path)}")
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
        key, index = part.groups()
        parts.append(key if key is not None else int(index))
        position = part.end()
    # A symmetric matrix's entry [i][j] is also [j][i]: one name for both, row <= column.
    if (
        tuple(parts[:2]) in _MATRICES
        and len(parts) == 4
        and all(isinstance(p, int) for p in parts[2:])
    ):
        parts[2:] = sorted(parts[2:])
    return tuple(parts)


def _format_path(parts: Sequence[str | int]) -> str:
    text = ""
    for part in parts:
        text = f"{text}[{part}]" if isinstance(part, int) else _join(text, part)
    return text


def _locate(document: dict[str, Any], parts: tuple[str | int, ...]) -> float:
    """The number at ``parts`` in a resolved document; a ValueError says why there is none."""
    if parts[0] not in CONTINUABLE_SECTIONS:
        raise ValueError(
            f"{_format_path(parts)} is not a field a homotopy can continue in (only the numbers "
            f"of {', '.join(CONTINUABLE_SECTIONS)})"
        )
    value: Any = document
    for depth, part in enumerate(parts):
        where = _format_path(parts[:depth])
        if isinstance(part, str):
            if not isinstance(value, dict):
                raise ValueError(f"{where} is a list, not a section: index it, e.g. {where}[0]")
            if part not in value or value[part] is None:
                hint = " (the link's mass is given by density and area)" * (
                    part == "mass_per_length"
                )
                raise ValueError(f"{_join(where, part)} is not set in this problem{hint}")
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
    path = _format_path(parts)
    if isinstance(value, dict):
        raise ValueError(f"{path} is a section, not a number")
    if isinstance(value, list):
        return_hint = f"{path}[0][0]" if value and isinstance(value[0], list) else f"{path}[0]"
        raise ValueError(f"{path} is a list: name one entry, e.g. {return_hint}")
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ValueError(f"{path} is not a number (it is {_describe(value)})")
    if isinstance(value, numbers.Integral):
        raise ValueError(
            f"{path} is a whole number ({_COUNTS} set the model's size and layout, which a "
            "homotopy cannot change)"
        )
    return float(value)


def field_value(problem: Problem, path: str) -> float:
    """The value of the numeric field ``path`` (:func:`field_path`) of ``problem``.

    Raises
    ------
    ValueError
        If ``path`` does not parse or names no number a homotopy can continue in (the message
        says why).
    """
    return _locate(_document(problem), field_path(path))


def _document(problem: Problem) -> dict[str, Any]:
    document = problem.to_dict()
    document["solver"]["homotopy"] = None
    return document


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
    document = _document(problem)
    for path, value in values.items():
        parts = field_path(path)
        _locate(document, parts)
        _assign(document, parts, float(value))
        if tuple(parts[:2]) in _MATRICES and len(parts) == 4:
            _assign(document, parts[:2] + (parts[3], parts[2]), float(value))
    return parse_problem(document, source)


def _assign(document: dict[str, Any], parts: tuple[str | int, ...], value: float) -> None:
    container: Any = document
    for part in parts[:-1]:
        container = container[part]
    container[parts[-1]] = value


def _line_prefixes(path: str) -> tuple[str, ...]:
    """How a validation line about the field ``path`` begins: with the field's path, or, for an
    entry of a list or matrix checked as a whole (``objective.R must be ... definite``), with
    the list's."""
    whole = re.sub(r"(\[[0-9]+\])+$", "", path)
    return tuple(f"{p}{sep}" for p in dict.fromkeys((path, whole)) for sep in (" ", ":"))


def _check_homotopy(problem: Problem, problems: _Problems, base: str) -> None:
    """What the paths of ``solver.homotopy`` name, and the start problem: each problem one line,
    naming the field of the homotopy it comes from."""
    homotopy = problem.solver.homotopy
    document = _document(problem)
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
        try:
            asked = _locate(document, field_path(field.path))
        except ValueError as error:
            problems.add(f"{where}.path", str(error))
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


def _parse_output(value: Any, problems: _Problems) -> Output | None:
    mark = problems.mark()
    sec = _Section(value, "output", _keys(Output), problems)
    directory = sec.string("dir", None)
    if directory is not None and not directory.strip():
        problems.add("output.dir", "must not be empty (use null for the default)")
    plots = sec.boolean("plots", True)
    animate = sec.boolean("animate", False)
    periods = sec.number(
        "residual_periods", 5.0, (lambda v: 0 <= v <= 1000, "must be >= 0 and <= 1000")
    )
    samples = sec.integer(
        "samples", 401, (lambda v: 2 <= v <= 1_000_000, "must be >= 2 and <= 1000000")
    )
    return None if problems.since(mark) else Output(directory, plots, animate, periods, samples)


# =========================================================================== public API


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
    problems = _Problems()
    if not isinstance(document, dict):
        raise ConfigError(
            [
                f"{source}: expected a mapping with robot, task, initial, ..., got "
                f"{_describe(document)}"
            ],
            source,
        )
    top = _Section(document, "", _keys(Problem), problems)
    for key in ("robot", "task", "initial"):
        top.require(key)
    name = top.string("name", "flexbvp-problem")
    if name is not None and (not _NAME_PATTERN.fullmatch(name) or name in (".", "..")):
        problems.add(
            "name", f"must be a folder name of letters, digits, '-', '_' and '.' (got {name!r})"
        )
    robot, n, r = None, None, None
    if top.has("robot"):
        robot, n, r = _parse_robot(top.data["robot"], problems)
    task, s = _parse_task(top.data["task"], n, problems) if top.has("task") else (None, None)
    initial = _parse_initial(top.data["initial"], n, r, problems) if top.has("initial") else None
    final = _parse_final(top.data.get("final"), n, r, problems)
    objective = _parse_objective(top.data.get("objective"), n, r, s, problems)
    solver = _parse_solver(top.data.get("solver"), problems)
    output = _parse_output(top.data.get("output"), problems)
    if problems.lines:
        raise ConfigError(problems.lines, source)
    problem = Problem(
        name=name,
        robot=robot,
        task=task,
        initial=initial,
        final=final,
        objective=objective,
        solver=solver,
        output=output,
    )
    if solver.homotopy is not None:
        listed = isinstance(top.data["solver"].get("homotopy"), (list, tuple))
        _check_homotopy(problem, problems, "solver.homotopy" + ("" if listed else ".fields"))
        if problems.lines:
            raise ConfigError(problems.lines, source)
    return problem
