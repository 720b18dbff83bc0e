"""The figures of a run counted in machine instructions (valgrind's callgrind), which the load of
a shared machine does not change: the layout of flexbvp.plots.layout against matplotlib's
constrained layout.

    python benchmarks/count_figure_instructions.py FOLDER [--output FILE]

``FOLDER`` is the output folder of a ``flexbvp solve`` (``--no-plots`` will do). Three fresh
interpreters run under ``valgrind --tool=callgrind`` at once: one only imports and loads the run
(:func:`flexbvp.saved_solution.load_solution`), the others also draw every figure in turn
(``render_figures(..., parallel=False)``), laid out by :class:`flexbvp.plots.layout.MarginLayout`
and by constrained layout. The figures' instructions are each drawing run's total less the
loading run's. Under callgrind a run is some 50 times slower than natively (minutes).
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
from pathlib import Path

SCRIPT = """
import sys
from pathlib import Path
from flexbvp.plots import panels
if sys.argv[2] == "constrained":
    panels.MarginLayout = lambda: "constrained"  # the layout before flexbvp.plots.layout
from flexbvp.plots import render_figures
from flexbvp.saved_solution import load_solution
import matplotlib.figure, matplotlib.backends.backend_agg
solution = load_solution(Path(sys.argv[1]))
solution.residual, solution.samples
if sys.argv[2] != "load":
    render_figures(solution, Path(sys.argv[3]), parallel=False)
"""
RUNS = {"load": "import and load only", "margins": "MarginLayout", "constrained": "constrained"}


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("folder", help="output folder of a flexbvp solve")
    parser.add_argument("--output", help="markdown file to write (default: print only)")
    args = parser.parse_args(argv)
    with tempfile.TemporaryDirectory(prefix="flexbvp-callgrind-") as work:
        work = Path(work)
        started = {
            run: subprocess.Popen(
                [
                    "valgrind",
                    "--tool=callgrind",
                    f"--callgrind-out-file={work / run}.out",
                    os.path.realpath(sys.executable),  # not a shim: callgrind follows no exec
                    "-c",
                    SCRIPT,
                    args.folder,
                    run,
                    str(work / f"figures-{run}"),
                ],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
                env=dict(os.environ, MPLBACKEND="Agg"),
            )
            for run in RUNS
        }
        totals = {}
        for run, process in started.items():
            _, err = process.communicate()
            found = re.search(r"Collected : (\d+)", err)
            if process.returncode != 0 or found is None:
                raise SystemExit(f"{run}: callgrind failed\n{err[-2000:]}")
            totals[run] = int(found.group(1))
    load = totals["load"]
    ours, theirs = totals["margins"] - load, totals["constrained"] - load
    lines = [
        "# The figures of a run in instructions (callgrind)",
        "",
        f"`python benchmarks/count_figure_instructions.py {args.folder}`",
        "",
        "| run | instructions |",
        "|---|---|",
        f"| import and load only | {load / 1e9:.3f} G |",
        f"| figures, MarginLayout (the interpreter's less the loading's) | {ours / 1e9:.3f} G |",
        f"| figures, constrained layout | {theirs / 1e9:.3f} G |",
        "",
        f"MarginLayout / constrained layout: {ours / theirs:.3f}.",
    ]
    text = "\n".join(lines) + "\n"
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
