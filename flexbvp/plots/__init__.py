"""The figures of a run and of a comparison (docs/outputs.md, ``figures/``).

Every figure is a :class:`matplotlib.figure.Figure` of our own on an Agg canvas: pyplot and its
global state are never touched, so drawing works headless and inside other programs.

- :func:`render_figures` writes the six figures of one run (:data:`FIGURES`, the paper's
  Figs. 2–6 among them) and, when asked, ``animation.gif`` (:func:`animate`);
  :func:`draw_figure` returns one of them unsaved.
- :func:`compare_figures` overlays several runs, one line per run (:data:`COMPARE_FIGURES`);
  :func:`draw_overlay` returns one of them unsaved.

The package's modules: :mod:`~flexbvp.plots.run` (figures of one run),
:mod:`~flexbvp.plots.animation`, :mod:`~flexbvp.plots.comparison` (overlays),
:mod:`~flexbvp.plots.arm` (the arm as its drawings show it), :mod:`~flexbvp.plots.panels`
(figures, and the one helper that draws a panel of curves) and :mod:`~flexbvp.plots.layout`
(where a figure's panels go).
"""

from .animation import animate
from .arm import deflection_magnification
from .comparison import COMPARE_FIGURES, compare_figures, draw_overlay
from .panels import DPI, SIZE
from .run import FIGURES, draw_figure, render_figures

__all__ = [
    "COMPARE_FIGURES",
    "DPI",
    "FIGURES",
    "SIZE",
    "animate",
    "compare_figures",
    "deflection_magnification",
    "draw_figure",
    "draw_overlay",
    "render_figures",
]
