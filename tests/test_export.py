"""``flexbvp export``: the plan at a controller's rate, from the solver's interpolant.

References: the interpolant is checked against SciPy's own ``solve_bvp`` result and against a
fresh solve; the rows against ``Solution.evaluate`` of the solution the folder was written from;
the rates and accelerations against central differences of the exported angles and rates, whose
error is ``h^2 y''' / 6`` (Taylor), so it falls by 4 when the step halves.
"""

from __future__ import annotations

import io
import json

import numpy as np
import pytest
from cli_helpers import run
from numpy.testing import assert_allclose
from scipy.integrate import solve_bvp

from flexbvp.export import export
from flexbvp.saved_solution import collocation_interpolant, load_solution

pytestmark = pytest.mark.slow


@pytest.fixture(scope="module")
def folder(paper_deflection, tmp_path_factory):
    """The output folder of the paper's problem 1 (the session's solve), without figures."""
    from flexbvp import write_output

    return write_output(paper_deflection, tmp_path_factory.mktemp("export") / "p1", plots=False)


def read_csv(text: str) -> tuple[list[str], np.ndarray, list[str]]:
    """Header, rows and the ``#`` lines of an exported CSV."""
    comments = [line for line in text.splitlines() if line.startswith("#")]
    lines = [line for line in text.splitlines() if line and not line.startswith("#")]
    rows = np.array([[float(v) for v in line.split(",")] for line in lines[1:]])
    return lines[0].split(","), rows, comments


def exported(folder, *args) -> dict[str, np.ndarray]:
    code, out, err = run(["export", str(folder), *args])
    assert code == 0, err
    header, rows, _ = read_csv(out)
    return {name: rows[:, k] for k, name in enumerate(header)}


# ------------------------------------------------------------------------------- interpolant
def test_scipy_solve_bvp_interpolant_is_the_hermite_spline_through_y_and_f():
    # y'' = -y on [0, 1], y(0) = 0, y(1) = 1: solution sin(t) / sin(1)
    def fun(t, y):
        return np.vstack([y[1], -y[0]])

    t = np.linspace(0, 1, 5)
    result = solve_bvp(fun, lambda a, b: np.array([a[0], b[0] - 1]), t, np.zeros((2, 5)))
    assert result.success
    rebuilt = collocation_interpolant(result.x, result.y, fun(result.x, result.y))
    points = np.linspace(0, 1, 1001)
    assert_allclose(rebuilt(points), result.sol(points), rtol=0, atol=1e-14)


def test_the_folder_rebuilds_the_solve_interpolant_to_round_off(paper_deflection, folder):
    rebuilt = load_solution(folder)
    points = np.linspace(0, paper_deflection.t_final, 7919)
    fresh, again = paper_deflection.y(points), rebuilt.y(points)
    scale = np.max(np.abs(fresh), axis=1, keepdims=True)
    assert np.max(np.abs(again - fresh) / scale) < 1e-11
    assert rebuilt.cost["total"] == pytest.approx(paper_deflection.cost["total"], rel=1e-11)


# -------------------------------------------------------------------------------------- csv
def test_csv_at_1000_hz_of_problem_1_has_2001_rows_equal_to_evaluate(paper_deflection, folder):
    c = exported(folder, "--rate", "1000", "--format", "csv")
    assert c["t"].size == 2001
    assert_allclose(c["t"], np.arange(2001) / 1000, rtol=0, atol=1e-15)
    s = paper_deflection.evaluate(c["t"])
    n = 2
    reference = {
        "theta": s["theta"],
        "theta_dot": s["theta_dot"],
        "theta_ddot": s["qdd"][:n],
        "tau": s["tau"],
        "phi": s["phi"],
        "phi_dot": s["phi_dot"],
    }
    for stem, block in reference.items():
        for i, row in enumerate(block, start=1):
            # 12 significant digits in the file
            assert_allclose(c[f"{stem}_{i}"], row, rtol=1e-11, atol=1e-11 * np.max(np.abs(row)))
    assert_allclose(c["tip_x"], s["tip_elastic"][0], rtol=1e-11)
    # the redundant joint's acceleration is the control u, the dependent one's from the task
    assert_allclose(c["theta_ddot_1"], s["u"][0], rtol=1e-11, atol=1e-11)


def test_npz_rows_equal_evaluate_to_round_off(paper_deflection, folder, tmp_path):
    path = tmp_path / "plan.npz"
    code, _, err = run(["export", str(folder), "--rate", "1000", "-o", str(path)])
    assert code == 0 and "2001 rows" in err
    with np.load(path) as data:
        t, qdd = data["t"], np.vstack([data["theta_ddot_1"], data["theta_ddot_2"]])
        metadata = json.loads(str(data["metadata"]))
    s = paper_deflection.evaluate(t)
    assert_allclose(qdd, s["qdd"][:2], rtol=1e-12, atol=1e-12 * np.max(np.abs(s["qdd"])))
    assert metadata["rows"] == 2001 and metadata["columns"]["theta_ddot_1"] == "rad/s^2"


