"""flexbvp.search.background: a computation in a forked process, and the search's use of it.

Forking needs a process with one thread; the test runner's workers may run more, so the forked
cases run in a fresh interpreter (``python -c``), started for real.
"""

from __future__ import annotations

import subprocess
import sys
import textwrap
import threading

import pytest

from flexbvp.search.background import Background, can_fork, free_cores

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux") or free_cores() < 2,
    reason="forking is used on Linux with two cores or more only",
)


def _run(script: str, timeout: float = 300.0) -> str:
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(script)],
        capture_output=True,
        text=True,
        timeout=timeout,
    )
    assert done.returncode == 0, done.stderr
    return done.stdout


def test_without_fork_the_function_runs_when_its_result_is_asked_for():
    calls = []
    handle = Background(lambda: calls.append(1) or 42, fork=False)
    assert not handle.forked and calls == []
    assert handle.result() == 42 and calls == [1]


def test_no_fork_while_another_thread_runs():
    stop = threading.Event()
    other = threading.Thread(target=stop.wait)
    other.start()
    try:
        assert not can_fork()
        handle = Background(lambda: 7)
        assert not handle.forked and handle.result() == 7
    finally:
        stop.set()
        other.join()


def test_a_forked_computation_runs_in_another_process_and_returns_its_value():
    out = _run(
        """
        import os
        from flexbvp.search.background import Background
        handle = Background(lambda: (os.getpid(), [1.5, "x"]))
        assert handle.forked
        pid, value = handle.result()
        assert not handle.forked
        print(pid != os.getpid(), value)
        """
    )
    assert out.split() == ["True", "[1.5,", "'x']"]


def test_the_childs_exception_is_raised_in_the_parent():
    out = _run(
        """
        from flexbvp.search.background import Background
        def fails():
            raise ValueError("in the child")
        handle = Background(fails)
        assert handle.forked
        try:
            handle.result()
        except ValueError as error:
            print("raised:", error)
        """
    )
    assert out.strip() == "raised: in the child"


def test_a_result_that_cannot_be_sent_back_is_computed_in_the_parent():
    out = _run(
        """
        import os
        from flexbvp.search.background import Background
        handle = Background(lambda: (os.getpid(), lambda: None))  # a lambda does not pickle
        assert handle.forked
        pid, _ = handle.result()
        print(pid == os.getpid())
        """
    )
    assert out.strip() == "True"


def test_cancel_stops_the_child_at_once():
    out = _run(
        """
        import os, time
        from flexbvp.search.background import Background
        handle = Background(lambda: time.sleep(60))
        pid = handle._pid
        started = time.perf_counter()
        handle.cancel()
        took = time.perf_counter() - started
        try:
            os.kill(pid, 0)
            alive = True
        except ProcessLookupError:
            alive = False
        print(took < 5, alive, handle.forked)
        """
    )
    assert out.split() == ["True", "False", "False"]


def test_a_stop_signal_while_waiting_stops_the_child_and_is_raised():
    """The CLI turns SIGTERM into an exception; raised while the parent waits for the child,
    it must reach the caller as itself (not as an error of closing the pipe twice), with the
    child stopped."""
    out = _run(
        """
        import os, signal, time
        from flexbvp.search.background import Background
        class Stop(Exception):
            pass
        def stop(signum, frame):
            raise Stop()
        signal.signal(signal.SIGALRM, stop)
        handle = Background(lambda: time.sleep(60))
        pid = handle._pid
        started = time.perf_counter()
        signal.alarm(1)
        try:
            handle.result()
        except Stop:
            print("raised")
        handle.cancel()  # nothing left to stop: harmless
        try:
            os.kill(pid, 0)
            alive = True
        except ProcessLookupError:
            alive = False
        print(time.perf_counter() - started < 10, alive, handle.forked)
        """
    )
    assert out.split() == ["raised", "True", "False", "False"]


def test_a_thread_marked_fork_safe_does_not_prevent_the_fork_and_an_unmarked_one_does():
    out = _run(
        """
        import threading
        from flexbvp.search.background import FORK_SAFE, Background, can_fork
        stop = threading.Event()
        marked = threading.Thread(target=stop.wait)
        setattr(marked, FORK_SAFE, True)
        marked.start()
        handle = Background(lambda: 3)
        print(can_fork(), handle.forked, handle.result())
        plain = threading.Thread(target=stop.wait)
        plain.start()
        print(can_fork())
        stop.set()
        """
    )
    assert out.split() == ["True", "True", "3", "False"]


def test_what_the_child_prints_or_warns_does_not_reach_the_parents_streams():
    done = subprocess.run(
        [
            sys.executable,
            "-c",
            textwrap.dedent(
                """
                import warnings
                from flexbvp.search.background import Background
                def noisy():
                    print("from the child")
                    warnings.warn("a warning in the child")
                    return 5
                handle = Background(noisy)
                assert handle.forked
                print("result", handle.result())
                """
            ),
        ],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.split() == ["result", "5"] and done.stderr == ""


def test_the_paper_problem_solved_with_its_starts_at_once_is_the_one_solved_in_turn():
    """Problem 1 with the start at rest forked, and in turn: the same extremals, the same
    optimum to round-off (the same computations, in another order)."""
    out = _run(
        """
        from flexbvp import load_example, SolveOptions
        from flexbvp import build, solve
        from flexbvp.search.background import can_fork
        problem = load_example("paper-deflection")
        planning = build(problem)
        assert can_fork()
        for parallel in (True, False):
            options = SolveOptions.from_problem(problem).replace(parallel=parallel)
            solution = solve(problem, options=options, planning=planning)
            assert solution.success
            print(repr(solution.cost["total"]), len(solution.extremals),
                  solution.stats.nodes)
        """
    )
    forked, in_turn = (line.split() for line in out.strip().splitlines())
    assert forked[1:] == in_turn[1:]
    assert float(forked[0]) == pytest.approx(float(in_turn[0]), rel=1e-12)


def test_a_stop_signal_right_after_the_fork_leaves_no_child_running():
    # the handler of a stop signal raises at the first call after the fork (here: the first
    # os.close of the parent, made to raise as that handler would); the child must be stopped
    out = _run(
        """
        import os, signal
        from flexbvp.search import background

        real_fork, real_close = os.fork, os.close
        parent, started = os.getpid(), []

        def fork():
            pid = real_fork()
            if pid:
                started.append(pid)
            return pid

        def close(fd):
            if started and os.getpid() == parent and len(started) == 1:
                started.append("raised")
                raise KeyboardInterrupt
            return real_close(fd)

        os.fork, os.close = fork, close
        try:
            background.Background(lambda: __import__("time").sleep(60))
        except KeyboardInterrupt:
            pass
        try:
            left = os.waitpid(started[0], os.WNOHANG) == (0, 0)  # still running
        except ChildProcessError:  # reaped: stopped
            left = False
        if left:
            os.kill(started[0], signal.SIGKILL)
        print("left running" if left else "stopped")
        """
    )
    assert out.strip() == "stopped"
