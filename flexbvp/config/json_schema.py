"""The JSON Schema of a problem file, generated from the validator's own tables.

Editors read a JSON Schema to complete keys and underline mistakes while a problem file is
written (docs/problem-file.md, "Editor support"). The schema is never written by hand: its keys
and defaults are the fields of the dataclasses of :mod:`.schema`, its ranges
:data:`~flexbvp.config.ranges.RANGES` and the limits of the section parsers, its allowed values
the parsers' own tuples. It is shipped as ``flexbvp/config/problem.schema.json``; a test checks
that the file equals what :func:`problem_schema` gives now, so it cannot go stale.

The schema describes what the validator accepts, not everything it checks: sizes that depend on
the arm (one ``theta`` per joint), definite matrices, the tip path's smoothness and the homotopy's
start problem need :func:`~flexbvp.config.parse_problem`. A number may always be written as an
expression string (``"pi/3"``, ``"71e9"``); the schema checks the ranges of numbers written as
numbers only.
"""

from __future__ import annotations

import json
from dataclasses import MISSING, fields
from pathlib import Path
from typing import Any

from .motion import CONSISTENCY_RULES, FREE, TASK_KEYS, TIP_POINTS
from .objective import OBJECTIVE_KEYS, OBJECTIVE_KINDS
from .output import _NAME_PATTERN, MAX_NAME_LENGTH, MAX_SAMPLES
from .ranges import RANGES
from .robot import DISCRETIZATIONS, MAX_ELEMENTS, MAX_MODES
from .schema import (
    FLEXIBLE_ONLY,
    SEARCH_PATHS,
    Final,
    Initial,
    Limits,
    Link,
    Objective,
    Output,
    Payload,
    Problem,
    Robot,
    Solver,
    Task,
)
from .solver import (
    MAX_HOMOTOPY_STEPS,
    MEMORY_SIZE_PATTERN,
    METHODS,
    MIN_MEMORY_LIMIT,
    MIN_NODES,
    MIN_TOL,
)

__all__ = ["SCHEMA_FILE", "SCHEMA_ID", "problem_schema", "schema_text"]

#: The shipped schema, written by ``python -m flexbvp.config.json_schema``.
SCHEMA_FILE = Path(__file__).with_name("problem.schema.json")
#: The schema's ``$id``: its file name, so that a copy works wherever it is put.
SCHEMA_ID = SCHEMA_FILE.name

_EXPRESSION = {"type": "string", "description": "an expression (docs/problem-file.md)"}
_NULL = {"type": "null"}


def _number(low: float | None = None, high: float | None = None, *, above: bool = False) -> dict:
    """A number in [low, high] (``above``: low excluded), or an expression string."""
    number: dict[str, Any] = {"type": "number"}
    if low is not None:
        number["exclusiveMinimum" if above else "minimum"] = low
    if high is not None:
        number["maximum"] = high
    return {"anyOf": [number, _EXPRESSION]}


def _integer(low: int, high: int | None = None) -> dict:
    """A whole number in [low, high], or an expression string whose value is one."""
    integer: dict[str, Any] = {"type": "integer", "minimum": low}
    if high is not None:
        integer["maximum"] = high
    return {"anyOf": [integer, _EXPRESSION]}


def _physical(name: str) -> dict:
    """A physical input in its range of RANGES (> 0 unless its range starts at 0)."""
    low, high, unit = RANGES[name]
    return {**_number(low, high), "description": f"{unit}, in [{low:g}, {high:g}]"}


def _vector(broadcast: bool) -> dict:
    """A list of numbers; with ``broadcast`` also one number for every entry."""
    vector = {"type": "array", "items": _number()}
    return {"anyOf": [vector, *_number()["anyOf"]]} if broadcast else vector


def _matrix() -> dict:
    """'identity', c (for c I), a diagonal list or a full matrix (a list of rows)."""
    rows = {"type": "array", "items": {"type": "array", "items": _number()}}
    return {"anyOf": [{"const": "identity"}, *_number()["anyOf"], _vector(False), rows]}


