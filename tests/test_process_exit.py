"""How the ``flexbvp`` process ends: its exit code as :func:`flexbvp.cli.main` returned it,
and the heap frozen out of the garbage collector's reach first (the interpreter's last
collections would traverse every object of the loaded libraries just before the process ends);
``main`` itself, which tests and programs call, leaves the collector alone."""

from __future__ import annotations

import gc
import os
import subprocess
import sys
from pathlib import Path

from flexbvp.cli import main
from flexbvp.examples import example_text

ROOT = Path(__file__).resolve().parent.parent


def _run_module(arguments: list[str]) -> subprocess.CompletedProcess:
    """``python -m flexbvp ARGUMENTS``, saying at the interpreter's exit how many objects were
    frozen (an atexit hook registered before the command starts runs after it has ended)."""
    script = (
        "import atexit, gc, runpy, sys\n"
        "atexit.register(lambda: print('frozen', gc.get_freeze_count()))\n"
        f"sys.argv = ['flexbvp', *{arguments!r}]\n"
        "runpy.run_module('flexbvp', run_name='__main__', alter_sys=True)\n"
    )
    return _run_script(script)


def _run_script(script: str) -> subprocess.CompletedProcess:
    """``python -c SCRIPT`` with this tree's flexbvp first on the path."""
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg"),
        timeout=120,
        check=False,
    )


def _frozen(done: subprocess.CompletedProcess) -> int:
    last = done.stdout.splitlines()[-1]
    assert last.startswith("frozen "), done.stdout
    return int(last.split()[1])


def test_the_command_exits_with_mains_code_its_heap_frozen(tmp_path):
    valid = tmp_path / "p1.yaml"
    valid.write_text(example_text("paper-deflection"), encoding="utf-8")
    done = _run_module(["check", str(valid)])
    assert done.returncode == 0, done.stderr
    assert "valid (paper-deflection" in done.stdout
    assert _frozen(done) > 10_000  # the interpreter, NumPy and flexbvp's modules at least

    invalid = tmp_path / "bad.yaml"
    invalid.write_text(example_text("paper-deflection").replace("t_final: 2.0", "t_final: -1"))
    done = _run_module(["check", str(invalid)])
    assert done.returncode == 2, done.stdout + done.stderr
    assert "t_final" in done.stderr and "Traceback" not in done.stderr
    assert _frozen(done) > 10_000

    done = _run_module(["--version"])  # argparse ends the command by SystemExit
    assert done.returncode == 0 and "flexbvp" in done.stdout
    assert _frozen(done) > 0


def test_main_called_in_a_program_leaves_the_collector_alone(tmp_path):
    valid = tmp_path / "p1.yaml"
    valid.write_text(example_text("paper-deflection"), encoding="utf-8")
    before = gc.get_freeze_count()
    assert main(["check", str(valid)]) == 0
    assert gc.get_freeze_count() == before


def test_the_command_ends_without_the_interpreters_teardown(tmp_path):
    # the exit handlers run and the streams are flushed, and the interpreter's teardown is not
    # run: its last collection would find the garbage an exit handler leaves (a cycle holding an
    # object whose __del__ speaks)
    valid = tmp_path / "p1.yaml"
    valid.write_text(example_text("paper-deflection"), encoding="utf-8")
    script = (
        "import atexit, os, sys\n"
        "class Speaks:\n"
        "    def __del__(self):\n"
        "        os.write(1, b'torn down')\n"
        "def leave_garbage():\n"
        "    cycle = [Speaks()]\n"
        "    cycle.append(cycle)\n"
        "    print('exit handler ran')\n"
        "atexit.register(leave_garbage)\n"
        f"sys.argv = ['flexbvp', 'check', {str(valid)!r}]\n"
        "from flexbvp.cli import command\n"
        "command()\n"
    )
    done = _run_script(script)
    assert done.returncode == 0, done.stderr
    assert "valid (paper-deflection" in done.stdout
    assert "exit handler ran" in done.stdout
    assert "torn down" not in done.stdout


def test_the_command_waits_for_a_thread_still_running(tmp_path):
    # a thread that is not a daemon is the interpreter's to wait for (the ordinary exit), not
    # to be cut short
    script = (
        "import sys, threading, time\n"
        "def late():\n"
        "    time.sleep(0.3)\n"
        "    print('thread finished', flush=True)\n"
        "threading.Thread(target=late).start()\n"
        "sys.argv = ['flexbvp', 'schema']\n"
        "from flexbvp.cli import command\n"
        "command()\n"
    )
    done = _run_script(script)
    assert done.returncode == 0, done.stderr
    assert "thread finished" in done.stdout


def test_a_process_that_loaded_multiprocessing_is_ended_by_the_interpreters_teardown():
    # multiprocessing's objects (a sweep's pool, its queues' semaphores) are wound up in the
    # interpreter's teardown, after the exit handlers: a sweep driver stopped by Ctrl-C and
    # ended by os._exit left its resource tracker reporting a leaked semaphore. Whether the
    # teardown ran shows in a module global's finalizer, which only the teardown calls.
    script = (
        "import multiprocessing, sys\n"
        "from flexbvp.cli import _end\n"
        "class Seen:\n"
        "    def __del__(self):\n"
        "        sys.__stdout__.write('torn down\\n')\n"
        "seen = Seen()\n"
        "_end(3)\n"
    )
    done = _run_script(script)
    assert done.returncode == 3, done.stderr
    assert "torn down" in done.stdout, done.stderr
    # and without multiprocessing the fast exit is taken (the teardown skipped)
    done = _run_script(script.replace("import multiprocessing, sys", "import sys"))
    assert done.returncode == 3, done.stderr
    assert "torn down" not in done.stdout
