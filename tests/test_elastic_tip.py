"""``task.tip_point: elastic``: the true, deflected tip on the path, against the rigid tip's.

Oracle: the arm's own kinematics (rigid tip h(theta), elastic tip h(theta, Phi)) sampled along
each solution, and the prescribed path X(t) = 2 cos t.
"""

from __future__ import annotations

import json

import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp import load_example, parse_problem, solve

OTHER = {"elastic": "rigid", "rigid": "elastic"}


@pytest.fixture(scope="module", params=["elastic", "rigid"])
def solved(request):
    document = load_example("elastic-tip").to_dict()
    document["task"]["tip_point"] = request.param
    return request.param, solve(parse_problem(document))


def test_the_tracked_tip_follows_the_path_and_the_other_misses_it_by_the_deflection(solved):
    tracked, solution = solved
    assert solution.success
    s = solution.samples
    X = 2.0 * np.cos(s["t"])
    assert np.max(np.abs(s[f"tip_{tracked}"][0] - X)) <= 1e-6
    assert solution.metrics["tracked_tip"] == tracked
    assert solution.metrics["max_tracking_error"] <= 1e-6
    # the other tip is off the path by the deflection's x component: centimetres here
    other = s[f"tip_{OTHER[tracked]}"][0]
    assert_allclose(other - X, other - s[f"tip_{tracked}"][0], atol=1e-6)
    assert np.max(np.abs(other - X)) > 1e-2


def test_the_raised_R_ladder_runs_in_two_decades_below_the_continuation_start():
    from flexbvp.search.raised import raised_scalings

    # R scalings 100, 10^4, ... strictly below the start: at the paper's R = 1e-6 with the
    # continuation starting at R = 1 (scaling 1e6), R = 1e-4 and 1e-2
    assert_allclose(raised_scalings(1e6), [1e2, 1e4])
    assert raised_scalings(100.0) == []
    assert raised_scalings(1.0) == []


@pytest.mark.slow
def test_the_elastic_tip_at_the_papers_R_converges_by_default(tmp_path):
    """At R = 1e-6 the coasting motion of the elastic tip is unstable (non-minimum-phase zero
    dynamics) and the direct starts do not refine at that R: the optimum is reached from a
    direct start at a raised R (flexbvp.search.raised). Oracle: the path X(t) = 2 cos t for the
    deflected tip, and the exit code of ``flexbvp solve``."""
    from cli_helpers import example_file, run

    problem = example_file(tmp_path, "elastic-tip", replace=[("R: 1.0e-4", "R: 1.0e-6")])
    out = tmp_path / "out"
    code, _, err = run(["solve", str(problem), "-o", str(out), "--no-plots", "--quiet"])
    assert code == 0, err
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"]
    assert summary["metrics"]["tracked_tip"] == "elastic"
    assert summary["metrics"]["max_tracking_error"] < 1e-6
    chosen = [e for e in summary["extremals"] if e["chosen"]]
    assert chosen and "continued in R" in chosen[0]["how"]