def _choice(options: tuple[str, ...]) -> dict:
    return {"enum": list(options)}


def _section(
    cls: type,
    properties: dict[str, dict],
    required: tuple[str, ...] | None = None,
    keys: tuple[str, ...] | None = None,
    **extra: Any,
) -> dict:
    """The mapping of a dataclass: exactly its fields (or the section's ``keys``, where the
    file's keys are not the fields: ``task``, ``objective``), ``required`` (by default the
    fields without a default) required, the scalar defaults stated, and null allowed for the
    others (the validator reads a null as absent)."""
    if required is None:
        required = tuple(
            field.name
            for field in fields(cls)
            if field.default is MISSING and field.default_factory is MISSING
        )
    defaults = {field.name: field.default for field in fields(cls)}
    if keys is None:
        keys = tuple(defaults)
    unknown = set(keys) ^ set(properties)
    if unknown:  # a field added to (or removed from) the dataclass needs its schema here
        raise KeyError(f"{cls.__name__}: no schema for, or no field, {sorted(unknown)}")
    described = {}
    for key in keys:
        schema = properties[key]
        if key not in required:
            schema = {"anyOf": [schema, _NULL]}
            if isinstance(defaults.get(key), (bool, int, float, str)):
                schema["default"] = defaults[key]
        described[key] = schema
    section = {"type": "object", "properties": described, "additionalProperties": False}
    if required:
        section["required"] = list(required)
    return {**section, **extra}


def _link() -> dict:
    properties = {
        "length": _physical("length"),
        "density": _physical("density"),
        "area": _physical("area"),
        "mass_per_length": _physical("mass_per_length"),
        "flexible": {"type": "boolean"},
        "youngs_modulus": _physical("youngs_modulus"),
        "second_moment": _physical("second_moment"),
        "modes": _integer(1, MAX_MODES),
        "discretization": _choice(DISCRETIZATIONS),
        "elements": _integer(1, MAX_ELEMENTS),
        "damping_ratio": {
            "anyOf": [{"type": "number", "minimum": 0, "exclusiveMaximum": 1}, _EXPRESSION]
        },
        "joint_damping": _physical("joint_damping"),
        "geometric_stiffening": {"type": "boolean"},
    }
    # the mass from exactly one of density * area and mass_per_length
    mass = {
        "oneOf": [
            {
                "required": ["mass_per_length"],
                "not": {"anyOf": [{"required": ["density"]}, {"required": ["area"]}]},
            },
            {"required": ["density", "area"], "not": {"required": ["mass_per_length"]}},
        ]
    }
    # a flexible link has a beam; a rigid one none of the keys of a beam
    flexible = {"properties": {"flexible": {"const": True}}, "required": ["flexible"]}
    beam = {
        "if": flexible,
        "then": {"required": ["youngs_modulus", "second_moment"]},
        "else": {"not": {"anyOf": [{"required": [key]} for key in FLEXIBLE_ONLY]}},
    }
    # mass_per_length may come from density * area (the mass rule above)
    return _section(Link, properties, required=("length",), allOf=[mass, beam])


def _robot() -> dict:
    payload = _section(
        Payload, {"mass": _physical("payload.mass"), "inertia": _physical("payload.inertia")}
    )
    properties = {
        "links": {"type": "array", "items": _link(), "minItems": 1},
        "gravity": _physical("gravity"),
        "payload": payload,
    }
    return _section(Robot, properties)


