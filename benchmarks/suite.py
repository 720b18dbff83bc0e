"""A named set of planning problems, each solved by collocation and by multiple shooting.

    python benchmarks/suite.py [--repeats 3] [--only PATTERN] [--methods collocation,shooting]
                               [--timeout-per-run 300] [--timeout-setup 3600] [--merge]

The problems (:data:`PROBLEMS`, name -> builder) are the paper's two (``paper-deflection`` =
p1, ``paper-joint-velocity`` = p2), one-factor variations of p1 and the three-link example:

- ``deflection-tf1``, ``deflection-tf3``: p1 with ``t_final`` = 1 s, 3 s (p1 itself is 2 s);
- ``deflection-R1e-2``, ``deflection-R1e-4``: p1 with R = 1e-2, 1e-4 (p1 itself is 1e-6);
- ``deflection-EIx0.3``, ``deflection-EIx3``: link 2's Young's modulus (so its EI) scaled by
  0.3 and 3 (p1 itself is x1);
- ``deflection-modes1``, ``deflection-modes3``, ``deflection-modes4``: 1, 3, 4 assumed modes on
  link 2 (p1 itself has 2);
- ``three-link``: the built-in three-link example (two flexible links, x and y constrained).

Every (problem, method) pair runs in its own Python process (``--worker``), so a hung or crashed
case cannot stop the suite. The worker builds the model and the generated code first (setup,
not timed; a cold cache may derive for minutes, bounded by ``--timeout-setup``), then runs
``flexbvp.solve`` with the method forced, ``--repeats`` times. Each run is bounded by
``--timeout-per-run`` seconds (then it is recorded as ``timeout`` and the process is killed).
A run that did not converge records its failure and message and is not timed;
the solver is deterministic, so after a failure or a timeout the pair is not repeated. The
reported wall time is the median over the converged runs.

Evaluation counts: ``Planning.bvp`` (R scale -> BVP) is wrapped so that ``fun`` and ``fun_jac``
count the points they are called on (one call on ``m`` points counts ``m``), everything the
continuation does at every step included. Each worker's address space is capped
(``--memory-limit-gb``): a solve that raises ``MemoryError`` is recorded as ``error``.

``--only`` is a regular expression searched in the problem names. ``--merge`` keeps the entries
of an existing ``suite.json`` for the (problem, method) pairs not run now. ``--growth``
times nothing: it writes ``growth.md``, the growth rates of the state-costate system along each
problem's optimum (see :func:`growth_analysis`). Output (in ``--output-dir``,
default ``benchmarks/results``): ``suite.json`` (raw), ``suite.md`` (the table), and the plots
``time_per_problem.png`` and ``success_map.png``.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import os
import platform
import queue
import re
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
METHODS = ("collocation", "shooting")


# ----------------------------------------------------------------------------- the problem set


def _example(name: str):
    from flexbvp import load_example

    return load_example(name)


def _variant(edit: Callable[[dict], None], name: str) -> Callable:
    """A builder: p1 through ``to_dict`` -> ``edit`` -> ``parse_problem`` (validated again)."""

    def build():
        from flexbvp import parse_problem

        document = _example("paper-deflection").to_dict()
        edit(document)
        document["name"] = name
        return parse_problem(document, source=f"suite:{name}")

    return build


def _set_t_final(value: float):
    def edit(document):
        document["task"]["t_final"] = value

    return edit


def _set_R(value: float):
    def edit(document):
        document["objective"]["R"] = [[value]]

    return edit


def _scale_link2_stiffness(factor: float):
    def edit(document):
        link = document["robot"]["links"][1]
        link["youngs_modulus"] = factor * float(link["youngs_modulus"])

    return edit


def _set_link2_modes(modes: int):
    def edit(document):
        document["robot"]["links"][1]["modes"] = modes
        document["objective"]["C"] = "identity"  # to_dict wrote it out for 2 modes
        # one value per elastic coordinate, so broadcast the zero start again
        document["initial"]["phi"] = 0.0
        document["initial"]["phi_dot"] = 0.0

    return edit


#: name -> (builder, what it varies against p1). The base values of p1 (tf = 2 s, R = 1e-6,
#: EI x1, 2 modes) are p1 itself and are not repeated.
PROBLEMS: dict[str, tuple[Callable, str]] = {
    "paper-deflection": (
        lambda: _example("paper-deflection"),
        "p1: tf 2 s, R 1e-6, EI x1, 2 modes",
    ),
    "paper-joint-velocity": (lambda: _example("paper-joint-velocity"), "p2: joint velocity"),
    "deflection-tf1": (_variant(_set_t_final(1.0), "deflection-tf1"), "p1, tf = 1 s"),
    "deflection-tf3": (_variant(_set_t_final(3.0), "deflection-tf3"), "p1, tf = 3 s"),
    "deflection-R1e-2": (_variant(_set_R(1e-2), "deflection-R1e-2"), "p1, R = 1e-2"),
    "deflection-R1e-4": (_variant(_set_R(1e-4), "deflection-R1e-4"), "p1, R = 1e-4"),
    "deflection-EIx0.3": (
        _variant(_scale_link2_stiffness(0.3), "deflection-EIx0.3"),
        "p1, link-2 EI x 0.3",
    ),
    "deflection-EIx3": (
        _variant(_scale_link2_stiffness(3.0), "deflection-EIx3"),
        "p1, link-2 EI x 3",
    ),
    "deflection-modes1": (_variant(_set_link2_modes(1), "deflection-modes1"), "p1, 1 mode"),
    "deflection-modes3": (_variant(_set_link2_modes(3), "deflection-modes3"), "p1, 3 modes"),
    "deflection-modes4": (_variant(_set_link2_modes(4), "deflection-modes4"), "p1, 4 modes"),
    "three-link": (lambda: _example("three-link"), "three-link example (R + F3 + F3)"),
}


# ----------------------------------------------------------------------------- worker side


class _Counter:
    """``fun`` or ``fun_jac`` that adds the number of points of every call to ``counts[key]``."""

    def __init__(self, function: Callable, counts: dict, key: str):
        self.function = function
        self.counts = counts
        self.key = key

    def __call__(self, t, y):
        shape = getattr(y, "shape", ())
        self.counts[self.key] += int(shape[1]) if len(shape) == 2 else 1
        return self.function(t, y)


def _counting(planning, counts: dict) -> None:
    """Make ``planning.bvp(R_scale)`` hand out problems whose callbacks count points."""
    family = planning.bvp

    def counted(R_scale):
        bvp = family(R_scale)
        jac = None if bvp.fun_jac is None else _Counter(bvp.fun_jac, counts, "njev")
        return dataclasses.replace(bvp, fun=_Counter(bvp.fun, counts, "nfev"), fun_jac=jac)

    planning.bvp = counted


def _code_fingerprint() -> dict:
    """Which flexbvp the worker imported: git HEAD and a hash of the package's sources.

    Others may edit the library while a long suite runs; this says which entries share code.
    """
    import hashlib

    import flexbvp

    package = Path(flexbvp.__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted(package.rglob("*.py")):
        digest.update(path.relative_to(package).as_posix().encode())
        digest.update(path.read_bytes())
    head = subprocess.run(
        ["git", "rev-parse", "--short", "HEAD"],
        cwd=package,
        capture_output=True,
        text=True,
        check=False,
    ).stdout.strip()
    return {"git_head": head or None, "source_sha256": digest.hexdigest()[:12]}


def _emit(record: dict) -> None:
    print(json.dumps(record), flush=True)


def _limit_memory(gigabytes: float) -> None:
    """Cap this process's address space: a runaway mesh then fails here, not the machine."""
    import resource

    if gigabytes > 0:
        limit = int(gigabytes * 2**30)
        resource.setrlimit(resource.RLIMIT_AS, (limit, limit))


