"""Running the CLI in-process, as the command-line tests do, or as a user does, in a process."""

from __future__ import annotations

import contextlib
import io
import os
import subprocess
import sys
from pathlib import Path

import yaml

from flexbvp.cli import main

ROOT = Path(__file__).resolve().parents[1]


def run(argv):
    """Exit code, stdout and stderr of ``flexbvp argv`` (usage errors leave through SystemExit)."""
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            code = main(argv)
        except SystemExit as exit_:
            code = exit_.code
    return code, out.getvalue(), err.getvalue()


def example_file(folder, name="paper-joint-velocity", extra="", replace=()):
    """What ``flexbvp example NAME`` prints, with each ``(old, new)`` of ``replace`` applied (each
    ``old`` must occur) and ``extra`` appended, written to ``folder/NAME.yaml``."""
    code, text, err = run(["example", name])
    assert code == 0 and err == ""
    for old, new in replace:
        assert old in text
        text = text.replace(old, new)
    path = folder / f"{name}.yaml"
    path.write_text(text + extra, encoding="utf-8")
    return path


def solve_in_process(folder, document, *, timeout=1200):
    """``flexbvp solve problem.yaml -o out --no-plots`` in a process of its own, in ``folder``,
    of the problem ``document`` (a mapping, written as ``folder/problem.yaml``): the finished
    process (``returncode``, ``stderr``); the outputs are in ``folder/out``."""
    path = folder / "problem.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    return subprocess.run(
        [sys.executable, "-m", "flexbvp", "solve", str(path), "-o", "out", "--no-plots"],
        capture_output=True,
        text=True,
        cwd=folder,
        env=env,
        check=False,
        timeout=timeout,
    )
