"""What ``check`` accepts, ``solve`` can use: names the file system holds, tolerances and node
budgets the solvers take, a pipe read once.

The bounds are checked against what the other side does: the output folder's own refusal
(flexbvp/output_folder.py, which asks the file system), the boundary methods' refusal of a
tolerance, the search's first meshes.
"""

import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from cli_helpers import example_file, run
from test_config import minimal, problems_of

from flexbvp.config import RANGES, parse_problem
from flexbvp.config.solver import MIN_NODES, MIN_TOL
from flexbvp.config.validation import MAX_NAME_LENGTH
from flexbvp.exceptions import OutputLocationError
from flexbvp.options import SolveOptions
from flexbvp.output_folder import claim
from flexbvp.search.direct_path import DIRECT_POLICY
from flexbvp.solvers import solve_bvp
from flexbvp.solvers.step_control import StepPolicy


def _named(name: str) -> dict:
    document = minimal()
    document["name"] = name
    return document


def test_the_longest_name_fits_the_output_folder_and_one_more_does_not(tmp_path):
    longest = "a" * MAX_NAME_LENGTH
    parse_problem(_named(longest))
    held = claim(tmp_path / longest)  # what solve does first with the default folder
    held.release()
    (line,) = problems_of(_named(longest + "a"))
    assert line.startswith(f"name is too long ({MAX_NAME_LENGTH + 1} characters, at most ")
    with pytest.raises(OutputLocationError, match="is too long"):
        claim(tmp_path / (longest + "a"))


def test_a_300_character_name_is_refused_by_check(tmp_path):
    problem = example_file(tmp_path, replace=[("name: paper-joint-velocity", f"name: {'n' * 300}")])
    code, out, err = run(["check", str(problem)])
    assert code == 2 and out == ""
    assert err == (
        f"error: name is too long (300 characters, at most {MAX_NAME_LENGTH}): the output folder "
        "and the lock and staging files beside it (14 characters more) must fit the 255 bytes a "
        "file system allows in a name\n"
    )


@pytest.mark.parametrize("name", ["NUL", "con", "Aux.results", "COM1", "lpt9.x"])
def test_a_device_name_of_windows_is_refused(name):
    (line,) = problems_of(_named(name))
    assert line.startswith(f"name must not be {name!r}: ") and "device name on Windows" in line


@pytest.mark.parametrize("name", ["CONSOLE", "nully", "COM10", "paper.1", "a-b_c"])
def test_names_that_only_look_like_device_names_pass(name):
    assert parse_problem(_named(name)).name == name


@pytest.mark.parametrize("name", ["a/b", "a\\b", "a\0b", "..", ""])
def test_separators_nul_and_dots_are_refused(name):
    (line,) = problems_of(_named(name))
    assert line.startswith("name must be a folder name of letters, digits, '-', '_' and '.'")


def test_an_output_dir_the_file_system_cannot_hold_is_refused(tmp_path):
    document = minimal()
    document["output"] = {"dir": "results/" + "d" * 250}
    (line,) = problems_of(document)
    assert line == (
        "output.dir: the folder name " + "d" * 40 + "... is 250 bytes long; at most 241 fit the "
        "file system with the lock and staging files beside it"
    )
    with pytest.raises(OutputLocationError, match="is too long"):
        claim(tmp_path / ("d" * 250))
    document["output"] = {"dir": "a\0b"}
    assert problems_of(document) == ["output.dir must not contain a NUL character"]
    document["output"] = {"dir": "x" * 256 + "/results"}
    (line,) = problems_of(document)
    assert "is 256 bytes long; at most 255 fit the file system" in line


