"""The ``robot`` section: links (lengths, masses, beams and their discretisation) and payload."""

from __future__ import annotations

import math
from typing import Any

from ..cantilever import cantilever_roots
from .ranges import MAX_NATURAL_FREQUENCY, RANGES, physical, range_text
from .reader import Problems, Section, between, describe, keys_of
from .schema import FLEXIBLE_ONLY, Link, Payload, Robot

__all__ = ["DISCRETIZATIONS", "MAX_ELEMENTS", "MAX_MODES", "highest_frequency", "parse_robot"]

# Limits that keep a typo from asking for a model nobody can derive (and from building huge
# tuples while validating): assumed-mode shapes beyond ~20 are numerically meaningless anyway.
MAX_MODES = 20
MAX_ELEMENTS = 200
#: The values of a link's ``discretization``.
DISCRETIZATIONS = ("modes", "fem")


def _parse_link(value: Any, path: str, problems: Problems) -> Link | None:
    mark = problems.mark()
    sec = Section(value, path, keys_of(Link), problems)
    fields = _read_link(sec)
    _check_mass_keys(sec, path, problems)
    _check_beam_keys(sec, fields, problems)
    if problems.since(mark):
        return None
    if fields["mass_per_length"] is None:
        fields["mass_per_length"] = _mass_per_length(fields, path, problems)
    if fields["mass_per_length"] is None or not _frequency_in_range(fields, path, problems):
        return None
    return Link(**fields)


def _read_link(sec: Section) -> dict[str, Any]:
    """Every field of a link, converted and range-checked one by one (None where it failed), in
    the order of the messages."""
    return {
        "length": sec.number("length", check=physical("length")),
        "density": sec.number("density", None, physical("density")),
        "area": sec.number("area", None, physical("area")),
        "mass_per_length": sec.number("mass_per_length", None, physical("mass_per_length")),
        "flexible": sec.boolean("flexible", False),
        "youngs_modulus": sec.number("youngs_modulus", None, physical("youngs_modulus")),
        "second_moment": sec.number("second_moment", None, physical("second_moment")),
        "modes": sec.integer("modes", 2, between(1, MAX_MODES)),
        "discretization": sec.choice("discretization", DISCRETIZATIONS, "modes"),
        "elements": sec.integer("elements", 8, between(1, MAX_ELEMENTS)),
        "damping_ratio": sec.number(
            "damping_ratio", 0.0, (lambda v: 0 <= v < 1, "must be >= 0 and < 1")
        ),
        "joint_damping": sec.number("joint_damping", 0.0, physical("joint_damping")),
        "geometric_stiffening": sec.boolean("geometric_stiffening", False),
    }


def _check_mass_keys(sec: Section, path: str, problems: Problems) -> None:
    """The mass comes from exactly one of density * area or mass_per_length."""
    if sec.has("mass_per_length"):
        if sec.has("density") or sec.has("area"):
            problems.add(path, "give either density and area or mass_per_length, not both")
    elif sec.has("density") != sec.has("area"):
        missing = "area" if sec.has("density") else "density"
        given = "density" if missing == "area" else "area"
        problems.add(sec.path_of(missing), f"is required with {given} (or give mass_per_length)")
    elif not sec.has("density") and sec.is_mapping:
        problems.add(path, "the mass is missing: give density and area, or mass_per_length")


def _check_beam_keys(sec: Section, fields: dict[str, Any], problems: Problems) -> None:
    """A flexible link has a beam (E, I) and its discretisation; a rigid one has neither."""
    if fields["flexible"] is True:
        for key in ("youngs_modulus", "second_moment"):
            if not sec.has(key):
                problems.add(sec.path_of(key), "is required for a flexible link")
        modes, elements = fields["modes"], fields["elements"]
        if fields["discretization"] == "modes" and sec.has("elements"):
            problems.add(sec.path_of("elements"), "only for discretization: fem")
        if fields["discretization"] == "fem" and modes is not None and elements is not None:
            if modes > 2 * elements:
                problems.add(
                    sec.path_of("modes"),
                    f"must be <= 2 * elements = {2 * elements} with discretization: fem "
                    f"(got {modes})",
                )
    elif fields["flexible"] is False:
        for key in FLEXIBLE_ONLY:
            if sec.has(key):
                problems.add(sec.path_of(key), "only for flexible links (this one is rigid)")


def _mass_per_length(fields: dict[str, Any], path: str, problems: Problems) -> float | None:
    """density * area, which must lie in the range of mass_per_length."""
    mass_per_length = fields["density"] * fields["area"]
    low, high, _ = RANGES["mass_per_length"]
    if low <= mass_per_length <= high:
        return mass_per_length
    problems.add(
        path,
        f"density * area {range_text('mass_per_length')} (the range of mass_per_length; "
        f"got {mass_per_length!r})",
    )
    return None


def _frequency_in_range(fields: dict[str, Any], path: str, problems: Problems) -> bool:
    """Whether a flexible link's highest mode stays below MAX_NATURAL_FREQUENCY (reported if
    not); a rigid link has no modes."""
    if not fields["flexible"]:
        return True
    modes = fields["modes"]
    omega = highest_frequency(
        fields["length"],
        fields["mass_per_length"],
        fields["youngs_modulus"] * fields["second_moment"],
        modes,
    )
    if omega <= MAX_NATURAL_FREQUENCY:
        return True
    problems.add(
        path,
        f"natural frequency of mode {modes} is about {omega:.3g} rad/s, more than "
        f"{MAX_NATURAL_FREQUENCY:g} rad/s (check length, youngs_modulus, second_moment "
        "and the mass)",
    )
    return False


def highest_frequency(
    length: float, mass_per_length: float, flexural_rigidity: float, modes: int
) -> float:
    """Natural frequency (rad/s) of mode ``modes`` of the clamped-free Euler-Bernoulli beam."""
    beta_l = float(cantilever_roots(modes)[-1])
    return (beta_l / length) ** 2 * math.sqrt(flexural_rigidity / mass_per_length)


def parse_robot(value: Any, problems: Problems) -> tuple[Robot | None, int | None, int | None]:
    """The robot, and n and r when they are known (for checking the sections that use them)."""
    mark = problems.mark()
    sec = Section(value, "robot", keys_of(Robot), problems)
    gravity = sec.number("gravity", 0.0, physical("gravity"))
    payload_sec = Section(sec.data.get("payload"), "robot.payload", keys_of(Payload), problems)
    payload = Payload(
        payload_sec.number("mass", 0.0, physical("payload.mass")),
        payload_sec.number("inertia", 0.0, physical("payload.inertia")),
    )
    raw_links = sec.data.get("links")
    links: list[Link | None] = []
    if raw_links is None:
        sec.require("links")
    elif not isinstance(raw_links, (list, tuple)):
        problems.add("robot.links", f"expected a list of links, got {describe(raw_links)}")
    elif not raw_links:
        problems.add("robot.links", "must have at least one link")
    else:
        links = [_parse_link(v, f"robot.links[{i}]", problems) for i, v in enumerate(raw_links)]
    n = len(links) if links else None
    r = sum(link.num_elastic for link in links) if links and None not in links else None
    if problems.since(mark):
        return None, n, r
    return Robot(tuple(links), gravity, payload), n, r
