"""Where the smoothing of a state limit ends: the cost's excess over the direct method's optimum.

    python benchmarks/bench_smoothing_end.py [--cases p1-joint-rate1-2,...] [--targets 1e-9,1e-7]
                                             [--output FILE.md] [--json FILE.json]

(defaults: the cases of :data:`CASES`, the shipped state target ``EPS_STATE_TARGET`` and the
torque limits' ``EPS_TARGET``, ``benchmarks/results/smoothing_end.md`` and ``.json``). Needs the
optional extra ``bench`` (CasADi) only for a case without a stored reference.

This is the table of docs/solver.md, "Where the smoothing ends". Each case is problem 1 under one
state limit, a case of ``bench_limits.py`` (its definition and its reference). For each case and
each state target, ``flexbvp.solve`` with default settings, where the target is the smoothing's
end under a state limit: the module constant
``flexbvp.search.smoothing_end.EPS_STATE_TARGET`` is set to it in this process for that solve
and restored after (at ``EPS_TARGET`` this is the behaviour before the state limits had a target
of their own: no deeper smoothing and no second try). Per solve:

- the cost (the problem's own ``x^T Q x + u^T R u``), its excess over the reference relative to
  the reference, and the barriers' share of the smoothed cost
  (``Solution.smoothing["barrier_cost"]``, ``flexbvp.search.limit_records.barrier_share``)
  relative to the cost: under an interior penalty the excess is about that share;
- the ``eps`` the smoothing reached (where the deeper target is not reached, flexbvp makes the
  smoothing again to ``EPS_TARGET``: the reached value says which), the smallest ``eps`` of a
  converged step (where a smoothing made again had stopped) and the steps in ``eps``;
- processor time of ``flexbvp.solve``: this process's and its reaped children's (the search forks
  a direct start onto a second core where one is free), with the wall time. The problem's set-up
  (``flexbvp.planner.build``, the generated code) is outside the timing, and so is one solve of
  problem 1 without limits before the first case (what a process pays once).

The reference is the direct method of ``benchmarks/direct_casadi.py`` (CasADi + IPOPT,
Hermite-Simpson, ``DirectProblem``), the Richardson value over the two finest of the case's
meshes, as ``bench_limits.py`` writes it: from ``tests/data/limits_reference.json`` where the case
is there, else from ``benchmarks/results/smoothing_end_reference.json``, else computed here by
``bench_limits.run_case`` and added to the latter.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

import bench_limits  # noqa: E402  (the benchmarks folder is not a package)
from direct_casadi import command_line, write_report  # noqa: E402

RESULTS = HERE / "results" / "smoothing_end.md"
ANSWERS = HERE / "results" / "smoothing_end.json"
# references of the cases tests/data/limits_reference.json does not hold
OWN_REFERENCE = HERE / "results" / "smoothing_end_reference.json"
# problem 1 under each state limit kind: two joint-rate bounds on joint 1 and one on joint 2
# (arcs), the tip's deflection (touches) and the elbow's range
CASES = [
    "p1-joint-rate1-2",
    "p1-joint-rate1-3",
    "p1-joint-rate2-4",
    "p1-tip-deflection-0.03",
    "p1-joint-angle2-0-1.6",
]


# ----------------------------------------------------------------------------- references


def _stored(path: Path) -> dict:
    if not path.exists():
        return {}
    return json.loads(path.read_text(encoding="utf-8"))


def references(names: list[str], progress) -> dict:
    """Each case's reference (a case of a ``bench_limits.py`` reference file) with the file it
    came from; the missing ones are computed and added to :data:`OWN_REFERENCE`."""
    out = {}
    for path in (bench_limits.REFERENCE, OWN_REFERENCE):
        for name, case in _stored(path).get("cases", {}).items():
            if name in names and name not in out and case.get("success"):
                out[name] = {**case, "file": str(path.relative_to(HERE.parent))}
    missing = [name for name in names if name not in out]
    if missing:
        from direct_casadi import _require_casadi

        ca = _require_casadi("bench_smoothing_end.py")
        command = command_line("bench_smoothing_end.py", None)
        context, results = {}, {}
        for name in missing:
            progress(f"{name}: no stored reference; the direct method on its meshes ...")
            results[name] = bench_limits.run_case(ca, name, None, context, progress)
        previous = _stored(OWN_REFERENCE) or None
        document = bench_limits.reference_document(results, command, previous)
        OWN_REFERENCE.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
        progress(f"references written to {OWN_REFERENCE}")
        for name in missing:
            case = document["cases"][name]
            if not case["success"]:
                raise SystemExit(f"{name}: the direct method did not converge on its meshes")
            out[name] = {**case, "file": str(OWN_REFERENCE.relative_to(HERE.parent))}
    return out


# ----------------------------------------------------------------------------- flexbvp


def _processor_time() -> float:
    """This process's processor time and that of its children that have been waited for."""
    times = os.times()
    return times.user + times.system + times.children_user + times.children_system


