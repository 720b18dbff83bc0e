"""What a user waits for: flexbvp's commands timed as whole processes, against the CasADi-built
indirect reference's process, side by side in one run.

    python benchmarks/bench_process.py [--repeats 5] [--cores both|all|one] [--no-reference]
                                       [--against COMMIT] [--output FILE]
    python benchmarks/bench_process.py --breakdown [--repeats 5] [--cores ...] [--output FILE]

(default output: benchmarks/results/process.md; with ``--breakdown``
benchmarks/results/process_breakdown.md). Each command is started as a new interpreter
(``python -m flexbvp ...``), exactly as from a shell, and timed from start to exit: imports,
reading the file, the cached generated code, the solve, the warnings' checks (the stiffening
estimate, the residual vibration), writing the folder and (unless ``--no-plots``) the figures.
The generated-code cache is warmed once before the timed runs (a cold cache is a derivation,
timed by ``bench_scaling.py``).

Rows: ``flexbvp --version``; ``flexbvp check`` of the paper's problem 1; ``flexbvp solve`` of
problem 1 with and without figures; the indirect reference (``bench_indirect_reference.py``'s
``CasadiIndirect``: CasADi graphs, ``solve_bvp`` and its continuation in R) as a process of its
own that imports what it needs, builds its Functions and solves. The rounds alternate the
commands (A, B, C, ..., A, B, C, ...) so that a drift in the machine's speed touches every row
alike; medians, and the ratios of medians.

``--cores one`` runs every process under ``taskset -c 0``: one core, so flexbvp's second direct
start and half of its figures, which are otherwise forked onto a free core
(flexbvp.search.background), are done in turn (the serial path: a busy laptop, a sweep's worker,
a cluster job of one thread). ``both`` (default) runs the whole table twice, on all cores and on
one.

``--against COMMIT`` adds the same flexbvp commands run by an earlier commit's tree (checked
out into a temporary git worktree, removed afterwards), alternating with this tree's in every
round: what a change did to the processes, on this machine in one sitting. Each tree's
commands import that tree (it is first on ``PYTHONPATH``); the generated-code cache is shared.

``--breakdown`` cuts the ``flexbvp solve`` process into where its time goes: the interpreter's
start (``python -c pass``), NumPy's import, the SciPy modules the solve needs, flexbvp's own
modules, the search (the library's ``solve`` less the warnings' checks), the warnings' checks
(stiffening estimate, residual vibration), the files, matplotlib's import, the figures, and
the rest (reading the problem, claiming the folder, the interpreter's exit). Each part is
timed inside a child process that runs the command as ``python -m flexbvp solve`` would (its
imports made first, in that order, each group timed); the rounds alternate the runs with and
without figures and the reference, so that the floor the solve stands on is measured beside
the budget (a third of the reference's process).
"""

from __future__ import annotations

import argparse
import os
import platform
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "process.md"
BREAKDOWN_RESULTS = HERE / "results" / "process_breakdown.md"
PROBLEM = "paper-deflection"
TARGET_SOLVE_RATIO = 1 / 3  # the whole solve's process over the reference's (the project's target)
TARGET_QUICK_S = 0.3  # flexbvp --version and flexbvp check
REFERENCE = "indirect reference (CasADi + solve_bvp)"
#: the rows compared with an earlier commit's (--against)
CHANGED = ("flexbvp check", "flexbvp solve (figures included)", "flexbvp solve --no-plots")

#: The reference as its own process: what a user of it would run.
REFERENCE_SCRIPT = """
import sys
sys.path.insert(0, {here!r})
from bench_indirect_reference import PROBLEM, CasadiIndirect
from direct_casadi import _require_casadi
from flexbvp import load_example
solved = CasadiIndirect(_require_casadi("bench_process.py"), load_example(PROBLEM)).solve()
if not solved["success"]:
    sys.exit("the reference did not converge")
print(f"{{solved['cost']:.12g}}")
"""


#: The children's environment: byte code cached as for any installed package (a user's
#: PYTHONDONTWRITEBYTECODE would have every run compile the package's sources again).
CHILD_ENVIRONMENT = {k: v for k, v in os.environ.items() if k != "PYTHONDONTWRITEBYTECODE"}


def _importing(tree: Path) -> dict[str, str]:
    """The children's environment with ``tree`` first on ``PYTHONPATH`` (its flexbvp imported)."""
    path = os.pathsep.join(p for p in (str(tree), CHILD_ENVIRONMENT.get("PYTHONPATH", "")) if p)
    return {**CHILD_ENVIRONMENT, "PYTHONPATH": path}


