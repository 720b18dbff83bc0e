"""``flexbvp solve`` end to end (docs/outputs.md): exit codes, the output folder, progress and
refusals.

Most tests solve the paper's joint-velocity problem (about 2 s) from the file that
``flexbvp example paper-joint-velocity`` prints. Reference values: the paper's J2 = 0.0959
(section 5, problem 2) and the consistent start theta2(0) = acos(1/4) - pi/3 = 0.270919 (eq. 25
at t = 0, docs/problem-file.md).
"""

from __future__ import annotations

import csv
import errno
import json
import math
import types

import numpy as np
import pytest
from cli_helpers import example_file, run
from numpy.testing import assert_allclose
from scipy.integrate import trapezoid

import flexbvp
import flexbvp.report
from flexbvp.config import load_problem
from flexbvp.output_folder import MARKER
from flexbvp.planner import build
from flexbvp.report import load_solution_mesh

PAPER_J2 = 0.0959
THETA2_PROJECTED = math.acos(0.25) - math.pi / 3  # 0.2709185...
N_JOINTS, N_ELASTIC = 2, 2
OUTPUT_FILES = {"summary.json", "trajectory.csv", "solution.npz", "config.resolved.yaml"}


def contents(folder):
    return sorted(p.name for p in folder.iterdir())


@pytest.fixture(scope="module")
def solved(tmp_path_factory):
    """One ``flexbvp solve paper-joint-velocity.yaml -o OUT --no-plots`` for the read-only tests."""
    base = tmp_path_factory.mktemp("cli-solve")
    config = example_file(base)
    folder = base / "out"
    code, out, err = run(["solve", str(config), "-o", str(folder), "--no-plots"])
    summary = (
        json.loads((folder / "summary.json").read_text(encoding="utf-8"))
        if folder.is_dir()
        else None
    )
    return types.SimpleNamespace(
        code=code, out=out, err=err, base=base, config=config, folder=folder, summary=summary
    )


def read_trajectory(folder):
    with open(folder / "trajectory.csv", newline="", encoding="utf-8") as stream:
        rows = list(csv.reader(stream))
    header = rows[0]
    data = np.array(rows[1:], dtype=float)
    return header, {name: data[:, k] for k, name in enumerate(header)}


# ----------------------------------------------------------------------------- a converged run


def test_solve_exits_0_and_writes_the_output_folder(solved):
    assert solved.code == 0, solved.err
    assert solved.out == ""  # stdout stays free for the commands that print data
    assert OUTPUT_FILES <= set(contents(solved.folder))
    assert "figures" not in contents(solved.folder)  # --no-plots
    # the temporary folder was renamed into place: nothing else beside the target
    assert contents(solved.base) == ["out", "paper-joint-velocity.yaml"]


