"""Where the time and the memory of a ``flexbvp solve`` go, phase by phase.

    python benchmarks/profile_solve.py PROBLEM.yaml [--objective KIND] [--serial] [--no-plots]
                                       [--no-cprofile] [--tracemalloc] [--output FILE.md]

``PROBLEM.yaml`` may also be the name of a built-in example (``paper-deflection``,
``three-link-1e-6``, ...). ``--objective`` replaces ``objective.kind`` (``joint_velocity``,
``deflection``, ...) and the problem's name gains it as a suffix.

The command runs in this process exactly as ``flexbvp solve PROBLEM -o TMP --force --quiet``
would (:func:`flexbvp.cli.main`), after importing what that command imports (timed as the
import phase: the command line, then the solver, then the outputs' modules). The solve is cut
into phases by wrapping the functions that begin them (the model's build, the first guess, the
direct starts, the continuations, Jacobi's check, the diagnostics with the stiffening estimate
and the residual vibration, the files, the figures, the report); every phase reports

- its wall time, inclusive and exclusive of the phases inside it;
- the largest resident memory seen while it ran (``/proc/self/statm`` sampled every 5 ms, and
  ``getrusage``'s process peak when the peak rose inside it: that one is exact);
- with ``--tracemalloc``, the peak of the Python and NumPy allocations inside it (slower);
- with cProfile (the default), its exclusive time split into kinds of work: linear algebra,
  the collocation's residual and Jacobian assembly, the model's and the OCP's generated code,
  the mesh refinement and error estimate, ODE integration, the direct method, plotting, files,
  imports. A function of NumPy, SciPy or the interpreter that belongs to none of these is
  counted with the code that called it (split over its callers as cProfile saw them).

Every continuation step is listed from the solve's own events (nodes, Newton iterations, time).
cProfile slows Python-heavy code (figures, small arrays) by up to 3x: the phase times are then
larger than a plain run's; ``--no-cprofile`` times the phases alone. On a machine with a free
second core the second direct start runs in a forked process (flexbvp.search.background), whose
work this profile cannot see: only the wait for it. ``--serial`` keeps the process on one core,
which switches the fork off (``taskset -c 0`` does the same from outside).
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import logging
import os
import platform
import pstats
import resource
import shlex
import sys
import tempfile
import threading
import time
import tracemalloc
from collections import defaultdict
from dataclasses import dataclass, field
from pathlib import Path

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results"

# ----------------------------------------------------------------------------- memory


def resident_bytes() -> int:
    """The process's resident memory now (Linux; 0 elsewhere)."""
    try:
        with open("/proc/self/statm", encoding="ascii") as stream:
            return int(stream.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")
    except (OSError, ValueError):
        return 0


def peak_resident_bytes() -> int:
    """The process's peak resident memory so far (``getrusage``, kilobytes on Linux)."""
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss * 1024


# ----------------------------------------------------------------------------- phases


@dataclass
class Phase:
    """What one phase (a label) cost, over all its calls."""

    label: str
    order: int
    calls: int = 0
    inclusive_s: float = 0.0
    exclusive_s: float = 0.0
    peak_rss: int = 0
    process_peak_rose: bool = False
    peak_traced: int = 0
    profile: cProfile.Profile | None = None


@dataclass
class _Open:
    phase: Phase
    started: float
    child_s: float = 0.0
    peak_rss: int = 0
    peak_traced: int = 0
    maxrss_before: int = 0


@dataclass
class PhaseRecorder:
    """Wraps the functions that begin phases; keeps a stack of the open ones.

    Each phase has a cProfile profiler of its own, enabled while it is the innermost open
    phase, so that its profile is its exclusive work.
    """

    use_cprofile: bool = True
    trace_memory: bool = False
    phases: dict = field(default_factory=dict)
    stack: list = field(default_factory=list)

    def phase(self, label: str) -> Phase:
        if label not in self.phases:
            profile = cProfile.Profile() if self.use_cprofile else None
            self.phases[label] = Phase(label, len(self.phases), profile=profile)
        return self.phases[label]

    def _fold_memory(self) -> None:
        """Bring every open phase's peaks up to date (at each boundary and by the sampler)."""
        rss = resident_bytes()
        traced = tracemalloc.get_traced_memory()[1] if self.trace_memory else 0
        for entry in self.stack:
            entry.peak_rss = max(entry.peak_rss, rss)
            entry.peak_traced = max(entry.peak_traced, traced)
        if self.trace_memory:
            tracemalloc.reset_peak()

    def enter(self, label: str) -> None:
        self._fold_memory()
        if self.stack and self.stack[-1].phase.profile is not None:
            self.stack[-1].phase.profile.disable()
        phase = self.phase(label)
        self.stack.append(_Open(phase, time.perf_counter(), maxrss_before=peak_resident_bytes()))
        self._fold_memory()
        if phase.profile is not None:
            phase.profile.enable()

    def leave(self) -> None:
        entry = self.stack[-1]
        if entry.phase.profile is not None:
            entry.phase.profile.disable()
        self._fold_memory()
        self.stack.pop()
        elapsed = time.perf_counter() - entry.started
        phase = entry.phase
        phase.calls += 1
        phase.inclusive_s += elapsed
        phase.exclusive_s += elapsed - entry.child_s
        phase.peak_rss = max(phase.peak_rss, entry.peak_rss)
        phase.peak_traced = max(phase.peak_traced, entry.peak_traced)
        phase.process_peak_rose |= peak_resident_bytes() > entry.maxrss_before
        if self.stack:
            self.stack[-1].child_s += elapsed
            if self.stack[-1].phase.profile is not None:
                self.stack[-1].phase.profile.enable()

    def wrap(self, label: str, function):
        recorder = self

        def wrapped(*args, **kwargs):
            recorder.enter(label)
            try:
                return function(*args, **kwargs)
            finally:
                recorder.leave()

        wrapped.__wrapped__ = function
        wrapped.__name__ = getattr(function, "__name__", label)
        wrapped.__doc__ = getattr(function, "__doc__", None)
        return wrapped

    def sample_memory(self, stop: threading.Event, every_s: float = 0.005) -> None:
        while not stop.wait(every_s):
            stack = list(self.stack)
            rss = resident_bytes()
            for entry in stack:
                entry.peak_rss = max(entry.peak_rss, rss)


#: ``(label, module, attribute)``: the functions that begin a phase, in the order of a solve.
#: ``attribute`` may be ``Class.method``. A function bound by name in other modules of the
#: package (``from .x import f``) is replaced there too.
PHASES = (
    ("read and check the problem file", "flexbvp.cli", "_load"),
    ("build: checks, arm model, generated code (derivation or cache load)", "flexbvp.planner",
     "build"),
    ("first guess", "flexbvp.planner", "start_of"),
    ("direct starts: start points", "flexbvp.direct.starts", "start_point"),
    ("direct starts: SQP", "flexbvp.direct.transcription", "solve_direct"),
    ("continuations (R steps, refinements)", "flexbvp.solvers.continuation", "continuation"),
    ("Jacobi's check", "flexbvp.solvers.conjugate_points", "jacobi_check"),
    ("diagnostics (warnings' checks)", "flexbvp.diagnostics", "diagnose"),
    ("stiffening estimate", "flexbvp.model.prescribed", "stiffened_tip_deflection"),
    ("residual vibration", "flexbvp.model.free_vibration", "braked_vibration"),
    ("files (summary, trajectory, npz, yaml)", "flexbvp.report", "write_files"),
    ("figures", "flexbvp.plots", "render_figures"),
    ("report.md", "flexbvp.report_markdown", "write_report_markdown"),
)
ROOT_PHASE = "the rest of the command (search logic, solution, writing)"


def install(recorder: PhaseRecorder) -> list[str]:
    """Wrap every function of :data:`PHASES` wherever the package binds it; the missing ones."""
    missing = []
    for label, module_name, attribute in PHASES:
        try:
            owner = importlib.import_module(module_name)
        except ImportError:
            missing.append(f"{module_name} (not importable)")
            continue
        *path, name = attribute.split(".")
        for part in path:
            owner = getattr(owner, part)
        original = getattr(owner, name, None)
        if original is None:
            missing.append(f"{module_name}.{attribute}")
            continue
        wrapped = recorder.wrap(label, original)
        setattr(owner, name, wrapped)
        for module in list(sys.modules.values()):
            if getattr(module, "__name__", "").startswith("flexbvp"):
                for key, value in list(vars(module).items()):
                    if value is original:
                        setattr(module, key, wrapped)
    return missing


# ----------------------------------------------------------------------------- kinds of work

_BVP_MESH = {"estimate_rms_residuals", "create_spline", "modify_mesh"}
_BVP_JACOBIAN = {
    "construct_global_jac", "compute_jac_indices", "stacked_matmul", "estimate_fun_jac",
    "estimate_bc_jac", "sys_jac",
}
_BVP_RESIDUAL = {"collocation_fun", "col_fun"}
_IMPORT_BUILTINS = ("_imp.", "marshal.loads", "builtins.__build_class__", "_io.open_code")


def own_kind(filename: str, function: str, cache_dir: str) -> str | None:
    """The kind of work a function is, or None to count it with its callers."""
    path = filename.replace("\\", "/")
    if path.startswith("<frozen importlib") or function == "<module>":
        return "import"
    if path == "~":
        if any(name in function for name in _IMPORT_BUILTINS):
            return "import"
        if "scipy.sparse.linalg" in function or "superlu" in function.lower():
            return "linear algebra"
        return None
    if cache_dir and path.startswith(cache_dir):
        return "model and OCP evaluation (generated code, arm model)"
    rules = (
        ("/sympy/", "derivation (SymPy, code generation)"),
        ("/flexbvp/codegen/", "derivation (SymPy, code generation)"),
        ("/flexbvp/model/lagrangian.py", "derivation (SymPy, code generation)"),
        ("/scipy/sparse/linalg/", "linear algebra"),
        ("/scipy/linalg/", "linear algebra"),
        ("/numpy/linalg/", "linear algebra"),
        ("/scipy/integrate/_ivp/", "ODE integration (solve_ivp)"),
        ("/flexbvp/solvers/mesh.py", "mesh refinement and error estimate"),
        ("/flexbvp/solvers/conjugate_points.py", "Jacobi's check"),
        ("/flexbvp/direct/", "direct method (transcription, SQP)"),
        ("/flexbvp/model/", "model and OCP evaluation (generated code, arm model)"),
        ("/flexbvp/ocp/", "model and OCP evaluation (generated code, arm model)"),
        ("/matplotlib/", "plotting"),
        ("/PIL/", "plotting"),
        ("/flexbvp/plots/", "plotting"),
        ("/json/", "files"),
        ("/csv.py", "files"),
        ("/yaml/", "files"),
        ("/zipfile.py", "files"),
        ("/numpy/lib/_npyio_impl.py", "files"),
        ("/flexbvp/result_files.py", "files"),
        ("/flexbvp/report", "files"),
    )
    for marker, kind in rules:
        if marker in path:
            return kind
    if path.endswith("/scipy/integrate/_bvp.py"):
        if function in _BVP_MESH:
            return "mesh refinement and error estimate"
        if function in _BVP_JACOBIAN:
            return "collocation: Jacobian assembly"
        if function in _BVP_RESIDUAL:
            return "collocation: residual"
        return "collocation: Newton steps, bookkeeping"
    if "/flexbvp/solvers/" in path:
        return "collocation: Newton steps, bookkeeping"
    if "/flexbvp/" in path:
        return "flexbvp's other Python (search, solution, diagnostics)"
    return None


def kinds_of(profile: cProfile.Profile, cache_dir: str) -> dict[str, float]:
    """Seconds per kind of work in ``profile``: each function's own time, a function of no kind
    split over its callers in proportion to the time it spent for each, up to one with a kind
    (the callers' graph as cProfile keeps it: one level of call sites, a gprof estimate)."""
    stats = pstats.Stats(profile).stats
    memo: dict = {}

    def shares(key, depth=0) -> dict[str, float]:
        """Fractions of ``key``'s time by kind."""
        if key in memo:
            return memo[key]
        filename, _, function = key
        kind = own_kind(filename, function, cache_dir)
        if kind is not None or depth > 40:
            result = {kind or "other (interpreter, NumPy)": 1.0}
        else:
            memo[key] = {"other (interpreter, NumPy)": 1.0}  # a recursion's fallback
            callers = stats[key][4]
            total = sum(edge[2] + 1e-12 for edge in callers.values())
            result = defaultdict(float)
            if not callers:
                result["other (interpreter, NumPy)"] = 1.0
            for caller, edge in callers.items():
                weight = (edge[2] + 1e-12) / total
                inherited = (
                    shares(caller, depth + 1)
                    if caller in stats
                    else {"other (interpreter, NumPy)": 1.0}  # called from another phase
                )
                for name, value in inherited.items():
                    result[name] += weight * value
            result = dict(result)
        memo[key] = result
        return result

    seconds: dict[str, float] = defaultdict(float)
    for key, (_, _, own, _, _) in stats.items():
        for kind, fraction in shares(key).items():
            seconds[kind] += own * fraction
    return dict(seconds)


def top_functions(profiles, count: int) -> list[tuple[float, float, int, str]]:
    """The ``count`` functions of most own time over all ``profiles``."""
    merged = None
    for profile in profiles:
        if merged is None:
            merged = pstats.Stats(profile)
        else:
            merged.add(profile)
    if merged is None:
        return []
    rows = []
    for (filename, line, function), (_, calls, own, cumulative, _) in merged.stats.items():
        short = filename.split("site-packages/")[-1].split("/flexbvp/")[-1]
        rows.append((own, cumulative, calls, f"{short}:{line}({function})"))
    rows.sort(reverse=True)
    return rows[:count]


# ----------------------------------------------------------------------------- events


class StepLog(logging.Handler):
    """Keeps every event of the ``"flexbvp"`` logger with the time it came."""

    def __init__(self):
        super().__init__(logging.DEBUG)
        self.records: list[tuple[float, object]] = []
        self.started = time.perf_counter()

    def emit(self, record):
        event = getattr(record, "event", None)
        if event is not None:
            self.records.append((time.perf_counter() - self.started, event))


# ----------------------------------------------------------------------------- the run


def problem_file(argument: str, objective: str | None, folder: Path) -> tuple[Path, str]:
    """A problem file to solve: ``argument`` (a path or an example's name), with ``objective``
    as its ``objective.kind`` when given; and the problem's name."""
    import yaml

    path = Path(argument)
    if path.exists():
        text = path.read_text(encoding="utf-8")
    else:
        from flexbvp.examples import example_text

        text = example_text(argument)
    document = yaml.safe_load(text)
    if objective is not None:
        document["objective"]["kind"] = objective
        document["name"] = f"{document['name']}-{objective.replace('_', '-')}"
    target = folder / "problem.yaml"
    target.write_text(yaml.safe_dump(document, sort_keys=False), encoding="utf-8")
    return target, document["name"]


def _timed_import(names) -> float:
    started = time.perf_counter()
    for name in names:
        importlib.import_module(name)
    return time.perf_counter() - started


#: What ``flexbvp solve`` imports, in three groups (the first is ``flexbvp.cli``'s own).
IMPORTS = (
    ("import: the command line (flexbvp.cli)", ("flexbvp.cli",)),
    ("import: the solver (search, planner, SciPy)", ("flexbvp.search.solve", "flexbvp.report",
                                                     "flexbvp.output_folder")),
    ("import: the outputs (diagnostics, figures)", ("flexbvp.diagnostics",
                                                    "flexbvp.model.prescribed",
                                                    "flexbvp.report_markdown",
                                                    "flexbvp.plots")),
)


def run(args) -> dict:
    work = Path(tempfile.mkdtemp(prefix="flexbvp-profile-"))
    if args.serial and hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {min(os.sched_getaffinity(0))})
    started = time.perf_counter()
    imports = []
    for label, names in IMPORTS:
        if args.no_plots:  # what the command would not import
            names = tuple(name for name in names if name != "flexbvp.plots")
        rss_before = resident_bytes()
        seconds = _timed_import(names)
        imports.append((label, seconds, resident_bytes() - rss_before))
    import_s = time.perf_counter() - started

    from flexbvp import __version__
    from flexbvp.cli import main as cli_main
    from flexbvp.codegen.cache import cache_dir
    from flexbvp.search.background import FORK_SAFE

    path, name = problem_file(args.problem, args.objective, work)
    recorder = PhaseRecorder(use_cprofile=not args.no_cprofile, trace_memory=args.tracemalloc)
    missing = install(recorder)
    steps = StepLog()
    logger = logging.getLogger("flexbvp")
    logger.addHandler(steps)
    logger.setLevel(logging.DEBUG)
    if args.tracemalloc:
        tracemalloc.start()
    stop = threading.Event()
    sampler = threading.Thread(target=recorder.sample_memory, args=(stop,), daemon=True)
    setattr(sampler, FORK_SAFE, True)  # it only reads /proc and waits: safe to fork beside
    sampler.start()
    command = ["solve", str(path), "-o", str(work / "out"), "--force", "--quiet"]
    if args.no_plots:
        command.append("--no-plots")
    steps.started = solve_started = time.perf_counter()
    recorder.enter(ROOT_PHASE)
    try:
        code = cli_main(command)
    finally:
        recorder.leave()
    solve_s = time.perf_counter() - solve_started
    stop.set()
    sampler.join()
    if args.tracemalloc:
        tracemalloc.stop()
    logger.removeHandler(steps)
    return {
        "name": name,
        "version": __version__,
        "exit_code": code,
        "imports": imports,
        "import_s": import_s,
        "solve_s": solve_s,
        "phases": recorder.phases,
        "steps": steps.records,
        "missing": missing,
        "cache_dir": str(cache_dir()),
        "peak_rss": peak_resident_bytes(),
        "summary": _summary(work / "out" / "summary.json"),
        "cores": len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else None,
    }


