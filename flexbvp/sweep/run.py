"""Running a sweep: its folder, the workers, the order of the points, resumption (docs/sweep.md).

``OUT/`` holds ``sweep.json`` (the points and the base problem, which tell a rerun of this sweep
from another), ``points/<id>/`` (one output folder per point, claimed, staged and renamed into
place as ``flexbvp solve`` does it), ``results.csv`` (rewritten atomically after every point),
``figures/`` and ``report.md``. The folder is locked while a sweep runs in it.

A rerun skips every point whose folder is complete (its marker, ``summary.json`` and
``sweep-point.json``): what was finished is never solved again, and a crash, a signal or a lost
worker costs only the points in flight. The workers are a local process pool
(:class:`concurrent.futures.ProcessPoolExecutor`) or the workers of an existing Dask cluster
(``dask.distributed``); in either case they write the point folders themselves, so ``OUT`` must
be on a file system the workers share.
"""

from __future__ import annotations

import _thread
import concurrent.futures
import json
import multiprocessing
import multiprocessing.connection
import os
import re
import shutil
import signal
import socket
import threading
import time
import uuid
from collections.abc import Callable
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

from .._version import __version__
from ..exceptions import ConfigError, FlexbvpError, OutputLocationError
from ..output_folder import MARKER, hold_lock
from ..rundata import read_solution_mesh
from .order import neighbour_plan
from .point import (
    Neighbour,
    PointOutcome,
    PointTask,
    limits_smoothing,
    read_point,
    solve_point,
)
from .progress import StageCounter, SweepProgress
from .results import RESULTS_FILE, point_row, write_csv_atomically, write_figures, write_report
from .spec import Sweep

__all__ = ["SWEEP_FILE", "SweepRun", "check_points", "run_sweep"]

SWEEP_FILE = "sweep.json"
POINTS = "points"
_LOCK = ".flexbvp-sweep-lock"
_KIND = "sweep"
#: A point whose worker is lost this many times is given up (it may be what kills them).
MAX_LOSSES = 2


@dataclass
class SweepRun:
    """What a run of a sweep did.

    Attributes
    ----------
    folder : Path
    rows : list of dict
        The ``results.csv`` rows, in point order (finished points only).
    skipped : int
        Points already complete before this run.
    solved : int
        Points finished by this run (converged or not, or stopped by an error).
    """

    folder: Path
    total: int
    rows: list[dict] = field(default_factory=list)
    skipped: int = 0
    solved: int = 0

    @property
    def converged(self) -> int:
        return sum(bool(row.get("success")) for row in self.rows)

    @property
    def complete(self) -> bool:
        """Every point finished, and none stopped by an error."""
        return len(self.rows) == self.total and not any(row.get("error") for row in self.rows)


def check_points(sweep: Sweep, progress: Callable[[str], None] | None = None) -> None:
    """Every check of ``flexbvp check`` on every point (docs/problem-file.md); ConfigError
    lists every point that fails, one line per problem, naming the point and its values.
    ``progress`` receives a line every 10 s of a long check."""
    from ..problem_checks import preflight

    say = progress or (lambda line: None)
    counter = StageCounter("checking the points", len(sweep.points), say)
    lines = []
    for done, point in enumerate(sweep.points):
        counter.count(done)
        try:
            preflight(point.problem)
        except ConfigError as error:
            lines += [f"point {point.id} ({point.describe()}): {line}" for line in error.problems]
        except FlexbvpError as error:
            lines.append(f"point {point.id} ({point.describe()}): {error}")
    if lines:
        raise ConfigError(lines, sweep.source)


