"""The direct method's limits (benchmarks/direct_casadi.py) and the reference values it wrote.

``tests/data/limits_reference.json`` holds optima under limits computed by
``benchmarks/bench_limits.py`` (CasADi + IPOPT, Hermite-Simpson, Richardson over two meshes), the
independent check the indirect solver's tests compare against. Here:

- the file is what the script writes: its layout, and its derived numbers (the Richardson cost,
  its error estimate, the torque bound as the stated fraction of the stated peak, the junction
  brackets within the finest mesh's step) recomputed from the raw ones it records;
- with CasADi (extra ``bench``): the direct method on a small mesh keeps the torque bound at every
  collocation point and is pushed onto it, costs more than without the bound, finds the
  reference's active arcs to within the small mesh's step, and its torques are flexbvp's
  ``Arm.torques`` of the same motion (an independent derivation of eq. 1 in CasADi).
"""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "limits_reference.json"
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_limits  # noqa: E402  (the benchmarks folder is not a package)

TORQUE_CASES = ("p1-torque-0.8", "p1-torque-0.6")
MIXED = {"torque", "acceleration"}  # limits on the control (given the state)
#: References that no test holds to the agreement below: the one test that uses each compares
#: within the reference's own error estimate (plus the barriers' share), or none does (a
#: measurement in docs/solver.md). Their meshes do not settle to a quarter of that agreement:
#: under 0.015 m of tip deflection the touches move by 2-3 ms between meshes, and the cost on
#: 3200 intervals lies above those on 1600 and 6400.
WITHIN_OWN_ESTIMATE = {
    "p1-tip-deflection-0.015": "tests/test_tip_deflection_tight.py",
    "p1-torque2-0.2125": None,
}


def relaxed(bound: float) -> float:
    """The bound as IPOPT holds it: it relaxes each bound by 1e-8 of max(1, |bound|)
    (``bound_relax_factor``) before it solves; twice that for round-off."""
    return abs(bound) + 2e-8 * max(1.0, abs(bound))


@pytest.fixture(scope="module")
def reference() -> dict:
    return json.loads(REFERENCE.read_text(encoding="utf-8"))


def test_reference_file_has_the_layout_bench_limits_writes(reference):
    assert reference["schema_version"] == bench_limits.SCHEMA_VERSION
    for name in TORQUE_CASES:
        assert name in reference["cases"]
    for name, case in reference["cases"].items():
        assert name in bench_limits.CASES
        assert {"example", "description", "limits", "meshes", "success", "command"} <= set(case)
        assert case["success"], name
        assert {
            "cost",
            "cost_error_estimate",
            "richardson",
            "limits_finest",
            "junction_step",
        } <= set(case)
        intervals = [mesh["intervals"] for mesh in case["meshes"]]
        assert intervals == sorted(intervals) and len(intervals) >= 2
        for limit in case["limits_finest"]:
            assert {"kind", "index", "bound", "max_violation", "arcs"} <= set(limit)


def test_reference_costs_are_the_richardson_extrapolation_of_the_meshes_recorded(reference):
    for name, case in reference["cases"].items():
        coarse, fine = case["meshes"][-2], case["meshes"][-1]
        assert case["richardson"]["meshes"] == [coarse["intervals"], fine["intervals"]]
        ratio = fine["intervals"] / coarse["intervals"]
        extrapolated = fine["cost"] + (fine["cost"] - coarse["cost"]) / (ratio**4 - 1)
        assert case["cost"] == pytest.approx(extrapolated, rel=1e-14), name
        change = max(abs(extrapolated - fine["cost"]), abs(fine["cost"] - coarse["cost"]))
        assert case["cost_error_estimate"] == pytest.approx(change)
        # the indirect solver is to agree with it to 1e-5 under torque limits, to 1e-4 under
        # state limits (issue's tolerances): the reference must be well finer
        if name in WITHIN_OWN_ESTIMATE:
            user = WITHIN_OWN_ESTIMATE[name]
            if user is not None:  # that test's allowance is the estimate
                text = (ROOT / user).read_text(encoding="utf-8")
                assert name in text and 'case["cost_error_estimate"]' in text, (name, user)
            continue
        kinds = {limit["kind"] for limit in case["limits_finest"]}
        agreement = 1e-5 if kinds <= MIXED else 1e-4
        assert case["cost_error_estimate"] < agreement / 4 * case["cost"], name