def test_summary_json_carries_the_spec_fields(solved):
    s = solved.summary
    assert s["success"] is True
    assert s["message"] == "The algorithm converged to the desired accuracy."
    assert s["method"] == "collocation"
    assert s["flexbvp_version"] == flexbvp.__version__
    assert s["name"] == "paper-joint-velocity"

    cost = s["cost"]
    assert_allclose(cost["total"], cost["state"] + cost["control"], rtol=1e-14)
    # the paper quotes 3 significant digits; flexbvp gets 0.0959191 (README)
    assert abs(cost["total"] - PAPER_J2) <= 0.005 * PAPER_J2
    # R = 1e-6 against J = 0.096: the control term is a rounding of the cost here (measured 5.4e-8)
    assert 0 < cost["control"] < 1e-5 * cost["total"]

    metrics = s["metrics"]
    assert set(metrics) >= {
        "J_deflection",
        "J_joint_velocity",
        "max_tip_deflection",
        "max_tracking_error",
        "max_abs_torque",
    }
    # Q = diag(0, I, 0, 0) (eq. 15): the state cost is J2 itself
    assert_allclose(metrics["J_joint_velocity"], cost["state"], rtol=1e-12)
    # the joint-velocity optimum ignores elasticity and deflects link 2 a lot (the paper: > 10 %
    # of its length; measured 1.32 m = 33 %)
    assert metrics["J_deflection"] > 0.1 and metrics["max_tip_deflection"] > 0.4
    assert 0 <= metrics["max_tracking_error"] < 1e-6
    assert len(metrics["max_abs_torque"]) == N_JOINTS and all(
        v > 0 for v in metrics["max_abs_torque"]
    )

    solver = s["solver"]
    assert solver["time_s"] > 0
    assert isinstance(solver["nodes"], int) and solver["nodes"] > 10
    assert (
        isinstance(solver["iterations"], int)
        and solver["iterations"] >= solver["continuation_steps"]
    )
    assert 0 <= solver["max_residual"] <= 1e-6  # solver.tol
    assert solver["continuation_steps"] >= 2  # from R = 1 down to 1e-6

    projection = s["initial_projection"]
    assert projection["theta"]["2"]["given"] == 0.27
    assert_allclose(projection["theta"]["2"]["projected"], THETA2_PROJECTED, atol=1e-10)
    # the rigid tip started 2 cos(pi/3) + 4 cos(pi/3 + 0.27) - 2 = -3.557 mm off the path
    assert_allclose(
        projection["tip_position_error_before_m"],
        abs(1 + 4 * math.cos(math.pi / 3 + 0.27) - 2),
        rtol=1e-9,
    )

    # Jacobi's condition (tests/test_conjugate_points.py): the paper's optimum is a minimum
    assert s["second_order"]["local_minimum"] is True
    assert s["second_order"]["conjugate_point"] is None

    assert isinstance(s["warnings"], list) and all(isinstance(w, str) for w in s["warnings"])
    assert any(
        w.startswith("initial state projected onto the task") and "theta_2 0.27 -> 0.270919" in w
        for w in s["warnings"]
    )
    assert any(
        w.startswith("link 2: tip deflection reaches") for w in s["warnings"]
    )  # above 5 % of 4 m


def test_trajectory_csv_header_and_times(solved):
    header, columns = read_trajectory(solved.folder)
    n, r = N_JOINTS, N_ELASTIC
    expected = ["t"]
    expected += [f"theta_{i}" for i in range(1, n + 1)] + [
        f"theta_dot_{i}" for i in range(1, n + 1)
    ]
    expected += [f"theta_ddot_{i}" for i in range(1, n + 1)]
    expected += [f"phi_{i}" for i in range(1, r + 1)] + [f"phi_dot_{i}" for i in range(1, r + 1)]
    expected += ["u_1"] + [f"tau_{i}" for i in range(1, n + 1)]
    expected += ["tip_x", "tip_y", "tip_x_rigid", "tip_y_rigid", "tip_deflection", "tracking_error"]
    expected += [f"lambda_{i}" for i in range(1, 2 * (n + r) + 1)]
    assert header == expected  # docs/outputs.md, in this order
    t = columns["t"]
    assert t[0] == 0.0 and t[-1] == 2.0 and t.size > 100
    assert_allclose(np.diff(t), (t[-1] - t[0]) / (t.size - 1), rtol=1e-9)  # uniform


