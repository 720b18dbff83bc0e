"""What ``check`` accepts, ``solve`` can use: names the file system holds, a pipe read once.

The name bounds are checked against the output folder's own refusal (flexbvp/output_folder.py,
which asks the file system), not against the constant in the validation code.
"""

import subprocess
import sys

import pytest
from cli_helpers import example_file, run
from test_config import minimal, problems_of

from flexbvp.config import parse_problem
from flexbvp.config.validation import MAX_NAME_LENGTH
from flexbvp.exceptions import OutputLocationError
from flexbvp.output_folder import claim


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
    assert line.startswith(f"name must be at most {MAX_NAME_LENGTH} characters long (got ")
    with pytest.raises(OutputLocationError, match="is too long"):
        claim(tmp_path / (longest + "a"))


def test_a_300_character_name_is_refused_by_check(tmp_path):
    problem = example_file(tmp_path, replace=[("name: paper-joint-velocity", f"name: {'n' * 300}")])
    code, out, err = run(["check", str(problem)])
    assert code == 2 and out == ""
    assert err == (
        f"error: name must be at most {MAX_NAME_LENGTH} characters long (got 300): the output "
        "folder beside its lock and staging files (the name and 14 more characters) must fit "
        "the 255 bytes a file system allows in a name\n"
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
