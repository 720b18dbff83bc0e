"""The problem as frozen dataclasses: what a validated problem file holds.

Every section of a problem file (docs/problem-file.md) is one dataclass here, with every default
filled in; :func:`~flexbvp.config.parse_problem` is the only intended way to build one from a
document. :meth:`Problem.to_dict` gives back a plain document that ``parse_problem`` turns into an
equal :class:`Problem`.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..expressions import Expression

__all__ = [
    "FLEXIBLE_ONLY",
    "Final",
    "Homotopy",
    "HomotopyField",
    "Initial",
    "Limits",
    "Link",
    "Matrix",
    "Objective",
    "Output",
    "Payload",
    "Problem",
    "Robot",
    "Solver",
    "Task",
    "Vector",
]

Matrix = tuple[tuple[float, ...], ...]
Vector = tuple[float, ...]

#: One limit as the problem file gives it: a number ``b`` for ``[-b, b]``, a pair
#: ``(lo, hi)`` (either side None for no bound on that side), or None for no limit.
Bound = float | tuple[float | None, float | None] | None

#: Link keys that only a flexible link may have.
FLEXIBLE_ONLY = ("youngs_modulus", "second_moment", "modes", "discretization", "elements",
                 "damping_ratio", "geometric_stiffening")  # fmt: skip


def _plain(value: Any) -> Any:
    """Dataclasses to dicts and tuples to lists, so that yaml.safe_dump can write them."""
    if isinstance(value, _Plain):
        return value.to_dict()
    if isinstance(value, tuple):
        return [_plain(item) for item in value]
    return value


class _Plain:
    """``to_dict`` for the dataclasses below: one key per field, in field order."""

    def to_dict(self) -> dict[str, Any]:
        """This part of the problem as builtin types, in the form ``parse_problem`` reads."""
        return {field.name: _plain(getattr(self, field.name)) for field in fields(self)}


@dataclass(frozen=True)
class Link(_Plain):
    """One link, base to tip; joint i drives link i.

    Attributes
    ----------
    length : float
        m.
    mass_per_length : float
        kg/m; ``density * area`` when those are given.
    density, area : float or None
        kg/m^3 and m^2, or None when ``mass_per_length`` was given directly.
    flexible : bool
        Whether the link is an Euler-Bernoulli beam (docs/model.md) or rigid.
    youngs_modulus, second_moment : float or None
        Pa and m^4 (flexible links only, else None).
    modes : int
        Number of elastic coordinates of a flexible link.
    discretization : {"modes", "fem"}
        Clamped-free assumed modes, or modes of a finite-element model with ``elements``
        beam elements.
    damping_ratio : float
        Modal damping ratio, 0 <= damping_ratio < 1.
    joint_damping : float
        Viscous damping at the driving joint, N m s/rad.
    geometric_stiffening : bool
        Whether the beam's axial foreshortening enters the energies (docs/model.md, "Geometric
        stiffening"); off by default, as in the paper's linear model.
    """

    length: float
    mass_per_length: float
    density: float | None = None
    area: float | None = None
    flexible: bool = False
    youngs_modulus: float | None = None
    second_moment: float | None = None
    modes: int = 2
    discretization: str = "modes"
    elements: int = 8
    damping_ratio: float = 0.0
    joint_damping: float = 0.0
    geometric_stiffening: bool = False

    @property
    def num_elastic(self) -> int:
        """Number of elastic coordinates this link contributes (0 if rigid)."""
        return self.modes if self.flexible else 0

    def to_dict(self) -> dict[str, Any]:
        # Only the keys that mean something for this link: a rigid link given ``modes`` is an
        # error, so writing the (default) value back would break the round trip.
        out = super().to_dict()
        dropped = ["mass_per_length"] if self.density is not None else ["density", "area"]
        if not self.flexible:
            dropped += FLEXIBLE_ONLY
        elif self.discretization != "fem":
            dropped.append("elements")
        return {key: value for key, value in out.items() if key not in dropped}


@dataclass(frozen=True)
class Payload(_Plain):
    """A point mass (kg) with a rotary inertia (kg m^2) at the tip of the last link."""

    mass: float = 0.0
    inertia: float = 0.0


@dataclass(frozen=True)
class Robot(_Plain):
    """The arm: links base to tip, gravity magnitude along -y (0 = horizontal plane), payload."""

    links: tuple[Link, ...]
    gravity: float = 0.0
    payload: Payload = Payload()

    @property
    def num_joints(self) -> int:
        """n, the number of joints (= links)."""
        return len(self.links)

    @property
    def num_elastic(self) -> int:
        """r, the number of elastic coordinates of the whole arm."""
        return sum(link.num_elastic for link in self.links)


@dataclass(frozen=True)
class Task(_Plain):
    """The tip constraint X_e(t) = X(t) on a subset of the coordinates x, y (eq. 4), or, for a
    path in the path parameter s, X_e(t) = X(s(t)) with a timing law s(t) the planner chooses.

    ``tip`` holds ``(coordinate, expression)`` pairs, x before y, all in ``t`` or all in ``s``
    (:attr:`path_parameter`). ``redundant_joints`` are 1-based, in the order given: control
    ``u_k`` is the acceleration of joint ``redundant_joints[k]``.

    Attributes
    ----------
    t_final : float
        s; the final time, or, when ``t_final_free``, its first guess (the file's
        ``t_final_guess``, by default the upper end of ``t_final_range``).
    t_final_free : bool
        Whether the final time is an unknown of the problem (``t_final: free``).
    t_final_range : (float, float) or None
        s, ``0 < a < b``: where a free final time is looked for; None when it is fixed.
    s_dot : (float or None, float or None)
        1/s, the path speed ds/dt at t = 0 and at t_final, None where it is free; meaningful
        for a path in s only (a path in t fixes its timing).
    """

    t_final: float
    tip: tuple[tuple[str, Expression], ...]
    tip_point: str = "rigid"
    redundant_joints: tuple[int, ...] = ()
    t_final_free: bool = False
    t_final_range: tuple[float, float] | None = None
    s_dot: tuple[float | None, float | None] = (0.0, None)

    @property
    def path_parameter(self) -> str:
        """``"s"`` if the tip path is given in the path parameter s in [0, 1], else ``"t"``
        (a path in t, or a constant one)."""
        in_s = any(expression.depends_on_s for _, expression in self.tip)
        return "s" if in_s else "t"

    @property
    def coordinates(self) -> tuple[str, ...]:
        """The constrained coordinates, e.g. ``("x",)``."""
        return tuple(coordinate for coordinate, _ in self.tip)

    @property
    def dimension(self) -> int:
        """s, the number of constrained tip coordinates."""
        return len(self.tip)

    def tip_jets(self, t: ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """The prescribed tip path and its first two time derivatives.

        Parameters
        ----------
        t : array_like, shape (m,)
            Times.

        Returns
        -------
        X, Xd, Xdd : ndarray, shape (s, m)
            X(t), X'(t) and X''(t), one row per constrained coordinate (x before y).
        """
        if self.path_parameter == "s":
            # its timing is an unknown of the solve: X(s(t)) needs s(t) (path_jets gives X(s))
            raise ValueError("the tip path is given in s, not in t: use Task.path_jets(s)")
        t = np.asarray(t, dtype=float)
        jets = [expression.jet(t) for _, expression in self.tip]
        return tuple(np.stack([jet[k] for jet in jets]) for k in range(3))

    def path_jets(self, s: ArrayLike, order: int = 4) -> tuple[np.ndarray, ...]:
        """The tip path and its derivatives in the path parameter, up to ``order``.

        Parameters
        ----------
        s : array_like, shape (m,)
            Values of the path parameter (in [0, 1] for a path in s; times for a path in t,
            whose derivatives are then time derivatives).
        order : int, optional
            The highest derivative (default 4).

        Returns
        -------
        X, X', ..., X^(order) : ndarray, shape (dim, m)
            One row per constrained coordinate (x before y), derivatives with respect to s.
        """
        s = np.asarray(s, dtype=float)
        jets = [expression.jet(s, order) for _, expression in self.tip]
        return tuple(np.stack([jet[k] for jet in jets]) for k in range(order + 1))

    def to_dict(self) -> dict[str, Any]:
        # the file's form: t_final "free" with its range and guess; s_dot for a path in s only
        out: dict[str, Any] = {}
        if self.t_final_free:
            out["t_final"] = "free"
            out["t_final_range"] = list(self.t_final_range)
            out["t_final_guess"] = self.t_final
        else:
            out["t_final"] = self.t_final
        out["tip"] = {coordinate: expression.source for coordinate, expression in self.tip}
        out["tip_point"] = self.tip_point
        out["redundant_joints"] = list(self.redundant_joints)
        if self.path_parameter == "s":
            out["s_dot"] = list(self.s_dot)
        return out


@dataclass(frozen=True)
class Initial(_Plain):
    """The state at t = 0; ``consistency`` says what to do if it misses the task
    (docs/problem-file.md)."""

    theta: Vector
    theta_dot: Vector
    phi: Vector
    phi_dot: Vector
    consistency: str = "project"


@dataclass(frozen=True)
class Final(_Plain):
    """State components fixed at t_final; ``None`` leaves a block free (lambda(tf) = 0)."""

    theta: Vector | None = None
    theta_dot: Vector | None = None
    phi: Vector | None = None
    phi_dot: Vector | None = None


@dataclass(frozen=True)
class Objective(_Plain):
    """The cost ``time_weight * tf + int (x^T Q x + u^T R u + R_s s_ddot^2) dt`` (eq. 13).

    ``C`` is r x r for ``deflection`` (eq. 14) and n x n for ``joint_velocity`` (eq. 15), and
    ``None`` for ``custom`` and ``time``; ``Q`` is the full 2(n+r) matrix for ``custom`` only
    (the presets' Q is built from C by the ocp layer; ``time`` has Q = 0). ``R`` is
    (n-s) x (n-s), positive definite.

    Attributes
    ----------
    R_s : float or None
        The weight of the path acceleration s_ddot^2 for a path in s (by default R's mean
        diagonal entry); None for a path in t.
    time_weight : float
        The weight w of the final time (the file's ``objective.time``): 1 by default for
        ``kind: time``, else 0; nonzero only with a free final time.
    """

    kind: str
    C: Matrix | None
    Q: Matrix | None
    R: Matrix
    R_s: float | None = None
    time_weight: float = 0.0

    def to_dict(self) -> dict[str, Any]:
        # C is refused for custom and Q for the presets, so the unused one is left out; the
        # weight of tf is written when it is not the kind's default of 0.
        out = {key: value for key, value in super().to_dict().items() if value is not None}
        weight = out.pop("time_weight")
        if weight != 0.0 or self.kind == "time":
            out["time"] = weight
        return out


@dataclass(frozen=True)
class HomotopyField(_Plain):
    """One field of a homotopy: its dotted ``path`` in the problem document (indices 0-based,
    as in validation messages: ``robot.links[1].youngs_modulus``, ``objective.R[0][0]``) and the
    value ``start`` it takes in the start problem (the key ``from`` of the file; None for a
    limit's field without ``from``: its continuation starts beyond the unconstrained optimum)."""

    path: str
    start: float | None

    def to_dict(self) -> dict[str, Any]:
        if self.start is None:
            return {"path": self.path}
        return {"path": self.path, "from": self.start}


@dataclass(frozen=True)
class Homotopy(_Plain):
    """Continuation from a start problem to the asked one in numeric fields of the problem.

    The start problem is the asked one with every field of ``fields`` at its ``start`` value;
    ``steps`` is "auto" (adaptive steps) or the number of equal steps in the homotopy parameter
    (each subdivided when it fails).
    """

    fields: tuple[HomotopyField, ...]
    steps: str | int = "auto"


#: The paths of the search for the best minimum (docs/solver.md, "Several extremals"): the first
#: five solve the asked problem (:mod:`flexbvp.search.loop`); ``modes`` (a start from fewer modes,
#: :mod:`flexbvp.search.modes`) and ``homotopy`` (from the unloaded arm,
#: :mod:`flexbvp.search.automatic`) run after them, when none of them ended on a minimum.
SEARCH_PATHS = (
    "continuation",
    "cautious",
    "direct",
    "raised",
    "shooting",
    "modes",
    "homotopy",
)


@dataclass(frozen=True)
class Solver(_Plain):
    """Boundary-value solver options; ``continuation`` is "auto", "off" or R scalings;
    ``homotopy`` None (solve the problem itself) or a :class:`Homotopy` to reach it by."""

    method: str = "auto"
    tol: float = 1e-6
    max_nodes: int = 100000
    continuation: str | tuple[float, ...] = "auto"
    arcs: int | None = None
    homotopy: Homotopy | None = None
    starts: str | tuple[str, ...] = "auto"
    time_limit: float | None = None
    memory_limit: int | None = None  # bytes; None: a fraction of the machine's memory


@dataclass(frozen=True)
class Output(_Plain):
    """Where and what to write; ``dir=None`` means ``./flexbvp-results/<name>``."""

    dir: str | None = None
    plots: bool = True
    animate: bool = False
    # the window after tf, in periods of the slowest flexible mode, in which the arm's free
    # vibration with the joints held is simulated (0: none); docs/outputs.md
    residual_periods: float = 5.0
    # the rows of trajectory.csv, at uniform times over [0, tf]; docs/outputs.md
    samples: int = 401


@dataclass(frozen=True)
class Limits(_Plain):
    """What the real arm can do (docs/problem-file.md, "limits"), in SI units.

    Each field is None (no limit of that kind) or one :data:`Bound` per item: per joint for
    ``torque`` (N m), ``joint_velocity`` (rad/s) and ``joint_angle`` (rad); per redundant joint,
    in ``task.redundant_joints``' order, for ``acceleration`` (rad/s^2, a box on u); per
    flexible link, base to tip, for ``tip_deflection`` (m, the deflection w_i(L_i) of the
    link's tip). A kind the file gives as one number for all holds that number once per item;
    :mod:`flexbvp.config.limits` reads the section and :mod:`flexbvp.limits.feasibility` checks
    it against the start, the final state and the path before a solve.
    """

    torque: tuple[Bound, ...] | None = None
    joint_velocity: tuple[Bound, ...] | None = None
    joint_angle: tuple[Bound, ...] | None = None
    acceleration: tuple[Bound, ...] | None = None
    tip_deflection: tuple[Bound, ...] | None = None

    #: the kinds, in the order the problem file documents them
    KINDS = ("torque", "joint_velocity", "joint_angle", "acceleration", "tip_deflection")

    @property
    def any(self) -> bool:
        """Whether any item of any kind has a bound."""
        return any(
            bound is not None for kind in self.KINDS for bound in (getattr(self, kind) or ())
        )

    def interval(self, kind: str, index: int) -> tuple[float, float]:
        """``(lo, hi)`` of item ``index`` (0-based) of ``kind``; infinite where unbounded."""
        bounds = getattr(self, kind)
        bound = None if bounds is None else bounds[index]
        if bound is None:
            return -np.inf, np.inf
        if isinstance(bound, tuple):
            lo, hi = bound
            return (-np.inf if lo is None else float(lo)), (np.inf if hi is None else float(hi))
        return -float(bound), float(bound)

    def intervals(self, kind: str) -> list[tuple[int, float, float]]:
        """``(index, lo, hi)`` of every bounded item of ``kind``."""
        out = []
        for index, bound in enumerate(getattr(self, kind) or ()):
            if bound is not None:
                out.append((index, *self.interval(kind, index)))
        return out


@dataclass(frozen=True, kw_only=True)
class Problem(_Plain):
    """A complete, validated problem (docs/problem-file.md)."""

    name: str = "flexbvp-problem"
    robot: Robot
    task: Task
    initial: Initial
    final: Final = Final()
    objective: Objective
    solver: Solver = Solver()
    output: Output = Output()
    limits: Limits = Limits()

    def to_dict(self) -> dict[str, Any]:
        """The problem as a document of builtin types that ``parse_problem`` turns back
        into an equal problem (tip expressions as their source text)."""
        return super().to_dict()
