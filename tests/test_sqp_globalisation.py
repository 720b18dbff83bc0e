"""The SQP's line search (flexbvp.direct.sqp, module docstring).

The reference: problem 1's transcription, whose rest start has a long damped phase (steps of
1/32 to 1/4 of the Gauss-Newton step).
"""

from __future__ import annotations

import pytest

from flexbvp import load_example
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


def test_a_damped_phase_costs_few_trial_points_per_iteration(rest_nlp):
    # backtracking from the full step by halvings needs log2(1/alpha) + 2 constraint
    # evaluations per damped iteration (7 at alpha = 1/32, 6.4 per iteration on average over
    # this start); from twice the last accepted length, one Jacobian evaluation, the full step,
    # its correction and one or two damped trials
    nlp, z0 = rest_nlp
    result = _solve(nlp, z0)
    assert result.success
    assert result.evaluations <= 5 * result.iterations
