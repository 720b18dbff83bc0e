"""``flexbvp sweep --scheduler`` against a real Dask cluster, as a user starts one from the shell.

The test starts ``dask scheduler`` and ``dask worker`` (the command-line entry points, on
127.0.0.1, the scheduler on a free port it picks and writes to its scheduler file) and runs
``flexbvp sweep`` as a subprocess. Nothing in this process creates a Dask ``Client``: the sweep
must work with its own client alone, never through a process-wide default one.

J2 = 0.0959191 at tf = 2 s is the paper's problem 2 (eq. 15; an independent direct transcription
agrees, tests/test_homotopy.py); J2 grows with tf (the tip path x = 2 cos(t) runs further).
"""

from __future__ import annotations

import csv
import json
import os
import shutil
import signal
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest
from cli_helpers import example_file, run

pytest.importorskip("distributed")

ROOT = Path(__file__).resolve().parent.parent
PAPER_J2 = 0.0959191
DASK = shutil.which("dask")


def environment() -> dict:
    # the workers import this checkout's flexbvp, as the driver does
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    return dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg")


def start(command: list[str], log: Path) -> subprocess.Popen:
    with open(log, "wb") as stream:
        # a session of its own: the cleanup ends the process and whatever it started (a nanny's
        # worker), and nothing else
        return subprocess.Popen(
            command,
            stdout=stream,
            stderr=subprocess.STDOUT,
            env=environment(),
            start_new_session=True,
        )


def stop(process: subprocess.Popen) -> None:
    if process.poll() is None:
        os.killpg(process.pid, signal.SIGTERM)
        try:
            process.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(process.pid, signal.SIGKILL)
            process.wait(timeout=20)
    else:  # the group may outlive its leader
        try:
            os.killpg(process.pid, signal.SIGKILL)
        except ProcessLookupError:
            pass


def wait_for(condition, what: str, processes, seconds: float = 90.0):
    deadline = time.monotonic() + seconds
    while time.monotonic() < deadline:
        value = condition()
        if value:
            return value
        for process in processes:
            assert process.poll() is None, f"{process.args[:2]} exited while waiting for {what}"
        time.sleep(0.2)
    raise AssertionError(f"timed out waiting for {what}")


@pytest.fixture
def cluster(tmp_path):
    """``tcp://127.0.0.1:PORT`` of a scheduler with one single-threaded worker."""
    if DASK is None:
        pytest.skip("the dask command is not installed")
    scheduler_file = tmp_path / "scheduler.json"
    worker_log = tmp_path / "worker.log"
    processes = []
    try:
        processes.append(
            start(
                [
                    DASK,
                    "scheduler",
                    "--host",
                    "127.0.0.1",
                    "--port",
                    "0",
                    "--no-dashboard",
                    "--scheduler-file",
                    str(scheduler_file),
                ],
                tmp_path / "scheduler.log",
            )
        )

        def address():
            try:
                return json.loads(scheduler_file.read_text(encoding="utf-8"))["address"]
            except (OSError, ValueError, KeyError):
                return None

        scheduler = wait_for(address, "the scheduler file", processes)
        processes.append(
            start(
                [
                    DASK,
                    "worker",
                    scheduler,
                    "--nthreads",
                    "1",
                    "--nworkers",
                    "1",
                    "--host",
                    "127.0.0.1",
                    "--no-dashboard",
                ],
                worker_log,
            )
        )
        wait_for(
            lambda: worker_log.is_file() and b"Registered to" in worker_log.read_bytes(),
            "the worker to register",
            processes,
        )
        yield scheduler
    finally:
        for process in reversed(processes):
            stop(process)


def sweep_file(folder: Path) -> Path:
    example_file(folder, "paper-joint-velocity", extra="output: {plots: false}\n")
    path = folder / "sweep.yaml"
    path.write_text(
        "base: paper-joint-velocity.yaml\nvary:\n  task.t_final: [1.5, 2.0]\n", encoding="utf-8"
    )
    return path