class SweepFolder:
    """``OUT``, opened for one run: checked, created if needed, locked until :meth:`close`."""

    def __init__(self, directory, sweep: Sweep):
        self.shown = Path(directory)
        self.directory = Path(os.path.abspath(directory))
        self.sweep = sweep
        self._lock = None
        self._check()
        try:
            self.directory.joinpath(POINTS).mkdir(parents=True, exist_ok=True)
        except OSError as error:
            raise OutputLocationError(
                f"output folder {self.shown}: cannot create it: {error.strerror}"
            ) from None
        self._hold_lock()
        self._check()  # again under the lock: another run may have started it meanwhile
        self._record()

    def _check(self) -> None:
        where = f"output folder {self.shown}"
        d = self.directory
        if str(self.shown).strip() == "":
            raise OutputLocationError("output folder (-o) must not be empty")
        if d.exists() and not d.is_dir():
            raise OutputLocationError(f"{where} exists and is not a folder")
        cwd = Path.cwd().resolve()
        if d.resolve() in (cwd, *cwd.parents):
            raise OutputLocationError(f"{where} is the current folder or contains it")
        if not d.is_dir():
            return
        marker = d / MARKER
        if marker.is_file():
            try:
                kind = json.loads(marker.read_text("utf-8")).get("kind")
            except (OSError, ValueError, AttributeError):
                kind = None
            if kind != _KIND:
                raise OutputLocationError(
                    f"{where} holds the output of flexbvp {kind or 'another command'}, not a "
                    "sweep; choose another -o"
                )
            if not _same_sweep(self._recorded(), _plain(self.sweep.to_dict())):
                raise OutputLocationError(
                    f"{where} holds another sweep (its base problem or points differ from "
                    f"{self.sweep.source}); choose another -o"
                )
        elif any(name.name not in (POINTS, _LOCK) for name in d.iterdir()):
            raise OutputLocationError(
                f"{where} exists and is not a flexbvp sweep folder (no {MARKER} in it); "
                "choose another -o"
            )

    def _recorded(self):
        try:
            return json.loads((self.directory / SWEEP_FILE).read_text("utf-8"))
        except (OSError, ValueError):
            return None

    def _hold_lock(self) -> None:
        self._lock = hold_lock(self.directory / _LOCK, f"output folder {self.shown}")

    def _record(self) -> None:
        if not (self.directory / MARKER).is_file():
            text = json.dumps(_plain(self.sweep.to_dict()), indent=1) + "\n"
            (self.directory / SWEEP_FILE).write_text(text, "utf-8")
            marker = {"flexbvp_version": __version__, "kind": _KIND}
            (self.directory / MARKER).write_text(json.dumps(marker) + "\n", "utf-8")
        self.remove_leftovers()  # what a run that died while writing a point left

    def remove_leftovers(self) -> None:
        """Remove the points' staging folders: only while no worker of ours is writing one
        (we hold the lock, so no other run is)."""
        for leftover in self.directory.joinpath(POINTS).glob(".*.tmp-*"):
            shutil.rmtree(leftover, ignore_errors=True)

    def point_folder(self, point_id: str) -> Path:
        return self.directory / POINTS / point_id

    def kept(self) -> str:
        """What an interrupted run leaves (for the message that reports the interruption)."""
        return f"the finished points are kept in {self.shown}; run the sweep again to go on"

    def close(self) -> None:
        if self._lock is not None:
            self._lock.release()
            self._lock = None


def _same_sweep(recorded, asked) -> bool:
    """Whether ``sweep.json`` records the sweep asked for (its name may have changed)."""
    if not isinstance(recorded, dict):
        return False
    return {k: v for k, v in recorded.items() if k != "name"} == {
        k: v for k, v in asked.items() if k != "name"
    }


def _plain(document):
    """A document as JSON reads it back (tuples as lists), for comparing with ``sweep.json``."""
    return json.loads(json.dumps(document))


# ============================================================================ the workers


class _Lost(Exception):
    """The worker of a point went away before it answered."""


