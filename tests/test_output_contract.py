"""The output and error contract of the CLI (docs/outputs.md, README "Troubleshooting").

Each test pins one way a run could lose, clobber or litter results, or answer with the wrong exit
code: a second run into a claimed folder, ``--force`` on a folder flexbvp did not write, output
locations that cannot work (refused before any derivation or solve), stop signals at any moment,
internal errors (exit 3), a closed stdout, and the umask.
"""

from __future__ import annotations

import contextlib
import io
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import example_file, run

import flexbvp.cli
import flexbvp.planner
import flexbvp.search.solve
from flexbvp.cli import _Progress, main
from flexbvp.output_folder import MARKER, claim

# sysfs refuses new entries to every user, root included
READ_ONLY = Path("/sys/flexbvp-output-test")


def everything(folder):
    """Every entry below ``folder``, hidden ones included, as relative paths."""
    return sorted(str(p.relative_to(folder)) for p in Path(folder).rglob("*"))


@pytest.fixture
def no_solve(monkeypatch):
    """Refusals must come before any derivation or solve: make those fail loudly if reached."""

    def reached(*args, **kwargs):
        raise AssertionError("the run got past the output checks")

    monkeypatch.setattr(flexbvp.search.solve, "solve", reached)
    monkeypatch.setattr(flexbvp.planner, "build", reached)


# ----------------------------------------------------------------------------- claiming


def test_a_claimed_folder_is_refused_at_once(tmp_path, no_solve):
    config = example_file(tmp_path)
    target = tmp_path / "out"
    held = claim(target)  # what a first run holds while it works
    try:
        code, out, err = run(["solve", str(config), "-o", str(target)])
    finally:
        held.release()
    assert code == 2 and out == ""
    assert (
        err == f"error: output folder {target} is being written by another flexbvp run; "
        "wait for it or choose another -o\n"
    )
    assert everything(tmp_path) == ["paper-joint-velocity.yaml"]


