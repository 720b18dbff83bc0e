"""Where the panels of a figure go: fixed margins, checked against the room the text needs.

Every figure of :mod:`flexbvp.plots` is a grid of panels (``Figure.subplots``) with, around it,
the things that need room: tick labels and axis labels, panel titles, a second y axis or a
colour bar on the right of a panel, the figure's title above and a figure legend below.
:class:`MarginLayout` starts from margins where such figures typically end up, measures once how
far each of those reaches beyond its grid cell (in inches, which do not depend on where the cell
is), and keeps the margins if everything fits with little room to spare; otherwise it places the
grid from the measurement, so that everything fits inside the canvas and runs into no
neighbouring panel, and measures again only if that changed the ticks of some axis.

Matplotlib's constrained layout solves for the placement twice per drawing, and every placement
that moves a panel makes the drawing set up its ticks and labels again; kept margins cost one
measurement, which the drawing reuses (benchmarks/bench_figures.py).
"""

from __future__ import annotations

from dataclasses import astuple, dataclass

from matplotlib.figure import Figure
from matplotlib.gridspec import GridSpec
from matplotlib.layout_engine import LayoutEngine
from matplotlib.transforms import Bbox

__all__ = ["MarginLayout"]

_PAD = 0.05  # inches between the outermost text and the canvas's edge, and between neighbours
_SPARE = 0.2  # inches of spare room a kept margin may have beyond what its text needs
_PASSES = 3  # measurements at most: the ticks settle after one or two


@dataclass(frozen=True)
class _Margins:
    """The room around and between the panels of a grid, in inches."""

    left: float
    right: float
    bottom: float
    top: float
    column_gap: float
    row_gap: float

    def holds(self, needed: _Margins, spare: float) -> bool:
        """Whether these margins fit ``needed`` with at most ``spare`` inches left over."""
        return all(
            want <= have <= want + spare
            for have, want in zip(astuple(self), astuple(needed), strict=True)
        )


#: where the panels of the figures of this package typically end up, by the grid's number of
#: columns (one: a panel or a column of panels over a shared time axis; two: the costates,
#: titled panels with a y label on each): the first measurement is made there
_TYPICAL = {
    1: _Margins(left=0.75, right=0.22, bottom=0.5, top=0.46, column_gap=0.0, row_gap=0.15),
    2: _Margins(left=0.72, right=0.2, bottom=0.45, top=0.68, column_gap=0.85, row_gap=0.35),
}


@dataclass
class _Overhang:
    """How far (inches) a cell's panels and their labels reach beyond the cell on each side."""

    left: float = 0.0
    right: float = 0.0
    bottom: float = 0.0
    top: float = 0.0

    def widen(self, other: _Overhang) -> None:
        self.left = max(self.left, other.left)
        self.right = max(self.right, other.right)
        self.bottom = max(self.bottom, other.bottom)
        self.top = max(self.top, other.top)


class MarginLayout(LayoutEngine):
    """A layout engine: fixed margins, or margins from the measured room the text needs.

    Parameters
    ----------
    pad : float
        Inches between the outermost text and the canvas's edge, and between neighbours.

    It runs where matplotlib runs a layout engine: at every drawing of the figure. A colour bar
    made with ``figure.colorbar(..., ax=ax)`` takes its room from the panel's cell, as with
    matplotlib's tight layout.
    """

    _adjust_compatible = True
    _colorbar_gridspec = True

    def __init__(self, *, pad: float = _PAD, **kwargs):
        super().__init__(**kwargs)
        self.pad = pad
        self._placed = False

    def execute(self, fig: Figure) -> None:
        grid = _grid_of(fig)
        if grid is None:
            return
        if not self._placed:
            typical = _TYPICAL.get(grid.get_geometry()[1], _TYPICAL[2])
            fig.subplots_adjust(**_grid_params(fig, grid, typical))
            self._placed = True
        renderer = fig._get_renderer()
        for _ in range(_PASSES):
            measured_with = _ticks(fig)
            needed = _needed(fig, grid, renderer, self.pad)
            if needed is None or _current(fig, grid).holds(needed, _SPARE):
                return
            fig.subplots_adjust(**_grid_params(fig, grid, needed))
            if _ticks(fig) == measured_with:
                return


def _grid_of(fig: Figure) -> GridSpec | None:
    """The top-level grid of the figure's panels (``None`` without one)."""
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if spec is not None:
            return spec.get_topmost_subplotspec().get_gridspec()
    return None


def _cell_overhangs(fig: Figure, grid: GridSpec, renderer) -> dict[tuple[int, int], _Overhang]:
    """``{(row, column): overhang}`` of the grid's cells that hold a visible panel.

    A panel spanning several cells counts at its first row and column on the top and left and
    at its last on the bottom and right.
    """
    dpi = fig.dpi
    cells: dict[tuple[int, int], _Overhang] = {}
    for ax in fig.axes:
        spec = ax.get_subplotspec()
        if spec is None or not ax.get_visible():
            continue
        top_spec = spec.get_topmost_subplotspec()
        if top_spec.get_gridspec() is not grid:
            continue
        cell = top_spec.get_position(fig).transformed(fig.transFigure)
        reach = ax.get_tightbbox(renderer, for_layout_only=True)
        if reach is None:
            continue
        reach = Bbox.union([reach, cell])
        rows, columns = top_spec.rowspan, top_spec.colspan
        first = cells.setdefault((rows.start, columns.start), _Overhang())
        last = cells.setdefault((rows.stop - 1, columns.stop - 1), _Overhang())
        first.widen(_Overhang(left=(cell.x0 - reach.x0) / dpi, top=(reach.y1 - cell.y1) / dpi))
        last.widen(_Overhang(right=(reach.x1 - cell.x1) / dpi, bottom=(cell.y0 - reach.y0) / dpi))
    return cells


