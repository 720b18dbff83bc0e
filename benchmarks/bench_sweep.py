"""Wall time of a 32-point sweep on the local pool: 1 and 2 workers, neighbour or cold starts.

    python benchmarks/bench_sweep.py [--points 32] [--workers 1 2] [--sweeps tf initial]

Two sweeps of the paper's arm (docs/sweep.md), ``--points`` values each:

- ``tf`` (default): problem 2 with ``task.t_final`` from 1.8 to 2.6 s;
- ``initial``: the ``sweep-initial-configuration`` example (problem 1, theta2(0) projected)
  with theta1(0) from 0.9 to 1.4 rad. (Cold starts at the example's smallest angles take
  minutes, see benchmarks/README.md.)

Each is run by :func:`flexbvp.sweep.run_sweep` into a fresh folder (no figures), once per
number of workers, with neighbour starts and with every point cold (``--cold``). The wall time
is the whole run seen from the caller: the pool's start-up (fresh interpreters), every point's
solve and output folder, ``results.csv`` after each point. The code cache is warmed first (set-up,
not timed). A point that did not converge is counted, and the run is marked, not hidden. Writes
benchmarks/results/sweep.md.
"""

from __future__ import annotations

import argparse
import os
import platform
import statistics
import tempfile
import time
from pathlib import Path

from flexbvp import __version__
from flexbvp.config.yaml_io import parse_yaml_text
from flexbvp.examples import example_text
from flexbvp.planner import build
from flexbvp.sweep import parse_sweep, run_sweep, with_neighbours

RESULTS = Path(__file__).resolve().parent / "results" / "sweep.md"


def sweeps(points: int) -> dict:
    initial = parse_yaml_text(example_text("sweep-initial-configuration"))
    initial["vary"] = {"initial.theta[0]": {"start": 0.9, "stop": 1.4, "num": points}}
    tf = {
        "name": "tf",
        "base": "paper-joint-velocity",
        "vary": {"task.t_final": {"start": 1.8, "stop": 2.6, "num": points}},
    }
    return {
        "initial": parse_sweep(initial, ".", "sweep-initial-configuration"),
        "tf": parse_sweep(tf, ".", "tf"),
    }


def measure(sweep, workers: int, neighbours: bool) -> dict:
    with tempfile.TemporaryDirectory(prefix="bench-sweep-") as folder:
        started = time.perf_counter()
        done = run_sweep(
            with_neighbours(sweep, neighbours), Path(folder) / "out", workers=workers, plots=False
        )
        wall = time.perf_counter() - started
    warm = [float(r["wall_time_s"]) for r in done.rows if r.get("start") == "neighbour"]
    cold = [float(r["wall_time_s"]) for r in done.rows if str(r.get("start")).startswith("cold")]
    return {
        "workers": workers,
        "neighbours": neighbours,
        "wall": wall,
        "converged": done.converged,
        "total": done.total,
        "warm": len(warm),
        "warm_median": statistics.median(warm) if warm else float("nan"),
        "cold_median": statistics.median(cold) if cold else float("nan"),
        "fallbacks": sum(str(r.get("start")).startswith("cold (") for r in done.rows),
        "point_time": sum(float(r["wall_time_s"]) for r in done.rows if "wall_time_s" in r),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--points", type=int, default=32)
    parser.add_argument("--workers", type=int, nargs="+", default=[1, 2])
    parser.add_argument("--sweeps", nargs="+", choices=("tf", "initial"), default=["tf"])
    args = parser.parse_args(argv)
    chosen = {name: sweep for name, sweep in sweeps(args.points).items() if name in args.sweeps}
    for sweep in chosen.values():
        build(sweep.base)  # the code cache: set-up, not timed
    rows = []
    load_before = os.getloadavg()
    for name, sweep in chosen.items():
        base = None
        for workers in args.workers:
            for neighbours in (False, True):
                row = {"sweep": name, **measure(sweep, workers, neighbours)}
                base = base or row["wall"]
                row["speedup"] = base / row["wall"]
                rows.append(row)
                print(
                    f"{name}: {workers} worker(s), {'neighbour' if neighbours else 'cold'} starts: "
                    f"{row['wall']:.1f} s, {row['converged']}/{row['total']} converged, "
                    f"speed-up {row['speedup']:.2f}",
                    flush=True,
                )
    write(rows, args, (load_before, os.getloadavg()))


def _seconds(value: float) -> str:
    return "-" if value != value else f"{value:.2f} s"  # NaN: no such point


def write(rows: list[dict], args, loads) -> None:
    command = (
        f"python benchmarks/bench_sweep.py --points {args.points} --workers "
        f"{' '.join(map(str, args.workers))} --sweeps {' '.join(args.sweeps)}"
    )
    lines = [
        "# Sweeps on the local pool",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M')}; warm code cache, no figures.",
        "",
        f"Python {platform.python_version()} on {platform.platform()}, {os.cpu_count()} CPUs; "
        f"flexbvp {__version__}. Load average (1, 5, 15 min) before: "
        f"{', '.join(f'{v:.1f}' for v in loads[0])}; after: "
        f"{', '.join(f'{v:.1f}' for v in loads[1])}.",
        "",
        "Wall time of the whole run; speed-up against the same sweep on 1 worker with cold starts."
        " Point times are each point's whole time in its worker (solve and output folder).",
        "",
        "| sweep | workers | starts | wall | speed-up | converged | from a neighbour "
        "| median point, neighbour | median point, cold | cold after a failed neighbour start "
        "| sum of point times |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['sweep']} | {r['workers']} | {'neighbour' if r['neighbours'] else 'cold'} "
            f"| {r['wall']:.1f} s | {r['speedup']:.2f} | {r['converged']}/{r['total']} "
            f"| {r['warm']} | {_seconds(r['warm_median'])} | {_seconds(r['cold_median'])} "
            f"| {r['fallbacks']} | {r['point_time']:.1f} s |"
        )
    RESULTS.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"written {RESULTS}")


if __name__ == "__main__":
    main()
