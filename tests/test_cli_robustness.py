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
@pytest.mark.parametrize("signum", [signal.SIGKILL, signal.SIGTERM], ids=["KILL", "TERM"])
def test_a_stopped_sweep_driver_leaves_no_pool_worker_running(tmp_path, signum):
    psutil = pytest.importorskip("psutil")
    sweep = sweep_file(tmp_path)
    out = tmp_path / "out"
    with open(tmp_path / "driver.err", "wb") as err:
        driver = subprocess.Popen(
            [sys.executable, "-m", "flexbvp", "sweep", str(sweep), "-o", str(out)]
            + ["--workers", "2", "--no-plots"],
            stdout=subprocess.DEVNULL,
            stderr=err,
            env=environment(),
            cwd=tmp_path,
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
        os.kill(driver.pid, signum)
        driver.wait(timeout=60)
        if signum == signal.SIGTERM:
            assert driver.returncode == 128 + signal.SIGTERM
        # a worker notices its driver's end at once and exits within its grace period
        deadline = time.monotonic() + 30
        while _alive(descendants) and time.monotonic() < deadline:
            time.sleep(0.2)
        left = _alive(descendants)
        assert not left, [process.cmdline()[:3] for process in left]
    finally:
        if driver.poll() is None:
            driver.kill()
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
