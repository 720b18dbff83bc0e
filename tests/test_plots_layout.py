"""The figures' layout (flexbvp.plots.layout): every text inside the canvas and clear of the other
panels, wide labels given their room, and kept margins measured once per drawing."""

import numpy as np
import pytest
from matplotlib.axes import Axes
from matplotlib.text import Text

from flexbvp import plots
from flexbvp.plots.layout import _TYPICAL
from flexbvp.plots.panels import Curve, draw_panel, new_figure

T = np.linspace(0.0, 2.0, 201)
TOLERANCE = 1.0  # pixel: text extents are rounded to whole pixels by the renderer


def drawn(figure, dpi=120):
    figure.set_dpi(dpi)
    figure.canvas.draw()
    return figure.canvas.get_renderer()


def texts_shown(figure):
    """Every text a drawing shows (tick labels, labels, titles, legends): visible, not empty,
    and for a tick label, of a tick inside the view (the others are not drawn)."""
    ticks, drawn_ticks = set(), set()
    every_axes = [*figure.axes, *(child for parent in figure.axes for child in parent.child_axes)]
    for ax in every_axes:
        for axis in ax._axis_map.values():
            for tick in axis.get_major_ticks() + axis.get_minor_ticks():
                ticks.update((tick.label1, tick.label2))
        drawn_ticks.update(tick_labels_drawn(ax))
    found = []
    for text in figure.findobj(Text):
        if text in ticks and text not in drawn_ticks:
            continue
        if text.get_visible() and text.get_text() and _shown(text):
            found.append(text)
    return found


def _shown(artist):
    # a text inside an invisible axes (a hidden panel) or a hidden legend is not drawn
    while artist is not None:
        if not artist.get_visible():
            return False
        artist = getattr(artist, "axes", None) if not isinstance(artist, Axes) else None
    return True


def tick_labels_drawn(ax):
    """The tick labels a drawing of ``ax`` shows: those of ticks inside the view."""
    labels = []
    for axis in ax._axis_map.values():
        low, high = sorted(axis.get_view_interval())
        for tick in axis.get_major_ticks() + axis.get_minor_ticks():
            if low <= tick.get_loc() <= high:
                shown = (tick.label1, tick.label2)
                labels += [text for text in shown if text.get_visible() and text.get_text()]
    return labels


def assert_laid_out(figure):
    renderer = drawn(figure)
    canvas = figure.bbox
    for text in texts_shown(figure):
        box = text.get_window_extent(renderer)
        inside = (
            box.x0 >= canvas.x0 - TOLERANCE
            and box.y0 >= canvas.y0 - TOLERANCE
            and box.x1 <= canvas.x1 + TOLERANCE
            and box.y1 <= canvas.y1 + TOLERANCE
        )
        assert inside, f"{text.get_text()!r} at {box.extents} leaves the canvas {canvas.extents}"
    panels = [ax for ax in figure.axes if ax.get_visible()]
    title = figure._suptitle
    for ax in panels:
        own = [ax.xaxis.label, ax.yaxis.label, ax.title, *tick_labels_drawn(ax)]
        own = [t for t in own if t.get_visible() and t.get_text()]
        for other in panels:
            if other is ax or other in ax.child_axes or ax in other.child_axes:
                continue
            if _is_colourbar_of(other, ax) or _is_colourbar_of(ax, other):
                continue
            area = other.get_window_extent(renderer).shrunk(0.999, 0.999)
            for text in own:
                box = text.get_window_extent(renderer)
                assert not box.overlaps(area), f"{text.get_text()!r} runs into another panel"
        if title is not None and title.get_text():
            title_box = title.get_window_extent(renderer)
            assert not title_box.overlaps(ax.get_window_extent(renderer))
            for text in own:
                assert not title_box.overlaps(text.get_window_extent(renderer)), text.get_text()
        # the y label clear of the y tick labels it names
        label = ax.yaxis.label.get_window_extent(renderer)
        for text in tick_labels_drawn(ax):
            if text in (tick.label1 for tick in ax.yaxis.get_major_ticks()):
                assert not label.overlaps(text.get_window_extent(renderer)), text.get_text()


def _is_colourbar_of(candidate, ax):
    return (
        getattr(candidate, "_colorbar", None) is not None
        and candidate.get_subplotspec()
        and (
            candidate.get_subplotspec().get_topmost_subplotspec()
            == ax.get_subplotspec().get_topmost_subplotspec()
        )
    )


# the smallest: about the narrowest canvas that holds configurations.png's two-column legend
@pytest.mark.parametrize("size", [plots.SIZE, (5.6, 3.6), (9.0, 5.5)])
@pytest.mark.parametrize("name", list(plots.FIGURES))
def test_every_text_of_a_run_figure_is_inside_the_canvas_and_clear_of_other_panels(
    paper_deflection, name, size
):
    assert_laid_out(plots.draw_figure(paper_deflection, name, size=size))


def test_wide_tick_labels_get_the_room_they_need():
    # values of order 1e5 with small steps: labels such as "123456.78", far wider than the
    # typical margins' tick labels, in both columns of a 2 x 2 grid with panel titles
    figure, axes = new_figure(nrows=2, ncols=2)
    for k, ax in enumerate(axes.flat):
        values = 123456.7 + 0.05 * np.sin(3 * T + k)
        draw_panel(ax, [Curve(T, values, "a")], ylabel="y (m)", xlabel="t (s)", title=f"panel {k}")
        ax.ticklabel_format(axis="y", useOffset=False)
    figure.suptitle("two\nlines")
    assert_laid_out(figure)
    params, width = figure.subplotpars, figure.get_figwidth()
    assert params.left * width > _TYPICAL[2].left
    panel_width = (params.right - params.left) * width / (2 + params.wspace)
    assert params.wspace * panel_width > _TYPICAL[2].column_gap


def test_a_figure_that_fits_the_kept_margins_is_measured_once_per_drawing(monkeypatch):
    figure, axes = new_figure()
    draw_panel(axes[0, 0], [Curve(T, np.sin(T), "sine")], ylabel="y (m)", xlabel="t (s)")
    figure.suptitle("a title\nover two lines")
    measured = []
    original = Axes.get_tightbbox

    def counted(self, *args, **kwargs):
        measured.append(self)
        return original(self, *args, **kwargs)

    monkeypatch.setattr(Axes, "get_tightbbox", counted)
    drawn(figure)
    assert measured == [axes[0, 0]]  # constrained layout measures every panel twice
    before = axes[0, 0].get_position().bounds
    drawn(figure)  # a drawing again (a notebook, an interactive window) keeps the place
    assert axes[0, 0].get_position().bounds == before
