"""Multiple shooting reproduces collocation's optimum on both paper problems.

Two independent discretisations of the same boundary problem (piecewise-cubic collocation with
mesh refinement; arcs integrated by an adaptive Runge-Kutta method with exact sensitivities),
each started from the planner's own first guess and continuation, exactly as a user's
``solve(problem, method=...)``, must find the same optimum.

Tolerances. Both solves run at the problem's ``solver.tol = 1e-6``: collocation holds the
relative residual of the differential equations to ``tol``; shooting holds the scaled continuity
defects and boundary residuals to ``tol``, with the arcs integrated at ``rtol = tol / (100
sqrt(K))``. Each trajectory is then within a small multiple of ``tol`` of the exact optimum, so
they agree to ``10 tol`` relative to each component's size (measured: 2e-8 and 5e-8). The cost
is stationary at the optimum, so a trajectory error of order ``tol`` changes it only to second
order: ``1e-7`` relative is a bound with a wide margin (measured: 3e-12 and 4e-10) that still
catches a different local optimum or a lost boundary condition.
"""

import dataclasses

import numpy as np
import pytest
from numpy.testing import assert_allclose

from flexbvp import build, solve
from flexbvp.examples import load_example

COST_RTOL = 1e-7


@pytest.mark.slow
@pytest.mark.parametrize("name", ["paper-joint-velocity", "paper-deflection"])
def test_shooting_reproduces_collocation(name):
    problem = load_example(name)
    tol = problem.solver.tol
    assert tol == 1e-6
    by_collocation = solve(problem, method="collocation", planning=build(problem))
    assert by_collocation.success, by_collocation.message
    assert by_collocation.stats.method == "collocation"
    # its own Planning: a solve records its continuation state on the one it is given
    by_shooting = solve(problem, method="shooting", planning=build(problem))
    assert by_shooting.success, by_shooting.message
    assert by_shooting.stats.method == "shooting"
    assert not by_shooting.stats.fallback
    assert_allclose(by_shooting.cost["total"], by_collocation.cost["total"], rtol=COST_RTOL)
    t = np.linspace(0.0, problem.task.t_final, 2001)
    states = by_collocation.ocp.layout.N
    a = by_collocation.y(t)[:states]
    b = by_shooting.y(t)[:states]
    # max norm, each component relative to its own size (Phi ~ 1e-2 m, theta ~ 1 rad)
    size = np.maximum(np.max(np.abs(a), axis=1, keepdims=True), 1e-12)
    assert np.max(np.abs(a - b) / size) <= 10 * tol


def test_a_guess_of_the_wrong_shape_is_refused():
    from flexbvp.exceptions import ConfigError

    problem = load_example("paper-joint-velocity")
    with pytest.raises(
        ConfigError, match=r"guess: expected t of shape \(m,\) and y of shape \(16, m\)"
    ):
        solve(problem, guess=(np.linspace(0, 2, 5), np.zeros((3, 5))))


@pytest.mark.slow
def test_auto_falls_back_to_shooting_and_says_so():
    # R = 1e-2: shooting needs a handful of arcs; a node budget of 60 is far too small for
    # collocation (about 900 nodes at tol 1e-6) but not for 60 arcs
    problem = load_example("paper-deflection")
    problem = dataclasses.replace(
        problem,
        objective=dataclasses.replace(problem.objective, R=((1e-2,),)),
        solver=dataclasses.replace(problem.solver, method="auto", max_nodes=60),
    )
    messages = []
    solution = solve(problem, progress=messages.append)
    assert solution.success, solution.message
    assert solution.stats.method == "shooting"
    assert solution.summary()["method"] == "shooting"
    assert "retried by multiple shooting" in solution.stats.fallback
    assert any("retried by multiple shooting" in m for m in messages)
