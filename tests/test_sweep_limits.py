"""A sweep of a limit's value, each point started from its neighbour's limited plan
(flexbvp.sweep.point, flexbvp.search.limited.solve_limits_from_plan): problem 1 under a torque
bound on joint 1 at 0.8 and 0.6 of the unconstrained optimum's peak ends on the optima of the
independent direct method (tests/data/limits_reference.json, benchmarks/bench_limits.py).
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flexbvp.sweep import parse_sweep, run_sweep

REFERENCE = Path(__file__).parent / "data" / "limits_reference.json"


def test_a_torque_bound_sweep_from_neighbours_reaches_the_direct_methods_optima(tmp_path):
    cases = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]
    at_08, at_06 = (cases[f"p1-torque-{f}"] for f in ("0.8", "0.6"))
    bounds = [at_08["limits"]["torque"][0], 49.0, at_06["limits"]["torque"][0], 80.0]
    document = {
        "base": "paper-deflection-torque-limited",
        "vary": {"limits.torque[0]": bounds},
        "mode": "zip",
    }
    sweep = parse_sweep(document, tmp_path, "torque.yaml")
    done = run_sweep(sweep, tmp_path / "out", workers=1, plots=False)
    assert done.complete and done.converged == 4, [r["message"] for r in done.rows]
    starts = [r["start"] for r in done.rows]
    # one worker: one root, every other point from a neighbour
    assert starts.count("cold") == 1 and starts.count("neighbour") == 3, starts
    costs = [r["cost.total"] for r in done.rows]
    assert costs[0] == pytest.approx(at_08["cost"], rel=1e-5)
    assert costs[2] == pytest.approx(at_06["cost"], rel=1e-5)
    # the cost rises as the bound tightens; at 80 N m the bound is slack: the optimum without
    # limits (its peak 70.16 N m by the direct method), with no smoothing
    assert costs[3] < costs[0] < costs[1] < costs[2]
    assert costs[3] == pytest.approx(at_08["bound_from"]["unconstrained_cost"], rel=1e-5)
    for row, bound in zip(done.rows, bounds, strict=True):
        summary = json.loads(
            (tmp_path / "out" / "points" / row["point"] / "summary.json").read_text("utf-8")
        )
        peak = summary["metrics"]["max_abs_torque"][0]
        assert peak <= bound * (1 + 1e-12)
        assert (summary["limits"]["smoothing"] is None) == (bound == 80.0)
        if bound != 80.0:
            assert np.isclose(summary["limits"]["smoothing"]["reached"], 1e-7)
