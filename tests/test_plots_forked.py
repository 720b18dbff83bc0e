"""The figures of a run drawn in two processes (flexbvp.plots.render_figures, ``parallel``).

Forking needs a process with one thread; the test runner's workers may run more, so the forked
cases run in a fresh interpreter (``python -c``) that reloads a solved output folder. Each
figure's builder is wrapped there to record which process drew it.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
from matplotlib.image import imread

from flexbvp import plots
from flexbvp.plots.run import _halves
from flexbvp.report import write_output
from flexbvp.saved_solution import load_solution
from flexbvp.search.background import free_cores

pytestmark = pytest.mark.skipif(
    not sys.platform.startswith("linux") or free_cores() < 2,
    reason="forking is used on Linux with two cores or more only",
)

ROOT = Path(__file__).resolve().parent.parent

#: The fresh interpreter's script: ``BEHAVIOUR`` is what a builder does in the forked process
#: ("draw", "die", "raise"); it prints a JSON line: for each figure, whether each drawing of it
#: was in another process than the caller's, and what came back.
SCRIPT = r"""
import json, os, sys
from pathlib import Path
from flexbvp.plots import run
from flexbvp.saved_solution import load_solution
from flexbvp.search.background import can_fork

folder, out, behaviour = Path(sys.argv[1]), Path(sys.argv[2]), sys.argv[3]
solution = load_solution(folder)
parent = os.getpid()
original = dict(run._BUILDERS)


def recording(name):
    def build(solution, size):
        with open(out / f"{name}.pid", "a") as record:
            record.write(f"{os.getpid()}\n")
        if os.getpid() != parent and behaviour == "die":
            os._exit(1)
        if os.getpid() != parent and behaviour == "raise":
            raise ValueError(f"cannot draw {name} here")
        return original[name](solution, size)
    return build


for name in original:
    run._BUILDERS[name] = recording(name)
forkable = can_fork()
try:
    written = [str(p) for p in run.render_figures(solution, out / "figures")]
    error = None
except ValueError as raised:
    written, error = [], str(raised)
drawers = {p.stem: [int(pid) != parent for pid in p.read_text().split()] for p in out.glob("*.pid")}
print(json.dumps({"forkable": forkable, "elsewhere": drawers, "written": written, "error": error}))
"""


@pytest.fixture(scope="module")
def solved_folder(paper_deflection, tmp_path_factory):
    return write_output(paper_deflection, tmp_path_factory.mktemp("run") / "out", plots=False)


def _draw(folder: Path, out: Path, behaviour: str) -> dict:
    out.mkdir()
    path = os.pathsep.join(p for p in (str(ROOT), os.environ.get("PYTHONPATH", "")) if p)
    done = subprocess.run(
        [sys.executable, "-c", textwrap.dedent(SCRIPT), str(folder), str(out), behaviour],
        capture_output=True,
        text=True,
        env=dict(os.environ, PYTHONPATH=path, MPLBACKEND="Agg"),
        timeout=600,
        check=False,
    )
    assert done.returncode == 0, done.stderr
    report = json.loads(done.stdout.splitlines()[-1])
    assert report["forkable"], "a fresh interpreter on two cores may fork"
    return report


def test_half_of_the_figures_are_drawn_in_a_forked_process_and_come_out_the_same(
    solved_folder, tmp_path
):
    report = _draw(solved_folder, tmp_path / "forked", "draw")
    _, there = _halves(list(plots.FIGURES))
    assert report["elsewhere"] == {name: [name in there] for name in plots.FIGURES}
    assert [Path(p).stem for p in report["written"]] == list(plots.FIGURES)
    # the same pixels as the figures drawn one after the other in one process
    serial = plots.render_figures(load_solution(solved_folder), tmp_path / "serial", parallel=False)
    for forked, alone in zip(report["written"], serial, strict=True):
        np.testing.assert_array_equal(imread(forked), imread(alone))


def test_when_the_forked_process_dies_its_figures_are_drawn_here(solved_folder, tmp_path):
    report = _draw(solved_folder, tmp_path / "died", "die")
    # the child started one figure of its half and died; the parent drew that half again
    _, there = _halves(list(plots.FIGURES))
    started = [name for name, elsewhere in report["elsewhere"].items() if True in elsewhere]
    assert len(started) == 1 and started[0] in there
    assert all(False in report["elsewhere"][name] for name in plots.FIGURES)
    assert [Path(p).stem for p in report["written"]] == list(plots.FIGURES)
    for path in report["written"]:
        assert imread(path).shape[:2] == (480, 768)


def test_an_error_in_the_forked_process_is_raised_in_the_caller(solved_folder, tmp_path):
    report = _draw(solved_folder, tmp_path / "raised", "raise")
    assert report["error"] is not None and report["error"].startswith("cannot draw ")
    assert report["written"] == []
