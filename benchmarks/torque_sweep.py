"""Problem 1's cost against the bound on its joint-1 torque, down toward the edge at zero.

    python benchmarks/torque_sweep.py [OUT] [--workers 1] [--figure docs/figures/torque_sweep.png]
                                      [--no-solve]

Runs ``flexbvp sweep`` on the built-in sweep ``sweep-torque-limit`` (problem 1 with
``limits.torque[0]`` from a bound its optimum never reaches down to 0.14 % of its peak) into
``OUT`` (default ``torque-sweep-results``; a finished folder is not solved again, docs/sweep.md,
"Resumption"; ``--no-solve``: only read what it holds), then reads every finished point's
``summary.json`` and writes:

- the figure (``--figure``): the cost against the bound, the unconstrained optimum's cost as a
  line (the loosest point, whose limit must be slack), the direct method's optima at 0.8 and 0.6
  of the unconstrained peak (``tests/data/limits_reference.json``) as an independent check, the
  points that ended without a plan inside the bound marked apart, and the cost of the motion with
  ``tau_1`` held at zero (``benchmarks/unactuated_motion.py``): the edge of the feasible bounds
  is at zero (that motion keeps every bound), and the cost no bounded optimum can exceed;
- ``benchmarks/results/torque_sweep.md``: the table of every point.
"""

from __future__ import annotations

import argparse
import csv
import json
import os
import platform
import subprocess
import sys
import time
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import matplotlib.ticker  # noqa: E402
import matplotlib.transforms  # noqa: E402
from unactuated_motion import unactuated_motion  # noqa: E402

from flexbvp import __version__, build, load_example  # noqa: E402
from flexbvp.examples import example_text  # noqa: E402

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "torque_sweep.md"
FIGURE = ROOT / "docs" / "figures" / "torque_sweep.png"
REFERENCE = ROOT / "tests" / "data" / "limits_reference.json"
FIELD = "limits.torque[0]"
SWEEP = "sweep-torque-limit"


def run_sweep(out: Path, workers: int) -> tuple[int, float]:
    """``flexbvp sweep`` on the example into ``out``: its exit code and wall time."""
    out.parent.mkdir(parents=True, exist_ok=True)
    sweep_file = out.parent / f"{SWEEP}.yaml"
    sweep_file.write_text(example_text(SWEEP), encoding="utf-8")
    command = [sys.executable, "-m", "flexbvp", "sweep", str(sweep_file), "-o", str(out)]
    command += ["--workers", str(workers), "--no-plots"]
    start = time.perf_counter()
    code = subprocess.run(command, check=False).returncode
    return code, time.perf_counter() - start


def read_points(out: Path) -> list[dict]:
    """One record per finished point: its bound, outcome, cost and peak torque of joint 1."""
    with open(out / "results.csv", encoding="utf-8", newline="") as handle:
        rows = list(csv.DictReader(handle))
    points = []
    for row in rows:
        summary_file = out / "points" / row["point"] / "summary.json"
        summary = json.loads(summary_file.read_text(encoding="utf-8"))
        points.append(
            {
                "point": row["point"],
                "bound": float(row[FIELD]),
                "success": summary["success"],
                "message": summary["message"],
                "cost": summary["cost"]["total"],
                "peak": summary["metrics"]["max_abs_torque"][0],
                "solve_s": float(row["solver.time_s"]) if row["solver.time_s"] else None,
                "wall_s": float(row["wall_time_s"]) if row["wall_time_s"] else None,
                "start": row["start"],
            }
        )
    return sorted(points, key=lambda point: -point["bound"])


def direct_references() -> list[tuple[float, float, str]]:
    """The direct method's optima of problem 1 under a joint-1 torque bound: (bound, cost, case)."""
    cases = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]
    found = []
    for name, case in cases.items():
        torque = case["limits"]["torque"]
        if case["example"] == "paper-deflection" and torque and torque[1] is None:
            found.append((torque[0], case["cost"], name))
    return found


