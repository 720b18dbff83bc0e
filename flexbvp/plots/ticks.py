"""The minor tick marks of a log axis drawn as one artist instead of one tick each.

A log y axis over six decades has some fifty minor ticks. Matplotlib makes each one a
:class:`~matplotlib.axis.Tick` (a tick line at either end, a grid line and two labels), and
every drawing and every measurement of the layout updates and measures them all, though all
that shows of a minor tick there is its short mark. :func:`mark_minor_ticks` draws those marks
as the markers of a single :class:`~matplotlib.lines.Line2D` — the marker, size, width and
colour a tick would have, at the positions the axis's own minor locator gives for the limits
at drawing time — and leaves the axis without minor ticks: the same pixels
(tests/test_plots_ticks.py) for a fraction of the work (benchmarks/results/figures.md).
"""

from __future__ import annotations

import matplotlib as mpl
import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import TICKLEFT, TICKRIGHT, Line2D
from matplotlib.ticker import Locator, NullLocator

__all__ = ["MinorTickMarks", "mark_minor_ticks"]

#: the marker of a y tick at the left end of the axis, by tick direction (as matplotlib's)
_LEFT_MARKERS = {"out": TICKLEFT, "in": TICKRIGHT, "inout": "_"}


class MinorTickMarks(Line2D):
    """The minor tick marks at the left of a y axis: markers at the locator's positions.

    The positions are asked of ``locator`` at every drawing, within the view's limits then,
    as the axis would place its ticks.
    """

    def __init__(self, ax: Axes, locator: Locator) -> None:
        rc = mpl.rcParams
        super().__init__(
            [],
            [],
            linestyle="None",
            marker=_LEFT_MARKERS[rc["ytick.direction"]],
            markersize=rc["ytick.minor.size"],
            markeredgewidth=rc["ytick.minor.width"],
            color=rc["ytick.color"],
            transform=ax.get_yaxis_transform(which="tick1"),
            clip_on=False,
            zorder=ax.yaxis.get_zorder(),
        )
        # as an axis's tight box counts its tick labels and not its marks, which they enclose
        self.set_in_layout(False)
        self._locator = locator
        self._yaxis = ax.yaxis

    def positions(self) -> np.ndarray:
        """The minor tick positions within the axis's view now."""
        values = np.asarray(self._locator(), dtype=float)
        values = values[values > 0]
        low, high = (np.log10(v) for v in sorted(self._yaxis.get_view_interval()))
        exponents = np.log10(values)
        # the axis's own tolerance at the ends (a relative 1e-10): a tick on a limit is drawn
        slack = 1e-10 * (high - low)
        return values[(exponents >= low - slack) & (exponents <= high + slack)]

    def draw(self, renderer) -> None:
        if self._yaxis.get_scale() != "log":  # set linear since: its ticks are the axis's own
            return
        marks = self.positions()
        self.set_data(np.zeros(marks.size), marks)
        super().draw(renderer)


def mark_minor_ticks(ax: Axes) -> MinorTickMarks | None:
    """Draw the minor ticks of ``ax``'s log y axis as one :class:`MinorTickMarks` artist.

    For an axis whose view spans more than a decade: there matplotlib labels no minor tick
    (over less, it labels some), so all a minor tick shows is its mark. Does nothing (returns
    ``None``) unless the y axis is logarithmic and the minor ticks are marks at its left end
    only, as matplotlib's defaults have them (no minor grid is drawn by the figures here).
    """
    rc = mpl.rcParams
    yaxis = ax.yaxis
    if (
        ax.get_yscale() != "log"
        or not (rc["ytick.left"] and rc["ytick.minor.left"])
        or rc["ytick.right"]
        and rc["ytick.minor.right"]
    ):
        return None
    locator = yaxis.get_minor_locator()
    if isinstance(locator, NullLocator):
        return None
    marks = MinorTickMarks(ax, locator)
    yaxis.set_minor_locator(NullLocator())
    locator.set_axis(yaxis)  # the axis no longer owns it, but it still reads the axis's view
    ax.add_artist(marks)
    return marks
