"""The CLI's model-side commands: ``example``, ``check``, ``inspect``, usage errors.

The commands and their exit codes are described in docs/outputs.md.
"""

import json
import math

import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp.cli import main
from flexbvp.config import load_problem
from flexbvp.examples import EXAMPLES, SWEEP_EXAMPLES, example_text, load_example

# the paper's arm (section 5; the area is the one the built-in example fixes, docs/model.md):
# rho = 2710 kg/m^3, A = sqrt(12 I), I = 50e-12 m^4, E = 71e9 Pa
DENSITY, AREA, SECOND_MOMENT, YOUNG = 2710.0, math.sqrt(12 * 50e-12), 50e-12, 71e9
# clamped-free beam roots beta_i L (textbook, e.g. Blevins Table 8-1)
BETA_L = (1.875104, 4.694091)


def run(argv, capsys):
    """Exit code, stdout and stderr of ``flexbvp argv``; usage errors leave through SystemExit."""
    try:
        code = main(argv)
    except SystemExit as exit_:  # argparse's own exit on a usage error
        code = exit_.code
    out, err = capsys.readouterr()
    return code, out, err


@pytest.fixture
def paper_file(tmp_path):
    path = tmp_path / "paper.yaml"
    path.write_text(example_text("paper-deflection"), encoding="utf-8")
    return path


# ----------------------------------------------------------------------------- example


def test_example_without_a_name_lists_the_examples(capsys):
    code, out, err = run(["example"], capsys)
    assert code == 0 and err == ""
    lines = out.splitlines()
    listed = {**EXAMPLES, **SWEEP_EXAMPLES}  # the problems, then the sweep files
    assert [line.split()[0] for line in lines] == list(listed)
    for line, description in zip(lines, listed.values(), strict=True):
        assert line.endswith(description)


@pytest.mark.parametrize("name", list(EXAMPLES))
def test_example_prints_a_file_that_loads(name, capsys, tmp_path):
    code, out, err = run(["example", name], capsys)
    assert code == 0 and err == ""
    assert out == example_text(name)
    path = tmp_path / f"{name}.yaml"
    path.write_text(out, encoding="utf-8")
    assert load_problem(path) == load_example(name)


def test_unknown_example_is_exit_2_with_the_names(capsys):
    code, out, err = run(["example", "nope"], capsys)
    assert code == 2 and out == ""
    names = (
        "paper-deflection, paper-joint-velocity, three-link, three-link-1e-6, four-link, "
        "rest-to-rest, elastic-tip, paper-deflection-torque-limited, three-link-joint-limits, "
        "minimum-time, sweep-initial-configuration, sweep-torque-limit"
    )
    assert err == f"error: unknown example 'nope' (examples: {names})\n"


# ----------------------------------------------------------------------------- check


def test_check_accepts_a_valid_file(paper_file, capsys):
    code, out, err = run(["check", str(paper_file)], capsys)
    # the paper's theta2(0) = 0.27 is rounded: check says it will be projected, as solve does
    assert code == 0 and err.startswith("warning: initial state projected onto the task")
    summary = "paper-deflection: 2 joints, 2 elastic coordinates, objective deflection"
    assert out == f"{paper_file}: valid ({summary})\n"


def test_check_reports_every_problem_and_no_traceback(tmp_path, capsys):
    text = example_text("paper-deflection")
    for old, new in (
        ('youngs_modulus: "71e9"', 'youngs_modulus: "-71e9"'),
        ("  t_final: 2.0", "  t_finale: 2.0"),
        ("R: 1.0e-6", "R: -1.0"),
    ):
        assert old in text
        text = text.replace(old, new)
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    code, out, err = run(["check", str(path)], capsys)
    assert code == 2 and out == ""
    assert "Traceback" not in err
    lines = err.splitlines()
    assert all(line.startswith("error: ") for line in lines)
    expected = [
        # the example of docs/problem-file.md, "Validation"
        "error: robot.links[1].youngs_modulus must be > 0 (got -71000000000.0)",
        "error: task.t_finale: unknown key (did you mean 't_final'?)",
        "error: task.t_final is required",
    ]
    for line in expected:
        assert line in lines
    assert any(
        line.startswith("error: objective.R must be") and "positive definite" in line
        for line in lines
    )
    assert len(lines) == 4


def test_check_of_a_missing_file_is_exit_2(tmp_path, capsys):
    missing = tmp_path / "missing.yaml"
    code, out, err = run(["check", str(missing)], capsys)
    assert code == 2 and out == ""
    assert err == f"error: {missing}: no such file\n"


