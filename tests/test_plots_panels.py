"""The one panel helper, and the overlays drawn through it from runs made by hand (no solve)."""

import numpy as np
import pytest

from flexbvp.plots import COMPARE_FIGURES, compare_figures, draw_overlay
from flexbvp.plots.panels import Curve, draw_panel, new_figure, plain
from flexbvp.rundata import REQUIRED_COLUMNS, Run

T = np.linspace(0.0, 2.0, 51)


def test_a_panel_draws_its_curves_as_given():
    figure, axes = new_figure((4.0, 3.0))
    ax = axes[0, 0]
    curves = [
        Curve(T, np.sin(T), "sine", "--", "tab:red", lw=2.0),
        Curve(T + 1.0, np.cos(T), None),
    ]
    draw_panel(ax, curves, ylabel="y (m)", xlabel="t (s)", title="two", fontsize=7)
    lines = ax.get_lines()
    assert len(lines) == 2
    np.testing.assert_array_equal(lines[0].get_xdata(), T)
    np.testing.assert_array_equal(lines[0].get_ydata(), np.sin(T))
    assert lines[0].get_linestyle() == "--" and lines[0].get_linewidth() == 2.0
    assert lines[0].get_color() == "tab:red"
    np.testing.assert_array_equal(lines[1].get_xdata(), T + 1.0)
    # the time axis spans the curves exactly: earliest first sample to latest last one
    assert ax.get_xlim() == (0.0, 3.0)
    assert (ax.get_ylabel(), ax.get_xlabel(), ax.get_title()) == ("y (m)", "t (s)", "two")
    assert ax.yaxis.label.get_fontsize() == 7
    assert ax.get_yscale() == "linear"
    # only labelled curves are in the legend
    assert [text.get_text() for text in ax.get_legend().get_texts()] == ["sine"]


def test_no_labels_no_legend_and_no_curves_no_limits():
    figure, axes = new_figure()
    draw_panel(axes[0, 0], [Curve(T, T)], ylabel="y")
    assert axes[0, 0].get_legend() is None
    draw_panel(axes[0, 0], [], ylabel="y")  # e.g. no control: nothing to draw, no warning


@pytest.mark.parametrize(
    ("values", "scale"),
    [
        (np.geomspace(1e-12, 1e-2, T.size), "log"),  # ten decades
        (np.r_[0.0, np.geomspace(1e-6, 1e-2, T.size - 1)], "log"),  # a zero start is masked
        (np.geomspace(1e-3, 1.0, T.size), "linear"),  # three decades: not more
        (np.zeros(T.size), "linear"),  # nothing positive: log scaling would warn
        (-np.geomspace(1e-12, 1e-2, T.size), "linear"),
    ],
)
def test_log_axis_only_when_the_curves_span_many_decades(values, scale):
    figure, axes = new_figure()
    draw_panel(axes[0, 0], [Curve(T, values, "e")], ylabel="e", log_if_helpful=True)
    assert axes[0, 0].get_yscale() == scale
    figure, axes = new_figure()
    draw_panel(axes[0, 0], [Curve(T, values, "e")], ylabel="e")
    assert axes[0, 0].get_yscale() == "linear"


def test_user_text_is_shown_literally():
    assert plain("cost $5 $x$") == r"cost \$5 \$x\$"


def hand_made_run(name: str, scale: float, tf: float) -> Run:
    t = np.linspace(0.0, tf, 21)
    columns = {"t": t}
    for k in (1, 2):
        columns[f"theta_{k}"] = scale * k * np.sin(t)
        columns[f"theta_dot_{k}"] = scale * k * np.cos(t)
        columns[f"tau_{k}"] = scale * k * t
    columns["u_1"] = -scale * t
    for key in REQUIRED_COLUMNS[1:]:
        columns[key] = scale * (1.0 + t) * (1 + REQUIRED_COLUMNS.index(key))
    return Run(name, {"objective": "deflection", "cost": {}, "metrics": {}}, columns)


