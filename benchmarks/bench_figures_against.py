"""What the figures of a run cost, this tree against an earlier commit's: matplotlib's import
and the drawing of every figure, in processor time and in machine instructions.

    python benchmarks/bench_figures_against.py --against COMMIT [--problem paper-deflection]
                                              [--rounds 5] [--instructions] [--output FILE]

(default output: benchmarks/results/figures.md). The problem is solved once and its output
folder written without figures; COMMIT's tree is checked out into a temporary git worktree
(removed afterwards). Each round runs, for each tree in turn, a fresh interpreter that loads
the run (:func:`flexbvp.saved_solution.load_solution`, not timed), imports ``flexbvp.plots``
(matplotlib with it) and draws every figure of the run in turn
(``render_figures(..., parallel=False)``: the work a solve on one core does), and a second
one that draws them as ``flexbvp solve`` does (``parallel=True``: half of them in a forked
process where a second core is free). Reported: the medians of the processor time of the
import and of the drawing in turn (the process's own, ``time.process_time``), the wall time
of the default drawing, and the ratios of this tree's to COMMIT's.

``--instructions`` also counts the instructions of the import and of the drawing in turn under
valgrind's callgrind (one run per tree, the two at once): a count the load of a shared machine
does not change. The interpreter marks the phases by calling ``os.getppid()`` between them,
on whose C function callgrind dumps its counts (``--dump-before``).
"""

from __future__ import annotations

import argparse
import os
import platform
import re
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "figures.md"

#: One interpreter: load the run, then (marked by os.getppid() for callgrind) import the
#: figures' modules, then draw. Prints the processor times and the wall time of the drawing.
CHILD = """
import os, sys, time
from pathlib import Path
from flexbvp.saved_solution import load_solution

folder, out, parallel = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3] == "parallel"
solution = load_solution(folder)
solution.residual, solution.samples  # computed by the solve before its figures
os.getppid()
clock = time.process_time()
import flexbvp.plots
from flexbvp.plots import render_figures
imported = time.process_time()
os.getppid()
started = time.perf_counter()
render_figures(solution, out, parallel=parallel)
wall = time.perf_counter() - started
drawn = time.process_time()
os.getppid()
print(imported - clock, drawn - imported, wall)
"""


def _environment(tree: Path) -> dict[str, str]:
    """This process's environment with ``tree``'s flexbvp first on the path, headless."""
    path = os.pathsep.join(p for p in (str(tree), os.environ.get("PYTHONPATH", "")) if p)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPATH": path, "MPLBACKEND": "Agg"}


