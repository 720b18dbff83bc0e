"""A computation run in a forked process while the caller goes on.

The direct starts of a search (:mod:`flexbvp.search.direct_path`) are independent of each
other: while the first one is solved and refined here, the next is solved on another core (on
problem 1 the start at rest is a third of the whole search, benchmarks/results/search_design.md).
So are the figures of a run (:func:`flexbvp.plots.render_figures`): half of them are drawn in a
forked process while this one draws the others.

A fork, not a fresh interpreter: the child has the generated code, the arm's model and
matplotlib already (a fresh interpreter would spend longer importing them than the work takes),
and sends back only its result, pickled through a pipe. Forking is safe only where nothing else
runs in the process, so a computation is forked only on Linux, with a second core free to this
process, and when the process runs no other thread but ones marked ``FORK_SAFE`` (the CLI's
progress heartbeat); a Dask worker or a thread pool runs it in turn instead, as do the workers
of a sweep (or of any multiprocessing pool), which use every core already. Whatever goes wrong
in the child (it is killed, its result cannot be pickled) the computation is run again here, in
turn; an exception it raised is raised here.
"""

from __future__ import annotations

import os
import pickle
import signal
import sys
import threading
import warnings
from collections.abc import Callable
from typing import Generic, TypeVar

T = TypeVar("T")


def free_cores() -> int:
    """The cores this process may run on."""
    try:
        return len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        return os.cpu_count() or 1


#: Set to True on a thread that may run while this module forks: one that only waits and
#: reports, never holding a lock that the child takes (the child's standard streams are new
#: ones and it shows no warnings). The CLI's progress heartbeat is such a thread.
FORK_SAFE = "flexbvp_fork_safe"


def _pool_worker() -> bool:
    """Whether this process is a worker of a process pool (multiprocessing's, as a sweep's
    are): its pool keeps the cores busy already."""
    multiprocessing = sys.modules.get("multiprocessing")  # a worker has it loaded
    return multiprocessing is not None and multiprocessing.parent_process() is not None


def can_fork() -> bool:
    """Whether a computation may be forked here (module docstring)."""
    others = [t for t in threading.enumerate() if t is not threading.current_thread()]
    return (
        sys.platform.startswith("linux")
        and hasattr(os, "fork")
        and free_cores() >= 2
        and all(getattr(t, FORK_SAFE, False) for t in others)
        and not _pool_worker()
    )


class Background(Generic[T]):
    """``function()`` started in a forked process when ``fork`` and :func:`can_fork`, else
    run when its :meth:`result` is asked for.

    ``function`` must return something that can be pickled; what it prints or reports in the
    child is lost, so it should return what the caller is to report.
    """

    def __init__(self, function: Callable[[], T], *, fork: bool = True) -> None:
        self._function = function
        self._pid: int | None = None
        self._pipe: int | None = None
        if fork and can_fork():
            try:
                self._start()
            except BaseException:  # a stop signal during the start: no child is left running
                self.cancel()
                raise

    @property
    def forked(self) -> bool:
        """Whether the computation runs in a child process (until its result is collected)."""
        return self._pid is not None

    def _start(self) -> None:
        read, write = os.pipe()
        self._pipe = read
        with warnings.catch_warnings():
            # Python 3.12 warns of fork in a process with threads: only FORK_SAFE ones run
            warnings.simplefilter("ignore", DeprecationWarning)
            pid = os.fork()
            if pid:
                # the child is known before the next call, where a stop signal's handler may
                # raise: cancel() can then stop it
                self._pid = pid
        if pid == 0:  # the child: compute, send, and leave without the parent's clean-up
            try:
                os.close(read)
                # streams of its own (a thread of the parent may have held theirs at the fork),
                # and no warnings: the child's report is its result
                sys.stdout = sys.stderr = open(os.devnull, "w")  # noqa: SIM115
                warnings.simplefilter("ignore")
                try:
                    outcome = (True, self._function())
                except BaseException as error:  # noqa: BLE001 -- it is the parent's to handle
                    outcome = (False, error)
                try:
                    payload = pickle.dumps(outcome, pickle.HIGHEST_PROTOCOL)
                except Exception:  # what cannot be pickled is computed in the parent again
                    payload = b""
                with os.fdopen(write, "wb") as pipe:
                    pipe.write(payload)
            finally:
                os._exit(0)
        os.close(write)

    def result(self) -> T:
        """The function's value (waiting for the child); its exception is raised here. An
        exception while waiting (a stop signal) stops the child before it is raised."""
        if self._pid is None:
            return self._function()
        pipe, self._pipe = self._pipe, None  # closed by the file object from here on
        try:
            with os.fdopen(pipe, "rb") as stream:
                payload = stream.read()
        except BaseException:
            self.cancel()
            raise
        self._reap()
        try:
            succeeded, value = pickle.loads(payload)
        except Exception:  # the child died or could not send: compute it here
            return self._function()
        if succeeded:
            return value
        raise value

    def cancel(self) -> None:
        """Stop the child, if one still runs; its result is not wanted."""
        if self._pid is None:
            if self._pipe is not None:  # stopped between the pipe and the fork
                os.close(self._pipe)
                self._pipe = None
            return
        try:
            os.kill(self._pid, signal.SIGKILL)
        except ProcessLookupError:
            pass
        if self._pipe is not None:
            os.close(self._pipe)
        self._reap()

    def _reap(self) -> None:
        try:
            os.waitpid(self._pid, 0)
        except ChildProcessError:
            pass
        self._pid = self._pipe = None
