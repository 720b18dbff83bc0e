"""What every figure is made of: a figure on its own canvas, and panels of curves against time.

Every figure is a :class:`matplotlib.figure.Figure` of our own on an Agg canvas: pyplot and its
global state (current figure, backend, rcParams) are never touched, so drawing works headless,
inside other programs, and leaks no figures between calls.

:func:`draw_panel` is the one way a panel of curves is drawn, for the figures of a run and the
overlays of a comparison alike: curves, axis labels, grid, time limits, legend, log axis when the
curves span many decades.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .layout import MarginLayout
from .ticks import mark_minor_ticks

__all__ = ["DPI", "LINESTYLES", "SIZE", "Curve", "draw_panel", "new_figure", "plain", "save"]

SIZE = (6.4, 4.0)  # inches
DPI = 120
#: line styles that tell curves of one colour apart (index of a joint, of a link)
LINESTYLES = ("-", "--", ":", "-.")
_LOG_SPAN = 1e3  # curves whose positive values span a wider ratio get a log axis


@dataclass(frozen=True)
class Curve:
    """One curve of a panel: ``y`` against ``x`` (time, usually), with its label and style.

    Attributes
    ----------
    x, y : ndarray, shape (m,)
    label : str or None
        The legend entry (``None``: not in the legend).
    style : str
        A matplotlib format string (``"-"``, ``"--"``, ``":"``, ...).
    color : optional
        Any matplotlib colour (default: the axes' colour cycle).
    lw : float
        Line width in points.
    """

    x: np.ndarray
    y: np.ndarray
    label: str | None = None
    style: str = "-"
    color: Any = None
    lw: float = 1.3


def new_figure(
    size: tuple[float, float] = SIZE, nrows: int = 1, ncols: int = 1, sharex: bool = True
) -> tuple[Figure, np.ndarray]:
    """A new figure on its own Agg canvas, laid out by :class:`~flexbvp.plots.layout.MarginLayout`,
    and its axes (2-D array)."""
    figure = Figure(figsize=size, layout=MarginLayout())
    FigureCanvasAgg(figure)
    axes = figure.subplots(nrows, ncols, sharex=sharex, squeeze=False)
    return figure, axes


def plain(text: object) -> str:
    """User text (a run or problem name) shown literally: a ``$`` would start mathtext."""
    return str(text).replace("$", r"\$")


#: zlib's fastest level for PNG files: the same pixels (PNG is lossless), a third of the encoding
#: time of Pillow's default level 6 for files some 6 % larger (benchmarks/bench_figures.py)
_PNG_COMPRESSION = {"compress_level": 1}


def save(figure: Figure, path: Path, dpi: float) -> Path:
    """Write ``figure`` to ``path`` (the format from its suffix) and return the path.

    A PNG is printed by the figure's own Agg canvas at ``dpi``: one draw, which runs the
    layout and renders. ``savefig`` draws a figure with a layout engine twice (a
    draw without rendering for the layout, then the rendering one) for the same pixels.
    """
    if Path(path).suffix.lower() == ".png":
        shown_at = figure.dpi
        figure.set_dpi(dpi)
        try:
            figure.canvas.print_png(path, pil_kwargs=_PNG_COMPRESSION)
        finally:
            figure.set_dpi(shown_at)
    else:
        figure.savefig(path, dpi=dpi)
    return path


def _positive_span(arrays: Sequence[np.ndarray]) -> float:
    if not arrays:
        return 0.0
    values = np.concatenate([np.ravel(a) for a in arrays])
    positive = values[np.isfinite(values) & (values > 0)]
    if positive.size == 0:
        return 0.0
    return float(positive.max() / positive.min())


def draw_panel(
    ax: Axes,
    curves: Sequence[Curve],
    *,
    ylabel: str,
    xlabel: str | None = None,
    title: str | None = None,
    log_if_helpful: bool = False,
    legend_size: float = 8,
    legend_columns: int = 1,
    fontsize: float | None = None,
) -> None:
    """Draw ``curves`` into ``ax``, with labels, grid, limits and legend.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    curves : sequence of Curve
    ylabel : str
    xlabel : str, optional
        Only the bottom panel of a column names the shared time axis.
    title : str, optional
        The panel's own title (the figure's title is the figure's business).
    log_if_helpful : bool
        A log y axis when the curves' positive values span more than three decades (errors from
        1e-12 to 1e-2, say). Zero samples (an exact start on the path) are masked on that axis;
        curves without any positive value keep the linear axis, where log scaling would warn.
        Its minor ticks are drawn as one artist (:func:`flexbvp.plots.ticks.mark_minor_ticks`).
    legend_size : float
        Font size of the legend, drawn only when some curve has a label.
    legend_columns : int
    fontsize : float, optional
        Font size of the axis labels and title, the tick labels one point smaller (default: the
        figure's).

    The x limits are the span of the curves' first and last samples (time runs left to right).
    """
    for curve in curves:
        ax.plot(curve.x, curve.y, curve.style, color=curve.color, lw=curve.lw, label=curve.label)
    if log_if_helpful and _positive_span([curve.y for curve in curves]) > _LOG_SPAN:
        ax.set_yscale("log", nonpositive="mask")
        mark_minor_ticks(ax)  # over more than three decades the minor ticks are unlabelled marks
    ax.set_ylabel(ylabel, fontsize=fontsize)
    if xlabel is not None:
        ax.set_xlabel(xlabel, fontsize=fontsize)
    if title is not None:
        ax.set_title(title, fontsize=fontsize)
    if fontsize is not None:
        ax.tick_params(labelsize=fontsize - 1)
    ax.grid(True, alpha=0.3)
    if curves:
        ax.set_xlim(min(curve.x[0] for curve in curves), max(curve.x[-1] for curve in curves))
    if ax.get_legend_handles_labels()[0]:
        ax.legend(fontsize=legend_size, ncols=legend_columns)
