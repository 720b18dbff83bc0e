"""The minor ticks of a log axis drawn as one artist: where matplotlib would put them, the same
pixels, and none of matplotlib's per-tick objects."""

import numpy as np
import pytest

from flexbvp.plots import panels
from flexbvp.plots.panels import Curve, draw_panel, new_figure
from flexbvp.plots.ticks import MinorTickMarks

T = np.linspace(0.0, 2.0, 401)
# from 1e-6 to 1: six decades, a log axis with unlabelled minor ticks
DECAYING = 10.0 ** (-3.0 * T)


def _log_panel():
    figure, axes = new_figure((5.0, 3.0))
    draw_panel(axes[0, 0], [Curve(T, DECAYING, "decay")], ylabel="e (m)", log_if_helpful=True)
    return figure, axes[0, 0]


def _pixels(figure) -> np.ndarray:
    figure.set_dpi(100)
    figure.canvas.draw()
    return np.asarray(figure.canvas.buffer_rgba()).copy()


def _marks(ax) -> list[MinorTickMarks]:
    return [artist for artist in ax.get_children() if isinstance(artist, MinorTickMarks)]


def test_minor_ticks_of_a_log_panel_are_one_artist_at_the_decades_subdivisions():
    figure, ax = _log_panel()
    assert ax.get_yscale() == "log"
    _pixels(figure)
    (marks,) = _marks(ax)
    low, high = ax.get_ylim()
    # the minor ticks of a log axis: 2..9 times each power of ten, those within the view
    expected = [m * 10.0**k for k in range(-8, 2) for m in range(2, 10)]
    expected = [v for v in expected if low <= v <= high]
    np.testing.assert_allclose(marks.get_ydata(), expected, rtol=1e-12)
    assert len(expected) >= 40
    # matplotlib makes no minor tick of its own (a template one at most)
    assert len(ax.yaxis.minorTicks) <= 1
    assert ax.yaxis.get_minorticklocs().size == 0


def test_the_marks_are_the_pixels_of_matplotlibs_minor_ticks(monkeypatch):
    ours = _pixels(_log_panel()[0])
    monkeypatch.setattr(panels, "mark_minor_ticks", lambda ax: None)
    figure, ax = _log_panel()
    assert ax.yaxis.get_minorticklocs().size > 0  # matplotlib's minor ticks, for reference
    theirs = _pixels(figure)
    # the same picture; where a mark's antialiased edge overlaps another's (a 9 x 10^k mark
    # beside the mark of 10^(k+1)), the order of the two drawings may round a pixel by one
    differ = np.abs(ours.astype(int) - theirs.astype(int))
    assert differ.max() <= 1
    assert np.count_nonzero(differ.any(axis=-1)) <= 10


def test_the_marks_follow_the_view_at_drawing_time():
    figure, ax = _log_panel()
    ax.set_ylim(1e-3, 1e-1)
    _pixels(figure)
    (marks,) = _marks(ax)
    expected = [m * 10.0**k for k in (-3, -2) for m in range(2, 10)]
    np.testing.assert_allclose(marks.get_ydata(), expected, rtol=1e-12)


def test_an_axis_made_linear_afterwards_draws_no_marks():
    figure, ax = _log_panel()
    ax.set_yscale("linear")
    _pixels(figure)
    (marks,) = _marks(ax)
    assert len(marks.get_ydata()) == 0


@pytest.mark.parametrize("values", [np.linspace(1.0, 2.0, T.size), np.sin(T)])
def test_a_linear_panel_keeps_matplotlibs_ticks(values):
    figure, axes = new_figure()
    draw_panel(axes[0, 0], [Curve(T, values)], ylabel="y", log_if_helpful=True)
    assert axes[0, 0].get_yscale() == "linear"
    assert not _marks(axes[0, 0])