def solve_at(problem, state_target: float) -> dict:
    """``flexbvp.solve`` of ``problem`` with the smoothing under a state limit ending at
    ``state_target`` (the module constant, set for this solve only)."""
    from flexbvp import solve
    from flexbvp.planner import build
    from flexbvp.search import smoothing_end

    shipped = smoothing_end.EPS_STATE_TARGET
    planning = build(problem)  # set-up, outside the timing
    smoothing_end.EPS_STATE_TARGET = state_target
    try:
        wall, clock = time.perf_counter(), _processor_time()
        solution = solve(problem, planning=planning)
        clock, wall = _processor_time() - clock, time.perf_counter() - wall
    finally:
        smoothing_end.EPS_STATE_TARGET = shipped
    smoothing = solution.smoothing or {}
    # the smallest eps of a converged step: where a smoothing that was made again stopped first
    converged = [
        step["fields"]["eps"]
        for step in solution.stats.steps
        if step["phase"] == "eps" and step["success"]
    ]
    return {
        "state_target": state_target,
        "success": bool(solution.success),
        "message": solution.message,
        "cost": float(solution.cost["total"]),
        "barrier_cost": smoothing.get("barrier_cost"),
        "reached": smoothing.get("reached"),
        "target": smoothing.get("target"),
        "eps_steps": smoothing.get("steps"),
        "deepest_eps": min(converged) if converged else None,
        "nodes": int(np.size(solution.mesh)),
        "processor_s": clock,
        "wall_s": wall,
    }


# ----------------------------------------------------------------------------- report


def _relative(value, reference) -> float:
    return (value - reference) / abs(reference)


def markdown(answers: dict, refs: dict, command: str, load: list[float]) -> str:
    from flexbvp.search import smoothing_end

    lines = [
        "# Where the smoothing of a state limit ends",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}, {flexbvp_source()}.",
        "",
        f"Python {platform.python_version()}, numpy {np.__version__}; `nice -n 10` on a "
        f"machine of {os.cpu_count()} cores shared with other work (load average "
        f"{', '.join(f'{v:.1f}' for v in load)} at the start and at the end), so the times "
        "are indicative only (compare them within one run). Problem 1 (`paper-deflection`) "
        "under one state limit per case, `flexbvp.solve` with default settings; the "
        "smoothing under a state limit ends at the target shown: "
        "`flexbvp.search.smoothing_end.EPS_STATE_TARGET` (shipped "
        f"{smoothing_end.EPS_STATE_TARGET:g}) was set to it in the benchmark process for that "
        f"solve (at `EPS_TARGET` = {smoothing_end.EPS_TARGET:g} this is the behaviour before state "
        "limits had a target of their own). excess: (cost - reference) / reference; share: "
        "the barriers' part of the smoothed cost (`smoothing['barrier_cost']`) / cost; "
        "reached: the `eps` the smoothing reached (a deeper target not reached is made again "
        "to `EPS_TARGET`), deepest eps: the smallest of a converged step (where such a "
        "smoothing stopped), eps steps: its steps in `eps` (of both smoothings where it was "
        "made again); processor time of the solve, this process's and its reaped "
        "children's (the set-up outside it, and one untimed solve of problem 1 before the "
        "first case), and wall time.",
        "",
        "Reference: the direct method (`benchmarks/direct_casadi.py`, CasADi + IPOPT, "
        "Hermite-Simpson on graded meshes), Richardson over the two finest meshes; its error "
        "estimate is the larger of the Richardson correction and the last refinement's change "
        "(`benchmarks/bench_limits.py`).",
        "",
        "| case | reference (meshes) | its error estimate (rel.) | target | converged | reached "
        "| deepest eps | eps steps | cost | excess | share | processor time | wall time |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, runs in answers.items():
        ref = refs[name]
        meshes = "/".join(str(m) for m in ref["richardson"]["meshes"])
        for run in runs:
            lines.append(_row(name, ref, meshes, run))
    lines += ["", "References:", ""]
    lines += [
        f"- {name}: `{ref['file']}`, by `{ref['command']}` ({ref['date']})"
        for name, ref in refs.items()
    ]
    failures = [
        f"- {name} at {run['state_target']:g}: {run['message']}"
        for name, runs in answers.items()
        for run in runs
        if not run["success"]
    ]
    if failures:
        lines += ["", "Not converged:", "", *failures]
    lines.append("")
    return "\n".join(lines)


