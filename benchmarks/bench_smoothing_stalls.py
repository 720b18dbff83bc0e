"""Where the smoothing of a state limit stalls: this tree against an earlier commit.

    python benchmarks/bench_smoothing_stalls.py [--before COMMIT] [--cases NAME,...]
                                                [--resumes 0,1] [--probe COMMIT,...]
                                                [--output FILE.md]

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

Then why the earlier trees stalled (``--probe``, default :data:`PROBED`): for each case but the
example, each probed tree's smoothing without resumption, and at its stall the plan it stalled
at solved at ``eps / 1.04``, ``/ 1.2``, ``/ 2`` and ``/ 10`` from four first guesses (its own
mesh or the coarsened one that tree's driver gave a step after a success, each plain or with
the secant prediction).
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
# the probed trees: the commit before the own-mesh rule and the one whose rule kept the own mesh
# for the retreat only (the step right after a failure)
PROBED = ("a7af205", "328bb67")
CASES = ("p1-joint-rate1-2", "p1-torque1-45-rate2-4", "minimum-time")
EXAMPLE_CASES = ("minimum-time",)  # a shipped example solved as it is, not problem 1 limited

# What each process runs: the tree under test alone on sys.path (PYTHONPATH). Its arguments: the
# case (its limits, or the example's name), the number of resumptions, the answer's file.
# Both workers' first lines: the case's problem (its example with the case's limits, the bound
# numbers as written), built by the tree under test.
PROBLEM_OF = """
import dataclasses, json, sys, time
from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
def problem_of(case):
    problem = load_example(case["example"])
    if case.get("limits") is None:
        return problem
    def bounds(v):
        return None if v is None else tuple(tuple(b) if isinstance(b, list) else b for b in v)
    limits = Limits(**{kind: bounds(case["limits"].get(kind)) for kind in Limits.KINDS})
    return dataclasses.replace(problem, limits=limits)
"""
WORKER = (
    PROBLEM_OF
    + """
case, resumes, out = json.loads(sys.argv[1]), int(sys.argv[2]), sys.argv[3]
for module in ("flexbvp.search.limited", "flexbvp.search.timing_law"):
    module = sys.modules.get(module) or __import__(module, fromlist=["_"])
    if hasattr(module, "SMOOTHING_RESUMES"):
        module.SMOOTHING_RESUMES = resumes
problem = problem_of(case)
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
)


# The probe, run by a probed tree (where every step after a success is re-meshed) without
# resumption: where the smoothing stalls, the plan it stalled at is solved at smaller eps from
# four first guesses, its own mesh or the one ``coarsen`` gives the step (as the earlier
# driver made it), each plain or with the secant through the accepted solution before.
PROBE = (
    PROBLEM_OF
    + """
import math
import numpy as np
import flexbvp.search.limited as limited
import flexbvp.solvers.continuation_driver as driver
from flexbvp.solvers import solve_problem
from flexbvp.solvers.continuation_records import auto_scale
from flexbvp.solvers.mesh import coarsen
from flexbvp.solvers.step_prediction import secant_prediction
case, factors, out = json.loads(sys.argv[1]), json.loads(sys.argv[2]), sys.argv[3]
limited.SMOOTHING_RESUMES = 0
last = {}
solve_step = driver.ContinuationDriver._solve_step
def recorded(self, run, controller, trial, conv, previous):
    last.update(conv=conv, previous=previous)
    return solve_step(self, run, controller, trial, conv, previous)
driver.ContinuationDriver._solve_step = recorded
smooth_out = limited.smooth_out
class Done(Exception):
    pass
def probed(family, schedule, t, y, settings=None, *, events=None):
    result = smooth_out(family, schedule, t, y, settings, events=events)
    if result.success or result.reached is None:
        return result
    conv, previous, loose = last["conv"], last["previous"], settings.loosened()
    at, rows = conv.p, []
    for factor in factors:
        p = at / factor
        bvp = dataclasses.replace(family(p), scale=auto_scale(conv.solution.y))
        own = (conv.solution.t, conv.solution.y)
        slope = np.asarray(conv.bvp.fun(*own), dtype=float)
        coarse = coarsen(*own, slope, scale=bvp.scale, tol=loose.tol, max_nodes=None)
        for mesh, (tm, ym) in (("own", own), ("coarsened", coarse)):
            guesses = {"plain": ym}
            if previous is not None:
                guesses["secant"] = secant_prediction(conv.solution.sol, previous.solution.sol,
                    tm, math.log(p / at), math.log(at / previous.p))
            for guess, yg in guesses.items():
                began = time.process_time()
                sol = solve_problem(bvp, tm, yg, method="collocation", tol=loose.tol,
                                    max_nodes=5000)
                rows.append({"eps": p, "factor": factor, "mesh": mesh, "guess": guess,
                    "nodes_from": int(tm.size), "success": bool(sol.success),
                    "nodes": int(sol.t.size), "cpu_s": time.process_time() - began,
                    "message": sol.message})
    json.dump({"stalled_at": at, "nodes": int(conv.solution.t.size), "rows": rows},
              open(out, "w"))
    raise Done
limited.smooth_out = probed
try:
    solve(problem_of(case))
    json.dump({"stalled_at": None, "rows": []}, open(out, "w"))
except Done:
    pass
"""
)
PROBE_FACTORS = (1.04, 1.2, 2.0, 10.0)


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


