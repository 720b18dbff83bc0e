"""The problem's limits on a panel of curves: each bound a dashed line in its curve's colour,
each active arc shaded and each touch a dotted vertical line (docs/outputs.md, ``figures/``).

What is active, and where, is :func:`flexbvp.limits.activity.limit_activity`'s finding, the
same as ``summary.json["limits"]`` and ``report.md`` list. An arc is shaded between its
junctions at the bound (``start_at_bound``, ``end_at_bound``: where the value reaches its
bound), the estimate of the junction times, not between the times where its margin is the
active tolerance, which lie outside them by that tolerance over the value's rate. The artists
carry a ``gid`` (``limit:<kind>:<item>:<side>``, ``active:...``, ``touch:...``) so that a
drawing can be read back by what it shows.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
from matplotlib.axes import Axes
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from ..limits.activity import LimitActivity, limit_activity

__all__ = ["draw_limits", "limits_of"]

_SHADE_ALPHA = 0.15
_ROOM = 0.25  # y margin of a panel with limits, in parts of its data range
# long dashes: the figures draw some curves with matplotlib's short "--" (a second link's end)
_DASHES = (0, (8, 3))


def limits_of(solution, kind: str) -> list[LimitActivity]:
    """The activity of every bounded item of ``kind`` of the solution's problem."""
    if not solution.problem.limits.any:
        return []
    return [entry for entry in limit_activity(solution) if entry.kind == kind]


def draw_limits(
    ax: Axes,
    entries: Sequence[LimitActivity],
    curves: Sequence[int],
    *,
    legend_size: float = 8,
    legend_columns: int = 1,
) -> None:
    """Draw ``entries`` into ``ax``, which :func:`flexbvp.plots.panels.draw_panel` has drawn.

    Parameters
    ----------
    ax : matplotlib.axes.Axes
    entries : sequence of LimitActivity
    curves : sequence of int
        For each entry, the index (in ``ax.lines``, the panel's curves in order) of the curve
        it bounds: the bound is drawn in that curve's colour.
    legend_size, legend_columns
        The panel's legend, drawn again with one entry for the bounds and one for the arcs.
    """
    if not entries:
        return
    lines = list(ax.lines)
    for entry, curve in zip(entries, curves, strict=True):
        colour = lines[curve].get_color()
        tag = f"{entry.kind}:{entry.item}"
        for side, value in (("lower", entry.lo), ("upper", entry.hi)):
            if np.isfinite(value):
                ax.axhline(value, color=colour, ls=_DASHES, lw=1.0, gid=f"limit:{tag}:{side}")
        for interval in entry.intervals:
            gid = f"{'touch' if interval.touch else 'active'}:{tag}:{interval.side}"
            if interval.touch:
                ax.axvline(interval.time, color=colour, ls=":", lw=0.9, gid=gid)
            else:
                ax.axvspan(interval.start_at_bound, interval.end_at_bound, color=colour,
                           alpha=_SHADE_ALPHA, lw=0, gid=gid)  # fmt: skip
    # room above and below the bounds, so that the legend can sit clear of them
    ax.set_ymargin(_ROOM)
    ax.autoscale_view(scalex=False)
    handles, labels = ax.get_legend_handles_labels()
    handles.append(Line2D([], [], color="0.3", ls=_DASHES, lw=1.0))
    labels.append("limit")
    intervals = [interval for entry in entries for interval in entry.intervals]
    if any(not interval.touch for interval in intervals):
        handles.append(Patch(color="0.3", alpha=_SHADE_ALPHA))
        labels.append("active (junctions at the bound)")
    if any(interval.touch for interval in intervals):
        handles.append(Line2D([], [], color="0.3", ls=":", lw=0.9))
        labels.append("touch")
    ax.legend(handles, labels, fontsize=legend_size, ncols=legend_columns)
