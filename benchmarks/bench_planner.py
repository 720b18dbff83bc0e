"""End-to-end solve times of the paper's two problems (warm code cache).

    python benchmarks/bench_planner.py [--repeats 5]

For each problem: the model and the generated code are loaded once (setup, not timed); then
`flexbvp.solve` runs `--repeats` times and the medians are reported. A run that did not
converge is not a time: the script stops with an error instead. After each
solve, and outside its timing, the second-order check (`Solution.second_order`, Jacobi's
condition) is timed on its own. Writes the table to benchmarks/results/planner.md.
"""

from __future__ import annotations

import argparse
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

from flexbvp import __version__, build, load_example, solve

TARGETS = {"paper-joint-velocity": 1.5, "paper-deflection": 3.0}  # seconds, the project's targets
RESULTS = Path(__file__).resolve().parent / "results" / "planner.md"


def measure(name: str, repeats: int) -> dict:
    problem = load_example(name)
    planning = build(problem)  # code generation / cache load: setup, not timed
    walls, solver_times, checks, last = [], [], [], None
    for _ in range(repeats):
        started = time.perf_counter()
        solution = solve(problem, planning=planning)
        walls.append(time.perf_counter() - started)
        if not solution.success:
            sys.exit(f"{name}: did not converge ({solution.message}); not timed")
        solver_times.append(solution.stats.time_s)
        started = time.perf_counter()
        check = solution.second_order
        checks.append(time.perf_counter() - started)
        if not check.checked:
            sys.exit(f"{name}: second-order check not available ({check.unavailable})")
        last = solution
    steps = last.stats.steps
    return {
        "name": name,
        "wall": statistics.median(walls),
        "wall_min": min(walls),
        "wall_max": max(walls),
        "solver": statistics.median(solver_times),
        "nodes": last.stats.nodes,
        "iterations": last.stats.iterations,
        "steps": len(steps),
        "failed": sum(not s["success"] for s in steps),
        "J1": last.metrics["J_deflection"],
        "J2": last.metrics["J_joint_velocity"],
        "check": statistics.median(checks),
        "minimum": last.second_order.minimum,
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args(argv)
    rows = [measure(name, args.repeats) for name in TARGETS]
    lines = [
        "# Planner benchmark",
        "",
        f"`python benchmarks/bench_planner.py --repeats {args.repeats}`, "
        f"{time.strftime('%Y-%m-%d %H:%M')}; "
        "warm code cache, model built once outside the timing; medians over the repeats.",
        "",
        f"Python {platform.python_version()}, {platform.machine()}, "
        f"flexbvp {__version__}, numpy {np.__version__}",
        "",
        "| problem | wall (median) | min | max | target | | solver time | nodes | iterations "
        "| continuation steps (failed) | J1 | J2 | second-order check |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        target = TARGETS[row["name"]]
        verdict = "PASS" if row["wall"] <= target else "MISS"
        lines.append(
            f"| {row['name']} | {row['wall']:.2f} s | {row['wall_min']:.2f} s "
            f"| {row['wall_max']:.2f} s | <= {target:g} s | {verdict} "
            f"| {row['solver']:.2f} s | {row['nodes']} | {row['iterations']} "
            f"| {row['steps']} ({row['failed']}) | {row['J1']:.6g} | {row['J2']:.6g} "
            f"| {'local minimum' if row['minimum'] else 'NOT a minimum'}, {row['check']:.2f} s |"
        )
    text = "\n".join(lines) + "\n"
    RESULTS.parent.mkdir(parents=True, exist_ok=True)
    RESULTS.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
