"""An independent direct method on the paper's two problems: CasADi + IPOPT, Hermite-Simpson.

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

The model also takes what a user varies on this arm (``benchmarks/variations.py``): a tip
payload (point mass and inertia at the deflected end of link 2), joint and modal damping, any
link data, a rigid-tip task in x or in y on any path of ``t`` (written in CasADi from the problem
file's text by ``casadi_path``) and any start (``theta_2(0)`` projected onto the task by Newton).

Before solving, the CasADi model is checked against flexbvp's at random states (``M``, ``d``
and the reduced ``xdot = f(t, x, u)`` on states that satisfy the task, and the path with its
two time derivatives against ``task.tip_jets``): that is an independent derivation of the same
model.

Transcription: Hermite-Simpson (separated form) on a mesh graded towards both ends
(``t = tf ((1 - w) s + w (1 - cos(pi s)) / 2)``, w = 0.9), where the optimum has boundary layers;
Simpson quadrature of the cost; IPOPT with CasADi's exact Hessian. Start: the positions of the
``u = 0`` motion (``theta_1 = theta_1(0) + theta_1'(0) t``, ``theta_2`` from the constraint,
``Phi = 0``, ``theta_2' = 0``), not flexbvp's solution (``DirectProblem.start_from`` starts
from a given trajectory instead). The mesh is refined (``--intervals``) to show the direct cost
converging.

Timing: the NLP is built outside the timing; the time is that of ``Opti.solve`` (IPOPT), the
median over ``--repeats`` converged solves. flexbvp's time is ``planner.solve`` with
``method="collocation"`` and the model built beforehand (as in ``bench_planner.py``). A run that
did not converge is not a time.
"""

from __future__ import annotations

import argparse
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


