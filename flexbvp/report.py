"""The output folder of a run (docs/outputs.md), written atomically.

The folder is claimed before the work (:mod:`flexbvp.output_folder`), everything is written into
the claim's staging folder, and that is renamed into place only when complete: an interrupted or
failed run never leaves a half-written result folder, and ``--force`` replaces an old folder
(only one that flexbvp wrote) only once the new one is whole.
"""

from __future__ import annotations

import csv
import json
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .config import dump_problem
from .output_folder import Claim, claimed
from .result_files import json_ready, summary, trajectory_table
from .rundata import read_solution_mesh


def default_output_dir(problem) -> Path:
    if problem.output.dir:
        return Path(problem.output.dir)
    return Path("flexbvp-results") / problem.name


def write_files(solution, folder: Path) -> None:
    """``summary.json``, ``trajectory.csv``, ``solution.npz`` and ``config.resolved.yaml``."""
    (folder / "summary.json").write_text(
        json.dumps(json_ready(summary(solution)), indent=2) + "\n", encoding="utf-8"
    )
    header, rows = trajectory_table(solution)
    with open(folder / "trajectory.csv", "w", newline="", encoding="utf-8") as stream:
        csv.writer(stream).writerow(header)
        stream.write(csv_rows(rows))
    save_solution(solution, folder / "solution.npz")
    (folder / "config.resolved.yaml").write_text(dump_problem(solution.problem), encoding="utf-8")


def csv_rows(rows: np.ndarray) -> str:
    """The rows of numbers as ``csv.writer`` writes them (``%.12g``, ``\\r\\n`` line ends).

    One ``%`` for a row instead of a format for every value, and one write for the whole file.
    """
    line = ",".join(["%.12g"] * rows.shape[1]) + "\r\n"
    return "".join([line % tuple(row) for row in rows.tolist()])


def save_solution(solution, path: Path) -> None:
    """The solver's mesh and values: enough to reload the trajectory or warm-start a solve;
    and ``u``, the controls at the nodes, of a plan whose controls are its own (a direct plan,
    :mod:`flexbvp.direct_plan`)."""
    given = {} if solution.control_nodes is None else {"u": solution.control_nodes}
    np.savez_compressed(
        path,
        t=solution.mesh,
        y=solution.y_mesh,
        success=solution.success,
        R_scale=solution.R_scale,
        method=solution.stats.method,
        state_size=solution.layout.N,
        **given,
    )


def load_solution_mesh(path) -> tuple[np.ndarray, np.ndarray]:
    """``(t, y)`` from a ``solution.npz``, e.g. as the first guess of another solve.

    Raises ConfigError naming the file when it is not a readable ``solution.npz``.
    """
    return read_solution_mesh(path)


def write_output(
    solution,
    directory,
    *,
    force: bool = False,
    plots: bool = True,
    animate: bool = False,
    progress: Callable[[str], None] | None = None,
) -> Path:
    """Write the whole output folder for ``solution`` at ``directory`` and return its path.

    Raises :class:`flexbvp.exceptions.OutputLocationError` (before writing anything) if
    ``directory`` cannot be used: see :func:`flexbvp.output_folder.claim`.
    """
    with claimed(directory, force=force, kind="solve") as held:
        write_staged(solution, held, plots=plots, animate=animate, progress=progress)
    (progress or (lambda message: None))(f"results written to {held.shown}")
    return held.directory


def write_staged(
    solution,
    held: Claim,
    *,
    plots: bool = True,
    animate: bool = False,
    progress: Callable[[str], None] | None = None,
) -> None:
    """Write every file of the output folder into ``held.staging`` (committed by the caller)."""
    say = progress or (lambda message: None)
    staging = held.staging
    write_files(solution, staging)
    if plots or animate:
        from .plots import render_figures

        say("drawing figures" if plots else "drawing the animation")
        # --no-plots --animate: the GIF alone
        render_figures(solution, staging / "figures", animate=animate, names=None if plots else ())
    from .report_markdown import write_report_markdown

    write_report_markdown(solution, staging)  # after the figures: it links those that exist
