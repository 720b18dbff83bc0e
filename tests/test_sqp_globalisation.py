"""The SQP's line search (flexbvp.direct.sqp, module docstring).

The reference: problem 1's transcription, whose rest start has a long damped phase (steps of
1/32 to 1/4 of the Gauss-Newton step).
"""

from __future__ import annotations

import numpy as np
import pytest

from flexbvp import load_example, parse_problem
from flexbvp.direct import start_point, uniform_mesh
from flexbvp.direct.sqp import sqp
from flexbvp.direct.transcription import Transcription
from flexbvp.planner import build


@pytest.fixture(scope="module")
def rest_nlp():
    """Problem 1's transcription on 60 intervals and its rest start."""
    planning = build(load_example("paper-deflection"))
    mesh = uniform_mesh(planning.ocp.t_final, 60)
    nlp = Transcription(planning.ocp, mesh, 1.0)
    x, u = start_point(planning, mesh, "rest")
    return nlp, nlp.pack(x, u)


def _solve(nlp, z0, **options):
    return sqp(
        nlp.hessian,
        nlp.constraints,
        nlp.constraint_values,
        z0,
        scale=nlp.variable_scale,
        curvature=nlp.curvature,
        kkt_order=nlp.kkt_order(),
        **options,
    )


def test_backtracking_from_the_last_length_takes_the_steps_of_halvings_from_one(rest_nlp):
    # the module docstring's claim: where the accepted lengths form an interval (as along this
    # start's damped phase) both find the largest accepted power of 1/2; halvings from 1 cost
    # log2(1/alpha) + 2 evaluations per damped iteration (7 at alpha = 1/32)
    nlp, z0 = rest_nlp
    predicted = _solve(nlp, z0)
    halvings = _solve(nlp, z0, backtrack_from_last=False)
    assert predicted.success and halvings.success
    assert predicted.iterations == halvings.iterations
    np.testing.assert_array_equal(predicted.z, halvings.z)
    assert predicted.evaluations < 0.8 * halvings.evaluations


def test_an_accepted_length_that_grows_more_than_twofold_is_taken_in_full():
    # the rest-to-rest example at R = 1e-6 from rest: its accepted length jumps by more than
    # two in one iteration; backtracking from twice the last length without the doublings
    # took shorter steps there and did not converge in 200 iterations
    document = load_example("rest-to-rest").to_dict()
    document["objective"]["R"] = 1e-6
    planning = build(parse_problem(document, source="rest-to-rest at R = 1e-6"))
    mesh = uniform_mesh(planning.ocp.t_final, 100)
    nlp = Transcription(planning.ocp, mesh, 1.0)
    x, u = start_point(planning, mesh, "rest")
    predicted = _solve(nlp, nlp.pack(x, u))
    halvings = _solve(nlp, nlp.pack(x, u), backtrack_from_last=False)
    assert predicted.success and halvings.success
    assert predicted.iterations == halvings.iterations
    np.testing.assert_array_equal(predicted.z, halvings.z)
