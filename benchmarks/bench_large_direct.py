"""The three-link joint-velocity optimum: flexbvp against a direct transcription, in one run.

    python benchmarks/bench_large_direct.py [--intervals 800,1600] [--rounds 1]
                                            [--method auto] [--output FILE]

(default output: benchmarks/results/large_direct.md). Needs the optional extra ``bench``
(CasADi): ``pip install -e ".[bench]"``; without it the script says so and exits 2.

The problem is the ``three-link-1e-6`` example (a rigid link and two strips of two modes, the
tip on a circle, 28-component boundary problem) with the objective
``{kind: joint_velocity, R: 1e-6}`` at the example's ``tol: 1e-6``. Two solvers of it, each in
a fresh process on the warm code cache, alternating in every round:

- **flexbvp**: ``flexbvp.solve`` with the problem's settings and ``solver.method`` from
  ``--method`` (default the problem file's, ``auto``), the model built beforehand (not timed):
  the whole search, its forked direct start included.
- **Direct transcription**: ``DirectProblem`` of ``benchmarks/direct_casadi.py`` (CasADi +
  IPOPT, Hermite-Simpson on the mesh graded towards both ends) on each mesh of ``--intervals``,
  the NLP's build and IPOPT's solve timed apart, for each model of ``--models``:
  ``kinematics`` (the joint-velocity cost weighs the joints alone and the task involves them
  alone, so the optimum is that of the kinematics, and only that is transcribed) and ``full``
  (the elastic coordinates and the full dynamics kept, ``full_model=True``: the same arm as
  flexbvp's 28-component boundary problem, whose elastic states do not change the optimum).
  Its cost converges like ``h^4``, and the Richardson extrapolation of the last two meshes
  (``J_fine + (J_fine - J_coarse) / 15``, meshes in a ratio of 2) is the direct method's
  estimate of the optimum at the accuracy of flexbvp's ``tol``; with three meshes or more the
  observed order is shown as well.

Each side's processor time is its process's user + system time over the timed part (the
children's included: flexbvp's forked start), measured in the process by ``getrusage``; the
direct method's total is that of every mesh, as one pays it to reach the extrapolated cost. The
comparison row sets flexbvp's processor time against it, and flexbvp's cost against the
extrapolated one. Wall times are shown as well; on a shared machine they say little.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import resource
import statistics
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "large_direct.md"
EXAMPLE = "three-link-1e-6"
OBJECTIVE = {"kind": "joint_velocity", "R": 1.0e-6}
#: Hermite-Simpson's order in the cost, for the extrapolation.
ORDER = 4


def the_problem():
    """The three-link arm's joint-velocity problem (module docstring)."""
    from flexbvp import load_example, parse_problem

    document = load_example(EXAMPLE).to_dict()
    document["objective"] = dict(OBJECTIVE)
    return parse_problem(document, source=f"{EXAMPLE} with objective {OBJECTIVE}")