class _LocalPool:
    """A process pool of ``workers`` processes, made anew when one of them dies."""

    #: a dead worker breaks the pool: every point in flight is lost with it
    loses_all = True

    def __init__(self, workers: int):
        self.slots = workers
        self.where = f"a local pool of {workers} process{'es' * (workers != 1)}"
        self._make()

    def _make(self) -> None:
        # spawn: a fresh interpreter per worker, whatever threads the driver runs
        context = multiprocessing.get_context("spawn")
        self.executor = concurrent.futures.ProcessPoolExecutor(
            self.slots, mp_context=context, initializer=die_with_the_driver
        )

    def submit(self, task: PointTask):
        # the pool starts its processes here: they are born with Ctrl-C blocked, so that one
        # still starting when Ctrl-C reaches the terminal's group ignores it too (see
        # die_with_the_driver); the driver's own Ctrl-C is only deferred to the end of this call
        with _ctrl_c_blocked():
            return self.executor.submit(_solve_in_pool, task)

    def wait(self, futures) -> set:
        done, _ = concurrent.futures.wait(
            futures, timeout=1.0, return_when=concurrent.futures.FIRST_COMPLETED
        )
        return done

    def result(self, future) -> PointOutcome:
        try:
            return future.result()
        except concurrent.futures.process.BrokenProcessPool as error:
            raise _Lost(str(error) or "a worker process died") from None

    def recover(self) -> None:
        """After a lost worker: the broken pool is replaced (every point in flight is lost)."""
        self.executor.shutdown(wait=False, cancel_futures=True)
        self._make()

    def close(self, interrupted: bool = False) -> bool:
        """Shut the pool down; True if every worker is known to have ended (only then may the
        driver remove what they were writing)."""
        if not interrupted:
            self.executor.shutdown(wait=True, cancel_futures=True)
            return True
        # a stop signal or an error of the driver: the points in flight are given up now, not
        # waited for. SIGTERM lets each worker remove its staging folder; one that is not gone
        # in a few seconds (in a long call into compiled code, or stuck writing to a queue
        # nobody reads any more) is killed, or the interpreter's exit would wait for it
        processes = list(getattr(self.executor, "_processes", {}).values())
        for process in processes:
            process.terminate()
        deadline = time.monotonic() + ORPHAN_GRACE_S
        for process in processes:
            if not _has_ended(process, max(0.0, deadline - time.monotonic())):
                process.kill()
                _has_ended(process, ORPHAN_GRACE_S)
        self.executor.shutdown(wait=False, cancel_futures=True)
        return all(_has_ended(process) for process in processes)


def _has_ended(process: multiprocessing.Process, timeout: float = 0.0) -> bool:
    """Whether ``process`` has exited, waiting up to ``timeout`` seconds.

    Its sentinel, not ``is_alive()``, says so: the pool's own thread reaps a broken pool's
    processes concurrently, and ``is_alive()`` reports "alive" when the other thread's wait took
    the exit status first and has not yet recorded it. The sentinel is readable from the moment
    the process has exited, whoever reaps it.
    """
    try:
        sentinel = process.sentinel
    except ValueError:  # closed, which only an ended process can be
        return True
    return bool(multiprocessing.connection.wait([sentinel], timeout))


#: Seconds a pool worker whose driver died gives the point in hand to clean up before it exits.
ORPHAN_GRACE_S = 5.0


