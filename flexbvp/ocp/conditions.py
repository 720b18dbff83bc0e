"""Symbolic pieces of the necessary conditions, free of any matrix inverse.

The reduced dynamics ``xdot = f(t, x, u)`` solves the linear system formed by the elastic rows
of (2) and the twice-differentiated task constraint (9),

    E(q) qdd + e(q, qd) - [Xdd(t); 0] = 0,     E = [J_task; M_21 M_22],  e = [Jdot qd; d_2],

for the dependent accelerations. A symbolic inverse of that system grows explosively with the
number of coordinates, so flexbvp never forms one. Instead it generates only inversion-free
expressions and does the linear algebra numerically at every mesh point:

- ``constraint(q, qd, p) -> E (K, nq), e (K)``
- ``gradient(x, qdd, mu, p) -> G (N)`` with ``G = d/dx [mu^T (E qdd + e)]`` at fixed ``qdd, mu``
- ``hessian(x, qdd, mu, p) -> Hmx (K, N), Hqx (nq, N), Hxx (N, N)``:
  ``d(E qdd + e)/dx``, ``d(E^T mu)/dx`` and ``d^2 [mu^T (E qdd + e)] / dx^2``.

With the adjoint ``mu`` of one linear solve per point, ``lambda_vel . dqdd/dx = -G`` (the
costate terms of eq. 19), and the Jacobian of the whole boundary-value right-hand side follows
from these three by implicit differentiation (``flexbvp.ocp.problem``). The task functions
``X(t)`` enter only through ``Xdd(t)`` added to ``e`` at run time, so one generated module serves
every tip path with the same constrained coordinates.
"""

from __future__ import annotations

import sympy as sp

from ..codegen.differentiate import forward_jacobian, reverse_gradient, shared_graph
from ..codegen.printer import Argument, FunctionSpec, Output
from ..model.lagrangian import derive_arm

_TIP_ROWS = {"x": 0, "y": 1}


def ocp_function_specs(structure, coordinates, tip_point) -> list[FunctionSpec]:
    """Function specs of the optimal-control module for a task on ``coordinates``
    (e.g. ``("x",)``)."""
    arm = derive_arm(structure)
    n, r = structure.num_joints, structure.num_elastic
    q, qd = sp.Matrix(arm.q), sp.Matrix(arm.qd)
    tip = arm.tip_rigid if tip_point == "rigid" else arm.tip_elastic
    rows = [_TIP_ROWS[c] for c in coordinates]
    tip = sp.Matrix([tip[i] for i in rows])
    jacobian = tip.jacobian(q)
    jdot_qd = (jacobian * qd).jacobian(q) * qd

    elastic_rows = list(range(n, n + r))
    E = (
        jacobian.col_join(arm.mass_matrix.extract(elastic_rows, list(range(n + r))))
        if r
        else jacobian
    )
    e = jdot_qd.col_join(arm.forcing.extract(elastic_rows, [0])) if r else jdot_qd
    constraints = E.shape[0]

    qdd = sp.Matrix(sp.symbols(f"qdd_1:{n + r + 1}", real=True))
    mu = sp.Matrix(sp.symbols(f"mu_1:{constraints + 1}", real=True))
    # x = [theta, theta_dot, Phi, Phi_dot] (eq. 7)
    x_symbols = arm.q[:n] + arm.qd[:n] + arm.q[n:] + arm.qd[n:]

    # Derivatives over the shared expression graph (flexbvp.codegen.differentiate):
    # term-by-term SymPy differentiation of the expanded Hessian grows too fast with the
    # number of coordinates. The Jacobians Hmx, Hqx by forward differentiation; the gradient
    # of the scalar mu^T (E qdd + e) by reverse accumulation, and its Hessian by one forward
    # pass over that gradient's graph (forward over forward grew with the square of the
    # state's size: most of a cold derivation of a four-link arm).
    residual = E * qdd + e
    adjoint_rows = E.T * mu
    graph, reduced = shared_graph(list(residual) + list(adjoint_rows), prefix="_s")
    jacobian_graph, jacobian = forward_jacobian(graph, reduced, x_symbols, prefix="_d")
    h_mx = sp.Matrix(jacobian[:constraints])
    h_qx = sp.Matrix(jacobian[constraints:])
    weighted = sp.Add(*(mu[i] * reduced[i] for i in range(constraints)))
    adjoints, gradient = reverse_gradient(graph, weighted, x_symbols, prefix="_b")
    gradient_graph = list(graph) + adjoints
    hessian_graph, h_xx_rows = forward_jacobian(gradient_graph, gradient, x_symbols, prefix="_h")
    # a Hessian: take the upper triangle and mirror it, so it is symmetric to the last bit
    size = len(x_symbols)
    h_xx = sp.Matrix(size, size, lambda i, j: h_xx_rows[min(i, j)][max(i, j)])
    # the gradient needs the graph and its adjoints; the Hessian also the forward Jacobian's
    # derivatives, which the second pass's list does not hold (the graph's own assignments
    # are in both lists, so they are taken once)
    in_graph = {symbol for symbol, _ in graph}
    hessian_graph = tuple(jacobian_graph) + tuple(a for a in hessian_graph if a[0] not in in_graph)

    state_args = (
        Argument("x", x_symbols),
        Argument("qdd", tuple(qdd)),
        Argument("mu", tuple(mu)),
        Argument("p", arm.params),
    )
    return [
        FunctionSpec(
            "constraint",
            (Argument("q", arm.q), Argument("qd", arm.qd), Argument("p", arm.params)),
            (Output("E", E), Output("e", list(e))),
            "E(q) and e(q, qd) of E qdd + e = [Xdd; 0].",
        ),
        FunctionSpec(
            "gradient",
            state_args,
            (Output("G", list(gradient)),),
            "G = d/dx [mu^T (E qdd + e)].",
            assignments=tuple(gradient_graph),
        ),
        FunctionSpec(
            "hessian",
            state_args,
            (Output("Hmx", h_mx), Output("Hqx", h_qx), Output("Hxx", h_xx)),
            "d(E qdd + e)/dx, d(E^T mu)/dx and the Hessian of mu^T (E qdd + e) in x.",
            assignments=hessian_graph,
        ),
    ]


