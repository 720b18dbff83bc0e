"""The six figures of one run (the paper's Figs. 2–6 and what they leave out), docs/outputs.md.

- ``tracking_error.png`` — distance of the tip from the prescribed path (Figs. 2 and 5)
- ``tip_deflection.png`` — elastic tip deflection, and each flexible link's own (Figs. 3 and 6)
- ``configurations.png`` — stick figures along the path, links in their deflected shape (Fig. 4)
- ``joints.png`` — joint angles and velocities
- ``control_torques.png`` — the control u (redundant joint accelerations) and the joint torques

With ``limits:`` in the problem, the figures of the limited quantities (torques, controls, joint
angles and rates, link tip deflections) draw each bound dashed and shade its active arcs
(:mod:`flexbvp.plots.limits`).
- ``costates.png`` — the costates lambda, one panel per block of the state
- ``residual_vibration.png`` — the tip deflection during the motion and after it, the joints braked
  at their final angles (``output.residual_periods`` periods of the slowest mode)
"""

from __future__ import annotations

import functools
import math
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib import colormaps
from matplotlib.cm import ScalarMappable
from matplotlib.colors import LinearSegmentedColormap, Normalize
from matplotlib.figure import Figure
from matplotlib.lines import Line2D

from ..model.geometry import joint_positions, link_points
from .animation import animate as write_animation
from .arm import (
    arm_polyline,
    deflection_magnification,
    link_tip_deflections,
    prescribed_path,
    scaled_coordinates,
    set_run_title,
)
from .limits import draw_limits, limits_of
from .panels import DPI, LINESTYLES, SIZE, Curve, draw_panel, new_figure, save

if TYPE_CHECKING:
    from ..solution import Solution

__all__ = ["FIGURES", "draw_figure", "render_figures", "residual_overlay"]

#: the figures :func:`render_figures` draws, in order (file stem -> what it shows)
FIGURES = {
    "tracking_error": "distance of the tip from the prescribed path",
    "tip_deflection": "elastic deflection of the tip and of each flexible link's end",
    "configurations": "stick figures along the path, flexible links in their deflected shape",
    "joints": "joint angles and joint velocities",
    "control_torques": "control u (redundant joint accelerations) and joint torques",
    "costates": "costates lambda",
    "residual_vibration": "tip deflection during the motion and after tf with the joints braked",
}
# units of the cost J = int F dt, for the costate axes (lambda = dJ/dx)
_COST_UNITS = {"deflection": "m²·s", "joint_velocity": "rad²/s"}
_SNAPSHOTS = 12
_TIME = "t (s)"


def _tracking_error(solution: Solution, size: tuple[float, float]) -> Figure:
    s = solution.samples
    task = solution.problem.task
    rows = [{"x": 0, "y": 1}[c] for c in task.coordinates]
    X = solution.prescribed_tip(s)
    points = (("rigid", "-"), ("elastic", "--"))
    if solution.arm.num_elastic == 0:
        points = ((task.tip_point, "-"),)  # both tips are one point
    curves = []
    for point, style in points:
        constrained = " (constrained by the task)" if point == task.tip_point else ""
        error = np.linalg.norm(s[f"tip_{point}"][rows] - X, axis=0)
        curves.append(Curve(s["t"], error, f"{point} tip{constrained}", style, lw=1.4))
    figure, axes = new_figure(size)
    draw_panel(
        axes[0, 0],
        curves,
        ylabel=rf"$|X_e - X|$ over {', '.join(task.coordinates)} (m)",
        xlabel=_TIME,
        log_if_helpful=True,
    )
    set_run_title(figure, "Tracking error", solution)
    return figure


