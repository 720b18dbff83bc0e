"""``animation.gif``: the arm moving along its path, links deflected, tip trace growing."""

from __future__ import annotations

import os
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..model.geometry import joint_positions, link_points
from .arm import (
    OBJECTIVES,
    arm_polyline,
    deflection_magnification,
    prescribed_path,
    scaled_coordinates,
)
from .layout import MarginLayout
from .panels import plain

if TYPE_CHECKING:
    from ..solution import Solution

__all__ = ["animate"]


def animate(
    solution: Solution,
    path: str | os.PathLike[str],
    *,
    frames: int = 80,
    fps: int = 20,
    size: tuple[float, float] | None = None,
    dpi: float = 80,
) -> Path:
    """Write a GIF of the arm moving along its path (links deflected, tip trace growing).

    Parameters
    ----------
    solution : flexbvp.solution.Solution
    path : path-like
        The GIF to write (its folder must exist).
    frames : int
        Number of frames, uniform in time over ``[0, tf]`` (at least 2).
    fps : int
        Frames per second of the GIF (so it lasts ``frames / fps`` seconds).
    size : (float, float), optional
        Figure size in inches (default: fitted to the area the arm sweeps).
    dpi : float

    Returns
    -------
    Path

    Raises
    ------
    ValueError
        If ``frames < 2`` or ``fps <= 0``.
    """
    from PIL import Image

    if frames < 2:
        raise ValueError(f"frames must be at least 2, got {frames}")
    if fps <= 0:
        raise ValueError(f"fps must be > 0, got {fps}")
    path = Path(path)
    arm = solution.arm
    factor = deflection_magnification(solution)
    times = np.linspace(0.0, solution.t_final, frames)
    snap = solution.evaluate(times)
    points = link_points(arm, scaled_coordinates(snap, factor))
    joints = joint_positions(arm, scaled_coordinates(snap, factor))
    tips = joints[-1]  # (2, frames)
    rigid = snap["tip_rigid"]
    prescribed, label = prescribed_path(solution, solution.samples)

    xs = np.concatenate([p[0].ravel() for p in points] + [prescribed[0], [0.0]])
    ys = np.concatenate([p[1].ravel() for p in points] + [prescribed[1], [0.0]])
    pad = 0.05 * max(np.ptp(xs), np.ptp(ys), 1e-9)
    if size is None:
        # fit the figure to the swept area, so that an equal-aspect axes fills it
        aspect = (np.ptp(ys) + 2 * pad) / (np.ptp(xs) + 2 * pad)
        height = 4.8
        size = (float(np.clip((height - 1.5) / aspect + 0.9, 4.4, 6.4)), height)
    figure = Figure(figsize=size, dpi=dpi, layout=MarginLayout())
    canvas = FigureCanvasAgg(figure)
    ax = figure.subplots()
    # fixed limits that hold every frame
    ax.set_xlim(xs.min() - pad, xs.max() + pad)
    ax.set_ylim(ys.min() - pad, ys.max() + pad)
    ax.set_aspect("equal", adjustable="box")
    ax.plot(prescribed[0], prescribed[1], color="tab:red", lw=3.5, alpha=0.3, label=label)
    ax.plot([0.0], [0.0], "k^", ms=7)
    (rigid_trace,) = ax.plot([], [], ":", color="k", lw=1.0, label="rigid tip", animated=True)
    magnified = f", deflection ×{factor:g}" if factor != 1 else ""
    (tip_trace,) = ax.plot(
        [], [], "-", color="tab:blue", lw=1.0, label=f"elastic tip{magnified}", animated=True
    )
    (arm_line,) = ax.plot([], [], "-", color="0.15", lw=2.2, solid_capstyle="round", animated=True)
    (joint_dots,) = ax.plot([], [], "o", color="0.15", ms=4, animated=True)
    clock = ax.text(0.02, 0.97, "", transform=ax.transAxes, va="top", fontsize=9, animated=True)
    ax.set_xlabel("x (m)")
    ax.set_ylabel("y (m)")
    ax.grid(True, alpha=0.3)
    figure.legend(fontsize=7, loc="outside lower center", ncols=2)
    figure.suptitle(
        f"{plain(solution.problem.name)}\n{OBJECTIVES.get(solution.problem.objective.kind, '')}",
        fontsize=9,
    )

    # Blitting: draw the static part (axes, legend, path) once, then only the moving artists per
    # frame; a full redraw per frame (what PillowWriter does) is far slower.
    canvas.draw()
    figure.set_layout_engine("none")  # the layout is fixed now; frames must not move the axes
    background = canvas.copy_from_bbox(figure.bbox)
    images = []
    for k in range(frames):
        canvas.restore_region(background)
        arm_line.set_data(*arm_polyline(points, k))
        joint_dots.set_data(joints[:-1, 0, k], joints[:-1, 1, k])
        tip_trace.set_data(tips[0, : k + 1], tips[1, : k + 1])
        rigid_trace.set_data(rigid[0, : k + 1], rigid[1, : k + 1])
        clock.set_text(f"t = {times[k]:.2f} s")
        for artist in (rigid_trace, tip_trace, arm_line, joint_dots, clock):
            ax.draw_artist(artist)
        canvas.blit(figure.bbox)
        rgba = np.asarray(canvas.buffer_rgba())
        images.append(Image.fromarray(rgba[..., :3].copy()).quantize(colors=128))
    images[0].save(
        path,
        format="GIF",
        save_all=True,
        append_images=images[1:],
        duration=round(1000 / fps),
        loop=0,
    )
    return path