def test_overlays_draw_each_runs_columns():
    runs = [hand_made_run("a", 1.0, 2.0), hand_made_run("b", 3.0, 3.0)]
    figure = draw_overlay(runs, "compare_tracking_error")
    (ax,) = figure.axes
    for line, run in zip(ax.get_lines(), runs, strict=True):
        np.testing.assert_array_equal(line.get_xdata(), run.t)
        np.testing.assert_array_equal(line.get_ydata(), run.columns["tracking_error"])
        assert line.get_label() == run.name
    assert ax.get_xlim() == (0.0, 3.0)  # the longer run's end
    figure = draw_overlay(runs, "compare_joints")
    angles, rates = figure.axes
    np.testing.assert_array_equal(
        [line.get_ydata() for line in angles.get_lines()],
        [*runs[0].series("theta"), *runs[1].series("theta")],
    )
    assert len(rates.get_lines()) == 4
    assert rates.get_xlabel() == "t (s)" and angles.get_xlabel() == ""
    # colour tells the runs apart, line style the joints
    styles = [(line.get_color(), line.get_linestyle()) for line in angles.get_lines()]
    assert styles[0][0] == styles[1][0] != styles[2][0] == styles[3][0]
    assert styles[0][1] == styles[2][1] != styles[1][1] == styles[3][1]
    figure = draw_overlay(runs, "compare_control_torques")
    controls, torques = figure.axes
    assert [len(controls.get_lines()), len(torques.get_lines())] == [2, 4]


def test_overlay_names_are_checked_before_anything_is_drawn(tmp_path):
    runs = [hand_made_run("a", 1.0, 2.0), hand_made_run("a", 2.0, 2.0)]
    with pytest.raises(ValueError, match=r"^unknown overlay\(s\) fig; expected some of compare_"):
        compare_figures(runs, tmp_path / "out", names=["compare_joints", "fig"])
    assert not (tmp_path / "out").exists()
    paths = compare_figures(runs, tmp_path / "out", names=["compare_tip_paths"], dpi=50)
    assert [p.name for p in paths] == ["compare_tip_paths.png"]
    legend = draw_overlay(runs, "compare_tip_deflection").axes[0].get_legend()
    assert [text.get_text() for text in legend.get_texts()] == ["a", "a #2"]  # made distinct
    assert [run.name for run in runs] == ["a", "a"]  # on copies: the caller's runs are as given
    assert set(COMPARE_FIGURES) >= {"compare_tip_paths", "compare_joints"}


def _panelled_figure():
    """A figure with the pieces the run's figures have: two panels, mathtext, a suptitle and
    a legend outside the axes (all of them placed by the constrained layout)."""
    figure, axes = new_figure(nrows=2)
    draw_panel(axes[0, 0], [Curve(T, np.sin(T), r"$\theta_1$")], ylabel="angle (rad)")
    draw_panel(axes[1, 0], [Curve(T, 1e3 * T, r"$\dot\theta_1$")], ylabel="rate", xlabel="t (s)")
    figure.legend(["a", "b"], loc="outside lower center", ncols=2)
    figure.suptitle("a figure")
    return figure


def test_save_writes_savefigs_pixels_in_one_draw(tmp_path, monkeypatch):
    from matplotlib.figure import Figure
    from PIL import Image

    from flexbvp.plots.panels import save

    # the reference: matplotlib's own savefig of an identical figure, at the same dpi
    reference = tmp_path / "savefig.png"
    _panelled_figure().savefig(reference, dpi=120)
    draws = []
    original_draw = Figure.draw

    def counted_draw(self, renderer):
        draws.append(renderer)
        return original_draw(self, renderer)

    monkeypatch.setattr(Figure, "draw", counted_draw)
    figure = _panelled_figure()
    shown_at = figure.dpi
    written = save(figure, tmp_path / "save.png", 120)
    assert len(draws) == 1  # savefig draws a figure with a layout engine twice
    assert figure.dpi == shown_at  # the figure is left as it was
    ours = np.asarray(Image.open(written))
    theirs = np.asarray(Image.open(reference))
    assert ours.shape == theirs.shape == (480, 768, 4)
    np.testing.assert_array_equal(ours, theirs)
