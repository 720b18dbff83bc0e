"""Parameter sweeps (flexbvp.sweep, docs/sweep.md): the file, the plan, the runs and resumption.

The numbers: J2 = 0.0959191 at tf = 2 s is the paper's problem 2 (eq. 15; an independent direct
transcription agrees, tests/test_homotopy.py); J2 grows with tf because the tip path x = 2 cos(t)
runs further the longer it lasts, and the joints must move further with it.
"""

from __future__ import annotations

import csv
import multiprocessing.connection
import os
import signal
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import example_file, run
from hypothesis import given
from hypothesis import strategies as st

from flexbvp import load_example, solve
from flexbvp.config.validation import with_field_values
from flexbvp.exceptions import ConfigError
from flexbvp.search.homotopy import solve_by_homotopy
from flexbvp.sweep import SweepProgress, load_sweep, parse_sweep, run_sweep
from flexbvp.sweep.order import neighbour_plan

PAPER_J2 = 0.0959191
TF = [1.5, 2.0, 2.5]


def sweep_file(folder: Path, vary: str, extra: str = "") -> Path:
    """A sweep of the paper's problem 2 (its figures off, so that only the sweep draws)."""
    example_file(folder, "paper-joint-velocity", extra="output: {plots: false}\n")
    path = folder / "sweep.yaml"
    path.write_text(f"base: paper-joint-velocity.yaml\nvary:\n{vary}{extra}", encoding="utf-8")
    return path


def rows(folder: Path) -> list[dict]:
    with open(folder / "results.csv", newline="", encoding="utf-8") as stream:
        return list(csv.DictReader(stream))


# ----------------------------------------------------------------------------- the sweep file


def test_every_problem_of_a_sweep_file_is_one_line_naming_the_field(tmp_path):
    document = {
        "base": "paper-joint-velocity",
        "mdoe": "grid",
        "neighbours": "yes",
        "vary": {
            "task.t_final": {"start": 1, "stop": 2},
            "robot.links[1].modes": [1, 2],
            "task.nothing": [1.0],
            "objective.R[0][0]": ["1e-6", "sqrt(-1)"],
        },
    }
    with pytest.raises(ConfigError) as error:
        parse_sweep(document, tmp_path, "s.yaml")
    lines = error.value.problems
    expected = [
        "mdoe: unknown key; did you mean mode?",
        "neighbours must be true or false",
        "vary.task.t_final.num is required",
        "vary.robot.links[1].modes: robot.links[1].modes is a whole number",
        "vary.task.nothing: task.nothing is not set in this problem",
        "vary.objective.R[0][0][1]",
    ]
    assert len(lines) == len(expected), lines
    for line, start in zip(lines, expected, strict=True):
        assert line.startswith(start), (line, start)


def test_zip_needs_lists_of_one_length_and_invalid_points_name_the_point(tmp_path):
    with pytest.raises(ConfigError, match=r"mode zip needs lists of one length \(got "):
        parse_sweep(
            {
                "base": "paper-joint-velocity",
                "mode": "zip",
                "vary": {"task.t_final": [1, 2], "robot.payload.mass": [0.0, 0.1, 0.2]},
            },
            tmp_path,
        )
    with pytest.raises(ConfigError) as error:
        parse_sweep({"base": "paper-joint-velocity", "vary": {"task.t_final": [2, -1]}}, tmp_path)
    assert error.value.problems == [
        "point 0001 (task.t_final = -1): task.t_final must be > 0 (got -1.0)"
    ]


def test_an_invalid_sweep_exits_2_and_writes_nothing(tmp_path):
    path = sweep_file(tmp_path, "  task.t_final: [2, -1]\n")
    code, out, err = run(["sweep", str(path), "-o", str(tmp_path / "out")])
    assert code == 2 and out == ""
    assert err == "error: point 0001 (task.t_final = -1): task.t_final must be > 0 (got -1.0)\n"
    assert not (tmp_path / "out").exists()
    code, out, err = run(["check", str(path)])
    assert code == 2 and "point 0001" in err


def test_grid_points_and_the_example_sweep(tmp_path):
    sweep = parse_sweep(
        {
            "base": "paper-joint-velocity",
            "vary": {
                "task.t_final": [2, 3],
                "robot.payload.mass": {"start": 0, "stop": 1, "num": 3},
            },
        },
        tmp_path,
    )
    assert sweep.shape == (2, 3) and [p.id for p in sweep.points][:2] == ["0000", "0001"]
    assert sweep.points[4].values == {"task.t_final": 3.0, "robot.payload.mass": 0.5}
    assert sweep.points[4].problem.robot.payload.mass == 0.5
    code, text, _ = run(["example", "sweep-initial-configuration"])
    assert code == 0
    (tmp_path / "ic.yaml").write_text(text, encoding="utf-8")
    example = load_sweep(tmp_path / "ic.yaml")
    assert example.base.objective.kind == "deflection" and example.paths == ("initial.theta[0]",)
    assert example.base.initial.consistency == "project"
    code, out, _ = run(["check", str(tmp_path / "ic.yaml")])
    assert code == 0 and "valid (11 points of paper-deflection)" in out


