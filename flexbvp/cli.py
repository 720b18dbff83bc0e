"""The ``flexbvp`` command: argument parsing only; every command is a library call underneath.

Exit codes (docs/outputs.md):

- 0: converged (or a command that only reads succeeded);
- 1: solved but did not converge (outputs are still written, marked so);
- 2: invalid input, usage or output location, one message per problem on stderr, no traceback
  and nothing written;
- 3: internal error: one line naming what failed (``--debug`` shows the traceback);
- 128 + N: stopped by signal N (INT 130, TERM 143, HUP 129); the message says what was kept;
- 141: stdout was closed early (a broken pipe, e.g. ``flexbvp inspect --json | head -1``).
"""

from __future__ import annotations

import argparse
import atexit
import gc
import json
import os
import signal
import sys
import threading
import time
import traceback
import warnings
from contextlib import contextmanager
from pathlib import Path

from . import streams
from ._version import __version__
from .exceptions import (
    CacheError,
    ConfigError,
    FlexbvpError,
    FlexbvpWarning,
    Interrupted,
    NoFirstGuessError,
    OutputLocationError,
    SingularReductionError,
)

EXIT_OK, EXIT_NOT_CONVERGED, EXIT_INVALID, EXIT_INTERNAL = 0, 1, 2, 3
EXIT_BROKEN_PIPE = 128 + 13
#: Longest silence on stderr during long work before a "still working" line (seconds).
HEARTBEAT_S = 10.0
DEFAULT_EXAMPLE = "paper-deflection"


def _say(line: str) -> None:
    """One line on stderr (progress, warnings, errors); if its reader has gone (``2>&1 | head``)
    the run goes on and finishes its work silently (:mod:`flexbvp.streams`)."""
    streams.write(sys.stderr, f"{line}\n")


