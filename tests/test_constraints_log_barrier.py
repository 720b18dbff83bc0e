"""The logarithmic barrier of a limit from its gaps (flexbvp.solvers.constraints.log_barrier),
the one formula behind the scalar law, the vector law and the arm's running cost.

Reference: the barrier b(s) = -ln((s - lower) / w) - ln((upper - s) / w) itself, written out
here, and its first two derivatives in s by mpmath's numerical differentiation in 30 digits.
"""

from __future__ import annotations

import mpmath
import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp.solvers.constraints import log_barrier, log_barrier_derivatives


@pytest.mark.parametrize(
    ("lower", "upper", "s", "size"),
    [(-1.0, 2.0, 0.3, 1.5), (-1.0, 2.0, 1.999999, 1.5), (0.0, 80.0, 1e-9, 40.0), (-5, 5, -4.5, 5)],
)
def test_value_and_derivatives_are_the_barriers(lower, upper, s, size):
    mpmath.mp.dps = 30

    def barrier(x):
        return -mpmath.log((x - lower) / size) - mpmath.log((upper - x) / size)

    value, slope, curvature = log_barrier(s - lower, upper - s, size)
    x = mpmath.mpf(s)
    assert_allclose(value, float(barrier(x)), rtol=1e-12, atol=1e-15)
    assert_allclose(slope, float(mpmath.diff(barrier, x)), rtol=1e-9)
    assert_allclose(curvature, float(mpmath.diff(barrier, x, 2)), rtol=1e-9)


def test_an_open_side_adds_nothing_and_nan_stays_nan():
    gap_lower = np.array([np.inf, 0.5, np.inf, np.nan])
    gap_upper = np.array([0.25, np.inf, np.inf, 0.5])
    value, slope, curvature = log_barrier(gap_lower, gap_upper, 2.0)
    assert_allclose(value[:3], [-np.log(0.125), -np.log(0.25), 0.0], rtol=1e-15)
    assert_allclose(slope[:3], [4.0, -2.0, 0.0], rtol=1e-15)
    assert_allclose(curvature[:3], [16.0, 4.0, 0.0], rtol=1e-15)
    assert np.isnan(value[3]) and np.isnan(slope[3]) and np.isnan(curvature[3])


def test_the_derivatives_alone_are_those_of_the_barrier():
    rng = np.random.default_rng(7)
    gap_lower, gap_upper = rng.uniform(1e-8, 3.0, (2, 40))
    _, slope, curvature = log_barrier(gap_lower, gap_upper, 1.0)
    alone = log_barrier_derivatives(gap_lower, gap_upper)
    assert np.array_equal(alone[0], slope) and np.array_equal(alone[1], curvature)