def test_reference_torque_bounds_are_the_stated_fractions_of_the_unconstrained_peak(reference):
    costs = {}
    for name in TORQUE_CASES:
        case = reference["cases"][name]
        origin = case["bound_from"]
        joint = origin["joint"] - 1
        peaks = origin["unconstrained_peak_torque"]
        assert joint == int(np.argmax(peaks))
        bound = case["limits"]["torque"][joint]
        assert bound == pytest.approx(origin["fraction"] * peaks[joint], rel=1e-15)
        assert [b is None for b in case["limits"]["torque"]] == [
            i != joint for i in range(len(peaks))
        ]
        (limit,) = case["limits_finest"]
        assert limit["bound"] == [-bound, bound]
        # the bound holds and binds on the finest mesh
        assert limit["max_violation"] <= relaxed(bound) - bound
        assert limit["max_abs_value"] == pytest.approx(bound, rel=1e-7)
        assert limit["arcs"], name
        costs[origin["fraction"]] = case["cost"]
        assert case["cost"] > origin["unconstrained_cost"]
    # a tighter bound costs more
    assert costs[0.6] > costs[0.8]


def test_reference_junctions_lie_in_brackets_no_wider_than_the_finest_step(reference):
    for name, case in reference["cases"].items():
        step = case["junction_step"]
        for limit in case["limits_finest"]:
            for arc in limit["arcs"]:
                assert arc["start"] <= arc["end"], name
                for key in ("start", "end"):
                    lo, hi = arc[f"{key}_bracket"]
                    assert lo <= arc[key] <= hi
                    assert hi - lo <= step


# ----------------------------------------------------------------------------- with CasADi

SMALL_MESH = 100


@pytest.fixture(scope="module")
def casadi():
    return pytest.importorskip("casadi")


def _direct(ca, problem, intervals=SMALL_MESH):
    from direct_casadi import ChainArm, DirectProblem

    arm = ChainArm(ca, problem)
    direct = DirectProblem(ca, arm, problem, intervals)
    return arm, direct, direct.solve()


def test_direct_torque_bound_holds_at_every_point_binds_and_costs_more(casadi, reference):
    from flexbvp import load_example
    from flexbvp.config.schema import Limits

    case = reference["cases"]["p1-torque-0.6"]
    bound = case["bound_from"]["fraction"] * max(case["bound_from"]["unconstrained_peak_torque"])
    problem = load_example("paper-deflection")
    _, _, free = _direct(casadi, problem)
    limited = dataclasses.replace(problem, limits=Limits(torque=(bound, None)))
    _, direct, bounded = _direct(casadi, limited)
    assert free["success"] and bounded["success"]
    # without the bound the direct optimum exceeds it (so the bound is a real constraint)
    assert np.max(np.abs(free["torque"][0])) > bound / 0.6 * 0.99
    tau = bounded["torque"][0]
    assert tau.size == 2 * SMALL_MESH + 1  # every node and midpoint
    assert np.max(np.abs(tau)) <= relaxed(bound)
    assert np.max(np.abs(tau)) == pytest.approx(bound, rel=1e-7)
    assert bounded["cost"] > free["cost"]
    # the small mesh finds the reference's arcs, each junction within its own step
    limits = bench_limits.limit_report(
        bounded, direct.path_names, direct.path_lower, direct.path_upper
    )
    coarse_step = bench_limits.largest_step(direct.mesh)
    (reference_limit,) = case["limits_finest"]
    assert len(limits[0]["arcs"]) == len(reference_limit["arcs"])
    for mine, theirs in zip(limits[0]["arcs"], reference_limit["arcs"], strict=True):
        assert abs(mine["start"] - theirs["start"]) < coarse_step
        assert abs(mine["end"] - theirs["end"]) < coarse_step


def test_direct_torques_are_flexbvps_arm_torques_of_the_same_motion(casadi):
    from direct_casadi import ChainArm

    from flexbvp import build, load_example

    problem = load_example("paper-deflection")
    check = ChainArm(casadi, problem).check_against_flexbvp(build(problem), points=50)
    assert check["torque"] < 1e-10


def test_direct_tip_deflection_bound_holds(casadi):
    from flexbvp import build, load_example
    from flexbvp.config.schema import Limits

    bound = 0.04  # m; problem 1's optimum reaches 0.0538 m on link 2
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(tip_deflection=(bound,))
    )
    _, _, result = _direct(casadi, problem, intervals=60)
    assert result["success"]
    deflection = result["limited"][0]  # at every node and midpoint, in time order
    assert np.max(np.abs(deflection)) <= relaxed(bound)
    assert np.max(np.abs(deflection)) == pytest.approx(bound, rel=1e-6)
    # the limited quantity is the tip deflection by flexbvp's own rows, at the nodes
    rows = build(problem).arm.tip_deflection_rows()
    np.testing.assert_allclose(deflection[::2], (rows @ result["phi"])[0], rtol=0, atol=1e-14)
