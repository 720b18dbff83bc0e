"""The value ranges of the physical inputs (docs/problem-file.md, "Value ranges").

Physical inputs must lie in the ranges of :data:`RANGES`, and the natural frequencies they imply
below :data:`MAX_NATURAL_FREQUENCY`: the ranges are far wider than any real arm, and narrow
enough that nothing the model derives from them (link masses and moments, EI, modal
stiffnesses, frequencies, gravity torques) can overflow.
"""

from __future__ import annotations

from .reader import Check, ge, gt

__all__ = ["MAX_NATURAL_FREQUENCY", "RANGES", "physical", "range_text"]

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


def range_text(name: str) -> str:
    low, high, unit = RANGES[name]
    if low == 0:
        return f"must be at most {high:g} {unit}"
    return f"must be between {low:g} {unit} and {high:g} {unit}"


def physical(name: str) -> list[Check]:
    """The sign check of a physical input (> 0, or >= 0 if it may vanish), then its range."""
    low, high, _ = RANGES[name]
    sign = ge(0) if low == 0 else gt(0)
    return [sign, (lambda v: low <= v <= high, range_text(name))]
