"""flexbvp where ``fcntl`` is missing (Windows): it imports, and its locks still exclude.

Without ``fcntl`` (and without Windows' ``msvcrt``, as in these tests) a lock is the lock file's
exclusive creation, holding the holder's process id; a file whose process has ended is stale.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
from cli_helpers import example_file

from flexbvp import file_lock
from flexbvp.exceptions import OutputLocationError
from flexbvp.output_folder import MARKER, claim

ROOT = Path(__file__).resolve().parent.parent


@pytest.fixture
def no_fcntl(monkeypatch):
    monkeypatch.setattr(file_lock, "fcntl", None)
    monkeypatch.setattr(file_lock, "msvcrt", None)
    assert file_lock.mechanism() == "exclusive-create"


@pytest.mark.slow  # a solve in a fresh interpreter
def test_flexbvp_imports_and_solves_without_fcntl(tmp_path):
    config = example_file(tmp_path, "paper-joint-velocity")
    script = textwrap.dedent(
        f"""
        import sys
        sys.modules["fcntl"] = None  # as on Windows: `import fcntl` raises ImportError
        sys.modules["msvcrt"] = None
        import flexbvp
        from flexbvp.file_lock import mechanism
        from flexbvp.cli import main
        print(mechanism(), "fcntl" in sys.modules and sys.modules["fcntl"] is not None)
        sys.exit(main(["solve", {str(config)!r}, "-o", "out", "--no-plots", "--quiet"]))
        """
    )
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    done = subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg"),
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    assert done.stdout == "exclusive-create False\n"
    summary = json.loads((tmp_path / "out" / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is True
    assert (tmp_path / "out" / MARKER).is_file()
    # nothing left beside it: no lock file, no staging folder
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "paper-joint-velocity.yaml"]


def test_without_fcntl_a_held_folder_is_refused_and_released(tmp_path, no_fcntl):
    target = tmp_path / "out"
    held = claim(target)
    lock = tmp_path / ".out.flexbvp-lock"
    assert lock.read_text(encoding="ascii") == f"{os.getpid()}\n"
    try:
        with pytest.raises(OutputLocationError, match=r"is being written by another flexbvp run"):
            claim(target)
    finally:
        held.release()
    assert not lock.exists()
    claim(target).release()  # free again


def dead_pid() -> int:
    process = subprocess.Popen([sys.executable, "-c", "pass"])
    process.wait()
    return process.pid


def test_without_fcntl_a_lock_left_by_a_dead_process_is_stale(tmp_path, no_fcntl):
    lock = tmp_path / ".out.flexbvp-lock"
    lock.write_text(f"{dead_pid()}\n", encoding="ascii")
    held = claim(tmp_path / "out")
    assert lock.read_text(encoding="ascii") == f"{os.getpid()}\n"
    held.release()
    assert not lock.exists()


def test_without_fcntl_a_lock_of_a_live_process_is_kept(tmp_path, no_fcntl):
    lock = tmp_path / ".out.flexbvp-lock"
    with subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"]) as live:
        try:
            lock.write_text(f"{live.pid}\n", encoding="ascii")
            with pytest.raises(OutputLocationError, match=r"being written by another"):
                claim(tmp_path / "out")
            assert lock.read_text(encoding="ascii") == f"{live.pid}\n"
        finally:
            live.kill()


@pytest.mark.skipif(not hasattr(os, "symlink"), reason="needs symbolic links")
def test_without_fcntl_a_planted_link_is_refused_too(tmp_path, no_fcntl):
    precious = tmp_path / "precious.txt"
    precious.write_text("years of work\n", encoding="utf-8")
    (tmp_path / ".out.flexbvp-lock").symlink_to(precious)
    with pytest.raises(OutputLocationError, match=r"is a symbolic link"):
        claim(tmp_path / "out")
    assert precious.read_text(encoding="utf-8") == "years of work\n"