@pytest.mark.slow
def test_flexbvp_sweep_on_a_cluster_started_from_the_shell(tmp_path, cluster):
    import distributed

    with pytest.raises(ValueError):  # nothing here has made a client the default
        distributed.default_client()
    sweep = sweep_file(tmp_path)
    out = tmp_path / "out"
    done = subprocess.run(
        [sys.executable, "-m", "flexbvp", "sweep", str(sweep), "-o", str(out)]
        + ["--scheduler", cluster, "--no-plots"],
        capture_output=True,
        text=True,
        env=environment(),
        cwd=tmp_path,
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert f"on the Dask cluster at {cluster} (1 worker thread)" in done.stderr
    assert "2 of 2 points converged" in done.stderr
    with open(out / "results.csv", newline="", encoding="utf-8") as stream:
        rows = list(csv.DictReader(stream))
    assert [row["point"] for row in rows] == ["0000", "0001"]
    assert all(row["success"] == "true" for row in rows)
    j2 = [float(row["J_joint_velocity"]) for row in rows]
    assert j2[1] == pytest.approx(PAPER_J2, rel=1e-6) and j2[0] < j2[1]
    for point in ("0000", "0001"):
        assert (out / "points" / point / "summary.json").is_file()


# ----------------------------------------------------------------------------- bad addresses


def closed_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]  # nothing listens once it is closed


@pytest.mark.parametrize(
    "address, message",
    [
        ("garbage", "expected the address of a Dask scheduler, tcp://HOST:PORT"),
        ("tcp://127.0.0.1:99999", "expected the address of a Dask scheduler, tcp://HOST:PORT"),
        ("tcp://127.0.0.1:{closed}", "nothing answers at 127.0.0.1:{closed}"),
        ("tcp://no-such-host.invalid:8786", "unknown host no-such-host.invalid"),
    ],
)
def test_a_scheduler_that_cannot_be_reached_is_one_line_at_once(tmp_path, address, message):
    port = closed_port()
    address, message = address.format(closed=port), message.format(closed=port)
    sweep = sweep_file(tmp_path)
    began = time.monotonic()
    code, out, err = run(["sweep", str(sweep), "-o", str(tmp_path / "out"), "--scheduler", address])
    assert time.monotonic() - began < 10
    assert code == 2 and out == ""
    assert err.startswith(f"error: --scheduler {address}: {message}") and err.count("\n") == 1
    assert not (tmp_path / "out").exists()


def test_a_server_that_is_not_a_scheduler_is_refused(tmp_path):
    with socket.socket() as server:
        server.bind(("127.0.0.1", 0))
        server.listen()
        address = f"tcp://127.0.0.1:{server.getsockname()[1]}"
        code, _, err = run(
            ["sweep", str(sweep_file(tmp_path)), "-o", str(tmp_path / "out")]
            + ["--scheduler", address]
        )
    assert code == 2
    assert err == (
        f"error: --scheduler {address}: something answers at "
        f"{address.removeprefix('tcp://')}, but not as a Dask scheduler\n"
    )


@pytest.mark.slow
def test_a_garbage_scheduler_exits_quickly_without_a_traceback(tmp_path):
    sweep = sweep_file(tmp_path)
    began = time.monotonic()
    done = subprocess.run(
        [sys.executable, "-m", "flexbvp", "sweep", str(sweep), "-o", "out"]
        + ["--scheduler", "garbage"],
        capture_output=True,
        text=True,
        env=environment(),
        cwd=tmp_path,
        timeout=60,
        check=False,
    )
    assert done.returncode == 2
    assert done.stderr == (
        "error: --scheduler garbage: expected the address of a Dask scheduler, tcp://HOST:PORT "
        "(e.g. tcp://127.0.0.1:8786)\n"
    )
    assert time.monotonic() - began < 15  # the import and the sweep file; was 23 s
