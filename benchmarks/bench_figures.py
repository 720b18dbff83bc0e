"""What the figures of a run cost: each figure drawn and written, and all of them as
``flexbvp solve`` draws them (in two processes where a second core is free, else in turn).

    python benchmarks/bench_figures.py [--problem paper-deflection] [--repeats 5]
                                       [--output FILE]

(default output: benchmarks/results/figures_each.md). The problem is solved once and its output
folder written without figures; the figures are then drawn from that folder
(:func:`flexbvp.saved_solution.load_solution`) in fresh interpreters:

- **each figure**: one interpreter draws one figure first (matplotlib's fonts, its mathtext
  parser and the like are loaded once per process, timed as "first figure of a process"), then
  every figure ``--repeats`` times; medians of the wall and the processor time of its build
  (the artists) and of its saving (layout, drawing, PNG: ``panels.save``);
- **all figures**: :func:`flexbvp.plots.render_figures` as a whole, each round a new
  interpreter, ``parallel=True`` (the default: half of the figures in a forked process when a
  second core is free) against ``parallel=False`` (in turn), in turn with every figure laid out
  by matplotlib's constrained layout (which measures every panel twice per drawing, where
  :class:`flexbvp.plots.layout.MarginLayout` keeps typical margins after one measurement when
  the text fits them), and in turn with every figure written through ``savefig`` (which draws
  a figure with a layout engine twice, once for the layout and once to render;
  :func:`flexbvp.plots.panels.save` prints it in one draw, the same pixels), the four
  alternating; medians.

Processor time is the process's own (``time.process_time``) for the figures one by one, and the
children's (``os.times``) for the whole: on a loaded machine the wall times vary with the load,
the processor times much less.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "figures_each.md"

EACH_FIGURE = """
import json, statistics, sys, time
from pathlib import Path
from flexbvp.plots import FIGURES, SIZE, DPI
from flexbvp.plots.panels import save
from flexbvp.plots.run import _BUILDERS
from flexbvp.saved_solution import load_solution

folder, out, repeats = Path(sys.argv[1]), Path(sys.argv[2]), int(sys.argv[3])
solution = load_solution(folder)
solution.residual  # computed by the solve before its figures: not theirs to pay


def timed(name):
    clocks = time.perf_counter(), time.process_time()
    figure = _BUILDERS[name](solution, SIZE)
    built = time.perf_counter(), time.process_time()
    save(figure, out / f"{name}.png", DPI)
    saved = time.perf_counter(), time.process_time()
    return [built[0] - clocks[0], built[1] - clocks[1], saved[0] - built[0], saved[1] - built[1]]


first = timed("tracking_error")
rows = {name: [timed(name) for _ in range(repeats)] for name in FIGURES}
print(json.dumps({"first": first, "rows": rows}))
"""

ALL_FIGURES = """
import sys
from pathlib import Path
from flexbvp.plots import render_figures
from flexbvp.saved_solution import load_solution

folder, out, mode = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
solution = load_solution(folder)
solution.residual
import inspect, time
from flexbvp.plots import panels as panels_module
if mode == "constrained" and hasattr(panels_module, "MarginLayout"):
    # each figure laid out as before flexbvp.plots.layout: by matplotlib's constrained layout
    panels_module.MarginLayout = lambda: "constrained"
if mode == "savefig":
    # each figure written as before flexbvp.plots.panels.save printed it in one draw: through
    # savefig, which draws a figure with a layout engine twice (layout, then rendering)
    from flexbvp.plots import panels, run

    def save(figure, path, dpi):
        figure.savefig(path, dpi=dpi, pil_kwargs=panels._PNG_COMPRESSION)
        return path

    run.save = save