def central_difference_errors(c, h):
    """Largest |central difference of the angles - rates| and of the rates - accelerations."""
    first = max(
        np.max(
            np.abs(
                (c[f"theta_{j}"][2:] - c[f"theta_{j}"][:-2]) / (2 * h) - c[f"theta_dot_{j}"][1:-1]
            )
        )
        for j in (1, 2)
    )
    second = max(
        np.max(
            np.abs(
                (c[f"theta_dot_{j}"][2:] - c[f"theta_dot_{j}"][:-2]) / (2 * h)
                - c[f"theta_ddot_{j}"][1:-1]
            )
        )
        for j in (1, 2)
    )
    return first, second


def test_rates_and_accelerations_agree_with_central_differences_at_second_order(folder):
    coarse = central_difference_errors(exported(folder, "--rate", "1000"), 1e-3)
    fine = central_difference_errors(exported(folder, "--dt", "0.0005"), 5e-4)
    for e_coarse, e_fine in zip(coarse, fine, strict=True):
        assert e_coarse < 0.05  # rad/s and rad/s^2 at 1 kHz
        assert 3.8 < e_coarse / e_fine < 4.2  # O(h^2): halving h divides the error by 4


def test_the_csv_header_states_the_accuracy(folder):
    _, out, _ = run(["export", str(folder), "--rate", "100"])
    _, rows, comments = read_csv(out)
    text = "\n".join(comments)
    assert "from the solver's interpolant" in text
    assert "max_residual" in text and "against tol 1e-06" in text
    assert "residual d/dt(theta) - f: at most" in text
    assert "tracking error at most" in text
    assert rows.shape[0] == 201


def test_the_stated_residual_bounds_the_rates_against_the_angles_derivative(folder):
    rebuilt = load_solution(folder)
    code, out, _ = run(["export", str(folder), "--format", "json"])
    stated = json.loads(out)["flexbvp"]["accuracy"]["residual"]["theta"]["max_residual"]
    # the derivative of the interpolated angles against the exported rates, on a finer grid
    t = np.linspace(0, rebuilt.t_final, 20001)
    derivative = rebuilt._sol.derivative()(t)[:2]
    rates = rebuilt.evaluate(t)["theta_dot"]
    found = np.max(np.abs(derivative - rates), axis=1)
    assert np.all(found <= 1.01 * np.array(stated))
    assert np.all(np.array(stated) < 1e-5)  # rad/s: the solve's tol is 1e-6


def test_columns_chooses_and_orders(folder):
    c = exported(folder, "--rate", "10", "--columns", "theta_ddot,tau_2,tip_x")
    assert list(c) == ["t", "theta_ddot_1", "theta_ddot_2", "tau_2", "tip_x"]
    assert c["t"].size == 21


# --------------------------------------------------------------------------- other formats
def test_mat_loads_with_scipy(folder, tmp_path):
    from scipy.io import loadmat

    path = tmp_path / "plan.mat"
    code, _, err = run(["export", str(folder), "--rate", "1000", "-o", str(path)])
    assert code == 0, err
    data = loadmat(path)
    assert data["t"].size == 2001
    csv = exported(folder, "--rate", "1000")
    assert_allclose(data["theta_2"].ravel(), csv["theta_2"], rtol=1e-11)
    assert "accuracy" in json.loads(str(data["metadata"][0]))


JOINT_TRAJECTORY_SCHEMA = {
    # trajectory_msgs/JointTrajectory as JSON: joint names and points, each with one value per
    # joint and time_from_start a builtin_interfaces/Duration
    "type": "object",
    "required": ["joint_names", "points"],
    "properties": {
        "header": {"type": "object"},
        "joint_names": {"type": "array", "items": {"type": "string"}, "minItems": 1},
        "points": {
            "type": "array",
            "items": {
                "type": "object",
                "required": [
                    "positions",
                    "velocities",
                    "accelerations",
                    "effort",
                    "time_from_start",
                ],
                "additionalProperties": False,
                "properties": {
                    **{
                        key: {
                            "type": "array",
                            "items": {"type": "number"},
                            "minItems": 2,
                            "maxItems": 2,
                        }  # fmt: skip
                        for key in ("positions", "velocities", "accelerations", "effort")
                    },
                    "time_from_start": {
                        "type": "object",
                        "required": ["sec", "nanosec"],
                        "additionalProperties": False,
                        "properties": {
                            "sec": {"type": "integer", "minimum": 0},
                            "nanosec": {"type": "integer", "minimum": 0, "maximum": 999999999},
                        },
                    },
                },
            },
        },
    },
}


