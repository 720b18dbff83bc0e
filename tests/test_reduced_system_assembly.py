"""The reduced system ``E qdd + e = [Xdd; 0]`` assembled in double and in long double.

The right-hand side of every solve takes ``E`` and ``e - [Xdd; 0]`` from the generated
``constraint`` in double (``OptimalControlProblem._system_and_jets``); a torque limit's affine
form takes them from the generated long-double terms (``extended_dynamics``,
``extended_kinematics_<tip>``: ``LimitedProblem._extended_system``), the task's terms joined by
the same ``flexbvp.ocp.problem.reduced_system``. The two are different printings of one
symbolic derivation (``flexbvp.ocp.conditions``), so, rounded to double, the long-double system
is the double one to the double code's own round-off: a few ulps of the system's size. A system
that diverged (a row, a column, a sign, the tip point, the path's term or a point's time taken
from another point) is off by a row's own size, which is never below a thousandth of the
system's here. The reference is the double assembly itself: the property tested is that the two
agree, on random states of the paper's problem 1 (the rigid tip's x), of its elastic tip, of a
four-link arm's two-dimensional task and of a tip path in the path parameter s (the
minimum-time example).
"""

from __future__ import annotations

import dataclasses
import functools

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from flexbvp import load_example
from flexbvp.config.schema import Limits
from flexbvp.planner import build

DOUBLE_EPS = float(np.finfo(float).eps)
pytestmark = pytest.mark.skipif(
    float(np.finfo(np.longdouble).eps) > 1e-3 * DOUBLE_EPS,
    reason="numpy.longdouble is no wider than a double here",
)
#: Measured on 400 batches of the test's states: at most 2.2 ulps (E) and 9.0 ulps (the
#: offset, problem 1's task row) of the array's largest entry.
ULPS = 16
#: The least a row's size may be, in parts of the array's (measured: 2.6e-3): a row off by its
#: own size then fails the test by a factor of 1e10 or more.
SMALLEST_ROW = 1e-4
POINTS = 20

#: The problems, each with a torque limit (which makes it carry the long-double terms).
PROBLEMS = {
    "paper-deflection": Limits(torque=(None, 0.25)),
    "elastic-tip": Limits(torque=(None, 0.25)),
    "four-link": Limits(torque=(None, None, 0.05, 0.05)),
    "minimum-time": None,  # its own torque limits; a tip path in s
}


@functools.cache
def _problem(example: str):
    problem = load_example(example)
    if PROBLEMS[example] is not None:
        problem = dataclasses.replace(problem, limits=PROBLEMS[example])
    return build(problem).ocp


def _random_states(ocp, rng, m):
    """Joint angles over the arm's whole range (the assembly solves nothing: any state will
    do), elastic coordinates within the linear model's (a few hundredths), velocities of
    several rad/s, and on a path in s anywhere along it at any speed."""
    lay = ocp.layout
    x = np.empty((lay.N, m))
    x[lay.position_index] = rng.uniform(-3.0, 3.0, (lay.nq, m))
    x[lay.state_blocks["phi"]] = rng.uniform(-0.05, 0.05, (lay.r, m))
    x[lay.velocity_index] = rng.uniform(-5.0, 5.0, (lay.nq, m))
    if lay.timing:
        x[lay.path_index] = rng.uniform(0.0, 1.0, m)
    return x


def _assert_rows_agree(long_double, double):
    """``long_double`` rounded to double is ``double`` to ``ULPS`` of the array's largest
    entry (arrays (m, K, ...): the rows on axis 1), and no row is too small for a row's
    divergence to show."""
    assert long_double.dtype == np.longdouble and double.dtype == float
    assert long_double.shape == double.shape
    size = np.max(np.abs(double))
    other = tuple(a for a in range(double.ndim) if a != 1)
    assert np.all(np.max(np.abs(double), axis=other) >= SMALLEST_ROW * size)
    error = np.max(np.abs(long_double.astype(float) - double))
    assert error <= ULPS * DOUBLE_EPS * size, f"{error / (DOUBLE_EPS * size):.1f} ulps"


@pytest.mark.parametrize("example", list(PROBLEMS))
@settings(max_examples=20, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), one_time=st.booleans(), subset=st.booleans())
def test_the_long_double_system_is_the_double_one_to_its_round_off(example, seed, one_time, subset):
    ocp = _problem(example)
    lay = ocp.layout
    rng = np.random.default_rng(seed)
    x = _random_states(ocp, rng, POINTS)
    # one time for all the states (a broadcast X''(t)), or a time per state
    t = rng.uniform(0.0, ocp.t_final, 1 if one_time else POINTS)
    E, _, _, offset, jets = ocp._system_and_jets(t, x)
    # the long-double system at some of the points only (as the law asks for where a
    # torque's gap is small): each point keeps its own time and path jets
    points = np.sort(rng.choice(POINTS, POINTS // 2, replace=False)) if subset else None
    points = np.arange(POINTS) if points is None else points
    _, _, E_long, offset_long = ocp._extended_system(t, x, jets, points)
    assert E_long.shape == (points.size, lay.constraints, lay.nq)
    _assert_rows_agree(E_long, E[points])
    _assert_rows_agree(offset_long, offset[points])