@pytest.mark.slow  # a real subprocess
def test_two_concurrent_runs_into_one_folder_one_is_refused(tmp_path):
    """Two real processes: the second is refused while the first works; the first result stays.

    The first derives its model into an empty code cache after claiming the folder (seconds of
    SymPy), so the second, a fraction of that later, always finds the folder held."""
    config = example_file(tmp_path, "paper-deflection")
    target = tmp_path / "out"
    command = [
        sys.executable,
        "-m",
        "flexbvp",
        "solve",
        str(config),
        "-o",
        str(target),
        "--no-plots",
    ]
    env = dict(os.environ, MPLBACKEND="Agg", FLEXBVP_CACHE_DIR=str(tmp_path / "cold-cache"))
    first = subprocess.Popen(
        command, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env, cwd=tmp_path
    )
    lock = tmp_path / ".out.flexbvp-lock"
    deadline = time.monotonic() + 60
    while not lock.exists() and first.poll() is None and time.monotonic() < deadline:
        time.sleep(0.01)
    second = subprocess.run(
        command, capture_output=True, text=True, env=env, cwd=tmp_path, timeout=120
    )
    first_err = first.communicate(timeout=300)[1]
    assert first.returncode == 0, first_err
    assert second.returncode == 2, second.stderr
    assert "is being written by another flexbvp run" in second.stderr
    summary = json.loads((target / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is True
    assert not lock.exists()


def test_force_refuses_a_folder_flexbvp_did_not_write(tmp_path, no_solve):
    config = example_file(tmp_path)
    target = tmp_path / "mine"
    target.mkdir()
    (target / "thesis.tex").write_text("years of work", encoding="utf-8")
    code, _, err = run(["solve", str(config), "-o", str(target), "--force"])
    assert code == 2
    assert err.startswith(f"error: output folder {target} exists and was not written by flexbvp")
    assert (target / "thesis.tex").read_text(encoding="utf-8") == "years of work"
    assert everything(tmp_path) == ["mine", "mine/thesis.tex", "paper-joint-velocity.yaml"]


def test_force_replaces_a_folder_flexbvp_wrote(tmp_path):
    config = example_file(tmp_path)
    target = tmp_path / "out"
    assert run(["solve", str(config), "-o", str(target), "--no-plots", "--quiet"])[0] == 0
    assert (target / MARKER).is_file()
    (target / "stale.txt").write_text("from before", encoding="utf-8")
    code, _, err = run(
        ["solve", str(config), "-o", str(target), "--no-plots", "--quiet", "--force"]
    )
    assert code == 0, err
    assert not (target / "stale.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "paper-joint-velocity.yaml"]


# ----------------------------------------------------------------------------- bad locations


@pytest.mark.parametrize(
    "where, message",
    [
        ("afile/sub", "afile exists and is not a folder"),
        ("afile", "exists and is not a folder"),
        ("", "output folder (-o) must not be empty"),
        (".", "is the current folder or contains it"),
        ("..", "is the current folder or contains it"),
        ("x" * 300, "is too long"),
        ("deep/" + "y" * 300 + "/out", "is too long"),
    ],
    ids=[
        "parent-is-a-file",
        "target-is-a-file",
        "empty",
        "dot",
        "dotdot",
        "long-name",
        "long-parent",
    ],
)
def test_an_unusable_location_is_refused_before_any_work(
    tmp_path, monkeypatch, no_solve, where, message
):
    config = example_file(tmp_path)
    (tmp_path / "afile").write_text("a file", encoding="utf-8")
    monkeypatch.chdir(tmp_path)
    before = everything(tmp_path)
    code, out, err = run(["solve", str(config), "-o", where, "--force"])
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and message in err, err
    assert everything(tmp_path) == before


@pytest.mark.skipif(not Path("/sys/kernel").is_dir(), reason="needs Linux sysfs")
def test_a_read_only_location_is_refused_before_any_work(tmp_path, no_solve):
    config = example_file(tmp_path)
    code, _, err = run(["solve", str(config), "-o", str(READ_ONLY / "out")])
    assert code == 2
    assert err.startswith(f"error: output folder {READ_ONLY / 'out'}: cannot create {READ_ONLY}")
    assert not READ_ONLY.exists()


def test_a_name_too_long_for_the_default_folder_leaves_nothing(tmp_path, monkeypatch, no_solve):
    config = example_file(tmp_path, replace=[("name: paper-joint-velocity", "name: " + "n" * 300)])
    monkeypatch.chdir(tmp_path)
    code, _, err = run(["solve", str(config)])
    assert code == 2 and "is too long" in err
    assert not (tmp_path / "flexbvp-results").exists()  # the default parent is not left behind


# ----------------------------------------------------------------------------- signals


def _default_interrupt() -> None:
    signal.signal(signal.SIGINT, signal.SIG_DFL)


@pytest.mark.slow  # a real subprocess per signal
@pytest.mark.parametrize("stop", ["SIGTERM", "SIGINT", "SIGHUP"])
def test_a_stop_signal_while_figures_are_drawn_leaves_no_staging_folder(tmp_path, stop):
    config = example_file(tmp_path)
    target = tmp_path / "out"
    process = subprocess.Popen(
        [sys.executable, "-m", "flexbvp", "solve", str(config), "-o", str(target)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        env=dict(os.environ, MPLBACKEND="Agg"),
        # as from a terminal: a test run started in the background (``&`` in a script) ignores
        # SIGINT, its children inherit that, and Python then installs no KeyboardInterrupt
        preexec_fn=_default_interrupt,
    )
    lines = []
    for line in process.stderr:  # progress arrives line by line
        lines.append(line)
        if "drawing figures" in line:
            process.send_signal(getattr(signal, stop))
            break
    rest = process.communicate(timeout=120)[1]
    number = getattr(signal, stop)
    assert process.returncode == 128 + number, "".join(lines) + rest
    assert rest.strip().splitlines()[-1] == f"interrupted by {stop}; nothing was written"
    assert "Traceback" not in rest
    assert everything(tmp_path) == ["paper-joint-velocity.yaml"]


@pytest.mark.slow  # a real subprocess
def test_a_stop_signal_keeps_the_previous_results_and_says_so(tmp_path):
    config = example_file(tmp_path)
    target = tmp_path / "out"
    assert run(["solve", str(config), "-o", str(target), "--no-plots", "--quiet"])[0] == 0
    before = (target / "summary.json").read_bytes()
    process = subprocess.Popen(
        [sys.executable, "-m", "flexbvp", "solve", str(config), "-o", str(target), "--force"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        cwd=tmp_path,
        env=dict(os.environ, MPLBACKEND="Agg"),
    )
    for line in process.stderr:
        if "continuation step" in line:
            process.send_signal(signal.SIGTERM)
            break
    rest = process.communicate(timeout=120)[1]
    assert process.returncode == 128 + signal.SIGTERM
    assert rest.strip().splitlines()[-1] == (
        f"interrupted by SIGTERM; nothing was written; {target} was kept as it was"
    )
    assert (target / "summary.json").read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == ["out", "paper-joint-velocity.yaml"]


# ----------------------------------------------------------------------------- exit codes


def test_an_internal_error_is_exit_3_with_one_line(tmp_path, monkeypatch):
    config = example_file(tmp_path)

    def broken(*args, **kwargs):
        raise ZeroDivisionError("a bug")

    monkeypatch.setattr(flexbvp.search.solve, "solve", broken)
    code, out, err = run(["solve", str(config), "-o", str(tmp_path / "out"), "--quiet"])
    assert code == 3 and out == ""
    assert len(err.splitlines()) == 1
    assert err.startswith("error: internal error in solve: ZeroDivisionError: a bug (at ")
    assert err.rstrip().endswith("run with --debug for the traceback)")
    assert sorted(p.name for p in tmp_path.iterdir()) == ["paper-joint-velocity.yaml"]
    code, _, err = run(["--debug", "solve", str(config), "-o", str(tmp_path / "out"), "--quiet"])
    assert code == 3 and "Traceback (most recent call last)" in err


@pytest.mark.slow  # a real subprocess
def test_a_closed_stdout_is_a_broken_pipe_not_a_write_error(tmp_path):
    config = example_file(tmp_path)
    reader = subprocess.Popen(["head", "-c", "1"], stdin=subprocess.PIPE, stdout=subprocess.DEVNULL)
    writer = subprocess.run(
        [sys.executable, "-m", "flexbvp", "inspect", "--json", str(config)],
        stdout=reader.stdin,
        stderr=subprocess.PIPE,
        text=True,
        timeout=120,
        cwd=tmp_path,
    )
    reader.stdin.close()
    reader.wait(timeout=30)
    # head reads one byte and exits; the JSON that follows finds the pipe closed
    assert writer.returncode in (0, 141), writer.stderr
    assert "cannot write the results" not in writer.stderr
    assert "Traceback" not in writer.stderr


def test_a_broken_pipe_is_exit_141(monkeypatch, tmp_path):
    config = example_file(tmp_path)

    class Closed(io.StringIO):
        def write(self, text):
            raise BrokenPipeError(32, "Broken pipe")

        def fileno(self):
            return os.open(os.devnull, os.O_WRONLY)

    err = io.StringIO()
    with contextlib.redirect_stdout(Closed()), contextlib.redirect_stderr(err):
        code = main(["inspect", "--json", str(config)])
    assert code == 141 and err.getvalue() == ""


# ----------------------------------------------------------------------------- check == solve


@pytest.mark.parametrize(
    "replace, message",
    [
        # the arm reaches 6 m (links of 2 and 4 m)
        ([('x: "2*cos(t)"', 'x: "7*cos(t)"')], "task.tip: the path leaves the workspace"),
        ([("consistency: project", "consistency: strict")], "initial: the start is off the task"),
        ([("t_final: 2.0", "t_final: 1e5")], "task.t_final = 100000 s spans"),
    ],
    ids=["workspace", "strict-start", "t_final-in-the-wrong-units"],
)
def test_check_refuses_what_solve_refuses(tmp_path, replace, message):
    config = example_file(tmp_path, replace=replace)
    code, _, err = run(["check", str(config)])
    assert code == 2 and message in err, err
    started = time.perf_counter()
    code, _, err = run(["solve", str(config), "-o", str(tmp_path / "out"), "--quiet"])
    assert code == 2 and message in err, err
    assert time.perf_counter() - started < 60  # refused, not solved for minutes
    assert not (tmp_path / "out").exists()


# ----------------------------------------------------------------------------- modes, progress


def test_output_folders_follow_the_umask(tmp_path):
    config = example_file(tmp_path)
    target = tmp_path / "out"
    previous = os.umask(0o022)
    try:
        assert run(["solve", str(config), "-o", str(target), "--no-plots", "--quiet"])[0] == 0
    finally:
        os.umask(previous)
    assert target.stat().st_mode & 0o777 == 0o755
    assert (target / "summary.json").stat().st_mode & 0o777 == 0o644


def test_the_projected_start_is_reported_once(tmp_path):
    config = example_file(tmp_path)
    code, _, err = run(["solve", str(config), "-o", str(tmp_path / "out"), "--no-plots"])
    assert code == 0
    assert err.count("initial state projected onto the task") == 1


def test_long_work_is_never_silent(capsys):
    with _Progress(quiet=False, heartbeat=0.2) as progress:
        progress("deriving")
        time.sleep(0.9)
    lines = capsys.readouterr().err.splitlines()
    assert lines[0].endswith("deriving")
    assert len(lines) >= 3 and all("still working" in line for line in lines[1:])
    assert lines[-1].endswith(" s since the last line)")
    # the step is not said again: it may be over, and a repeat reads as if it were not
    assert not any("deriving" in line for line in lines[1:])


def test_evaluate_refuses_times_outside_the_interval(paper_joint_velocity):
    solution = paper_joint_velocity
    with pytest.raises(ValueError, match=r"times must lie in \[0, 2\] s"):
        solution.evaluate([-1.0])
    with pytest.raises(ValueError, match=r"not extrapolated"):
        solution.y(np.array([0.5, 2.5]))
    assert solution.evaluate([0.0, 2.0])["theta"].shape == (2, 2)


def test_a_solution_keeps_its_control_weight_when_the_planning_is_reused():
    from flexbvp import SolveOptions, build, load_example, solve

    problem = load_example("paper-joint-velocity")
    planning = build(problem)
    converged = solve(problem, planning=planning)
    # a solve that stalls (a node budget far too small), by the plain continuation alone
    stalled_options = SolveOptions.from_problem(problem).replace(
        max_nodes=12, method="collocation", starts=("continuation",)
    )
    stalled = solve(problem, planning=planning, options=stalled_options)
    assert not stalled.success and stalled.R_scale != 1.0
    # the first solution's costs, computed only now, are those of an independent solve
    independent = solve(problem)
    assert converged.R_scale == 1.0
    assert converged.cost["control"] == pytest.approx(independent.cost["control"], rel=1e-9)
    assert converged.cost["total"] == pytest.approx(independent.cost["total"], rel=1e-9)


def test_progress_names_R_in_the_users_units_and_states_each_step_once(tmp_path):
    # the R-continuation listed: with starts auto it is not run when both direct starts end
    # on the minimum, as here
    config = example_file(tmp_path, extra="solver:\n  starts: [direct, continuation]\n")
    code, _, err = run(["solve", str(config), "-o", str(tmp_path / "out"), "--no-plots"])
    assert code == 0
    steps = [line for line in err.splitlines() if "continuation step" in line]
    # the problem's R is 1e-6; the R-continuation (after the direct start's refinement at
    # R = 1e-6) starts where R = 1 (start_control_weight)
    assert "continuation step 1: R = 1e-06 (start) converged" in steps[0]
    assert any("continuation step 1: R = 1 (start) converged" in line for line in steps)
    assert "R = 1e-06 (factor" in steps[-1]
    assert not any("p = " in line or "(factor 1)" in line for line in steps)


def test_the_heartbeat_says_which_mesh_a_long_solve_is_on(capsys):
    from flexbvp.solvers import work_status

    with _Progress(quiet=False, heartbeat=0.2) as progress:
        progress("solving")
        with work_status.noting():
            work_status.note("collocation6 on a mesh of 4840 nodes")
            time.sleep(0.6)
        time.sleep(0.5)
    beats = capsys.readouterr().err.splitlines()[1:]
    assert any(line.endswith("; now collocation6 on a mesh of 4840 nodes)") for line in beats)
    # once the solve has ended its note is gone: the last beats say only the time
    assert beats[-1].endswith(" s since the last line)")
