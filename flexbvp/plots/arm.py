"""The arm of a run as its drawings show it: link shapes, magnified deflection, path and title.

Shared by the stick figures of ``configurations.png`` and by the animation.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.figure import Figure

from .panels import plain

if TYPE_CHECKING:
    from ..config import Problem
    from ..solution import Solution

__all__ = [
    "OBJECTIVES",
    "arm_polyline",
    "deflection_magnification",
    "link_tip_deflections",
    "objective_text",
    "prescribed_path",
    "scaled_coordinates",
    "set_run_title",
]

OBJECTIVES = {
    "deflection": "minimum elastic deflection (eq. 14)",
    "joint_velocity": "minimum joint velocity (eq. 15)",
    "custom": "custom cost",
}
# a deflection below this fraction of its link's length hardly shows in a drawing of the arm
_VISIBLE_FRACTION = 0.05
_SHOWN_FRACTION = 0.15  # ... so it is magnified to about this fraction


def _format_matrix(matrix) -> str:
    a = np.atleast_2d(np.asarray(matrix, dtype=float))
    if a.size == 1:
        return f"{a.item():.3g}"
    if np.allclose(a, np.diag(np.diag(a))):
        d = np.diag(a)
        return (
            f"{d[0]:.3g}·I"
            if np.allclose(d, d[0])
            else "diag(" + ", ".join(f"{v:.3g}" for v in d) + ")"
        )
    return "full matrix"


def objective_text(problem: Problem, R_scale: float = 1.0) -> str:
    """The objective in words with its control weight, e.g. ``minimum ... (eq. 14), R = 1e-06``."""
    kind = problem.objective.kind
    R = np.asarray(problem.objective.R, dtype=float) * R_scale
    return f"{OBJECTIVES.get(kind, kind)}, R = {_format_matrix(R)}"


def set_run_title(figure: Figure, what: str, solution: Solution) -> None:
    """Title naming the quantity, the problem and its objective."""
    objective = objective_text(solution.problem, solution.R_scale)
    figure.suptitle(f"{what} — {plain(solution.problem.name)}\n{objective}", fontsize=10)


def _nice_factor(value: float) -> float:
    """The largest of 1, 2, 5 x 10^k not above ``value`` (at least 1)."""
    if value <= 1:
        return 1.0
    exponent = math.floor(math.log10(value))
    for mantissa in (5, 2, 1):
        if mantissa * 10**exponent <= value:
            return float(mantissa * 10**exponent)
    return float(10**exponent)  # pragma: no cover - the loop always returns


def link_tip_deflections(solution: Solution, samples: dict) -> list[tuple[int, float, np.ndarray]]:
    """``(link index (1-based), length, w_i(L_i, t))`` for every flexible link."""
    arm = solution.arm
    out = []
    for index, (props, block) in enumerate(
        zip(arm.properties, arm.elastic_slices(), strict=True), start=1
    ):
        if props.flexible:
            out.append((index, props.length, props.tip_value @ samples["phi"][block]))
    return out


def deflection_magnification(solution: Solution) -> float:
    """The factor by which drawings of the arm scale the elastic coordinates.

    1 when the largest link-end deflection shows at the scale of the arm (at least 5 % of that
    link's length); otherwise the largest round factor (1, 2, 5 x 10^k) that draws it as at most
    15 %. The drawing says so in its legend. Link shapes are linear in the elastic coordinates
    (the next link follows the end slope linearly too), so scaling them scales the drawn
    deflection exactly.
    """
    fractions = [
        np.max(np.abs(w)) / length
        for _, length, w in link_tip_deflections(solution, solution.samples)
    ]
    largest = max(fractions, default=0.0)
    if not np.isfinite(largest) or largest <= 0 or largest >= _VISIBLE_FRACTION:
        return 1.0
    return _nice_factor(_SHOWN_FRACTION / largest)


def scaled_coordinates(samples: dict, factor: float) -> np.ndarray:
    """The generalized coordinates ``(theta, factor * phi)``, shape (n + r, m)."""
    return np.vstack([samples["theta"], factor * samples["phi"]])


def prescribed_path(solution: Solution, samples: dict) -> tuple[np.ndarray, str]:
    """The prescribed tip path in the plane, shape (2, m), and its legend label.

    Constrained coordinates come from X(t); a free coordinate (the paper constrains x only)
    is taken from the tip point the task constrains, so the curve shows where the task puts
    the tip along the path the arm actually chose.
    """
    task = solution.problem.task
    X = solution.prescribed_tip(samples)
    path = np.array(samples[f"tip_{task.tip_point}"], dtype=float, copy=True)
    for row, coordinate in enumerate(task.coordinates):
        path[{"x": 0, "y": 1}[coordinate]] = X[row]
    given = ", ".join(f"{c} = {e.source}" for c, e in task.tip)
    free = [c for c in ("x", "y") if c not in task.coordinates]
    label = f"prescribed: {given}" + (f" ({', '.join(free)} free)" if free else "")
    return path, label


def arm_polyline(points: list[np.ndarray], k: int) -> tuple[np.ndarray, np.ndarray]:
    """The links of snapshot ``k`` joined into one polyline (a link starts where the last ends).

    ``points`` is :func:`flexbvp.model.geometry.link_points`'s list, one (2, p, K) per link.
    """
    xy = np.concatenate([p[:, :, k] for p in points], axis=1)
    return xy[0], xy[1]
