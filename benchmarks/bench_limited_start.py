"""How a bounded problem reaches its limits: the direct start against the walk in the limits.

    python benchmarks/bench_limited_start.py [--bounds 0.8p,0.6p,2] [--repeats 1] [--out FILE]

Problem 1 (``paper-deflection``) with ``limits.torque`` on joint 1, the joint of larger peak
torque, at each bound (``0.8p``: 0.8 of the unconstrained optimum's peak as
``tests/data/limits_reference.json`` records it; a plain number: N m). Each bound is solved
cold by ``flexbvp.solve`` once per start of :data:`flexbvp.search.limited.START` (``walk``: the
continuation in the limit values; ``direct``: the limited direct optimum as the start), each
solve in a fresh process, the two starts alternated, so that both see the same generated code
cache and machine. Per solve: the processor time of ``flexbvp.solve`` in that process, whether
it converged, its cost, the largest torque against the bound (on the mesh and the uniform
samples), and the steps of each phase. The table also gives the two final costs' relative
difference and, where the reference file has the bound, the difference from the CasADi
direct method's Richardson cost (``benchmarks/bench_limits.py``).

Written to ``benchmarks/results/limited_start.md`` by default (``--out``).
"""

from __future__ import annotations

import argparse
import json
import platform
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "limited_start.md"
REFERENCE = ROOT / "tests" / "data" / "limits_reference.json"
STARTS = ("walk", "direct")


def reference_cases() -> dict:
    """``{fraction: case}`` of the reference file's torque cases on problem 1."""
    cases = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]
    return {
        case["bound_from"]["fraction"]: case
        for name, case in cases.items()
        if name.startswith("p1-torque-")
    }


def bound_of(text: str) -> tuple[float, dict | None]:
    """The bound (N m) a ``--bounds`` item names, and the reference case it is, if any."""
    if text.endswith("p"):
        case = reference_cases()[float(text[:-1])]
        return float(case["limits"]["torque"][0]), case
    bound = float(text)
    match = [c for c in reference_cases().values() if abs(c["limits"]["torque"][0] - bound) < 1e-9]
    return bound, (match[0] if match else None)


def solve_once(bound: float, start: str) -> dict:
    """One cold solve in this process (the child's job)."""
    import dataclasses

    import numpy as np

    import flexbvp.search.limited as limited
    from flexbvp import load_example, solve
    from flexbvp.config.schema import Limits

    limited.START = start
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(bound, None))
    )
    began = time.process_time()
    solution = solve(problem)
    seconds = time.process_time() - began
    peak = max(
        float(np.max(np.abs(points["tau"][0])))
        for points in (solution.evaluate(solution.mesh), solution.samples)
    )
    phases: dict[str, int] = {}
    for step in solution.stats.steps:
        phase = step.get("phase", "without limits")
        phases[phase] = phases.get(phase, 0) + 1
    return {
        "start": start,
        "bound": bound,
        "success": bool(solution.success),
        "message": solution.message,
        "cost": float(solution.cost["total"]),
        "process_time_s": seconds,
        "peak_torque": peak,
        "excess": peak - bound,
        "reached_eps": (solution.smoothing or {}).get("reached"),
        "steps": phases,
    }


def run_child(bound: float, start: str) -> dict:
    command = [sys.executable, __file__, "--child", repr(bound), start]
    done = subprocess.run(command, capture_output=True, text=True, check=False)
    if done.returncode != 0:
        return {"start": start, "bound": bound, "success": False, "message": done.stderr[-400:]}
    return json.loads(done.stdout.strip().splitlines()[-1])


def _cell(value, fmt: str) -> str:
    return "" if value is None else format(value, fmt)


def table(rows: list[dict], references: dict) -> list[str]:
    lines = [
        "| bound (N m) | start | converged | processor time (s) | cost | cost vs walk "
        "(relative) | cost vs CasADi (relative) | largest abs(tau_1) - bound (N m) | eps reached "
        "| steps per phase |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    walk = {r["bound"]: r for r in rows if r["start"] == "walk" and r.get("success")}
    for row in rows:
        bound = row["bound"]
        if not row.get("success"):
            lines.append(f"| {bound:.6g} | {row['start']} | no | | | | | | | {row['message']} |")
            continue
        versus = None
        if bound in walk:
            versus = (row["cost"] - walk[bound]["cost"]) / walk[bound]["cost"]
        ref = references.get(bound)
        casadi = None if ref is None else (row["cost"] - ref["cost"]) / ref["cost"]
        steps = ", ".join(f"{k} {v}" for k, v in row["steps"].items())
        lines.append(
            f"| {bound:.6g} | {row['start']} | yes | {row['process_time_s']:.1f} | "
            f"{row['cost']:.10g} | {_cell(versus, '.1e')} | {_cell(casadi, '.1e')} | "
            f"{row['excess']:.1e} | {_cell(row['reached_eps'], '.0e')} | {steps} |"
        )
    return lines


def ratios(rows: list[dict]) -> list[str]:
    """Per bound: the direct start's processor time over the walk's, per repeat."""
    out = []
    bounds = sorted({r["bound"] for r in rows}, reverse=True)
    for bound in bounds:
        walk = [r for r in rows if r["bound"] == bound and r["start"] == "walk"]
        direct = [r for r in rows if r["bound"] == bound and r["start"] == "direct"]
        pairs = [
            f"{d['process_time_s'] / w['process_time_s']:.2f}"
            for w, d in zip(walk, direct, strict=False)
            if w.get("success") and d.get("success")
        ]
        out.append(f"- {bound:.6g} N m: direct / walk = {', '.join(pairs) or 'n/a'}")
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounds", default="0.8p,0.6p,2")
    parser.add_argument("--repeats", type=int, default=1)
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--child", nargs=2, metavar=("BOUND", "START"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        print(json.dumps(solve_once(float(args.child[0]), args.child[1])))
        return 0
    command = "python benchmarks/bench_limited_start.py " + " ".join(
        sys.argv[1:] if argv is None else argv
    )
    rows, references = [], {}
    for text in args.bounds.split(","):
        bound, case = bound_of(text.strip())
        if case is not None:
            references[bound] = case
        for _ in range(args.repeats):
            for start in STARTS:
                row = run_child(bound, start)
                rows.append(row)
                print(json.dumps(row), flush=True)
    lines = [
        "# Limits reached by the direct start or by the walk in the limit values",
        "",
        f"`{command.strip()}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; Python "
        f"{platform.python_version()}.",
        "",
        "Problem 1 with `limits.torque` on joint 1 (its unconstrained peak 70.16 N m), each row "
        "one cold `flexbvp.solve` in a fresh process, `flexbvp.search.limited.START` set to the "
        "row's start; the two starts alternated. Processor time of the solve (the load of a "
        "shared machine changes it less than the wall time). CasADi: the Richardson cost of "
        "`tests/data/limits_reference.json` (Hermite-Simpson, 800 and 1600 intervals).",
        "",
        *table(rows, references),
        "",
        "Processor time, direct start over walk:",
        "",
        *ratios(rows),
        "",
    ]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(lines), encoding="utf-8")
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