def _tip_deflection(solution: Solution, size: tuple[float, float]) -> Figure:
    s = solution.samples
    links = link_tip_deflections(solution, s)
    curves = [Curve(s["t"], s["tip_deflection"], "arm tip |elastic − rigid|", color="k", lw=1.6)]
    for (index, _, w), style in zip(links, LINESTYLES[1:] * len(links), strict=False):
        label = rf"link {index} end $w_{index}(L_{index})$ (link frame)"
        curves.append(Curve(s["t"], w, label, style, lw=1.2))
    figure, axes = new_figure(size)
    ax = axes[0, 0]
    draw_panel(ax, curves, ylabel="deflection (m)", xlabel=_TIME)
    # the curve of link item k (the k-th flexible link) is the panel's line k (0 is the arm tip)
    bounded = limits_of(solution, "tip_deflection")
    draw_limits(ax, bounded, [entry.item for entry in bounded])
    ax.axhline(0.0, color="0.6", lw=0.6)
    if len(links) == 1:
        # the paper states deflections as a share of the flexible link's length
        index, length, _ = links[0]
        secondary = ax.secondary_yaxis(
            "right", functions=(lambda y, L=length: 100 * y / L, lambda p, L=length: p * L / 100)
        )
        secondary.set_ylabel(f"% of link {index} length ({length:g} m)")
    if not links:
        ax.text(
            0.5,
            0.5,
            "no flexible links",
            transform=ax.transAxes,
            ha="center",
            va="center",
            color="0.4",
        )
    set_run_title(figure, "Elastic tip deflection", solution)
    return figure


def _residual_curves(solution: Solution, label: str = "", style: str = "-", color=None):
    """The tip deflection during the motion (thin) and after tf with the joints braked."""
    s = solution.samples
    residual = solution.residual
    prefix = f"{label}: " if label else ""
    curves = [
        Curve(s["t"], s["tip_deflection"], f"{prefix}during the motion", style, color=color, lw=1.0)
    ]
    if residual is not None and residual.t.size:
        periods = residual.t[-1] / residual.period
        window = f"{periods:.3g} periods of {residual.period:.3g} s"
        after = f"{prefix}after tf, joints braked ({window})"
        curves.append(
            Curve(
                solution.t_final + residual.t,
                residual.tip_deflection,
                after,
                style,
                color=color,
                lw=1.6,
            )
        )
    return curves


def _residual_vibration(solution: Solution, size: tuple[float, float]) -> Figure:
    residual = solution.residual
    figure, axes = new_figure(size)
    ax = axes[0, 0]
    curves = _residual_curves(solution)
    curves[0] = Curve(curves[0].x, curves[0].y, curves[0].label, color="k", lw=1.4)
    draw_panel(
        ax,
        curves,
        ylabel="tip deflection |elastic − rigid| (m)",
        xlabel=_TIME,
        log_if_helpful=True,
    )
    ax.axvline(solution.t_final, color="0.6", lw=0.8, ls=":")
    if residual is None or not residual.t.size:
        why = "no flexible links" if not solution.arm.num_elastic else "no window asked"
        ax.text(0.5, 0.5, why, transform=ax.transAxes, ha="center", va="center", color="0.4")
    set_run_title(figure, "Residual vibration", solution)
    return figure


def residual_overlay(
    solutions: Sequence[Solution], labels: Sequence[str], *, size: tuple[float, float] = SIZE
) -> Figure:
    """The residual vibration of several runs of one task on one log axis (e.g. the free end
    against the motion brought to rest)."""
    figure, axes = new_figure(size)
    ax = axes[0, 0]
    curves = []
    for k, (solution, label) in enumerate(zip(solutions, labels, strict=True)):
        curves += _residual_curves(solution, label, LINESTYLES[k % len(LINESTYLES)], f"C{k}")
    draw_panel(
        ax, curves, ylabel="tip deflection |elastic − rigid| (m)", xlabel=_TIME, log_if_helpful=True
    )
    ax.axvline(solutions[0].t_final, color="0.6", lw=0.8, ls=":")
    figure.suptitle("Residual vibration after tf, joints braked")
    return figure


def _time_colours(fractions: np.ndarray) -> np.ndarray:
    return colormaps["viridis"](0.9 * np.asarray(fractions))


