"""The paper's two problems solved by this tree and by an earlier commit, side by side.

    python benchmarks/bench_against_commit.py COMMIT [--rounds 2] [--repeats 5]

A time measured on another day, on another machine, says little about a change; this runs both
codes on this machine in one sitting. ``COMMIT`` is checked out into a temporary git worktree
(removed afterwards); each round runs, one after the other, a fresh Python process of each
tree (the earlier one first), each with its own empty code cache, which solves each problem
once untimed and then ``--repeats`` times by ``flexbvp.solve`` on a built planning, reading
its warnings (what ``flexbvp solve`` and ``write_output`` read: since the diagnostics are made
by the solve itself, an earlier tree that made them when read would otherwise be timed
without them), and reports the median. Prints a table; writes nothing in the repository.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROBLEMS = ("paper-deflection", "paper-joint-velocity")

# What each process runs: the tree under test is first on sys.path (PYTHONPATH).
WORKER = """
import statistics, sys, time
from flexbvp import load_example
from flexbvp import build, solve
repeats = int(sys.argv[1])
for name in sys.argv[2:]:
    problem = load_example(name)
    planning = build(problem)
    solve(problem, planning=planning)
    walls = []
    for _ in range(repeats):
        started = time.perf_counter()
        solution = solve(problem, planning=planning)
        solution.warnings
        walls.append(time.perf_counter() - started)
        if not solution.success:
            sys.exit(f"{name}: did not converge ({solution.message})")
    print(name, statistics.median(walls), solution.metrics["J_deflection"],
          solution.metrics["J_joint_velocity"])
"""


def measure(tree: Path, repeats: int) -> dict[str, tuple[float, float, float]]:
    """``{problem: (median wall, J1, J2)}`` from one fresh process importing ``tree``."""
    with tempfile.TemporaryDirectory() as cache:
        env = {**os.environ, "PYTHONPATH": str(tree), "FLEXBVP_CACHE_DIR": cache}
        done = subprocess.run(
            [sys.executable, "-c", WORKER, str(repeats), *PROBLEMS],
            env=env,
            cwd=cache,
            capture_output=True,
            text=True,
            check=False,
        )
    if done.returncode != 0:
        sys.exit(f"{tree}: {done.stderr.strip().splitlines()[-1] if done.stderr else 'failed'}")
    rows = {}
    for line in done.stdout.splitlines():
        name, wall, j1, j2 = line.split()
        rows[name] = (float(wall), float(j1), float(j2))
    return rows


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("commit", help="the earlier commit (any git revision)")
    parser.add_argument("--rounds", type=int, default=2)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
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
                results["earlier"].append(measure(earlier, args.repeats))
                results["this"].append(measure(ROOT, args.repeats))
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(earlier)],
                check=False,
            )
    print(f"| problem | {args.commit} (per round) | this tree (per round) | J1 | J2 |")
    print("|---|---|---|---|---|")
    for name in PROBLEMS:
        before = ", ".join(f"{r[name][0]:.2f} s" for r in results["earlier"])
        after = ", ".join(f"{r[name][0]:.2f} s" for r in results["this"])
        _, j1, j2 = results["this"][-1][name]
        print(f"| {name} | {before} | {after} | {j1:.6g} | {j2:.6g} |")
    print(f"\nload average at the end: {', '.join(f'{v:.2f}' for v in os.getloadavg())}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
