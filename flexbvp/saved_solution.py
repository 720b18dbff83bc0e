"""A :class:`~flexbvp.solution.Solution` rebuilt from an output folder, without solving.

An output folder of ``flexbvp solve`` keeps the solver's mesh and values (``solution.npz``,
``y = [x; lambda]`` at the nodes) and the problem with every default filled in
(``config.resolved.yaml``). With the problem's generated code (from the code cache, or derived
again) that is everything the trajectory needs: collocation's interpolant is the cubic Hermite
spline through ``y`` and ``f(t, y)`` at the nodes (Kierzenka and Shampine's Lobatto IIIA method,
SciPy's ``solve_bvp``), so :func:`collocation_interpolant` rebuilds it to round-off, and every
quantity of :meth:`Solution.evaluate` follows from it as it did in the solve.

A direct method's plan (``summary.json["limits"]["plan"]["kind"]`` ending in ``-direct``: the
least-violating plan where the indirect solve failed) has its own controls, saved as ``u`` in
``solution.npz``: it is rebuilt by :func:`flexbvp.direct_plan.direct_plan_solution` from the
saved states, costate estimates and controls, not through a control law.

``flexbvp export`` and ``flexbvp plot`` read folders through :func:`load_solution`.
"""

from __future__ import annotations

import os
from collections.abc import Callable
from dataclasses import replace
from pathlib import Path

import numpy as np
from scipy.interpolate import CubicHermiteSpline

from .config import load_problem
from .config.schema import Limits
from .diagnostics import STATUS_LIMITS
from .exceptions import ConfigError
from .rundata import read_solution_mesh, read_summary
from .solution import Solution, SolverStats
from .solvers import BVPSolution
from .solvers.conjugate_points import JacobiCheck

__all__ = ["FOLDER_FILES", "collocation_interpolant", "load_solution"]

#: What a folder must hold to rebuild its solution.
FOLDER_FILES = ("solution.npz", "config.resolved.yaml", "summary.json")


def collocation_interpolant(t: np.ndarray, y: np.ndarray, yp: np.ndarray) -> CubicHermiteSpline:
    """The piecewise cubic through ``y`` (shape (n, m)) with slopes ``yp = f(t, y)`` at the nodes
    ``t`` (shape (m,)): the interpolant of a 4th-order Lobatto IIIA collocation solution."""
    return CubicHermiteSpline(t, y, yp, axis=1)


def _checked_folder(folder: Path) -> None:
    if not folder.is_dir():
        raise ConfigError([f"{folder}: no such output folder"])
    missing = [name for name in FOLDER_FILES if not (folder / name).is_file()]
    if missing:
        raise ConfigError([f"{folder}: not a flexbvp output folder (no {' or '.join(missing)})"])


def _saved_R_scale(path: Path) -> float:
    with open(path, "rb") as stream, np.load(stream, allow_pickle=False) as data:
        return float(data["R_scale"]) if "R_scale" in data.files else 1.0


def _saved_controls(path: Path, shape: tuple[int, int]) -> np.ndarray:
    """The controls ``u`` at the nodes that a direct plan's ``solution.npz`` holds."""
    with open(path, "rb") as stream, np.load(stream, allow_pickle=False) as data:
        u = np.array(data["u"], dtype=float) if "u" in data.files else None
    if u is None or u.shape != shape:
        found = "no u" if u is None else f"u of shape {u.shape}"
        raise ConfigError(
            [f"{path}: a direct plan's solution.npz needs its controls u of shape {shape} "
             f"(found {found})"]
        )  # fmt: skip
    return u


def _direct_plan(summary: dict) -> dict | None:
    """``summary.json["limits"]["plan"]`` when the plan written is a direct method's."""
    limits = summary.get("limits")
    plan = limits.get("plan") if isinstance(limits, dict) else None
    if isinstance(plan, dict) and str(plan.get("kind", "")).endswith("-direct"):
        return plan
    return None