def _run(tree: Path, script: str, arguments: list[str], out: Path, scratch: Path) -> dict:
    """``script`` run with ``tree``'s flexbvp in a fresh process; the JSON it wrote to ``out``
    and the process's processor time (its children included)."""
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    run = subprocess.run(
        [sys.executable, "-c", script, *arguments, str(out)],
        capture_output=True,
        text=True,
        cwd=scratch,
        env=env,
        check=False,
    )
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    if run.returncode != 0:
        raise RuntimeError(f"a worker with the flexbvp of {tree} failed:\n{run.stderr[-3000:]}")
    answer = json.loads(out.read_text(encoding="utf-8"))
    answer["cpu_s"] = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return answer


def solve_in(tree: Path, case: dict, resumes: int, scratch: Path) -> dict:
    """The worker's answer for ``case`` with ``tree``'s flexbvp (:data:`WORKER`)."""
    return _run(tree, WORKER, [json.dumps(case), str(resumes)], scratch / "answer.json", scratch)


def probe_in(tree: Path, case: dict, scratch: Path) -> dict:
    """The probe's answer for ``case`` with ``tree``'s flexbvp (:data:`PROBE`)."""
    arguments = [json.dumps(case), json.dumps(PROBE_FACTORS)]
    return _run(tree, PROBE, arguments, scratch / "probe.json", scratch)


def probe_rows(name: str, commit: str, probe: dict) -> list[str]:
    if probe["stalled_at"] is None:
        return [f"| {name} | {commit} | did not stall | | | | | | | |"]
    head = f"{name} | {commit} | {probe['stalled_at']:.4g} ({probe['nodes']} nodes)"
    return [
        f"| {head} | {r['eps']:.4g} (/{r['factor']:g}) | {r['mesh']} ({r['nodes_from']} nodes) "
        f"| {r['guess']} | {'yes' if r['success'] else 'no'} | {r['nodes']} | "
        f"{r['cpu_s']:.1f} s | {r['message'][:60]} |"
        for r in probe["rows"]
    ]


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


def _parsed(argv):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", default=BEFORE, help="the earlier commit (a git revision)")
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    parser.add_argument("--resumes", default="0,1", help="comma-separated resumption counts")
    parser.add_argument(
        "--probe",
        default=",".join(PROBED),
        help="comma-separated commits whose stalls are probed ('' for none)",
    )
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    args = parser.parse_args(argv)
    args.names = [n.strip() for n in args.cases.split(",") if n.strip()]
    unknown = [n for n in args.names if n not in CASES]
    if unknown:
        parser.error(f"unknown case(s) {', '.join(unknown)}; known: {', '.join(CASES)}")
    try:
        args.counts = [int(v) for v in args.resumes.split(",") if v.strip()]
    except ValueError:
        parser.error(f"--resumes must be comma-separated integers (got {args.resumes!r})")
    if not args.counts or min(args.counts) < 0:
        parser.error("--resumes needs integers >= 0")
    args.probed = [c.strip() for c in args.probe.split(",") if c.strip()]
    return args


def _git(*arguments: str) -> str:
    run = subprocess.run(["git", "-C", str(ROOT), *arguments], capture_output=True, text=True)
    if run.returncode != 0:
        raise SystemExit(f"git {' '.join(arguments)}: {run.stderr.strip()}")
    return run.stdout.strip()


def main(argv: list[str] | None = None) -> int:
    args = _parsed(argv)
    head = _git("rev-parse", "--short", "HEAD")
    command = " ".join(["python", "benchmarks/bench_smoothing_stalls.py", *(argv or sys.argv[1:])])
    started, load = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()), os.getloadavg()[0]
    rows, probes = [], []
    with tempfile.TemporaryDirectory() as scratch:
        scratch = Path(scratch)
        trees = {}
        try:
            for commit in dict.fromkeys([args.before, *args.probed]):
                trees[commit] = scratch / f"tree-{len(trees)}"
                _git("worktree", "add", "--detach", "-q", str(trees[commit]), commit)
            for name in args.names:
                case = case_definition(name)
                for count in args.counts[:1] if name in EXAMPLE_CASES else args.counts:
                    # the earlier tree first, then this one, case by case: both see the
                    # same machine
                    for label, tree in ((args.before, trees[args.before]), (head, ROOT)):
                        print(f"{name}, {label}, resumes {count} ...", file=sys.stderr, flush=True)
                        answer = solve_in(tree, case, count, scratch)
                        rows.append(row(name, label, count, case, answer))
                        print(rows[-1], file=sys.stderr, flush=True)
                for commit in [] if name in EXAMPLE_CASES else args.probed:
                    print(f"{name}, {commit}: probe ...", file=sys.stderr, flush=True)
                    probes += probe_rows(name, commit, probe_in(trees[commit], case, scratch))
        finally:
            for tree in trees.values():
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(tree)],
                    check=False,
                )
    references = sorted({case_definition(n)["file"] for n in args.names})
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
    if probes:
        lines += [
            "## The stalled plans, solved at smaller eps",
            "",
            "Each probed tree without resumption: where its smoothing stalls, the plan it "
            "stalled at, solved by collocation at the loose tolerance of the walk (at most 5000 "
            "nodes) at smaller eps, from its own mesh or from the mesh `coarsen` gives the step "
            "(as those trees made it after every success), the first guess plain or the secant "
            "through the accepted solution before it.",
            "",
            "| case | tree | stalled at | eps | mesh | guess | converged | nodes | "
            "processor time | message |",
            "|---|---|---|---|---|---|---|---|---|---|",
            *probes,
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