def _flexbvp_commands(
    problem_file: Path, folder: Path, tree: Path, prefix: str = ""
) -> dict[str, tuple[list[str], dict[str, str]]]:
    """flexbvp's rows, each ``name -> (command, environment)``, run by the tree ``tree``."""
    # -P: `python -m` would put the working folder first on the path, and run from the
    # repository's root every tree's rows would import this tree's flexbvp, not `tree`'s
    python, env = sys.executable, _importing(tree)
    out = folder / (prefix.strip(": ") or "this")
    solve = [python, "-P", "-m", "flexbvp", "solve", str(problem_file), "--force", "--quiet"]
    return {
        f"{prefix}flexbvp --version": ([python, "-P", "-m", "flexbvp", "--version"], env),
        f"{prefix}flexbvp check": (
            [python, "-P", "-m", "flexbvp", "check", str(problem_file)],
            env,
        ),
        f"{prefix}flexbvp solve (figures included)": ([*solve, "-o", str(out / "figures")], env),
        f"{prefix}flexbvp solve --no-plots": (
            [*solve, "-o", str(out / "no-plots"), "--no-plots"],
            env,
        ),
    }


def _commands(
    problem_file: Path, folder: Path, with_reference: bool, earlier: tuple[str, Path] | None
) -> dict[str, tuple[list[str], dict[str, str]]]:
    commands = _flexbvp_commands(problem_file, folder, ROOT)
    if earlier is not None:
        commit, tree = earlier
        commands.update(_flexbvp_commands(problem_file, folder, tree, f"{commit}: "))
    if with_reference:
        commands[REFERENCE] = (
            [sys.executable, "-c", REFERENCE_SCRIPT.format(here=str(HERE))],
            CHILD_ENVIRONMENT,
        )
    return commands


def _timed(command: list[str], env: dict[str, str], pinned: bool) -> tuple[float, float, int]:
    """``(wall seconds, processor seconds, exit code)`` of one run of ``command``."""
    if pinned:
        command = ["taskset", "-c", "0", *command]
    before = os.times()
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False, env=env)
    wall = time.perf_counter() - started
    after = os.times()
    cpu = (after.children_user - before.children_user) + (
        after.children_system - before.children_system
    )
    if done.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(command[:6])} ... exited {done.returncode}: {done.stderr}")
    return wall, cpu, done.returncode


def run_table(commands: dict, repeats: int, pinned: bool, progress) -> dict:
    for command, env in commands.values():  # warm-up: the code cache, the file system's caches
        _timed(command, env, pinned)
    walls = {name: [] for name in commands}
    cpus = {name: [] for name in commands}
    for k in range(repeats):
        for name, (command, env) in commands.items():
            wall, cpu, _ = _timed(command, env, pinned)
            walls[name].append(wall)
            cpus[name].append(cpu)
        progress(
            f"{'one core' if pinned else 'all cores'}, round {k + 1}: "
            + ", ".join(f"{name} {walls[name][-1]:.2f} s" for name in commands)
        )
    return {"walls": walls, "cpus": cpus}


def _row(name: str, walls: list[float], cpus: list[float], reference: float | None) -> str:
    median = statistics.median(walls)
    ratio = f"{median / reference:.2f}" if reference else ""
    return (
        f"| {name} | {median:.3f} s | {min(walls):.3f} to {max(walls):.3f} s | "
        f"{statistics.median(cpus):.3f} s | {ratio} |"
    )


