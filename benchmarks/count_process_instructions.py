"""The ``flexbvp solve`` process of problem 1 counted in machine instructions (valgrind's
callgrind), which the load of a shared machine does not change: this tree against an earlier
commit's, with and without figures, beside the floor the solve stands on.

    python benchmarks/count_process_instructions.py [--against COMMIT] [--output FILE]

Every run is a fresh interpreter under ``taskset -c 0`` (one core: flexbvp forks neither its
second direct start nor half of its figures, so every instruction is this process's) and
``valgrind --tool=callgrind``. Rows: ``python -c pass``; the imports of NumPy and the SciPy
modules a solve needs; ``python -m flexbvp solve problem-1.yaml --quiet`` with and without
``--no-plots``, for this tree and (``--against``) for COMMIT's (a temporary git worktree,
removed afterwards). The generated-code cache is warmed first. Under callgrind a run is some 50
times slower than natively (minutes); the runs go two at a time.
"""

from __future__ import annotations

import argparse
import os
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PROBLEM = "paper-deflection"
FLOOR = "import numpy, scipy.integrate, scipy.interpolate, scipy.linalg, scipy.sparse.linalg"
AT_ONCE = 2


def _environment(tree: Path) -> dict[str, str]:
    path = os.pathsep.join(p for p in (str(tree), os.environ.get("PYTHONPATH", "")) if p)
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPATH": path, "MPLBACKEND": "Agg"}


def _runs(problem: Path, work: Path, trees: dict[str, Path]) -> dict[str, tuple[list, dict]]:
    python = os.path.realpath(sys.executable)  # not a shim: callgrind follows no exec
    runs = {
        "the interpreter (`python -c pass`)": ([python, "-c", "pass"], _environment(ROOT)),
        "NumPy and SciPy's imports (the solve's modules)": (
            [python, "-c", FLOOR],
            _environment(ROOT),
        ),
    }
    for label, tree in trees.items():
        # -P: the tree on PYTHONPATH is imported, not the working folder's flexbvp
        solve = [python, "-P", "-m", "flexbvp", "solve", str(problem), "--force", "--quiet"]
        runs[f"{label}: flexbvp solve --no-plots"] = (
            [*solve, "-o", str(work / f"{label}-no-plots"), "--no-plots"],
            _environment(tree),
        )
        runs[f"{label}: flexbvp solve (figures included)"] = (
            [*solve, "-o", str(work / f"{label}-figures")],
            _environment(tree),
        )
    return runs


def _count(runs: dict[str, tuple[list, dict]], work: Path) -> dict[str, int]:
    totals: dict[str, int] = {}
    pending = list(runs.items())
    running: list[tuple[str, subprocess.Popen]] = []
    while pending or running:
        while pending and len(running) < AT_ONCE:
            label, (command, env) = pending.pop(0)
            out = work / f"callgrind-{len(totals) + len(running)}-{time.monotonic_ns()}.out"
            process = subprocess.Popen(
                ["taskset", "-c", "0", "valgrind", "--tool=callgrind"]
                + [f"--callgrind-out-file={out}", *command],
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
                env=env,
            )
            running.append((label, process))
        label, process = running.pop(0)
        _, err = process.communicate()
        found = re.search(r"Collected : (\d+)", err)
        if process.returncode not in (0, 1) or found is None:
            raise SystemExit(f"{label}: callgrind failed\n{err[-2000:]}")
        totals[label] = int(found.group(1))
        print(f"{label}: {totals[label] / 1e9:.3f} G", file=sys.stderr, flush=True)
    return totals


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", metavar="COMMIT", help="also an earlier commit's flexbvp")
    parser.add_argument("--output", help="markdown file to write (default: print only)")
    args = parser.parse_args(argv)
    from flexbvp.examples import example_text

    with tempfile.TemporaryDirectory(prefix="flexbvp-process-callgrind-") as work:
        work = Path(work)
        problem = work / f"{PROBLEM}.yaml"
        problem.write_text(example_text(PROBLEM), encoding="utf-8")
        trees = {"this tree": ROOT}
        if args.against:
            tree = work / "earlier"
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree)]
                + [args.against],
                check=True,
            )
            trees[args.against] = tree
        try:
            for tree in trees.values():  # the code cache, and each tree's byte code
                subprocess.run(
                    [sys.executable, "-P", "-m", "flexbvp", "solve", str(problem), "--force"]
                    + ["--quiet", "-o", str(work / "warm")],
                    env=_environment(tree),
                    capture_output=True,
                    check=False,
                )
            totals = _count(_runs(problem, work, trees), work)
        finally:
            if args.against:
                subprocess.run(
                    [
                        "git",
                        "-C",
                        str(ROOT),
                        "worktree",
                        "remove",
                        "--force",
                        str(work / "earlier"),
                    ],
                    check=False,
                )
    shown = ["python", "benchmarks/count_process_instructions.py", *(argv or sys.argv[1:])]
    lines = [
        "# The solve's process in instructions (callgrind, one core)",
        "",
        f"`{' '.join(shown)}`, {time.strftime('%Y-%m-%d %H:%M')}",
        "",
        "| process | instructions |",
        "|---|---|",
    ]
    lines += [f"| {label} | {count / 1e9:.3f} G |" for label, count in totals.items()]
    if args.against:
        lines.append("")
        for kind in ("flexbvp solve --no-plots", "flexbvp solve (figures included)"):
            ratio = totals[f"this tree: {kind}"] / totals[f"{args.against}: {kind}"]
            lines.append(f"- {kind}: this tree / {args.against} = {ratio:.3f}")
    text = "\n".join(lines) + "\n"
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