def _summary(path: Path) -> dict:
    import json

    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}


# ----------------------------------------------------------------------------- the report


def _mb(value: int) -> str:
    return f"{value / 2**20:.0f} MB" if value else ""


def _commit() -> str:
    """The checkout's commit (short), or "" outside a git checkout."""
    import subprocess

    try:
        done = subprocess.run(
            ["git", "rev-parse", "--short", "HEAD"],
            cwd=HERE,
            capture_output=True,
            text=True,
            check=False,
        )
    except OSError:
        return ""
    return done.stdout.strip() if done.returncode == 0 else ""


def report(result: dict, args, command: str) -> str:
    phases = sorted(result["phases"].values(), key=lambda p: p.order)
    load = os.getloadavg() if hasattr(os, "getloadavg") else None
    summary = result["summary"]
    solver = summary.get("solver", {})
    cost = summary.get("cost", {}).get("total")
    lines = [
        f"# Profile of `flexbvp solve` ({result['name']})",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M')}.",
        "",
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs "
        f"({result['cores']} given to this process), load average "
        + (", ".join(f"{v:.2f}" for v in load) if load else "n/a")
        + f" at the end. Python {platform.python_version()}, flexbvp {result['version']}"
        + (f" (commit {_commit()}). " if _commit() else ". ")
        + ("cProfile on (it slows Python-heavy phases: compare the wall times with a plain run); "
           if not args.no_cprofile else "cProfile off; ")
        + ("tracemalloc on." if args.tracemalloc else "tracemalloc off.")
        + (" One core: the second direct start runs in turn." if result["cores"] == 1 else ""),
        "",
        f"Exit code {result['exit_code']}; cost {cost}; solver time "
        f"{solver.get('time_s', float('nan')):.2f} s (`solver.time_s`); "
        f"imports {result['import_s']:.2f} s, the command after them {result['solve_s']:.2f} s; "
        f"peak resident memory of the process {_mb(result['peak_rss'])}.",
        "",
        "## Imports",
        "",
        "| what | wall | resident memory added |",
        "|---|---|---|",
    ]
    for label, seconds, added in result["imports"]:
        lines.append(f"| {label} | {seconds:.2f} s | {_mb(added)} |")
    lines += [
        "",
        "## Phases",
        "",
        "Exclusive: without the phases inside it. Peak RSS: the largest resident memory seen "
        "while the phase ran (sampled); `*`: the process's peak (getrusage) rose inside it."
        + (" Tracemalloc peak: the most Python and NumPy memory allocated since the command "
           "began (not before: the imports, the cached code) held at once while the phase ran."
           if args.tracemalloc else ""),
        "",
        "| phase | calls | wall, inclusive | wall, exclusive | peak RSS |"
        + (" tracemalloc peak |" if args.tracemalloc else ""),
        "|---|---|---|---|---|" + ("---|" if args.tracemalloc else ""),
    ]
    for phase in phases:
        if not phase.calls:
            continue
        row = (
            f"| {phase.label} | {phase.calls} | {phase.inclusive_s:.3f} s | "
            f"{phase.exclusive_s:.3f} s | {_mb(phase.peak_rss)}"
            f"{' *' if phase.process_peak_rose else ''} |"
        )
        if args.tracemalloc:
            row += f" {_mb(phase.peak_traced)} |"
        lines.append(row)
    never = [p.label for p in phases if not p.calls]
    if never:
        lines += ["", "Not entered in this solve: " + "; ".join(never) + "."]
    if result["missing"]:
        lines += ["", "Not found (not wrapped): " + ", ".join(result["missing"]) + "."]
    lines += _steps_table(result["steps"])
    if not args.no_cprofile:
        lines += _kinds_tables(phases, result["cache_dir"], args.top)
    return "\n".join(lines) + "\n"