def _row(name: str, ref: dict, meshes: str, run: dict) -> str:
    head = (
        f"| {name} ({ref['description']}) | {ref['cost']:.10g} ({meshes}) | "
        f"{ref['cost_error_estimate'] / abs(ref['cost']):.1e} | {run['state_target']:g} | "
        f"{'yes' if run['success'] else 'no'} |"
    )
    times = f"{run['processor_s']:.1f} s | {run['wall_s']:.1f} s |"
    if run["reached"] is None or run["barrier_cost"] is None:
        return f"{head} | | | | | | {times}"
    deepest = run.get("deepest_eps")
    return (
        f"{head} {run['reached']:g} | {'' if deepest is None else f'{deepest:.3g}'} | "
        f"{run['eps_steps']} | {run['cost']:.10g} | "
        f"{_relative(run['cost'], ref['cost']):+.2e} | {run['barrier_cost'] / run['cost']:.2e} "
        f"| {times}"
    )


def flexbvp_source() -> str:
    return bench_limits.flexbvp_source()


# ----------------------------------------------------------------------------- main


def main(argv: list[str] | None = None) -> int:
    from flexbvp.search import smoothing_end

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=",".join(CASES), help="comma-separated case names")
    parser.add_argument(
        "--targets",
        default=f"{smoothing_end.EPS_STATE_TARGET:g},{smoothing_end.EPS_TARGET:g}",
        help="comma-separated ends of the smoothing under a state limit",
    )
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    parser.add_argument("--json", default=str(ANSWERS), help="JSON file of the answers")
    args = parser.parse_args(argv)
    names = [n.strip() for n in args.cases.split(",") if n.strip()]
    unknown = [n for n in names if n not in bench_limits.CASES]
    if unknown:
        parser.error(f"unknown case(s) {', '.join(unknown)}; known: {', '.join(CASES)}")
    try:
        targets = [float(v) for v in args.targets.split(",") if v.strip()]
    except ValueError:
        parser.error(f"--targets must be comma-separated numbers (got {args.targets!r})")
    if not targets or min(targets) <= 0:
        parser.error("--targets needs positive numbers")

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    command = command_line("bench_smoothing_end.py", argv)
    load = [os.getloadavg()[0]]
    refs = references(names, progress)
    # one solve untimed, so that the first timed one does not pay what a process pays once
    progress("problem 1 without limits, untimed ...")
    from flexbvp import load_example, solve

    solve(load_example("paper-deflection"))
    answers = {}
    for name in names:
        problem = bench_limits.problem_of(refs[name])
        answers[name] = []
        for target in targets:
            progress(f"{name}: flexbvp.solve, state target {target:g} ...")
            run = solve_at(problem, target)
            progress(
                f"{name}: {target:g}: {'converged' if run['success'] else 'failed'}, cost "
                f"{run['cost']:.10g}, excess {_relative(run['cost'], refs[name]['cost']):+.2e}, "
                f"{run['processor_s']:.1f} s"
            )
            answers[name].append(run)
    document = {
        "command": command,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "flexbvp": flexbvp_source(),
        "references": {name: ref["file"] for name, ref in refs.items()},
        "answers": answers,
    }
    load.append(os.getloadavg()[0])
    document["load_average"] = load
    Path(args.json).write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
    write_report(markdown(answers, refs, command, load), args.output, progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