def test_trajectory_csv_agrees_with_the_start_the_task_and_the_summary(solved):
    _, c = read_trajectory(solved.folder)
    t = c["t"]
    # x(0) = x0 after the projection; lambda(tf) = 0 (eq. 23)
    assert_allclose([c["theta_1"][0], c["theta_2"][0]], [math.pi / 3, THETA2_PROJECTED], atol=1e-10)
    for name in ("theta_dot_1", "theta_dot_2", "phi_1", "phi_2", "phi_dot_1", "phi_dot_2"):
        assert abs(c[name][0]) <= 1e-10, name
    assert np.max(np.abs([c[f"lambda_{i}"][-1] for i in range(1, 9)])) <= 1e-10
    # the rigid tip follows x = 2 cos t (eq. 24); the elastic tip carries the deflection
    assert np.max(np.abs(c["tip_x_rigid"] - 2 * np.cos(t))) <= 1e-6
    assert_allclose(
        c["tip_x_rigid"],
        2 * np.cos(c["theta_1"]) + 4 * np.cos(c["theta_1"] + c["theta_2"]),
        atol=1e-10,
    )
    assert_allclose(
        c["tip_y_rigid"],
        2 * np.sin(c["theta_1"]) + 4 * np.sin(c["theta_1"] + c["theta_2"]),
        atol=1e-10,
    )
    deflection = np.hypot(c["tip_x"] - c["tip_x_rigid"], c["tip_y"] - c["tip_y_rigid"])
    assert_allclose(c["tip_deflection"], deflection, atol=1e-10)
    # tip_point: rigid, so the tracking error is that of the rigid tip
    assert_allclose(c["tracking_error"], np.abs(c["tip_x_rigid"] - 2 * np.cos(t)), atol=1e-10)
    # u = theta1'' (eq. 11): its integral is theta_dot_1. Trapezoid on the csv's 5 ms steps, so
    # between the second and the last but one sample: the optimum's boundary layers (u falls
    # from 5.7 to 0.24 rad/s^2 within about 1 ms after t = 0, and goes to 0 as lambda(tf) = 0)
    # are thinner than a step. Measured 1.6e-6 rad/s
    inner = slice(1, -1)
    increments = np.cumsum((c["u_1"][inner][1:] + c["u_1"][inner][:-1]) / 2 * np.diff(t[inner]))
    assert np.max(np.abs(increments - (c["theta_dot_1"][inner][1:] - c["theta_dot_1"][1]))) <= 1e-4

    metrics = solved.summary["metrics"]
    # the summary's maxima are over 4001 points, the csv's 401 of the same interpolant
    for k in (1, 2):
        peak = np.max(np.abs(c[f"tau_{k}"]))
        assert peak <= metrics["max_abs_torque"][k - 1] * (1 + 1e-9)
        assert peak >= 0.99 * metrics["max_abs_torque"][k - 1]
    assert np.max(c["tip_deflection"]) <= metrics["max_tip_deflection"] * (1 + 1e-9)
    assert np.max(c["tip_deflection"]) >= 0.99 * metrics["max_tip_deflection"]
    # J2 by the trapezoid rule on the csv (h = 5 ms): measured 1e-6 relative
    J2 = trapezoid(c["theta_dot_1"] ** 2 + c["theta_dot_2"] ** 2, t)
    assert_allclose(J2, metrics["J_joint_velocity"], rtol=1e-4)


def test_torques_in_the_csv_follow_eq_1(solved):
    """tau = M11 thdd + M12 Phidd + d1 (eq. 1), recomputed from the csv's states."""
    _, c = read_trajectory(solved.folder)
    planning = build(load_problem(solved.folder / "config.resolved.yaml"))
    arm, ocp = planning.arm, planning.ocp
    t = c["t"]
    q = np.array([c["theta_1"], c["theta_2"], c["phi_1"], c["phi_2"]])
    qd = np.array([c["theta_dot_1"], c["theta_dot_2"], c["phi_dot_1"], c["phi_dot_2"]])
    tau = np.array([c["tau_1"], c["tau_2"]])
    x = np.vstack([q[:N_JOINTS], qd[:N_JOINTS], q[N_JOINTS:], qd[N_JOINTS:]])

    # (a) with the accelerations the reduced dynamics give for the csv's state and u: exact up to
    # the csv's 12 significant digits (measured 1e-11 N m)
    qdd = ocp.accelerations(t, x, np.array([c["u_1"]]))
    assert_allclose(qdd[0], c["u_1"], rtol=1e-14)
    mass, forcing = arm.dynamics(q, qd)
    generalised = np.einsum("ij...,j...->i...", mass, qdd) + forcing
    assert_allclose(generalised[:N_JOINTS], tau, atol=1e-8)

    # (b) with accelerations by differentiating the csv's velocities (5-point stencil, h = 5 ms):
    # independent of the reduction, so loose. The optimum has boundary layers of about 1 ms at
    # t = 0 (u jumps from 5.7 to 0.24 rad/s^2) and t = tf (u -> 0 as lambda(tf) = 0) that no
    # stencil on this grid resolves: compare on [0.02, 1.98] s, where the O(h^4) error is
    # measured 4.6e-4 N m (|tau| is about 1 N m)
    h = t[1] - t[0]
    qdd_fd = (-qd[:, 4:] + 8 * qd[:, 3:-1] - 8 * qd[:, 1:-3] + qd[:, :-4]) / (12 * h)
    inner = slice(2, -2)
    mass, forcing = arm.dynamics(q[:, inner], qd[:, inner])
    generalised = np.einsum("ij...,j...->i...", mass, qdd_fd) + forcing
    window = (t[inner] >= 0.02) & (t[inner] <= 1.98)
    assert np.max(np.abs(generalised[:N_JOINTS, window] - tau[:, inner][:, window])) <= 2e-3
    # and the elastic equations (2) hold with zero right-hand side (measured 1e-7)
    assert np.max(np.abs(generalised[N_JOINTS:, window])) <= 1e-5