class _Parser(argparse.ArgumentParser):
    """argparse exits with 2 on usage errors already; keep its one-line message."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(EXIT_INVALID, f"error: {message}\n")


class _Progress:
    """One line per message on stderr, with the time since the start; silent when quiet.

    While a command works, a heartbeat thread says how long it has been since the last message
    whenever nothing was said for :data:`HEARTBEAT_S` seconds, so that no stage (a derivation, a
    first guess, a long continuation step) is silent for long.
    """

    def __init__(self, quiet: bool, heartbeat: float = HEARTBEAT_S):
        self.quiet = quiet
        self.heartbeat = heartbeat
        self.start = time.perf_counter()
        self._last = self.start
        self._spoke = False
        self._since = self.start
        self._lock = threading.Lock()
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def _print(self, message: str) -> None:
        now = time.perf_counter()
        _say(f"[{now - self.start:7.2f}s] {message}")
        self._last = now

    def __call__(self, message: str) -> None:
        if self.quiet:
            return
        with self._lock:
            self._print(message)
            self._spoke = True
            self._since = self._last

    def __enter__(self) -> _Progress:
        if not self.quiet:
            self._thread = threading.Thread(target=self._beat, daemon=True, name="progress")
            # it only waits and prints: the search may fork beside it (flexbvp.search.background)
            from .search.background import FORK_SAFE

            setattr(self._thread, FORK_SAFE, True)
            self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def _beat(self) -> None:
        while not self._stop.wait(min(1.0, self.heartbeat / 4)):
            with self._lock:
                if self._spoke and time.perf_counter() - self._last >= self.heartbeat:
                    elapsed = time.perf_counter() - self._since
                    # the time since the last line, not that line again: the step it reported
                    # may be over, and the next one has not said what it is yet
                    # and what the running solve says it is on (a large arm's mesh refining);
                    # looked up, not imported: an import here would load the solvers from
                    # this thread while the main one may be importing them
                    status = sys.modules.get("flexbvp.solvers.work_status")
                    now = status.current() if status is not None else ""
                    doing = f"; now {now}" if now else ""
                    self._print(f"... still working ({elapsed:.0f} s since the last line{doing})")


def _load(config: str | None):
    from .config import load_problem
    from .examples import load_example

    if config is None:
        return load_example(DEFAULT_EXAMPLE)
    return load_problem(config)


def _command_check(args) -> int:
    from .config import parse_problem
    from .config.yaml_io import parse_yaml_text, read_text_file
    from .problem_checks import preflight
    from .sweep.spec import is_sweep_document

    # read once and parse from the text: a pipe (check <(flexbvp example NAME)) reads only once
    document = parse_yaml_text(read_text_file(args.config), args.config)
    if is_sweep_document(document):
        # the sweep's workers and pool (sweep.run) only for a sweep file
        from .sweep import SweepProgress, check_points, parse_sweep

        # a large sweep takes a while to check: a line of progress every 10 s
        progress = SweepProgress(quiet=False)
        sweep = parse_sweep(document, Path(args.config).parent, args.config, progress.note)
        check_points(sweep, progress.note)
        print(f"{args.config}: valid ({len(sweep.points)} points of {sweep.base.name})")
        return EXIT_OK
    problem = parse_problem(document, args.config)
    # every check that needs no solve, so that solve never refuses what check accepted
    checked = preflight(problem)
    n, r = problem.robot.num_joints, problem.robot.num_elastic
    print(
        f"{args.config}: valid ({problem.name}: {n} joints, {r} elastic coordinates, "
        f"objective {problem.objective.kind})"
    )
    if checked.projection.changed:
        _say(f"warning: {checked.projection.describe()}")
    return EXIT_OK


def _command_inspect(args) -> int:
    from .model.arm import Arm

    problem = _load(args.config)
    progress = _Progress(quiet=args.json)
    arm = Arm(problem.robot, progress=progress)
    s = problem.task.dimension
    n, r = arm.num_joints, arm.num_elastic
    report = arm.summary()
    report.pop("structure")
    report.update(
        {
            "name": problem.name,
            "task_dimension": s,
            "task_coordinates": list(problem.task.coordinates),
            "redundancy": n - s,
            "redundant_joints": list(problem.task.redundant_joints),
            "state_dimension": 2 * (n + r),
            "boundary_problem_dimension": 4 * (n + r),
        }
    )
    ordered = {
        key: report[key]
        for key in (
            "name",
            "joints",
            "elastic_coordinates",
            "task_dimension",
            "task_coordinates",
            "redundancy",
            "redundant_joints",
            "state_dimension",
            "boundary_problem_dimension",
            "links",
        )
    }
    if args.json:
        print(json.dumps(ordered, indent=2))
        return EXIT_OK
    print(f"{problem.name}")
    print(
        f"  joints n = {n}, elastic coordinates r = {r}, task dimension s = {s} "
        f"({', '.join(problem.task.coordinates)}), redundancy n - s = {n - s}"
    )
    print(
        f"  state x = [theta, theta_dot, Phi, Phi_dot]: {2 * (n + r)}; "
        f"boundary problem [x; lambda]: {4 * (n + r)}"
    )
    for link in ordered["links"]:
        kind = (
            f"flexible, {link['elastic_coordinates']} {link['discretization']}"
            if link["flexible"]
            else "rigid"
        )
        line = (
            f"  link {link['index']}: {kind}, length {link['length']:.6g} m, "
            f"mass {link['mass']:.6g} kg"
        )
        if link["flexible"]:
            line += (
                ", natural frequencies "
                + ", ".join(f"{w:.6g}" for w in link["natural_frequencies"])
                + " rad/s"
            )
        print(line)
    return EXIT_OK


def _command_example(args) -> int:
    from .examples import EXAMPLES, SWEEP_EXAMPLES, example_text

    if args.name is None:
        listed = {**EXAMPLES, **SWEEP_EXAMPLES}
        width = max(len(name) for name in listed)
        for name, description in listed.items():
            print(f"{name:<{width}}  {description}")
        return EXIT_OK
    sys.stdout.write(example_text(args.name))
    return EXIT_OK


def _command_schema(args) -> int:
    from .config.json_schema import print_schema

    return print_schema()


def _command_solve(args) -> int:
    from .output_folder import claim
    from .report import default_output_dir, write_staged
    from .search.solve import solve

    if args.output is not None and not args.output.strip():
        raise OutputLocationError("output folder (-o) must not be empty")
    problem = _load(args.config)
    target = Path(args.output) if args.output is not None else default_output_dir(problem)
    held = claim(target, force=args.force, kind="solve")  # before the work, not after it
    args.claim = held
    try:
        with _Progress(args.quiet) as progress:
            progress(f"flexbvp {__version__}: {problem.name}")
            solution = solve(problem, method=args.method, progress=progress)
            plots = problem.output.plots and not args.no_plots
            animate = problem.output.animate or args.animate
            write_staged(solution, held, plots=plots, animate=animate, progress=progress)
            held.commit()
            progress(f"results written to {held.shown}")
    finally:
        held.release()
    for warning in solution.warnings:
        _say(f"warning: {warning}")
    metrics = solution.metrics
    if not args.quiet:
        state = "converged" if solution.success else "did NOT converge"
        state += f" ({solution.stats.method})"
        check = solution.second_order
        if solution.success and check.checked:
            state += ", a local minimum" if check.minimum else ", NOT a minimum"
        minima = sum(e["second_order"] == "local minimum" for e in solution.extremals)
        if solution.extremals:
            state += f" ({minima} local minim{'um' if minima == 1 else 'a'} found"
            state += (
                f" among {len(solution.extremals)} extremals)"
                if len(solution.extremals) > minima
                else ")"
            )
        _say(
            f"{problem.name}: {state}; cost {solution.cost['total']:.6g}, "
            f"J_deflection {metrics['J_deflection']:.6g}, "
            f"J_joint_velocity {metrics['J_joint_velocity']:.6g}, "
            f"max tracking error {metrics['max_tracking_error']:.3g} m -> {held.shown}"
        )
    return EXIT_OK if solution.success else EXIT_NOT_CONVERGED


def _command_sweep(args) -> int:
    from .sweep import SweepProgress, load_sweep, run_sweep, with_neighbours

    progress = SweepProgress(quiet=getattr(args, "quiet", False))
    sweep = load_sweep(args.config, progress.note)
    if getattr(args, "cold", False):
        sweep = with_neighbours(sweep, False)
    done = run_sweep(
        sweep,
        args.output,
        workers=args.workers,
        scheduler=args.scheduler,
        plots=not args.no_plots,
        method=args.method,
        progress=progress,
        on_open=lambda folder: setattr(args, "claim", folder),
    )
    if not args.quiet:
        _say(
            f"{sweep.name}: {done.converged} of {done.total} points converged "
            f"({done.skipped} done before, {done.solved} now) -> {args.output}"
        )
    return EXIT_OK if done.converged == done.total else EXIT_NOT_CONVERGED


def _command_compare(args) -> int:
    from .compare import compare

    with _Progress(args.quiet) as progress:
        comparison = compare(
            args.folders,
            args.output,
            force=args.force,
            plots=not args.no_plots,
            progress=progress,
        )
    sys.stdout.write(comparison.table)
    return EXIT_OK


def _command_verify(args) -> int:
    from .verify import verify

    with _Progress(args.quiet) as progress:
        result = verify(
            args.folder,
            elements=args.elements,
            force=args.force,
            plots=not args.no_plots,
            progress=progress,
        )
    _say(
        f"{args.folder}: peak tip deflection planned {result['planned_max_tip_deflection']:.4g} m,"
        f" replayed {result['replayed_max_tip_deflection']:.4g} m (largest difference "
        f"{result['max_tip_deflection_difference']:.3g} m); residual vibration planned "
        f"{result['planned_residual_tip_deflection']:.3g} m, replayed "
        f"{result['replayed_residual_tip_deflection']:.3g} m -> {Path(args.folder) / 'verify'}"
    )
    return EXIT_OK


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(
        prog="flexbvp",
        description="Optimal trajectory planning for flexible, redundant planar arms.",
    )
    parser.add_argument("--version", action="version", version=f"flexbvp {__version__}")
    parser.add_argument(
        "--debug", action="store_true", help="show the traceback of an internal error (exit 3)"
    )
    commands = parser.add_subparsers(dest="command", required=True, parser_class=_Parser)

    solve = commands.add_parser(
        "solve", help="solve a problem file (default: the paper's deflection example)"
    )
    solve.add_argument(
        "config",
        nargs="?",
        help="problem file (YAML); omitted: the built-in paper-deflection example",
    )
    solve.add_argument(
        "-o", "--output", help="output folder (default: output.dir or ./flexbvp-results/<name>)"
    )
    solve.add_argument(
        "--method",
        choices=("auto", "collocation", "collocation6", "shooting"),
        help="override solver.method",
    )
    solve.add_argument("--no-plots", action="store_true", help="skip the figures")
    solve.add_argument("--animate", action="store_true", help="also write animation.gif")
    solve.add_argument("--force", action="store_true", help="replace an existing output folder")
    solve.add_argument("--quiet", action="store_true", help="no progress on stderr")
    solve.set_defaults(run=_command_solve)

    check = commands.add_parser("check", help="validate a problem file")
    check.add_argument("config")
    check.set_defaults(run=_command_check)

    inspect = commands.add_parser("inspect", help="describe the model of a problem file")
    inspect.add_argument("config")
    inspect.add_argument("--json", action="store_true", help="one JSON object on stdout")
    inspect.set_defaults(run=_command_inspect)

    compare = commands.add_parser(
        "compare", help="compare output folders: metrics table and overlays"
    )
    compare.add_argument(
        "folders", nargs="+", metavar="OUT", help="output folders of flexbvp solve (at least two)"
    )
    compare.add_argument("-o", "--output", help="comparison folder (default: ./flexbvp-compare)")
    compare.add_argument("--no-plots", action="store_true", help="skip the overlays")
    compare.add_argument(
        "--force", action="store_true", help="replace an existing comparison folder"
    )
    compare.add_argument("--quiet", action="store_true", help="no progress on stderr")
    compare.set_defaults(run=_command_compare)

    sweep = commands.add_parser("sweep", help="solve a problem at every point of a sweep file")
    sweep.add_argument("config", metavar="SWEEP", help="sweep file (YAML, docs/sweep.md)")
    sweep.add_argument(
        "-o", "--output", required=True, help="the sweep's folder (resumed if it exists)"
    )
    where = sweep.add_mutually_exclusive_group()
    where.add_argument("--workers", type=int, help="processes of the local pool (default: CPUs)")
    where.add_argument("--scheduler", help="tcp://HOST:PORT of a Dask scheduler to run on instead")
    sweep.add_argument(
        "--method",
        choices=("auto", "collocation", "collocation6", "shooting"),
        help="override solver.method",
    )
    sweep.add_argument("--cold", action="store_true", help="no neighbour starts: every point cold")
    sweep.add_argument("--no-plots", action="store_true", help="skip the figures")
    sweep.add_argument("--quiet", action="store_true", help="no progress on stderr")
    sweep.set_defaults(run=_command_sweep)
    verify = commands.add_parser(
        "verify", help="replay a plan in Exudyn (extra 'verify') and compare: OUT/verify/"
    )
    verify.add_argument("folder", metavar="OUT", help="an output folder of flexbvp solve")
    verify.add_argument(
        "--elements", type=int, default=12, help="ANCF elements per flexible link (default 12)"
    )
    verify.add_argument("--no-plots", action="store_true", help="skip the figures")
    verify.add_argument("--force", action="store_true", help="replace an existing OUT/verify")
    verify.add_argument("--quiet", action="store_true", help="no progress on stderr")
    verify.set_defaults(run=_command_verify)

    schema = commands.add_parser("schema", help="print the JSON Schema of problem files")
    schema.set_defaults(run=_command_schema)

    from .export_commands import add_parsers

    add_parsers(commands)  # export, plot
    example = commands.add_parser("example", help="print a ready problem file; no NAME lists them")
    example.add_argument("name", nargs="?")
    example.set_defaults(run=_command_example)
    return parser


@contextmanager
def _stop_signals_raise(received: list[int]):
    """SIGINT raises KeyboardInterrupt, SIGTERM and SIGHUP :class:`Interrupted`, so that the
    cleanup of a claimed output folder runs whatever the moment of the signal. Each is also
    appended to ``received``: a library may turn the exception into another (NumPy turns an
    import that Ctrl-C stopped into an ImportError), and the error that follows a stop signal is
    reported as the signal. A SIGINT that is ignored (a background job) is left so."""

    def stop(signum, frame):
        received.append(signum)
        if signum == signal.SIGINT:
            raise KeyboardInterrupt
        raise Interrupted(signum)

    previous = {}
    if threading.current_thread() is threading.main_thread():
        for name in ("SIGINT", "SIGTERM", "SIGHUP"):
            number = getattr(signal, name, None)
            if number is None:
                continue
            if name == "SIGINT" and signal.getsignal(number) is not signal.default_int_handler:
                continue
            previous[number] = signal.signal(number, stop)
    try:
        yield
    finally:
        for number, handler in previous.items():
            signal.signal(number, handler)


def _interrupted(args, signum: int) -> int:
    held = getattr(args, "claim", None)
    kept = held.kept() if held is not None else "nothing was written"
    name = signal.Signals(signum).name
    _say(f"interrupted by {name}; {kept}")
    return 128 + signum


@contextmanager
def _warnings_as_lines():
    """flexbvp's warnings (:class:`FlexbvpWarning`) as one ``warning: ...`` line each on stderr,
    whatever filter the caller set; other warnings as Python shows them."""
    with warnings.catch_warnings():
        warnings.simplefilter("default", FlexbvpWarning)
        show = warnings.showwarning

        def one_line(message, category, filename, lineno, file=None, line=None):
            if issubclass(category, FlexbvpWarning):
                _say(f"warning: {message}")
            else:
                show(message, category, filename, lineno, file, line)

        warnings.showwarning = one_line
        yield


def command() -> None:
    """The ``flexbvp`` command and ``python -m flexbvp``: :func:`main` as a process's whole
    life, then the process's exit with its exit code.

    Before the interpreter exits, what it holds (the loaded libraries: on the order of a hundred
    thousand objects once the figures are drawn) is frozen out of the cyclic garbage
    collector's reach: the interpreter's last collections would otherwise traverse all of it
    just before the process gives its memory back anyway (benchmarks/bench_process.py). Only a
    process that ends here may do that, so :func:`main`, which tests and programs call, does not.

    Then the process ends as :func:`_end` says: its exit handlers run and its streams flushed,
    without the interpreter's teardown.
    """
    try:
        code = main()
    finally:
        gc.freeze()
    _end(code)


def _end(code: int) -> None:
    """End the process with ``code`` once its exit handlers (``atexit``: the logging's flush,
    temporary folders' removal, a pool's workers) have run and its standard streams are
    flushed, by ``os._exit``: the interpreter's own teardown would then free, one by one, every
    object of the loaded libraries (SciPy, matplotlib), which the system takes back at once
    (benchmarks/results/process.md). Where that is not known to be safe, the interpreter ends
    the process as usual: another thread still runs (it is waited for), a profiler or tracer
    watches (``python -m cProfile``, coverage: they write their findings after the command
    returns), a process pool was used (``multiprocessing`` loaded, as by a sweep: its
    semaphores are unlinked, and its resource tracker told, only by their finalizers in that
    teardown), or a stream cannot be flushed (its reader has gone: the interpreter reports it
    and exits 120, as before).
    """
    others = [t for t in threading.enumerate() if t is not threading.main_thread()]
    watched = sys.getprofile() is not None or sys.gettrace() is not None
    pooled = "multiprocessing" in sys.modules
    if watched or pooled or any(not thread.daemon for thread in others):
        sys.exit(code)
    atexit._run_exitfuncs()  # what the interpreter's exit would run first
    try:
        for stream in (sys.stdout, sys.stderr):
            if stream is not None:
                stream.flush()
    except (OSError, ValueError):
        sys.exit(code)
    os._exit(code)


def main(argv: list[str] | None = None) -> int:
    args = None
    received: list[int] = []
    try:
        # everything inside: a Ctrl-C at any moment, the start-up included, is one line and 130
        with _stop_signals_raise(received):
            args = build_parser().parse_args(argv)
            with _warnings_as_lines():
                return args.run(args)
    except ConfigError as error:
        for problem in error.problems:
            _say(f"error: {problem}")
        return EXIT_INVALID
    except OutputLocationError as error:
        _say(f"error: {error}")
        return EXIT_INVALID
    except CacheError as error:
        _say(f"error: {error}")
        return EXIT_INVALID
    except NoFirstGuessError as error:
        # a solver outcome, not an input error: nothing to write, and not converged
        _say(f"error: {error}")
        return EXIT_NOT_CONVERGED
    except (SingularReductionError, FlexbvpError) as error:
        # the task cannot be followed from the given start (a singular reduction) and similar
        # problems of the input: a message, never a traceback
        _say(f"error: {error}")
        return EXIT_INVALID
    except BrokenPipeError:
        # the reader closed stdout early (e.g. `| head -1`): nothing more can be said there,
        # and the interpreter's final flush must not fail again
        streams.silence(sys.stdout)
        return EXIT_BROKEN_PIPE
    except OSError as error:
        # the file system refused a write that no check could foresee (full, removed meanwhile)
        _say(f"error: {_command(args)}: {_write_failure(args, error)}")
        return EXIT_INVALID
    except KeyboardInterrupt:
        return _interrupted(args, signal.SIGINT)
    except Interrupted as stop:
        return _interrupted(args, stop.signum)
    except MemoryError:
        if received:
            return _interrupted(args, received[0])
        _say(
            f"error: {_command(args)}: out of memory; a smaller problem (fewer modes, a larger "
            "tol, a smaller solver.max_nodes) may fit"
        )
        return EXIT_INTERNAL
    except Exception as error:  # an internal error: one line, the traceback on request
        if received:  # what a stop signal became (see _stop_signals_raise)
            return _interrupted(args, received[0])
        if getattr(args, "debug", False):
            traceback.print_exc()
        where = traceback.extract_tb(error.__traceback__)[-1]
        _say(
            f"error: internal error in {_command(args)}: {type(error).__name__}: {error} "
            f"(at {Path(where.filename).name}:{where.lineno}; run with --debug for the traceback)"
        )
        return EXIT_INTERNAL


def _command(args) -> str:
    return getattr(args, "command", None) or "flexbvp"


def _write_failure(args, error: OSError) -> str:
    """``cannot write the results to OUT: No space left on device (...); nothing was written``:
    the folder the run was writing, the file if the system named it, and what was kept."""
    held = getattr(args, "claim", None)
    reason = error.strerror or str(error)
    if held is None:
        place = f" to {error.filename}" if error.filename else ""
        return f"cannot write the results{place}: {reason}"
    detail = f" (writing {error.filename})" if error.filename else ""
    return f"cannot write the results to {held.shown}: {reason}{detail}; {held.kept()}"


if __name__ == "__main__":  # pragma: no cover
    command()