def report(tables: dict, args, command: str, load_start, load_end) -> str:
    lines = [
        "# flexbvp's commands as whole processes, against the indirect reference's",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M')}; {args.repeats} timed rounds after a "
        "warm-up, the commands alternating in each round; medians.",
        "",
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs, shared; load average "
        f"{', '.join(f'{v:.2f}' for v in load_start)} at the start, "
        f"{', '.join(f'{v:.2f}' for v in load_end)} at the end. Python "
        f"{platform.python_version()}. Byte code cached (the children run without "
        "PYTHONDONTWRITEBYTECODE).",
    ]
    reference_name = REFERENCE
    for mode, table in tables.items():
        walls, cpus = table["walls"], table["cpus"]
        reference = statistics.median(walls[reference_name]) if reference_name in walls else None
        lines += [
            "",
            f"## {mode}",
            "",
            "| process | wall (median) | min to max | processor time (median) | / reference |",
            "|---|---|---|---|---|",
        ]
        lines += [_row(name, walls[name], cpus[name], reference) for name in walls]
        verdicts = []
        for name in ("flexbvp --version", "flexbvp check"):
            median = statistics.median(walls[name])
            met = "met" if median <= TARGET_QUICK_S else "missed"
            verdicts.append(f"{name} {median:.2f} s (target <= {TARGET_QUICK_S} s: {met})")
        if reference:
            for name in ("flexbvp solve (figures included)", "flexbvp solve --no-plots"):
                ratio = statistics.median(walls[name]) / reference
                met = "met" if ratio <= TARGET_SOLVE_RATIO else "missed"
                verdicts.append(
                    f"{name} / reference = {ratio:.2f} (target <= {TARGET_SOLVE_RATIO:.2f}: {met})"
                )
        lines += ["", "; ".join(verdicts) + "."]
        if args.against:
            changes = []
            for name in CHANGED:
                earlier = f"{args.against}: {name}"
                wall = statistics.median(walls[name]) / statistics.median(walls[earlier])
                cpu = statistics.median(cpus[name]) / statistics.median(cpus[earlier])
                changes.append(f"{name} {wall:.2f} (wall), {cpu:.2f} (processor)")
            lines += ["", f"This tree / {args.against}: " + "; ".join(changes) + "."]
    lines += [
        "",
        "One core: every process under `taskset -c 0`, so flexbvp's second direct start and half "
        "of its figures are done in turn instead of in a forked process (the forked start "
        "disabled).",
    ]
    return "\n".join(lines) + "\n"


#: One ``flexbvp solve`` cut into parts, in its own interpreter: the imports in groups, then the
#: command (``flexbvp.cli.main``) with the functions that begin its parts wrapped and timed.
#: Prints one JSON line: ``{part: wall seconds}`` and the search's own ``solver.time_s``.
BREAKDOWN_SCRIPT = """
import atexit, json, sys, time
marks = [("start", time.perf_counter())]
import numpy
marks.append(("numpy", time.perf_counter()))
import scipy.integrate, scipy.interpolate, scipy.linalg, scipy.optimize, scipy.sparse.linalg
marks.append(("scipy", time.perf_counter()))
import flexbvp.cli, flexbvp.diagnostics, flexbvp.output_folder, flexbvp.report
import flexbvp.report_markdown, flexbvp.search.solve, flexbvp.solution
marks.append(("flexbvp", time.perf_counter()))
plots = {plots!r}
if plots:
    import flexbvp.plots
    marks.append(("matplotlib", time.perf_counter()))
spent = {{}}

def timed(owner, name, part):
    original = getattr(owner, name)
    def wrapped(*args, **kwargs):
        began = time.perf_counter()
        try:
            return original(*args, **kwargs)
        finally:
            spent[part] = spent.get(part, 0.0) + time.perf_counter() - began
    setattr(owner, name, wrapped)

timed(flexbvp.search.solve, "solve", "solve")
timed(flexbvp.solution, "diagnose", "warnings")
timed(flexbvp.report, "write_files", "files")
timed(flexbvp.report_markdown, "write_report_markdown", "files")
if plots:
    timed(flexbvp.plots, "render_figures", "figures")
sys.argv = ["flexbvp", "solve", {problem!r}, "-o", {output!r}, "--force", "--quiet"]
if not plots:
    sys.argv.append("--no-plots")
codes = []
main = flexbvp.cli.main
flexbvp.cli.main = lambda: codes.append(main()) or codes[-1]

def record():  # an exit handler: the command ends the process after running them
    ended = time.perf_counter()
    imports = {{b[0]: b[1] - a[1] for a, b in zip(marks, marks[1:])}}
    with open({output!r} + "/summary.json", encoding="utf-8") as stream:
        summary = json.load(stream)
    print(json.dumps({{"code": codes[-1] if codes else None, "imports": imports, "spent": spent,
                       "command": ended - marks[-1][1], "time_s": summary["solver"]["time_s"]}}),
          flush=True)

atexit.register(record)
flexbvp.cli.command()  # as the flexbvp command: main, then the process's exit
"""

