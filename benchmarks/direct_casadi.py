"""An independent direct method on the planning problems: CasADi + IPOPT, Hermite-Simpson.

    python benchmarks/direct_casadi.py [--intervals 100,200,400,800,1600] [--repeats 3]
                                       [--problems paper-joint-velocity,paper-deflection]
                                       [--R 1e-6,...] [--output FILE]

(default output: benchmarks/results/direct.md). ``--problems`` also takes the variants of p1 in
``benchmarks/suite.py`` (same arm and task: ``deflection-tf1``, ``deflection-EIx0.3``, ...), to
see whether a problem the indirect solvers fail on has an optimum at all; ``--R`` replaces the
control weight of every problem by each of the values given (one case per value). Needs the
optional extra ``bench`` (CasADi): ``pip install -e ".[bench]"``; without it the script says so
and exits 2.

flexbvp solves the paper's problems by the indirect method (the state-costate boundary problem
of Pontryagin's conditions). This script transcribes the same optimal-control problems
directly, with a different tool and without any of flexbvp's generated code:

- **p2** (``paper-joint-velocity``, cost ``int theta_dot^T theta_dot + R u^2``): the cost and
  the task involve only the joint angles, so only the kinematics is written. Differential
  states ``theta_1, theta_1'`` with ``u = theta_1''``; ``theta_2`` and ``theta_2'`` are
  algebraic variables tied to them by the task constraint
  ``g = L1 cos(theta_1) + L2 cos(theta_1 + theta_2) - 2 cos(t) = 0`` and its time derivative
  ``g' = 0``, imposed at every node and midpoint (a semi-explicit index-1 DAE).
- **p1** (``paper-deflection``, cost ``int Phi^T Phi + R u^2``): the assumed-modes model of the
  paper's arm written in CasADi symbolics from the *numbers* that
  ``flexbvp.model.links.link_properties`` gives for each link (mass, first moment, inertia,
  modal integrals ``a = int mu phi``, ``b = int mu xi phi``, modal mass and stiffness), with the
  kinetic energy formula of ``flexbvp/model/lagrangian.py``'s docstring; ``M = hessian(T, qd)``
  and ``d = d(M qd)/dq qd - dT/dq + dV/dq`` by CasADi's ``hessian``/``jacobian``. Differential
  states ``theta_1, theta_1', Phi, Phi'``; algebraic ``theta_2, theta_2'`` as in p2;
  ``theta_2''`` from ``g'' = 0`` and ``Phi''`` from the elastic rows of ``M qdd + d = [tau; 0]``.

The model (``ChainArm``) is that of any planar chain of rigid and flexible links
(``benchmarks/variations.py`` varies it): the frames of docs/model.md, each link's kinetic energy
written in its own frame from its modal numbers, a tip payload (point mass and inertia at the
deflected end of the last link), joint and modal damping, gravity along ``-y``, any link data; a
rigid-tip task in x, y or both on any path of ``t`` (written in CasADi from the problem file's
text by ``casadi_path``), any redundant joints (``task.redundant_joints``: differential states
``theta_r, theta_r'``, control ``u = theta_r''``) with the others dependent (algebraic
``theta_d, theta_d'``, their accelerations from ``g'' = 0``, which is affine in them), and any
start (the dependent angles at ``t = 0`` projected onto the task by Newton). The objective is
``deflection``, ``joint_velocity`` (with their ``C``) or ``custom`` (its ``Q``); when ``Q``
weighs the joints alone, only the kinematics is transcribed, as for p2.

The problem's ``limits`` (``flexbvp.config.schema.Limits``) are imposed at every node and
midpoint (``DirectProblem._limited``): the joint torques of the full dynamics (the joint rows of
``M qdd + d``, ``ChainArm.torques``), the joint angles and rates, the box on ``u``, and each
flexible link's tip deflection ``w_i(L_i) = e_i . Phi_i`` (the modes' tip values, 1 for
flexbvp's normalised modes). A torque or tip-deflection limit keeps the elastic coordinates in
the transcription even when the cost weighs the joints alone. ``benchmarks/bench_limits.py``
uses them for the reference optima under limits. With ``least_peak = delta`` the problem is
instead the least-peak one of limits too tight to be met: each limit may be left by its peak
``b_i >= 0`` (in parts of its size, at every node and midpoint), and the objective is ``sum b_i +
delta J / 1e-3`` (``J`` the cost, scaled as the objective is): the smallest excess a motion
needs, against ``flexbvp.direct.least_peak`` (``tests/test_least_peak.py``).

A tip path in the path parameter ``s`` in ``[0, 1]`` with the timing law and the final time
free (``PathTimingProblem``, on ``FreeTimeTranscription``): ``s`` and ``s'`` join the
differential states and ``v = s''`` the controls, the task ``g = X_tip(theta) - X(s)`` with
``g'`` and ``g''`` by the chain rule (``ChainArm.path_in_s``; ``casadi_path`` writes the path of
s), time scaled onto ``tau = t / tf`` in ``[0, 1]`` with ``tf`` a decision variable in its range
(every dynamics equation times ``tf``), cost ``w tf + int (x^T Q x + u^T R u + R_s v^2) dt``,
``s' >= 0`` and the limits at every node and midpoint. ``PathTimingCase`` states such a
problem; ``benchmarks/bench_min_time.py`` uses it for the minimum-time reference.

Before solving, the CasADi model is checked against flexbvp's at random states (``M``, ``d``,
and the reduced ``xdot = f(t, x, u)`` and the torques on states that satisfy the task, and the
path with its two time derivatives against ``task.tip_jets``): that is an independent
derivation of the same model.

Transcription: Hermite-Simpson (separated form) on a mesh graded towards both ends
(``t = tf ((1 - w) s + w (1 - cos(pi s)) / 2)``, w = 0.9), where the optimum has boundary layers;
Simpson quadrature of the cost; IPOPT with CasADi's exact Hessian. Start: the positions of the
``u = 0`` motion (``theta_r = theta_r(0) + theta_r'(0) t``, ``theta_d`` from the constraint,
``Phi = 0``, ``theta_d' = 0``), not flexbvp's solution (``DirectProblem.start_from`` starts
from a given trajectory instead). The mesh is refined (``--intervals``) to show the direct cost
converging.

Timing: the NLP is built outside the timing; the time is that of ``Opti.solve`` (IPOPT), the
median over ``--repeats`` converged solves. flexbvp's time is ``flexbvp.solve`` with
``method="collocation"`` and the model built beforehand (as in ``bench_planner.py``). A run that
did not converge is not a time.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import platform
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "direct.md"
PROBLEMS = ("paper-joint-velocity", "paper-deflection")


def _load(name: str):
    """A built-in example, or a problem of ``benchmarks/suite.py``'s set."""
    from flexbvp import load_example
    from flexbvp.examples import EXAMPLES

    if name in EXAMPLES:
        return load_example(name)
    sys.path.insert(0, str(HERE))
    from suite import PROBLEMS as SUITE

    if name not in SUITE:
        raise SystemExit(f"unknown problem {name!r}: not an example nor in benchmarks/suite.py")
    return SUITE[name][0]()


GRADING = 0.9
# CasADi's expand (the whole NLP as one SX graph, its Hessian derived symbolically) pays for a
# small model; for a larger one, building that graph inside the first solve costs more than the
# iterations (the three-link arm of benchmarks/variations.py, 1332 operations in the reduced
# dynamics against p1's 139: 100 s expanded against 30 s not, N = 100, same 13 iterations)
EXPAND_UP_TO = 500  # operations of ChainArm.accelerations


def _require_casadi(script: str = "direct_casadi.py"):
    try:
        import casadi
    except ImportError:
        print(
            f"{script} needs CasADi, the optional extra 'bench' of flexbvp; install it "
            "with\n"
            '    pip install -e ".[bench]"\n'
            "(from the repository root), or: pip install 'casadi>=3.6'",
            file=sys.stderr,
        )
        sys.exit(2)
    return casadi


# ----------------------------------------------------------------------------- the model


_CASADI_FUNCTIONS = {
    "sin": "sin",
    "cos": "cos",
    "tan": "tan",
    "asin": "asin",
    "acos": "acos",
    "atan": "atan",
    "atan2": "atan2",
    "sinh": "sinh",
    "cosh": "cosh",
    "tanh": "tanh",
    "exp": "exp",
    "log": "log",
    "sqrt": "sqrt",
    "abs": "fabs",
}


