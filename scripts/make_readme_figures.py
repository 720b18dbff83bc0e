"""Regenerate the README's figures (small PNGs in ``docs/figures/``) from the paper's two problems.

Usage::

    python scripts/make_readme_figures.py            # writes docs/figures/*.png
    python scripts/make_readme_figures.py --out DIR  # somewhere else

It solves the built-in ``paper-deflection`` and ``paper-joint-velocity`` examples (as
``flexbvp solve`` would, progress on stderr) and draws, for each, the tracking error, the tip
deflection and the configurations along the path, plus overlays of the two runs; and the
``rest-to-rest`` example against its free end (the paper's ``lambda(tf) = 0`` on the same task):
the residual vibration after tf of both (``--only-rest`` draws just that one). A run that does
not converge is refused: the README must not show a failed solve as a result.

The figures are drawn into a temporary folder and moved into place only when all of them are
done, so an interrupted run leaves the old set untouched.
"""

from __future__ import annotations

import argparse
import dataclasses
import shutil
import sys
import tempfile
import time
from pathlib import Path

from flexbvp.config import Final
from flexbvp.examples import load_example
from flexbvp.planner import solve
from flexbvp.plots import compare_figures, render_figures
from flexbvp.plots.panels import save
from flexbvp.plots.run import residual_overlay

PROBLEMS = ("paper-deflection", "paper-joint-velocity")
FIGURES = ("tracking_error", "tip_deflection", "configurations")
OVERLAYS = ("compare_tip_deflection", "compare_joints")
SIZE = (5.6, 3.6)  # inches: readable at the README's column width
DPI = 100
DEFAULT_OUT = Path(__file__).resolve().parent.parent / "docs" / "figures"


def _progress(start: float):
    def say(message: str) -> None:
        print(f"[{time.perf_counter() - start:7.2f}s] {message}", file=sys.stderr, flush=True)

    return say


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=DEFAULT_OUT, help=f"default: {DEFAULT_OUT}")
    parser.add_argument(
        "--only-rest", action="store_true", help="only the rest-to-rest residual vibration figure"
    )
    args = parser.parse_args(argv)
    say = _progress(time.perf_counter())

    rest = load_example("rest-to-rest")
    rest_runs = []
    for problem in (dataclasses.replace(rest, final=Final()), rest):
        end = "at rest at tf" if problem.final != Final() else "free end"
        say(f"solving {problem.name} ({end})")
        solution = solve(problem, progress=say)
        if not solution.success:
            print(f"error: {problem.name} did not converge: {solution.message}", file=sys.stderr)
            return 1
        rest_runs.append(solution)

    solutions = []
    for name in () if args.only_rest else PROBLEMS:
        say(f"solving {name}")
        solution = solve(load_example(name), progress=say)
        if not solution.success:
            print(f"error: {name} did not converge: {solution.message}", file=sys.stderr)
            return 1
        solutions.append(solution)

    out: Path = args.out
    out.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(prefix=".readme-figures-", dir=out) as scratch:
        scratch = Path(scratch)
        written = []
        for solution in solutions:
            folder = scratch / solution.problem.name
            for path in render_figures(solution, folder, names=FIGURES, size=SIZE, dpi=DPI):
                written.append(path.rename(scratch / f"{solution.problem.name}-{path.name}"))
        if solutions:
            written += compare_figures(solutions, scratch, names=OVERLAYS, size=SIZE, dpi=DPI)
        figure = residual_overlay(
            rest_runs, ["free end (lambda(tf) = 0)", "at rest at tf (final:)"], size=SIZE
        )
        written.append(save(figure, scratch / "rest-to-rest-residual.png", DPI))
        for path in written:
            shutil.move(path, out / path.name)
            say(f"wrote {out / path.name}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