def test_solution_npz_reloads_the_mesh(solved):
    t, y = load_solution_mesh(solved.folder / "solution.npz")
    s = solved.summary
    assert t.shape == (s["solver"]["nodes"],) and y.shape == (4 * (N_JOINTS + N_ELASTIC), t.size)
    assert t[0] == 0.0 and t[-1] == 2.0 and np.all(np.diff(t) > 0)
    # the mesh values are the solution the csv samples: same start, lambda(tf) = 0
    _, c = read_trajectory(solved.folder)
    start = [
        c[name][0]
        for name in (
            "theta_1",
            "theta_2",
            "theta_dot_1",
            "theta_dot_2",
            "phi_1",
            "phi_2",
            "phi_dot_1",
            "phi_dot_2",
        )
    ]
    assert_allclose(y[:8, 0], start, atol=1e-10)
    assert_allclose(y[8:, 0], [c[f"lambda_{i}"][0] for i in range(1, 9)], rtol=1e-9, atol=1e-12)
    assert np.max(np.abs(y[8:, -1])) <= 1e-10


def test_resolved_config_loads_back_to_the_same_problem(solved):
    resolved = solved.folder / "config.resolved.yaml"
    assert load_problem(resolved) == load_problem(solved.config)
    text = resolved.read_text(encoding="utf-8")
    for default in ("tol:", "max_nodes:", "continuation:", "damping_ratio:", "payload:"):
        assert default in text  # every default filled in


def test_default_progress_goes_to_stderr(solved):
    lines = solved.err.splitlines()
    steps = [line for line in lines if "continuation step" in line]
    # every path of the search numbers its solves from 1 (the direct start's refinement first,
    # then the R-continuation); the returned path's solves are the summary's
    paths, run = [], []
    for line in steps:
        if "continuation step 1:" in line and run:
            paths.append(run)
            run = []
        run.append(line)
    paths.append(run)
    for path in paths:
        for k, line in enumerate(path, start=1):
            assert f"continuation step {k}:" in line
    counts = [len(path) for path in paths]
    assert solved.summary["solver"]["continuation_steps"] in counts
    returned = paths[counts.index(solved.summary["solver"]["continuation_steps"])]
    assert all("converged" in line for line in returned)
    assert any("arm code:" in line for line in lines)  # derivation, generation or cache hit
    assert any("results written to" in line for line in lines)
    # every warning of the summary reaches the user on stderr
    for warning in solved.summary["warnings"]:
        assert f"warning: {warning}" in lines
    assert lines[-1].startswith(
        "paper-joint-velocity: converged (collocation), a local minimum (1 local minimum found); "
        "cost 0.0959"
    )
    assert "Traceback" not in solved.err


