"""The arm with a timing law (flexbvp.ocp.timing): a tip path in s, checked without solving.

Oracles: the task constraint the reduced dynamics must satisfy, from the arm's own kinematics
and the path's derivatives written here by hand (``X(s(t))'' = X'(s) s'' + X''(s) s'^2``); the
analytic Jacobian of the boundary problem against central differences of its right-hand side;
the costate equation against finite differences of the Hamiltonian written from the forward
dynamics (eq. 19, the envelope theorem); ``dH/dy`` of the autonomous problem against finite
differences of its own ``H``.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest
from finite_differences import central_differences
from numpy.testing import assert_allclose
from timing_problems import cosine_path

from flexbvp.config import parse_problem
from flexbvp.config.schema import Limits
from flexbvp.examples import load_example
from flexbvp.exceptions import ConfigError, SingularReductionError
from flexbvp.ocp.final_states import resolve_final_states
from flexbvp.ocp.generated_code import ocp_module
from flexbvp.ocp.limits import limited_problem
from flexbvp.ocp.problem import OptimalControlProblem
from flexbvp.ocp.timing import autonomous_problem, problem_on_path, timing_law_problem
from flexbvp.planner import build
from flexbvp.problem_checks import preflight


@pytest.fixture(scope="module")
def paper():
    return build(load_example("paper-deflection"))


def on_path(paper, Q=None, R=1.0, R_s=0.7, final=None, t_final=2.0):
    """The paper's arm and start (theta projected onto x = 2 at rest, eq. 27) on the path in s,
    from rest (``s_dot(0) = 0``)."""
    base = paper.ocp
    x0 = np.concatenate([base.x0, [0.0, 0.0]])
    return timing_law_problem(
        paper.arm,
        base.module,
        cosine_path,
        base.layout.redundant,
        base.Q if Q is None else Q,
        np.eye(1) * R,
        R_s,
        x0,
        t_final,
        final,
    )


def random_y(ocp, m, seed):
    rng = np.random.default_rng(seed)
    N = ocp.layout.N
    y = np.zeros((2 * N, m))
    y[:N] = ocp.x0[:, None] + 0.2 * rng.standard_normal((N, m))
    y[N:] = 0.3 * rng.standard_normal((N, m))
    return y


def test_the_layout_appends_s_and_s_dot(paper):
    ocp = on_path(paper)
    lay = ocp.layout
    assert (lay.N, lay.nq, lay.controls, lay.path_index) == (10, 5, 2, 8)
    assert list(lay.position_index) == [0, 1, 4, 5, 8]
    assert list(lay.velocity_index) == [2, 3, 6, 7, 9]
    assert list(lay.u_columns) == [0, 4]  # theta_1'' and s''
    assert lay.state_blocks["s"] == slice(8, 9) and lay.state_blocks["s_dot"] == slice(9, 10)
    # the arm's blocks where they are on a path in t
    for name, block in paper.ocp.layout.state_blocks.items():
        assert lay.state_blocks[name] == block


def test_reduced_dynamics_keep_the_tip_on_the_path_in_s(paper):
    ocp, arm = on_path(paper), paper.arm
    y = random_y(ocp, 6, seed=1)
    x = y[: ocp.layout.N]
    u = np.random.default_rng(2).standard_normal((2, 6))
    t = np.zeros(6)
    qdd = ocp.accelerations(t, x, u)
    q, qd = ocp.split(x)
    s, s_dot = x[8], x[9]
    # the path coordinate's acceleration is the second control
    assert_allclose(qdd[4], u[1])
    assert_allclose(qdd[0], u[0])
    kin = arm.kinematics(q, qd)
    tip_acceleration = (
        np.einsum("ij...,j...->i...", kin["jacobian_rigid"][[0]], qdd[:4])
        + kin["jdot_qd_rigid"][[0]]
    )
    # d^2/dt^2 of 2 cos(2 s(t)) by hand
    expected = -4 * np.sin(2 * s) * u[1] - 8 * np.cos(2 * s) * s_dot**2
    assert_allclose(tip_acceleration[0], expected, atol=1e-9)
    M, d = arm.dynamics(q, qd)
    elastic = np.einsum("ij...,j...->i...", M, qdd[:4])[2:] + d[2:]
    assert_allclose(elastic, 0.0, atol=1e-9 * max(1.0, np.abs(d).max()))


@pytest.mark.parametrize("R_scale", [1.0, 1e-3])
def test_the_bvp_jacobian_is_central_differences(paper, R_scale):
    ocp = on_path(paper)
    y = random_y(ocp, 4, seed=3)
    t = np.zeros(4)
    exact = ocp.rhs_jacobian(t, y, R_scale)
    numeric = central_jacobian(ocp, y, R_scale)
    scale = np.max(np.abs(exact), axis=(1, 2), keepdims=True) + 1e-300
    assert np.max(np.abs(exact - numeric) / scale) < 1e-7


#: the smallest scale of a component's difference step (costates and rates near 0 included)
STEP_FLOOR = 1e-3


def central_jacobian(ocp, y, R_scale, relative=1e-6):
    """``d rhs / d y`` at every column of ``y``, shape ``(2N, 2N, m)``."""
    t = np.zeros(y.shape[1])
    return central_differences(lambda yy: ocp.rhs(t, yy, R_scale), y, relative, STEP_FLOOR)


def forward_hamiltonian(ocp, y, u):
    """``x^T Q x + u^T R u + lambda^T f(x, u)`` from the forward dynamics."""
    N = ocp.layout.N
    x, lam = y[:N], y[N:]
    f = ocp.state_derivative(np.zeros(y.shape[1]), x, u)
    return (
        np.einsum("im,ij,jm->m", x, ocp.Q, x)
        + np.einsum("im,ij,jm->m", u, ocp.R, u)
        + np.sum(lam * f, axis=0)
    )


def test_the_control_law_makes_the_hamiltonian_stationary_in_u_and_v(paper):
    ocp = on_path(paper)
    y = random_y(ocp, 5, seed=4)
    u = ocp.control(np.zeros(5), y)
    h = 1e-6
    for k in range(2):
        step = np.zeros_like(u)
        step[k] = h
        gradient = forward_hamiltonian(ocp, y, u + step) - forward_hamiltonian(ocp, y, u - step)
        assert_allclose(gradient / (2 * h), 0.0, atol=1e-6)


def test_the_costate_equation_is_minus_the_minimised_hamiltonians_gradient(paper):
    # envelope theorem: with H*(x, lambda) = H(x, lambda, u*(x, lambda)),
    # lambda' = -dH*/dx and x' = dH*/dlambda
    ocp = on_path(paper)
    N = ocp.layout.N
    y = random_y(ocp, 4, seed=5)
    t = np.zeros(4)
    rhs = ocp.rhs(t, y)

    def minimised(yy):
        return forward_hamiltonian(ocp, yy, ocp.control(t, yy))

    numeric = central_differences(minimised, y, floor=STEP_FLOOR)
    assert_allclose(rhs[N:], -numeric[:N], rtol=1e-6, atol=1e-6 * np.abs(rhs[N:]).max())
    assert_allclose(rhs[:N], numeric[N:], rtol=1e-6, atol=1e-8)


def test_the_autonomous_hamiltonians_gradient_is_its_finite_differences(paper):
    problem = autonomous_problem(on_path(paper), R_scale=0.5)
    y = random_y(on_path(paper), 3, seed=6)
    H, dH = problem.hamiltonian(y)
    assert H.shape == (3,) and dH.shape == y.shape
    numeric = central_differences(lambda yy: problem.hamiltonian(yy)[0], y, floor=STEP_FLOOR)
    assert_allclose(dH, numeric, rtol=1e-6, atol=1e-7 * np.abs(dH).max())


def test_a_path_in_t_has_no_autonomous_problem(paper):
    with pytest.raises(ValueError, match="tip path in s"):
        autonomous_problem(paper.ocp)


# ----------------------------------------------------------------------- the ends


def path_task(s_dot_end):
    """A task on the path in s as the problem file gives it (Task.path_jets, Task.s_dot)."""
    return SimpleNamespace(
        coordinates=("x",),
        dimension=1,
        tip_point="rigid",
        path_parameter="s",
        path_jets=cosine_path,
        s_dot=(0.0, s_dot_end),
        t_final=2.0,
    )


REST = SimpleNamespace(theta=None, theta_dot=(0.0, 0.0), phi=(0.0, 0.0), phi_dot=(0.0, 0.0))


def test_rest_to_rest_fixes_s_and_s_dot_and_drops_the_dependent_rate(paper):
    # s(tf) = 1, s_dot(tf) = 0, every rate and deflection zero, theta free: the tip's rate
    # equation J qd = X'(1) s_dot = 0 then implies the dependent joint's (theta_2's) rate
    final = resolve_final_states(paper.arm, path_task(0.0), REST, (0,))
    assert final.fixed == {2: 0.0, 4: 0.0, 5: 0.0, 6: 0.0, 7: 0.0, 8: 1.0, 9: 0.0}
    assert final.dropped == ("final.theta_dot[1]",)


def test_a_free_final_path_speed_takes_up_the_tip_rate(paper):
    # s_dot(tf) free: its column -X'(1) (X'(1) = -4 sin 2, not zero) lets the rate equation hold
    # with both joint rates fixed, so nothing is dropped and s_dot(tf) follows from them
    final = resolve_final_states(paper.arm, path_task(None), REST, (0,))
    assert final.fixed == {2: 0.0, 3: 0.0, 4: 0.0, 5: 0.0, 6: 0.0, 7: 0.0, 8: 1.0}
    assert final.dropped == ()


def test_a_nonzero_final_speed_contradicting_rest_is_refused(paper):
    # every joint at rest at a configuration on the path's end (2 cos 1 + 4 cos(1 + theta_2)
    # = 2 cos 2), but the tip asked to move at X'(1) s_dot(tf) != 0
    theta_2 = np.arccos((2 * np.cos(2.0) - 2 * np.cos(1.0)) / 4) - 1.0
    at_end = SimpleNamespace(theta=(1.0, theta_2), theta_dot=(0.0, 0.0), phi=None, phi_dot=None)
    with pytest.raises(ConfigError, match="theta_dot / phi_dot give the rigid tip a velocity"):
        resolve_final_states(paper.arm, path_task(0.5), at_end, (0,))
    # at rest there it is consistent: the dependent joint's rate and angle are dropped
    final = resolve_final_states(paper.arm, path_task(0.0), at_end, (0,))
    assert final.fixed == {0: 1.0, 2: 0.0, 8: 1.0, 9: 0.0}


MINIMUM_TIME = {
    "name": "minimum-time",
    "task": {
        "t_final": "free",
        "t_final_range": [0.5, 10.0],
        "tip": {"x": "2*cos(2*s)"},
        "tip_point": "rigid",
        "redundant_joints": [1],
        "s_dot": [0.0, 0.0],
    },
    "final": {"theta_dot": [0.0, 0.0], "phi": [0.0, 0.0], "phi_dot": [0.0, 0.0]},
    "objective": {"kind": "time", "R": 1.0e-4, "R_s": 1.0e-4},
}


def test_the_minimum_time_problem_file_becomes_the_timing_law_problem():
    # the paper's arm rest to rest along x = 2 cos(2 s), as the problem file states it
    document = load_example("paper-deflection").to_dict()
    document.update(MINIMUM_TIME)
    problem = parse_problem(document)
    checked = preflight(problem)
    assert checked.final.fixed == {2: 0.0, 4: 0.0, 5: 0.0, 6: 0.0, 7: 0.0, 8: 1.0, 9: 0.0}
    assert checked.final.dropped == ("final.theta_dot[1]",)
    module = ocp_module(checked.arm.structure, ("x",), "rigid")
    ocp = problem_on_path(problem, checked.arm, module, checked.x0, checked.final.fixed)
    assert ocp.layout.timing and ocp.layout.N == 10
    assert_allclose(ocp.x0[8:], [0.0, 0.0])  # s(0) = 0, s_dot(0) = 0
    assert_allclose(ocp.R, np.diag([1e-4, 1e-4]))
    assert not np.any(ocp.Q)  # kind time: no state cost
    # the start is the paper's, theta_2 projected onto x(0) = 2 (as on the path in t)
    assert_allclose(ocp.x0[:8], build(load_example("paper-deflection")).ocp.x0, atol=1e-12)


def test_a_singular_configuration_on_a_path_in_s_is_named_by_s(paper):
    # the stretched arm (theta_1 + theta_2 = 0): d x_tip / d theta_2 = -4 sin(0) = 0
    ocp = on_path(paper)
    y = np.zeros((2 * ocp.layout.N, 1))
    y[0], y[1], y[8], y[9] = 0.3, -0.3, 0.25, 0.5
    with pytest.raises(SingularReductionError, match=r"at s = 0\.25 of the path") as raised:
        ocp.rhs(np.zeros(1), y)
    assert raised.value.time == 0.25


# ----------------------------------------------------------------------- limits on a path in s


def limited_on_path(paper, eps=1e-3, **limits):
    return limited_problem(on_path(paper), Limits(**limits)).at(eps=eps, cost_scale=0.3)


def moving_forward(ocp, m, seed):
    """Random points with ``s_dot`` and the deflections well inside their limits."""
    y = random_y(ocp, m, seed)
    y[ocp.layout.state_blocks["phi"]] *= 0.05
    y[ocp.layout.path_index + 1] = 0.4 + 0.2 * np.abs(y[ocp.layout.path_index + 1])
    return y


def test_a_path_in_s_never_runs_backwards(paper):
    ocp = limited_on_path(paper)
    (item,) = ocp.state_items
    assert item.label == "limits.path_speed.0"
    assert (item.lower, item.upper) == (0.0, np.inf)
    y = moving_forward(ocp, 3, seed=7)
    assert_allclose(ocp.limit_values(np.zeros(3), y)[item], y[9])


LIMITS_ON_PATH = [
    {},  # s_dot >= 0 alone
    {"acceleration": (8.0,), "joint_velocity": (None, 3.0)},
    {"acceleration": ((-3.0, 9.0),), "tip_deflection": (0.05,)},
]


@pytest.mark.parametrize("limits", LIMITS_ON_PATH)
def test_the_bvp_jacobian_with_limits_is_central_differences(paper, limits):
    ocp = limited_on_path(paper, **limits)
    y = moving_forward(ocp, 4, seed=8)
    exact = ocp.rhs_jacobian(np.zeros(4), y)
    scale = np.max(np.abs(exact), axis=(1, 2), keepdims=True) + 1e-300
    assert np.max(np.abs(exact - central_jacobian(ocp, y, 1.0)) / scale) < 1e-6


def limited_hamiltonian(ocp, y, u, kinds=None):
    """:func:`forward_hamiltonian` plus the smoothing's terms, each written here from its
    definition (flexbvp.ocp.limits): the acceleration box's log barrier and the state limits'
    inverse penalties ``weight * size / margin`` (inside the knee), the margin of ``s_dot >= 0``
    measured from ``-min(eps^(2/3), 5e-5)`` of its size (its slack)."""
    N = ocp.layout.N
    x = y[:N]
    total = forward_hamiltonian(ocp, y, u)
    for item in ocp.items:
        if item.kind == "torque" or (kinds is not None and item.kind not in (*kinds, "path_speed")):
            continue
        value = u[item.index] if item.kind == "acceleration" else item.row @ x
        slack = min(ocp.eps ** (2 / 3), 5e-5) * item.size if item.kind == "path_speed" else 0
        lower = item.lower - slack
        for bound, margin in ((lower, value - lower), (item.upper, item.upper - value)):
            if not np.isfinite(bound):
                continue
            if item.kind == "acceleration":
                total = total - ocp.weight * np.log(margin / item.size)
            else:
                assert np.all(margin / item.size > ocp.knee)
                total = total + ocp.weight * item.size / margin
    return total


@pytest.mark.parametrize("limits", LIMITS_ON_PATH)
def test_the_costate_equation_with_limits_is_the_minimised_hamiltonians_gradient(paper, limits):
    ocp = limited_on_path(paper, **limits)
    N = ocp.layout.N
    y = moving_forward(ocp, 3, seed=9)
    t = np.zeros(3)
    rhs = ocp.rhs(t, y)

    def minimised(yy):
        return limited_hamiltonian(ocp, yy, ocp.control(t, yy))

    numeric = central_differences(minimised, y, floor=STEP_FLOOR)
    assert_allclose(rhs[N:], -numeric[:N], rtol=1e-6, atol=1e-6 * np.abs(rhs[N:]).max())
    assert_allclose(rhs[:N], numeric[N:], rtol=1e-6, atol=1e-8)
    # and the autonomous problem's H is that minimised Hamiltonian, its dH/dy the gradient
    H, dH = autonomous_problem(ocp).hamiltonian(y)
    assert_allclose(H, minimised(y), rtol=1e-12)
    assert_allclose(dH, numeric, rtol=1e-6, atol=1e-6 * np.abs(dH).max())


# ----------------------------------------------------------------------- torque limits, nu >= 2


def two_redundant_joints():
    """The three-link arm of the examples (one mode per strip), its tip constrained in x only:
    joints 1 and 2 redundant (``u = [theta1'', theta2'']``), a path in t."""
    document = load_example("three-link").to_dict()
    for link in document["robot"]["links"][1:]:
        link["modes"] = 1
    document["task"]["tip"] = {"x": "2.4 - 0.2*sin(pi*t/4)"}
    document["task"]["redundant_joints"] = [1, 2]
    document["objective"]["R"] = [[1.0e-3, 0.0], [0.0, 2.0e-3]]
    document["objective"]["C"] = "identity"
    document["initial"]["phi"] = document["initial"]["phi_dot"] = 0.0
    document["name"] = "two-redundant"
    return parse_problem(document)


def torque_hamiltonian(ocp, y, u):
    """:func:`limited_hamiltonian` with the torque limits' log barriers, the torques from the
    arm's equations of motion (eq. 1) at the forward dynamics' accelerations."""
    N = ocp.layout.N
    x = y[:N]
    total = limited_hamiltonian(ocp, y, u, kinds=("acceleration", "joint_velocity"))
    q, qd = ocp.split(x)
    qdd = ocp.accelerations(np.zeros(y.shape[1]), x, u)[: ocp.layout.arm_nq]
    tau = ocp.arm.torques(q, qd, qdd)
    for item in ocp.items:
        if item.kind == "torque":
            s = tau[item.index]
            total = total - ocp.weight * (
                np.log((s - item.lower) / item.size) + np.log((item.upper - s) / item.size)
            )
    return total


@pytest.fixture(scope="module")
def two_redundant():
    return build(two_redundant_joints())


def torque_cases(paper, two_redundant):
    return {
        # the path in s: u = [theta1'', s''], both torques limited, and a box on theta1''
        "path in s": lambda: limited_on_path(
            paper, eps=1e-2, torque=(0.1, (-0.008, 0.006)), acceleration=(0.3,)
        ),
        # an ordinary arm with two redundant joints: torques on joints 1 and 3
        "two redundant joints": lambda: limited_problem(
            two_redundant.ocp, Limits(torque=(2.0, None, 0.5), joint_velocity=(None, 3.0))
        ).at(eps=1e-2, cost_scale=0.3),
    }


def feasible_points(ocp, m, seed):
    """Points near the start where the laws without the limits would break them (costates of
    the size that asks for it: the paper's arm moves lightly on a path in s)."""
    y = moving_forward(ocp, m, seed) if ocp.layout.timing else random_y(ocp, m, seed)
    N = ocp.layout.N
    y[:N] = ocp.x0[:, None] + 0.2 * (y[:N] - ocp.x0[:, None])
    y[ocp.layout.state_blocks["phi"]] *= 0.1
    if ocp.layout.timing:
        y[ocp.layout.path_index + 1] = 0.3 + 0.1 * np.arange(m)
    y[N:] *= 1.0 if ocp.layout.timing else 0.05
    return y


@pytest.mark.parametrize("case", ["path in s", "two redundant joints"])
def test_the_torque_limited_law_makes_the_hamiltonian_stationary(paper, two_redundant, case):
    # H is strictly convex in the control (u^T R u plus convex barriers of affine torques), so
    # its stationary point is its minimum: dH/du by central differences of H written from the
    # forward dynamics and the arm's torques, against the size of its terms
    ocp = torque_cases(paper, two_redundant)[case]()
    y = feasible_points(ocp, 4, seed=11)
    t = np.zeros(4)
    u = ocp.control(t, y)
    assert np.all(np.isfinite(u))
    h = 1e-7
    for k in range(u.shape[0]):
        step = np.zeros_like(u)
        step[k] = h
        up = torque_hamiltonian(ocp, y, u + step)
        down = torque_hamiltonian(ocp, y, u - step)
        size = np.abs(2 * (ocp.R @ u)[k]) + np.abs(y[ocp.layout.N + ocp.layout.velocity_index])
        assert_allclose((up - down) / (2 * h), 0.0, atol=1e-6 * float(np.max(size)))
    # and some limit shapes the law at these points: it differs from the law without limits
    free = OptimalControlProblem.control(ocp, t, y)
    assert np.max(np.abs(u - free)) > 1e-3 * np.max(np.abs(free))


@pytest.mark.parametrize("case", ["path in s", "two redundant joints"])
def test_the_torque_limited_bvp_jacobian_is_central_differences(paper, two_redundant, case):
    # central differences at a step 1e-5 of each component's size: truncation and the law's
    # own round-off both below 1e-8 of each row's size (measured: 4e-9 on the path in s, 1e-8
    # with two redundant joints)
    ocp = torque_cases(paper, two_redundant)[case]()
    y = feasible_points(ocp, 4, seed=12)
    t = np.zeros(4)
    exact = ocp.rhs_jacobian(t, y)
    scale = np.max(np.abs(exact), axis=(1, 2), keepdims=True) + 1e-300
    assert np.max(np.abs(exact - central_jacobian(ocp, y, 1.0, 1e-5)) / scale) < 1e-7


@pytest.mark.parametrize("case", ["path in s", "two redundant joints"])
def test_the_torque_limited_costate_equation_is_the_minimised_hamiltonians_gradient(
    paper, two_redundant, case
):
    ocp = torque_cases(paper, two_redundant)[case]()
    N = ocp.layout.N
    y = feasible_points(ocp, 3, seed=13)
    t = np.zeros(3)
    rhs = ocp.rhs(t, y)

    def minimised(yy):
        return torque_hamiltonian(ocp, yy, ocp.control(t, yy))

    numeric = central_differences(minimised, y, floor=STEP_FLOOR)
    assert_allclose(rhs[N:], -numeric[:N], rtol=1e-5, atol=1e-6 * np.abs(rhs[N:]).max())
    assert_allclose(rhs[:N], numeric[N:], rtol=1e-5, atol=1e-8)