def test_json_is_a_joint_trajectory(folder, paper_deflection):
    import jsonschema

    code, out, err = run(["export", str(folder), "--rate", "1000", "--format", "json"])
    assert code == 0, err
    message = json.loads(out)
    jsonschema.validate(message, JOINT_TRAJECTORY_SCHEMA)
    assert message["joint_names"] == ["joint_1", "joint_2"]
    points = message["points"]
    assert len(points) == 2001
    assert points[1500]["time_from_start"] == {"sec": 1, "nanosec": 500_000_000}
    s = paper_deflection.evaluate(np.array([1.5]))
    assert_allclose(points[1500]["accelerations"], s["qdd"][:2, 0], rtol=1e-12)
    assert_allclose(points[1500]["effort"], s["tau"][:, 0], rtol=1e-12)


def test_library_call_writes_to_a_stream(folder):
    stream = io.StringIO()
    assert export(folder, rate=4.0, stdout=stream) == 9


# ---------------------------------------------------------------------------------- bad input
@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["--rate", "0"], "--rate must be a number of rows per second > 0 (got 0)"),
        (["--rate", "-5"], "--rate must be a number of rows per second > 0 (got -5)"),
        (["--dt", "0"], "--dt must be a time step in seconds > 0 (got 0)"),
        (["--columns", "theta,torque"], "--columns: unknown column torque; known: t, theta_1"),
        (["--format", "xls"], "--format must be one of csv, npz, mat, json (got 'xls')"),
        (["--format", "mat"], "--format mat is binary: give the file to write with -o"),
        (["--format", "json", "--columns", "t"], "--columns does not apply to --format json"),
    ],
)
def test_bad_options_exit_2_with_one_line(folder, args, message):
    code, out, err = run(["export", str(folder), *args])
    assert code == 2 and out == ""
    assert len(err.splitlines()) == 1 and err.startswith(f"error: {message}")


def test_a_folder_that_is_not_an_output_folder_exits_2(tmp_path):
    (tmp_path / "notes").mkdir()
    code, out, err = run(["export", str(tmp_path / "notes")])
    assert code == 2 and out == ""
    assert err == (
        f"error: {tmp_path / 'notes'}: not a flexbvp output folder "
        "(no solution.npz or config.resolved.yaml or summary.json)\n"
    )
    code, _, err = run(["export", str(tmp_path / "missing")])
    assert code == 2 and err == f"error: {tmp_path / 'missing'}: no such output folder\n"


# ------------------------------------------------------------------- trajectory.csv, samples
def test_trajectory_csv_has_the_joint_accelerations(paper_deflection, folder):
    from flexbvp.rundata import read_trajectory

    columns = read_trajectory(folder / "trajectory.csv")
    assert columns["t"].size == 401  # output.samples' default
    names = list(columns)
    assert names.index("theta_ddot_1") == names.index("theta_dot_2") + 1
    s = paper_deflection.evaluate(columns["t"])
    assert_allclose(columns["theta_ddot_2"], s["qdd"][1], rtol=1e-11, atol=1e-11)
    # the redundant joint's acceleration is the control u (eq. 11)
    assert_allclose(columns["theta_ddot_1"], columns["u_1"], rtol=1e-11, atol=1e-11)
    units = json.loads((folder / "summary.json").read_text())["columns"]
    assert units["theta_ddot_1"] == "rad/s^2"


def test_output_samples_sets_the_rows_of_trajectory_csv(paper_deflection, tmp_path):
    import copy
    from dataclasses import replace

    from flexbvp import write_output
    from flexbvp.rundata import read_trajectory

    solution = copy.copy(paper_deflection)
    problem = solution.problem
    solution.problem = replace(problem, output=replace(problem.output, samples=51))
    folder = write_output(solution, tmp_path / "p1", plots=False)
    columns = read_trajectory(folder / "trajectory.csv")
    assert_allclose(columns["t"], np.linspace(0, 2, 51), rtol=0, atol=1e-12)
    assert "samples: 51" in (folder / "config.resolved.yaml").read_text()


@pytest.mark.parametrize(
    ("value", "message"),
    [
        (1, r"output.samples must be >= 2 and <= 1000000 \(got 1\)"),
        (2.5, "output.samples: expected a whole number, got 2.5"),
    ],
)
def test_output_samples_is_checked(value, message):
    from flexbvp import ConfigError, load_example, parse_problem

    document = load_example("paper-deflection").to_dict()
    document["output"]["samples"] = value
    with pytest.raises(ConfigError, match=message):
        parse_problem(document)


def test_numpy_reads_the_csv_as_it_is(folder, tmp_path):
    path = tmp_path / "plan.csv"
    code, _, err = run(["export", str(folder), "--rate", "100", "-o", str(path)])
    assert code == 0, err
    table = np.genfromtxt(path, delimiter=",", names=True)
    assert table.shape == (201,) and table.dtype.names[:2] == ("t", "theta_1")
    assert np.loadtxt(path, delimiter=",", skiprows=1).shape == (201, 19)