def _task() -> dict:
    tip = {
        "type": "object",
        "properties": {
            "x": {"anyOf": [_EXPRESSION, {"type": "number"}]},
            "y": {"anyOf": [_EXPRESSION, {"type": "number"}]},
        },
        "additionalProperties": False,
        "minProperties": 1,
        "description": "the tip path: expressions in t, or in the path parameter s in [0, 1], "
        "for x, y or both",
    }
    joint = _integer(1)
    low, high, _ = RANGES["t_final"]
    t_range = {
        "type": "array",
        "items": _physical("t_final"),
        "minItems": 2,
        "maxItems": 2,
        "description": f"s, [min, max] with {low:g} <= min < max <= {high:g}",
    }
    speed = {"anyOf": [*_number(0)["anyOf"], _NULL]}
    properties = {
        "t_final": {
            "anyOf": [{"const": FREE}, *_physical("t_final")["anyOf"]],
            "description": "s, or free (then t_final_range is required)",
        },
        "t_final_range": t_range,
        "t_final_guess": _physical("t_final"),
        "tip": tip,
        "tip_point": _choice(TIP_POINTS),
        "redundant_joints": {"anyOf": [{"type": "array", "items": joint}, *joint["anyOf"]]},
        "s_dot": {
            "type": "array",
            "items": speed,
            "minItems": 2,
            "maxItems": 2,
            "description": "1/s, ds/dt at t = 0 and at t_final, null where free (a path in s)",
        },
    }
    # a free final time needs its range; a fixed one has neither range nor guess
    free = {"properties": {"t_final": {"const": FREE}}, "required": ["t_final"]}
    timing = {
        "if": free,
        "then": {"required": ["t_final_range"]},
        "else": {
            "not": {"anyOf": [{"required": ["t_final_range"]}, {"required": ["t_final_guess"]}]}
        },
    }
    return _section(Task, properties, keys=TASK_KEYS, allOf=[timing])


def _initial() -> dict:
    properties = {
        "theta": _vector(False),
        "theta_dot": _vector(True),
        "phi": _vector(True),
        "phi_dot": _vector(True),
        "consistency": _choice(CONSISTENCY_RULES),
    }
    # the rates and the elastic coordinates start at 0 unless given
    return _section(Initial, properties, required=("theta",))


def _final() -> dict:
    return _section(Final, {field.name: _vector(True) for field in fields(Final)})


def _objective() -> dict:
    blocks = {
        "type": "object",
        "properties": {key: _matrix() for key in ("theta", "theta_dot", "phi", "phi_dot")},
        "additionalProperties": False,
    }
    properties = {
        "kind": _choice(OBJECTIVE_KINDS),
        "C": _matrix(),
        "Q": {"anyOf": [_matrix(), blocks]},
        "R": _matrix(),
        "R_s": {**_number(0, above=True), "description": "weight of s_ddot^2 (a path in s)"},
        "time": {**_number(0), "description": "weight of tf (a free final time)"},
    }
    custom = {"properties": {"kind": {"const": "custom"}}, "required": ["kind"]}
    weights = {
        "if": custom,
        "then": {"required": ["Q"], "not": {"required": ["C"]}},
        "else": {"not": {"required": ["Q"]}},
    }
    minimum_time = {"properties": {"kind": {"const": "time"}}, "required": ["kind"]}
    no_state_cost = {"if": minimum_time, "then": {"not": {"required": ["C"]}}}
    # C, Q, R, R_s and time have defaults that depend on the arm and the task
    # (docs/problem-file.md)
    return _section(
        Objective, properties, required=(), keys=OBJECTIVE_KEYS, allOf=[weights, no_state_cost]
    )


def _homotopy() -> dict:
    field = {
        "type": "object",
        "properties": {"path": {"type": "string"}, "from": _number()},
        "required": ["path"],
        # a limit's field may leave out from (its continuation starts beyond the optimum
        # without limits); any other field needs it
        "if": {"properties": {"path": {"pattern": "^limits[.]"}}},
        "else": {"required": ["from"]},
        "additionalProperties": False,
    }
    field_list = {"type": "array", "items": field, "minItems": 1}
    steps = {
        "anyOf": [
            {"const": "auto"},
            {"type": "integer", "minimum": 1, "maximum": MAX_HOMOTOPY_STEPS},
        ]
    }
    mapping = {
        "type": "object",
        "properties": {"fields": field_list, "steps": steps},
        "required": ["fields"],
        "additionalProperties": False,
    }
    return {"anyOf": [field_list, mapping]}


