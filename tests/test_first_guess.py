"""First guesses that exist: when coasting cannot follow the task, the rigid arm's
minimum-velocity motion is used, and a guess that cannot be built is a solver outcome (exit 1).

The problem (tests/data/circle-from-rest.yaml): three links of 1 m, joint 1 redundant and at
rest, the tip on a circle of radius 0.8 m about (1, -0.2). Coasting keeps joint 1 at pi/2, so the
elbow stays at (0, 1), and the circle's lowest point (1, -1) is sqrt(5) = 2.24 m from it: beyond
the 2 m that links 2 and 3 reach, so the coasting motion must stop before it.
"""

from __future__ import annotations

import contextlib
import io
from pathlib import Path

import numpy as np
import pytest

import flexbvp.planner
import flexbvp.search.solve
from flexbvp import SolveOptions, build, load_example, load_problem
from flexbvp.cli import main
from flexbvp.exceptions import IntegrationError, NoFirstGuessError, SingularReductionError
from flexbvp.solvers.initial_guess import forward_guess

CIRCLE = Path(__file__).parent / "data" / "circle-from-rest.yaml"


@pytest.fixture(scope="module")
def planning():
    return build(load_problem(CIRCLE))


def test_coasting_cannot_follow_this_task(planning):
    ocp = planning.ocp
    nu = len(ocp.layout.redundant)

    def coast(t, x):
        return ocp.state_derivative(np.atleast_1d(t), x[:, None], np.zeros((nu, 1)))[:, 0]

    with pytest.raises((SingularReductionError, IntegrationError)):
        forward_guess(coast, ocp.x0, 0.0, ocp.t_final, n_costates=ocp.layout.N, nodes=21)


def test_the_minimum_velocity_motion_is_used_and_follows_the_path(planning):
    messages = []
    t, y = planning.first_guess(SolveOptions(), messages.append)
    assert any("coasting cannot follow the task" in m for m in messages)
    lay = planning.ocp.layout
    parts = lay.state_parts(y[: lay.N])
    assert np.all(parts["phi"] == 0) and np.all(y[lay.N :] == 0)
    arm, task = planning.arm, planning.problem.task
    q = np.vstack([parts["theta"], parts["phi"]])
    kin = arm.kinematics(q, np.vstack([parts["theta_dot"], parts["phi_dot"]]))
    X, Xd, _ = task.tip_jets(t)
    # on the path and moving with it: h(theta) = X and J theta' = X'
    np.testing.assert_allclose(kin["tip_rigid"], X, atol=1e-6)
    jacobian = kin["jacobian_rigid"][:, : arm.num_joints]
    tip_rates = np.einsum("ijm,jm->im", jacobian, parts["theta_dot"])
    np.testing.assert_allclose(tip_rates, Xd, atol=1e-5)
    # least joint velocity: theta' has no component in the null space of J
    for k in range(t.size):
        null = np.linalg.svd(jacobian[:, :, k])[2][-1]
        assert abs(null @ parts["theta_dot"][:, k]) < 1e-6


def test_no_first_guess_is_exit_1_not_invalid_input(monkeypatch, tmp_path):
    def nothing(*args, **kwargs):
        raise NoFirstGuessError("no first guess could be built: coasting stopped (...)")

    monkeypatch.setattr(flexbvp.search.solve, "solve", nothing)
    err = io.StringIO()
    with contextlib.redirect_stderr(err), contextlib.redirect_stdout(io.StringIO()):
        code = main(["solve", str(CIRCLE), "-o", str(tmp_path / "out"), "--quiet"])
    assert code == 1
    assert err.getvalue() == "error: no first guess could be built: coasting stopped (...)\n"
    assert not (tmp_path / "out").exists()


def test_from_the_minimum_velocity_guess_the_direct_starts_go_first_and_converge():
    """The continuation from R = 1 is hopeless here (its optimum at large R is near coasting,
    which cannot follow the task); the direct starts go first and their refinement converges at
    the requested R to a local minimum that tracks the circle."""
    from flexbvp import solve

    messages = []
    solution = solve(load_problem(CIRCLE), progress=messages.append)
    assert solution.success, solution.message
    assert solution.second_order.checked and solution.second_order.minimum
    assert solution.metrics["max_tracking_error"] < 1e-6
    chosen = [e for e in solution.extremals if e["chosen"]]
    assert chosen and chosen[0]["how"].startswith("direct start")
    assert not any(m.startswith("solving by collocation: continuation in R") for m in messages)


def test_the_guess_budget_counts_processor_time_not_a_busy_machines_wall_time():
    """A harmonic oscillator whose right-hand side sleeps 2 ms per call (wall time that a busy
    machine would add, with no processor time): a budget of 0.05 s is not spent by the ~0.5 s
    of sleeping. The same budget is spent by a right-hand side that computes for as long."""
    import time

    from flexbvp.exceptions import GuessTimeLimitError

    def sleeping(t, x):
        time.sleep(0.002)
        return np.array([x[1], -x[0]])

    t, y = forward_guess(
        sleeping, [1.0, 0.0], 0.0, 3.0, n_costates=2, time_limit=0.05, rtol=1e-8, atol=1e-10
    )
    # x = cos t: the guess is the oscillator's motion, not cut short
    np.testing.assert_allclose(y[0], np.cos(t), atol=1e-6)

    def computing(t, x):
        until = time.thread_time() + 0.002
        while time.thread_time() < until:
            pass
        return np.array([x[1], -x[0]])

    with pytest.raises(GuessTimeLimitError, match="budget of processor time"):
        forward_guess(computing, [1.0, 0.0], 0.0, 3.0, n_costates=2, time_limit=0.05)


def test_a_coasting_motion_too_slow_to_integrate_gives_way_to_the_minimum_velocity_motion():
    """A budget of 1 ms of processor time cannot integrate the paper arm's coasting motion; the
    first guess is then the rigid arm's minimum-velocity motion (not a refusal of the input)."""
    planning = build(load_example("paper-deflection"))
    options = SolveOptions.from_problem(planning.problem).replace(guess_time_limit=1e-3)
    messages: list[str] = []
    t, y, kind = planning.first_guess_and_kind(options, messages.append)
    assert kind == "minimum velocity"
    assert any("the coasting motion is too slow to integrate" in m for m in messages)
    # the guess follows the task: its rigid tip is on the path x = 2 cos t at every node
    lay = planning.ocp.layout
    q = np.vstack([y[lay.state_blocks["theta"]], y[lay.state_blocks["phi"]]])
    tip = planning.arm.kinematics(q)["tip_rigid"]
    np.testing.assert_allclose(tip[0], 2 * np.cos(t), atol=1e-6)
