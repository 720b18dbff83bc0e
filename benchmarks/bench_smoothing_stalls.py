"""Where the smoothing of a state limit stalls: this tree against an earlier commit.

    python benchmarks/bench_smoothing_stalls.py [--before COMMIT] [--cases NAME,...]
                                                [--resumes 0,1] [--output FILE.md]

(defaults: ``--before a7af205``, the commit before a continuation step after a failed Newton
started on the last solution's own mesh; the cases of :data:`CASES`; ``--resumes 0,1``;
``benchmarks/results/smoothing_stalls.md``.)

docs/solver.md ("Warm start and re-meshing", "Where the smoothing ends") says which smoothings
stalled short of ``eps = 1e-9`` and why. This is the measurement behind it. ``COMMIT`` is
checked out into a temporary git worktree (removed afterwards). Each case is solved by
``flexbvp.solve`` with default settings in a fresh Python process per tree, once for each
number of resumptions of a stalled smoothing (the module attribute ``SMOOTHING_RESUMES`` of
``flexbvp.search.limited`` and of ``flexbvp.search.timing_law``, where the tree has it, set in
that process before the solve; at ``COMMIT`` the minimum-time search had no resumption, so
there the number applies to the fixed-time search only).

Cases: ``p1-joint-rate1-2`` and ``p1-torque1-45-rate2-4`` (problem 1 under the limits of that
name in ``tests/data/limits_reference.json``, whose direct-method cost is the reference) and
``minimum-time`` (the example, against ``tests/data/min_time_reference.json``; 8 to 15 minutes
per solve, so it runs at the first number of ``--resumes`` only).

Per solve: whether it converged, the ``eps`` the smoothing reached (a smoothing that stalled
short of ``1e-9`` is made again to ``1e-7``: the reached value says which), the smallest
``eps`` of a converged smoothing step (where the first smoothing stopped), its steps in
``eps`` and how many of them failed, the cost (and ``t_final``) against the reference, and the
processor time of the process (its children included). Writes the Markdown table to
``--output`` and nothing else in the repository.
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
RESULTS = ROOT / "benchmarks" / "results" / "smoothing_stalls.md"
LIMITS_REFERENCE = ROOT / "tests" / "data" / "limits_reference.json"
MIN_TIME_REFERENCE = ROOT / "tests" / "data" / "min_time_reference.json"
BEFORE = "a7af205"
CASES = ("p1-joint-rate1-2", "p1-torque1-45-rate2-4", "minimum-time")
EXAMPLE_CASES = ("minimum-time",)  # a shipped example solved as it is, not problem 1 limited

# What each process runs: the tree under test alone on sys.path (PYTHONPATH). Its arguments: the
# case (its limits, or the example's name), the number of resumptions, the answer's file.
WORKER = """
import dataclasses, json, sys, time
from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
case, resumes, out = json.loads(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
for module in ("flexbvp.search.limited", "flexbvp.search.timing_law"):
    module = sys.modules.get(module) or __import__(module, fromlist=["_"])
    if hasattr(module, "SMOOTHING_RESUMES"):
        module.SMOOTHING_RESUMES = resumes
problem = load_example(case["example"])
if case.get("limits") is not None:
    def bounds(v):
        return None if v is None else tuple(tuple(b) if isinstance(b, list) else b for b in v)
    limits = Limits(**{kind: bounds(case["limits"].get(kind)) for kind in Limits.KINDS})
    problem = dataclasses.replace(problem, limits=limits)
wall = time.perf_counter()
solution = solve(problem)
wall = time.perf_counter() - wall
smoothing = solution.smoothing or {}
steps = [s for s in solution.stats.steps if s.get("phase") in ("eps", "smoothing")
         and "eps" in s.get("fields", {})]
converged = [s["fields"]["eps"] for s in steps if s["success"]]
json.dump({
    "success": bool(solution.success),
    "message": solution.message,
    "cost": float(solution.cost["total"]),
    "t_final": float(solution.t_final) if getattr(solution, "t_final", None) is not None else None,
    "reached": smoothing.get("reached"),
    "deepest": min(converged) if converged else None,
    "steps": len(steps),
    "failed": sum(not s["success"] for s in steps),
    "wall_s": wall,
}, open(out, "w"))
"""


def case_definition(name: str) -> dict:
    """What the worker builds ``name`` from, with its reference (cost, t_final, errors)."""
    if name in EXAMPLE_CASES:
        ref = json.loads(MIN_TIME_REFERENCE.read_text(encoding="utf-8"))
        return {
            "example": name,
            "limits": None,
            "cost": ref["cost"]["value"],
            "cost_error": ref["cost"]["error"],
            "t_final": ref["t_final"]["value"],
            "t_final_error": ref["t_final"]["error"],
            "file": str(MIN_TIME_REFERENCE.relative_to(ROOT)),
            "description": "the example, rest to rest along the paper's path",
        }
    case = json.loads(LIMITS_REFERENCE.read_text(encoding="utf-8"))["cases"][name]
    return {
        "example": case["example"],
        "limits": case["limits"],
        "cost": case["cost"],
        "cost_error": case["cost_error_estimate"],
        "t_final": None,
        "t_final_error": None,
        "file": str(LIMITS_REFERENCE.relative_to(ROOT)),
        "description": case["description"],
    }


def solve_in(tree: Path, case: dict, resumes: int, scratch: Path) -> dict:
    """The worker's answer for ``case`` with ``tree``'s flexbvp, and the process's time."""
    out = scratch / "answer.json"
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run = subprocess.run(
        [sys.executable, "-c", WORKER, json.dumps(case), str(resumes), str(out)],
        capture_output=True,
        text=True,
        cwd=scratch,
        env=env,
        check=False,
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if run.returncode != 0:
        raise RuntimeError(f"the worker for {case['example']} failed:\n{run.stderr[-3000:]}")
    answer = json.loads(out.read_text(encoding="utf-8"))
    answer["cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return answer


def _eps(value) -> str:
    return "-" if value is None else f"{value:.3g}"


def row(name: str, tree: str, resumes: int, case: dict, answer: dict) -> str:
    excess = (answer["cost"] - case["cost"]) / abs(case["cost"])
    timing = ""
    if case["t_final"] is not None and answer["t_final"] is not None:
        timing = f"{answer['t_final']:.8g} ({answer['t_final'] - case['t_final']:+.1e})"
    return (
        f"| {name} | {tree} | {resumes} | {'yes' if answer['success'] else 'no'} | "
        f"{_eps(answer['reached'])} | {_eps(answer['deepest'])} | {answer['steps']} | "
        f"{answer['failed']} | {answer['cost']:.10g} | {excess:+.2e} | {timing} | "
        f"{answer['cpu_s']:.0f} s |"
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=BEFORE, help="the earlier commit (a git revision)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    parser.add_argument("--resumes", default="0,1", help="comma-separated resumption counts")
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.cases.split(",") if n.strip()]
    unknown = [n for n in names if n not in CASES]
    if unknown:
        parser.error(f"unknown case(s) {', '.join(unknown)}; known: {', '.join(CASES)}")
    try:
        resumes = [int(v) for v in args.resumes.split(",") if v.strip()]
    except ValueError:
        parser.error(f"--resumes must be comma-separated integers (got {args.resumes!r})")
    if not resumes or min(resumes) < 0:
        parser.error("--resumes needs integers >= 0")
    head = subprocess.run(
        ["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"],
        capture_output=True,
        text=True,
        check=True,
    ).stdout.strip()
    command = " ".join(["python", "benchmarks/bench_smoothing_stalls.py", *(argv or sys.argv[1:])])
    started, load = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        earlier = scratch / "earlier"
        subprocess.run(
            ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(earlier)]
            + [args.before],
            check=True,
        )
        try:
            for name in names:
                case = case_definition(name)
                for count in resumes[:1] if name in EXAMPLE_CASES else resumes:
                    # the earlier tree first, then this one, case by case: both see the
                    # same machine
                    for label, tree in ((args.before, earlier), (head, ROOT)):
                        print(f"{name}, {label}, resumes {count} ...", file=sys.stderr, flush=True)
                        answer = solve_in(tree, case, count, scratch)
                        rows.append(row(name, label, count, case, answer))
                        print(rows[-1], file=sys.stderr, flush=True)
        finally:
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(earlier)],
                check=False,
            )
    references = sorted({case_definition(n)["file"] for n in names})
    lines = [
        f"# Where the smoothing of a state limit stalls: {head} against {args.before}",
        "",
        f"`{command}`, {started}; Python {platform.python_version()}, load average "
        f"{load:.1f} at the start (processor times indicative only; the eps columns are what "
        "the load does not change). Each solve is `flexbvp.solve` with default settings in a "
        "fresh process per tree; resumes: `SMOOTHING_RESUMES` of the fixed-time (and, where "
        "the tree has it, the minimum-time) search. reached: the eps the smoothing reached "
        "(short of 1e-9 the smoothing is made again to 1e-7); deepest: the smallest eps of a "
        "converged smoothing step; steps, failed: its steps in eps (all smoothings of the "
        "solve). excess: (cost - reference) / reference; t_final against the reference's "
        f"(references: {', '.join(f'`{r}`' for r in references)}).",
        "",
        "| case | tree | resumes | converged | reached | deepest | steps | failed | cost | "
        "excess | t_final (s) | processor time |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
        *rows,
        "",
    ]
    text = "\n".join(lines)
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