def _worker(name: str, method: str, repeats: int, memory_gb: float) -> int:
    _limit_memory(memory_gb)
    from flexbvp import build, solve

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    started = time.perf_counter()
    problem = PROBLEMS[name][0]()
    planning = build(problem, progress=progress)  # setup: derivation or cache load, not timed
    counts = {"nfev": 0, "njev": 0}
    _counting(planning, counts)
    settings = {
        "t_final": problem.task.t_final,
        "R": [list(row) for row in problem.objective.R],
        "tol": problem.solver.tol,
        "max_nodes": problem.solver.max_nodes,
    }
    _emit(
        {
            "event": "ready",
            "build_s": time.perf_counter() - started,
            "code": _code_fingerprint(),
            "settings": settings,
        }
    )
    for repeat in range(repeats):
        counts.update(nfev=0, njev=0)
        _emit({"event": "start", "repeat": repeat})
        t0 = time.perf_counter()
        try:
            solution = solve(problem, method=method, planning=planning, progress=progress)
        except MemoryError:
            # not a result the library returns: it raised. Record it as such and stop.
            _emit(
                {
                    "event": "crash",
                    "repeat": repeat,
                    "message": f"MemoryError (address space "
                    f"capped at {memory_gb:g} GB) after {time.perf_counter() - t0:.1f} s",
                    "nfev": counts["nfev"],
                    "njev": counts["njev"],
                }
            )
            return 3
        wall = time.perf_counter() - t0
        stats = solution.stats
        run = {
            "event": "run",
            "repeat": repeat,
            "success": bool(solution.success),
            "message": solution.message,
            "method_used": stats.method,
            "solver_time_s": stats.time_s,
            "nodes": stats.nodes,
            "iterations": stats.iterations,
            "max_residual": stats.max_residual,
            "continuation_steps": stats.continuation_steps,
            "failed_steps": sum(not step["success"] for step in stats.steps),
            "steps": stats.steps,
            "nfev": counts["nfev"],
            "njev": counts["njev"],
        }
        if solution.success:
            # only a converged run is a time
            run["wall_s"] = wall
            run["cost"] = solution.cost
            metrics = solution.metrics
            run["metrics"] = {
                key: metrics[key]
                for key in (
                    "J_deflection",
                    "J_joint_velocity",
                    "max_tip_deflection",
                    "max_tracking_error",
                )
            }
        _emit(run)
        if not solution.success:
            break
    return 0


