"""Problem 1 under bounds on the elbow's torque: this tree against an earlier commit.

    python benchmarks/bench_joint2_limits.py [--bounds 0.5,0.3,0.25,0.2] [--against COMMIT]
                                             [--timeout 600] [--out FILE]
                                             [--polish-scale round-off|auto]

Problem 1 (``paper-deflection``) with ``limits.torque: [null, B]`` (``|tau_2| <= B`` N m; the
unconstrained optimum peaks at 0.926 N m on joint 2, the feasible edge lies near 0.18 N m,
benchmarks/results/joint2_edge.md), each bound solved cold by ``flexbvp.solve`` with default
settings in a fresh Python process, by this tree and, with ``--against``, by ``COMMIT``'s tree
(``git archive`` into a temporary folder, removed afterwards), the two alternated bound by
bound, both on the shared generated-code cache (warmed by an untimed solve without limits
first). A process still running after ``--timeout`` seconds of wall time is stopped; its
row says so. Per solve: the processor time of the whole process (user + system, from the
operating system's accounting of the child, so it counts a stopped process too), whether it
converged, the eps the smoothing reached, the cost and its difference from the direct
method's Richardson value in ``tests/data/limits_reference.json`` (cases ``p1-torque2-B``,
``benchmarks/bench_limits.py``), the largest ``|tau_2| - B`` on the mesh and 4001 samples, the
final mesh's nodes, the nodes summed over every solve of the search (``stats.steps``) and the
solves per phase.

``--polish-scale auto``: the smoothing's polish tests the residual with the auto scale alone,
not raised by ``flexbvp.solvers.smoothing.round_off_scale`` (whether a case needs it).

Written to ``benchmarks/results/joint2_limits.md`` by default (``--out``).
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

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "joint2_limits.md"
REFERENCE = ROOT / "tests" / "data" / "limits_reference.json"

# What each process runs (its tree first on the path): one cold solve, a JSON line.
WORKER = """
import dataclasses, json, sys
import numpy as np
if sys.argv[2:] == ["auto"]:  # the polish with the auto scale alone (--polish-scale auto)
    import flexbvp.solvers.smoothing as smoothing
    from flexbvp.solvers.continuation_records import auto_scale
    smoothing.round_off_scale = lambda bvp, t, y, tol: auto_scale(y)
from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
bound = float(sys.argv[1])
problem = dataclasses.replace(load_example("paper-deflection"), limits=Limits(torque=(None, bound)))
solution = solve(problem)
peak = max(float(np.max(np.abs(p["tau"][1]))) for p in (solution.evaluate(solution.mesh),
                                                         solution.samples))
phases = {}
for step in solution.stats.steps:
    phase = step.get("phase", "without limits")
    phases[phase] = phases.get(phase, 0) + 1
smoothing = solution.smoothing or {}
print(json.dumps({
    "success": bool(solution.success), "message": solution.message,
    "cost": float(solution.cost["total"]), "excess": peak - bound,
    "eps": smoothing.get("reached"), "nodes": int(solution.stats.nodes),
    "nodes_solved": int(sum(step["nodes"] for step in solution.stats.steps)),
    "phases": phases,
}))
"""

WARM = """
from flexbvp import load_example, solve
solve(load_example("paper-deflection"))
"""


def run(tree: Path, code: str, args: list[str], timeout: float) -> tuple[dict | None, float]:
    """``code`` in a fresh process of ``tree``: its JSON answer (None when stopped or failed)
    and the processor time it used."""
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    process = subprocess.Popen(
        [sys.executable, "-P", "-c", code, *args],
        cwd=tree,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        out, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        out = None
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    seconds = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if out is None or process.returncode != 0:
        return None, seconds
    lines = [line for line in out.splitlines() if line.startswith("{")]
    return (json.loads(lines[-1]) if lines else None), seconds


def reference_costs() -> dict[float, float]:
    cases = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]
    return {
        float(case["limits"]["torque"][1]): case["cost"]
        for name, case in cases.items()
        if name.startswith("p1-torque2-") and case.get("success")
    }


def row(
    tree_name: str,
    bound: float,
    answer: dict | None,
    seconds: float,
    timeout: float,
    reference: float | None,
) -> str:
    if answer is None:
        return (
            f"| {bound:g} | {tree_name} | stopped after {timeout:g} s (or crashed) | "
            f"{seconds:.1f} |  |  |  |  |  |  |  |"
        )
    versus = "" if reference is None else f"{answer['cost'] / reference - 1:.1e}"
    phases = ", ".join(f"{k} {v}" for k, v in answer["phases"].items())
    eps = "" if answer["eps"] is None else f"{answer['eps']:g}"
    return (
        f"| {bound:g} | {tree_name} | {'yes' if answer['success'] else 'no'} | {seconds:.1f} | "
        f"{eps} | {answer['cost']:.10g} | {versus} | {answer['excess']:.1e} | "
        f"{answer['nodes']} | {answer['nodes_solved']} | {phases} |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounds", default="0.5,0.3,0.25,0.2")
    parser.add_argument("--against", default=None, help="an earlier commit to compare with")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall seconds per solve")
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument(
        "--polish-scale",
        choices=("round-off", "auto"),
        default="round-off",
        help="the smoothing polish's scale: round_off_scale (the default) or the auto scale",
    )
    args = parser.parse_args(argv)
    bounds = [float(b) for b in args.bounds.split(",") if b.strip()]
    references = reference_costs()
    trees: list[tuple[str, Path]] = []
    with tempfile.TemporaryDirectory() as scratch:
        if args.against:
            earlier = Path(scratch) / "earlier"
            earlier.mkdir()
            archive = subprocess.run(
                ["git", "-C", str(ROOT), "archive", args.against],
                check=True,
                capture_output=True,
            ).stdout
            subprocess.run(["tar", "-x", "-C", str(earlier)], input=archive, check=True)
            trees.append((f"`{args.against}`", earlier))
        trees.append(("this tree", ROOT))
        for _, tree in trees:
            run(tree, WARM, [], args.timeout)
        rows = []
        for bound in bounds:
            for name, tree in trees:
                extra = ["auto"] if args.polish_scale == "auto" else []
                answer, seconds = run(tree, WORKER, [str(bound), *extra], args.timeout)
                rows.append(row(name, bound, answer, seconds, args.timeout, references.get(bound)))
                print(rows[-1], flush=True)
    command = "python benchmarks/bench_joint2_limits.py " + " ".join(argv or sys.argv[1:])
    text = "\n".join(
        [
            "# Problem 1 under bounds on the elbow's torque (|tau_2| <= B)",
            "",
            f"`{command.strip()}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
            f"Python {platform.python_version()}.",
            "",
            "Each row one cold `flexbvp.solve` in a fresh process (default settings). Processor "
            "time: the whole process, user + system. Cost against the direct method: "
            "the Richardson value of `tests/data/limits_reference.json` (`p1-torque2-B`). "
            "Nodes solved: summed over every solve of the search.",
            "",
            "| bound (N m) | tree | converged | processor time (s) | eps reached | cost | "
            "cost vs direct (relative) | largest abs(tau_2) - B (N m) | final nodes | "
            "nodes solved | solves per phase |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
        ]
    )
    Path(args.out).write_text(text, encoding="utf-8")
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