@given(
    shape=st.lists(st.integers(1, 6), min_size=1, max_size=3).map(tuple),
    roots=st.integers(1, 4),
)
def test_every_point_starts_from_a_grid_neighbour_solved_before_it(shape, roots):
    plan = neighbour_plan(shape, roots)
    total = int(np.prod(shape))
    assert sorted(plan.order) == list(range(total))
    position = {k: n for n, k in enumerate(plan.order)}
    cold = [k for k, parent in enumerate(plan.parents) if parent is None]
    assert len(cold) == min(roots, total)
    for k, parent in enumerate(plan.parents):
        if parent is None:
            continue
        a, b = np.unravel_index(k, shape), np.unravel_index(parent, shape)
        assert sum(abs(int(i) - int(j)) for i, j in zip(a, b, strict=True)) == 1
        assert position[parent] < position[k]


def test_a_grid_of_two_fields_is_drawn_as_heat_maps_and_the_bar_counts(tmp_path):
    import io

    from matplotlib.image import imread

    from flexbvp.sweep.results import point_row, write_figures, write_report

    sweep = parse_sweep(
        {
            "base": "paper-joint-velocity",
            "vary": {"task.t_final": [2, 3], "robot.payload.mass": [0.0, 0.1, 0.2]},
        },
        tmp_path,
    )
    rows_ = []
    for point in sweep.points[:-1]:  # the last point unfinished: a blank cell
        summary = {
            "success": True,
            "method": "collocation",
            "cost": {"total": 1.0 + point.index},
            "metrics": {"J_joint_velocity": 0.1 * point.index, "max_abs_torque": [1.0, 2.0]},
            "solver": {"time_s": 0.5},
        }
        rows_.append(point_row(point.values, summary, {"id": point.id, "start": "cold"}))
    rows_[1] = point_row(sweep.points[1].values, None, {"id": "0001"}, "a singular reduction")
    names = write_figures(tmp_path / "figures", sweep, rows_)
    assert names == ["cost.total.png", "J_joint_velocity.png"]  # lists are not scalars
    assert imread(tmp_path / "figures" / "cost.total.png").shape[2] in (3, 4)
    write_report(tmp_path, sweep, rows_, names)
    report = (tmp_path / "report.md").read_text()
    assert "| 0001 | 2 | 0.1 | error |" in report and "point 0001: a singular reduction" in report

    stream = io.StringIO()
    bar = SweepProgress(stream, bar=True)
    bar.start(total=4, done=1, failed=0)
    bar.finished("point 0002: converged", failed=True)
    bar.close()
    drawn = stream.getvalue()
    assert "\r[" in drawn and "2/4 done, 1 failed" in drawn and "left" in drawn
    assert "point 0002" not in drawn  # on a terminal the bar says it, not a line per point


# ----------------------------------------------------------------------------- the neighbours


def test_a_homotopy_from_a_given_neighbour_solution_reaches_the_cold_optimum(
    paper_joint_velocity,
):
    # the reference: the same problem solved cold by the R-continuation
    problem = with_field_values(load_example("paper-joint-velocity"), {"task.t_final": 2.2})
    cold = solve(problem)
    warm = solve_by_homotopy(
        problem,
        {"task.t_final": 2.0},
        start_mesh=(paper_joint_velocity.mesh, paper_joint_velocity.y_mesh),
    )
    assert cold.success and warm.success, warm.message
    assert all(step["phase"] == "homotopy" for step in warm.stats.steps)  # no start solve
    assert warm.metrics["J_joint_velocity"] == pytest.approx(
        cold.metrics["J_joint_velocity"], rel=1e-6
    )


# ----------------------------------------------------------------------------- the runs