def die_with_the_driver() -> None:
    """In a pool worker: stop signals that leave nothing behind, and no life after the driver.

    Ctrl-C reaches every process of the terminal's group: the driver stops the workers itself
    (a worker would only print a traceback), so a worker ignores SIGINT, and SIGTERM (how the
    driver stops it) ends the point in hand as an exception, which removes its staging folder.
    A driver killed outright (SIGKILL, a crash) cannot stop its workers, and nothing else would:
    each waits for work on a queue whose other end it holds itself. So a thread waits on the
    driver's sentinel (readable once the driver has ended), then stops this process the same way.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)  # a Ctrl-C pending since the start is dropped
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    signal.signal(signal.SIGTERM, _exit_quietly)
    driver = multiprocessing.parent_process()
    if driver is None:
        return

    def watch() -> None:
        multiprocessing.connection.wait([driver.sentinel])
        _driver_gone.set()  # a point still queued for this worker is not begun (_solve_in_pool)
        _thread.interrupt_main(signal.SIGTERM)
        time.sleep(ORPHAN_GRACE_S)  # a worker waiting for work never sees the interrupt
        os._exit(128 + signal.SIGTERM)

    threading.Thread(target=watch, name="driver-watch", daemon=True).start()


#: Set in a pool worker whose driver has ended.
_driver_gone = threading.Event()
#: Set in a pool worker while it solves a point (whose staging folder a stop must remove).
_point_in_hand = threading.Event()


def _solve_in_pool(task: PointTask) -> PointOutcome:
    """:func:`solve_point` in a pool worker, unless the driver is gone (then the worker stops)."""
    if _driver_gone.is_set():
        os._exit(128 + signal.SIGTERM)
    _point_in_hand.set()
    try:
        return solve_point(task)
    except SystemExit as stop:
        # a stop signal (die_with_the_driver): the point has removed its staging folder on the
        # way here; the process ends now instead of waiting for more work
        os._exit(stop.code)
    finally:
        _point_in_hand.clear()


@contextmanager
def _ctrl_c_blocked():
    """SIGINT blocked in this thread (a process started meanwhile inherits the mask)."""
    if not hasattr(signal, "pthread_sigmask"):
        yield
        return
    previous = signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGINT})
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, previous)


def _exit_quietly(signum, frame):
    # without a point in hand there is nothing to clean up, and a SystemExit raised in the
    # pool's own code (a worker still in its initializer) would print the pool's traceback
    if not _point_in_hand.is_set():
        os._exit(128 + signum)
    # SystemExit: the point's clean-up runs, and the process ends without a traceback
    raise SystemExit(128 + signum)


class _DaskCluster:
    """The workers of the Dask cluster whose scheduler is at ``address``.

    Every call goes through this sweep's own client: it is not made the process's default
    (a library must not change what ``dask`` does elsewhere in the caller's program), so no
    function that looks for a default client (``distributed.wait``, ``as_completed``) is used.
    """

    #: the scheduler moves the work of a lost worker to another; only that point is at stake
    loses_all = False

    def __init__(self, address: str):
        try:
            import distributed
        except ImportError:
            raise OutputLocationError(
                "--scheduler needs dask.distributed: pip install 'flexbvp[distributed]'"
            ) from None
        self._distributed = distributed
        probe_scheduler(address)
        try:
            self.client = distributed.Client(
                address, timeout=f"{CONNECT_TIMEOUT_S}s", set_as_default=False
            )
        except (OSError, TimeoutError, ValueError) as error:
            raise OutputLocationError(
                f"--scheduler {address}: cannot connect to a Dask scheduler there ({error})"
            ) from None
        self.slots = max(1, sum(self.client.nthreads().values()))
        self._submitted: list = []
        # set by every future as it finishes (from the client's thread): wait() sleeps on it
        self._some_done = threading.Event()
        threads = "worker thread" if self.slots == 1 else "worker threads"
        self.where = f"the Dask cluster at {address} ({self.slots} {threads})"

    def submit(self, task: PointTask):
        key = f"flexbvp-point-{task.id}-{uuid.uuid4().hex[:8]}"
        future = self.client.submit(solve_point, task, key=key, pure=False)
        future.add_done_callback(lambda _: self._some_done.set())
        self._submitted = [f for f in self._submitted if not f.done()] + [future]
        return future

    def wait(self, futures) -> set:
        done = {future for future in futures if future.done()}
        if not done:
            self._some_done.wait(timeout=1.0)
            # cleared before looking: a future that finishes from here on sets it again
            self._some_done.clear()
            done = {future for future in futures if future.done()}
        return done

    def result(self, future) -> PointOutcome:
        try:
            return future.result()
        except self._distributed.KilledWorker as error:
            raise _Lost(f"its worker was lost ({error})") from None
        except self._distributed.client.FutureCancelledError as error:
            raise _Lost(f"cancelled ({error})") from None

    def recover(self) -> None:
        """Nothing to do: the scheduler moves the work of a lost worker itself."""

    def close(self, interrupted: bool = False) -> bool:
        """Close the client; False: a cancelled point may still be running on its worker."""
        if interrupted:
            self.client.cancel(self._submitted)
        self.client.close()
        return not interrupted


#: Seconds to reach a scheduler: an address where none answers is refused this quickly.
CONNECT_TIMEOUT_S = 5
_ADDRESS = re.compile(
    r"(?:(?P<scheme>tcp)://)?(?P<host>\[[0-9a-fA-F:.]+\]|[^:/\s\[\]]+)"
    r":(?P<port>[0-9]{1,5})"
)


def probe_scheduler(address: str) -> None:
    """Refuse at once, as an OutputLocationError, an address where no Dask scheduler answers.

    The address must read ``tcp://HOST:PORT`` (or ``HOST:PORT``); something must
    listen there; and it must answer as a Dask scheduler within :data:`CONNECT_TIMEOUT_S`.
    Checked before a client is made, because a client that fails half-way blocks the
    interpreter's exit for tens of seconds."""
    import asyncio

    where = f"--scheduler {address}"
    match = _ADDRESS.fullmatch(address.strip())
    if match is None or not 0 < int(match["port"]) < 65536:
        raise OutputLocationError(
            f"{where}: expected the address of a Dask scheduler, tcp://HOST:PORT "
            "(e.g. tcp://127.0.0.1:8786)"
        )
    host, port = match["host"].strip("[]"), int(match["port"])
    try:
        with socket.create_connection((host, port), timeout=CONNECT_TIMEOUT_S):
            pass
    except socket.gaierror:
        raise OutputLocationError(f"{where}: unknown host {host}") from None
    except TimeoutError:
        raise OutputLocationError(
            f"{where}: no answer from {host}:{port} within {CONNECT_TIMEOUT_S} s"
        ) from None
    except OSError as error:
        raise OutputLocationError(
            f"{where}: nothing answers at {host}:{port} ({error.strerror or error}); "
            "is the scheduler running?"
        ) from None
    try:
        kind = asyncio.run(_identity(f"{match['scheme'] or 'tcp'}://{match['host']}:{port}"))
    except Exception:  # noqa: BLE001 - whatever a server that is no scheduler makes the
        # protocol raise (a timeout, a closed connection, garbage read as a huge frame)
        kind = None
    if kind != "Scheduler":
        raise OutputLocationError(
            f"{where}: something answers at {host}:{port}, but not as a Dask scheduler"
        )


async def _identity(address: str) -> str | None:
    """What the server at ``address`` says it is (``"Scheduler"``), by Dask's own protocol."""
    import asyncio

    from distributed.core import rpc

    server = rpc(address, timeout=CONNECT_TIMEOUT_S)
    try:
        info = await asyncio.wait_for(server.identity(), CONNECT_TIMEOUT_S)
    finally:
        await server.close_rpc()
    return info.get("type") if isinstance(info, dict) else None


# ============================================================================ the run


def run_sweep(
    sweep: Sweep,
    out,
    *,
    workers: int | None = None,
    scheduler: str | None = None,
    plots: bool = True,
    method: str | None = None,
    progress: SweepProgress | None = None,
    check: bool = True,
    on_open: Callable[[SweepFolder], None] | None = None,
) -> SweepRun:
    """Solve every point of ``sweep`` not yet finished in ``out`` (see the module docstring).

    Parameters
    ----------
    sweep : Sweep
    out : path
        The sweep's folder: created, or resumed if it holds this sweep.
    workers : int, optional
        Processes of the local pool (default: the machine's CPU count).
    scheduler : str, optional
        ``tcp://HOST:PORT`` of an existing Dask scheduler: its workers solve the points.
    plots : bool
        Figures of every point (as its problem's ``output.plots`` asks) and of the sweep.
    method : str, optional
        Overrides ``solver.method`` of every point.
    progress : SweepProgress, optional
    check : bool
        Run every point's checks (:func:`check_points`) before anything is written.
    on_open : callable, optional
        Called with the opened :class:`SweepFolder` (the CLI reports an interruption by it).

    Raises
    ------
    ConfigError
        A point fails its checks (nothing is written).
    OutputLocationError
        ``out`` cannot hold this sweep, or the scheduler cannot be reached.
    """
    say = progress or SweepProgress(quiet=True)
    if workers is not None and workers < 1:
        raise ConfigError([f"--workers must be at least 1 (got {workers})"])
    # the workers first: a scheduler that cannot be reached is said at once, nothing written
    if scheduler is not None:
        pool = _DaskCluster(scheduler)
    else:
        pool = _LocalPool(workers or os.cpu_count() or 1)  # its processes start with the work
    try:
        if check:
            check_points(sweep, say.note)
            say.note(f"{len(sweep.points)} points checked")
        folder = SweepFolder(out, sweep)
    except BaseException:
        pool.close()
        raise
    if on_open is not None:
        on_open(folder)
    try:
        return _Run(sweep, folder, plots, method, say).go(pool)
    finally:
        folder.close()
        say.close()


class _Run:
    def __init__(self, sweep, folder, plots, method, say):
        self.sweep, self.folder, self.plots, self.method, self.say = (
            sweep,
            folder,
            plots,
            method,
            say,
        )
        self.rows: dict[str, dict] = {}
        # converged minima's (t, y, limits' smoothing record), None: unusable
        self.meshes: dict[int, tuple | None] = {}
        self.result = SweepRun(folder.directory, len(sweep.points))

    def go(self, pool) -> SweepRun:
        sweep, say = self.sweep, self.say
        try:
            finished = self._resume()
            plan = neighbour_plan(sweep.shape, pool.slots, sweep.neighbours)
            todo = [k for k in plan.order if k not in finished]
            failed = sum(not row.get("success") for row in self.rows.values())
            say.note(
                f"sweep {sweep.name}: {len(sweep.points)} points, {len(finished)} already done, "
                f"{len(todo)} to solve on {pool.where}"
            )
            say.start(len(sweep.points), len(finished), failed)
            self._write_results()
            self._loop(pool, plan, todo, finished)
        except BaseException:
            if pool.close(interrupted=True):
                # a worker killed after its grace (in a long call into compiled code) could
                # not remove its point's staging folder; every worker is gone now
                self.folder.remove_leftovers()
            raise
        pool.close()
        say.close()
        self._write_results()
        figures = []
        if self.plots and self.rows:
            figures = write_figures(self.folder.directory / "figures", sweep, self.result.rows)
        write_report(self.folder.directory, sweep, self.result.rows, figures)
        return self.result

    def _resume(self) -> set[int]:
        finished = set()
        for point in self.sweep.points:
            read = read_point(self.folder.point_folder(point.id))
            if read is None:
                continue
            summary, record = read
            self.rows[point.id] = point_row(point.values, summary, record)
            finished.add(point.index)
            self.result.skipped += 1
        return finished

    def _neighbour(self, plan, k: int) -> Neighbour | None:
        """The nearest ancestor of point ``k`` with a converged minimum, if any."""
        parent = plan.parents[k]
        while parent is not None:
            mesh = self._mesh(parent)
            if mesh is not None:
                point = self.sweep.points[parent]
                return Neighbour(point.id, point.values, *mesh)
            parent = plan.parents[parent]
        return None

    def _mesh(self, k: int):
        if k not in self.meshes:  # finished before this run: from its folder
            point = self.sweep.points[k]
            folder = self.folder.point_folder(point.id)
            read = read_point(folder)
            mesh = None
            if read is not None and read[0]["success"]:
                if read[0]["second_order"].get("local_minimum"):
                    try:
                        t, y = read_solution_mesh(folder / "solution.npz")
                    except ConfigError:
                        mesh = None
                    else:
                        mesh = (t, y, limits_smoothing(read[0]))
            self.meshes[k] = mesh
        return self.meshes[k]

    def _task(self, plan, k: int) -> PointTask:
        point = self.sweep.points[k]
        return PointTask(
            id=point.id,
            values=point.values,
            document=point.problem.to_dict(),
            folder=str(self.folder.point_folder(point.id)),
            neighbour=self._neighbour(plan, k) if self.sweep.neighbours else None,
            plots=self.plots and point.problem.output.plots,
            method=self.method,
        )

    def _loop(self, pool, plan, todo: list[int], finished: set[int]) -> None:
        flight: dict = {}
        losses: dict[int, int] = {}
        capacity = pool.slots + 1  # one queued beyond the workers keeps them busy

        def ready(k: int) -> bool:
            parent = plan.parents[k]
            return not self.sweep.neighbours or parent is None or parent in finished

        while todo or flight:
            for k in [k for k in todo if ready(k)][: max(0, capacity - len(flight))]:
                todo.remove(k)
                flight[pool.submit(self._task(plan, k))] = k
            self.say.running_now(len(flight))
            lost = []
            for future in pool.wait(flight):
                self._collect(pool, flight.pop(future), future, lost, finished)
            if lost and pool.loses_all:
                # in a broken pool every point in flight went with the one that broke it
                for future, k in list(flight.items()):
                    if future.done():
                        self._collect(pool, k, future, lost, finished)
                    else:
                        lost.append((k, "lost with the pool"))
                flight.clear()
                pool.recover()
            for k, why in lost:
                losses[k] = losses.get(k, 0) + 1
                point = self.sweep.points[k]
                if losses[k] < MAX_LOSSES:
                    self.say.note(
                        f"point {point.id}: its worker was lost ({why}); solving it again"
                    )
                    todo.insert(0, k)
                    continue
                error = f"its worker was lost {losses[k]} times ({why})"
                self._finished(k, PointOutcome(point.id, None, {"id": point.id}, error=error))
                finished.add(k)

    def _collect(self, pool, k: int, future, lost: list, finished: set[int]) -> None:
        try:
            outcome = pool.result(future)
        except _Lost as why:
            lost.append((k, str(why)))
            return
        self._finished(k, outcome)
        finished.add(k)

    def _finished(self, k: int, outcome: PointOutcome) -> None:
        point = self.sweep.points[k]
        row = point_row(point.values, outcome.summary, outcome.record, outcome.error)
        self.rows[point.id] = row
        self.meshes[k] = (outcome.t, outcome.y, outcome.smoothing) if outcome.usable else None
        self.result.solved += 1
        self._write_results()
        if outcome.error:
            line = f"point {point.id} ({point.describe()}): error: {outcome.error}"
        else:
            state = "converged" if row["success"] else "did NOT converge"
            line = (
                f"point {point.id} ({point.describe()}): {state}, cost {row['cost.total']:.6g}, "
                f"{row['start']} start, {row.get('wall_time_s', float('nan')):.2f} s"
            )
        self.say.finished(line, failed=not row.get("success"))

    def _write_results(self) -> None:
        self.result.rows = [self.rows[p.id] for p in self.sweep.points if p.id in self.rows]
        write_csv_atomically(
            self.folder.directory / RESULTS_FILE, self.sweep.paths, self.result.rows
        )
