"""Where a bound on problem 1's joint-2 torque (the flexible link's joint) stops being feasible.

Oracles, each independent of flexbvp's planners:

- the torque-free elbow, integrated: with ``tau_2`` affine in the control at a given state,
  ``tau_2(x, u) = a(x) + b(x) u``, the motion along the task with ``tau_2 = 0`` is the reduced
  dynamics ``x' = f(t, x, u)`` with ``u = -a(x) / b(x)``, integrated by SciPy's DOP853 from the
  problem's start. ``b = d tau_2 / du`` is small along it (0.03 to 0.26 N m per rad/s^2:
  the shoulder's acceleration barely moves the elbow's torque), so ``u = -a / b`` is a law of
  high gain, and the motion runs away in finite time: ``|u|`` passes 1e3 rad/s^2 at about
  t = 1.51 s and 1e6 about a hundredth of a second later, before tf = 2 s (which is why
  integrating it takes minutes without a stop: the step size falls without end). So
  ``|tau_2| <= 0`` admits no plan, unlike ``tau_1 = 0`` (the same integration reaches tf, so
  every positive joint-1 bound is feasible: tests/test_torque_edge.py);
- CasADi + IPOPT (the ``bench`` extra, benchmarks/direct_casadi.py), Hermite-Simpson on 200
  graded intervals from the unconstrained optimum: a plan keeps ``|tau_2| <= 0.19`` N m, while
  IPOPT finds the problem locally infeasible at 0.18 N m and below: the feasible edge of the
  joint-2 bound lies near 0.18 N m, about a fifth of the unconstrained optimum's 0.926 N m
  (benchmarks/results/joint2_edge.md, ``python benchmarks/bench_joint2_edge.py``).
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexbvp import load_example
from flexbvp.planner import build

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from unactuated_motion import zero_torque_control  # noqa: E402

T_FINAL = 2.0
#: |u| beyond these (rad/s^2) count as the torque-free motion's breakdown: the unconstrained
#: optimum's control is of order 10 rad/s^2 at most (its boundary layer at t = 0).
RUNAWAY = (1e3, 1e6)


@pytest.fixture(scope="module")
def planning():
    return build(load_example("paper-deflection"))


def _torque_free_motion(planning, joint):
    """The motion along the task with ``tau_joint = 0`` (the control of
    ``benchmarks/unactuated_motion.py``), integrated until ``|u|`` exceeds :data:`RUNAWAY` or
    ``tf``."""
    ocp = planning.ocp

    def control(t, x):
        return zero_torque_control(planning, joint, t, x)

    def rhs(t, x):
        u = np.array([[control(t, x)]])
        return ocp.state_derivative(np.atleast_1d(t), x.reshape(-1, 1), u)[:, 0]

    def first(t, x):
        return RUNAWAY[0] - abs(control(t, x))

    def second(t, x):
        return RUNAWAY[1] - abs(control(t, x))

    second.terminal = True
    return solve_ivp(
        rhs,
        (0.0, T_FINAL),
        ocp.x0,
        method="DOP853",
        rtol=1e-9,
        atol=1e-12,
        events=(first, second),
    )


def test_the_torque_free_elbow_meets_an_impasse_point_before_the_final_time(planning):
    motion = _torque_free_motion(planning, joint=1)
    assert motion.status == 1, motion.message  # the runaway ended it, not tf
    (t_thousand,), (t_million,) = motion.t_events
    # a blow-up in finite time: the control grows a thousandfold in a few hundredths of a second
    assert 1.50 < t_thousand < t_million < 1.53
    (x_end,) = motion.y_events[1]
    assert np.all(np.isfinite(x_end))


# ------------------------------------------------------------------ a bound above the edge
FEASIBLE = 0.19  # N m: above the edge (about 0.18 N m, benchmarks/results/joint2_edge.md)
CASADI_INTERVALS = 200


def test_casadi_finds_a_plan_within_a_bound_just_above_the_edge():
    # the independent method: Hermite-Simpson in CasADi + IPOPT (the bench extra), started
    # from its own unconstrained optimum
    ca = pytest.importorskip("casadi")
    import dataclasses

    from direct_casadi import ChainArm, DirectProblem

    from flexbvp.config.schema import Limits

    problem = load_example("paper-deflection")
    arm = ChainArm(ca, problem)
    free = DirectProblem(ca, arm, problem, CASADI_INTERVALS, full_model=True)
    assert free.solve()["success"]
    start = [free.opti.debug.value(v) for v in free.vars]
    limited = dataclasses.replace(problem, limits=Limits(torque=(None, FEASIBLE)))
    direct = DirectProblem(ca, arm, limited, CASADI_INTERVALS)
    for variable, value in zip(direct.vars, start, strict=True):
        direct.opti.set_initial(variable, value)
    result = direct.solve()
    assert result["success"], result["status"]
    torque = result["torque"][1]  # every node and midpoint
    assert np.max(np.abs(torque)) <= FEASIBLE * (1 + 1e-7)
    # the bound binds: the plan rides it (the unconstrained one peaks at 0.926 N m)
    assert np.max(np.abs(torque)) == pytest.approx(FEASIBLE, rel=1e-6)