def casadi_path(ca, source: str, t, parameter: str = "t"):
    """The task's tip path ``source`` (a problem file's expression of ``parameter``, the time
    ``t`` or the path parameter ``s``) in CasADi symbolics, with the symbol ``t`` standing for it.

    Written from the text with Python's ``ast``, not from flexbvp's parsed expression; the model
    check compares it and its two time derivatives with ``task.tip_jets``. A name other than
    ``parameter``, ``pi`` and ``E`` is refused, so a path in ``s`` that uses ``t`` is too.
    """
    import ast

    def build(node):
        if isinstance(node, ast.Expression):
            return build(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
            return float(node.value)
        if isinstance(node, ast.Name):
            names = {parameter: t, "pi": math.pi, "E": math.e}
            if node.id not in names:
                raise ValueError(f"unknown name {node.id!r} in the path {source!r}")
            return names[node.id]
        if isinstance(node, ast.UnaryOp) and isinstance(node.op, ast.USub | ast.UAdd):
            value = build(node.operand)
            return -value if isinstance(node.op, ast.USub) else value
        if isinstance(node, ast.BinOp):
            left, right = build(node.left), build(node.right)
            ops = {
                ast.Add: lambda a, b: a + b,
                ast.Sub: lambda a, b: a - b,
                ast.Mult: lambda a, b: a * b,
                ast.Div: lambda a, b: a / b,
                ast.Pow: lambda a, b: a**b,
            }
            if type(node.op) in ops:
                return ops[type(node.op)](left, right)
        if (
            isinstance(node, ast.Call)
            and isinstance(node.func, ast.Name)
            and node.func.id in _CASADI_FUNCTIONS
        ):
            return getattr(ca, _CASADI_FUNCTIONS[node.func.id])(*(build(a) for a in node.args))
        raise ValueError(f"cannot write {ast.dump(node)} of the path {source!r} in CasADi")

    return ca.SX(build(ast.parse(source, mode="eval")))


def _turned(ca, angle, vector):
    """``vector`` written in a frame turned by ``angle`` (``R(angle)^T vector``)."""
    c, s = ca.cos(angle), ca.sin(angle)
    return ca.vertcat(c * vector[0] + s * vector[1], -s * vector[0] + c * vector[1])


def _solve_affine(ca, expression, unknowns):
    """The ``unknowns`` that zero ``expression``, which is affine in them (``A z + b = 0``)."""
    A = ca.jacobian(expression, unknowns)
    b = ca.substitute(expression, unknowns, ca.SX.zeros(unknowns.shape))
    # one unknown: the division itself (ca.solve would go through a symbolic QR)
    return -b / A if A.shape == (1, 1) else -ca.solve(A, b)


@dataclasses.dataclass(frozen=True)
class PathInS:
    """The task on a path in ``s`` (``ChainArm.path_in_s``), as CasADi functions:
    ``path(s) -> X, X', X''`` (derivatives in s), ``constraint(s, s', theta, theta') -> g, g'``,
    ``on_path(s, theta, theta') -> g, dg/dtheta_d, theta_d'`` (at s' = 0, for Newton),
    ``accelerations(s, s', v, q, q', u) -> theta'', Phi''`` and ``torques(...) -> tau``."""

    path: object
    constraint: object
    on_path: object
    accelerations: object
    torques: object


_WELL_CONDITIONED = 1e3  # condition number of dg/dtheta_d at the model check's states


class ChainArm:
    """A planar chain of rigid and flexible links in CasADi symbolics, from modal numbers.

    The frames of docs/model.md: ``alpha_i = alpha_(i-1) + theta_i + s_(i-1) . Phi_(i-1)``,
    joint ``i`` at the deflected end of link ``i-1``. Each link's kinetic energy is the closed
    form of docs/model.md, written in its own frame with the velocity of its joint carried from
    link to link; a tip payload (point mass and inertia at the deflected end of the last link),
    joint and modal damping and gravity along ``-y`` are included. The task: the rigid tip in
    x, y or both on any path that ``casadi_path`` can write, any joints redundant
    (``task.redundant_joints``, ``u`` their accelerations) and the others dependent.
    """

    def __init__(self, ca, problem):
        from flexbvp.model.links import link_properties

        task = problem.task
        if task.tip_point != "rigid":
            raise ValueError("the direct model is written for the rigid tip (task.tip_point)")
        links = [link_properties(link) for link in problem.robot.links]
        self.ca = ca
        self.n = n = len(links)
        self.lengths = [p.length for p in links]
        self.r = r = sum(p.num_elastic for p in links)
        self.redundant = [j - 1 for j in task.redundant_joints]
        self.dependent_joints = [j for j in range(n) if j not in self.redundant]
        self.coordinates = task.coordinates
        self.path_sources = [source for source in problem.to_dict()["task"]["tip"].values()]
        gravity = float(problem.robot.gravity)
        th, thd = ca.SX.sym("theta", n), ca.SX.sym("theta_dot", n)
        ph, phd = ca.SX.sym("Phi", r), ca.SX.sym("Phi_dot", r)
        q, qd = ca.vertcat(th, ph), ca.vertcat(thd, phd)

        kinetic = potential = 0
        # rows of Phi giving each flexible link's tip deflection (the tip-deflection limit)
        tip_rows = []
        damping = [] if any(p.joint_damping or np.any(p.modal_damping) for p in links) else None
        # walking out along the chain: the previous link's deflected end (its velocity in that
        # link's frame, its end slope and rate) and the joint's position in the base frame
        end_velocity, slope, slope_rate = ca.SX.zeros(2), 0, 0
        alpha, alpha_dot, joint = 0, 0, ca.SX.zeros(2)
        offset = 0
        for i, p in enumerate(links):
            phi, phi_dot = ph[offset : offset + p.num_elastic], phd[offset : offset + p.num_elastic]
            offset += p.num_elastic
            turn, turn_rate = th[i] + slope, thd[i] + slope_rate
            alpha, alpha_dot = alpha + turn, alpha_dot + turn_rate
            P = _turned(ca, turn, end_velocity)  # the joint's velocity in link i's frame
            twice_t = p.mass * ca.sumsqr(P) + alpha_dot**2 * p.inertia
            twice_t += 2 * P[1] * alpha_dot * p.first_moment
            if p.flexible:
                a, b = ca.DM(p.shape_integral), ca.DM(p.moment_integral)
                modal_mass = ca.DM(p.modal_mass)
                twice_t += (
                    alpha_dot**2 * ca.bilin(modal_mass, phi, phi)
                    + ca.bilin(modal_mass, phi_dot, phi_dot)
                    - 2 * P[0] * alpha_dot * ca.dot(a, phi)
                    + 2 * P[1] * ca.dot(a, phi_dot)
                    + 2 * alpha_dot * ca.dot(b, phi_dot)
                )
                potential += 0.5 * ca.bilin(ca.DM(p.modal_stiffness), phi, phi)
                deflection = ca.dot(ca.DM(p.tip_value), phi)
                row = np.zeros(r)
                row[offset - p.num_elastic : offset] = p.tip_value
                tip_rows.append(row)
                deflection_rate = ca.dot(ca.DM(p.tip_value), phi_dot)
                slope = ca.dot(ca.DM(p.tip_slope), phi)
                slope_rate = ca.dot(ca.DM(p.tip_slope), phi_dot)
            else:
                deflection = deflection_rate = slope = slope_rate = 0
            kinetic += 0.5 * twice_t
            if gravity:
                # height of a point at xi: joint_y + xi sin(alpha) + w(xi) cos(alpha)
                shape = ca.dot(ca.DM(p.shape_integral), phi) if p.flexible else 0
                potential += gravity * (
                    p.mass * joint[1] + p.first_moment * ca.sin(alpha) + shape * ca.cos(alpha)
                )
            if damping is not None:
                damping.append(p.joint_damping * thd[i])
            # the deflected end [L, e.Phi] of link i: its velocity in link i's frame
            end_velocity = (
                P + alpha_dot * ca.vertcat(-deflection, p.length) + ca.vertcat(0, deflection_rate)
            )
            joint = joint + ca.vertcat(
                ca.cos(alpha) * p.length - ca.sin(alpha) * deflection,
                ca.sin(alpha) * p.length + ca.cos(alpha) * deflection,
            )
        payload = problem.robot.payload
        if payload.mass or payload.inertia:
            kinetic += 0.5 * float(payload.mass) * ca.sumsqr(end_velocity)
            kinetic += 0.5 * float(payload.inertia) * (alpha_dot + slope_rate) ** 2
            if gravity:
                potential += gravity * float(payload.mass) * joint[1]
        mass_matrix = ca.hessian(kinetic, qd)[0]
        forcing = (
            ca.mtimes(ca.jacobian(ca.mtimes(mass_matrix, qd), q), qd)
            - ca.gradient(kinetic, q)
            + ca.gradient(potential, q)
        )
        # viscous damping: at the joints, and D Phi' in the elastic rows (written only where
        # present, so that an undamped arm's NLP is the paper's, term for term)
        if damping is not None:
            offset = 0
            for p in links:
                if p.flexible:
                    rates = phd[offset : offset + p.num_elastic]
                    damping.append(ca.mtimes(ca.DM(p.modal_damping), rates))
                    offset += p.num_elastic
            forcing += ca.vertcat(*damping)
        self.dynamics = ca.Function("dynamics", [q, qd], [mass_matrix, forcing])
        self.tip_rows = np.array(tip_rows).reshape(len(tip_rows), r)

        # the task constraint and its derivatives (rigid tip, eqs. 6 and 9); a path in the path
        # parameter s has its own (``path_in_s``), the timing law s(t) being unknown
        self.path_parameter = getattr(task, "path_parameter", "t")
        if self.path_parameter == "t":
            self._task_in_t(th, thd, q, qd)

    def rigid_tip(self, th):
        """The constrained coordinates of the rigid tip (x before y) for joint angles ``th``."""
        ca = self.ca
        absolute = ca.cumsum(th)
        rigid_tip = {
            "x": sum(L * ca.cos(absolute[i]) for i, L in enumerate(self.lengths)),
            "y": sum(L * ca.sin(absolute[i]) for i, L in enumerate(self.lengths)),
        }
        return ca.vertcat(*(rigid_tip[c] for c in self.coordinates))

    def _task_in_t(self, th, thd, q, qd):
        """The task on the path of ``t``: ``constraint``, ``dependent``, ``accelerations`` and
        ``torques`` as functions of ``(t, ...)``."""
        ca, n, r = self.ca, self.n, self.r
        mass_matrix, forcing = self.dynamics(q, qd)
        t = ca.SX.sym("t")
        path = ca.vertcat(*(casadi_path(ca, source, t) for source in self.path_sources))
        self.path = ca.Function(
            "path", [t], [path, ca.jacobian(path, t), ca.jacobian(ca.jacobian(path, t), t)]
        )
        g = self.rigid_tip(th) - path
        g_dot = ca.jacobian(g, th) @ thd + ca.jacobian(g, t)
        thdd = ca.SX.sym("theta_ddot", n)
        g_ddot = ca.jacobian(g_dot, th) @ thd + ca.jacobian(g_dot, thd) @ thdd
        g_ddot += ca.jacobian(g_dot, t)
        self.constraint = ca.Function("constraint", [t, th, thd], [g, g_dot])
        dep, red = self.dependent_joints, self.redundant
        # g and g' are affine in the dependent rates, g'' in the dependent accelerations: the
        # dependent rates and dg/dtheta_d (for Newton on the dependent angles)
        rates = _solve_affine(ca, g_dot, thd[dep])
        self.dependent = ca.Function("dependent", [t, th, thd], [g, ca.jacobian(g, th[dep]), rates])
        u = ca.SX.sym("u", len(red))
        g_ddot = ca.substitute(g_ddot, thdd[red], u)
        theta_ddot = ca.SX.zeros(n)
        theta_ddot[red] = u
        theta_ddot[dep] = _solve_affine(ca, g_ddot, thdd[dep])
        if r:
            M21, M22 = mass_matrix[n:, :n], mass_matrix[n:, n:]
            phi_ddot = -ca.solve(M22, ca.mtimes(M21, theta_ddot) + forcing[n:])
        else:
            phi_ddot = ca.SX.zeros(0)
        self.accelerations = ca.Function("accelerations", [t, q, qd, u], [theta_ddot, phi_ddot])
        # the joint torques of the motion: the joint rows of M qdd + d = [tau; 0] (eq. 1)
        qdd = ca.vertcat(theta_ddot, phi_ddot)
        tau = ca.mtimes(mass_matrix[:n, :], qdd) + forcing[:n]
        self.torques = ca.Function("torques", [t, q, qd, u], [tau])

    def path_in_s(self, sources: list[str]) -> PathInS:
        """The task on a path in the path parameter ``s`` (one text per constrained coordinate,
        x before y), with the timing law ``s(t)`` unknown: ``g = X_tip(theta) - X(s)``,
        ``g' = J theta' - X'(s) s'`` and ``g'' = J theta'' + J' theta' - X'(s) v - X''(s) s'^2``
        with ``v = s''`` (the chain rule; ``'`` on X is d/ds, elsewhere d/dt)."""
        ca, n, r = self.ca, self.n, self.r
        th, thd = ca.SX.sym("theta", n), ca.SX.sym("theta_dot", n)
        ph, phd = ca.SX.sym("Phi", r), ca.SX.sym("Phi_dot", r)
        q, qd = ca.vertcat(th, ph), ca.vertcat(thd, phd)
        s, s_dot, v = ca.SX.sym("s"), ca.SX.sym("s_dot"), ca.SX.sym("v")
        path = ca.vertcat(*(casadi_path(ca, source, s, "s") for source in sources))
        slope = ca.jacobian(path, s)
        curvature = ca.jacobian(slope, s)
        tip = self.rigid_tip(th)
        jacobian = ca.jacobian(tip, th)
        g = tip - path
        g_dot = jacobian @ thd - slope * s_dot
        thdd = ca.SX.sym("theta_ddot", n)
        g_ddot = (
            jacobian @ thdd
            + ca.jacobian(jacobian @ thd, th) @ thd
            - slope * v
            - curvature * s_dot**2
        )
        dep, red = self.dependent_joints, self.redundant
        rates = _solve_affine(ca, g_dot, thd[dep])
        u = ca.SX.sym("u", len(red))
        theta_ddot = ca.SX.zeros(n)
        theta_ddot[red] = u
        theta_ddot[dep] = _solve_affine(ca, ca.substitute(g_ddot, thdd[red], u), thdd[dep])
        mass_matrix, forcing = self.dynamics(q, qd)
        if r:
            M21, M22 = mass_matrix[n:, :n], mass_matrix[n:, n:]
            phi_ddot = -ca.solve(M22, ca.mtimes(M21, theta_ddot) + forcing[n:])
        else:
            phi_ddot = ca.SX.zeros(0)
        tau = ca.mtimes(mass_matrix[:n, :], ca.vertcat(theta_ddot, phi_ddot)) + forcing[:n]
        timed = [s, s_dot, v, q, qd, u]
        return PathInS(
            path=ca.Function("path_s", [s], [path, slope, curvature]),
            constraint=ca.Function("constraint_s", [s, s_dot, th, thd], [g, g_dot]),
            # Newton on the dependent angles at a value of s (their rates at s' = 0)
            on_path=ca.Function(
                "on_path",
                [s, th, thd],
                [g, ca.jacobian(g, th[dep]), ca.substitute(rates, s_dot, 0)],
            ),
            accelerations=ca.Function("accelerations_s", timed, [theta_ddot, phi_ddot]),
            torques=ca.Function("torques_s", timed, [tau]),
        )

    def follow(self, times, theta_red, theta_red_dot, dependent_start, dependent=None):
        """The dependent angles and rates on the task for given redundant ones (rows of
        ``theta_red``, ``theta_red_dot`` at ``times``), by Newton on the constraint from
        ``dependent_start`` at ``times[0]``, continued in time (``times`` sorted).

        ``dependent(t, theta, theta_dot) -> (g, dg/dtheta_d, rates)`` is the task's
        (``self.dependent``) unless given: for a path in s, ``times`` are values of s."""
        dep, red = self.dependent_joints, self.redundant
        dependent = self.dependent if dependent is None else dependent
        angles = np.empty((len(dep), times.size))
        rates = np.empty_like(angles)
        value = np.array(dependent_start, dtype=float)
        theta, theta_dot = np.zeros(self.n), np.zeros(self.n)
        for k, tk in enumerate(times):
            theta[red], theta_dot[red] = theta_red[:, k], theta_red_dot[:, k]
            for _ in range(50):
                theta[dep] = value
                g, slope, _ = dependent(tk, theta, theta_dot)
                step = np.linalg.solve(np.atleast_2d(np.array(slope)), np.array(g).ravel())
                value = value - step
                if np.max(np.abs(step)) < 1e-14:
                    break
            theta[dep] = value
            angles[:, k] = value
            rates[:, k] = np.array(dependent(tk, theta, theta_dot)[2]).ravel()
        return angles, rates

    def initial_dependent(self, problem) -> tuple[np.ndarray, np.ndarray]:
        """The start projected onto the task: the dependent angles at ``t = 0`` (Newton from the
        given values) and their rates from ``g' = 0``."""
        theta = np.array(problem.initial.theta, dtype=float)
        theta_dot = np.array(problem.initial.theta_dot, dtype=float)
        red = self.redundant
        angles, rates = self.follow(
            np.zeros(1), theta[red, None], theta_dot[red, None], theta[self.dependent_joints]
        )
        return angles[:, 0], rates[:, 0]

    def check_against_flexbvp(self, planning, points: int = 200, seed: int = 0) -> dict:
        """Largest relative differences of M, d, xdot and the path's jets from flexbvp's."""
        rng = np.random.default_rng(seed)
        arm, ocp = planning.arm, planning.ocp
        n, r = self.n, self.r
        q = np.vstack(
            [rng.uniform(-np.pi, np.pi, (n, points)), rng.uniform(-0.05, 0.05, (r, points))]
        )
        qd = rng.uniform(-2.0, 2.0, (n + r, points))
        mass_ref, forcing_ref = arm.dynamics(q, qd)
        worst_m = worst_d = 0.0
        for k in range(points):
            mass, forcing = self.dynamics(q[:, k], qd[:, k])
            mass, forcing = np.array(mass), np.array(forcing).ravel()
            worst_m = max(
                worst_m,
                np.max(np.abs(mass - mass_ref[:, :, k])) / np.max(np.abs(mass_ref[:, :, k])),
            )
            worst_d = max(
                worst_d,
                np.max(np.abs(forcing - forcing_ref[:, k]))
                / (1 + np.max(np.abs(forcing_ref[:, k]))),
            )
        # reduced dynamics on states that satisfy the task (dependent angles by Newton)
        tf = float(planning.problem.task.t_final)
        t, theta = self._states_on_task(rng, points, tf)
        points = t.size
        theta_dot = rng.uniform(-1.0, 1.0, (n, points))
        for k in range(points):
            rates = self.dependent(t[k], theta[:, k], theta_dot[:, k])[2]
            theta_dot[self.dependent_joints, k] = np.array(rates).ravel()
        phi = rng.uniform(-0.05, 0.05, (r, points))
        phid = rng.uniform(-0.5, 0.5, (r, points))
        u = rng.uniform(-10.0, 10.0, (len(self.redundant), points))
        x = np.vstack([theta, theta_dot, phi, phid])
        xdot_ref = ocp.state_derivative(t, x, u)
        # flexbvp's torques of its own accelerations, against this model's
        q_ref, qd_ref = np.vstack([theta, phi]), np.vstack([theta_dot, phid])
        qdd_ref = np.vstack([xdot_ref[n : 2 * n], xdot_ref[2 * n + r :]])
        tau_ref = arm.torques(q_ref, qd_ref, qdd_ref)
        worst_f = worst_tau = 0.0
        for k in range(points):
            tau = np.array(self.torques(t[k], q_ref[:, k], qd_ref[:, k], u[:, k])).ravel()
            worst_tau = max(
                worst_tau, np.max(np.abs(tau - tau_ref[:, k])) / (1 + np.max(np.abs(tau_ref[:, k])))
            )
            thdd, phdd = self.accelerations(
                t[k],
                np.concatenate([theta[:, k], phi[:, k]]),
                np.concatenate([theta_dot[:, k], phid[:, k]]),
                u[:, k],
            )
            mine = np.concatenate(
                [theta_dot[:, k], np.array(thdd).ravel(), phid[:, k], np.array(phdd).ravel()]
            )
            worst_f = max(
                worst_f,
                np.max(np.abs(mine - xdot_ref[:, k])) / (1 + np.max(np.abs(xdot_ref[:, k]))),
            )
        # the path and its derivatives against the task's jets
        times = np.linspace(0.0, tf, 101)
        jets = planning.problem.task.tip_jets(times)
        mine = [np.array([np.array(self.path(tk)[k]).ravel() for tk in times]).T for k in range(3)]
        worst_p = max(
            float(np.max(np.abs(mine[k] - jets[k])) / (1 + np.max(np.abs(jets[k]))))
            for k in range(3)
        )
        return {
            "mass_matrix": worst_m,
            "forcing": worst_d,
            "xdot": worst_f,
            "torque": worst_tau,
            "path": worst_p,
            "points": points,
        }

    def _states_on_task(self, rng, points: int, tf: float):
        """Random ``(t, theta)`` on the task: the dependent angles by Newton from random ones,
        kept where it converged away from singular configurations (where both reductions lose
        digits as the condition number of dg/dtheta_d grows)."""
        dep = self.dependent_joints
        times, found = [], []
        for _ in range(20 * points):
            tk, theta = rng.uniform(0.0, tf), rng.uniform(-np.pi, np.pi, self.n)
            for _ in range(30):
                g, slope, _ = self.dependent(tk, theta, np.zeros(self.n))
                slope = np.atleast_2d(np.array(slope))
                if np.linalg.cond(slope) > _WELL_CONDITIONED:
                    break
                theta[dep] -= np.linalg.solve(slope, np.array(g).ravel())
            g, slope, _ = self.dependent(tk, theta, np.zeros(self.n))
            on_task = np.max(np.abs(np.array(g))) < 1e-12
            if on_task and np.linalg.cond(np.array(slope)) < _WELL_CONDITIONED:
                times.append(tk)
                found.append(theta)
                if len(times) == points:
                    break
        return np.array(times), np.array(found).T


# ----------------------------------------------------------------------------- transcription


def graded_mesh(t_final: float, intervals: int, grading: float = GRADING) -> np.ndarray:
    s = np.linspace(0.0, 1.0, intervals + 1)
    return t_final * ((1 - grading) * s + grading * (1 - np.cos(np.pi * s)) / 2)


def _joint_vector(ca, n: int, redundant, dependent, of_redundant, of_dependent):
    """A joint-ordered vector (angles or rates) from its redundant and dependent parts."""
    joints = ca.SX.zeros(n)
    joints[redundant] = of_redundant
    joints[dependent] = of_dependent
    return joints


def state_weight(problem, n: int, r: int) -> np.ndarray:
    """``Q`` of ``F = x^T Q x + u^T R u`` on ``x = [theta, theta', Phi, Phi']`` (eqs. 13-15)."""
    objective = problem.objective
    if objective.kind == "custom":
        return np.asarray(objective.Q, dtype=float)
    Q = np.zeros((2 * (n + r), 2 * (n + r)))
    block = slice(2 * n, 2 * n + r) if objective.kind == "deflection" else slice(n, 2 * n)
    Q[block, block] = np.asarray(objective.C, dtype=float)
    return Q


class DirectProblem:
    """Hermite-Simpson transcription of the planning problem, built once, solved many times.

    Differential states ``x = [theta_r, theta_r', Phi, Phi']`` (the redundant joints, then the
    elastic coordinates; only ``theta_r, theta_r'`` when the cost involves the joints alone, as
    p2's, whose optimum the flexible model does not enter), algebraic ``z = [theta_d, theta_d']``
    (the dependent joints, tied to the task by ``g = 0`` and ``g' = 0`` at every node and
    midpoint), control ``u = theta_r''``. ``full_model`` keeps the elastic coordinates (and
    the full dynamics) whatever the cost weighs: the same arm as flexbvp's boundary problem,
    which always has them.
    """

    def __init__(
        self,
        ca,
        arm: ChainArm,
        problem,
        intervals: int,
        max_seconds: float | None = None,
        limits=None,
        full_model: bool = False,
        least_peak: float | None = None,
    ):
        self.ca = ca
        self.kind = problem.objective.kind
        n, r = arm.n, arm.r
        red, dep = arm.redundant, arm.dependent_joints
        nr, nd = len(red), len(dep)
        Q = state_weight(problem, n, r)
        R = np.asarray(problem.objective.R, dtype=float)
        tf = float(problem.task.t_final)
        self.R, self.tf = R, tf
        self.redundant, self.dependent = red, dep
        self.limits = problem.limits if limits is None else limits
        weighs_phi = bool(np.any(Q[2 * n :, :]) or np.any(Q[:, 2 * n :]))
        # a torque or tip-deflection limit needs the elastic coordinates whatever the cost weighs
        flexible = bool(r) and (
            full_model
            or weighs_phi
            or bool(self.limits.intervals("torque"))
            or bool(self.limits.intervals("tip_deflection"))
        )
        nx = 2 * nr + (2 * r if flexible else 0)
        t, x, z, u = ca.SX.sym("t"), ca.SX.sym("x", nx), ca.SX.sym("z", 2 * nd), ca.SX.sym("u", nr)
        th = _joint_vector(ca, n, red, dep, x[:nr], z[:nd])
        thd = _joint_vector(ca, n, red, dep, x[nr : 2 * nr], z[nd:])
        g, g_dot = arm.constraint(t, th, thd)
        if flexible:
            ph, phd = x[2 * nr : 2 * nr + r], x[2 * nr + r :]
            _, phi_ddot = arm.accelerations(t, ca.vertcat(th, ph), ca.vertcat(thd, phd), u)
            xdot = ca.vertcat(x[nr : 2 * nr], u, phd, phi_ddot)
            state = ca.vertcat(th, thd, ph, phd)
        else:
            xdot = ca.vertcat(x[nr:], u)
            state = ca.vertcat(th, thd)
            Q = Q[: 2 * n, : 2 * n]
        # only Q's nonzero entries enter the graph
        running = ca.bilin(ca.sparsify(ca.DM(Q)), state, state) + ca.bilin(ca.DM(R), u, u)
        f = ca.Function("f", [t, x, z, u], [xdot])
        self.n, self.nr, self.nd = n, nr, nd
        self.path_names, path_values, lower, upper = self._limited(arm, t, x, z, u, th, thd)
        path = ca.Function("path", [t, x, z, u], [path_values])
        # every joint's torque, reported whether limited or not (needs the elastic coordinates)
        self.torques = None
        if flexible or not r:
            q = ca.vertcat(th, x[2 * nr : 2 * nr + r]) if r else th
            qd = ca.vertcat(thd, x[2 * nr + r :]) if r else thd
            self.torques = ca.Function("tau", [t, x, z, u], [arm.torques(t, q, qd, u)])
        alg = ca.Function("alg", [t, x, z], [ca.vertcat(g, g_dot)])
        cost = ca.Function("L", [x, z, u], [running])
        self.r = r if flexible else 0

        mesh = graded_mesh(tf, intervals)
        h = np.diff(mesh)
        mid = mesh[:-1] + h / 2
        self.mesh, self.mid, self.h = mesh, mid, h
        opti = ca.Opti()
        X, Z, U = (
            opti.variable(nx, intervals + 1),
            opti.variable(2 * nd, intervals + 1),
            opti.variable(nr, intervals + 1),
        )
        XM, ZM, UM = (
            opti.variable(nx, intervals),
            opti.variable(2 * nd, intervals),
            opti.variable(nr, intervals),
        )
        fn = f.map(intervals + 1)
        fm = f.map(intervals)
        F = fn(ca.DM(mesh).T, X, Z, U)
        FM = fm(ca.DM(mid).T, XM, ZM, UM)
        H = ca.repmat(ca.DM(h).T, nx, 1)
        opti.subject_to(XM == (X[:, :-1] + X[:, 1:]) / 2 + H / 8 * (F[:, :-1] - F[:, 1:]))
        opti.subject_to(X[:, 1:] == X[:, :-1] + H / 6 * (F[:, :-1] + 4 * FM + F[:, 1:]))
        opti.subject_to(alg.map(intervals + 1)(ca.DM(mesh).T, X, Z) == 0)
        opti.subject_to(alg.map(intervals)(ca.DM(mid).T, XM, ZM) == 0)
        # the limits at every node and midpoint (the collocation points of Hermite-Simpson);
        # with least_peak each limit may be left by its peak b (in parts of its size, b >= 0)
        self.peaks = None
        if least_peak is not None:
            if not self.path_names:
                raise ValueError("least_peak needs limits")
            self.peaks = opti.variable(len(self.path_names))
            opti.subject_to(self.peaks >= 0)
            opti.set_initial(self.peaks, 1e3)
        if self.path_names:
            for times, Xv, Zv, Uv in ((mesh, X, Z, U), (mid, XM, ZM, UM)):
                values = path.map(times.size)(ca.DM(times).T, Xv, Zv, Uv)
                for row, (lo, hi) in enumerate(zip(lower, upper, strict=True)):
                    room = 0.0
                    if self.peaks is not None:
                        finite = [abs(v) for v in (lo, hi) if np.isfinite(v)]
                        size = 0.5 * (hi - lo) if len(finite) == 2 else (finite[0] or 1.0)
                        room = self.peaks[row] * size
                    if np.isfinite(lo):
                        opti.subject_to(values[row, :] >= lo - room)
                    if np.isfinite(hi):
                        opti.subject_to(values[row, :] <= hi + room)
        self.path, self.path_lower, self.path_upper = path, np.array(lower), np.array(upper)
        theta0 = np.asarray(problem.initial.theta, dtype=float)
        theta_dot0 = np.asarray(problem.initial.theta_dot, dtype=float)
        x0 = np.zeros(nx)
        x0[:nr], x0[nr : 2 * nr] = theta0[red], theta_dot0[red]
        if flexible:
            x0[2 * nr : 2 * nr + r] = np.asarray(problem.initial.phi, dtype=float)
            x0[2 * nr + r :] = np.asarray(problem.initial.phi_dot, dtype=float)
        opti.subject_to(X[:, 0] == x0)
        for index, value in self._final_conditions(problem, flexible):
            block, row = index
            opti.subject_to((X if block == "X" else Z)[row, -1] == value)
        Ln, Lm = cost.map(intervals + 1)(X, Z, U), cost.map(intervals)(XM, ZM, UM)
        objective = ca.sum2(ca.DM(h).T / 6 * (Ln[:, :-1] + 4 * Lm + Ln[:, 1:]))
        # the costs are of order 1e-3 (p1) to 1e-1 (p2): scale so IPOPT's tolerance means something
        self.objective_scale = 1.0 / (1e-3 if weighs_phi else 1e-1)
        if self.peaks is None:
            opti.minimize(self.objective_scale * objective)
        else:
            # the least-peak problem: the sum of the limits' peaks (in parts of their sizes),
            # the scaled cost a small second term that chooses among the plans of least peak
            opti.minimize(ca.sum1(self.peaks) + least_peak * self.objective_scale * objective)
        ipopt = {
            "print_level": 0,
            "tol": 1e-10,
            "acceptable_iter": 0,
            "max_iter": 3000,
            "sb": "yes",
        }
        if max_seconds is not None:
            ipopt["max_wall_time"] = float(max_seconds)
        expand = arm.accelerations.n_instructions() <= EXPAND_UP_TO
        opti.solver("ipopt", {"print_time": False, "expand": expand}, ipopt)
        self.opti, self.vars = opti, (X, Z, U, XM, ZM, UM)
        self.objective_expr, self.nx, self.intervals = objective, nx, intervals
        self.dependent_0 = arm.initial_dependent(problem)[0]
        self._initial_guess(arm, x0)

    def _limited(self, arm: ChainArm, t, x, z, u, th, thd):
        """The limited quantities as CasADi expressions of one collocation point's variables:
        their names (``(kind, index)``, 0-based items as in ``Limits``), the stacked values and
        their lower and upper bounds (infinite on an open side).

        The torque is that of the full dynamics (``ChainArm.torques``), the tip deflection
        ``w_i(L_i) = e_i . Phi_i`` with the tip values of link i's modes (``ChainArm.tip_rows``).
        """
        ca, limits, nr = self.ca, self.limits, self.nr
        values = {"joint_angle": th, "joint_velocity": thd, "acceleration": u}
        if limits.intervals("torque") or limits.intervals("tip_deflection"):
            r = arm.r
            ph, phd = x[2 * nr : 2 * nr + r], x[2 * nr + r : 2 * nr + 2 * r]
            q, qd = ca.vertcat(th, ph), ca.vertcat(thd, phd)
            values["torque"] = arm.torques(t, q, qd, u)
            values["tip_deflection"] = ca.mtimes(ca.DM(arm.tip_rows), ph)
        names, rows, lower, upper = [], [], [], []
        for kind in limits.KINDS:
            for index, lo, hi in limits.intervals(kind):
                names.append((kind, index))
                rows.append(values[kind][index])
                lower.append(lo)
                upper.append(hi)
        return names, (ca.vertcat(*rows) if rows else ca.SX.zeros(0)), lower, upper

    def _final_conditions(self, problem, flexible: bool) -> list[tuple[tuple[str, int], float]]:
        """``((block, row), value)`` of the states ``final:`` fixes at the last node.

        The dependent joints' angles and rates are the algebraic unknowns ``Z``, tied to ``X``
        by the task at every node. ``final:`` gives a block for all joints or for none, so the
        redundant joints' values (or rates) are fixed whenever the dependent ones' are, and
        with them the task decides the dependent ones: only the redundant joints' are imposed
        (a constraint implied by the others would leave IPOPT with linearly dependent
        constraint gradients). Whether the request agrees with the task is flexbvp's check,
        not repeated here.
        """
        final, nr, r = problem.final, self.nr, self.r
        conditions = []
        for name, first_row in (("theta", 0), ("theta_dot", nr)):
            values = getattr(final, name)
            if values is None:
                continue
            rows = enumerate(self.redundant)
            conditions += [(("X", first_row + k), float(values[joint])) for k, joint in rows]
        for name, first_row in (("phi", 2 * nr), ("phi_dot", 2 * nr + r)):
            values = getattr(final, name)
            if values is None:
                continue
            if not flexible:
                raise ValueError("final phi / phi_dot need the deflection objective here")
            conditions += [(("X", first_row + k), float(v)) for k, v in enumerate(values)]
        return conditions

    def _initial_guess(self, arm, x0):
        """The positions of the ``u = 0`` motion: the redundant joints move at their initial
        rates, the dependent ones follow the task (continued in time from the projected start),
        Phi = 0; the dependent rates are 0.

        They are left at zero, not at their values on the task: from the consistent rates IPOPT
        takes several times more iterations to the same optimum (measured on p1, in
        benchmarks/README.md).
        """
        X, Z, U, XM, ZM, UM = self.vars
        nr = self.nr
        times = np.concatenate([self.mesh, self.mid])
        order = np.argsort(times, kind="stable")
        angles = x0[:nr, None] + x0[nr : 2 * nr, None] * times[order]
        rates = np.repeat(x0[nr : 2 * nr, None], times.size, axis=1)
        following, _ = arm.follow(times[order], angles, rates, self.dependent_0)
        guess = np.zeros((self.nx, times.size))
        guess[:nr, order], guess[nr : 2 * nr, order] = angles, rates
        dependent = np.zeros((2 * self.nd, times.size))
        dependent[: self.nd, order] = following
        nodes = self.mesh.size
        self.opti.set_initial(X, guess[:, :nodes])
        self.opti.set_initial(Z, dependent[:, :nodes])
        self.opti.set_initial(XM, guess[:, nodes:])
        self.opti.set_initial(ZM, dependent[:, nodes:])
        self.opti.set_initial(U, 0)
        self.opti.set_initial(UM, 0)

    def start_from(self, trajectory) -> None:
        """Start IPOPT from a given trajectory instead: ``trajectory(t)`` returns a dict with
        ``theta``, ``theta_dot`` (n, m), ``phi``, ``phi_dot`` (r, m) and ``u`` (n - s, m), e.g.
        ``flexbvp``'s ``Solution.evaluate``."""
        X, Z, U, XM, ZM, UM = self.vars
        r, red, dep = self.r, self.redundant, self.dependent
        for times, Xv, Zv, Uv in ((self.mesh, X, Z, U), (self.mid, XM, ZM, UM)):
            s = trajectory(times)
            theta, theta_dot = np.atleast_2d(s["theta"]), np.atleast_2d(s["theta_dot"])
            parts = [theta[red], theta_dot[red]] + ([s["phi"], s["phi_dot"]] if r else [])
            self.opti.set_initial(Xv, np.vstack(parts))
            self.opti.set_initial(Zv, np.vstack([theta[dep], theta_dot[dep]]))
            self.opti.set_initial(Uv, np.atleast_2d(s["u"]))

    def solve(self) -> dict:
        started = time.perf_counter()
        try:
            sol = self.opti.solve()
            ok = True
        except RuntimeError:  # IPOPT did not succeed: Opti raises, its last iterate is in debug
            sol = self.opti.debug
            ok = False
        elapsed = time.perf_counter() - started
        stats = self.opti.stats()
        X, Z, U, XM, ZM, UM = (np.atleast_2d(np.array(sol.value(v))) for v in self.vars)
        # a single row comes back as a row, a single column (one node) never happens
        r, nr, nd = self.r, self.nr, self.nd
        red, dep = self.redundant, self.dependent
        node_w = np.zeros(self.intervals + 1)
        node_w[:-1] += self.h / 6
        node_w[1:] += self.h / 6
        mid_w = 4 * self.h / 6

        def simpson(at_nodes, at_mids):
            return float(node_w @ at_nodes + mid_w @ at_mids)

        def joints(Xv, Zv, part):
            values = np.empty((self.n, Xv.shape[1]))
            values[red] = Xv[part * nr : (part + 1) * nr]
            values[dep] = Zv[part * nd : (part + 1) * nd]
            return values

        def control(Uv):
            return np.einsum("im,ij,jm->m", Uv, self.R, Uv)

        control_cost = simpson(control(U), control(UM))
        J1 = (
            simpson(
                np.sum(X[2 * nr : 2 * nr + r] ** 2, axis=0),
                np.sum(XM[2 * nr : 2 * nr + r] ** 2, axis=0),
            )
            if r
            else float("nan")
        )
        J2 = simpson(np.sum(joints(X, Z, 1) ** 2, axis=0), np.sum(joints(XM, ZM, 1) ** 2, axis=0))
        cost = float(sol.value(self.objective_expr))
        # the limited quantities and the torques at every collocation point, in time order
        times = np.concatenate([self.mesh, self.mid])
        order = np.argsort(times, kind="stable")

        def at_points(function):
            parts = [
                np.array(function.map(tv.size)(tv[None, :], Xv, Zv, Uv)).reshape(-1, tv.size)
                for tv, Xv, Zv, Uv in ((self.mesh, X, Z, U), (self.mid, XM, ZM, UM))
            ]
            return np.hstack(parts)[:, order]

        return {
            "points_t": times[order],
            "limited": at_points(self.path),
            "torque": None if self.torques is None else at_points(self.torques),
            "success": ok and bool(stats.get("success", False)),
            "status": str(stats.get("return_status", "")),
            "iterations": int(stats.get("iter_count", -1)),
            "time_s": elapsed,
            "cost": cost,
            "control": control_cost,
            "state": cost - control_cost,
            "J_deflection": J1,
            "J_joint_velocity": J2,
            "t": self.mesh,
            "theta": joints(X, Z, 0),
            "theta_dot": joints(X, Z, 1),
            "phi_dot": X[2 * nr + r :] if r else None,
            "dependent_0_offset": float(np.max(np.abs(Z[:nd, 0] - self.dependent_0))),
            "u": U,
            "phi": X[2 * nr : 2 * nr + r] if r else None,
            "peaks": None if self.peaks is None else np.atleast_1d(sol.value(self.peaks)),
        }


# ----------------------------------------------------------------------------- free final time


class FreeTimeTranscription:
    """Hermite-Simpson (separated form) with the final time ``tf`` a decision variable.

    Time is scaled onto ``tau`` in ``[0, 1]`` (``t = tf tau``): every dynamics equation is
    ``dx/dtau = tf f(x, z, u)`` and the cost ``w tf + tf int_0^1 L(x, z, u) dtau`` (Simpson
    quadrature), ``tf`` within ``t_final_range`` (an equality when both ends are equal). The
    algebraic equations ``alg(x, z) = 0`` and the path inequalities ``lower <= path(x, z, u) <=
    upper`` hold at every node and midpoint. Autonomous problems only (no explicit ``t``).
    Nothing here knows the arm: ``PathTimingProblem`` builds on it, and the tests solve the
    double integrator's minimum-time problems with it. ``mesh`` gives the nodes in ``tau``
    (``intervals + 1`` of them, from 0 to 1) instead of ``graded_mesh``'s: a mesh refined
    around known junctions (``bench_min_time.refined_mesh``).
    """

    def __init__(
        self,
        ca,
        f,
        running,
        sizes: tuple[int, int, int],
        intervals: int,
        t_final_range: tuple[float, float],
        time_weight: float = 0.0,
        *,
        alg=None,
        path=None,
        path_lower=(),
        path_upper=(),
        grading: float = 0.0,
        objective_scale: float = 1.0,
        expand: bool = True,
        max_seconds: float | None = None,
        mesh: np.ndarray | None = None,
    ):
        nx, nz, nu = sizes
        if mesh is not None:
            # an explicit mesh in tau (for one refined around known junctions)
            mesh = np.asarray(mesh, dtype=float)
            if mesh.size != intervals + 1 or mesh[0] != 0.0 or mesh[-1] != 1.0:
                raise ValueError("mesh: intervals + 1 increasing nodes from 0 to 1")
            if np.any(np.diff(mesh) <= 0):
                raise ValueError("mesh: the nodes must increase")
        self.ca, self.sizes, self.intervals = ca, sizes, intervals
        self.tau = tau = graded_mesh(1.0, intervals, grading) if mesh is None else mesh
        self.h = h = np.diff(tau)
        self.tau_mid = tau[:-1] + h / 2
        opti = ca.Opti()
        N = intervals
        T = opti.variable()
        X, XM = opti.variable(nx, N + 1), opti.variable(nx, N)
        U, UM = opti.variable(nu, N + 1), opti.variable(nu, N)
        if nz:
            Z, ZM = opti.variable(nz, N + 1), opti.variable(nz, N)
        else:  # no algebraic variables: empty matrices in their place
            Z, ZM = ca.DM.zeros(0, N + 1), ca.DM.zeros(0, N)
        F, FM = f.map(N + 1)(X, Z, U), f.map(N)(XM, ZM, UM)
        H = ca.repmat(ca.DM(h).T, nx, 1)
        opti.subject_to(XM == (X[:, :-1] + X[:, 1:]) / 2 + T * H / 8 * (F[:, :-1] - F[:, 1:]))
        opti.subject_to(X[:, 1:] == X[:, :-1] + T * H / 6 * (F[:, :-1] + 4 * FM + F[:, 1:]))
        if alg is not None:
            opti.subject_to(alg.map(N + 1)(X, Z) == 0)
            opti.subject_to(alg.map(N)(XM, ZM) == 0)
        if path is not None:
            for Xv, Zv, Uv, m in ((X, Z, U, N + 1), (XM, ZM, UM, N)):
                values = path.map(m)(Xv, Zv, Uv)
                for row, (lo, hi) in enumerate(zip(path_lower, path_upper, strict=True)):
                    if np.isfinite(lo):
                        opti.subject_to(values[row, :] >= lo)
                    if np.isfinite(hi):
                        opti.subject_to(values[row, :] <= hi)
        lo, hi = (float(v) for v in t_final_range)
        if lo == hi:
            opti.subject_to(T == lo)
        else:
            opti.subject_to(opti.bounded(lo, T, hi))
        Ln, Lm = running.map(N + 1)(X, Z, U), running.map(N)(XM, ZM, UM)
        integral = ca.sum2(ca.DM(h).T / 6 * (Ln[:, :-1] + 4 * Lm + Ln[:, 1:]))
        self.integral_expr = T * integral
        self.objective_expr = time_weight * T + T * integral
        opti.minimize(objective_scale * self.objective_expr)
        ipopt = {
            "print_level": 0,
            "tol": 1e-10,
            "acceptable_iter": 0,
            "max_iter": 3000,
            "sb": "yes",
        }
        if max_seconds is not None:
            ipopt["max_wall_time"] = float(max_seconds)
        opti.solver("ipopt", {"print_time": False, "expand": expand}, ipopt)
        self.opti, self.T = opti, T
        self.vars = (X, Z, U, XM, ZM, UM)
        self.path, self.t_final_range = path, (lo, hi)

    def fix(self, node: int, row: int, value: float) -> None:
        """State ``row`` at mesh node ``node`` (0 the start, -1 the end) equal to ``value``."""
        self.opti.subject_to(self.vars[0][row, node] == value)

    def start(self, t_final: float, trajectory) -> None:
        """IPOPT's start: ``t_final`` and ``trajectory(tau) -> (x, z, u)`` (arrays of shape
        ``(size, m)``) at the nodes and midpoints."""
        X, Z, U, XM, ZM, UM = self.vars
        self.opti.set_initial(self.T, t_final)
        for tau, Xv, Zv, Uv in ((self.tau, X, Z, U), (self.tau_mid, XM, ZM, UM)):
            x, z, u = trajectory(tau)
            self.opti.set_initial(Xv, x)
            if self.sizes[1]:
                self.opti.set_initial(Zv, z)
            self.opti.set_initial(Uv, u)

    def start_from(self, result: dict) -> None:
        """IPOPT's start from a solution on another mesh (linear interpolation in tau)."""

        def trajectory(tau):
            def at(name):
                values = np.hstack([result[name], result[name + "_mid"]])
                grid = np.concatenate([result["tau"], result["tau_mid"]])
                order = np.argsort(grid, kind="stable")
                return np.vstack([np.interp(tau, grid[order], row[order]) for row in values])

            return at("x"), (at("z") if self.sizes[1] else None), at("u")

        self.start(result["t_final"], trajectory)

    def solve(self) -> dict:
        started = time.perf_counter()
        try:
            sol = self.opti.solve()
            ok = True
        except RuntimeError:  # IPOPT did not succeed: its last iterate is in debug
            sol = self.opti.debug
            ok = False
        elapsed = time.perf_counter() - started
        stats = self.opti.stats()
        X, Z, U, XM, ZM, UM = self.vars
        nx, nz, nu = self.sizes

        def value(v, rows, columns):
            return np.array(sol.value(v)).reshape(rows, columns) if rows else np.zeros((0, columns))

        N = self.intervals
        t_final = float(sol.value(self.T))
        result = {
            "success": ok and bool(stats.get("success", False)),
            "status": str(stats.get("return_status", "")),
            "iterations": int(stats.get("iter_count", -1)),
            "time_s": elapsed,
            "t_final": t_final,
            "cost": float(sol.value(self.objective_expr)),
            "integral": float(sol.value(self.integral_expr)),
            "tau": self.tau,
            "tau_mid": self.tau_mid,
            "x": value(X, nx, N + 1),
            "x_mid": value(XM, nx, N),
            "z": value(Z, nz, N + 1) if nz else np.zeros((0, N + 1)),
            "z_mid": value(ZM, nz, N) if nz else np.zeros((0, N)),
            "u": value(U, nu, N + 1),
            "u_mid": value(UM, nu, N),
        }
        # every collocation point in time order, with the path quantities there
        points = np.concatenate([self.tau, self.tau_mid])
        order = np.argsort(points, kind="stable")
        result["points_t"] = t_final * points[order]
        result["order"] = order
        if self.path is not None:
            parts = [
                np.array(self.path.map(m)(result[x], result[z], result[u])).reshape(-1, m)
                for x, z, u, m in (("x", "z", "u", N + 1), ("x_mid", "z_mid", "u_mid", N))
            ]
            result["limited"] = np.hstack(parts)[:, order]
        return result


@dataclasses.dataclass(frozen=True)
class PathTimingCase:
    """A planning problem on a path in the path parameter ``s`` in ``[0, 1]`` with free timing.

    ``problem`` gives the arm, the start, the final states, the limits and the objective's
    ``R`` (and ``Q`` when the objective is not ``time``); the fields here are the ones the
    problem file is gaining for a path in s (``task.tip`` in s, ``task.s_dot``,
    ``task.t_final: free`` with ``t_final_range``, ``objective.R_s``, ``objective.time``), so
    that a case can be stated before the file takes them (``from_problem`` reads them when
    present).
    """

    problem: object
    path: tuple[str, ...]  # X(s), one text per constrained coordinate (x before y)
    t_final_range: tuple[float, float]
    t_final_guess: float
    time_weight: float = 1.0
    R_s: float | None = None  # weight of v^2 = s''^2; None: R's mean diagonal entry
    s_dot: tuple[float | None, float | None] = (0.0, None)  # at t = 0 and t = tf; None: free
    minimum_time: bool = True  # Q = 0 (objective kind time); else the problem's Q
    limits: object = None  # None: the problem's

    @classmethod
    def from_problem(cls, problem, **overrides) -> PathTimingCase:
        """The case a problem file states (fields read where the schema has them), with
        ``overrides`` replacing any of them."""
        task, objective = problem.task, problem.objective
        fields = {
            "problem": problem,
            "path": tuple(problem.to_dict()["task"]["tip"].values()),
            "t_final_range": getattr(task, "t_final_range", None) or (task.t_final, task.t_final),
            "t_final_guess": float(task.t_final),
            "time_weight": getattr(
                objective, "time_weight", 1.0 if objective.kind == "time" else 0
            ),
            "R_s": getattr(objective, "R_s", None),
            "s_dot": tuple(getattr(task, "s_dot", (0.0, None))),
            "minimum_time": objective.kind == "time",
        }
        fields.update(overrides)
        return cls(**fields)

    @property
    def weight_s(self) -> float:
        R = np.atleast_2d(np.asarray(self.problem.objective.R, dtype=float))
        return float(np.mean(np.diag(R))) if self.R_s is None else float(self.R_s)


class PathTimingProblem:
    """The arm on a path in ``s`` with the timing law and ``tf`` free, by ``FreeTimeTranscription``.

    Differential states ``x = [theta_r, theta_r', Phi, Phi', s, s']``, algebraic
    ``z = [theta_d, theta_d']`` tied to the task by ``g = 0``, ``g' = 0`` (``ChainArm.path_in_s``)
    at every node and midpoint, controls ``[u, v]`` with ``u = theta_r''`` and ``v = s''``.
    Cost ``w tf + int (x^T Q x + u^T R u + R_s v^2) dt``; ``s' >= 0`` at every node and midpoint
    with the problem's limits (torques of the full dynamics); start ``s = 0`` with the problem's
    start (the dependent angles projected onto the task at s = 0), end ``s = 1`` with
    ``final:``'s states. ``s_dot`` gives ``s'`` at either end (None: free).

    ``prescribed_timing=True`` forces ``s = t / tf`` (``s' tf = 1`` at the start and ``v = 0``
    at every node and midpoint, no end condition on s or s'): with ``tf`` fixed, the problem
    on the path ``X(s)`` is then the one on the path ``X(t / tf)`` of ``t``, a check of this
    transcription against ``DirectProblem``.
    """

    def __init__(
        self,
        ca,
        arm: ChainArm,
        case: PathTimingCase,
        intervals: int,
        *,
        grading: float = 0.0,
        prescribed_timing: bool = False,
        max_seconds: float | None = None,
        mesh: np.ndarray | None = None,
    ):
        problem = case.problem
        n, r = arm.n, arm.r
        red, dep = arm.redundant, arm.dependent_joints
        nr, nd = len(red), len(dep)
        self.arm, self.case, self.n, self.r, self.nr, self.nd = arm, case, n, r, nr, nd
        self.limits = problem.limits if case.limits is None else case.limits
        task = arm.path_in_s(list(case.path))
        self.task = task
        nx = 2 * nr + 2 * r + 2
        self.s_row, self.s_dot_row = nx - 2, nx - 1
        x, z, w = ca.SX.sym("x", nx), ca.SX.sym("z", 2 * nd), ca.SX.sym("w", nr + 1)
        u, v = w[:nr], w[nr]
        th = _joint_vector(ca, n, red, dep, x[:nr], z[:nd])
        thd = _joint_vector(ca, n, red, dep, x[nr : 2 * nr], z[nd:])
        ph, phd = x[2 * nr : 2 * nr + r], x[2 * nr + r : 2 * nr + 2 * r]
        s, s_dot = x[self.s_row], x[self.s_dot_row]
        q, qd = ca.vertcat(th, ph), ca.vertcat(thd, phd)
        timed = (s, s_dot, v, q, qd, u)
        _, phi_ddot = task.accelerations(*timed)
        f = ca.Function("f", [x, z, w], [ca.vertcat(x[nr : 2 * nr], u, phd, phi_ddot, s_dot, v)])
        g, g_dot = task.constraint(s, s_dot, th, thd)
        alg = ca.Function("alg", [x, z], [ca.vertcat(g, g_dot)])
        R = np.atleast_2d(np.asarray(problem.objective.R, dtype=float))
        running = ca.bilin(ca.DM(R), u, u) + case.weight_s * v**2
        weighs_phi = False
        if not case.minimum_time:
            Q = state_weight(problem, n, r)
            weighs_phi = bool(np.any(Q[2 * n :, :]) or np.any(Q[:, 2 * n :]))
            state = ca.vertcat(th, thd, ph, phd)
            running += ca.bilin(ca.sparsify(ca.DM(Q)), state, state)
        self.R = R
        tau = task.torques(*timed)
        self.torques = ca.Function("tau", [x, z, w], [tau])
        names, values, lower, upper = [("s_dot", 0)], [s_dot], [0.0], [np.inf]
        quantities = {
            "torque": tau,
            "joint_velocity": thd,
            "joint_angle": th,
            "acceleration": u,
            "tip_deflection": ca.mtimes(ca.DM(arm.tip_rows), ph),
        }
        for kind in self.limits.KINDS:
            for index, lo, hi in self.limits.intervals(kind):
                names.append((kind, index))
                values.append(quantities[kind][index])
                lower.append(lo)
                upper.append(hi)
        self.path_names, self.path_lower, self.path_upper = names, np.array(lower), np.array(upper)
        path = ca.Function("path", [x, z, w], [ca.vertcat(*values)])
        # costs of order 1e-3 (deflection) to 1 (time): scaled so IPOPT's tolerance means something
        scale = 1e3 if weighs_phi and not case.time_weight else 1.0
        self.transcription = FreeTimeTranscription(
            ca,
            f,
            ca.Function("L", [x, z, w], [running]),
            (nx, 2 * nd, nr + 1),
            intervals,
            case.t_final_range,
            case.time_weight,
            alg=alg,
            path=path,
            path_lower=lower,
            path_upper=upper,
            grading=grading,
            objective_scale=scale,
            expand=task.accelerations.n_instructions() <= EXPAND_UP_TO,
            max_seconds=max_seconds,
            mesh=mesh,
        )
        x0 = self._start_state(problem)
        self.x0 = x0
        free_start_rate = case.s_dot[0] is None or prescribed_timing
        for row, value in enumerate(x0):
            if row == self.s_dot_row and free_start_rate:
                continue
            self.transcription.fix(0, row, value)
        for row, value in self._final_conditions(problem, prescribed_timing):
            self.transcription.fix(-1, row, value)
        if prescribed_timing:
            # s' tf = 1 at the start and v = 0 at every node and midpoint: the collocation
            # equations then give s = tau exactly. (s' tf = 1 at every point instead would leave
            # v free to alternate between nodes and midpoints unseen by s, but felt by Phi.)
            X, _, U, _, _, UM = self.transcription.vars
            opti = self.transcription.opti
            opti.subject_to(X[self.s_dot_row, 0] * self.transcription.T == 1)
            opti.subject_to(U[nr, :] == 0)
            opti.subject_to(UM[nr, :] == 0)
        self._initial_guess(case.t_final_guess, uniform=prescribed_timing)

    def _start_state(self, problem) -> np.ndarray:
        """``x(0)``: the problem's start, the dependent angles on the task at s = 0."""
        nr, r = self.nr, self.r
        theta0 = np.asarray(problem.initial.theta, dtype=float)
        theta_dot0 = np.asarray(problem.initial.theta_dot, dtype=float)
        x0 = np.zeros(2 * nr + 2 * r + 2)
        x0[:nr], x0[nr : 2 * nr] = theta0[self.arm.redundant], theta_dot0[self.arm.redundant]
        x0[2 * nr : 2 * nr + r] = np.asarray(problem.initial.phi, dtype=float)
        x0[2 * nr + r : 2 * nr + 2 * r] = np.asarray(problem.initial.phi_dot, dtype=float)
        x0[self.s_dot_row] = self.case.s_dot[0] or 0.0
        self.dependent_0, _ = self.arm.follow(
            np.zeros(1),
            theta0[self.arm.redundant, None],
            theta_dot0[self.arm.redundant, None],
            theta0[self.arm.dependent_joints],
            dependent=self.task.on_path,
        )
        self.dependent_0 = self.dependent_0[:, 0]
        return x0

    def _final_conditions(self, problem, prescribed_timing: bool) -> list[tuple[int, float]]:
        """``(row, value)`` of ``x`` fixed at the last node: ``s = 1`` and the end's ``s'``
        (unless the timing is prescribed), and ``final:``'s blocks on the redundant joints (the
        task then fixes the dependent ones, see ``DirectProblem._final_conditions``) and on
        ``Phi``, ``Phi'``."""
        final, nr, r = problem.final, self.nr, self.r
        conditions = []
        if not prescribed_timing:
            conditions.append((self.s_row, 1.0))
            if self.case.s_dot[1] is not None:
                conditions.append((self.s_dot_row, float(self.case.s_dot[1])))
        for name, first_row in (("theta", 0), ("theta_dot", nr)):
            values = getattr(final, name)
            if values is not None:
                conditions += [
                    (first_row + k, float(values[joint]))
                    for k, joint in enumerate(self.arm.redundant)
                ]
        for name, first_row in (("phi", 2 * nr), ("phi_dot", 2 * nr + r)):
            values = getattr(final, name)
            if values is not None:
                conditions += [(first_row + k, float(v)) for k, v in enumerate(values)]
        return conditions

    def _initial_guess(self, t_final: float, uniform: bool) -> None:
        """A rest-to-rest timing law ``s = 3 tau^2 - 2 tau^3`` in ``tf = t_final`` (``s = tau``
        if ``uniform``), the redundant joints at their start, the dependent ones on the task
        (Newton, continued in s), ``Phi = 0``, the rates of the dependent joints 0 (as
        ``DirectProblem``'s start, which this one is for a uniform timing law)."""
        nr, nd = self.nr, self.nd
        x0 = self.x0
        arm = self.arm

        def trajectory(tau):
            order = np.argsort(tau, kind="stable")
            s = tau if uniform else 3 * tau**2 - 2 * tau**3
            x = np.zeros((x0.size, tau.size))
            x[:nr] = x0[:nr, None]
            x[self.s_row] = s
            x[self.s_dot_row] = 1 / t_final if uniform else 6 * tau * (1 - tau) / t_final
            angles = np.repeat(x0[:nr, None], tau.size, axis=1)
            following, _ = arm.follow(
                s[order],
                angles,
                np.zeros_like(angles),
                self.dependent_0,
                dependent=self.task.on_path,
            )
            z = np.zeros((2 * nd, tau.size))
            z[:nd, order] = following
            w = np.zeros((nr + 1, tau.size))
            w[nr] = 0.0 if uniform else (6 - 12 * tau) / t_final**2
            return x, z, w

        self.transcription.start(t_final, trajectory)

    def start_from(self, result: dict) -> None:
        self.transcription.start_from(result)

    def solve(self) -> dict:
        """The transcription's solution with the arm's quantities: ``t`` (the nodes' times),
        ``theta``, ``theta_dot``, ``phi``, ``phi_dot``, ``s``, ``s_dot``, ``u``, ``v`` at the
        nodes, ``torque`` at every collocation point in time order, the cost's parts."""
        result = self.transcription.solve()
        nr, nd, r, n = self.nr, self.nd, self.r, self.n
        red, dep = self.arm.redundant, self.arm.dependent_joints
        x, z = result["x"], result["z"]
        theta, theta_dot = np.empty((n, x.shape[1])), np.empty((n, x.shape[1]))
        theta[red], theta[dep] = x[:nr], z[:nd]
        theta_dot[red], theta_dot[dep] = x[nr : 2 * nr], z[nd:]
        N = self.transcription.intervals
        torques = [
            np.array(self.torques.map(m)(result[a], result[b], result[c])).reshape(n, m)
            for a, b, c, m in (("x", "z", "u", N + 1), ("x_mid", "z_mid", "u_mid", N))
        ]
        result.update(
            {
                "t": result["t_final"] * result["tau"],
                "theta": theta,
                "theta_dot": theta_dot,
                "phi": x[2 * nr : 2 * nr + r],
                "phi_dot": x[2 * nr + r : 2 * nr + 2 * r],
                "s": x[self.s_row],
                "s_dot": x[self.s_dot_row],
                "controls": result["u"][:nr],
                "v": result["u"][nr],
                "torque": np.hstack(torques)[:, result["order"]],
            }
        )
        return result


# ----------------------------------------------------------------------------- comparison


def _indirect(problem, repeats: int) -> dict:
    from flexbvp import build, solve

    planning = build(problem)  # setup, not timed
    times, last = [], None
    for _ in range(repeats):
        started = time.perf_counter()
        solution = solve(problem, method="collocation", planning=planning)
        elapsed = time.perf_counter() - started
        if not solution.success:
            return {"success": False, "message": solution.message, "planning": planning}
        times.append(elapsed)
        last = solution
    return {
        "success": True,
        "planning": planning,
        "solution": last,
        "time_s": statistics.median(times),
        "method": last.stats.method,
        "nodes": last.stats.nodes,
        "cost": last.cost,
        "metrics": last.metrics,
    }


def _relative(a: float, b: float) -> float:
    return abs(a - b) / max(abs(a), abs(b))


def _sci(value: float | None) -> str:
    return "" if value is None or math.isnan(value) else f"{value:.2e}"


def _opt(value: float) -> str:
    return "" if math.isnan(value) else f"{value:.6g}"


def _fmt_time(seconds: float) -> str:
    return f"{seconds:.2f} s" if seconds >= 0.1 else f"{seconds * 1e3:.0f} ms"


def _with_R(problem, value: float):
    from flexbvp import parse_problem

    document = problem.to_dict()
    document["objective"]["R"] = [[value]]
    return parse_problem(document, source=f"{problem.name} with R = {value:g}")


def compare(
    ca, name: str, intervals: list[int], repeats: int, progress, R: float | None = None
) -> dict:
    problem = _load(name)
    if R is not None:
        problem = _with_R(problem, R)
        name = f"{name} (R = {R:g})"
    progress(f"{name}: flexbvp (indirect) ...")
    indirect = _indirect(problem, repeats)
    arm = ChainArm(ca, problem)
    check = arm.check_against_flexbvp(indirect["planning"])
    progress(
        f"{name}: CasADi model vs flexbvp: M {check['mass_matrix']:.1e}, d "
        f"{check['forcing']:.1e}, xdot {check['xdot']:.1e}"
    )
    rows = []
    for n in intervals:
        started = time.perf_counter()
        direct = DirectProblem(ca, arm, problem, n)
        build_s = time.perf_counter() - started
        times, result = [], None
        for _ in range(repeats):
            result = direct.solve()
            if not result["success"]:
                break
            times.append(result["time_s"])
        row = {"intervals": n, "build_s": build_s, **{k: v for k, v in result.items()}}
        row["time_median_s"] = statistics.median(times) if result["success"] else None
        if result["success"] and indirect["success"]:
            sol = indirect["solution"]
            s = sol.evaluate(result["t"])
            row["cost_rel_diff"] = _relative(result["cost"], indirect["cost"]["total"])
            row["theta_max_diff"] = float(np.max(np.abs(s["theta"] - result["theta"])))
            if result["phi"] is not None:
                row["phi_max_diff"] = float(np.max(np.abs(s["phi"] - result["phi"])))
                row["phi_max"] = float(np.max(np.abs(s["phi"])))
        outcome = (
            f"cost {result['cost']:.6g}, {result['iterations']} iterations, "
            f"{_fmt_time(row['time_median_s'])}"
            if result["success"]
            else f"failed: {result['status']}"
        )
        progress(f"{name}: direct, {n} intervals: {outcome}")
        rows.append(row)
    return {"name": name, "indirect": indirect, "check": check, "direct": rows}


def _report(results: list[dict], args, command: str) -> str:
    from importlib import metadata

    import casadi

    lines = [
        "# Direct transcription (CasADi + IPOPT) vs flexbvp's indirect method",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M')}.",
        "",
        f"Python {platform.python_version()}, {platform.machine()}, flexbvp "
        f"{metadata.version('flexbvp')}, "
        f"casadi {casadi.__version__} (IPOPT, MUMPS), numpy {np.__version__}.",
        "",
        "Direct: Hermite-Simpson (separated), mesh graded towards both ends, IPOPT tol 1e-10 on "
        "the "
        "scaled objective, exact Hessian; start: the positions of the u = 0 motion. Time = IPOPT "
        "solve "
        f"(NLP build outside), median of {args.repeats}. Indirect: `flexbvp.solve` (method "
        f"`collocation`), model built outside the timing, median of {args.repeats}.",
        "",
        "Model check (CasADi model from `link_properties` numbers vs flexbvp's generated "
        "functions, "
        "200 random states; relative max differences):",
        "",
        "| problem | M(q) | d(q, qd) | reduced xdot = f(t, x, u) | path jets |",
        "|---|---|---|---|---|",
    ]
    for res in results:
        c = res["check"]
        lines.append(
            f"| {res['name']} | {c['mass_matrix']:.1e} | {c['forcing']:.1e} | {c['xdot']:.1e} "
            f"| {c['path']:.1e} |"
        )
    lines += [
        "",
        "| problem | method | mesh | success | time | iterations | cost ∫F dt | control part | "
        "J1 = ∫Φ'Φ | J2 = ∫θ̇'θ̇ "
        "| cost rel. diff. to indirect | max abs Δθ (rad) | max abs ΔΦ (m) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for res in results:
        ind = res["indirect"]
        if ind["success"]:
            lines.append(
                f"| {res['name']} | flexbvp indirect ({ind['method']}) | {ind['nodes']} nodes | "
                "yes "
                f"| {_fmt_time(ind['time_s'])} | | {ind['cost']['total']:.6g} | "
                f"{ind['cost']['control']:.4g} "
                f"| {ind['metrics']['J_deflection']:.6g} | "
                f"{ind['metrics']['J_joint_velocity']:.6g} | | | |"
            )
        else:
            lines.append(
                f"| {res['name']} | flexbvp indirect | | **no**: {ind['message']} | | | | | | | "
                "| | |"
            )
        for row in res["direct"]:
            if not row["success"]:
                lines.append(
                    f"| {res['name']} | direct HS | {row['intervals']} intervals | **no** "
                    f"({row['status']}) "
                    f"| | {row['iterations']} | | | | | | | |"
                )
                continue
            phi = f"{row['phi_max_diff']:.2e}" if "phi_max_diff" in row else ""
            lines.append(
                f"| {res['name']} | direct HS | {row['intervals']} intervals | yes | "
                f"{_fmt_time(row['time_median_s'])} "
                f"| {row['iterations']} | {row['cost']:.6g} | {row['control']:.4g} | "
                f"{_opt(row['J_deflection'])} "
                f"| {row['J_joint_velocity']:.6g} | {_sci(row.get('cost_rel_diff'))} "
                f"| {_sci(row.get('theta_max_diff'))} | {phi} |"
            )
    lines += [
        "",
        "Δθ, ΔΦ: the direct solution at its mesh nodes minus flexbvp's interpolant there "
        "(blank where the indirect solve did not converge). "
        + (
            "J1 is blank for the direct p2: its transcription has the kinematics only (the "
            "flexible model does not enter p2's optimum). "
            if any(res["name"].startswith("paper-joint-velocity") for res in results)
            else ""
        )
        + "The NLP "
        "build time (CasADi graph + IPOPT set-up) is not in `time`; it was "
        + ", ".join(
            f"{row['build_s']:.2f} s ({res['name']}, {row['intervals']})"
            for res in results
            for row in res["direct"]
        )
        + ".",
        "",
    ]
    return "\n".join(lines)


def parse_intervals(parser: argparse.ArgumentParser, text: str) -> list[int]:
    """``--intervals``: comma-separated mesh sizes, each at least 2 (else a usage error)."""
    try:
        intervals = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        parser.error(f"--intervals must be comma-separated integers (got {text!r})")
    if not intervals or min(intervals) < 2:
        parser.error("--intervals must be integers >= 2")
    return intervals


def command_line(script: str, argv: list[str] | None) -> str:
    """The command a report says it came from: ``python benchmarks/SCRIPT`` and its arguments
    (``argv``, or the process's own when None)."""
    arguments = argv if argv is not None else sys.argv[1:]
    return " ".join(["python", f"benchmarks/{script}", *arguments])


def write_report(text: str, output: str | Path, progress) -> None:
    """Write a benchmark's markdown report, print it, and say where it went."""
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(text, encoding="utf-8")
    print(text)
    progress(f"written to {output}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument(
        "--intervals", default="100,200,400,800,1600", help="comma-separated mesh sizes"
    )
    parser.add_argument("--repeats", type=int, default=3, help="solves per case (median)")
    parser.add_argument(
        "--problems",
        default=",".join(PROBLEMS),
        help="comma-separated: the paper's two, or p1 variants of benchmarks/suite.py",
    )
    parser.add_argument(
        "--R", default=None, help="comma-separated control weights replacing each problem's R"
    )
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    args = parser.parse_args(argv)
    ca = _require_casadi()
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    intervals = parse_intervals(parser, args.intervals)

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    names = [n.strip() for n in args.problems.split(",") if n.strip()]
    weights = [None]
    if args.R:
        try:
            weights = [float(v) for v in args.R.split(",") if v.strip()]
        except ValueError:
            parser.error(f"--R must be comma-separated numbers (got {args.R!r})")
    results = [compare(ca, n, intervals, args.repeats, progress, R) for n in names for R in weights]
    command = command_line("direct_casadi.py", argv)
    write_report(_report(results, args, command), args.output, progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
