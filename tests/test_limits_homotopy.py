"""``solver.homotopy`` on a limit (flexbvp.search.limited.LimitHomotopy): problem 1 under a
torque limit on joint 1 at 0.8 of the unconstrained optimum's peak, reached by a continuation in
the bound, ends on the optimum the default limited search finds, and that of the independent
direct method (tests/data/limits_reference.json, benchmarks/bench_limits.py).
"""

from __future__ import annotations

import dataclasses
import json
import os
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

from flexbvp import load_example, solve
from flexbvp.config.schema import Homotopy, HomotopyField
from flexbvp.examples import example_text

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = Path(__file__).parent / "data" / "limits_reference.json"


@pytest.fixture(scope="module")
def limited():
    """The example paper-deflection-torque-limited: |tau_1| <= 0.8 x 70.16 N m."""
    return load_example("paper-deflection-torque-limited")


@pytest.fixture(scope="module")
def by_default(limited):
    solution = solve(limited)
    assert solution.success, solution.message
    return solution


def _with_homotopy(problem, start, steps="auto"):
    homotopy = Homotopy((HomotopyField("limits.torque[0]", start),), steps)
    return dataclasses.replace(
        problem, solver=dataclasses.replace(problem.solver, homotopy=homotopy)
    )


@pytest.mark.parametrize(
    "start",
    [
        None,  # from just beyond the unconstrained peak, 70.16 N m
        100.0,  # from a bound the unconstrained optimum keeps
        65.0,  # from a bound inside the unconstrained peak: reached first, then moved on
    ],
)
def test_the_homotopy_in_the_bound_ends_on_the_default_searchs_optimum(limited, by_default, start):
    lines: list[str] = []
    solution = solve(_with_homotopy(limited, start), progress=lines.append)
    assert solution.success, solution.message
    bound = limited.limits.torque[0]
    # the same optimum as the default limited search, and as the direct method
    case = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]["p1-torque-0.8"]
    assert solution.cost["total"] == pytest.approx(by_default.cost["total"], rel=1e-6)
    assert solution.cost["total"] == pytest.approx(case["cost"], rel=1e-5)
    # within the bound at every node, the smoothing driven to its end at the asked limit
    torque = solution.evaluate(solution.mesh)["tau"][0]
    assert np.max(np.abs(torque)) <= bound * (1 + 1e-12)
    assert solution.smoothing["reached"] == solution.smoothing["target"]
    assert solution.smoothing["solved_limits"] == {"limits.torque.0": [-bound, bound]}
    # the path ran in s from 0 to 1, from the asked start
    phases = [step["phase"] for step in solution.stats.steps]
    s = [step["fields"]["s"] for step in solution.stats.steps if step["phase"] == "homotopy"]
    assert s[0] == 0.0 and s[-1] == 1.0 and "eps" in phases
    # (the unconstrained peak by the direct method: 70.1625 N m, tests/test_arm_limits.py)
    first = 70.1625 + 0.1 * (70.1625 - bound) if start is None else start
    (line,) = [line for line in lines if "limits: homotopy from" in line]
    shown = re.fullmatch(r".*limits\.torque\.0 \[(\S+), (\S+)\]", line)
    assert shown is not None, line
    assert [float(v) for v in shown.groups()] == pytest.approx([-first, first], rel=1e-5)
    # a start inside the unconstrained peak is reached first by the limits' own continuation
    assert ("limits" in phases) == (start is not None and start < 70.16)


def test_equal_steps_in_the_bound(limited, by_default):
    solution = solve(_with_homotopy(limited, 70.0, steps=4))
    assert solution.success, solution.message
    s = [step["fields"]["s"] for step in solution.stats.steps if step["phase"] == "homotopy"]
    assert s[:1] == [0.0] and s[-1] == 1.0
    assert {0.25, 0.5, 0.75} <= {round(v, 12) for v in s}
    assert solution.cost["total"] == pytest.approx(by_default.cost["total"], rel=1e-6)


def test_flexbvp_check_refuses_a_homotopy_mixing_limits_and_other_fields(tmp_path):
    document = yaml.safe_load(example_text("paper-deflection-torque-limited"))
    document["solver"] = {
        "homotopy": [{"path": "limits.torque.0"}, {"path": "robot.payload.mass", "from": 0.1}]
    }
    path = tmp_path / "problem.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    env = {**os.environ, "PYTHONPATH": str(ROOT), "MPLBACKEND": "Agg"}
    run = subprocess.run(
        [sys.executable, "-m", "flexbvp", "check", str(path)],
        capture_output=True,
        text=True,
        cwd=tmp_path,
        env=env,
        check=False,
        timeout=600,
    )
    assert (run.returncode, run.stdout) == (2, "")
    lines = [line for line in run.stderr.splitlines() if line.startswith("error: ")]
    assert lines == [
        "error: solver.homotopy[1].path: a homotopy in the limits cannot be combined with one "
        "in other fields (limits.torque[0] is listed first)"
    ]
    assert "Traceback" not in run.stderr
