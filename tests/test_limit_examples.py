"""The examples with limits: what they state, and their optima against an independent method.

Oracle: ``tests/data/limits_reference.json``, written by ``benchmarks/bench_limits.py``: the
same problems solved by a direct method (CasADi + IPOPT, Hermite-Simpson on a graded mesh, each
limit imposed at every node and midpoint), the cost Richardson-extrapolated over its two finest
meshes. Each reference case records the command and date that produced it. The tolerances are
issue 23's: the cost to 1e-5 relative under a torque limit, to 1e-4 under a joint range.
"""

from __future__ import annotations

import json
import math
import os
from pathlib import Path

import numpy as np
import pytest

from flexbvp.examples import load_example

REFERENCE = json.loads(
    (Path(__file__).parent / "data" / "limits_reference.json").read_text(encoding="utf-8")
)["cases"]

#: example -> (its reference case, the relative tolerance on the cost)
CASES = {
    "paper-deflection-torque-limited": ("p1-torque-0.8", 1e-5),
    "three-link-joint-limits": ("three-link-elbow", 1e-4),
}


@pytest.mark.parametrize("name", list(CASES))
def test_the_example_is_the_reference_case(name):
    """The example is the reference's problem: its base example with the same limits."""
    reference = REFERENCE[CASES[name][0]]
    problem = load_example(name)
    base = load_example(reference["example"])
    for field in ("robot", "task", "initial", "final", "objective", "solver"):
        assert getattr(problem, field) == getattr(base, field), field
    limits = problem.limits
    for kind, items in reference["limits"].items():
        written = getattr(limits, kind)
        if items is None:
            assert written is None, kind
        else:
            assert written is not None, kind
            assert json.loads(json.dumps(written)) == items, kind


def test_the_torque_bound_is_08_of_the_unconstrained_peak_on_the_joint_of_larger_peak():
    bound_from = REFERENCE["p1-torque-0.8"]["bound_from"]
    peaks = bound_from["unconstrained_peak_torque"]
    joint = max(range(len(peaks)), key=lambda j: peaks[j])
    assert joint + 1 == bound_from["joint"] == 1
    torque = load_example("paper-deflection-torque-limited").limits.torque
    assert torque[1] is None
    assert math.isclose(torque[0], 0.8 * peaks[joint], rel_tol=1e-15)


#: the three-link solve took 48 min (4.7 GB) on two shared cores: run it with FLEXBVP_LONG_TESTS=1
LONG = pytest.mark.skipif(
    os.environ.get("FLEXBVP_LONG_TESTS") != "1",
    reason="a solve of about 48 min on two shared cores; FLEXBVP_LONG_TESTS=1 runs it",
)


@pytest.mark.slow
@pytest.mark.parametrize(
    "name",
    [
        "paper-deflection-torque-limited",
        pytest.param("three-link-joint-limits", marks=LONG),
    ],
)
def test_the_example_solves_by_default_to_the_direct_methods_optimum(name, tmp_path):
    from cli_helpers import run

    case, rtol = CASES[name]
    reference = REFERENCE[case]
    out = tmp_path / "out"
    code, _, err = run(["solve", _example_file(tmp_path, name), "-o", str(out), "--no-plots"])
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"]
    cost = summary["cost"]["total"]
    assert abs(cost - reference["cost"]) <= rtol * reference["cost"], (cost, reference["cost"])
    # the reference's own uncertainty is far inside the tolerance, so the test can tell
    assert reference["cost_error_estimate"] < 0.01 * rtol * reference["cost"]

    # each limit active where the direct method's is (an arc, or a touch at tf), its junctions
    # where the value reaches its bound within the finest direct mesh's step of the direct
    # method's (issue 23; the reference's junctions: its finest mesh, bench_limits.py)
    items = {(item["kind"], item["item"]): item for item in summary["limits"]["items"]}
    for direct in reference["limits_finest"]:
        active = items[(direct["kind"], direct["index"] + 1)]["active"]
        assert len(active) == len(direct["arcs"]), (direct["kind"], active)
        for interval, arc in zip(active, direct["arcs"], strict=True):
            assert abs(interval["start_at_bound"] - arc["start"]) <= reference["junction_step"]
            assert abs(interval["end_at_bound"] - arc["end"]) <= reference["junction_step"]

    # every limit holds on the written trajectory: a torque to round-off, a joint range to 1e-4
    # of the bound's size (issue 23)
    limits = load_example(name).limits
    columns = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    for joint, bound in enumerate(limits.torque or ()):
        if bound is not None:
            peak = np.abs(columns[f"tau_{joint + 1}"]).max()
            assert peak <= bound * (1 + 1e-9), (joint, peak, bound)
            assert summary["metrics"]["max_abs_torque"][joint] <= bound * (1 + 1e-9)
    for joint, item in enumerate(limits.joint_angle or ()):
        if item is None:
            continue
        low, high = (-item, item) if isinstance(item, float) else item
        theta = columns[f"theta_{joint + 1}"]
        if high is not None:
            assert theta.max() <= high + 1e-4 * abs(high), (joint, theta.max(), high)
        if low is not None:
            assert theta.min() >= low - 1e-4 * abs(low), (joint, theta.min(), low)


def _example_file(folder: Path, name: str) -> str:
    from cli_helpers import example_file

    return str(example_file(folder, name))