def _second_order(saved: dict | None) -> JacobiCheck | None:
    """Jacobi's check as ``summary.json`` recorded it (not made again)."""
    if not isinstance(saved, dict) or "steps" not in saved:
        return None
    if not saved.get("checked", False):
        return JacobiCheck.not_available(str(saved.get("unavailable") or "not recorded"))

    def number(key):
        value = saved.get(key)
        return float("nan") if value is None else float(value)

    return JacobiCheck(saved.get("conjugate_point"), number("min_sigma"),
                       number("min_sigma_time"), int(saved["steps"]))  # fmt: skip


def _stats(summary: dict) -> SolverStats:
    solver = summary.get("solver") or {}
    fields = ("time_s", "nodes", "iterations", "max_residual", "continuation_steps")
    values = {key: solver.get(key) for key in fields}
    return SolverStats(
        method=str(solver.get("method", summary.get("method", ""))),
        time_s=float(values["time_s"] or 0.0),
        nodes=int(values["nodes"] or 0),
        iterations=int(values["iterations"] or 0),
        max_residual=float("nan") if values["max_residual"] is None else values["max_residual"],
        continuation_steps=int(values["continuation_steps"] or 0),
        steps=list(solver.get("steps") or []),
        fallback=str(solver.get("fallback") or ""),
    )


def load_solution(
    folder: str | os.PathLike[str], progress: Callable[[str], None] | None = None
) -> Solution:
    """The :class:`Solution` an output folder was written from, rebuilt without solving.

    Parameters
    ----------
    folder : path-like
        An output folder of ``flexbvp solve`` (it holds :data:`FOLDER_FILES`).
    progress : callable, optional
        Receives one-line progress messages (the code cache's hit or derivation).

    Returns
    -------
    Solution
        Its interpolant rebuilt by :func:`collocation_interpolant` on the saved mesh; success,
        message, solver counters, extremals, Jacobi's check and the limits' smoothing record
        (``smoothing``, when the solve had one) as ``summary.json`` has them; the other
        diagnostics, and what the trajectory did with the limits of the problem, computed again
        from the same trajectory.

    Raises
    ------
    ConfigError
        One line naming the folder or the file that is missing, unreadable or does not fit the
        problem (e.g. a ``solution.npz`` of another arm).
    """
    folder = Path(folder)
    _checked_folder(folder)
    summary = read_summary(folder / "summary.json")
    t, y = read_solution_mesh(folder / "solution.npz")
    problem = load_problem(folder / "config.resolved.yaml")
    plan = _direct_plan(summary)
    if plan is not None:
        return _direct_plan_solution(folder, summary, problem, plan, t, y, progress)
    smoothing = _smoothing(summary)
    planning, caveat = _planning(problem, smoothing, progress)
    if problem.task.path_parameter == "s":
        # the plan's own final time: the one found when it was free (the problem holds the guess)
        planning = _at_final_time(planning, summary.get("t_final", problem.task.t_final))
    ocp = planning.ocp
    rows = 2 * ocp.layout.N
    if y.shape[0] != rows or not np.isclose(t[-1], ocp.t_final) or t[0] != 0.0:
        raise ConfigError(
            [
                f"{folder / 'solution.npz'}: does not fit config.resolved.yaml (y has "
                f"{y.shape[0]} rows on [{t[0]:g}, {t[-1]:g}] s; the problem has {rows} on "
                f"[0, {ocp.t_final:g}] s)"
            ]
        )
    R_scale = _saved_R_scale(folder / "solution.npz")
    with np.errstate(all="ignore"):
        yp = ocp.rhs(t, y, R_scale)
    sol = collocation_interpolant(t, y, yp)
    success = bool(summary.get("success", False))
    result = BVPSolution(
        success=success,
        status=0 if success else 2,
        message=str(summary.get("message", "")),
        t=t,
        y=y,
        sol=sol,
        method=str(summary.get("method", "")),
        nodes=int(t.size),
    )
    solution = Solution(
        planning,
        result,
        _stats(summary),
        R_scale=R_scale,
        extremals=summary.get("extremals") or [],
        second_order=_second_order(summary.get("second_order")),
    )
    solution.problem = problem  # with its limits, whichever equations the plan solves
    if smoothing is not None:
        solution.smoothing = smoothing  # as the solve recorded it (not made again)
    if isinstance(summary.get("t_final_search"), dict):
        solution.free_time = dict(summary["t_final_search"])
    if caveat:
        solution.extra_warnings.append(caveat)
    return solution