def _steps_table(records) -> list[str]:
    from flexbvp.events import Note, Step

    lines = ["", "## The solve's events", "",
             "Each continuation step is one collocation solve: its Newton iterations are "
             "`solve_bvp`'s (one Newton solve per mesh).", "",
             "| at | event | nodes | iterations | time |", "|---|---|---|---|---|"]
    for at, event in records:
        if isinstance(event, Step):
            lines.append(
                f"| {at:.2f} s | {event.kind} step {event.index}: {event.where} ({event.how}) "
                f"{event.outcome}{' (' + event.reason + ')' if event.reason else ''} | "
                f"{event.nodes} | {event.iterations} | {event.time_s:.3f} s |"
            )
        elif isinstance(event, Note) and event.level >= logging.INFO:
            text = event.text.replace("|", "/")
            lines.append(f"| {at:.2f} s | {text[:160]} | | | |")
    return lines


def _kinds_tables(phases, cache_dir: str, top: int) -> list[str]:
    per_phase = {p.label: kinds_of(p.profile, cache_dir) for p in phases if p.calls}
    totals: dict[str, float] = defaultdict(float)
    for kinds in per_phase.values():
        for kind, seconds in kinds.items():
            totals[kind] += seconds
    order = sorted(totals, key=totals.get, reverse=True)
    whole = sum(totals.values()) or 1.0
    lines = ["", "## Kinds of work (cProfile, the phases' exclusive time)", "",
             "| kind of work | seconds | share |", "|---|---|---|"]
    for kind in order:
        lines.append(f"| {kind} | {totals[kind]:.3f} s | {100 * totals[kind] / whole:.1f} % |")
    lines += ["", "### By phase (seconds; kinds under 1 % of a phase left out)", ""]
    for label, kinds in per_phase.items():
        spent = sum(kinds.values())
        if spent <= 0:
            continue
        parts = [
            f"{kind} {seconds:.3f}"
            for kind, seconds in sorted(kinds.items(), key=lambda item: -item[1])
            if seconds >= 0.01 * spent
        ]
        lines.append(f"- **{label}** ({spent:.3f} s): " + "; ".join(parts))
    lines += ["", f"## The {top} functions of most own time (all phases)", "",
              "| own | cumulative (within its phase) | calls | function |", "|---|---|---|---|"]
    for own, cumulative, calls, name in top_functions(
        [p.profile for p in phases if p.calls], top
    ):
        lines.append(f"| {own:.3f} s | {cumulative:.3f} s | {calls} | `{name}` |")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("problem", help="a problem file, or the name of a built-in example")
    parser.add_argument("--objective", help="replace objective.kind (e.g. joint_velocity)")
    parser.add_argument("--serial", action="store_true", help="one core: no forked start")
    parser.add_argument("--no-plots", action="store_true", help="solve with --no-plots")
    parser.add_argument("--no-cprofile", action="store_true", help="phases' times only")
    parser.add_argument("--tracemalloc", action="store_true", help="Python allocations' peaks")
    parser.add_argument("--top", type=int, default=25, help="functions listed by own time")
    parser.add_argument("--output", help="markdown file to write (default: print only)")
    args = parser.parse_args(argv)
    result = run(args)
    shown = ["python", "benchmarks/profile_solve.py", *(argv if argv is not None else
                                                         sys.argv[1:])]
    text = report(result, args, shlex.join(shown))
    print(text)
    if args.output:
        Path(args.output).write_text(text, encoding="utf-8")
        print(f"written to {args.output}", file=sys.stderr)
    return 0


if __name__ == "__main__":
    sys.exit(main())
