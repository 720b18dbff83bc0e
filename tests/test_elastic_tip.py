"""``task.tip_point: elastic``: the true, deflected tip on the path, against the rigid tip's.

Oracle: the arm's own kinematics (rigid tip h(theta), elastic tip h(theta, Phi)) sampled along
each solution, and the prescribed path X(t) = 2 cos t.
"""

from __future__ import annotations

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
