"""Limits too tight for the search: the command line's answer and its processor time.

    python benchmarks/bench_least_violation.py [--tree DIR ...] [--out FILE]

Each case is problem 1 (``paper-deflection-torque-limited`` with its ``limits:`` replaced) solved
by ``flexbvp solve`` in a fresh process, once per source tree given (``--tree``, default this
one; another checkout of flexbvp, e.g. the commit before, compares the two), the trees
alternated case by case so that both see the same machine and generated-code cache. Per solve:
the exit code, the processor time of the process (user + system, ``resource.getrusage`` of the
child), the cost, each limit's largest value at the mesh nodes against its bound, and which plan
``summary.json["limits"]["plan"]`` says was written.

Cases: ``|tau_1| <= 0.1`` N m (the example sweep's last point), ``|theta_dot_i| <= 0.01``
rad/s (no motion follows the path: tests/test_limits_infeasible.py) and ``|tau_2| <= 0.05`` N m
(below the elbow torque's feasible edge near 0.18 N m: benchmarks/results/joint2_edge.md).
``--case NAME`` (repeated) runs only those.

Written to ``benchmarks/results/least_violation.md`` by default (``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import yaml

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "least_violation.md"
CASES = {
    "torque 0.1 N m": {"torque": [0.1, None]},
    "joint rates 0.01 rad/s": {"joint_velocity": [0.01, 0.01]},
    "torque 2 0.05 N m": {"torque": [None, 0.05]},
}


def problem_text(tree: Path, limits: dict) -> str:
    """The example of ``tree`` with ``limits``."""
    sys.path.insert(0, str(tree))
    try:
        from flexbvp.examples import example_text
    finally:
        sys.path.pop(0)
    document = yaml.safe_load(example_text("paper-deflection-torque-limited"))
    document["limits"] = limits
    return yaml.safe_dump(document)


def solve_once(tree: Path, text: str, folder: Path) -> dict:
    """``flexbvp solve`` of ``text`` with ``tree``'s flexbvp, in a fresh process."""
    path = folder / "problem.yaml"
    path.write_text(text, encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run = subprocess.run(
        [sys.executable, "-m", "flexbvp", "solve", str(path), "-o", "out", "--no-plots"],
        capture_output=True,
        text=True,
        cwd=folder,
        env=env,
        check=False,
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    summary = json.loads((folder / "out" / "summary.json").read_text(encoding="utf-8"))
    limits = summary.get("limits") or {}
    peaks = [
        f"{item['name']} {max(abs(item['max_at_nodes']), abs(item['min_at_nodes'])):.6g} "
        f"(bound {max(abs(b) for b in item['bound'] if b is not None):.6g})"
        for item in limits.get("items", [])
    ]
    plan = limits.get("plan") or {}
    return {
        "exit": run.returncode,
        "cpu": cpu,
        "cost": summary["cost"]["total"],
        "peaks": "; ".join(peaks),
        "plan": plan.get("kind", "asked limits met" if summary["success"] else "-")
        + (f" ({plan['direct_plan']})" if "direct_plan" in plan else ""),
        "message": summary["message"],
    }


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--tree", action="append", type=Path, help="a flexbvp source tree")
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--case", action="append", choices=sorted(CASES), help="only this case")
    args = parser.parse_args(argv)
    trees = args.tree or [ROOT]
    rows = []
    for name, limits in CASES.items():
        if args.case and name not in args.case:
            continue
        for tree in trees:
            with tempfile.TemporaryDirectory() as folder:
                result = solve_once(tree, problem_text(tree, limits), Path(folder))
            rows.append((name, tree, result))
            print(name, tree, result["exit"], f"{result['cpu']:.1f} s", flush=True)
    lines = [
        "# Limits too tight for the search: the command line's answer",
        "",
        "`python benchmarks/bench_least_violation.py "
        + " ".join(f"--tree {tree}" for tree in args.tree or [])
        + "".join(f" --case '{name}'" for name in args.case or [])
        + f"`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; Python "
        f"{platform.python_version()}, {os.cpu_count()} CPUs.",
        "",
        "| case | tree | exit | processor time (s) | cost | largest at the nodes | plan "
        "| message |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for name, tree, r in rows:
        lines.append(
            f"| {name} | `{tree}` | {r['exit']} | {r['cpu']:.1f} | {r['cost']:.10g} | "
            f"{r['peaks']} | {r['plan']} | {r['message']} |"
        )
    args.out.write_text("\n".join(lines) + "\n", encoding="utf-8")
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