def _processor_seconds() -> float:
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def run_flexbvp(method: str | None) -> dict:
    """One flexbvp solve (in this process), as a record."""
    from flexbvp import build, solve

    problem = the_problem()
    planning = build(problem)  # the model and its code: not timed
    cpu, wall = _processor_seconds(), time.perf_counter()
    solution = solve(problem, method=method, planning=planning)
    wall, cpu = time.perf_counter() - wall, _processor_seconds() - cpu
    return {
        "side": "flexbvp",
        "success": bool(solution.success),
        "message": solution.message,
        "method": solution.stats.method,
        "nodes": int(solution.stats.nodes),
        "cost": float(solution.cost["total"]),
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def run_direct(intervals: int, full_model: bool) -> dict:
    """One direct transcription on ``intervals`` intervals (in this process), as a record."""
    sys.path.insert(0, str(HERE))
    from direct_casadi import ChainArm, DirectProblem, _require_casadi

    ca = _require_casadi("bench_large_direct.py")
    problem = the_problem()
    cpu, wall = _processor_seconds(), time.perf_counter()
    direct = DirectProblem(ca, ChainArm(ca, problem), problem, intervals, full_model=full_model)
    build_wall, build_cpu = time.perf_counter() - wall, _processor_seconds() - cpu
    cpu, wall = _processor_seconds(), time.perf_counter()
    result = direct.solve()
    wall, cpu = time.perf_counter() - wall, _processor_seconds() - cpu
    return {
        "side": f"direct, {'full model' if full_model else 'kinematics'}, {intervals}",
        "model": "full" if full_model else "kinematics",
        "intervals": intervals,
        "success": bool(result["success"]),
        "message": result["status"],
        "iterations": result["iterations"],
        "cost": float(result["cost"]),
        "build_wall_s": build_wall,
        "build_cpu_s": build_cpu,
        "wall_s": wall,
        "cpu_s": cpu,
        "peak_rss_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
    }


def _in_a_process(argv: list[str], progress) -> dict:
    """Run this script's ``--side`` in a fresh Python process and read its record."""
    command = [sys.executable, str(Path(__file__).resolve()), *argv]
    done = subprocess.run(command, capture_output=True, text=True, cwd=ROOT, check=False)
    if done.returncode != 0:
        progress(done.stderr[-2000:])
        return {"side": " ".join(argv), "success": False, "message": f"exit {done.returncode}"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def richardson(coarse: float, fine: float, order: int = ORDER) -> float:
    """The extrapolated cost of two meshes in a ratio of 2 (module docstring)."""
    return fine + (fine - coarse) / (2**order - 1)


def observed_order(costs: list[float]) -> float | None:
    """The order the last three costs (meshes in ratios of 2) show, or None."""
    if len(costs) < 3:
        return None
    a, b, c = costs[-3:]
    if b == c or (a - b) / (b - c) <= 0:
        return None
    return math.log2((a - b) / (b - c))


def _fmt(seconds: float | None) -> str:
    return "–" if seconds is None else f"{seconds:.1f} s"


def report(rounds: list[list[dict]], intervals: list[int], models: list[str], command: str) -> str:
    """The markdown table of every round, and the comparison of the medians."""
    lines = [
        "# The three-link joint-velocity optimum: flexbvp and a direct transcription",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M', time.gmtime())} UTC; Python "
        f"{platform.python_version()}, {_cpus()} CPUs, load average "
        f"{_load():.1f} at the end; each solve in its own process, alternating (module "
        "docstring of `benchmarks/bench_large_direct.py`).",
        "",
        "| round | solver | result | cost | processor time | wall time | peak memory |",
        "|---|---|---|---|---|---|---|",
    ]
    for number, records in enumerate(rounds, start=1):
        for record in records:
            if not record.get("success"):
                outcome = f"failed: {record.get('message', '')}"
            elif record["side"] == "flexbvp":
                outcome = f"converged ({record['method']}), {record['nodes']} nodes"
            else:
                outcome = (
                    f"{record['iterations']} iterations; NLP built in "
                    f"{_fmt(record['build_cpu_s'])} of processor time"
                )
            cost = f"{record['cost']!r}" if record.get("success") else "–"
            cpu = record.get("cpu_s", 0.0) + record.get("build_cpu_s", 0.0)
            wall = record.get("wall_s", 0.0) + record.get("build_wall_s", 0.0)
            lines.append(
                f"| {number} | {record['side']} | {outcome} | {cost} | {_fmt(cpu)} | "
                f"{_fmt(wall)} | {record.get('peak_rss_mb', 0):.0f} MB |"
            )
    for model in models:
        shown = "full model" if model == "full" else "kinematics"
        lines += ["", f"**Against the direct transcription of the {shown}**", ""]
        lines += comparison(rounds, intervals, model)
    return "\n".join(lines) + "\n"


def comparison(rounds: list[list[dict]], intervals: list[int], model: str) -> list[str]:
    """Medians over the rounds: flexbvp's processor time and cost against the direct
    method's on ``model``, whose time is the sum over its meshes and whose cost is
    extrapolated."""
    pairs = []
    for records in rounds:
        direct = [r for r in records[1:] if r.get("model", model) == model]
        if records[0].get("success") and direct and all(r.get("success") for r in direct):
            pairs.append((records[0], direct))
    if not pairs:
        return ["No round in which flexbvp and every direct solve succeeded: no comparison."]

    def total(records):
        return sum(r["cpu_s"] + r.get("build_cpu_s", 0.0) for r in records)

    costs = [d["cost"] for d in pairs[0][1]]
    extrapolated = richardson(costs[-2], costs[-1]) if len(costs) >= 2 else costs[-1]
    order = observed_order(costs)
    first = pairs[0][0]
    cost = first["cost"]
    flexbvp_cpu = statistics.median(f["cpu_s"] for f, _ in pairs)
    direct_cpu = statistics.median(total(d) for _, d in pairs)
    meshes = " and ".join(str(n) for n in intervals)
    return [
        f"Direct costs on {meshes} intervals: "
        + ", ".join(f"{c!r}" for c in costs)
        + f"; extrapolated (order {ORDER}, last two meshes): {extrapolated!r}"
        + ("" if order is None else f"; observed order {order:.2f}")
        + ".",
        "",
        "| | processor time (median) | cost | relative to the extrapolated cost |",
        "|---|---|---|---|",
        f"| flexbvp ({first['method']}, {first['nodes']} nodes) | {_fmt(flexbvp_cpu)} | "
        f"{cost!r} | {abs(cost - extrapolated) / abs(extrapolated):.1e} |",
        f"| direct ({model}), {meshes} intervals, extrapolated | {_fmt(direct_cpu)} | "
        f"{extrapolated!r} | – |",
        "",
        f"flexbvp / direct processor time: {flexbvp_cpu / direct_cpu:.2f}.",
    ]


def _cpus() -> int:
    import os

    return os.cpu_count() or 0


def _load() -> float:
    import os

    return os.getloadavg()[0]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--intervals", default="800,1600", help="comma-separated mesh sizes")
    parser.add_argument("--rounds", type=int, default=1, help="rounds of all solves")
    parser.add_argument("--method", default=None, help="flexbvp's solver.method")
    parser.add_argument(
        "--models", default="kinematics,full", help="the direct models: kinematics, full"
    )
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    parser.add_argument("--side", default=None, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.side is not None:  # a child process: one solve, its record on stdout
        if args.side == "flexbvp":
            record = run_flexbvp(args.method)
        else:
            model, intervals = args.side.split(":")
            record = run_direct(int(intervals), model == "full")
        print(json.dumps(record))
        return 0
    try:
        intervals = [int(v) for v in args.intervals.split(",") if v.strip()]
    except ValueError:
        parser.error(f"--intervals must be comma-separated integers (got {args.intervals!r})")
    if not intervals or min(intervals) < 2 or args.rounds < 1:
        parser.error("--intervals needs sizes of at least 2 and --rounds at least 1")
    models = [m.strip() for m in args.models.split(",") if m.strip()]
    if not models or not set(models) <= {"kinematics", "full"}:
        parser.error(f"--models takes kinematics and full (got {args.models!r})")
    sys.path.insert(0, str(HERE))
    from direct_casadi import _require_casadi

    _require_casadi("bench_large_direct.py")

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    method = [] if args.method is None else ["--method", args.method]
    rounds = []
    for number in range(1, args.rounds + 1):
        records = []
        for side in ["flexbvp", *(f"{m}:{n}" for m in models for n in intervals)]:
            progress(f"round {number}: {side} ...")
            record = _in_a_process(
                ["--side", side, *(method if side == "flexbvp" else [])], progress
            )
            progress(f"round {number}: {side}: {json.dumps(record)}")
            records.append(record)
        rounds.append(records)
    command = "python benchmarks/bench_large_direct.py" + (
        "" if argv is None and len(sys.argv) == 1 else " " + " ".join(argv or sys.argv[1:])
    )
    text = report(rounds, intervals, models, command)
    Path(args.output).parent.mkdir(parents=True, exist_ok=True)
    Path(args.output).write_text(text, encoding="utf-8")
    progress(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