# a version before the parallel drawing (to compare against) has no such argument
parallel = mode == "parallel"
asked = {"parallel": parallel} if "parallel" in inspect.signature(render_figures).parameters else {}
started, clock = time.perf_counter(), time.process_time()
render_figures(solution, out, **asked)
print(time.perf_counter() - started, time.process_time() - clock)
"""

#: The rows of the second table: render_figures's mode -> its label
MODES = {
    "parallel": "parallel=True (default)",
    "turn": "parallel=False, in turn",
    "constrained": "in turn, each figure on matplotlib's constrained layout (as before)",
    "savefig": "in turn, each figure through savefig (two draws each, as before)",
}


def _python(script: str, *arguments: str) -> tuple[str, float]:
    """Run ``script`` in a fresh interpreter: its last line of output, its processor time."""
    before = os.times()
    done = subprocess.run(
        [sys.executable, "-c", script, *arguments],
        capture_output=True,
        text=True,
        check=False,
        env=dict(os.environ, MPLBACKEND="Agg"),
    )
    after = os.times()
    if done.returncode != 0:
        raise SystemExit(done.stderr)
    cpu = after.children_user - before.children_user
    cpu += after.children_system - before.children_system
    return done.stdout.splitlines()[-1], cpu


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--problem", default="paper-deflection", help="a built-in example")
    parser.add_argument("--repeats", type=int, default=5, help="timed rounds (medians)")
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    args = parser.parse_args(argv)
    import flexbvp
    from flexbvp import load_example, solve
    from flexbvp.plots import FIGURES
    from flexbvp.report import write_output
    from flexbvp.search.background import free_cores

    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="flexbvp-figures-") as work:
        work = Path(work)
        folder = write_output(solve(load_example(args.problem)), work / "run", plots=False)
        each = json.loads(_python(EACH_FIGURE, str(folder), str(work), str(args.repeats))[0])
        whole = {mode: ([], [], []) for mode in MODES}
        for k in range(args.repeats):
            for mode in MODES:  # alternating, so that a drift in the load touches each alike
                times, cpu = _python(ALL_FIGURES, str(folder), str(work / f"{mode}-{k}"), mode)
                wall, own = (float(v) for v in times.split())
                whole[mode][0].append(wall)
                whole[mode][1].append(own)
                whole[mode][2].append(cpu)
    shown = ["python", "benchmarks/bench_figures.py", *(argv if argv is not None else sys.argv[1:])]
    lines = [
        f"# The figures of a run ({args.problem})",
        "",
        f"`{' '.join(shown)}`, {time.strftime('%Y-%m-%d %H:%M')}; flexbvp {flexbvp.__version__}.",
        "",
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs ({free_cores()} given to this "
        f"process), shared; load average {', '.join(f'{v:.2f}' for v in load_start)} at the "
        f"start, {', '.join(f'{v:.2f}' for v in os.getloadavg())} at the end. Python "
        f"{platform.python_version()}.",
        "",
        f"## Each figure (one process, after a first figure; medians of {args.repeats} drawings)",
        "",
        "| figure | build: wall | build: processor | save: wall | save: processor |",
        "|---|---|---|---|---|",
    ]
    first = each["first"]
    lines.append(
        f"| first figure of a process (tracking_error) | {first[0]:.3f} s | {first[1]:.3f} s | "
        f"{first[2]:.3f} s | {first[3]:.3f} s |"
    )
    totals = [0.0] * 4
    for name in FIGURES:
        medians = [statistics.median(run[i] for run in each["rows"][name]) for i in range(4)]
        totals = [a + b for a, b in zip(totals, medians, strict=True)]
        lines.append(f"| {name} | " + " | ".join(f"{v:.3f} s" for v in medians) + " |")
    lines.append("| all (sum of the medians) | " + " | ".join(f"{v:.3f} s" for v in totals) + " |")
    lines += [
        "",
        f"## All figures, render_figures in a new interpreter ({args.repeats} rounds, medians)",
        "",
        "| drawn | render_figures: wall | render_figures: processor time (this process) | "
        "whole interpreter: processor time |",
        "|---|---|---|---|",
    ]
    for mode, label in MODES.items():
        walls, owns, cpus = whole[mode]
        lines.append(
            f"| {label} | {statistics.median(walls):.3f} s ({min(walls):.3f} to "
            f"{max(walls):.3f}) | {statistics.median(owns):.3f} s | "
            f"{statistics.median(cpus):.3f} s |"
        )
    lines += [
        "",
        "The processor time of render_figures is its own process's: with parallel=True the "
        "forked process's share is in the whole interpreter's.",
    ]
    text = "\n".join(lines) + "\n"
    Path(args.output).write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
