"""The CLI when its surroundings fail: a driver killed, a closed progress stream, Ctrl-C at any
moment, a full disk, a slow start-up, a long silence.

Each test pins one defect that a user met: the run must end as docs/outputs.md says (its exit
code, one line, nothing half-written left behind), whatever happened around it.
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import example_file

ROOT = Path(__file__).resolve().parent.parent


def environment(**extra) -> dict:
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg", **extra)


def sweep_file(folder: Path, values: str = "[1.5, 2.0, 2.5, 3.0]") -> Path:
    example_file(folder, "paper-joint-velocity", extra="output: {plots: false}\n")
    path = folder / "sweep.yaml"
    path.write_text(
        f"base: paper-joint-velocity.yaml\nvary:\n  task.t_final: {values}\n", encoding="utf-8"
    )
    return path


def staging_folders(folder: Path) -> list[str]:
    return sorted(str(p.relative_to(folder)) for p in folder.rglob(".*.tmp-*"))


# ----------------------------------------------------------------------------- a killed driver


def _alive(processes) -> list:
    import psutil

    alive = []
    for process in processes:
        try:
            if process.is_running() and process.status() != psutil.STATUS_ZOMBIE:
                alive.append(process)
        except psutil.NoSuchProcess:
            pass
    return alive


@pytest.mark.slow
@pytest.mark.parametrize(
    "signum", [signal.SIGKILL, signal.SIGTERM, signal.SIGINT], ids=["KILL", "TERM", "Ctrl-C"]
)
def test_a_stopped_sweep_driver_leaves_no_pool_worker_running(tmp_path, signum):
    """KILL and TERM go to the driver alone; Ctrl-C, as a terminal sends it, to the driver and
    every worker (its process group)."""
    psutil = pytest.importorskip("psutil")
    # points enough that both workers are at work before the sweep can end, however slowly
    # the second one starts on a busy machine (four points: one worker did them all once)
    sweep = sweep_file(tmp_path, "[" + ", ".join(f"{1.5 + 0.25 * k:g}" for k in range(12)) + "]")
    out = tmp_path / "out"
    with open(tmp_path / "driver.err", "wb") as err:
        driver = subprocess.Popen(
            [sys.executable, "-m", "flexbvp", "sweep", str(sweep), "-o", str(out)]
            + ["--workers", "2", "--no-plots"],
            stdout=subprocess.DEVNULL,
            stderr=err,
            env=environment(),
            cwd=tmp_path,
            start_new_session=True,  # a process group of its own, as a terminal's job has
        )
    descendants = []
    try:
        # the workers are at work once a point's folder is claimed (its staging folder exists)
        deadline = time.monotonic() + 180
        while time.monotonic() < deadline and driver.poll() is None:
            if (out / "points").is_dir() and staging_folders(out / "points"):
                descendants = psutil.Process(driver.pid).children(recursive=True)
                if len(descendants) >= 2:
                    break
            time.sleep(0.1)
        assert driver.poll() is None, (tmp_path / "driver.err").read_text()
        assert len(descendants) >= 2, descendants
        if signum == signal.SIGINT:
            os.killpg(driver.pid, signum)
        else:
            os.kill(driver.pid, signum)
        try:
            driver.wait(timeout=60)
        finally:
            err = (tmp_path / "driver.err").read_text(encoding="utf-8")
            print(err)
        if signum != signal.SIGKILL:
            assert driver.returncode == 128 + signum, err
            assert err.splitlines()[-1].startswith(
                f"interrupted by {signal.Signals(signum).name}; the finished points are kept in"
            ), err
            assert "Traceback" not in err, err
        # a worker notices its driver's end at once and exits within its grace period
        deadline = time.monotonic() + 30
        while _alive(descendants) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = _alive(descendants)
        assert not left, [process.cmdline()[:3] for process in left]
        # each stopped its point as a stop signal would: no staging folder left behind
        assert staging_folders(out) == []
    finally:
        if driver.poll() is None:
            driver.kill()
            driver.wait(timeout=60)
        for process in _alive(descendants):
            process.kill()


# ----------------------------------------------------------------------------- a long check


def test_a_long_stage_says_how_far_it_is():
    from flexbvp.sweep.progress import StageCounter

    lines = []
    counter = StageCounter("checking the points", 4, lines.append, every=0.0)
    for done in range(5):
        counter.count(done)
    assert [line.split(" (")[0] for line in lines] == [
        "checking the points: 1 of 4",
        "checking the points: 2 of 4",
        "checking the points: 3 of 4",
    ]
    assert all(line.endswith(" left)") for line in lines)
    quiet = []
    slow = StageCounter("checking the points", 4, quiet.append, every=3600.0)
    for done in range(5):
        slow.count(done)
    assert quiet == []  # a stage shorter than the interval says nothing


# ----------------------------------------------------------------------------- a closed stderr


def run_with_stderr_closed_after_one_line(command: list[str], cwd: Path) -> tuple[int, str]:
    """Run ``flexbvp COMMAND`` whose stderr reader goes away after one line (``2>&1 | head -1``):
    its exit code and that line."""
    process = subprocess.Popen(
        [sys.executable, "-m", "flexbvp", *command],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.PIPE,
        env=environment(),
        cwd=cwd,
    )
    first = process.stderr.readline().decode()
    process.stderr.close()  # the reader is gone: every later write to stderr meets EPIPE
    return process.wait(timeout=600), first


@pytest.mark.slow
def test_a_solve_whose_stderr_closes_finishes_and_writes_its_folder(tmp_path):
    config = example_file(tmp_path)
    code, first = run_with_stderr_closed_after_one_line(
        ["solve", str(config), "-o", "out", "--no-plots"], tmp_path
    )
    assert first.endswith("paper-joint-velocity\n")  # the first progress line
    assert code == 0
    assert (tmp_path / "out" / "summary.json").is_file()
    assert staging_folders(tmp_path) == []
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "paper-joint-velocity.yaml"]


@pytest.mark.slow
def test_a_sweep_whose_stderr_closes_finishes_every_point(tmp_path):
    sweep = sweep_file(tmp_path, "[1.5, 2.0]")
    code, _ = run_with_stderr_closed_after_one_line(
        ["sweep", str(sweep), "-o", "out", "--workers", "1", "--no-plots"], tmp_path
    )
    assert code == 0
    rows = (tmp_path / "out" / "results.csv").read_text(encoding="utf-8").splitlines()
    assert len(rows) == 3 and all(",true," in row for row in rows[1:])
    assert staging_folders(tmp_path) == []


def test_progress_after_its_reader_has_gone_is_dropped_and_the_run_goes_on(monkeypatch):
    from flexbvp import streams
    from flexbvp.sweep.progress import SweepProgress

    class Gone:
        writes = 0

        def write(self, text):
            self.writes += 1
            raise BrokenPipeError(32, "Broken pipe")

        def flush(self):
            raise BrokenPipeError(32, "Broken pipe")

    stream = Gone()
    assert streams.write(stream, "a line\n") is False
    progress = SweepProgress(stream=Gone(), bar=False)
    progress.start(2, 0)
    progress.note("sweep s: 2 points")  # meets the closed stream: progress stops there
    progress.finished("point 0000: converged", failed=False)
    progress.close()
    assert progress.quiet and progress.stream.writes == 1 and progress.done == 1


# ----------------------------------------------------------------------------- Ctrl-C


def test_ctrl_c_while_the_arguments_are_read_is_one_line_and_130(monkeypatch, capsys):
    import flexbvp.cli

    def interrupted():
        raise KeyboardInterrupt

    monkeypatch.setattr(flexbvp.cli, "build_parser", interrupted)
    assert flexbvp.cli.main(["solve"]) == 130
    assert capsys.readouterr().err == "interrupted by SIGINT; nothing was written\n"


def test_ctrl_c_while_the_library_is_imported_is_one_line_and_130(monkeypatch, capsys, tmp_path):
    import flexbvp.cli

    def importing(config):  # where `flexbvp solve` first imports NumPy, SciPy and the model
        raise KeyboardInterrupt

    monkeypatch.setattr(flexbvp.cli, "_load", importing)
    assert flexbvp.cli.main(["solve", "x.yaml", "-o", str(tmp_path / "out")]) == 130
    assert capsys.readouterr().err == "interrupted by SIGINT; nothing was written\n"
    assert list(tmp_path.iterdir()) == []


# `flexbvp ...` from its first line on: the interpreter is up and has imported the command line
# (flexbvp.cli, about 40 ms; a signal before is Python's own to report). It says "ready" on
# stdout, then runs the command, which imports the library (NumPy, SciPy, the model) as it needs
# it: the start-up that took 1.4 s.
RUN_WHEN_READY = (
    "import os, sys\n"
    "from flexbvp.cli import main\n"
    "os.write(1, b'ready\\n')\n"
    "sys.exit(main(sys.argv[1:]))\n"
)


def _interrupted_after(delay: float, config, folder):
    """``flexbvp solve`` started by :data:`RUN_WHEN_READY`, SIGINT ``delay`` s after "ready"."""
    process = subprocess.Popen(
        [sys.executable, "-c", RUN_WHEN_READY, "solve", str(config), "-o", "out", "--no-plots"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        env=environment(),
        cwd=folder,
    )
    assert process.stdout.readline() == b"ready\n"
    time.sleep(delay)
    process.send_signal(signal.SIGINT)
    return process, process.communicate(timeout=120)[1].decode()


def _before_the_command_line(err: str) -> bool:
    """Whether the signal landed in the start-up script itself, between its "ready" and the
    call of ``main`` (a few byte codes a busy machine may stretch): a traceback of that script
    alone, no frame of flexbvp's. That moment is Python's to report, not the command line's,
    so the try is made again."""
    frames = [line for line in err.splitlines() if line.lstrip().startswith("File ")]
    return (
        "Traceback" in err
        and err.rstrip().endswith("KeyboardInterrupt")
        and bool(frames)
        and all('"<string>"' in line for line in frames)
    )


@pytest.mark.slow
def test_ctrl_c_at_any_moment_of_the_start_up_prints_no_traceback(tmp_path):
    config = example_file(tmp_path)
    for delay in (0.0, 0.01, 0.03, 0.06, 0.1, 0.2, 0.4, 0.8):
        for _ in range(5):
            process, err = _interrupted_after(delay, config, tmp_path)
            if not _before_the_command_line(err):
                break
        assert process.returncode in (130, 0), (delay, err)
        assert "Traceback" not in err and "KeyboardInterrupt" not in err, (delay, err)
        if process.returncode == 130 and err:
            assert err.splitlines()[-1].startswith("interrupted by SIGINT; "), (delay, err)
        assert staging_folders(tmp_path) == [], delay
        assert not (tmp_path / "out").exists() or process.returncode == 0, delay
        if process.returncode == 0:  # it finished before the signal came
            break


# ----------------------------------------------------------------------------- a full disk


def test_a_full_disk_names_the_folder_being_written(tmp_path, monkeypatch):
    import errno

    from cli_helpers import run

    import flexbvp.report
    import flexbvp.search.solve

    def solved(*args, **kwargs):
        return object()

    def disk_full(*args, **kwargs):  # what a write() on a full file system raises: no file name
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    monkeypatch.setattr(flexbvp.search.solve, "solve", solved)
    monkeypatch.setattr(flexbvp.report, "write_staged", disk_full)
    config = example_file(tmp_path)
    target = tmp_path / "out"
    code, out, err = run(["solve", str(config), "-o", str(target), "--quiet"])
    assert code == 2 and out == ""
    assert err == (
        f"error: solve: cannot write the results to {target}: No space left on device; "
        "nothing was written\n"
    )
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper-joint-velocity.yaml"]


# ----------------------------------------------------------------------------- a quick start


def test_version_and_the_command_line_import_no_numerics():
    script = (
        "import sys\n"
        "from flexbvp.cli import main\n"
        "try:\n"
        "    main(['--version'])\n"
        "except SystemExit:\n"
        "    pass\n"
        "heavy = sorted({'numpy', 'scipy', 'sympy', 'matplotlib', 'yaml'} & set(sys.modules))\n"
        "print(heavy)\n"
    )
    done = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        env=environment(),
        timeout=60,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout.splitlines() == [f"flexbvp {_version()}", "[]"]


def _version() -> str:
    from flexbvp._version import __version__

    return __version__