def draw(points: list[dict], figure_path: Path, unactuated) -> float:
    """The figure; returns the unconstrained cost it draws (the loosest point's).
    ``unactuated``: the :class:`unactuated_motion.UnactuatedMotion` of joint 1."""
    loosest = points[0]
    if not (loosest["success"] and loosest["peak"] < loosest["bound"]):
        raise SystemExit(f"the loosest point ({loosest['bound']} N m) is not a slack limit")
    unconstrained = loosest["cost"]
    solved = [p for p in points if p["success"]]
    failed = [p for p in points if not p["success"]]
    figure, axes = plt.subplots(figsize=(5.6, 3.6), dpi=100)
    axes.axhline(unconstrained, color="0.5", lw=1, ls="--", label="without the limit")
    axes.axvline(loosest["peak"], color="0.8", lw=1, ls=":", label="its peak |tau_1|")
    axes.axhline(
        unactuated.cost, color="C1", lw=1, ls="-.", label="tau_1 = 0 throughout (keeps every bound)"
    )
    axes.plot(
        [p["bound"] for p in solved],
        [p["cost"] for p in solved],
        "o-",
        color="C0",
        ms=4,
        label="flexbvp (converged)",
    )
    references = direct_references()
    axes.plot(
        [r[0] for r in references],
        [r[1] for r in references],
        "s",
        mfc="none",
        color="C2",
        ms=8,
        label="direct method (CasADi)",
    )
    if failed:
        # at the bottom, not at their cost: a plan outside its bound has no cost to compare
        axes.plot(
            [p["bound"] for p in failed],
            [0.04] * len(failed),
            "x",
            transform=matplotlib.transforms.blended_transform_factory(
                axes.transData, axes.transAxes
            ),
            color="C3",
            ms=8,
            mew=2,
            label="no plan within the bound (exit 1)",
        )
    axes.set_xscale("log")
    axes.set_yscale("log")
    ticks = [t for t in (0.1, 0.2, 0.5, 1, 2, 5, 10, 20, 50, 100) if t <= 1.5 * points[0]["bound"]]
    axes.set_xticks(ticks, [f"{t:g}" for t in ticks])
    axes.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    axes.set_xlabel("bound on |tau_1| (N m)")
    axes.set_ylabel("cost J1 + u^T R u")
    axes.set_title("problem 1: cost against the joint-1 torque bound", fontsize=10)
    axes.grid(True, which="both", alpha=0.3)
    axes.legend(fontsize=7, loc="lower left", bbox_to_anchor=(0.0, 0.1))
    figure.tight_layout()
    figure_path.parent.mkdir(parents=True, exist_ok=True)
    figure.savefig(figure_path)
    plt.close(figure)
    return unconstrained


def write_table(points, unconstrained, unactuated, command, code, wall, figure_path) -> None:
    when = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    lines = [
        "# Problem 1: cost against the bound on the joint-1 torque",
        "",
        f"`{command}`, {when}; "
        + (
            "the points finished in OUT so far, no solve in this run."
            if code is None
            else f"`flexbvp sweep` exit code {code}, {wall:.0f} s wall for the points solved in "
            "this run (0 if the folder was complete)."
        ),
        "",
        f"flexbvp {__version__}, Python {platform.python_version()}, {os.cpu_count()} CPUs "
        "(shared). The sweep `flexbvp example sweep-torque-limit`: problem 1 with "
        f"`{FIELD}` varied, every point from a cold start (`neighbours: false`). Figure: "
        f"`{figure_path.relative_to(ROOT) if figure_path.is_relative_to(ROOT) else figure_path}`.",
        "",
        f"Unconstrained optimum (the loosest point, its limit slack): cost {unconstrained:.10g}.",
        "",
        "The motion along the path with tau_1 held at zero (`python "
        "benchmarks/unactuated_motion.py`: the reduced dynamics with the control that makes "
        "tau_1 vanish, no optimisation) reaches tf, so it keeps every bound: no positive bound "
        "on joint 1 is too tight, the edge of the feasible bounds is at zero. Its cost, "
        f"{unactuated.cost:.10g} ({unactuated.cost / unconstrained:.1f} times the unconstrained "
        "optimum's), is one that no bounded optimum may exceed.",
        "",
        "| point | bound (N m) | converged | cost | cost / unconstrained | peak abs(tau_1) (N m) "
        "| solve (s) | point wall (s) | start | message |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for p in points:
        solve_s = f"{p['solve_s']:.1f}" if p["solve_s"] is not None else ""
        wall_s = f"{p['wall_s']:.1f}" if p["wall_s"] is not None else ""
        message = p["message"].replace("|", "\\|").replace("\n", " ")
        lines.append(
            f"| {p['point']} | {p['bound']:g} | {'yes' if p['success'] else 'no'} | "
            f"{p['cost']:.10g} | {p['cost'] / unconstrained:.4f} | {p['peak']:.6g} | {solve_s} | "
            f"{wall_s} | {p['start']} | {message} |"
        )
    lines += ["", "The direct method's optima (`tests/data/limits_reference.json`):", ""]
    lines += [
        "| case | bound (N m) | cost (Richardson) | flexbvp at that bound |",
        "|---|---|---|---|",
    ]
    by_bound = {round(p["bound"], 6): p for p in points}
    for bound, cost, name in direct_references():
        mine = by_bound.get(round(bound, 6))
        lines.append(
            f"| {name} | {bound:.6g} | {cost:.10g} | "
            f"{'' if mine is None else format(mine['cost'], '.10g')} |"
        )
    RESULTS.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("out", nargs="?", type=Path, default=Path("torque-sweep-results"))
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--figure", type=Path, default=FIGURE)
    parser.add_argument("--no-solve", action="store_true", help="only read OUT's finished points")
    args = parser.parse_args(argv)
    command = "python benchmarks/torque_sweep.py " + " ".join(argv or sys.argv[1:])
    code, wall = (None, 0.0) if args.no_solve else run_sweep(args.out.resolve(), args.workers)
    points = read_points(args.out)
    unactuated = unactuated_motion(build(load_example("paper-deflection")), joint=0)
    if not unactuated.exists:
        raise SystemExit(f"the motion with tau_1 = 0 ends at {unactuated.reached:g} s")
    unconstrained = draw(points, args.figure.resolve(), unactuated)
    write_table(
        points, unconstrained, unactuated, command.strip(), code, wall, args.figure.resolve()
    )
    print(f"wrote {args.figure} and {RESULTS}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