def _colourbar(figure: Figure, ax, t_final: float) -> None:
    # the same 0..0.9 stretch of viridis as the snapshots, so the bar reads their times
    cmap = LinearSegmentedColormap.from_list(
        "snapshots", colormaps["viridis"](np.linspace(0, 0.9, 256))
    )
    mappable = ScalarMappable(norm=Normalize(0.0, t_final), cmap=cmap)
    figure.colorbar(mappable, ax=ax, label=_TIME, shrink=0.85)


def _configurations(solution: Solution, size: tuple[float, float]) -> Figure:
    s = solution.samples
    arm = solution.arm
    times = np.linspace(0.0, solution.t_final, _SNAPSHOTS)
    snap = solution.evaluate(times)
    factor = deflection_magnification(solution)
    points = link_points(arm, scaled_coordinates(snap, factor))
    joints = joint_positions(arm, scaled_coordinates(snap, factor))  # (n + 1, 2, k)
    figure, axes = new_figure(size)
    ax = axes[0, 0]
    colours = _time_colours(times / solution.t_final)
    for k in range(times.size):
        x, y = arm_polyline(points, k)
        ax.plot(x, y, color=colours[k], lw=1.5, solid_capstyle="round")
        ax.plot(joints[:-1, 0, k], joints[:-1, 1, k], "o", color=colours[k], ms=3)
    path, label = prescribed_path(solution, s)
    ax.plot(path[0], path[1], color="tab:red", lw=3.5, alpha=0.3, label=label)
    ax.plot(s["tip_rigid"][0], s["tip_rigid"][1], ":", color="k", lw=1.0, label="rigid tip")
    elastic_tip = joint_positions(arm, scaled_coordinates(s, factor))[-1]
    magnified = f", deflection ×{factor:g}" if factor != 1 else ""
    ax.plot(
        elastic_tip[0],
        elastic_tip[1],
        "-",
        color="tab:blue",
        lw=0.9,
        label=f"elastic tip{magnified}",
    )
    ax.plot([0.0], [0.0], "k^", ms=7, label="base")
    handles, labels = ax.get_legend_handles_labels()
    note = f"links drawn with deflection ×{factor:g}" if factor != 1 else "links drawn to scale"
    handles.append(Line2D([], [], color=colours[-1], lw=1.5))
    labels.append(f"arm at {times.size} instants ({note})")
    # outside the axes: inside, it hides links at one instant or another
    figure.legend(handles, labels, fontsize=7, loc="outside lower center", ncols=2)
    ax.set_aspect("equal", adjustable="datalim")
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    _colourbar(figure, ax, solution.t_final)
    set_run_title(figure, "Configurations along the path", solution)
    return figure


def _joints(solution: Solution, size: tuple[float, float]) -> Figure:
    s = solution.samples
    t, n = s["t"], s["theta"].shape[0]
    figure, axes = new_figure(size, nrows=2)
    angles = [Curve(t, angle, rf"$\theta_{i}$") for i, angle in enumerate(s["theta"], start=1)]
    rates = [Curve(t, rate, rf"$\dot\theta_{i}$") for i, rate in enumerate(s["theta_dot"], start=1)]
    draw_panel(axes[0, 0], angles, ylabel="joint angle (rad)", legend_columns=min(4, n))
    draw_panel(
        axes[1, 0], rates, ylabel="joint velocity (rad/s)", xlabel=_TIME, legend_columns=min(4, n)
    )
    for ax, kind in ((axes[0, 0], "joint_angle"), (axes[1, 0], "joint_velocity")):
        bounded = limits_of(solution, kind)  # item j bounds joint j, the panel's curve j - 1
        draw_limits(ax, bounded, [entry.item - 1 for entry in bounded], legend_columns=min(4, n))
    set_run_title(figure, "Joint angles and velocities", solution)
    return figure


