"""Every last chance of a continuation step, and what the cap on its nodes saves.

    python benchmarks/bench_last_chance.py [--bound 0.21] [--out FILE]
    python benchmarks/bench_last_chance.py --record FILE [--uncapped] -- solve CONFIG [...]
    python benchmarks/bench_last_chance.py --record FILE [--uncapped] --pytest TESTFILE

A step that fails within its node budget, when failing it would stall the continuation, is
solved once more with the last chance's budget (``flexbvp/solvers/continuation_driver.py``,
``_last_chance_nodes``; docs/solver.md, "Last chance"). ``--record`` runs a ``flexbvp`` command
(after ``--``) or a test file (``--pytest``) in this process and appends one JSON line per last
chance to FILE: the parameter, the callers that ran the continuation, the step's own budget,
the nodes of the last accepted solution and the most nodes accepted so far, the budget and the
nodes the last chance reached, whether it converged, its processor time. ``--uncapped`` gives
every last chance all of ``max_nodes``, as before the cap. Only this process's continuations are
seen: a test that runs ``flexbvp solve`` as a process of its own (``cli_helpers.solve_in_process``)
is recorded by running its problem with ``-- solve CONFIG`` instead.

Without ``--record``: problem 1 (``paper-deflection``) with ``limits.torque: [null, B]``
(``|tau_2| <= B`` N m, infeasible at the default 0.21), ``flexbvp solve`` as a whole process,
uncapped and capped in turn in the same run; the processor time of each process (its children
included, ``resource.getrusage``) and its last chances, written to
``benchmarks/results/last_chance_torque.md`` (``--out``).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
import traceback
from pathlib import Path

HERE = Path(__file__).resolve().parent


def _install_recorder(path: str, uncapped: bool) -> None:
    """Wrap the driver's solve so that every last chance is appended to ``path``."""
    from flexbvp.solvers import continuation_driver as driver

    if uncapped:
        driver.LAST_CHANCE_MIN_NODES = sys.maxsize  # the cap is then max_nodes
    solve = driver._Run.solve

    def recorded(run, p, bvp, guess, began, *, max_nodes, tol=None, step=None, note="start"):
        if step is None or not step.last_chance:
            return solve(
                run, p, bvp, guess, began, max_nodes=max_nodes, tol=tol, step=step, note=note
            )
        first_try = run.steps[-1]
        accepted = [s.nodes for s in run.steps if s.success]
        clock = time.process_time()
        solved = solve(run, p, bvp, guess, began, max_nodes=max_nodes, tol=tol, step=step)
        callers = [
            frame.name
            for frame in traceback.extract_stack()
            if "flexbvp" in frame.filename and "/solvers/" not in frame.filename
        ]
        record = {
            "where": os.environ.get("PYTEST_CURRENT_TEST", "").split(" ")[0],
            "callers": " > ".join(callers[-3:]),
            "parameter": run.driver.name,
            "p": p,
            "step_budget": first_try.max_nodes,
            "last_accepted_nodes": int(step.previous.solution.nodes),
            "most_accepted_nodes": max(accepted, default=0),
            "last_chance_budget": max_nodes,
            "reached_nodes": solved.record.nodes,
            "converged": solved.record.success,
            "message": solved.record.message,
            "process_time_s": time.process_time() - clock,
        }
        with open(path, "a") as out:
            out.write(json.dumps(record) + "\n")
        return solved

    driver._Run.solve = recorded


def _child(args: argparse.Namespace, rest: list[str]) -> int:
    _install_recorder(args.record, args.uncapped)
    if args.pytest:
        import pytest

        return int(pytest.main(["-q", "-x", args.pytest]))
    from flexbvp.cli import main

    return main(rest)


def _timed_process(argv: list[str]) -> tuple[int, float, float]:
    """Run ``argv``; its exit code, processor time (children included) and wall time."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    began = time.perf_counter()
    code = subprocess.run(argv, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL).returncode
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    return code, cpu, wall


def _torque_case(bound: float, out: Path) -> None:
    from flexbvp.examples import example_text

    rows, chances = [], []
    with tempfile.TemporaryDirectory() as folder:
        config = Path(folder) / "p1-torque2.yaml"
        text = example_text("paper-deflection")
        config.write_text(f"{text}\nlimits:\n  torque: [null, {bound!r}]\n")
        for mode in ("uncapped", "capped"):
            record = Path(folder) / f"{mode}.jsonl"
            argv = [sys.executable, __file__, "--record", str(record)]
            argv += ["--uncapped"] if mode == "uncapped" else []
            argv += ["--", "solve", str(config), "-o", str(Path(folder) / mode)]
            argv += ["--no-plots", "--quiet"]
            code, cpu, wall = _timed_process(argv)
            lines = record.read_text().splitlines() if record.exists() else []
            chances += [(mode, json.loads(line)) for line in lines]
            rows.append(f"| {mode} | {code} | {cpu:.1f} | {wall:.1f} |")
    lines = [
        f"# Problem 1 under |tau_2| <= {bound:g} N m: the last chance uncapped and capped",
        "",
        f"    python benchmarks/bench_last_chance.py --bound {bound:g}",
        "",
        "| last chance | exit | processor time (s) | wall time (s) |",
        "|---|---|---|---|",
        *rows,
        "",
        "| last chance | parameter | step budget | last accepted nodes | most accepted nodes "
        "| its budget | reached | converged | processor time (s) |",
        "|---|---|---|---|---|---|---|---|---|",
        *(
            f"| {mode} | {c['parameter']} = {c['p']:.4g} | {c['step_budget']} "
            f"| {c['last_accepted_nodes']} | {c['most_accepted_nodes']} "
            f"| {c['last_chance_budget']} | {c['reached_nodes']} "
            f"| {'yes' if c['converged'] else 'no'} | {c['process_time_s']:.1f} |"
            for mode, c in chances
        ),
        "",
    ]
    out.write_text("\n".join(lines))
    print("\n".join(lines))


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--record", help="append every last chance to this file (JSON lines)")
    parser.add_argument("--uncapped", action="store_true", help="last chances get max_nodes")
    parser.add_argument("--pytest", help="with --record: run this test file")
    parser.add_argument("--bound", type=float, default=0.21, help="|tau_2| <= bound (N m)")
    parser.add_argument("--out", type=Path, default=HERE / "results" / "last_chance_torque.md")
    argv = sys.argv[1:]
    rest = argv[argv.index("--") + 1 :] if "--" in argv else []
    args = parser.parse_args(argv[: argv.index("--")] if "--" in argv else argv)
    if args.record:
        return _child(args, rest)
    _torque_case(args.bound, args.out)
    return 0


if __name__ == "__main__":
    sys.exit(main())
