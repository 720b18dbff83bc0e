"""``flexbvp plot OUT``: the figures of an output folder drawn again, without solving.

The solution is rebuilt from the folder (:func:`flexbvp.saved_solution.load_solution`) and drawn
by the same functions as ``flexbvp solve`` uses (:mod:`flexbvp.plots`), into ``OUT/figures/``
in PNG, SVG or PDF. The figures are drawn into a staging folder inside ``OUT`` and moved into
place only when all are drawn, so a failure leaves the old figures as they were.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from collections.abc import Callable
from pathlib import Path

from .exceptions import ConfigError

__all__ = ["PLOT_FORMATS", "redraw"]

PLOT_FORMATS = ("png", "svg", "pdf")


def redraw(
    folder, *, fmt: str = "png", progress: Callable[[str], None] | None = None
) -> list[Path]:
    """Draw every figure of the output folder ``folder`` into ``folder/figures`` as ``fmt``.

    Returns
    -------
    list of Path
        The files written, in the order of :data:`flexbvp.plots.FIGURES`.

    Raises
    ------
    ConfigError
        If ``fmt`` is not one of :data:`PLOT_FORMATS`, or ``folder`` is not a readable output
        folder (one line naming it).
    """
    if fmt not in PLOT_FORMATS:
        raise ConfigError([f"--format must be one of {', '.join(PLOT_FORMATS)} (got {fmt!r})"])
    from .plots import FIGURES, render_figures
    from .saved_solution import load_solution

    folder = Path(folder)
    solution = load_solution(folder, progress)
    (progress or (lambda message: None))(f"drawing {len(FIGURES)} figures ({fmt})")
    staging = Path(tempfile.mkdtemp(prefix=".figures.tmp-", dir=folder))
    try:
        drawn = render_figures(solution, staging, fmt=fmt)
        target = folder / "figures"
        target.mkdir(exist_ok=True)
        written = []
        for path in drawn:
            os.replace(path, target / path.name)
            written.append(target / path.name)
    finally:
        shutil.rmtree(staging, ignore_errors=True)
    return written