def _direct_plan_solution(folder: Path, summary, problem, plan, t, y, progress) -> Solution:
    """A direct plan's :class:`Solution` (module docstring), from its saved nodes."""
    from .direct_plan import direct_plan_solution
    from .planner import build

    planning = build(problem, progress)
    N = planning.ocp.layout.N
    if y.shape[0] != 2 * N or not np.isclose(t[-1], planning.ocp.t_final) or t[0] != 0.0:
        raise ConfigError(
            [f"{folder / 'solution.npz'}: does not fit config.resolved.yaml (y has "
             f"{y.shape[0]} rows on [{t[0]:g}, {t[-1]:g}] s; the problem has {2 * N} on "
             f"[0, {planning.ocp.t_final:g}] s)"]
        )  # fmt: skip
    u = _saved_controls(folder / "solution.npz", (planning.ocp.layout.controls, t.size))
    solution = direct_plan_solution(
        planning,
        t,
        y[:N],
        u,
        y[N:],
        stats=_stats(summary),
        success=bool(summary.get("success", False)),
        status=STATUS_LIMITS,
        message=str(summary.get("message", "")),
    )
    solution.smoothing = {"plan": dict(plan)}  # as the solve recorded it
    return solution


def _planning(problem, smoothing: dict | None, progress):
    """The built problem whose equations the saved plan solves, and a caveat when the folder
    does not say enough to rebuild them exactly.

    A problem with limits is solved through the problem without them
    (:mod:`flexbvp.search.limited`): a plan that kept every limit is that problem's own and has
    no smoothing record; a plan of the limited problem solves its conditions with the barriers
    at the weight the record names (``eps`` = ``reached``, relative to ``cost_scale``). The
    control law, so the controls and torques, depends on that weight."""
    from .planner import build  # the model and generated code: only when a folder is read

    on_path = problem.task.path_parameter == "s"  # s_dot >= 0: always a limited problem
    if not (problem.limits.any or on_path):
        return build(problem, progress), ""
    if smoothing is None:
        return build(replace(problem, limits=Limits()), progress), ""
    planning = build(problem, progress)
    at = getattr(planning.ocp, "at", None)
    if at is None:
        return planning, ""
    eps = smoothing.get("reached")
    eps = smoothing.get("start") if eps is None else eps
    scale = smoothing.get("cost_scale")
    caveat = ""
    if scale is None:
        caveat = (
            "summary.json does not record the limits' cost_scale: the controls and torques "
            f"of this folder are evaluated with the barriers at eps = {eps:g} relative to 1, "
            "which may not be the weight the solve used"
        )
    items = _solved_items(planning.ocp.items, smoothing.get("solved_limits"))
    return replace(planning, ocp=at(eps=eps, cost_scale=scale, items=items)), caveat


def _at_final_time(planning, t_final):
    """``planning`` with its (autonomous) problem on ``[0, t_final]``."""
    ocp = planning.ocp.at()
    ocp.t_final = float(t_final)
    return replace(planning, ocp=ocp)


def _solved_items(items, solved: dict | None):
    """The limited problem's items the plan was solved with, at the bounds it was solved with:
    the record's ``solved_limits`` (``{label: [lower, upper]}``, null for an open side), which
    differ from the asked ones when the move of the limits stopped short; None (the asked ones)
    when not recorded. An item the record does not name was not in the solve (on a path,
    ``s_dot >= 0`` is only added when the plan runs backwards without it), and its barrier must
    not be in the rebuilt control law either."""
    if not isinstance(solved, dict):
        return None
    rebuilt = []
    for item in items:
        if item.label not in solved:
            continue
        lower, upper = solved[item.label]
        rebuilt.append(
            replace(
                item,
                lower=-np.inf if lower is None else float(lower),
                upper=np.inf if upper is None else float(upper),
            )
        )
    return tuple(rebuilt)


def _smoothing(summary: dict) -> dict | None:
    """The limits' smoothing record of the solve, as ``summary.json["limits"]`` has it."""
    limits = summary.get("limits")
    smoothing = limits.get("smoothing") if isinstance(limits, dict) else None
    return dict(smoothing) if isinstance(smoothing, dict) else None
