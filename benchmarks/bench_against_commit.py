"""The paper's two problems (and variations of problem 1) solved by this tree and by an earlier
commit, side by side: the times, and whether the answers are the same.

    python benchmarks/bench_against_commit.py COMMIT [--rounds 2] [--repeats 5]
                                             [--variations NAME,...] [--output FILE.md]

A time measured on another day, on another machine, says little about a change; this runs both
codes on this machine in one sitting. ``COMMIT`` is checked out into a temporary git worktree
(removed afterwards); each round runs, one after the other, a fresh Python process of each
tree (the earlier one first), each with its own empty code cache, which solves each problem
once untimed and then ``--repeats`` times by ``flexbvp.solve`` on a built planning, reading
its warnings (what ``flexbvp solve`` and ``write_output`` read: since the diagnostics are made
by the solve itself, an earlier tree that made them when read would otherwise be timed
without them), and reports the median.

The problems are ``paper-deflection`` and ``paper-joint-velocity`` and, with ``--variations``,
those of ``benchmarks/variations.py`` named (``all`` for every one): each is this tree's edit
of problem 1's document, parsed by the tree under test, so both trees solve the same problem.
None of them has a ``limits:`` section. The answers are compared on a uniform grid of 201
times: J1 and J2 (the two problems' costs, ``metrics``) and the largest difference of the
states ``x`` (``Solution.y``, the first ``N`` rows) relative to each row's largest magnitude.
Prints a Markdown table (and writes it to ``--output``); writes nothing else in the repository.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ("paper-deflection", "paper-joint-velocity")
GRID = 201  # uniform times at which the two trees' states are compared

# What each process runs: the tree under test is first on sys.path (PYTHONPATH); this tree's
# benchmarks folder is appended, for the variations' edits of problem 1's document.
WORKER = """
import json, statistics, sys, time
import numpy as np
from flexbvp import build, load_example, parse_problem, solve
benchmarks, out, repeats, grid = sys.argv[1], sys.argv[2], int(sys.argv[3]), int(sys.argv[4])
sys.path.append(benchmarks)

def problem_of(name):
    if name.startswith("variation:"):
        from variations import VARIATIONS
        edit, _ = VARIATIONS[name.split(":", 1)[1]]
        document = load_example("paper-deflection").to_dict()
        edit(document)
        document["name"] = name.replace(":", "-")
        return parse_problem(document, source=name)
    return load_example(name)

rows = {}
for name in sys.argv[5:]:
    problem = problem_of(name)
    planning = build(problem)
    solve(problem, planning=planning)
    walls = []
    for _ in range(repeats):
        started = time.perf_counter()
        solution = solve(problem, planning=planning)
        solution.warnings
        walls.append(time.perf_counter() - started)
    y = solution.y(np.linspace(0.0, solution.t_final, grid))
    x = y[: y.shape[0] // 2]  # y = [x; lambda]
    rows[name] = {"wall": statistics.median(walls), "success": bool(solution.success),
                  "J1": solution.metrics["J_deflection"],
                  "J2": solution.metrics["J_joint_velocity"], "x": x.tolist()}
with open(out, "w") as handle:
    json.dump(rows, handle)
"""


def measure(tree: Path, repeats: int, problems: list[str]) -> dict[str, dict]:
    """``{problem: {wall, success, J1, J2, x}}`` from one fresh process importing ``tree``."""
    with tempfile.TemporaryDirectory() as cache:
        out = Path(cache) / "rows.json"
        env = {**os.environ, "PYTHONPATH": str(tree), "FLEXBVP_CACHE_DIR": cache}
        done = subprocess.run(
            [sys.executable, "-c", WORKER, str(ROOT / "benchmarks"), str(out), str(repeats),
             str(GRID), *problems],
            env=env,
            cwd=cache,
            capture_output=True,
            text=True,
            check=False,
        )  # fmt: skip
        if done.returncode != 0:
            last = done.stderr.strip().splitlines()[-1] if done.stderr else "failed"
            sys.exit(f"{tree}: {last}")
        return json.loads(out.read_text(encoding="utf-8"))


def state_difference(earlier: list, this: list) -> float:
    """The largest difference of the states, relative to each state's largest magnitude."""
    a, b = np.asarray(earlier), np.asarray(this)
    scale = np.maximum(np.max(np.abs(a), axis=1, keepdims=True), 1e-300)
    return float(np.max(np.abs(a - b) / scale))


def _relative(earlier: float, this: float) -> str:
    return f"{(this - earlier) / abs(earlier):+.1e}" if earlier else f"{this - earlier:+.1e}"


def table(commit: str, problems: list[str], results: dict) -> list[str]:
    lines = [
        f"| problem | {commit} (per round) | this tree (per round) | J1 | J2 | J1, J2 change "
        "(rel.) | largest state difference (rel.) | converged (both) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name in problems:
        before = ", ".join(f"{r[name]['wall']:.2f} s" for r in results["earlier"])
        after = ", ".join(f"{r[name]['wall']:.2f} s" for r in results["this"])
        old, new = results["earlier"][-1][name], results["this"][-1][name]
        change = f"{_relative(old['J1'], new['J1'])}, {_relative(old['J2'], new['J2'])}"
        both = "yes" if old["success"] and new["success"] else (
            f"{commit}: {old['success']}, this: {new['success']}")  # fmt: skip
        lines.append(
            f"| {name} | {before} | {after} | {new['J1']:.9g} | {new['J2']:.9g} | {change} | "
            f"{state_difference(old['x'], new['x']):.1e} | {both} |"
        )
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("commit", help="the earlier commit (any git revision)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument(
        "--variations",
        default="",
        help="comma-separated names of benchmarks/variations.py's variations, or all",
    )
    parser.add_argument("--output", default=None, help="also write the table to this file")
    args = parser.parse_args(argv)
    problems = list(PROBLEMS)
    if args.variations:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from variations import VARIATIONS

        names = list(VARIATIONS) if args.variations == "all" else args.variations.split(",")
        unknown = [name for name in names if name not in VARIATIONS]
        if unknown:
            parser.error(f"--variations: unknown {', '.join(unknown)}")
        problems += [f"variation:{name}" for name in names]
    started = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    with tempfile.TemporaryDirectory() as scratch:
        earlier = Path(scratch) / "earlier"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(earlier)]
            + [args.commit],
            check=True,
        )
        try:
            results = {"earlier": [], "this": []}
            for _ in range(args.rounds):
                results["earlier"].append(measure(earlier, args.repeats, problems))
                results["this"].append(measure(ROOT, args.repeats, problems))
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(earlier)],
                check=False,
            )
    command = "python benchmarks/bench_against_commit.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    lines = [
        f"# The paper's problems: this tree against {args.commit}",
        "",
        f"`{command}`, {started}. Each time is the median of {args.repeats} solves of "
        "`flexbvp.solve` on a built planning, warnings read, in a fresh process per tree and "
        "round (wall times on a shared machine: the answers' columns are what the load does not "
        "change). J1, J2 are this tree's; the change is against the earlier commit's, and the "
        f"state difference the largest over {GRID} uniform times, relative to each state's "
        "largest magnitude.",
        "",
        *table(args.commit, problems, results),
        "",
        f"load average at the end: {', '.join(f'{v:.2f}' for v in os.getloadavg())}",
    ]
    text = "\n".join(lines) + "\n"
    print(text)
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