def _require_casadi():
    try:
        import casadi
    except ImportError:
        print(
            "direct_casadi.py needs CasADi, the optional extra 'bench' of flexbvp; install it "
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


def casadi_path(ca, source: str, t):
    """The task's tip path ``source`` (a problem file's expression of ``t``) in CasADi symbolics.

    Written from the text with Python's ``ast``, not from flexbvp's parsed expression; the model
    check compares it and its two time derivatives with ``task.tip_jets``.
    """
    import ast

    def build(node):
        if isinstance(node, ast.Expression):
            return build(node.body)
        if isinstance(node, ast.Constant) and isinstance(node.value, int | float):
            return float(node.value)
        if isinstance(node, ast.Name):
            names = {"t": t, "pi": math.pi, "E": math.e}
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


class PaperArm:
    """The paper's arm (rigid link 1, flexible link 2) in CasADi symbolics, from modal numbers.

    Beyond the paper's problems: a tip payload (point mass and inertia at the deflected end of
    link 2), joint and modal damping, any link data, a rigid-tip task in x or in y on any path
    that ``casadi_path`` can write, with joint 1 redundant (``u = theta_1''``).
    """

    def __init__(self, ca, problem):
        from flexbvp.model.links import link_properties

        doc = problem.to_dict()
        links = problem.robot.links
        if len(links) != 2 or links[0].flexible or not links[1].flexible:
            raise ValueError(
                "the direct model is written for the paper's arm: rigid link 1, flexible link 2"
            )
        task = doc["task"]
        if len(task["tip"]) != 1 or task["tip_point"] != "rigid":
            raise ValueError(
                f"the direct model is written for one rigid-tip coordinate (got {task['tip']})"
            )
        if tuple(task["redundant_joints"]) != (1,):
            raise ValueError("the direct model is written with joint 1 redundant")
        if problem.robot.gravity:
            raise ValueError("the direct model is written without gravity")
        p1, p2 = (link_properties(link) for link in links)
        self.ca = ca
        self.L1, self.L2 = p1.length, p2.length
        self.r = r = p2.num_elastic
        self.coordinate, self.path_source = next(iter(task["tip"].items()))
        th, thd = ca.SX.sym("theta", 2), ca.SX.sym("theta_dot", 2)
        ph, phd = ca.SX.sym("Phi", r), ca.SX.sym("Phi_dot", r)
        q, qd = ca.vertcat(th, ph), ca.vertcat(thd, phd)
        a, b = ca.DM(p2.shape_integral), ca.DM(p2.moment_integral)
        modal_mass, modal_stiffness = ca.DM(p2.modal_mass), ca.DM(p2.modal_stiffness)
        # link 1 (rigid): its joint does not move; 2 T1 = I1 theta1'^2
        kinetic = 0.5 * p1.inertia * thd[0] ** 2
        # velocity of link 1's end in link 1's frame, then in link 2's frame (turned by theta2)
        end = ca.vertcat(0, p1.length * thd[0])
        c2, s2 = ca.cos(th[1]), ca.sin(th[1])
        P = ca.vertcat(c2 * end[0] + s2 * end[1], -s2 * end[0] + c2 * end[1])
        alpha_dot = thd[0] + thd[1]
        twice_t2 = (
            p2.mass * ca.sumsqr(end)
            + alpha_dot**2 * (p2.inertia + ca.bilin(modal_mass, ph, ph))
            + ca.bilin(modal_mass, phd, phd)
            - 2 * P[0] * alpha_dot * ca.dot(a, ph)
            + 2 * P[1] * (alpha_dot * p2.first_moment + ca.dot(a, phd))
            + 2 * alpha_dot * ca.dot(b, phd)
        )
        kinetic += 0.5 * twice_t2
        payload = problem.robot.payload
        if payload.mass or payload.inertia:
            # the deflected end of link 2: [L2, e.Phi] in link 2's frame, turned by s.Phi
            e, s = ca.DM(p2.tip_value), ca.DM(p2.tip_slope)
            tip_velocity = (
                P + alpha_dot * ca.vertcat(-ca.dot(e, ph), self.L2) + ca.vertcat(0, ca.dot(e, phd))
            )
            kinetic += 0.5 * float(payload.mass) * ca.sumsqr(tip_velocity)
            kinetic += 0.5 * float(payload.inertia) * (alpha_dot + ca.dot(s, phd)) ** 2
        potential = 0.5 * ca.bilin(modal_stiffness, ph, ph)
        mass_matrix = ca.hessian(kinetic, qd)[0]
        forcing = (
            ca.mtimes(ca.jacobian(ca.mtimes(mass_matrix, qd), q), qd)
            - ca.gradient(kinetic, q)
            + ca.gradient(potential, q)
        )
        # viscous damping: at the joints, and D Phi' in the elastic rows (written only where
        # present, so that an undamped arm's NLP is the paper's, term for term)
        if p1.joint_damping or p2.joint_damping or np.any(p2.modal_damping):
            forcing += ca.vertcat(
                p1.joint_damping * thd[0],
                p2.joint_damping * thd[1],
                ca.mtimes(ca.DM(p2.modal_damping), phd),
            )
        self.dynamics = ca.Function("dynamics", [q, qd], [mass_matrix, forcing])

        # the task constraint and its derivatives (rigid tip, eq. 6 and 9)
        t = ca.SX.sym("t")
        path = casadi_path(ca, self.path_source, t)
        self.path = ca.Function(
            "path", [t], [path, ca.jacobian(path, t), ca.jacobian(ca.jacobian(path, t), t)]
        )
        if self.coordinate == "x":
            tip = self.L1 * ca.cos(th[0]) + self.L2 * ca.cos(th[0] + th[1])
        else:
            tip = self.L1 * ca.sin(th[0]) + self.L2 * ca.sin(th[0] + th[1])
        g = tip - path
        g_dot = ca.jacobian(g, th) @ thd + ca.jacobian(g, t)
        qdd_theta = ca.SX.sym("theta_ddot", 2)
        g_ddot = (
            ca.jacobian(g_dot, th) @ thd
            + ca.jacobian(g_dot, thd) @ qdd_theta
            + ca.jacobian(g_dot, t)
        )
        self.constraint = ca.Function("constraint", [t, th, thd], [g, g_dot])
        # g and g' are affine in theta2' and g'' in theta2'': the dependent joint's rate and
        # its slope dg/dtheta2 (for Newton on theta2)
        theta2_rate = -ca.substitute(g_dot, thd[1], 0) / ca.jacobian(g_dot, thd[1])
        self.dependent = ca.Function(
            "dependent", [t, th, thd], [g, ca.jacobian(g, th[1]), theta2_rate]
        )
        # g'' is linear in theta''; with theta1'' = u it gives theta2''
        u = ca.SX.sym("u")
        free = ca.substitute(g_ddot, qdd_theta, ca.vertcat(u, 0))
        slope = ca.jacobian(g_ddot, qdd_theta[1])
        theta2_ddot = -free / slope
        theta_ddot = ca.vertcat(u, theta2_ddot)
        mass_matrix_e, forcing_e = mass_matrix, forcing
        M21, M22 = mass_matrix_e[2:, :2], mass_matrix_e[2:, 2:]
        phi_ddot = -ca.solve(M22, ca.mtimes(M21, theta_ddot) + forcing_e[2:])
        self.accelerations = ca.Function("accelerations", [t, q, qd, u], [theta_ddot, phi_ddot])

    def follow(
        self, times: np.ndarray, theta1: np.ndarray, theta1_dot: np.ndarray, theta2_start: float
    ) -> tuple[np.ndarray, np.ndarray]:
        """``theta_2`` and ``theta_2'`` on the task for a given ``theta_1(t)``, by Newton on the
        constraint from ``theta2_start`` at ``times[0]``, continued in time (``times`` sorted)."""
        theta2, rate = np.empty_like(times), np.empty_like(times)
        value = float(theta2_start)
        for k, tk in enumerate(times):
            for _ in range(50):
                g, slope, _ = self.dependent(tk, [theta1[k], value], [theta1_dot[k], 0.0])
                step = float(g) / float(slope)
                value -= step
                if abs(step) < 1e-14:
                    break
            theta2[k] = value
            rate[k] = float(self.dependent(tk, [theta1[k], value], [theta1_dot[k], 0.0])[2])
        return theta2, rate

    def initial_theta2(self, problem) -> tuple[float, float]:
        """The start projected onto the task: ``theta_2(0)`` (Newton from the given value) and
        ``theta_2'(0)`` from ``g' = 0``."""
        theta = [float(v) for v in problem.initial.theta]
        theta_dot = [float(v) for v in problem.initial.theta_dot]
        theta2, rate = self.follow(
            np.zeros(1), np.array([theta[0]]), np.array([theta_dot[0]]), theta[1]
        )
        return float(theta2[0]), float(rate[0])

    def check_against_flexbvp(self, planning, points: int = 200, seed: int = 0) -> dict:
        """Largest relative differences of M, d, xdot and the path's jets from flexbvp's."""
        rng = np.random.default_rng(seed)
        arm, ocp = planning.arm, planning.ocp
        r = self.r
        q = np.vstack(
            [rng.uniform(-np.pi, np.pi, (2, points)), rng.uniform(-0.05, 0.05, (r, points))]
        )
        qd = rng.uniform(-2.0, 2.0, (2 + r, points))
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
        # reduced dynamics on states that satisfy the task (theta2 from the constraint)
        tf = float(planning.problem.task.t_final)
        t, th1, th2 = self._states_on_task(rng, points, tf)
        points = t.size
        th1d = rng.uniform(-1.0, 1.0, points)
        th2d = np.array(
            [
                float(self.dependent(t[k], [th1[k], th2[k]], [th1d[k], 0.0])[2])
                for k in range(points)
            ]
        )
        phi = rng.uniform(-0.05, 0.05, (r, points))
        phid = rng.uniform(-0.5, 0.5, (r, points))
        u = rng.uniform(-10.0, 10.0, (1, points))
        x = np.vstack([th1, th2, th1d, th2d, phi, phid])
        xdot_ref = ocp.state_derivative(t, x, u)
        worst_f = 0.0
        for k in range(points):
            thdd, phdd = self.accelerations(
                t[k],
                x[[0, 1] + list(range(4, 4 + r)), k],
                x[[2, 3] + list(range(4 + r, 4 + 2 * r)), k],
                u[0, k],
            )
            mine = np.concatenate(
                [x[2:4, k], np.array(thdd).ravel(), x[4 + r :, k], np.array(phdd).ravel()]
            )
            worst_f = max(
                worst_f,
                np.max(np.abs(mine - xdot_ref[:, k])) / (1 + np.max(np.abs(xdot_ref[:, k]))),
            )
        # the path and its derivatives against the task's jets
        times = np.linspace(0.0, tf, 101)
        jets = planning.problem.task.tip_jets(times)
        mine = np.array([[float(v) for v in self.path(tk)] for tk in times]).T
        worst_p = max(
            float(np.max(np.abs(mine[k] - jets[k][0])) / (1 + np.max(np.abs(jets[k][0]))))
            for k in range(3)
        )
        return {
            "mass_matrix": worst_m,
            "forcing": worst_d,
            "xdot": worst_f,
            "path": worst_p,
            "points": points,
        }

    def _states_on_task(self, rng, points: int, tf: float):
        """Random ``(t, theta1, theta2)`` on the task, both branches of theta2."""
        t = rng.uniform(0.0, tf, 4 * points)
        th1 = rng.uniform(-np.pi, np.pi, 4 * points)
        values = np.array([float(self.path(tk)[0]) for tk in t])
        if self.coordinate == "x":
            c = (values - self.L1 * np.cos(th1)) / self.L2
            ok = np.abs(c) < 0.99
            sign = rng.choice([-1.0, 1.0], t.size)
            th12 = sign * np.arccos(np.clip(c, -1, 1))
        else:
            c = (values - self.L1 * np.sin(th1)) / self.L2
            ok = np.abs(c) < 0.99
            upper = rng.choice([0.0, 1.0], t.size)
            base = np.arcsin(np.clip(c, -1, 1))
            th12 = np.where(upper > 0, np.pi - base, base)
        keep = np.flatnonzero(ok)[:points]
        return t[keep], th1[keep], (th12 - th1)[keep]


# ----------------------------------------------------------------------------- transcription


def graded_mesh(t_final: float, intervals: int) -> np.ndarray:
    s = np.linspace(0.0, 1.0, intervals + 1)
    return t_final * ((1 - GRADING) * s + GRADING * (1 - np.cos(np.pi * s)) / 2)


class DirectProblem:
    """Hermite-Simpson transcription of one of the two problems, built once, solved many times."""

    def __init__(
        self, ca, arm: PaperArm, problem, intervals: int, max_seconds: float | None = None
    ):
        self.ca = ca
        self.kind = problem.objective.kind
        if self.kind not in ("deflection", "joint_velocity"):
            raise ValueError(f"objective {self.kind!r} is not one of the paper's")
        C = np.asarray(problem.objective.C, dtype=float)
        R = float(np.asarray(problem.objective.R, dtype=float).ravel()[0])
        tf = float(problem.task.t_final)
        self.R, self.tf = R, tf
        theta0 = [float(v) for v in problem.initial.theta]
        self.theta1_0 = theta0[0]
        r = arm.r
        flexible = self.kind == "deflection"
        # differential states x, algebraic z = [theta2, theta2'], control u = theta1''
        nx = 2 + (2 * r if flexible else 0)
        t, x, z, u = ca.SX.sym("t"), ca.SX.sym("x", nx), ca.SX.sym("z", 2), ca.SX.sym("u")
        th, thd = ca.vertcat(x[0], z[0]), ca.vertcat(x[1], z[1])
        g, g_dot = arm.constraint(t, th, thd)
        if flexible:
            ph, phd = x[2 : 2 + r], x[2 + r :]
            _, phi_ddot = arm.accelerations(t, ca.vertcat(th, ph), ca.vertcat(thd, phd), u)
            xdot = ca.vertcat(x[1], u, phd, phi_ddot)
            running = ca.bilin(ca.DM(C), ph, ph) + R * u**2
        else:
            xdot = ca.vertcat(x[1], u)
            running = ca.bilin(ca.DM(C), thd, thd) + R * u**2
        f = ca.Function("f", [t, x, z, u], [xdot])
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
            opti.variable(2, intervals + 1),
            opti.variable(1, intervals + 1),
        )
        XM, ZM, UM = (
            opti.variable(nx, intervals),
            opti.variable(2, intervals),
            opti.variable(1, intervals),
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
        x0 = np.zeros(nx)
        x0[0] = self.theta1_0
        x0[1] = float(problem.initial.theta_dot[0])
        if flexible:
            x0[2 : 2 + r] = np.asarray(problem.initial.phi, dtype=float)
            x0[2 + r :] = np.asarray(problem.initial.phi_dot, dtype=float)
        opti.subject_to(X[:, 0] == x0)
        for index, value in self._final_conditions(problem, flexible):
            block, row = index
            opti.subject_to((X if block == "X" else Z)[row, -1] == value)
        Ln, Lm = cost.map(intervals + 1)(X, Z, U), cost.map(intervals)(XM, ZM, UM)
        objective = ca.sum2(ca.DM(h).T / 6 * (Ln[:, :-1] + 4 * Lm + Ln[:, 1:]))
        # the costs are of order 1e-3 (p1) to 1e-1 (p2): scale so IPOPT's tolerance means something
        self.objective_scale = 1.0 / (1e-3 if flexible else 1e-1)
        opti.minimize(self.objective_scale * objective)
        ipopt = {
            "print_level": 0,
            "tol": 1e-10,
            "acceptable_iter": 0,
            "max_iter": 3000,
            "sb": "yes",
        }
        if max_seconds is not None:
            ipopt["max_wall_time"] = float(max_seconds)
        opti.solver("ipopt", {"print_time": False, "expand": True}, ipopt)
        self.opti, self.vars = opti, (X, Z, U, XM, ZM, UM)
        self.objective_expr, self.nx, self.intervals = objective, nx, intervals
        self.theta2_0 = arm.initial_theta2(problem)[0]
        self._initial_guess(arm, x0)

    @staticmethod
    def _final_conditions(problem, flexible: bool) -> list[tuple[tuple[str, int], float]]:
        """``((block, row), value)`` of the states ``final:`` fixes at the last node.

        theta_2 and its rate are the algebraic unknowns ``Z``, tied to ``X`` by the task at every
        node. ``final:`` gives a block for both joints or for none, so theta_1's value (or rate)
        is fixed whenever theta_2's is, and with it the task decides theta_2's: only theta_1's
        is imposed (a constraint implied by the others would leave IPOPT with linearly
        dependent constraint gradients). Whether the request agrees with the task is flexbvp's
        check, not repeated here.
        """
        final = problem.final
        conditions = []
        for name, rows in (("theta", 0), ("theta_dot", 1)):
            values = getattr(final, name)
            if values is None:
                continue
            conditions.append((("X", rows), float(values[0])))
        for name, offset in (("phi", 2), ("phi_dot", None)):
            values = getattr(final, name)
            if values is None:
                continue
            if not flexible:
                raise ValueError("final phi / phi_dot need the deflection objective here")
            start = offset if offset is not None else 2 + len(values)
            conditions += [(("X", start + k), float(v)) for k, v in enumerate(values)]
        return conditions

    def _initial_guess(self, arm, x0):
        """The positions of the ``u = 0`` motion: theta1 moves at its initial rate, theta2
        follows the task (continued in time from the projected start), Phi = 0; theta2' = 0.

        theta2' is left at zero, not at its value on the task: from the consistent rates IPOPT
        takes several times more iterations to the same optimum (measured on p1, in
        benchmarks/README.md).
        """
        X, Z, U, XM, ZM, UM = self.vars
        times = np.concatenate([self.mesh, self.mid])
        order = np.argsort(times, kind="stable")
        th1 = x0[0] + x0[1] * times[order]
        th2, _ = arm.follow(times[order], th1, np.full_like(th1, x0[1]), self.theta2_0)
        guess = np.zeros((self.nx, times.size))
        guess[0, order], guess[1, order] = th1, x0[1]
        dependent = np.zeros((2, times.size))
        dependent[0, order] = th2
        nodes = self.mesh.size
        self.opti.set_initial(X, guess[:, :nodes])
        self.opti.set_initial(Z, dependent[:, :nodes])
        self.opti.set_initial(XM, guess[:, nodes:])
        self.opti.set_initial(ZM, dependent[:, nodes:])
        self.opti.set_initial(U, 0)
        self.opti.set_initial(UM, 0)

    def start_from(self, trajectory) -> None:
        """Start IPOPT from a given trajectory instead: ``trajectory(t)`` returns a dict with
        ``theta``, ``theta_dot`` (2, m), ``phi``, ``phi_dot`` (r, m) and ``u`` (1, m), e.g.
        ``flexbvp``'s ``Solution.evaluate``."""
        X, Z, U, XM, ZM, UM = self.vars
        r = self.r
        for times, Xv, Zv, Uv in ((self.mesh, X, Z, U), (self.mid, XM, ZM, UM)):
            s = trajectory(times)
            guess = np.zeros((self.nx, times.size))
            guess[0], guess[1] = s["theta"][0], s["theta_dot"][0]
            if r:
                guess[2 : 2 + r], guess[2 + r :] = s["phi"], s["phi_dot"]
            self.opti.set_initial(Xv, guess)
            self.opti.set_initial(Zv, np.vstack([s["theta"][1], s["theta_dot"][1]]))
            self.opti.set_initial(Uv, np.atleast_2d(s["u"])[0])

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
        r = self.r
        node_w = np.zeros(self.intervals + 1)
        node_w[:-1] += self.h / 6
        node_w[1:] += self.h / 6
        mid_w = 4 * self.h / 6

        def simpson(at_nodes, at_mids):
            return float(node_w @ at_nodes + mid_w @ at_mids)

        control = simpson(self.R * U[0] ** 2, self.R * UM[0] ** 2)
        J1 = (
            simpson(np.sum(X[2 : 2 + r] ** 2, axis=0), np.sum(XM[2 : 2 + r] ** 2, axis=0))
            if r
            else float("nan")
        )
        J2 = simpson(X[1] ** 2 + Z[1] ** 2, XM[1] ** 2 + ZM[1] ** 2)
        cost = float(sol.value(self.objective_expr))
        return {
            "success": ok and bool(stats.get("success", False)),
            "status": str(stats.get("return_status", "")),
            "iterations": int(stats.get("iter_count", -1)),
            "time_s": elapsed,
            "cost": cost,
            "control": control,
            "state": cost - control,
            "J_deflection": J1,
            "J_joint_velocity": J2,
            "t": self.mesh,
            "theta": np.vstack([X[0], Z[0]]),
            "theta_dot": np.vstack([X[1], Z[1]]),
            "phi_dot": X[2 + r :] if r else None,
            "theta2_0_offset": float(Z[0, 0] - self.theta2_0),
            "u": U[0],
            "phi": X[2 : 2 + r] if r else None,
        }


# ----------------------------------------------------------------------------- comparison


def _indirect(problem, repeats: int) -> dict:
    from flexbvp.planner import build, solve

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
    arm = PaperArm(ca, problem)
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
        f"(NLP build outside), median of {args.repeats}. Indirect: `flexbvp.planner.solve` (method "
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
    try:
        intervals = [int(v) for v in args.intervals.split(",") if v.strip()]
    except ValueError:
        parser.error(f"--intervals must be comma-separated integers (got {args.intervals!r})")
    if not intervals or min(intervals) < 2:
        parser.error("--intervals must be integers >= 2")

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
    command = "python benchmarks/direct_casadi.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    report = _report(results, args, command.strip())
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(report, encoding="utf-8")
    print(report)
    progress(f"written to {output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