# ----------------------------------------------------------------------------- the target folder


def test_an_existing_folder_is_refused_without_force(tmp_path):
    config = example_file(tmp_path)
    target = tmp_path / "out"
    target.mkdir()
    (target / "keep.txt").write_text("old results", encoding="utf-8")
    code, out, err = run(["solve", str(config), "-o", str(target), "--no-plots"])
    assert code == 2 and out == ""
    # refused before any work: one line, no progress
    advice = "use --force to replace it or -o to choose another"
    assert err == f"error: output folder {target} exists; {advice}\n"
    assert contents(target) == ["keep.txt"]
    assert (target / "keep.txt").read_text(encoding="utf-8") == "old results"
    assert contents(tmp_path) == ["out", "paper-joint-velocity.yaml"]


def test_force_replaces_the_folder_and_quiet_prints_no_progress(tmp_path):
    config = example_file(tmp_path)
    target = tmp_path / "out"
    target.mkdir()
    (target / "keep.txt").write_text("old results", encoding="utf-8")
    # --force replaces only a folder that flexbvp wrote: this one carries the marker
    (target / MARKER).write_text("{}\n", encoding="utf-8")
    code, out, err = run(
        ["solve", str(config), "-o", str(target), "--no-plots", "--force", "--quiet"]
    )
    assert code == 0 and out == ""
    assert "keep.txt" not in contents(target)  # replaced, not merged
    assert OUTPUT_FILES <= set(contents(target))
    assert contents(tmp_path) == [
        "out",
        "paper-joint-velocity.yaml",
    ]  # no old or staging folder left
    summary = json.loads((target / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is True
    # --quiet silences progress (docs/outputs.md). What remains on stderr are the summary's
    # warnings, which a user must see (also printed on stderr): nothing else
    assert err.splitlines() == [f"warning: {w}" for w in summary["warnings"]]


# ----------------------------------------------------------------------------- exit code 1


def test_a_run_that_does_not_converge_exits_1_and_still_writes(tmp_path):
    # the smallest node budget a problem file may give, far below what R = 1e-6 needs at once
    solver = "{max_nodes: 600, method: collocation, starts: [continuation], continuation: off}"
    config = example_file(tmp_path, extra=f"solver: {solver}\n")
    target = tmp_path / "out"
    code, out, err = run(["solve", str(config), "-o", str(target), "--no-plots"])
    assert code == 1 and out == ""
    assert OUTPUT_FILES <= set(contents(target))
    summary = json.loads((target / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is False
    # the solver's own message, inside the continuation's account of where it failed
    assert "The maximum number of mesh nodes is exceeded." in summary["message"]
    assert summary["solver"]["steps"][-1]["success"] is False
    assert f"the solver did not converge: {summary['message']}" in summary["warnings"]
    assert f"warning: the solver did not converge: {summary['message']}" in err.splitlines()
    assert err.splitlines()[-1].startswith("paper-joint-velocity: did NOT converge (collocation)")
    assert "Traceback" not in err
    header, _ = read_trajectory(target)
    assert header[0] == "t"


# ----------------------------------------------------------------------------- exit code 2


def test_invalid_input_exits_2_with_one_line_per_problem_and_writes_nothing(tmp_path):
    text = example_file(tmp_path).read_text(encoding="utf-8")
    for old, new in (
        ('youngs_modulus: "71e9"', 'youngs_modulus: "-71e9"'),
        ("  t_final: 2.0", "  t_final: -2.0"),
    ):
        assert old in text
        text = text.replace(old, new)
    config = tmp_path / "paper-joint-velocity.yaml"
    config.write_text(text, encoding="utf-8")
    target = tmp_path / "out"
    code, out, err = run(["solve", str(config), "-o", str(target), "--no-plots"])
    assert code == 2 and out == ""
    assert err.splitlines() == [
        "error: robot.links[1].youngs_modulus must be > 0 (got -71000000000.0)",
        "error: task.t_final must be > 0 (got -2.0)",
    ]
    assert contents(tmp_path) == ["paper-joint-velocity.yaml"]  # no folder, no staging folder


def test_code_in_a_task_expression_is_refused_not_run(tmp_path):
    marker = tmp_path / "pwned"
    attack = f"__import__('os').system('touch {marker}')"
    text = example_file(tmp_path).read_text(encoding="utf-8")
    assert 'x: "2*cos(t)"' in text
    config = tmp_path / "paper-joint-velocity.yaml"
    config.write_text(text.replace('x: "2*cos(t)"', f'x: "{attack}"'), encoding="utf-8")
    code, out, err = run(["solve", str(config), "-o", str(tmp_path / "out"), "--no-plots"])
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1
    assert err.startswith("error: task.tip.x: ") and "not allowed in an expression" in err
    assert not marker.exists()
    assert contents(tmp_path) == ["paper-joint-velocity.yaml"]


# ----------------------------------------------------------------------------- atomic writing


@pytest.mark.parametrize(
    "failure, outcome",
    [
        # the disk fills up: a message and exit 2, never a traceback
        (OSError(errno.ENOSPC, "No space left on device"), 2),
        # Ctrl-C while writing: exit 130 and a message
        (KeyboardInterrupt(), 130),
    ],
    ids=["disk-full", "interrupted"],
)
def test_a_failure_while_writing_leaves_no_folder(tmp_path, monkeypatch, failure, outcome):
    config = example_file(tmp_path)
    target = tmp_path / "out"
    real_write_files = flexbvp.report.write_files
    staged = []

    def write_half(solution, folder):
        real_write_files(solution, folder)  # summary, csv, npz and config are written...
        staged.append(folder)
        raise failure  # ...and then the run dies before the folder is complete

    monkeypatch.setattr(flexbvp.report, "write_files", write_half)
    argv = ["solve", str(config), "-o", str(target), "--no-plots", "--quiet"]
    code, out, err = run(argv)
    assert code == outcome and out == ""
    expected = (
        "interrupted by SIGINT; nothing was written"
        if outcome == 130
        else f"error: solve: cannot write the results to {target}: No space left on device; "
        "nothing was written"
    )
    assert err.splitlines()[-1] == expected
    assert staged and staged[0].parent == tmp_path  # it was staged beside the target...
    assert not target.exists()  # ...and neither the target...
    assert contents(tmp_path) == ["paper-joint-velocity.yaml"]  # ...nor the staging folder is left


# ----------------------------------------------------------------------------- no file


@pytest.mark.slow
def test_solve_without_a_file_solves_the_paper_deflection_example(tmp_path):
    target = tmp_path / "deflection"
    code, out, err = run(["solve", "-o", str(target), "--no-plots"])
    assert code == 0, err
    summary = json.loads((target / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is True and summary["name"] == "paper-deflection"
    assert summary["objective"] == "deflection"
    metrics, cost = summary["metrics"], summary["cost"]
    # Q = diag(0, 0, I, 0) (eq. 14): the state cost is J1; measured 1.44e-3, far below problem 2's
    # J1 = 1.68 and with a larger J2 (7.48 > 0.0959): the paper's qualitative result
    assert_allclose(metrics["J_deflection"], cost["state"], rtol=1e-12)
    assert metrics["J_deflection"] < 0.01 and metrics["J_joint_velocity"] > PAPER_J2
    assert metrics["max_tracking_error"] < 1e-6
    # the R term is a sizeable share (docs/solver.md): a note, in the summary only; link 2 turns
    # faster than half its first natural frequency: a warning, on stderr as well
    assert any("control term" in note for note in summary["notes"])
    assert not any("control term" in line for line in err.splitlines())
    warning = next(w for w in summary["warnings"] if "natural frequency" in w)
    assert f"warning: {warning}" in err.splitlines()
    assert load_problem(target / "config.resolved.yaml").name == "paper-deflection"
    assert contents(tmp_path) == ["deflection"]