def torque_function_specs(structure) -> list[FunctionSpec]:
    """Function specs of the limits' module: the joint torques' part of the costate equation.

    A torque limit adds ``eps b(tau)`` to the running cost, ``tau = M_1 qdd + d_1`` (the first
    ``n`` rows of ``M qdd + d``, eq. 1). At fixed ``qdd`` and the multipliers ``nu = eps b'(tau)``
    the costate equation gets ``-d/dx [nu^T tau]`` (flexbvp.ocp.limits):

    - ``torque_gradient(x, qdd, nu, p) -> T (N)``, ``T = d/dx [nu^T (M_1 qdd + d_1)]``;
    - ``torque_hessian(x, qdd, nu, p) -> Tmx (n, N), Tqx (nq, N), Txx (N, N)``: ``d tau/dx``,
      ``d(M_1^T nu)/dx`` and the Hessian of ``nu^T tau``, for the BVP Jacobian.

    The torques depend on the arm alone, not on the task, so one module serves every task of an
    arm; it is derived only for a problem with a torque limit.
    """
    arm = derive_arm(structure)
    n, r = structure.num_joints, structure.num_elastic
    qdd = sp.Matrix(sp.symbols(f"qdd_1:{n + r + 1}", real=True))
    nu = sp.Matrix(sp.symbols(f"nu_1:{n + 1}", real=True))
    x_symbols = arm.q[:n] + arm.qd[:n] + arm.q[n:] + arm.qd[n:]
    joint_rows = list(range(n))
    torques = arm.mass_matrix.extract(joint_rows, list(range(n + r))) * qdd + arm.forcing.extract(
        joint_rows, [0]
    )
    # as for the task's conditions (ocp_function_specs): one shared graph of the torques and
    # of M_1^T nu, the gradient of nu^T tau by reverse accumulation, the Jacobians and the
    # Hessian by forward passes over it
    adjoint_rows = arm.mass_matrix.extract(joint_rows, list(range(n + r))).T * nu
    graph, reduced = shared_graph(list(torques) + list(adjoint_rows), prefix="_s")
    jacobian_graph, jacobian = forward_jacobian(graph, reduced, x_symbols, prefix="_d")
    t_mx = sp.Matrix(jacobian[:n])
    t_qx = sp.Matrix(jacobian[n:])
    weighted = sp.Add(*(nu[i] * reduced[i] for i in range(n)))
    adjoints, gradient = reverse_gradient(graph, weighted, x_symbols, prefix="_b")
    gradient_graph = list(graph) + adjoints
    hessian_graph, t_xx_rows = forward_jacobian(gradient_graph, gradient, x_symbols, prefix="_h")
    size = len(x_symbols)
    t_xx = sp.Matrix(size, size, lambda i, j: t_xx_rows[min(i, j)][max(i, j)])
    in_graph = {symbol for symbol, _ in graph}
    hessian_graph = tuple(jacobian_graph) + tuple(a for a in hessian_graph if a[0] not in in_graph)
    arguments = (
        Argument("x", x_symbols),
        Argument("qdd", tuple(qdd)),
        Argument("nu", tuple(nu)),
        Argument("p", arm.params),
    )
    return [
        FunctionSpec(
            "torque_gradient",
            arguments,
            (Output("T", list(gradient)),),
            "T = d/dx [nu^T (M_1 qdd + d_1)] at fixed qdd and nu.",
            assignments=tuple(gradient_graph),
        ),
        FunctionSpec(
            "torque_hessian",
            arguments,
            (Output("Tmx", t_mx), Output("Tqx", t_qx), Output("Txx", t_xx)),
            "d(M_1 qdd + d_1)/dx, d(M_1^T nu)/dx and the Hessian of nu^T (M_1 qdd + d_1) in x.",
            assignments=hessian_graph,
        ),
    ]