def _control_torques(solution: Solution, size: tuple[float, float]) -> Figure:
    s = solution.samples
    t = s["t"]
    redundant = solution.problem.task.redundant_joints
    controls = []
    for k, u in enumerate(s["u"]):
        if k == len(redundant):  # on a tip path in s: the timing law's s_ddot
            controls.append(Curve(t, u, r"$\ddot s$ (1/s²)"))
            continue
        joint = redundant[k]
        controls.append(Curve(t, u, rf"$u_{k + 1} = \ddot\theta_{joint}$"))
    torques = [Curve(t, tau, rf"$\tau_{i}$") for i, tau in enumerate(s["tau"], start=1)]
    figure, axes = new_figure(size, nrows=2)
    draw_panel(axes[0, 0], controls, ylabel="control u (rad/s²)", legend_columns=4)
    draw_panel(axes[1, 0], torques, ylabel="joint torque (N·m)", xlabel=_TIME, legend_columns=4)
    for ax, kind in ((axes[0, 0], "acceleration"), (axes[1, 0], "torque")):
        bounded = limits_of(solution, kind)  # item k is the panel's curve k - 1
        draw_limits(ax, bounded, [entry.item - 1 for entry in bounded], legend_columns=4)
    set_run_title(figure, "Control and joint torques", solution)
    return figure


def _costates(solution: Solution, size: tuple[float, float]) -> Figure:
    s = solution.samples
    lam = solution.layout.state_parts(s["lambda"])
    unit = _COST_UNITS.get(solution.problem.objective.kind, "cost unit")
    blocks = [
        (r"\theta", "[J]/rad", lam["theta"]),
        (r"\dot\theta", "[J]·s/rad", lam["theta_dot"]),
        (r"\Phi", "[J]/m", lam["phi"]),
        (r"\dot\Phi", "[J]·s/m", lam["phi_dot"]),
    ]
    blocks = [b for b in blocks if b[2].shape[0] > 0]
    ncols = 2 if len(blocks) > 2 else 1
    nrows = math.ceil(len(blocks) / ncols)
    figure, axes = new_figure(size, nrows=nrows, ncols=ncols)
    bottom = {id(ax) for ax in axes[-1, :]}
    for ax, (symbol, units, values) in zip(axes.flat, blocks, strict=False):
        curves = [
            Curve(s["t"], row, rf"$\lambda_{{{symbol},{k}}}$", lw=1.2)
            for k, row in enumerate(values, start=1)
        ]
        draw_panel(
            ax,
            curves,
            ylabel=rf"$\lambda_{{{symbol}}}$ ({units})",
            xlabel=_TIME if id(ax) in bottom else None,
            title=rf"costates of ${symbol}$",
            legend_size=6,
            legend_columns=2,
            fontsize=8,
        )
    for ax in list(axes.flat)[len(blocks) :]:
        ax.set_visible(False)
    what = f"Costates λ = ∂J/∂x ([J] = {unit})"
    if solution.control_nodes is not None:  # a direct plan (flexbvp.direct_plan): not its law's
        what += "\n(the direct method's estimates, for information)"
    set_run_title(figure, what, solution)
    return figure


_BUILDERS: dict[str, Callable[..., Figure]] = {
    "tracking_error": _tracking_error,
    "tip_deflection": _tip_deflection,
    "configurations": _configurations,
    "joints": _joints,
    "control_torques": _control_torques,
    "costates": _costates,
    "residual_vibration": _residual_vibration,
}


def _check_names(chosen: Sequence[str]) -> None:
    unknown = [name for name in chosen if name not in _BUILDERS]
    if unknown:
        raise ValueError(
            f"unknown figure(s) {', '.join(unknown)}; expected some of {', '.join(FIGURES)}"
        )