def test_a_tf_sweep_of_problem_2_on_the_local_pool_and_its_rerun(tmp_path):
    path = sweep_file(tmp_path, f"  task.t_final: {TF}\n")
    out = tmp_path / "out"
    code, _, err = run(["sweep", str(path), "-o", str(out), "--workers", "2"])
    assert code == 0, err
    table = rows(out)
    assert [float(r["task.t_final"]) for r in table] == TF
    assert all(r["success"] == "true" and r["method"] for r in table)
    j2 = [float(r["J_joint_velocity"]) for r in table]
    assert j2[1] == pytest.approx(PAPER_J2, rel=1e-6)
    assert j2[0] < j2[1] < j2[2]
    for column in ("cost.total", "J_deflection", "max_tip_deflection", "solver.time_s"):
        assert all(float(r[column]) > 0 for r in table), column
    # one root on two workers' worth of points: the others start from it
    assert sorted(r["start"] for r in table).count("neighbour") >= 1
    for r in table:
        assert (out / "points" / r["point"] / "summary.json").is_file()
        assert not (out / "points" / r["point"] / "figures").exists()  # output.plots: false
    assert (out / "figures" / "J_joint_velocity.png").is_file()
    assert "| 0001 | 2 | yes |" in (out / "report.md").read_text()
    assert "3/3 done" in err and not [p for p in out.rglob("*") if ".tmp-" in p.name]

    # a point whose folder is not complete is solved again; the others are skipped
    (out / "points" / "0002" / "sweep-point.json").unlink()
    before = (out / "points" / "0000" / "summary.json").stat().st_mtime_ns
    code, _, err = run(["sweep", str(path), "-o", str(out), "--workers", "1", "--no-plots"])
    assert code == 0, err
    assert "2 already done, 1 to solve" in err
    assert (out / "points" / "0000" / "summary.json").stat().st_mtime_ns == before
    again = rows(out)
    assert [r["J_joint_velocity"] for r in again][:2] == [r["J_joint_velocity"] for r in table][:2]
    assert float(again[2]["J_joint_velocity"]) == pytest.approx(j2[2], rel=1e-6)

    # another sweep in the same folder is refused, nothing changed
    other = sweep_file(tmp_path, "  task.t_final: [2.0]\n")
    code, _, err = run(["sweep", str(other), "-o", str(out)])
    assert code == 2 and "holds another sweep" in err


def _pool_workers() -> list[int]:
    """The process ids of this process's pool workers (spawned interpreters)."""
    pids = []
    for entry in Path("/proc").iterdir():
        if not entry.name.isdigit():
            continue
        try:
            status = (entry / "status").read_text()
            command = (entry / "cmdline").read_bytes().decode(errors="replace")
        except OSError:
            continue
        ppid = int(
            next(line for line in status.splitlines() if line.startswith("PPid:")).split()[1]
        )
        if ppid == os.getpid() and "spawn_main" in command:
            pids.append(int(entry.name))
    return pids


class _KillAfterFirst(SweepProgress):
    """Kills the pool's worker process when the first point has finished (a lost worker)."""

    killed: list[int]

    def finished(self, line, failed):
        super().finished(line, failed)
        if self.done == 1:
            self.killed = _pool_workers()
            for pid in self.killed:
                os.kill(pid, signal.SIGKILL)


def test_a_killed_pool_worker_costs_only_its_point_and_the_rerun_has_every_point(tmp_path):
    sweep = load_sweep(sweep_file(tmp_path, f"  task.t_final: {TF}\n"))
    out = tmp_path / "out"
    killer = _KillAfterFirst(quiet=True)
    done = run_sweep(sweep, out, workers=1, plots=False, progress=killer)
    assert killer.killed, "no worker process was found to kill"
    assert done.complete and done.solved == 3, [r.get("error") for r in done.rows]
    again = run_sweep(sweep, out, workers=1, plots=False)
    assert again.complete and again.skipped == 3 and again.solved == 0
    j2 = [float(r["J_joint_velocity"]) for r in rows(out)]
    assert j2[1] == pytest.approx(PAPER_J2, rel=1e-6) and j2[0] < j2[1] < j2[2]


def test_a_sweep_on_a_dask_cluster_with_a_retired_worker(tmp_path):
    from distributed import Client, LocalCluster

    sweep = load_sweep(sweep_file(tmp_path, f"  task.t_final: {TF}\n"))
    out = tmp_path / "out"
    with (
        LocalCluster(
            n_workers=2,
            threads_per_worker=1,
            processes=False,
            protocol="tcp",
            host="127.0.0.1",
            dashboard_address=None,
        ) as cluster,
        # the test's own client, for retiring a worker: not the default, so the sweep must work
        # through its own client alone
        Client(cluster, set_as_default=False) as client,
    ):

        class RetireAfterFirst(SweepProgress):
            def finished(self, line, failed):
                super().finished(line, failed)
                if self.done == 1:
                    workers = list(client.scheduler_info()["workers"])
                    client.retire_workers(workers[:1], close_workers=True)

        first = run_sweep(
            sweep,
            out,
            scheduler=cluster.scheduler_address,
            plots=False,
            progress=RetireAfterFirst(quiet=True),
        )
        assert len(client.scheduler_info()["workers"]) == 1
        again = run_sweep(sweep, out, scheduler=cluster.scheduler_address, plots=False)
    assert again.complete and again.skipped + again.solved == 3
    assert first.solved == 3 and again.skipped == first.converged
    j2 = [float(r["J_joint_velocity"]) for r in rows(out)]
    assert j2[1] == pytest.approx(PAPER_J2, rel=1e-6) and j2[0] < j2[1] < j2[2]


