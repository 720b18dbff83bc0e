"""The search's work on the paper's problem 1, this tree against an earlier commit's: processor
time (alternating the two trees in every round) and, with ``--instructions``, machine
instructions (valgrind's callgrind), which the load of a shared machine does not change.

    python benchmarks/bench_search_work.py --against COMMIT [--rounds 5] [--solves 3]
                                           [--instructions] [--tree DIR] [--output FILE.md]

Each round runs, for each tree in turn (the order alternating from round to round) and each
path (the forked second direct start, and the starts in turn: ``SolveOptions(parallel=False)``),
a fresh interpreter that imports flexbvp from that tree, solves problem 1 once untimed (the
generated-code cache warm, NumPy's and SciPy's first calls made) and then ``--solves`` times,
timing each solve's processor time: this process's (``time.process_time``) and its reaped
children's (the forked start, ``os.times``). The table gives the medians over the rounds and
solves, the ratio of the two trees, and whether the two trees' answers are the same: the cost,
the mesh, and the solution's values on it (to the bit).

``--instructions`` also counts, under ``taskset -c 0`` (one core: the starts in turn) and
callgrind, one solve after the untimed one in a process of each tree: the instructions between
two marks the worker makes around it (calls of ``os.getppid``, before which callgrind dumps its
counts). Under callgrind a run is some 50
times slower than natively (minutes); the runs go two at a time. COMMIT's tree is extracted
with ``git archive`` into a temporary folder, removed afterwards.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shlex
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
PROBLEM = "paper-deflection"

WORKER = r"""
import hashlib, json, os, sys, time
import numpy as np
import flexbvp
from flexbvp import SolveOptions, load_example

parallel, solves = sys.argv[1] == "forked", int(sys.argv[2])
problem = load_example(sys.argv[3])
options = SolveOptions(parallel=parallel)


def cpu():
    times = os.times()
    return times.user + times.system + times.children_user + times.children_system


def answer(solution):
    y = np.ascontiguousarray(np.asarray(solution._sol(solution.mesh)))
    return {
        "cost": repr(float(solution.cost["total"])),
        "nodes": int(solution.mesh.size),
        "values": hashlib.sha1(y.tobytes()).hexdigest(),
    }


first = answer(flexbvp.solve(problem, options=options))
seconds = []
os.getppid()  # a mark: callgrind (--dump-before=os_getppid) dumps its counts here
for _ in range(solves):
    started = cpu()
    solution = flexbvp.solve(problem, options=options)
    seconds.append(cpu() - started)
    assert answer(solution) == first, "a solve gave another answer than the first"
os.getppid()
print(json.dumps({"seconds": seconds, **first}))
"""


def _environment(tree: Path) -> dict[str, str]:
    env = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}
    return {**env, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}


def _run(tree: Path, path: str, solves: int) -> dict:
    done = subprocess.run(
        [sys.executable, "-c", WORKER, path, str(solves), PROBLEM],
        env=_environment(tree),
        cwd=tree,  # `python -c` puts the working folder first on the path
        capture_output=True,
        text=True,
        check=False,
    )
    if done.returncode != 0:
        raise SystemExit(f"{tree} ({path}): the worker failed\n{done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _instructions(trees: dict[str, Path], work: Path) -> dict[str, int]:
    """One serial solve's instructions per tree: callgrind's count between the worker's two
    marks (``--dump-before=os_getppid``: the counts are dumped before each call of
    ``os.getppid``), the untimed solve before them."""
    python = os.path.realpath(sys.executable)  # not a shim: callgrind follows no exec
    pending = list(trees.items())
    counts: dict[str, int] = {}
    running: list[tuple[str, Path, subprocess.Popen]] = []
    while pending or running:
        while pending and len(running) < 2:
            label, tree = pending.pop(0)
            out = work / f"callgrind-{len(counts) + len(running)}.out"
            command = ["taskset", "-c", "0", "valgrind", "--tool=callgrind"]
            command += ["--dump-before=os_getppid", f"--callgrind-out-file={out}"]
            command += [python, "-c", WORKER, "in-turn", "1", PROBLEM]
            process = subprocess.Popen(
                command,
                env=_environment(tree),
                cwd=tree,
                stdout=subprocess.DEVNULL,
                stderr=subprocess.PIPE,
                text=True,
            )
            running.append((label, out, process))
        label, out, process = running.pop(0)
        _, err = process.communicate()
        if process.returncode != 0:
            raise SystemExit(f"{label}: callgrind failed\n{err[-2000:]}")
        counts[label] = _second_part(out)
        print(f"callgrind {label}: {counts[label] / 1e9:.3f} G", file=sys.stderr, flush=True)
    return counts


def _second_part(out: Path) -> int:
    """The instructions of a callgrind run's second part (between its first two dumps)."""
    for path in out.parent.glob(out.name + "*"):
        text = path.read_text(encoding="utf-8", errors="replace")
        part = re.search(r"^part: *(\d+)", text, re.MULTILINE)
        total = re.search(r"^(?:summary|totals): *(\d+)", text, re.MULTILINE)
        if part and total and int(part.group(1)) == 2:
            return int(total.group(1))
    raise SystemExit(f"{out}: no second part among callgrind's dumps")


