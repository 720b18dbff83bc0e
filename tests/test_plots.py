"""Figures, animation and report.md of a run, drawn from two real solutions.

The two problems are the paper's two problems (section 5): different objectives, so every
figure must come out different.
"""

import ast
import importlib
import inspect
import pkgutil
from dataclasses import replace
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
from matplotlib.image import imread
from PIL import Image

from flexbvp import plots, solve
from flexbvp.cli import main
from flexbvp.examples import example_text, load_example
from flexbvp.report import write_output
from flexbvp.report_markdown import write_report_markdown

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
# 6.4 x 4 in at 120 dpi is 768 x 480 px; the layout never changes the canvas size
WIDTH, HEIGHT = 768, 480


@pytest.fixture(scope="module")
def solutions(paper_joint_velocity, paper_deflection):
    found = {"joint_velocity": paper_joint_velocity, "deflection": paper_deflection}
    for solution in found.values():
        assert solution.success, solution.message
    return found


@pytest.fixture(scope="module")
def rendered(solutions, tmp_path_factory):
    """Every figure of both solutions: {kind: {name: path}}."""
    out = {}
    for kind, solution in solutions.items():
        folder = tmp_path_factory.mktemp(f"figures-{kind}")
        paths = plots.render_figures(solution, folder)
        assert [p.name for p in paths] == [f"{name}.png" for name in plots.FIGURES]
        out[kind] = {p.stem: p for p in paths}
    return out


def pixels(path: Path) -> np.ndarray:
    return imread(path)


@pytest.mark.parametrize("kind", ["joint_velocity", "deflection"])
@pytest.mark.parametrize("name", list(plots.FIGURES))
def test_every_figure_is_a_sensible_png(rendered, kind, name):
    path = rendered[kind][name]
    assert path.is_file()
    assert path.read_bytes()[:8] == PNG_SIGNATURE
    image = pixels(path)
    height, width = image.shape[:2]
    assert (width, height) == (WIDTH, HEIGHT)
    assert image.shape[2] in (3, 4)
    assert np.var(image[..., :3]) > 1e-3  # not blank
    # a drawing, not noise: most of the canvas is background
    assert np.mean(np.all(image[..., :3] > 0.95, axis=-1)) > 0.5


def drawn_panels(figure) -> list[list[np.ndarray]]:
    """The data of the lines in each visible axes that has lines: one (2, m) array per line."""
    panels = []
    for ax in figure.axes:
        lines = [np.vstack(line.get_data()).astype(float) for line in ax.get_lines()]
        if ax.get_visible() and lines:
            panels.append(lines)
    return panels


def differ(a: np.ndarray, b: np.ndarray) -> bool:
    """Two drawn lines differ, in x or in y, by more than 1 % of that coordinate's extent."""
    if a.shape != b.shape:
        return True
    for u, v in zip(a, b, strict=True):
        extent = max(np.ptp(u), np.ptp(v), np.finfo(float).tiny)
        if np.nanmax(np.abs(u - v)) > 0.01 * extent:
            return True
    return False


@pytest.mark.parametrize("name", list(plots.FIGURES))
def test_figures_change_with_the_solution(solutions, name):
    # the drawn data, not the titles: every panel of the figure must show the solution
    a = drawn_panels(plots.draw_figure(solutions["joint_velocity"], name))
    b = drawn_panels(plots.draw_figure(solutions["deflection"], name))
    assert a and len(a) == len(b)
    for k, (lines_a, lines_b) in enumerate(zip(a, b, strict=True)):
        assert len(lines_a) == len(lines_b)
        assert any(differ(la, lb) for la, lb in zip(lines_a, lines_b, strict=True)), k