#: The breakdown's rows: ``(label, how to get its seconds from one child's record)``.
BREAKDOWN_PARTS = (
    ("NumPy's import", lambda r: r["imports"]["numpy"]),
    (
        "SciPy's import (linalg, sparse.linalg, interpolate, integrate; optimize, special and fft"
        " come with them)",
        lambda r: r["imports"]["scipy"],
    ),
    ("flexbvp's own modules", lambda r: r["imports"]["flexbvp"]),
    (
        "the search (the library's solve, less the warnings' checks)",
        lambda r: r["spent"]["solve"] - r["spent"].get("warnings", 0.0),
    ),
    (
        "the warnings' checks (stiffening estimate, residual vibration, ...)",
        lambda r: r["spent"].get("warnings", 0.0),
    ),
    ("the files (summary, trajectory, npz, yaml, report.md)", lambda r: r["spent"]["files"]),
    ("matplotlib's import (and flexbvp.plots)", lambda r: r["imports"].get("matplotlib", 0.0)),
    ("the figures (7 PNGs)", lambda r: r["spent"].get("figures", 0.0)),
)


def _breakdown_child(problem_file: Path, folder: Path, plots: bool) -> list[str]:
    script = BREAKDOWN_SCRIPT.format(
        plots=plots, problem=str(problem_file), output=str(folder / f"breakdown-{plots}")
    )
    return [sys.executable, "-c", script]


def run_breakdown(
    problem_file: Path, folder: Path, repeats: int, pinned: bool, with_reference: bool, progress
) -> dict:
    """Rounds of: ``python -c pass``, the cut solve without and with figures, the reference."""
    env = _importing(ROOT)
    runs = {
        "interpreter": [sys.executable, "-c", "pass"],
        "no-plots": _breakdown_child(problem_file, folder, False),
        "figures": _breakdown_child(problem_file, folder, True),
    }
    if with_reference:
        runs["reference"] = [sys.executable, "-c", REFERENCE_SCRIPT.format(here=str(HERE))]
    for command in runs.values():  # warm-up
        _run_recorded(command, env, pinned)
    walls = {name: [] for name in runs}
    records = {name: [] for name in runs}
    for k in range(repeats):
        for name, command in runs.items():
            wall, record = _run_recorded(command, env, pinned)
            walls[name].append(wall)
            records[name].append(record)
        progress(
            f"breakdown, {'one core' if pinned else 'all cores'}, round {k + 1}: "
            + ", ".join(f"{name} {walls[name][-1]:.2f} s" for name in runs)
        )
    return {"walls": walls, "records": records}


def _run_recorded(command: list[str], env: dict[str, str], pinned: bool) -> tuple[float, dict]:
    if pinned:
        command = ["taskset", "-c", "0", *command]
    started = time.perf_counter()
    done = subprocess.run(command, capture_output=True, text=True, check=False, env=env)
    wall = time.perf_counter() - started
    if done.returncode not in (0, 1):
        raise SystemExit(f"{' '.join(command[:4])} ... exited {done.returncode}: {done.stderr}")
    lines = done.stdout.strip().splitlines()
    record = {}
    if lines and lines[-1].startswith("{"):
        import json

        record = json.loads(lines[-1])
    return wall, record


