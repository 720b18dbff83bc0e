"""Built-in example problems (``flexbvp example NAME`` prints one).

Each example is a YAML problem file shipped inside the package; :func:`example_text` returns
the file (comments included) and :func:`load_example` the validated
:class:`~flexbvp.config.Problem`.
"""

from __future__ import annotations

from importlib import resources

from ..config import Problem, parse_problem_text
from ..exceptions import ConfigError

__all__ = ["EXAMPLES", "SWEEP_EXAMPLES", "example_text", "load_example"]

#: Example name -> one-line description, in the order ``flexbvp example`` lists them.
EXAMPLES: dict[str, str] = {
    "paper-deflection": (
        "the paper's problem 1: two-link arm, tip on x = 2 cos(t), minimum elastic deflection"
    ),
    "paper-joint-velocity": (
        "the paper's problem 2: same arm and path, minimum joint velocities (J2 = 0.0959)"
    ),
    "three-link": (
        "rigid + two flexible links, tip on a circle in x and y, minimum elastic deflection"
    ),
    "three-link-1e-6": (
        "rigid + two flexible strips of 2 modes, a circle in x and y, at R = 1e-6 and tol 1e-6"
    ),
    "four-link": (
        "rigid + three flexible strips, a circle in x and y, two redundant joints, R = 1e-6"
    ),
    "rest-to-rest": (
        "the paper's arm moving its tip from x = 2 to 1.5 m in 4 s and stopping there, at rest"
    ),
    "elastic-tip": "the paper's problem 1 with the deflected tip, not the rigid one, on the path",
    "paper-deflection-torque-limited": (
        "the paper's problem 1 with |tau_1| <= 56.13 N m, 0.8 of its unconstrained peak"
    ),
    "three-link-joint-limits": (
        "the three-link circle with the elbow kept bent (theta_3 <= -1.2 rad), off the singularity"
    ),
    "minimum-time": (
        "the paper's arm rest to rest along x = 2 cos(2 s) in least time, |tau| <= (80, 5) N m"
    ),
}
#: Example sweep files (docs/sweep.md): ``flexbvp example NAME`` prints them too.
SWEEP_EXAMPLES: dict[str, str] = {
    "sweep-initial-configuration": (
        "a sweep: theta1(0) of problem 1 varied (theta2(0) projected), J1 against the start"
    ),
    "sweep-torque-limit": (
        "a sweep: the bound on |tau_1| of problem 1, from slack down to 0.1 N m, cost against it"
    ),
}


def example_text(name: str) -> str:
    """The problem file of an example, comments included.

    Parameters
    ----------
    name : str
        One of :data:`EXAMPLES` or :data:`SWEEP_EXAMPLES`.

    Returns
    -------
    str

    Raises
    ------
    ConfigError
        If there is no example of that name (the message lists the names).
    """
    if name not in EXAMPLES and name not in SWEEP_EXAMPLES:
        known = ", ".join([*EXAMPLES, *SWEEP_EXAMPLES])
        raise ConfigError([f"unknown example {name!r} (examples: {known})"])
    return resources.files(__name__).joinpath(f"{name}.yaml").read_text(encoding="utf-8")


def load_example(name: str) -> Problem:
    """The validated problem of an example (a problem, not a sweep: :data:`EXAMPLES`).

    Parameters
    ----------
    name : str
        One of :data:`EXAMPLES`.

    Returns
    -------
    Problem

    Raises
    ------
    ConfigError
        If there is no example problem of that name.
    """
    if name in SWEEP_EXAMPLES:
        raise ConfigError([f"example {name!r} is a sweep file, not a problem (docs/sweep.md)"])
    return parse_problem_text(example_text(name), source=f"example {name}")