def draw_figure(solution: Solution, name: str, *, size: tuple[float, float] = SIZE) -> Figure:
    """One figure of a run, not saved: a :class:`~matplotlib.figure.Figure` on its own canvas.

    Parameters
    ----------
    solution : flexbvp.solution.Solution
    name : str
        One of :data:`FIGURES`.
    size : (float, float)
        Figure size in inches.

    Raises
    ------
    ValueError
        If ``name`` is not one of :data:`FIGURES`.
    """
    _check_names([name])
    return _BUILDERS[name](solution, size)


#: Relative drawing times of the figures (problem 1: benchmarks/results/figures_each.md), to
#: share them between two processes in halves of about equal time.
_WEIGHTS = {
    "tracking_error": 1.0,
    "tip_deflection": 0.9,
    "configurations": 1.2,
    "joints": 1.0,
    "control_torques": 0.9,
    "costates": 2.3,
    "residual_vibration": 1.0,
}


def _halves(chosen: Sequence[str]) -> tuple[list[str], list[str]]:
    """``chosen`` in two lists of about equal drawing time: the heaviest first, each to the
    lighter list (ties to the first, drawn here)."""
    here: list[str] = []
    there: list[str] = []
    loads = [0.0, 0.0]
    for name in sorted(chosen, key=lambda name: -_WEIGHTS.get(name, 1.0)):
        side = 0 if loads[0] <= loads[1] else 1
        (here, there)[side].append(name)
        loads[side] += _WEIGHTS.get(name, 1.0)
    return here, there


def _build_mathtext_parser() -> None:
    """Have matplotlib build its parser of formulas (``$...$``) now, before a fork.

    It is built on the first formula of a process and kept for the next; built before the fork,
    it serves both processes, where the forked one would otherwise build it again.
    """
    from matplotlib.mathtext import MathTextParser

    MathTextParser("agg").parse("$x$", dpi=72)


def render_figures(
    solution: Solution,
    folder: str | os.PathLike[str],
    *,
    animate: bool = False,
    names: Sequence[str] | None = None,
    size: tuple[float, float] = SIZE,
    dpi: float = DPI,
    fmt: str = "png",
    parallel: bool = True,
) -> list[Path]:
    """Draw the figures of a run into ``folder`` (created if needed).

    Parameters
    ----------
    solution : flexbvp.solution.Solution
    folder : path-like
    animate : bool
        Also write ``animation.gif`` (see :func:`flexbvp.plots.animate`).
    names : sequence of str, optional
        Which of :data:`FIGURES` to draw (default all, in that order).
    size : (float, float)
        Figure size in inches.
    dpi : float
    fmt : str
        The files' format and suffix (``png``, ``svg``, ``pdf``).
    parallel : bool
        Draw about half of the figures in a forked process meanwhile, where that is safe
        (:func:`flexbvp.search.background.can_fork`: Linux, a second core, no other thread);
        False, or where it is not safe: all in turn. The files are the same. An error in the
        forked process is raised here; if that process dies, its figures are drawn here.

    Returns
    -------
    list of Path
        The files written, in order.

    Raises
    ------
    ValueError
        If a name is not one of :data:`FIGURES` (before anything is drawn).
    """
    from ..search.background import Background, can_fork

    chosen = list(FIGURES) if names is None else list(names)
    _check_names(chosen)
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)

    def draw(names: Sequence[str]) -> dict[str, Path]:
        return {
            name: save(_BUILDERS[name](solution, size), folder / f"{name}.{fmt}", dpi)
            for name in names
        }

    here, there = _halves(chosen)
    if parallel and there and can_fork():
        _build_mathtext_parser()
    other = None
    try:
        # matplotlib is loaded by now: a forked process starts drawing at once
        other = Background(functools.partial(draw, there), fork=parallel and bool(there))
        if other.forked:
            drawn = draw(here)
            drawn.update(other.result())
        else:
            drawn = draw(chosen)
    finally:
        if other is not None:  # nothing once its result is in; an error or a stop here ends it
            other.cancel()
    written = [drawn[name] for name in chosen]
    if animate:
        written.append(write_animation(solution, folder / "animation.gif"))
    return written
