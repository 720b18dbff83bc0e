"""The arm with a timing law: a tip path ``X(s)`` in the path parameter ``s`` in ``[0, 1]``.

The planner then also chooses how the tip moves along the path, ``s(t)``. The path coordinate
``s`` becomes one more controlled coordinate of the reduced dynamics, its acceleration
``v = s_ddot`` one more control (weight ``R_s``), and the task's rows of the constraint (eq. 9)
read

    J qdd + Jdot qd - X'(s) v - X''(s) s_dot^2 = 0,

so in ``E qdd + e = 0`` (``flexbvp.ocp.conditions``) ``E`` gains the column ``[-X'(s); 0]`` and
``e`` the term ``-[X''(s) s_dot^2; 0]``. Nothing depends on ``t``: the problem is autonomous,
and a free final time is the transversality ``H(tf) + w = 0``
(:func:`flexbvp.solvers.free_time.free_final_time`). The generated code stays the arm's; the
path's terms are added numerically around it (``OptimalControlProblem._timing_system``,
``_gradient`` with ``X'''``, ``_hessian`` with ``X''''``).

The layout (``flexbvp.ocp.problem.Layout`` with ``timing=True``; the arm's part first, so the
arm's indices are the same as on a path in t)::

    x = [theta (n), theta_dot (n), Phi (r), Phi_dot (r), s, s_dot]     N = 2 (n + r) + 2
    q = [theta, Phi, s],  qd = [theta_dot, Phi_dot, s_dot]
    u = [the redundant joints' accelerations (nu_arm), v = s_ddot]       nu = nu_arm + 1
    y = [x; lambda],  lambda in the layout of x                          2N components

``layout.path_index`` is the index of ``s`` in ``x`` (``2 (n + r)``), ``s_dot`` the next;
``layout.state_blocks`` has ``"s"`` and ``"s_dot"``; ``ocp.split(x)`` gives the arm's
``q, qd`` (without ``s``), ``ocp.accelerations(t, x, u)`` the ``n + r + 1`` accelerations
(``s_ddot`` last), ``ocp.control(t, y)`` the ``nu`` controls (``s_ddot`` last). The running cost
is ``x^T Q x + u^T R u`` with ``R = diag(R_arm, R_s)`` (so ``running_cost`` reports the
``R_s v^2`` term in its control part); ``Q`` has zero rows and columns for ``s, s_dot``.

Ends: ``s(0) = 0`` and ``s_dot(0)`` given (the start ``x0`` holds both); ``s(tf) = 1`` always
fixed, ``s_dot(tf)`` fixed when given, else free (its costate zero):
:func:`flexbvp.ocp.final_states.resolve_final_states` adds them to the fixed final components
(``final[path_index] = 1``, ``final[path_index + 1] = s_dot(tf)``) and drops what the task then
implies (rest to rest: the dependent joint's rate).

The motion never runs backwards: ``s_dot >= 0`` is a state limit of the interior-penalty kind
(``limits.path_speed.0``), added by :func:`flexbvp.ocp.limits.limited_problem` to every problem
on a path in s. With ``s(0) = 0``, ``s(tf) = 1`` and ``s`` non-decreasing, ``s`` stays in
``[0, 1]``: no limit of its own is needed.

From a problem file (``task.tip`` in ``s``; ``Task.path_jets``, ``Task.s_dot``,
``Objective.R_s``, ``Objective.time_weight``)::

    checked = preflight(problem)                        # flexbvp.problem_checks: the arm, the
    module = ocp_module(arm.structure, task.coordinates, task.tip_point)  # start on the path at
    ocp = problem_on_path(problem, checked.arm, module, checked.x0, checked.final.fixed)  # s = 0
    ocp = limited_problem(ocp, problem.limits)          # s_dot >= 0 (and the file's limits)
    autonomous = autonomous_problem(ocp.at(eps=..., cost_scale=...), R_scale)
    bvp = free_final_time(autonomous, problem.objective.time_weight)   # p = [tf], tau in [0, 1]

``checked.x0`` is the arm's start ``[theta, theta_dot, Phi, Phi_dot]`` on the path at ``s = 0``
(tip velocity ``X'(0) s_dot(0)``); :func:`problem_on_path` appends ``s = 0, s_dot(0)``.
``checked.final.fixed`` (:func:`~flexbvp.ocp.final_states.resolve_final_states`) holds ``s(tf)
= 1`` and a given ``s_dot(tf)``. A fixed final time is ``ocp.rhs``, ``ocp.rhs_jacobian`` on
``[0, tf]`` as for a path in t (``t`` unused). A solution of the ``p`` form lives on ``tau`` in
``[0, 1]``, the physical time ``t = tf tau``; ``s`` and ``s_dot`` are rows ``path_index,
path_index + 1`` of ``y`` (``s_dot`` per second, not per unit of ``tau``). Where the dependent
joints cannot follow the path, ``SingularReductionError.time`` is the path parameter ``s`` there
(the message says so), not a time.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from types import ModuleType

import numpy as np
from numpy.typing import ArrayLike

from ..solvers.free_time import AutonomousProblem
from .objective import control_weight, path_acceleration_weight, state_weight
from .problem import OptimalControlProblem, PathJets

__all__ = ["autonomous_problem", "problem_on_path", "timing_law_problem"]


def timing_law_problem(
    arm,
    module: ModuleType,
    path_jets: PathJets,
    redundant: Sequence[int],
    Q: ArrayLike,
    R: ArrayLike,
    R_s: float,
    x0: ArrayLike,
    t_final: float,
    final: Mapping[int, float] | None = None,
) -> OptimalControlProblem:
    """The optimal-control problem of a tip path in ``s`` (module docstring).

    Parameters
    ----------
    arm, module : as for :class:`~flexbvp.ocp.problem.OptimalControlProblem`
    path_jets : callable
        ``path_jets(s, order=4) -> (X, X', X'', X''', X'''')``, each ``(dim, len(s))``.
    redundant : sequence of int
        0-based redundant joints.
    Q : array_like, shape (N_arm, N_arm) or (N, N)
        The arm's state weight (``s, s_dot`` get none), or the whole one.
    R : array_like, shape (nu_arm, nu_arm)
        The redundant joints' weight; ``R_s > 0`` weighs ``s_ddot^2``.
    x0 : array_like, shape (N_arm + 2,)
        The start with ``s(0) = 0`` and ``s_dot(0)`` last.
    t_final : float
        The final time (a first guess when it is free).
    final : mapping, optional
        Fixed final components by index in ``x`` (``resolve_final_states``'s ``fixed``).
    """
    n, r = arm.num_joints, arm.num_elastic
    N_arm = 2 * (n + r)
    N = N_arm + 2
    Q = np.asarray(Q, dtype=float)
    if Q.shape == (N_arm, N_arm):
        padded = np.zeros((N, N))
        padded[:N_arm, :N_arm] = Q
        Q = padded
    R = np.atleast_2d(np.asarray(R, dtype=float))
    R_s = float(R_s)
    if not R_s > 0:
        raise ValueError(f"R_s must be > 0, but is {R_s}.")
    weight = np.zeros((R.shape[0] + 1, R.shape[0] + 1))
    weight[:-1, :-1] = R
    weight[-1, -1] = R_s
    return OptimalControlProblem(
        arm,
        module,
        None,
        redundant,
        Q,
        weight,
        x0,
        t_final,
        dict(final or {}),
        path_jets=path_jets,
    )


def problem_on_path(
    problem, arm, module: ModuleType, x0_arm: ArrayLike, final
) -> OptimalControlProblem:
    """:func:`timing_law_problem` of a problem file whose tip path is in ``s``.

    Parameters
    ----------
    problem : flexbvp.config.Problem
        ``task.path_jets``, ``task.s_dot``, ``task.redundant_joints``, ``task.t_final`` and the
        objective's ``Q`` (``kind: time``: none), ``R`` and ``R_s`` are read.
    arm, module : the arm and its generated optimal-control module
    x0_arm : array_like, shape (N_arm,)
        The arm's start on the path at ``s = 0``.
    final : mapping
        ``{index in x: value}`` (``resolve_final_states(...).fixed``: ``s(tf) = 1`` included).
    """
    task, objective = problem.task, problem.objective
    s_dot_start = task.s_dot[0]
    x0 = np.concatenate(
        [np.asarray(x0_arm, dtype=float), [0.0, 0.0 if s_dot_start is None else s_dot_start]]
    )
    return timing_law_problem(
        arm,
        module,
        task.path_jets,
        tuple(j - 1 for j in task.redundant_joints),
        state_weight(objective, arm.num_joints, arm.num_elastic),
        control_weight(objective),
        path_acceleration_weight(objective),
        x0,
        task.t_final,
        final,
    )


def autonomous_problem(ocp: OptimalControlProblem, R_scale: float = 1.0) -> AutonomousProblem:
    """The necessary conditions of ``ocp`` (on a path in s) in physical time, ``tf`` open.

    ``fun(y)``, ``fun_jac(y)`` are ``ocp.rhs``, ``ocp.rhs_jacobian`` at ``R_scale`` (the problem
    does not depend on ``t``), ``bc``, ``bc_jac`` the fixed-time conditions, and
    ``hamiltonian(y) -> (H, dH/dy)`` with the control at its optimum::

        H = x^T Q x + u^T R u + (barriers and penalties) + lambda^T f(x, u)

    for a :class:`~flexbvp.ocp.limits.LimitedProblem` the smoothing's terms at its ``eps``
    (``barrier_cost``). ``dH/dy = [-lambda'; x']`` from the right-hand side itself: the control
    minimises ``H``, so its partial derivatives are the total ones (the envelope theorem), and
    they are the ones the right-hand side is built from.
    """
    if not ocp.layout.timing:
        raise ValueError(
            "autonomous_problem needs a tip path in s: a path in t depends on t explicitly"
        )
    N = ocp.layout.N
    R_scale = float(R_scale)
    barrier_cost = getattr(ocp, "barrier_cost", None)

    def times(y):
        return np.zeros(np.shape(y)[1])

    def fun(y):
        return ocp.rhs(times(y), y, R_scale)

    def fun_jac(y):
        return ocp.rhs_jacobian(times(y), y, R_scale)

    def hamiltonian(y):
        y = np.asarray(y, dtype=float)
        t = times(y)
        rate = ocp.rhs(t, y, R_scale)
        state, control = ocp.running_cost(t, y, R_scale)
        H = state + control + np.sum(y[N:] * rate[:N], axis=0)
        if barrier_cost is not None:
            H = H + barrier_cost(t, y, R_scale)
        return H, np.vstack([-rate[N:], rate[:N]])

    return AutonomousProblem(fun, fun_jac, ocp.bc, ocp.bc_jacobian, hamiltonian, 2 * N)