def _solver() -> dict:
    path = _choice(SEARCH_PATHS)
    properties = {
        "method": _choice(METHODS),
        "tol": {
            "anyOf": [{"type": "number", "minimum": MIN_TOL, "exclusiveMaximum": 1}, _EXPRESSION]
        },
        "max_nodes": _integer(MIN_NODES),
        # an unquoted on/off is a YAML 1.1 boolean, read as auto/off
        "continuation": {
            "anyOf": [
                {"enum": ["auto", "off"]},
                {"type": "boolean"},
                {"type": "array", "items": _number(0, above=True), "minItems": 1},
            ]
        },
        "arcs": _integer(1),
        "homotopy": _homotopy(),
        "starts": {
            "anyOf": [
                {"const": "auto"},
                path,
                {"type": "array", "items": path, "minItems": 1, "uniqueItems": True},
            ]
        },
        "time_limit": _number(0, above=True),
        # bytes, or a size with its unit; null: a fraction of the machine's memory
        "memory_limit": {
            "anyOf": [
                {"type": "number", "minimum": MIN_MEMORY_LIMIT},
                {
                    "type": "string",
                    "pattern": MEMORY_SIZE_PATTERN,
                    "description": "a size such as '4 GB' or '512 MiB'",
                },
                _EXPRESSION,
                _NULL,
            ]
        },
    }
    return _section(Solver, properties)


def _output() -> dict:
    properties = {
        "dir": {"type": "string", "minLength": 1},
        "plots": {"type": "boolean"},
        "animate": {"type": "boolean"},
        "residual_periods": _number(0),
        "samples": _integer(2, MAX_SAMPLES),
    }
    return _section(Output, properties)


def _limits() -> dict:
    """Per item: a number b > 0 for [-b, b], a pair [lo, hi] (either side null, not both), or
    null for none; in place of the list, one number for every item. That lo < hi and the
    number of items (per joint, redundant joint or flexible link) need the validator."""
    side = {"anyOf": [*_number()["anyOf"], _NULL]}
    pair = {
        "type": "array",
        "items": side,
        "minItems": 2,
        "maxItems": 2,
        "not": {"items": _NULL},
        "description": "[lo, hi], lo < hi; null for no bound on that side",
    }
    symmetric = _number(0, above=True)
    bound = {"anyOf": [*symmetric["anyOf"], pair, _NULL]}
    kind = {"anyOf": [{"type": "array", "items": bound}, *symmetric["anyOf"]]}
    units = {
        "torque": "N m, per joint",
        "joint_velocity": "rad/s, per joint",
        "joint_angle": "rad, per joint",
        "acceleration": "rad/s^2, per redundant joint (a box on u)",
        "tip_deflection": "m, per flexible link",
    }
    properties = {name: {**kind, "description": units[name]} for name in Limits.KINDS}
    return _section(Limits, properties)


def problem_schema() -> dict:
    """The JSON Schema (draft 2020-12) of a problem file (docs/problem-file.md)."""
    name = {
        "type": "string",
        "pattern": f"^{_NAME_PATTERN.pattern}$",
        "maxLength": MAX_NAME_LENGTH,
        "not": {"enum": [".", ".."]},
    }
    properties = {
        "name": name,
        "robot": _robot(),
        "task": _task(),
        "initial": _initial(),
        "final": _final(),
        "objective": _objective(),
        "solver": _solver(),
        "output": _output(),
        "limits": _limits(),
    }
    return {
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "$id": SCHEMA_ID,
        "title": "flexbvp problem file",
        "description": "A trajectory-planning problem for flexible, redundant planar arms "
        "(docs/problem-file.md); `flexbvp check FILE` checks what the schema cannot.",
        # the sections without which there is no problem; the others have defaults
        **_section(Problem, properties, required=("robot", "task", "initial")),
    }


def schema_text() -> str:
    """The schema as the shipped file holds it (and ``flexbvp schema`` prints it)."""
    return json.dumps(problem_schema(), indent=2) + "\n"


def print_schema() -> int:
    """``flexbvp schema``: the schema on standard output."""
    print(schema_text(), end="")
    return 0


if __name__ == "__main__":
    SCHEMA_FILE.write_text(schema_text(), encoding="utf-8")