def test_time_panels_draw_the_solution_samples(solutions):
    solution = solutions["deflection"]
    s = solution.samples

    def curves(name):
        return [
            [line[1] for line in panel] for panel in drawn_panels(plots.draw_figure(solution, name))
        ]

    angles, rates = curves("joints")
    np.testing.assert_array_equal(angles, s["theta"])
    np.testing.assert_array_equal(rates, s["theta_dot"])
    controls, torques = curves("control_torques")
    np.testing.assert_array_equal(controls, s["u"])
    np.testing.assert_array_equal(torques, s["tau"])
    costates = [row for panel in curves("costates") for row in panel]
    np.testing.assert_array_equal(costates, s["lambda"])
    (deflection,) = curves("tip_deflection")
    np.testing.assert_array_equal(deflection[0], s["tip_deflection"])
    # the tip's distance from x(t) = 2 cos(t) (the paper's path), computed here from the samples
    (errors,) = curves("tracking_error")
    expected = np.abs(s["tip_rigid"][0] - 2 * np.cos(s["t"]))
    np.testing.assert_allclose(errors[0], expected, rtol=1e-12, atol=1e-15)


def test_figure_size_and_selection(solutions, tmp_path):
    paths = plots.render_figures(
        solutions["deflection"],
        tmp_path / "small",
        names=["tracking_error"],
        size=(4.0, 2.5),
        dpi=100,
    )
    assert [p.name for p in paths] == ["tracking_error.png"]
    assert pixels(paths[0]).shape[:2] == (250, 400)
    assert sorted(p.name for p in (tmp_path / "small").iterdir()) == ["tracking_error.png"]
    with pytest.raises(
        ValueError, match=r"^unknown figure\(s\) fig7; expected some of tracking_error, "
    ):
        plots.render_figures(solutions["deflection"], tmp_path, names=["fig7"])


def test_magnification_only_for_invisible_deflections(solutions):
    solution = solutions["joint_velocity"]
    # 33 % of the link length: drawn to scale
    assert plots.deflection_magnification(solution) == 1.0
    # the same motion with deflections 1e4 times smaller: magnified to 6-15 % of the link
    tiny = SimpleNamespace(
        samples={**solution.samples, "phi": solution.samples["phi"] * 1e-4},
        arm=solution.arm,
    )
    factor = plots.deflection_magnification(tiny)
    largest = solution.metrics["max_tip_deflection"] * 1e-4 / 4.0
    assert factor > 1
    assert 0.06 < factor * largest <= 0.15
    assert f"{factor:g}"[0] in "125"  # a round factor, stated in the legend
    # a rigid motion has nothing to magnify
    still = SimpleNamespace(
        samples={**solution.samples, "phi": 0 * solution.samples["phi"]}, arm=solution.arm
    )
    assert plots.deflection_magnification(still) == 1.0


def test_animation_is_a_gif_of_the_motion(solutions, tmp_path):
    path = plots.animate(solutions["joint_velocity"], tmp_path / "arm.gif", frames=12, fps=10)
    with Image.open(path) as gif:
        assert gif.format == "GIF"
        assert gif.n_frames == 12
        assert gif.info["duration"] == 100
        first = np.asarray(gif.convert("RGB"))
        gif.seek(11)
        last = np.asarray(gif.convert("RGB"))
        assert 300 <= gif.size[0] <= 600 and 300 <= gif.size[1] <= 500
    assert np.mean(np.any(first != last, axis=-1)) > 0.005  # the arm moved
    with pytest.raises(ValueError, match=r"^frames must be at least 2, got 1$"):
        plots.animate(solutions["joint_velocity"], tmp_path / "one.gif", frames=1)