def _draw(tree: Path, folder: Path, out: Path, mode: str) -> tuple[float, float, float]:
    """``(import, drawing)`` processor time and drawing wall time of one fresh interpreter."""
    done = subprocess.run(
        [sys.executable, "-c", CHILD, str(folder), str(out), mode],
        capture_output=True,
        text=True,
        env=_environment(tree),
        cwd=tree,  # `python -c` puts the working folder first on the path: the tree's own
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(done.stderr[-3000:])
    imported, drawn, wall = (float(v) for v in done.stdout.split()[-3:])
    return imported, drawn, wall


def _instructions(trees: dict[str, Path], folder: Path, work: Path) -> dict[str, tuple[int, int]]:
    """``{tree: (import, drawing in turn)}`` in instructions, callgrind runs side by side."""
    python = os.path.realpath(sys.executable)  # not a shim: callgrind follows no exec
    running = {}
    for label, tree in trees.items():
        out = work / f"callgrind-{len(running)}.out"
        command = ["valgrind", "--tool=callgrind", "--dump-before=os_getppid"]
        command += [f"--callgrind-out-file={out}", python, "-c", CHILD]
        command += [str(folder), str(work / f"callgrind-{len(running)}"), "turn"]
        process = subprocess.Popen(
            command,
            stdout=subprocess.DEVNULL,
            stderr=subprocess.PIPE,
            text=True,
            env=_environment(tree),
            cwd=tree,
        )
        running[label] = (out, process)
    counts = {}
    for label, (out, process) in running.items():
        _, err = process.communicate()
        if process.returncode != 0:
            raise SystemExit(f"{label}: callgrind failed\n{err[-2000:]}")
        # dump 1: up to the import; 2: the import; 3: the drawing; the last file: the exit
        imported, drawn = (_total(Path(f"{out}.{k}")) for k in (2, 3))
        counts[label] = (imported, drawn)
    return counts


def _total(dump: Path) -> int:
    found = re.search(r"^totals: (\d+)", dump.read_text(encoding="utf-8"), re.MULTILINE)
    if found is None:
        raise SystemExit(f"{dump}: no totals line")
    return int(found.group(1))


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", metavar="COMMIT", required=True, help="the earlier tree")
    parser.add_argument("--problem", default="paper-deflection", help="a built-in example")
    parser.add_argument("--rounds", type=int, default=5, help="timed rounds (medians)")
    parser.add_argument("--instructions", action="store_true", help="also callgrind's counts")
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    args = parser.parse_args(argv)
    import flexbvp
    from flexbvp import load_example, solve
    from flexbvp.report import write_output

    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="flexbvp-figures-against-") as work:
        work = Path(work)
        folder = write_output(solve(load_example(args.problem)), work / "run", plots=False)
        earlier = work / "earlier"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(earlier)]
            + [args.against],
            check=True,
        )
        trees = {"this tree": ROOT, args.against: earlier}
        try:
            times: dict[str, dict[str, list[float]]] = {
                label: {"import": [], "turn": [], "wall": []} for label in trees
            }
            for tree in trees.values():  # each tree's byte code, not timed
                _draw(tree, folder, work / "warm", "turn")
            for k in range(args.rounds):
                for label, tree in trees.items():  # alternating: a drift in the load hits both
                    imported, drawn, _ = _draw(tree, folder, work / f"turn-{k}", "turn")
                    times[label]["import"].append(imported)
                    times[label]["turn"].append(drawn)
                    *_, wall = _draw(tree, folder, work / f"parallel-{k}", "parallel")
                    times[label]["wall"].append(wall)
            counts = _instructions(trees, folder, work) if args.instructions else None
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(earlier)],
                check=False,
            )
    shown = ["python", "benchmarks/bench_figures_against.py"]
    shown += argv if argv is not None else sys.argv[1:]
    this, before = (times[label] for label in trees)

    def med(values: list[float]) -> float:
        return statistics.median(values)

    lines = [
        f"# The figures of a run ({args.problem}): this tree against {args.against}",
        "",
        f"`{' '.join(shown)}`, {time.strftime('%Y-%m-%d %H:%M')}; flexbvp {flexbvp.__version__}.",
        "",
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs, shared; load average "
        f"{', '.join(f'{v:.2f}' for v in load_start)} at the start, "
        f"{', '.join(f'{v:.2f}' for v in os.getloadavg())} at the end. Python "
        f"{platform.python_version()}.",
        "",
        f"Each round a fresh interpreter per tree and mode, the trees alternating; medians of "
        f"{args.rounds} rounds. Processor time is the interpreter's own (`time.process_time`).",
        "",
        f"| part | {args.against} | this tree | this tree / {args.against} |",
        "|---|---|---|---|",
    ]
    rows = [
        ("import of flexbvp.plots (matplotlib with it): processor", "import"),
        ("every figure drawn in turn (`parallel=False`): processor", "turn"),
        ("every figure as `flexbvp solve` draws them (`parallel=True`): wall", "wall"),
    ]
    for label, key in rows:
        a, b = med(before[key]), med(this[key])
        lines.append(f"| {label} | {a:.3f} s | {b:.3f} s | {b / a:.3f} |")
    a = med(before["import"]) + med(before["turn"])
    b = med(this["import"]) + med(this["turn"])
    lines.append(f"| **import and drawing in turn: processor** | {a:.3f} s | {b:.3f} s | "
                 f"**{b / a:.3f}** |")  # fmt: skip
    if counts is not None:
        (this_import, this_draw), (then_import, then_draw) = (counts[label] for label in trees)
        lines += [
            "",
            "Instructions (callgrind, one run per tree; the import and the drawing in turn):",
            "",
            f"| part | {args.against} | this tree | this tree / {args.against} |",
            "|---|---|---|---|",
        ]
        for label, a_count, b_count in (
            ("import of flexbvp.plots", then_import, this_import),
            ("every figure drawn in turn", then_draw, this_draw),
            ("**import and drawing**", then_import + then_draw, this_import + this_draw),
        ):
            lines.append(
                f"| {label} | {a_count / 1e9:.3f} G | {b_count / 1e9:.3f} G | "
                f"{b_count / a_count:.3f} |"
            )
    text = "\n".join(lines) + "\n"
    Path(args.output).write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
