"""``flexbvp plot OUT``: an output folder's figures drawn again from the folder, without solving."""

from __future__ import annotations

import numpy as np
import pytest
from cli_helpers import run
from matplotlib.image import imread

from flexbvp.plots import FIGURES

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def folder(paper_deflection, tmp_path_factory):
    """Problem 1's output folder, written by the solve with its figures."""
    from flexbvp import write_output

    return write_output(paper_deflection, tmp_path_factory.mktemp("plot") / "p1")


@pytest.fixture
def no_solving(monkeypatch):
    import flexbvp.search.loop
    import flexbvp.search.solve

    def refuse(*args, **kwargs):
        raise AssertionError("flexbvp plot solved")

    monkeypatch.setattr(flexbvp.search.solve, "search", refuse)
    monkeypatch.setattr(flexbvp.search.loop, "search", refuse)


def test_png_redrawn_from_the_folder_is_the_solve_figure(folder, tmp_path, no_solving):
    drawn = {name: imread(folder / "figures" / f"{name}.png") for name in FIGURES}
    for name in FIGURES:
        (folder / "figures" / f"{name}.png").unlink()
    code, out, err = run(["plot", str(folder), "--quiet"])
    assert code == 0 and out == "" and err == "", err
    for name in FIGURES:
        again = imread(folder / "figures" / f"{name}.png")
        assert again.shape == drawn[name].shape, name
        # the same trajectory drawn by the same functions: the same pixels (up to a few, where
        # a line's anti-aliasing meets a round-off difference)
        assert np.mean(np.any(again != drawn[name], axis=-1)) < 1e-3, name


@pytest.mark.parametrize(("fmt", "magic"), [("svg", b"<?xml"), ("pdf", b"%PDF")])
def test_vector_formats(folder, fmt, magic, no_solving):
    code, _, err = run(["plot", str(folder), "--format", fmt])
    assert code == 0, err
    assert f"{len(FIGURES)} figures -> {folder / 'figures'}" in err
    for name in FIGURES:
        assert (folder / "figures" / f"{name}.{fmt}").read_bytes().startswith(magic), name
    leftovers = [p.name for p in folder.iterdir() if p.name.startswith(".figures")]
    assert leftovers == []


def test_bad_input_exits_2_with_one_line(folder, tmp_path):
    code, _, err = run(["plot", str(folder), "--format", "gif"])
    assert code == 2 and err == "error: --format must be one of png, svg, pdf (got 'gif')\n"
    (tmp_path / "empty").mkdir()
    code, _, err = run(["plot", str(tmp_path / "empty")])
    assert code == 2
    assert err == (
        f"error: {tmp_path / 'empty'}: not a flexbvp output folder "
        "(no solution.npz or config.resolved.yaml or summary.json)\n"
    )