@pytest.mark.slow
def test_a_stopped_sweep_keeps_its_finished_points_and_goes_on(tmp_path):
    import subprocess
    import sys
    import time

    path = sweep_file(tmp_path, "  task.t_final: [2.0, 2.5]\n")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "flexbvp", "sweep", str(path), "-o", str(out)]
    log = tmp_path / "log"
    with open(log, "w") as stream:
        driver = subprocess.Popen([*command, "--workers", "1"], stderr=stream, cwd=tmp_path)
    deadline = time.monotonic() + 120
    while "1/2 done" not in log.read_text() and driver.poll() is None:
        assert time.monotonic() < deadline, log.read_text()
        time.sleep(0.2)
    driver.send_signal(signal.SIGTERM)
    assert driver.wait(60) in (0, 143), log.read_text()
    if driver.returncode == 143:  # stopped with the second point in flight
        assert "interrupted by SIGTERM; the finished points are kept in" in log.read_text()
        assert len(rows(out)) == 1
    again = subprocess.run(command, capture_output=True, text=True, cwd=tmp_path, timeout=300)
    assert again.returncode == 0, again.stderr
    assert [float(r["task.t_final"]) for r in rows(out)] == [2.0, 2.5]
    assert not [p for p in out.rglob("*") if ".tmp-" in p.name or "lock" in p.name]


@pytest.mark.slow
def test_the_starting_configuration_sweep_reaches_the_independent_optima(tmp_path):
    # theta1(0) of problem 1, theta2(0) projected: the costs at pi/4, pi/3 and pi/2 are those of
    # the independent CasADi direct transcription (README, "Benchmarks", benchmarks/variations.py)
    document = {
        "base": "paper-deflection",
        "vary": {"initial.theta[0]": ["pi/4", "pi/3", "pi/2"]},
    }
    sweep = parse_sweep(document, tmp_path, "initial.yaml")
    done = run_sweep(sweep, tmp_path / "out", workers=1, plots=False)
    assert done.complete and done.converged == 3
    # one worker: the middle point is the root, the others start from it
    assert [r["start"] for r in done.rows] == ["neighbour", "cold", "neighbour"]
    costs = [r["cost.total"] for r in done.rows]
    # to the digits the table gives (0.00188316: six, so 3e-6 of rounding)
    assert costs == pytest.approx([0.002317001, 0.00188316, 0.002653539], rel=4e-6)


def test_an_interrupted_local_pool_kills_a_worker_deaf_to_sigterm_and_says_all_are_gone(tmp_path):
    """A worker in a long call into compiled code does not see SIGTERM (here: SIGTERM blocked,
    as such a call defers its handler); the driver kills it after the grace and may then remove
    the staging folders itself, because no worker of its own is left to write one."""
    import time

    from worker_tasks import sleep_deaf_to_sigterm

    from flexbvp.sweep.run import ORPHAN_GRACE_S, _LocalPool

    pool = _LocalPool(1)
    ready = tmp_path / "sleeping"
    pool.executor.submit(sleep_deaf_to_sigterm, str(ready), 60)
    started = time.monotonic()
    while not ready.exists():  # the worker is in its deaf call from here on
        assert time.monotonic() - started < 60, "the pool worker never began its call"
        time.sleep(0.01)
    processes = list(pool.executor._processes.values())
    began = time.monotonic()
    assert pool.close(interrupted=True) is True
    # the grace was waited (SIGTERM did not end it), then the kill did
    assert ORPHAN_GRACE_S <= time.monotonic() - began < 3 * ORPHAN_GRACE_S
    # by their sentinels, readable once each has exited (is_alive() can race the pool's own thread
    # reaping the same processes)
    ended = multiprocessing.connection.wait([process.sentinel for process in processes], 0)
    assert processes and len(ended) == len(processes)


def test_an_interrupted_local_pool_says_its_workers_ended_though_the_pool_reaps_them_too():
    """Workers that end at SIGTERM at once: the pool's own thread reaps them too (it sees a
    broken pool), and close() must still know every one has ended. Judged by is_alive() it said
    "not all ended" in 12 of 40 tries (the other thread's wait took the exit status first)."""
    import time

    from flexbvp.sweep.run import _LocalPool

    for _ in range(30):
        pool = _LocalPool(2)
        futures = [pool.executor.submit(time.sleep, 30) for _ in range(2)]
        while not all(future.running() for future in futures):
            time.sleep(0.01)
        assert len(pool.executor._processes) == 2
        assert pool.close(interrupted=True) is True