def breakdown_report(tables: dict, args, command: str, load_start, load_end) -> str:
    median = statistics.median
    lines = [
        "# Where the time of a `flexbvp solve` process goes (problem 1)",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M')}; {args.repeats} rounds after a warm-up, "
        "alternating `python -c pass`, the solve without figures, the solve with figures"
        + (" and the indirect reference" if not args.no_reference else "")
        + "; medians of wall time.",
        "",
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs, shared; load average "
        f"{', '.join(f'{v:.2f}' for v in load_start)} at the start, "
        f"{', '.join(f'{v:.2f}' for v in load_end)} at the end. Python "
        f"{platform.python_version()}.",
        "",
        "Each part is timed inside the process (its imports made first, in the order of the "
        "rows); the interpreter's start is the wall time of `python -c pass`; the rest is the "
        "process's wall time less the parts (reading the problem, claiming the output folder, "
        "the interpreter's exit). NumPy and SciPy are the floor under any solve: "
        "`scipy.integrate` and `scipy.interpolate` (`solve_bvp`, the splines) import "
        "`scipy.optimize`, `scipy.special` and `scipy.fft` themselves.",
    ]
    for mode, table in tables.items():
        walls, records = table["walls"], table["records"]
        start = median(walls["interpreter"])
        reference = median(walls["reference"]) if "reference" in walls else None
        header = "| part | --no-plots | with figures |"
        rule = "|---|---|---|"
        if reference:
            header += " with figures / reference |"
            rule += "---|"
        lines += ["", f"## {mode}", "", header, rule]

        def row(label, no_plots, figures, reference=reference):
            text = f"| {label} | {no_plots:.3f} s | {figures:.3f} s |"
            return text + (f" {figures / reference:.3f} |" if reference else "")

        lines.append(row("the interpreter's start (`python -c pass`)", start, start))
        totals = {"no-plots": start, "figures": start}
        for label, part in BREAKDOWN_PARTS:
            values = {kind: median(part(r) for r in records[kind]) for kind in totals}
            for kind in totals:
                totals[kind] += values[kind]
            lines.append(row(label, values["no-plots"], values["figures"]))
        whole = {kind: median(walls[kind]) for kind in totals}
        lines.append(
            row(
                "the rest (problem file, folder claim, exit)",
                whole["no-plots"] - totals["no-plots"],
                whole["figures"] - totals["figures"],
            )
        )
        lines.append(row("**the whole process**", whole["no-plots"], whole["figures"]))
        time_s = median(r["time_s"] for r in records["no-plots"])
        floor = start + sum(
            median(part(r) for r in records["no-plots"]) for _, part in BREAKDOWN_PARTS[:2]
        )
        lines += ["", f"The search's own `solver.time_s` (without figures): {time_s:.3f} s."]
        if reference:
            lines += [
                "",
                f"The indirect reference's process: {reference:.3f} s; a third of it, the "
                f"target: {reference / 3:.3f} s. The interpreter, NumPy and SciPy alone take "
                f"{floor:.3f} s ({floor / reference:.2f} of the reference); the whole process "
                f"{whole['no-plots'] / reference:.2f} without figures and "
                f"{whole['figures'] / reference:.2f} with them.",
            ]
    lines += [
        "",
        "One core: every process under `taskset -c 0`, so the second direct start and half of "
        "the figures, otherwise forked onto the other core, are done in turn.",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="timed rounds (median)")
    parser.add_argument("--cores", choices=("both", "all", "one"), default="both")
    parser.add_argument("--no-reference", action="store_true", help="flexbvp's rows only")
    parser.add_argument(
        "--against", metavar="COMMIT", help="also an earlier commit's flexbvp, alternating"
    )
    parser.add_argument(
        "--breakdown", action="store_true", help="where the solve's process spends its time"
    )
    parser.add_argument("--output", help="markdown file to write")
    args = parser.parse_args(argv)
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    if args.breakdown and args.against:
        parser.error("--breakdown times this tree only (no --against)")
    if args.output is None:
        args.output = str(BREAKDOWN_RESULTS if args.breakdown else RESULTS)
    if args.cores != "all" and shutil.which("taskset") is None:
        parser.error("--cores one and both need taskset (util-linux)")
    with_reference = not args.no_reference
    if with_reference:
        try:
            import casadi  # noqa: F401
        except ImportError:
            parser.error("the reference needs CasADi: pip install -e '.[bench]', or --no-reference")

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    from flexbvp.examples import example_text

    load_start = os.getloadavg()
    with tempfile.TemporaryDirectory(prefix="flexbvp-process-") as work:
        folder = Path(work)
        problem_file = folder / f"{PROBLEM}.yaml"
        problem_file.write_text(example_text(PROBLEM), encoding="utf-8")
        earlier = None
        if args.against:
            tree = folder / "earlier"
            subprocess.run(
                ["git", "-C", str(ROOT), "worktree", "add", "--detach", "-q", str(tree)]
                + [args.against],
                check=True,
            )
            earlier = (args.against, tree)
        try:
            commands = _commands(problem_file, folder, with_reference, earlier)
            modes = {"both": (False, True), "all": (False,), "one": (True,)}[args.cores]
            tables = {}
            for pinned in modes:
                title = (
                    "One core (`taskset -c 0`: forked start disabled)" if pinned else "All cores"
                )
                if args.breakdown:
                    tables[title] = run_breakdown(
                        problem_file, folder, args.repeats, pinned, with_reference, progress
                    )
                else:
                    tables[title] = run_table(commands, args.repeats, pinned, progress)
        finally:
            if earlier is not None:
                subprocess.run(
                    ["git", "-C", str(ROOT), "worktree", "remove", "--force", str(earlier[1])],
                    check=False,
                )
    shown = ["python", "benchmarks/bench_process.py", *(argv if argv is not None else sys.argv[1:])]
    write = breakdown_report if args.breakdown else report
    text = write(tables, args, " ".join(shown), load_start, os.getloadavg())
    Path(args.output).write_text(text, encoding="utf-8")
    print(text)
    progress(f"written to {args.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
