"""A sweep of the joint-1 torque bound of problem 1: each point cold and from its neighbour.

    python benchmarks/bench_sweep_limits.py [--bounds 80 60 56.13 ...] [--out FILE]

For the bounds of ``flexbvp example sweep-torque-limit`` (default: all but the infeasible
0.5 N m), loose to tight, every point is solved twice in this one process, one right after the
other: from a cold start (``flexbvp.solve``, as ``neighbours: false`` does), and from the cold
plan of the point before it (what a sweep's neighbour start does, ``flexbvp.sweep.point``). Both
with ``parallel=False``, as a sweep's workers solve. The table gives each one's processor time
(this process: the load of a shared machine changes it less than the wall time), its cost and
how the neighbour start went; written to ``benchmarks/results/sweep_limits.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import time
from pathlib import Path

import yaml

from flexbvp import __version__, load_example, solve
from flexbvp.config.schema import Limits
from flexbvp.examples import example_text
from flexbvp.options import SolveOptions
from flexbvp.sweep.point import Neighbour, from_limited_neighbour

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "sweep_limits.md"
FIELD = "limits.torque[0]"


def example_bounds() -> list[float]:
    """The bounds of the example sweep that a plan keeps (its last, 0.5 N m, is infeasible)."""
    bounds = yaml.safe_load(example_text("sweep-torque-limit"))["vary"][FIELD]
    return [float(b) for b in bounds if float(b) > 0.5]


def at_bound(problem, bound: float):
    return dataclasses.replace(problem, limits=Limits(torque=(bound, None)))


def timed(job):
    began = time.process_time()
    result = job()
    return result, time.process_time() - began


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounds", type=float, nargs="+", default=None)
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    bounds = args.bounds or example_bounds()
    base = load_example("paper-deflection-torque-limited")
    rows = []
    before = None  # the cold solution of the point before
    for bound in bounds:
        problem = at_bound(base, bound)
        options = SolveOptions.from_problem(problem).replace(parallel=False)
        cold, cold_s = timed(lambda: solve(problem, options=options))  # noqa: B023
        row = {"bound": bound, "cold": cold, "cold_s": cold_s}
        if before is not None and before.success:
            neighbour = Neighbour(
                "before",
                {FIELD: before.problem.limits.torque[0]},
                before.mesh,
                before.y_mesh,
                before.smoothing,
            )
            changed = {FIELD: neighbour.values[FIELD]}
            (warm, why, route), warm_s = timed(
                lambda: from_limited_neighbour(problem, options, neighbour, changed)  # noqa: B023
            )
            row.update(warm=warm, why=why, warm_s=warm_s, route=route)
        rows.append(row)
        print(_line(row), flush=True)
        before = cold
    write(args, bounds, rows)
    return 0


def _cost(solution) -> str:
    return f"{solution.cost['total']:.10g}" if solution is not None else ""


def _line(row) -> str:
    cold = row["cold"]
    cells = [
        f"{row['bound']:g}",
        "yes" if cold.success else "no",
        _cost(cold),
        f"{row['cold_s']:.1f}",
    ]
    if "warm_s" in row:
        warm = row["warm"]
        cells += [
            row["route"],
            "yes" if warm is not None else f"no ({row['why']})",
            _cost(warm),
            f"{row['warm_s']:.1f}",
            f"{row['warm_s'] / row['cold_s']:.2f}",
        ]
        if warm is not None and cold.success:
            relative = abs(warm.cost["total"] - cold.cost["total"]) / cold.cost["total"]
            cells.append(f"{relative:.1e}")
        else:
            cells.append("")
    else:
        cells += ["(the first point: no neighbour)", "", "", "", "", ""]
    return "| " + " | ".join(cells) + " |"


def write(args, bounds, rows) -> None:
    command = "python benchmarks/bench_sweep_limits.py" + (
        "" if args.bounds is None else " --bounds " + " ".join(f"{b:g}" for b in bounds)
    )
    lines = [
        "# A torque-bound sweep of problem 1: cold start against neighbour start",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; flexbvp "
        f"{__version__}, Python {platform.python_version()}.",
        "",
        "Each point solved cold (`flexbvp.solve`) and then from the cold plan of the point "
        "above it (a sweep's neighbour start, `flexbvp/sweep/point.py`), one after the other in "
        "one process; times are this process's processor time (s). Route: `moved`, the limits "
        "moved from the neighbour's bound with the barriers at their final weight; `without "
        "limits first`, the problem without limits solved from the neighbour's plan, then the "
        "limits reached as in a cold solve.",
        "",
        "| bound (N m) | cold converged | cold cost | cold (s) | route | neighbour converged "
        "| neighbour cost | neighbour (s) | neighbour / cold | cost difference (relative) |",
        "|---|---|---|---|---|---|---|---|---|---|",
        *(_line(row) for row in rows),
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {args.out}", file=sys.stderr)


if __name__ == "__main__":
    sys.exit(main())
