"""``flexbvp compare``: output folders side by side, as a table and as overlays."""

import json
from dataclasses import replace

import numpy as np
import pytest
from matplotlib.image import imread
from numpy.testing import assert_allclose

from flexbvp import solve
from flexbvp.cli import main
from flexbvp.compare import DEFAULT_COMPARE_DIR, compare, metrics_table
from flexbvp.examples import load_example
from flexbvp.exceptions import ConfigError
from flexbvp.output_folder import MARKER
from flexbvp.plots import COMPARE_FIGURES
from flexbvp.report import write_output
from flexbvp.rundata import load_run, run_from_solution

NAMES = ("paper-joint-velocity", "deflection-R1e-2")


@pytest.fixture(scope="module")
def solutions(paper_joint_velocity):
    deflection = load_example("paper-deflection")
    # a large control weight: the deflection objective in seconds instead of the paper's R
    variant = replace(
        deflection, name=NAMES[1], objective=replace(deflection.objective, R=((1e-2,),))
    )
    return [paper_joint_velocity, solve(variant)]


@pytest.fixture(scope="module")
def folders(solutions, tmp_path_factory):
    root = tmp_path_factory.mktemp("runs")
    return [write_output(solution, root / solution.problem.name) for solution in solutions]


def test_compare_writes_overlays_and_a_table(folders, tmp_path):
    out = tmp_path / "cmp"
    result = compare(folders, out)
    assert result.directory == out
    assert [run.name for run in result.runs] == list(NAMES)
    assert [p.name for p in result.figures] == [f"{name}.png" for name in COMPARE_FIGURES]
    for path in result.figures:
        image = imread(path)
        assert image.shape[:2] == (480, 768)
        assert np.var(image[..., :3]) > 1e-3
    header = result.table.splitlines()[0]
    assert header == f"| quantity | {NAMES[0]} | {NAMES[1]} |"
    summaries = [json.loads((f / "summary.json").read_text()) for f in folders]
    j2 = [s["metrics"]["J_joint_velocity"] for s in summaries]
    assert f"| J2 = ∫θ̇ᵀθ̇ dt (rad²/s) | {j2[0]:.4g} | {j2[1]:.4g} |" in result.table
    assert "| converged | yes | yes |" in result.table
    document = (out / "comparison.md").read_text(encoding="utf-8")
    assert result.table in document
    for path in result.figures:
        assert f"]({path.name})" in document
    assert sorted(p.name for p in out.iterdir()) == sorted(
        [MARKER, "comparison.md"] + [p.name for p in result.figures]
    )
    assert not list(tmp_path.glob(".cmp.*"))


def test_cli_compare_prints_the_table(folders, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", str(folders[0]), str(folders[1]), "-o", str(out), "--quiet"]) == 0
    captured = capsys.readouterr()
    assert captured.out.startswith(f"| quantity | {NAMES[0]} | {NAMES[1]} |\n|---|---:|---:|\n")
    assert captured.err == ""
    assert (out / "compare_tip_deflection.png").is_file()
    # an existing comparison is kept unless --force
    assert main(["compare", str(folders[0]), str(folders[1]), "-o", str(out), "--quiet"]) == 2
    assert "exists; use --force" in capsys.readouterr().err
    assert (
        main(
            [
                "compare",
                str(folders[0]),
                str(folders[1]),
                "-o",
                str(out),
                "--quiet",
                "--force",
                "--no-plots",
            ]
        )
        == 0
    )
    assert sorted(p.name for p in out.iterdir()) == [MARKER, "comparison.md"]


def test_bad_input_is_a_config_error(folders, tmp_path):
    empty = tmp_path / "empty"
    empty.mkdir()
    with pytest.raises(ConfigError, match=r"^compare needs at least two output folders, got 1$"):
        compare([folders[0]], tmp_path / "out")
    with pytest.raises(
        ConfigError,
        match=r"missing: no such output folder\n.*empty: not a flexbvp output folder "
        r"\(no summary.json or trajectory.csv\)$",
    ) as error:
        compare([tmp_path / "missing", empty, folders[0]], tmp_path / "out")
    assert len(error.value.problems) == 2  # every bad folder reported at once
    with pytest.raises(ConfigError, match=r"is one of the folders compared"):
        compare(folders, folders[0], force=True)
    (empty / "summary.json").write_text("{}", encoding="utf-8")
    (empty / "trajectory.csv").write_text("t,x\n0,1\n1,2\n", encoding="utf-8")
    with pytest.raises(ConfigError, match=r"summary.json: not a flexbvp summary"):
        load_run(empty)
    assert not (tmp_path / "out").exists()


def test_cli_bad_input_exits_2_and_writes_nothing(folders, tmp_path, capsys):
    out = tmp_path / "cmp"
    assert main(["compare", str(folders[0]), str(tmp_path / "nope"), "-o", str(out)]) == 2
    assert capsys.readouterr().err == f"error: {tmp_path / 'nope'}: no such output folder\n"
    assert not out.exists() and not list(tmp_path.glob(".cmp.*"))
    assert main(["compare", str(folders[0]), "-o", str(out)]) == 2
    assert "at least two" in capsys.readouterr().err


def test_same_problem_twice_gets_distinct_names(folders, tmp_path):
    result = compare([folders[0], folders[0]], tmp_path / "cmp", plots=False)
    names = [run.name for run in result.runs]
    assert len(set(names)) == 2 and all(name.startswith(NAMES[0]) for name in names)


def test_a_run_in_memory_equals_its_folder(solutions, folders):
    from_folder = load_run(folders[1])
    in_memory = run_from_solution(solutions[1])
    assert from_folder.name == in_memory.name == NAMES[1]
    assert set(from_folder.columns) == set(in_memory.columns)
    for key, values in in_memory.columns.items():
        assert_allclose(from_folder.columns[key], values, rtol=1e-10, atol=1e-12, err_msg=key)
    # indexed columns are found by exact prefix: theta does not pick up theta_dot_1
    assert from_folder.series("theta").shape == (2, from_folder.t.size)
    assert from_folder.series("lambda").shape == (8, from_folder.t.size)
    assert from_folder.series("nothing").shape == (0, from_folder.t.size)
    assert metrics_table([from_folder, in_memory]).count("\n") == metrics_table(
        [in_memory, in_memory]
    ).count("\n")


def test_default_folder_name():
    assert DEFAULT_COMPARE_DIR.name == "flexbvp-compare" and not DEFAULT_COMPARE_DIR.is_absolute()
