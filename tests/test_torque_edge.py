"""Where the joint-1 torque bound of problem 1 stops being feasible: at zero, and the cost there.

The reference is independent of the planner's search (``benchmarks/unactuated_motion.py``): the
reduced dynamics integrated with the redundant acceleration that makes ``tau_1`` vanish, no
costate and no optimisation. That motion reaches ``tf``, so it keeps ``|tau_1| <= B`` for every
``B >= 0``: no positive bound is too tight, and no bounded optimum may cost more than it does.
As the bound shrinks, the feasible motions shrink to that one, and the optimum's cost must rise
to its cost, to first order in ``B`` (the bound's multiplier stays finite).
"""

from __future__ import annotations

import dataclasses
import sys
from pathlib import Path

import numpy as np
import pytest

from flexbvp import build, load_example, solve
from flexbvp.config.schema import Limits

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from unactuated_motion import unactuated_motion  # noqa: E402


@pytest.fixture(scope="module")
def unactuated():
    return unactuated_motion(build(load_example("paper-deflection")), joint=0)


def test_the_motion_with_joint_1_unactuated_follows_the_path_to_tf(unactuated):
    assert unactuated.exists
    assert unactuated.cost_change <= 1e-9 * unactuated.cost
    planning = build(load_example("paper-deflection"))
    q, qd = planning.ocp.split(unactuated.x)
    tip = planning.arm.kinematics(q, qd)["tip_rigid"]
    # the paper's task, eq. (24): the rigid tip on x = 2 cos t
    assert np.max(np.abs(tip[0] - 2.0 * np.cos(unactuated.t))) <= 1e-8


def _bounded(bound: float):
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(bound, None))
    )
    solution = solve(problem)
    assert solution.success, solution.message
    assert np.max(np.abs(solution.evaluate(solution.mesh)["tau"][0])) <= bound * (1 + 1e-9)
    return solution.cost["total"]


def test_the_bounded_optimum_rises_to_the_unactuated_cost_as_the_bound_goes_to_zero(unactuated):
    gaps = {bound: unactuated.cost - _bounded(bound) for bound in (0.02, 0.01)}
    # feasible for every bound, the unactuated motion costs at least the optimum
    assert all(gap > 0 for gap in gaps.values()), gaps
    # and the optimum's cost approaches it to first order: half the bound, half the gap
    assert gaps[0.02] / gaps[0.01] == pytest.approx(2.0, rel=0.05), gaps
