"""The last chance of a continuation step (flexbvp.solvers.continuation_driver): capped at a
multiple of the nodes the continuation's accepted solutions needed, never below the step's own
budget, never above ``max_nodes`` (docs/solver.md, "The continuation in detail", "Node budget").

The problem is Bratu's, ``y'' + lam * exp(y) = 0`` on ``[0, 1]``, ``y(0) = y(1) = 0``: it has
solutions for ``lam`` up to the fold ``LAMBDA_FOLD`` and none beyond (its classical closed form
``y = -2 log(cosh((x - 1/2) theta / 2) / cosh(theta / 4))`` with ``lam = theta^2 /
(2 cosh(theta / 4)^2)``, whose largest ``lam`` over ``theta`` is the fold, ``lam = 3.51383``,
where ``tanh(theta / 4) = 4 / theta``). A
continuation from ``lam = 0.5`` towards 5 therefore stalls just below the fold, and the step that
would stall it is a last chance whose Newton iterates, with no solution to converge to, make the
method refine the mesh: with all of ``max_nodes`` it grew 12 accepted nodes to 57 931 (2.7 s),
capped at 10 000 it stops at 5141 (0.26 s).
"""

import math

import numpy as np
from scipy.optimize import brentq

from flexbvp.solvers import BVP
from flexbvp.solvers.continuation import NODE_BUDGET_FLOOR, ContinuationSettings, continuation
from flexbvp.solvers.continuation_driver import (
    LAST_CHANCE_MIN_NODES,
    LAST_CHANCE_NODES_PER_ACCEPTED_NODE,
)

MAX_NODES = 100_000


def _lambda_of(theta):
    """Bratu's parameter of the closed-form solution with shape parameter ``theta``."""
    return theta**2 / (2 * math.cosh(theta / 4) ** 2)


# d lam / d theta = 0: tanh(theta / 4) = 4 / theta
LAMBDA_FOLD = _lambda_of(brentq(lambda th: math.tanh(th / 4) - 4 / th, 1.0, 10.0))


def bratu(lam):
    return BVP(
        fun=lambda t, y: np.vstack([y[1], -lam * np.exp(y[0])]),
        bc=lambda ya, yb: np.array([ya[0], yb[0]]),
        fun_jac=lambda t, y: np.array(
            [[np.zeros_like(t), np.ones_like(t)], [-lam * np.exp(y[0]), np.zeros_like(t)]]
        ),
        bc_jac=lambda ya, yb: (
            np.array([[1.0, 0.0], [0.0, 0.0]]),
            np.array([[0.0, 0.0], [1.0, 0.0]]),
        ),
        a=0.0,
        b=1.0,
        n=2,
    )


def _past_the_fold(max_nodes=MAX_NODES):
    t = np.linspace(0.0, 1.0, 11)
    lines = []
    result = continuation(
        bratu,
        0.5,
        5.0,
        t,
        np.zeros((2, t.size)),
        ContinuationSettings(tol=1e-6, max_nodes=max_nodes),
        events=lambda step: lines.append(step.text),
    )
    return result, lines


def test_the_closed_form_solves_bratu_up_to_the_fold():
    # y'' + lam exp(y) = 0 by substitution, at the fold's theta
    theta = brentq(lambda th: math.tanh(th / 4) - 4 / th, 1.0, 10.0)
    x = np.linspace(0.0, 1.0, 201)
    y = -2 * np.log(np.cosh((x - 0.5) * theta / 2) / math.cosh(theta / 4))
    y_xx = -(theta**2) / 2 / np.cosh((x - 0.5) * theta / 2) ** 2
    assert np.max(np.abs(y_xx + LAMBDA_FOLD * np.exp(y))) < 1e-12
    assert abs(y[0]) < 1e-15 and abs(y[-1]) < 1e-15
    assert abs(LAMBDA_FOLD - 3.513830719) < 1e-8


def test_a_last_chance_past_a_fold_is_capped_by_the_accepted_nodes():
    result, lines = _past_the_fold()
    assert not result.success
    assert "continuation stalled at" in result.message
    # the last accepted value is below the fold, the failed step beyond it
    assert result.parameter < LAMBDA_FOLD < result.steps[-1].p
    accepted = max(s.nodes for s in result.steps if s.success)
    cap = max(LAST_CHANCE_MIN_NODES, LAST_CHANCE_NODES_PER_ACCEPTED_NODE * accepted)
    assert NODE_BUDGET_FLOOR < cap < MAX_NODES
    # every solve after the start kept within the cap: the last chance's
    assert all(s.max_nodes <= cap for s in result.steps[2:])
    last = result.steps[-1]
    assert last.max_nodes == cap and not last.success and last.nodes <= cap
    reason = f"the last chance's budget ({cap} nodes) exceeded"
    assert reason in lines[-1]
    assert f"failed ({reason})" in result.message


def test_the_cap_is_never_above_max_nodes():
    # with max_nodes below the cap, the last chance gets max_nodes and the method's own message
    result, lines = _past_the_fold(max_nodes=2000)
    assert not result.success
    assert result.steps[-1].max_nodes == 2000
    assert "The maximum number of mesh nodes is exceeded" in lines[-1]
    assert "last chance" not in lines[-1]