@pytest.mark.skipif(sys.platform == "win32", reason="process substitution needs bash")
def test_check_reads_a_pipe(tmp_path):
    # check <(flexbvp example NAME): the file is a pipe that can be read once only
    command = (
        f"{sys.executable} -m flexbvp check "
        f"<({sys.executable} -m flexbvp example paper-joint-velocity)"
    )
    done = subprocess.run(
        ["bash", "-c", command], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert "valid (paper-joint-velocity: 2 joints, 2 elastic coordinates" in done.stdout


@pytest.mark.skipif(sys.platform == "win32", reason="process substitution needs bash")
def test_check_reads_a_sweep_from_a_pipe(tmp_path):
    base = example_file(tmp_path)
    sweep = f"base: {base}\nvary:\n  objective.R[0][0]: [1.0e-6, 1.0e-5]\n"
    command = f"{sys.executable} -m flexbvp check <(printf '%s' '{sweep}')"
    done = subprocess.run(
        ["bash", "-c", command], capture_output=True, text=True, timeout=120, cwd=tmp_path
    )
    assert done.returncode == 0, done.stderr
    assert "valid (2 points of paper-joint-velocity)" in done.stdout


# ----------------------------------------------------------------------------- tol, max_nodes


def _linear_bvp():
    # y'' = -y on [0, 1], y(0) = 0, y(1) = sin(1): the solution is sin(t)
    fun = lambda t, y: np.vstack([y[1], -y[0]])  # noqa: E731
    bc = lambda ya, yb: np.array([ya[0], yb[0] - np.sin(1.0)])  # noqa: E731
    t = np.linspace(0.0, 1.0, 11)
    return fun, bc, t, np.zeros((2, t.size))


@pytest.mark.parametrize("method", ["collocation", "shooting"])
def test_the_smallest_tol_is_the_one_both_methods_accept(method):
    fun, bc, t, y = _linear_bvp()
    with pytest.raises(ValueError, match="`tol` must be at least"):
        solve_bvp(fun, bc, t, y, tol=np.nextafter(MIN_TOL, 0.0), method=method, max_nodes=10000)
    solve_bvp(fun, bc, t, y, tol=MIN_TOL, method=method, max_nodes=10000)


def test_the_smallest_max_nodes_is_a_continuation_step_s_budget_and_holds_the_first_meshes():
    # each continuation step gets at least the policy's floor; the first guess and the direct
    # starts' meshes each at most half of max_nodes
    assert MIN_NODES == StepPolicy().node_budget_floor
    assert MIN_NODES >= 2 * max(SolveOptions().guess_nodes, DIRECT_POLICY.intervals + 1)


@pytest.mark.parametrize(
    ("solver", "expected"),
    [
        (
            "{tol: 1.0e-15}",
            "error: solver.tol must be at least 2.22e-14, 100 machine epsilons: below it the "
            "residual the boundary solvers measure is rounding error, and they refuse it "
            "(got 1e-15)\n",
        ),
        (
            "{max_nodes: 10}",
            f"error: solver.max_nodes must be >= {MIN_NODES}: every step of the continuation in R "
            "is given at least 600 nodes, and the first guess (101 nodes) and the direct starts "
            "at most half of the budget (got 10)\n",
        ),
    ],
)
def test_check_refuses_a_tol_or_node_budget_solve_cannot_use(tmp_path, solver, expected):
    problem = example_file(tmp_path, extra=f"solver: {solver}\n")
    assert run(["check", str(problem)]) == (2, "", expected)


def test_the_value_ranges_documented_are_the_ones_enforced():
    text = (Path(__file__).parent.parent / "docs" / "problem-file.md").read_text(encoding="utf-8")
    section = text.split("## Value ranges", 1)[1].split("\n## ", 1)[0]
    row = re.compile(r"^\| `([a-z_.\[\]]+)`[^|]* \| ([0-9e.+-]+) \| ([0-9e.+-]+) \| (.+) \|$", re.M)
    documented = {
        re.sub(r"^(robot\.links\[i\]\.|robot\.|task\.)", "", field): (float(low), float(high))
        for field, low, high, _ in row.findall(section)
    }
    assert documented == {name: (low, high) for name, (low, high, _) in RANGES.items()}
    # ... and a value just outside a documented range is refused
    document = minimal()
    document["task"]["t_final"] = 2e6
    (line,) = problems_of(document)
    assert line == "task.t_final must be between 1e-06 s and 1e+06 s (got 2000000.0)"


@pytest.mark.parametrize(
    ("replace", "quoted_before"),
    [
        ([('x: "2*cos(t)"', 'x: "2 - 0.3*abs(t-1)"')], "A path that uses `abs`"),
        ([("t_final: 2.0", "t_final: 1.0e5")], "A rigid-only arm has no such limit"),
    ],
)
def test_the_errors_quoted_in_the_problem_file_page_are_what_check_prints(
    tmp_path, replace, quoted_before
):
    text = (Path(__file__).parent.parent / "docs" / "problem-file.md").read_text(encoding="utf-8")
    problem = example_file(tmp_path, "paper-deflection", replace=replace)
    code, out, err = run(["check", str(problem)])
    assert code == 2 and out == ""
    (line,) = err.splitlines()
    before = text.split(quoted_before, 1)[0]
    quoted = line.removeprefix("error: ")
    # the page quotes the line whole, in a block or inline (wrapped at spaces)
    assert line in before or " ".join(quoted.split()) in " ".join(before.split())