# ----------------------------------------------------------------------------- driver side


def _reader(stream, lines: queue.Queue) -> None:
    for line in stream:
        lines.put(line)
    lines.put(None)


def _kill(process: subprocess.Popen) -> None:
    """End the worker we started and its children (its own process group)."""
    try:
        os.killpg(process.pid, signal.SIGKILL)
    except ProcessLookupError:
        pass
    process.wait()


def _tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(encoding="utf-8", errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


def run_pair(name: str, method: str, args, log_dir: Path, progress) -> dict:
    """Run one (problem, method) pair in a worker process; never raises for a bad case."""
    env = dict(os.environ)
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    log = log_dir / f"{name}--{method}.log"
    command = [sys.executable, str(Path(__file__).resolve()), "--worker", name, method]
    command += ["--repeats", str(args.repeats), "--memory-limit-gb", str(args.memory_limit_gb)]
    entry = {
        "problem": name,
        "method": method,
        "runs": [],
        "build_s": None,
        "status": None,
        "message": "",
    }
    with open(log, "w", encoding="utf-8") as stderr:
        process = subprocess.Popen(
            command,
            env=env,
            stdout=subprocess.PIPE,
            stderr=stderr,
            text=True,
            start_new_session=True,
        )
        lines: queue.Queue = queue.Queue()
        threading.Thread(target=_reader, args=(process.stdout, lines), daemon=True).start()
        deadline = time.monotonic() + args.timeout_setup
        phase = "setup"
        while True:
            try:
                line = lines.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                _kill(process)
                entry["status"] = "timeout"
                limit = args.timeout_setup if phase == "setup" else args.timeout_per_run
                entry["message"] = f"{phase} exceeded {limit:g} s"
                # how far it got: the worker's last progress line (continuation steps)
                last = _tail(log, 1).strip()
                if last:
                    entry["message"] += f"; last progress: {last}"
                break
            if line is None:  # the worker ended
                code = process.wait()
                if entry["status"] is None and (code != 0 or not entry["runs"]):
                    entry["status"] = "error"
                    # the exception is the last line of the worker's stderr
                    entry["message"] = f"worker exited with code {code}: {_tail(log, 1)}"
                    entry["stderr_tail"] = _tail(log, 15)
                break
            try:
                record = json.loads(line)
            except json.JSONDecodeError:
                continue  # stray output of a library on stdout
            event = record.pop("event", None)
            if event == "ready":
                entry["build_s"] = record["build_s"]
                entry["code"] = record.get("code")
                entry["settings"] = record.get("settings")
            elif event == "start":
                phase = f"run {record['repeat'] + 1}"
                deadline = time.monotonic() + args.timeout_per_run
            elif event == "crash":
                entry["status"] = "error"
                entry["message"] = f"solve raised {record['message']}"
                entry["crash"] = record
            elif event == "run":
                entry["runs"].append(record)
                outcome = (
                    f"{record['wall_s']:.2f} s"
                    if record["success"]
                    else f"failed: {record['message']}"
                )
                progress(f"  {name} / {method} run {record['repeat'] + 1}: {outcome}")
                deadline = time.monotonic() + args.timeout_per_run
    return _summarise(entry)


def _summarise(entry: dict) -> dict:
    runs = entry["runs"]
    converged = [run for run in runs if run["success"]]
    if entry["status"] is None:
        if runs and all(run["success"] for run in runs):
            entry["status"] = "converged"
        else:
            entry["status"] = "failed"
            entry["message"] = next(run["message"] for run in runs if not run["success"])
    elif entry["status"] == "timeout" and converged:
        # an earlier repeat converged: keep its numbers, the status still says what happened
        entry["message"] += f" (after {len(converged)} converged run(s))"
    entry["success"] = entry["status"] == "converged"
    if converged:
        walls = [run["wall_s"] for run in converged]
        last = converged[-1]
        entry.update(
            wall_median_s=statistics.median(walls),
            wall_min_s=min(walls),
            wall_max_s=max(walls),
            timed_runs=len(walls),
            cost=last["cost"],
            metrics=last["metrics"],
        )
    shown = converged[-1] if converged else (runs[-1] if runs else None)
    if shown is not None:
        for key in (
            "nodes",
            "nfev",
            "njev",
            "max_residual",
            "continuation_steps",
            "failed_steps",
            "method_used",
        ):
            entry[key] = shown[key]
    return entry


def _agreement(entries: list[dict]) -> dict[str, float]:
    """Problem -> |J_coll - J_shoot| / max(|J_coll|, |J_shoot|) where both converged."""
    costs: dict[str, dict[str, float]] = {}
    for entry in entries:
        if entry.get("success"):
            costs.setdefault(entry["problem"], {})[entry["method"]] = entry["cost"]["total"]
    out = {}
    for problem, by_method in costs.items():
        if len(by_method) >= 2:
            a, b = by_method["collocation"], by_method["shooting"]
            out[problem] = abs(a - b) / max(abs(a), abs(b))
    return out


# ----------------------------------------------------------------------------- reporting


def _format_time(seconds: float | None) -> str:
    if seconds is None:
        return ""
    return f"{seconds:.2f} s" if seconds >= 0.1 else f"{seconds * 1e3:.1f} ms"


def _g(value, digits: int = 4) -> str:
    if value is None or (isinstance(value, float) and not math.isfinite(value)):
        return ""
    return f"{value:.{digits}g}"


def _table(entries: list[dict], agreement: dict[str, float]) -> str:
    lines = [
        "| problem | method | success | wall median | nodes/arcs | fun evals | jac evals | "
        "residual "
        "| cost | steps (failed) | cost agreement |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for e in entries:
        status = {
            "converged": "yes",
            "failed": "**no**",
            "timeout": "**timeout**",
            "error": "**error**",
        }[e["status"]]
        wall = _format_time(e.get("wall_median_s"))
        if wall and e.get("timed_runs", 0) > 1:
            wall += f" ({e['timed_runs']} runs)"
        steps = ""
        if e.get("continuation_steps") is not None:
            steps = f"{e['continuation_steps']} ({e['failed_steps']})"
        cost = _g(e["cost"]["total"], 6) if e.get("success") else ""
        agree = _g(agreement.get(e["problem"]), 2)
        cells = [
            e["problem"],
            e["method"],
            status,
            wall,
            str(e.get("nodes", "")),
            str(e.get("nfev", "")),
            str(e.get("njev", "")),
            _g(e.get("max_residual"), 2),
            cost,
            steps,
            agree,
        ]
        lines.append("| " + " | ".join(cells) + " |")
    return "\n".join(lines)


def _failures(entries: list[dict]) -> str:
    rows = [e for e in entries if not e.get("success")]
    if not rows:
        return "Every run converged."
    out = ["Runs that did not converge (message of the solver, or of the harness):", ""]
    for e in rows:
        message = e["message"]
        if e["status"] == "error" and "\n" in message:  # entries written before the one-line form
            message = message.split(":", 1)[0] + ": " + message.strip().splitlines()[-1]
        out.append(f"- `{e['problem']}` / {e['method']}: {e['status']} — {message}")
    return "\n".join(out)


def _plots(entries: list[dict], methods: list[str], directory: Path) -> None:
    import numpy as np
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.colors import ListedColormap
    from matplotlib.figure import Figure
    from matplotlib.patches import Patch

    problems = list(dict.fromkeys(e["problem"] for e in entries))
    lookup = {(e["problem"], e["method"]): e for e in entries}
    colours = {"collocation": "#1f77b4", "shooting": "#ff7f0e"}

    # grouped bars of the median wall time, log scale; a missing bar is marked with its status
    figure = Figure(figsize=(max(8.0, 0.9 * len(problems) + 2), 5.0), layout="constrained")
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    width = 0.8 / len(methods)
    x = np.arange(len(problems))
    times = [e["wall_median_s"] for e in entries if e.get("wall_median_s")]
    floor = min(times) / 3 if times else 0.1
    for k, method in enumerate(methods):
        offset = (k - (len(methods) - 1) / 2) * width
        for i, problem in enumerate(problems):
            e = lookup.get((problem, method))
            if e is None:
                continue
            if e.get("success"):
                axes.bar(
                    x[i] + offset, e["wall_median_s"], width, color=colours.get(method, "grey")
                )
            else:
                mark = {"failed": "F", "timeout": "T", "error": "E"}[e["status"]]
                axes.text(
                    x[i] + offset,
                    floor * 1.2,
                    mark,
                    ha="center",
                    va="bottom",
                    color="red",
                    fontweight="bold",
                )
    handles = [Patch(color=colours.get(method, "grey"), label=method) for method in methods]
    axes.set_yscale("log")
    axes.set_ylim(bottom=floor)
    axes.set_xticks(x, problems, rotation=35, ha="right")
    axes.set_ylabel("wall time, median of converged runs (s)")
    axes.set_title("Solve time per problem (F = did not converge, T = timeout, E = error)")
    axes.legend(handles=handles)
    axes.grid(axis="y", which="both", alpha=0.3)
    figure.savefig(directory / "time_per_problem.png", dpi=120)

    # success map: problems x methods
    codes = {"converged": 0, "failed": 1, "timeout": 2, "error": 3, None: 4}
    grid = np.array(
        [
            [codes[lookup[(p, m)]["status"] if (p, m) in lookup else None] for m in methods]
            for p in problems
        ]
    )
    figure = Figure(
        figsize=(2.2 * len(methods) + 3.5, 0.45 * len(problems) + 1.5), layout="constrained"
    )
    FigureCanvasAgg(figure)
    axes = figure.add_subplot()
    cmap = ListedColormap(["#4caf50", "#e53935", "#fb8c00", "#8e24aa", "#bdbdbd"])
    axes.imshow(grid, cmap=cmap, vmin=-0.5, vmax=4.5, aspect="auto")
    for i, p in enumerate(problems):
        for j, m in enumerate(methods):
            e = lookup.get((p, m))
            text = "not run" if e is None else e["status"]
            if e is not None and e.get("success"):
                text = _format_time(e["wall_median_s"])
            axes.text(j, i, text, ha="center", va="center", fontsize=8)
    axes.set_xticks(range(len(methods)), methods)
    axes.set_yticks(range(len(problems)), problems)
    axes.set_title(
        "converged (green) / failed (red) / timeout (orange) / error (purple)", fontsize=9
    )
    figure.savefig(directory / "success_map.png", dpi=120)


def _environment() -> str:
    from importlib import metadata

    versions = []
    for package in ("flexbvp", "numpy", "scipy"):
        try:
            versions.append(f"{package} {metadata.version(package)}")
        except metadata.PackageNotFoundError:
            versions.append(f"{package} (not installed)")
    load = ""
    if hasattr(os, "getloadavg"):
        load = f"; load average at the end {os.getloadavg()[0]:.1f}"
    return (
        f"Python {platform.python_version()} on {platform.platform()}, {os.cpu_count()} "
        f"CPUs{load}; " + ", ".join(versions)
    )


def _write(
    entries: list[dict],
    methods: list[str],
    runs_info: list[dict],
    directory: Path,
    environment: str | None = None,
) -> str:
    order = {name: i for i, name in enumerate(PROBLEMS)}
    entries = sorted(
        entries, key=lambda e: (order.get(e["problem"], 99), METHODS.index(e["method"]))
    )
    methods = [m for m in METHODS if any(e["method"] == m for e in entries)]
    agreement = _agreement(entries)
    document = {
        "invocations": runs_info,
        "environment": environment or _environment(),
        "entries": entries,
        "cost_agreement": agreement,
    }
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "suite.json").write_text(json.dumps(document, indent=1), encoding="utf-8")
    versions: dict[str, list[str]] = {}
    for e in entries:
        code = e.get("code") or {}
        key = (
            f"git {code.get('git_head')}, sources {code.get('source_sha256')}"
            if code
            else "not recorded"
        )
        versions.setdefault(key, []).append(f"{e['problem']}/{e['method']}")
    if len(versions) == 1:
        code_line = (
            f"flexbvp code of every entry: {next(iter(versions))} (HEAD plus working-tree edits)."
        )
    else:
        code_line = (
            "The entries ran on different flexbvp code (others edited it meanwhile): "
            + "; ".join(f"{key}: {', '.join(pairs)}" for key, pairs in versions.items())
        )
    commands = "\n".join(f"- `{info['command']}` ({info['date']})" for info in runs_info)
    describe = "\n".join(
        f"- `{name}`: {what}"
        for name, (_, what) in PROBLEMS.items()
        if any(e["problem"] == name for e in entries)
    )
    report = "\n".join(
        [
            "# Problem suite: collocation vs multiple shooting",
            "",
            "Produced by:",
            "",
            commands,
            "",
            document["environment"],
            "",
            code_line,
            "",
            "Each (problem, method) in its own process; the model build is outside the timing; "
            "wall = median over the converged runs of `flexbvp.solve` with the method forced "
            "(a run that did not converge is not timed). `nodes/arcs`: collocation nodes or "
            "shooting arcs at the end; `fun evals`/`jac evals`: points at which the state-costate "
            "right-hand side and its Jacobian were evaluated, all continuation steps included; "
            "`residual`: the method's own final measure (collocation: relative collocation "
            "residual; shooting: scaled continuity/boundary defect); `cost`: total ∫F dt; "
            "`steps`: continuation steps (of which failed and retried with a smaller step); "
            "`cost agreement`: |J_coll − J_shoot| / max(|J_coll|, |J_shoot|) where both converged.",
            "",
            "Problems:",
            "",
            describe,
            "",
            _table(entries, agreement),
            "",
            _failures(entries),
            "",
        ]
    )
    (directory / "suite.md").write_text(report, encoding="utf-8")
    _plots(entries, methods, directory)
    return report


def growth_analysis(names: list[str], directory: Path, progress, command: str) -> str:
    """How fast the state-costate system grows and decays along each problem's optimum.

    For each problem: the collocation solution (not timed), then the eigenvalues of
    ``df/dy`` (the Hamiltonian system's Jacobian, at the requested R) at every mesh node. ``g(t)``
    = the largest ``|Re lambda|`` there; ``max g`` and the growth exponent ``int g dt`` say how
    far an initial-value integration over ``[0, tf]`` amplifies errors (by up to
    ``exp(int g dt)``), hence how many shooting arcs the problem needs. Written to
    ``growth.md`` beside the suite's results, with the arcs the suite's shooting runs used.
    """
    import numpy as np

    from flexbvp import build, solve

    arcs = {}
    previous = directory / "suite.json"
    if previous.exists():
        for e in json.loads(previous.read_text(encoding="utf-8"))["entries"]:
            if e["method"] == "shooting" and e.get("success"):
                arcs[e["problem"]] = e["nodes"]
    lines = [
        "# Growth rates of the state-costate system along the optimum",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M')}. g(t) = max |Re eig(df/dy)| on the "
        "collocation "
        "solution's mesh at the requested R; `exponent` = ∫ g dt over [0, tf]; `arcs` = the arcs "
        "the suite's converged shooting run used (from suite.json).",
        "",
        "| problem | state-costate size | collocation | max g (1/s) | exponent ∫ g dt | arcs "
        "(suite, shooting) |",
        "|---|---|---|---|---|---|",
    ]
    for name in names:
        problem = PROBLEMS[name][0]()
        planning = build(problem)
        solution = solve(problem, method="collocation", planning=planning)
        n = 2 * planning.ocp.layout.N
        if not solution.success:
            lines.append(f"| {name} | {n} | did not converge | | | {arcs.get(name, '')} |")
            progress(f"{name}: collocation did not converge ({solution.message})")
            continue
        t, y = solution.mesh, solution.y_mesh
        jac = planning.bvp(1.0).fun_jac(t, y)
        rates = np.max(np.abs(np.linalg.eigvals(np.moveaxis(jac, 2, 0)).real), axis=1)
        exponent = float(np.sum(0.5 * (rates[1:] + rates[:-1]) * np.diff(t)))
        lines.append(
            f"| {name} | {n} | {t.size} nodes | {rates.max():.4g} | {exponent:.4g} | "
            f"{arcs.get(name, '')} |"
        )
        progress(f"{name}: max g {rates.max():.4g} 1/s, exponent {exponent:.4g}")
    text = "\n".join(lines) + "\n"
    directory.mkdir(parents=True, exist_ok=True)
    (directory / "growth.md").write_text(text, encoding="utf-8")
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--repeats", type=int, default=3, help="runs per pair (median of converged)"
    )
    parser.add_argument("--only", default=None, help="regular expression searched in problem names")
    parser.add_argument("--methods", default="collocation,shooting", help="comma-separated methods")
    parser.add_argument("--timeout-per-run", type=float, default=300.0, help="seconds per solve")
    parser.add_argument(
        "--timeout-setup",
        type=float,
        default=3600.0,
        help="seconds for the model build of a pair (a cold cache derives with SymPy)",
    )
    parser.add_argument(
        "--memory-limit-gb",
        type=float,
        default=6.0,
        help="address-space cap of each worker (0: none)",
    )
    parser.add_argument("--output-dir", default=str(HERE / "results"), help="where the results go")
    parser.add_argument(
        "--merge",
        action="store_true",
        help="keep the entries of an existing suite.json for pairs not run now",
    )
    parser.add_argument("--list", action="store_true", help="list the problems and exit")
    parser.add_argument(
        "--report",
        action="store_true",
        help="run nothing: rewrite suite.md and the plots from an existing suite.json",
    )
    parser.add_argument(
        "--growth",
        action="store_true",
        help="instead of timing: growth rates of the state-costate system (growth.md)",
    )
    parser.add_argument("--worker", nargs=2, metavar=("PROBLEM", "METHOD"), help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.list:
        for name, (_, what) in PROBLEMS.items():
            print(f"{name:24s} {what}")
        return 0
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    methods = [m.strip() for m in args.methods.split(",") if m.strip()]
    unknown = [m for m in methods if m not in METHODS]
    if unknown or not methods:
        parser.error(
            f"--methods must be a comma-separated subset of {','.join(METHODS)} (got "
            f"{args.methods!r})"
        )
    if args.worker:
        name, method = args.worker
        return _worker(name, method, args.repeats, args.memory_limit_gb)
    names = [n for n in PROBLEMS if args.only is None or re.search(args.only, n)]
    if not names:
        parser.error(f"--only {args.only!r} matches none of: {', '.join(PROBLEMS)}")

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    directory = Path(args.output_dir)
    if args.report:
        document = json.loads((directory / "suite.json").read_text(encoding="utf-8"))
        print(
            _write(
                document["entries"],
                methods,
                document["invocations"],
                directory,
                environment=document.get("environment"),
            )
        )
        return 0
    if args.growth:
        command = " ".join(
            ["python", "benchmarks/suite.py"] + list(argv if argv is not None else sys.argv[1:])
        )
        print(growth_analysis(names, directory, progress, command))
        return 0
    log_dir = directory / "logs"
    log_dir.mkdir(parents=True, exist_ok=True)
    shown = [Path(sys.executable).name, "benchmarks/suite.py"] + (
        argv if argv is not None else sys.argv[1:]
    )
    info = {
        "command": " ".join(shown),
        "date": time.strftime("%Y-%m-%d %H:%M"),
        "problems": names,
        "methods": methods,
    }
    entries, runs_info = [], [info]
    previous = directory / "suite.json"
    if args.merge and previous.exists():
        old = json.loads(previous.read_text(encoding="utf-8"))
        now = {(n, m) for n in names for m in methods}
        entries = [e for e in old["entries"] if (e["problem"], e["method"]) not in now]
        kept = {(e["problem"], e["method"]) for e in entries}
        runs_info = [
            i
            for i in old.get("invocations", [])
            if any((n, m) in kept for n in i["problems"] for m in i["methods"])
        ] + [info]
    began = time.perf_counter()
    for name in names:
        for method in methods:
            progress(f"{name} / {method} ...")
            entry = run_pair(name, method, args, log_dir, progress)
            progress(
                f"  -> {entry['status']}" + (f" ({entry['message']})" if entry["message"] else "")
            )
            entries.append(entry)
            _write(entries, methods, runs_info, directory)  # keep results of a long suite so far
    report = _write(entries, methods, runs_info, directory)
    print(report)
    progress(f"suite done in {time.perf_counter() - began:.0f} s; written to {directory}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
