"""``task.tip_point: elastic``: the true, deflected tip on the path, against the rigid tip's.

Oracle: the arm's own kinematics (rigid tip h(theta), elastic tip h(theta, Phi)) sampled along
each solution, and the prescribed path X(t) = 2 cos t.
"""

from __future__ import annotations

import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp import load_example, parse_problem, solve


def _solved(tip_point: str):
    document = load_example("elastic-tip").to_dict()
    document["task"]["tip_point"] = tip_point
    return solve(parse_problem(document))


@pytest.fixture(scope="module")
def both():
    return {point: _solved(point) for point in ("elastic", "rigid")}


def test_the_elastic_tip_follows_the_path(both):
    solution = both["elastic"]
    assert solution.success
    s = solution.samples
    X = 2.0 * np.cos(s["t"])
    assert np.max(np.abs(s["tip_elastic"][0] - X)) <= 1e-6
    assert solution.metrics["tracked_tip"] == "elastic"
    assert solution.metrics["max_tracking_error"] <= 1e-6
    # the rigid kinematics is then off the path by the deflection's x component
    miss = s["tip_rigid"][0] - X
    assert_allclose(miss, s["tip_rigid"][0] - s["tip_elastic"][0], atol=1e-6)
    assert np.max(np.abs(miss)) > 1e-2


def test_the_rigid_tip_on_the_path_leaves_the_true_tip_off_it_by_the_deflection(both):
    solution = both["rigid"]
    assert solution.success
    s = solution.samples
    X = 2.0 * np.cos(s["t"])
    assert np.max(np.abs(s["tip_rigid"][0] - X)) <= 1e-6
    assert solution.metrics["tracked_tip"] == "rigid"
    true_miss = s["tip_elastic"][0] - X
    assert_allclose(true_miss, s["tip_elastic"][0] - s["tip_rigid"][0], atol=1e-6)
    assert np.max(np.abs(true_miss)) > 1e-2