def _machine() -> str:
    load = os.getloadavg() if hasattr(os, "getloadavg") else ("?", "?", "?")
    return (
        f"{platform.platform()}, {os.cpu_count()} CPUs, load average "
        + ", ".join(f"{x:.2f}" for x in load)
        + f"; Python {platform.python_version()}"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--against", required=True, metavar="COMMIT")
    parser.add_argument("--rounds", type=int, default=5)
    parser.add_argument("--solves", type=int, default=3, help="timed solves per process")
    parser.add_argument("--instructions", action="store_true", help="also count instructions")
    parser.add_argument(
        "--tree", type=Path, default=ROOT, help="the tree measured as this one (default: its own)"
    )
    parser.add_argument("--output", help="markdown file to write (default: print only)")
    args = parser.parse_args(argv)
    command = "python benchmarks/bench_search_work.py " + shlex.join(
        sys.argv[1:] if argv is None else argv
    )
    started_at = time.strftime("%Y-%m-%d %H:%M")
    machine_before = _machine()
    with tempfile.TemporaryDirectory(prefix="flexbvp-search-work-") as work:
        work = Path(work)
        earlier = work / "earlier"
        earlier.mkdir()
        archive = subprocess.run(
            ["git", "-C", str(ROOT), "archive", args.against],
            capture_output=True,
            check=True,
        )
        subprocess.run(["tar", "-x", "-C", str(earlier)], input=archive.stdout, check=True)
        trees = {"this tree": args.tree.resolve(), args.against: earlier}
        paths = ("forked", "in-turn")
        seconds = {(label, path): [] for label in trees for path in paths}
        answers: dict[tuple[str, str], dict] = {}
        for round_ in range(args.rounds):
            order = list(trees.items())
            if round_ % 2:
                order.reverse()
            for path in paths:
                for label, tree in order:
                    result = _run(tree, path, args.solves)
                    seconds[(label, path)] += result.pop("seconds")
                    answers[(label, path)] = result
            print(f"round {round_ + 1} of {args.rounds} done", file=sys.stderr, flush=True)
        counted = _instructions(trees, work) if args.instructions else None
    lines = _table(args, command, started_at, machine_before, trees, seconds, answers, counted)
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    return 0


def _table(args, command, started_at, machine_before, trees, seconds, answers, counted):
    this, earlier = list(trees)
    lines = [
        "# The search's work on problem 1: this tree against " + f"{earlier}",
        "",
        f"`{command}`, {started_at}; {args.rounds} rounds, each a fresh process per tree and "
        f"path making {args.solves} timed solves after an untimed one; medians of the solves' "
        "processor time (user + system, the forked start's included).",
        "",
        f"Machine: {machine_before} at the start; {_machine()} at the end.",
        "",
        "| path | this tree | " + f"{earlier} | this / {earlier} | same answer (cost, mesh, "
        "values to the bit) |",
        "|---|---|---|---|---|",
    ]
    for path, name in (("forked", "forked second start"), ("in-turn", "starts in turn")):
        new = statistics.median(seconds[(this, path)])
        old = statistics.median(seconds[(earlier, path)])
        same = answers[(this, path)] == answers[(earlier, path)]
        a = answers[(this, path)]
        lines.append(
            f"| {name} | {new:.3f} s | {old:.3f} s | {new / old:.3f} | "
            f"{'yes' if same else 'NO'} (cost {a['cost']}, {a['nodes']} nodes) |"
        )
    if counted is not None:
        new, old = counted[this], counted[earlier]
        lines += [
            "",
            "One solve in instructions (callgrind, `taskset -c 0`: the starts in turn):",
            "",
            f"| this tree | {earlier} | this / {earlier} |",
            "|---|---|---|",
            f"| {new / 1e9:.3f} G | {old / 1e9:.3f} G | {new / old:.3f} |",
        ]
    return lines


if __name__ == "__main__":
    sys.exit(main())