def _title_room(fig: Figure, renderer, pad: float) -> float:
    """Inches above the grid taken by the figure's title, moved to just below the top edge."""
    title = fig._suptitle
    if title is None or not title.get_visible() or not title.get_text():
        return 0.0
    height = fig.get_figheight()
    title.set_y(1.0 - pad / height)  # its top (va="top", the default) a pad below the edge
    return title.get_window_extent(renderer).height / fig.dpi + pad


def _legend_room(fig: Figure, renderer, pad: float) -> float:
    """Inches below the grid taken by the figure's legends at its lower edge."""
    room = 0.0
    for legend in fig.legends:
        if legend.get_visible() and legend.get_in_layout():
            extent = legend.get_window_extent(renderer)
            if extent.y0 < 0.5 * fig.bbox.height:  # a legend along the bottom edge
                room = max(room, extent.y1 / fig.dpi + pad)
    return room


def _needed(fig: Figure, grid: GridSpec, renderer, pad: float) -> _Margins | None:
    """The margins the text measured now needs (``None``: no visible panel)."""
    nrows, ncols = grid.get_geometry()
    cells = _cell_overhangs(fig, grid, renderer)
    if not cells:
        return None

    def side(name, on_it):
        return max((getattr(cells[key], name) for key in cells if on_it(*key)), default=0.0)

    def gap(pairs):  # 0 without neighbours: a single row or column has no gap
        sums = [a + b for a, b in pairs]
        return max(sums) + pad if sums else 0.0

    return _Margins(
        left=pad + side("left", lambda r, c: c == 0),
        right=pad + side("right", lambda r, c: c == ncols - 1),
        bottom=pad + _legend_room(fig, renderer, pad) + side("bottom", lambda r, c: r == nrows - 1),
        top=pad + _title_room(fig, renderer, pad) + side("top", lambda r, c: r == 0),
        column_gap=gap(
            (cells[(r, c)].right, cells[(r, c + 1)].left) for (r, c) in cells if (r, c + 1) in cells
        ),
        row_gap=gap(
            (cells[(r, c)].bottom, cells[(r + 1, c)].top) for (r, c) in cells if (r + 1, c) in cells
        ),
    )


def _current(fig: Figure, grid: GridSpec) -> _Margins:
    """The margins the grid has now, in inches."""
    nrows, ncols = grid.get_geometry()
    width, height = fig.get_figwidth(), fig.get_figheight()
    p = fig.subplotpars
    panel_width = (p.right - p.left) * width / (ncols + (ncols - 1) * p.wspace)
    panel_height = (p.top - p.bottom) * height / (nrows + (nrows - 1) * p.hspace)
    return _Margins(
        left=p.left * width,
        right=(1.0 - p.right) * width,
        bottom=p.bottom * height,
        top=(1.0 - p.top) * height,
        column_gap=p.wspace * panel_width if ncols > 1 else 0.0,
        row_gap=p.hspace * panel_height if nrows > 1 else 0.0,
    )


def _grid_params(fig: Figure, grid: GridSpec, margins: _Margins) -> dict[str, float]:
    """``subplots_adjust``'s fractions for ``margins``."""
    nrows, ncols = grid.get_geometry()
    width, height = fig.get_figwidth(), fig.get_figheight()
    m = margins
    # the panels keep at least a fifth of the canvas, whatever the text (a tiny figure)
    panel_width = max((width - m.left - m.right - (ncols - 1) * m.column_gap) / ncols, 0.2 * width)
    panel_height = max((height - m.top - m.bottom - (nrows - 1) * m.row_gap) / nrows, 0.2 * height)
    return {
        "left": m.left / width,
        "right": min(1.0, (m.left + ncols * panel_width + (ncols - 1) * m.column_gap) / width),
        "bottom": m.bottom / height,
        "top": min(1.0, (m.bottom + nrows * panel_height + (nrows - 1) * m.row_gap) / height),
        "wspace": m.column_gap / panel_width,
        "hspace": m.row_gap / panel_height,
    }


def _ticks(fig: Figure) -> list[tuple]:
    """The tick values inside the view of every visible axis of the figure, at its place now.

    The room the tick labels need follows from these alone (the formatters format the values),
    so equal lists mean equal measurements. Axes with a fixed aspect are adjusted first, as a
    drawing would: their limits follow from their box.
    """
    found = []
    for ax in fig.axes:
        if not ax.get_visible():
            continue
        ax.apply_aspect()
        for axis in ax._axis_map.values():
            low, high = sorted(axis.get_view_interval())
            for locs in (axis.get_majorticklocs(), axis.get_minorticklocs()):
                found.append(tuple(v for v in locs if low <= v <= high))
    return found