# ----------------------------------------------------------------------------- inspect


def test_inspect_json_describes_the_paper_arm(paper_file, capsys):
    code, out, err = run(["inspect", str(paper_file), "--json"], capsys)
    assert code == 0
    report = json.loads(out)
    assert report["joints"] == 2
    assert report["elastic_coordinates"] == 2
    assert report["task_dimension"] == 1
    assert report["redundancy"] == 1
    assert report["state_dimension"] == 8
    rigid, flexible = report["links"]
    assert (rigid["index"], rigid["flexible"], flexible["index"], flexible["flexible"]) == (
        1,
        False,
        2,
        True,
    )
    assert "natural_frequencies" not in rigid
    # masses rho A L
    assert_allclose(
        [rigid["mass"], flexible["mass"]], [DENSITY * AREA * 2.0, DENSITY * AREA * 4.0], rtol=1e-14
    )
    # clamped-free frequencies (beta_i L)^2 sqrt(EI / (rho A L^4)): 1.607 rad/s first
    # (docs/model.md)
    closed_form = np.array(BETA_L) ** 2 * math.sqrt(
        YOUNG * SECOND_MOMENT / (DENSITY * AREA * 4.0**4)
    )
    assert_allclose(flexible["natural_frequencies"], closed_form, rtol=1e-6)
    assert_allclose(flexible["natural_frequencies"][0], 1.607, atol=5e-4)


def test_inspect_json_with_a_finite_element_link(tmp_path, capsys):
    text = example_text("paper-deflection").replace(
        "      modes: 2\n", "      modes: 2\n      discretization: fem\n      elements: 8\n"
    )
    path = tmp_path / "fem.yaml"
    path.write_text(text, encoding="utf-8")
    code, out, _ = run(["inspect", "--json", str(path)], capsys)
    assert code == 0
    link = json.loads(out)["links"][1]
    assert link["discretization"] == "fem" and link["elastic_coordinates"] == 2
    closed_form = np.array(BETA_L) ** 2 * math.sqrt(
        YOUNG * SECOND_MOMENT / (DENSITY * AREA * 4.0**4)
    )
    # 8 Hermite elements: within 1e-5 and 1e-4 of the beam, from above (tests/test_links.py)
    assert 0 < link["natural_frequencies"][0] / closed_form[0] - 1 < 1e-5
    assert 0 < link["natural_frequencies"][1] / closed_form[1] - 1 < 1e-4


def test_inspect_text(paper_file, capsys):
    code, out, err = run(["inspect", str(paper_file)], capsys)
    assert code == 0
    lines = out.splitlines()
    assert lines[0] == "paper-deflection"
    assert (
        "joints n = 2, elastic coordinates r = 2, task dimension s = 1 (x), redundancy n - s = 1"
        in lines[1]
    )
    assert "8" in lines[2]
    assert lines[3].strip() == "link 1: rigid, length 2 m, mass 0.132762 kg"
    assert lines[4].strip() == (
        "link 2: flexible, 2 modes, length 4 m, mass 0.265525 kg, "
        "natural frequencies 1.60702, 10.0711 rad/s"
    )
    assert "arm code:" in err  # progress (cache hit or generation) goes to stderr


def test_inspect_with_an_unusable_cache_is_exit_2(paper_file, tmp_path, monkeypatch, capsys):
    blocker = tmp_path / "a-file"
    blocker.write_text("")
    monkeypatch.setenv("FLEXBVP_CACHE_DIR", str(blocker / "cache"))
    code, out, err = run(["inspect", "--json", str(paper_file)], capsys)
    assert code == 2 and out == ""
    assert err.startswith("error: cannot write to the code cache ")
    assert "Traceback" not in err


# ----------------------------------------------------------------------------- usage


@pytest.mark.parametrize(
    "argv, message",
    [
        (["frobnicate"], "error: argument command: invalid choice: 'frobnicate'"),
        (["check"], "error: the following arguments are required: config"),
        (["inspect"], "error: the following arguments are required: config"),
        ([], "error: the following arguments are required: command"),
        (["inspect", "x.yaml", "--jsn"], "error: unrecognized arguments: --jsn"),
    ],
)
def test_usage_errors_are_exit_2(argv, message, capsys):
    code, out, err = run(argv, capsys)
    assert code == 2 and out == ""
    assert message in err
    assert err.startswith("usage: flexbvp")
    assert "Traceback" not in err