def test_plots_never_use_pyplot():
    # pyplot's global state (backend, current figure) belongs to the program that imports us
    modules = [plots] + [
        importlib.import_module(f"{plots.__name__}.{info.name}")
        for info in pkgutil.iter_modules(plots.__path__)
    ]
    assert {module.__name__.rsplit(".", 1)[-1] for module in modules} >= {
        "run",
        "comparison",
        "panels",
    }
    for module in modules:
        tree = ast.parse(inspect.getsource(module))
        imported = {
            alias.name
            for node in ast.walk(tree)
            if isinstance(node, ast.Import)
            for alias in node.names
        }
        imported |= {
            f"{node.module}.{alias.name}"
            for node in ast.walk(tree)
            if isinstance(node, ast.ImportFrom)
            for alias in node.names
        }
        assert not [name for name in imported if "pyplot" in name], module.__name__
        called = {
            node.func.attr
            for node in ast.walk(tree)
            if isinstance(node, ast.Call) and isinstance(node.func, ast.Attribute)
        }
        # no matplotlib.use(...): the backend is the caller's choice
        assert "use" not in called, module.__name__


def test_report_markdown_describes_the_run(solutions, tmp_path):
    solution = solutions["deflection"]
    path = write_report_markdown(solution, tmp_path)
    text = path.read_text(encoding="utf-8")
    assert path == tmp_path / "report.md"
    assert text.startswith("# paper-deflection\n")
    assert "x(t) = 2*cos(t)" in text
    assert "minimum elastic deflection" in text and "R = 1e-06" in text
    assert f"| J2 = ∫θ̇ᵀθ̇ dt (rad²/s) | {solution.metrics['J_joint_velocity']:.6g} |" in text
    assert "| step | R scale |" in text and all(
        f"\n| {k} | " in text for k in range(1, solution.stats.continuation_steps + 1)
    )
    for warning in solution.warnings:
        assert f"- {warning}" in text
    assert "initial state projected onto the task" in text and "% of the cost" in text
    assert "Second-order check: no conjugate point on [0, tf]" in text
    assert "figures/" not in text  # no figures in that folder: no links


def test_output_folder_gets_report_with_or_without_figures(solutions, tmp_path):
    with_figures = write_output(solutions["joint_velocity"], tmp_path / "with")
    text = (with_figures / "report.md").read_text(encoding="utf-8")
    for name in plots.FIGURES:
        assert f"](figures/{name}.png)" in text
        assert (with_figures / "figures" / f"{name}.png").is_file()
    assert "animation.gif" not in text
    without = write_output(solutions["joint_velocity"], tmp_path / "without", plots=False)
    assert not (without / "figures").exists()
    assert "figures/" not in (without / "report.md").read_text(encoding="utf-8")


def test_cli_animate_writes_a_gif(tmp_path):
    config = tmp_path / "problem.yaml"
    config.write_text(example_text("paper-joint-velocity"), encoding="utf-8")
    out = tmp_path / "run"
    assert main(["solve", str(config), "-o", str(out), "--animate", "--quiet"]) == 0
    gif = out / "figures" / "animation.gif"
    with Image.open(gif) as image:
        assert image.format == "GIF" and image.n_frames > 1
    assert "](figures/animation.gif)" in (out / "report.md").read_text(encoding="utf-8")
    assert not list(tmp_path.glob(".run.tmp-*"))  # the staging folder was renamed into place


def test_a_rigid_arm_draws_without_elastic_parts(tmp_path):
    # no elastic coordinates: no link deflections, no Phi costates, nothing to magnify
    problem = load_example("paper-joint-velocity")
    rigid = replace(problem.robot.links[1], flexible=False, youngs_modulus=None, second_moment=None)
    problem = replace(
        problem,
        name="rigid-arm",
        robot=replace(problem.robot, links=(problem.robot.links[0], rigid)),
        initial=replace(problem.initial, phi=(), phi_dot=()),
    )
    solution = solve(problem)
    assert solution.arm.num_elastic == 0
    assert plots.deflection_magnification(solution) == 1.0
    paths = plots.render_figures(solution, tmp_path, animate=True)
    assert [p.name for p in paths] == [f"{name}.png" for name in plots.FIGURES] + ["animation.gif"]
    for path in paths[:-1]:
        assert np.var(pixels(path)[..., :3]) > 1e-3
