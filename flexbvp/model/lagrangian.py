"""Symbolic kinematics and Lagrangian dynamics of a planar chain of rigid and flexible links.

Kinematics (docs/model.md). Link ``i`` has a frame at its driving joint, at absolute angle
``alpha_i``; a point at ``xi`` along it sits at ``p_i + R(alpha_i) [xi, w_i(xi)]``. The next
link is clamped to the deflected end and turned by the end slope (small angle):

    p_{i+1} = p_i + R(alpha_i) [L_i, e_i . Phi_i],
    alpha_{i+1} = alpha_i + theta_{i+1} + s_i . Phi_i

Kinetic energy. With ``P = R(alpha_i)^T pdot_i`` (the joint's velocity in the link frame),
the velocity of the point at ``xi`` in the link frame is ``P + alphadot [-w, xi] + [0, wdot]``;
integrating ``mu |v|^2 / 2`` over the link gives, exactly for the linear displacement field,

    2 T_i = m |P|^2 + alphadot^2 (I + Phi^T M Phi) + Phidot^T M Phidot
            - 2 P_1 alphadot a.Phi + 2 P_2 (alphadot S + a.Phidot) + 2 alphadot b.Phidot

with the modal integrals of ``flexbvp.model.links``. ``P`` is carried from link to link in the
local frames, so only sines and cosines of *relative* angles appear.

Geometric stiffening (docs/model.md). A stiffened link's points also move along it by the
foreshortening ``u(xi) = -1/2 Phi^T G(xi) Phi``; kept to second order in the elastic coordinates,
the kinetic energy gains

    2 dT_i = -2 P_1 Phi^T H Phidot - P_2 alphadot Phi^T H Phi - alphadot^2 Phi^T J Phi

and the link's end, where the next link is clamped, is at ``[L - 1/2 Phi^T G Phi, e.Phi]``.

Equations of motion: ``M(q) qdd + d(q, qd) = [tau; 0]`` with
``d = (d(M qd)/dq) qd - dT/dq + dV/dq + damping`` (the Coriolis and centrifugal terms without
Christoffel loops), ``q = [theta; Phi]``.
"""

from __future__ import annotations

from dataclasses import dataclass

import sympy as sp

from ..codegen.differentiate import directional_derivative, jacobian
from .structure import FORESHORTENING_LABELS, ArmStructure, _upper_entries


@dataclass(frozen=True)
class SymbolicArm:
    """The arm's dynamics as SymPy expressions.

    Attributes
    ----------
    q, qd : tuple of Symbol
        ``[theta_1..n, Phi_1..r]`` and their rates.
    params : tuple of Symbol
        In the order of ``structure.parameter_names``.
    mass_matrix : Matrix, shape (n + r, n + r)
    forcing : Matrix, shape (n + r, 1)
        ``d`` of eqs. (1)-(2): Coriolis/centrifugal, stiffness, damping and gravity.
    kinetic, potential : Expr
    tip_rigid, tip_elastic : Matrix, shape (2, 1)
        ``h(theta)`` (eq. 6) and the deflected tip.
    """

    structure: ArmStructure
    q: tuple
    qd: tuple
    params: tuple
    mass_matrix: sp.Matrix
    forcing: sp.Matrix
    kinetic: sp.Expr
    potential: sp.Expr
    tip_rigid: sp.Matrix
    tip_elastic: sp.Matrix


def coordinate_symbols(structure: ArmStructure):
    n, r = structure.num_joints, structure.num_elastic
    theta = sp.symbols(f"theta_1:{n + 1}", real=True)
    phi = sp.symbols(f"Phi_1:{r + 1}", real=True) if r else ()
    theta_dot = sp.symbols(f"thetad_1:{n + 1}", real=True)
    phi_dot = sp.symbols(f"Phid_1:{r + 1}", real=True) if r else ()
    return tuple(theta) + tuple(phi), tuple(theta_dot) + tuple(phi_dot)


def _rotate_into(angle, vector):
    """``R(angle)^T vector``: express a vector of the previous frame in a frame turned by
    ``angle``."""
    c, s = sp.cos(angle), sp.sin(angle)
    return sp.Matrix([c * vector[0] + s * vector[1], -s * vector[0] + c * vector[1]])


def _symmetric(names, prefix, index, pattern, size):
    matrix = sp.zeros(size, size)
    for row, column in _upper_entries(pattern):
        matrix[row, column] = matrix[column, row] = names[f"{prefix}_{index}_{row}_{column}"]
    return matrix


def _foreshortening(names, index, link, phi, phi_dot):
    """The second-order axial displacement of a stiffened link (docs/model.md).

    Returns ``u(L)``, its rate, and ``(int mu u, int mu udot, int mu xi u)``.
    """
    size = link.num_elastic
    g, h, j = (
        _symmetric(names, label, index, link.foreshortening_pattern, size)
        for label in FORESHORTENING_LABELS
    )
    half = sp.Rational(1, 2)
    end = -half * (phi.T * g * phi)[0]
    end_rate = -(phi.T * g * phi_dot)[0]
    mean = -half * (phi.T * h * phi)[0]
    mean_rate = -(phi.T * h * phi_dot)[0]
    moment = -half * (phi.T * j * phi)[0]
    return end, end_rate, (mean, mean_rate, moment)


def derive_arm(structure: ArmStructure) -> SymbolicArm:
    """Derive ``M(q)``, ``d(q, qd)``, the energies and the tip positions of ``structure``."""
    q, qd = coordinate_symbols(structure)
    n = structure.num_joints
    params = tuple(sp.Symbol(name, real=True) for name in structure.parameter_names)
    names = {s.name: s for s in params}
    theta, theta_dot = q[:n], qd[:n]
    phi_all, phi_dot_all = q[n:], qd[n:]
    slices = structure.elastic_slices()
    gravity = names.get("g", 0)

    kinetic = sp.Integer(0)
    potential = sp.Integer(0)
    velocity = sp.Matrix([0, 0])  # P: the joint's velocity in the current link frame
    position = sp.Matrix([0, 0])  # p_i in the base frame
    alpha = sp.Integer(0)
    alpha_dot = sp.Integer(0)
    end_slope = sp.Integer(0)  # s . Phi of the previous link
    end_slope_rate = sp.Integer(0)
    rigid_angle = sp.Integer(0)
    tip_rigid = sp.Matrix([0, 0])

    for i, link in enumerate(structure.links, start=1):
        relative = theta[i - 1] + end_slope
        alpha = alpha + relative
        alpha_dot = alpha_dot + theta_dot[i - 1] + end_slope_rate
        # a rotation keeps the length: |P|^2 is the squared speed of the previous link's end,
        # used unrotated so that no cos^2 + sin^2 appears in the expressions
        speed_squared = velocity[0] ** 2 + velocity[1] ** 2
        velocity = _rotate_into(relative, velocity)
        length, mass = names[f"L_{i}"], names[f"m_{i}"]
        first, inertia = names[f"S_{i}"], names[f"I_{i}"]
        phi = sp.Matrix(phi_all[slices[i - 1]])
        phi_dot = sp.Matrix(phi_dot_all[slices[i - 1]])
        r_i = link.num_elastic

        if r_i:
            a = sp.Matrix([names[f"a_{i}_{k}"] for k in range(r_i)])
            b = sp.Matrix([names[f"b_{i}_{k}"] for k in range(r_i)])
            e = sp.Matrix([names[f"e_{i}_{k}"] for k in range(r_i)])
            s = sp.Matrix([names[f"s_{i}_{k}"] for k in range(r_i)])
            modal_mass = _symmetric(names, "M", i, link.mass_pattern, r_i)
            modal_stiffness = _symmetric(names, "K", i, link.stiffness_pattern, r_i)
            a_phi, a_phi_dot = (a.T * phi)[0], (a.T * phi_dot)[0]
            e_phi, e_phi_dot = (e.T * phi)[0], (e.T * phi_dot)[0]
            twice_t = (
                mass * speed_squared
                + alpha_dot**2 * (inertia + (phi.T * modal_mass * phi)[0])
                + (phi_dot.T * modal_mass * phi_dot)[0]
                - 2 * velocity[0] * alpha_dot * a_phi
                + 2 * velocity[1] * (alpha_dot * first + a_phi_dot)
                + 2 * alpha_dot * (b.T * phi_dot)[0]
            )
            potential += sp.Rational(1, 2) * (phi.T * modal_stiffness * phi)[0]
            next_slope, next_slope_rate = (s.T * phi)[0], (s.T * phi_dot)[0]
            if link.geometric_stiffening:
                shortening, shortening_rate, mean_shortening = _foreshortening(
                    names, i, link, phi, phi_dot
                )
                twice_t += (
                    2 * velocity[0] * mean_shortening[1]
                    + 2 * velocity[1] * alpha_dot * mean_shortening[0]
                    + 2 * alpha_dot**2 * mean_shortening[2]
                )
            else:
                shortening = shortening_rate = sp.Integer(0)
                mean_shortening = (sp.Integer(0),)
        else:
            a_phi = e_phi = e_phi_dot = sp.Integer(0)
            shortening = shortening_rate = sp.Integer(0)
            mean_shortening = (sp.Integer(0),)
            twice_t = (
                mass * speed_squared + alpha_dot**2 * inertia + 2 * velocity[1] * alpha_dot * first
            )
            next_slope = next_slope_rate = sp.Integer(0)
        kinetic += twice_t / 2

        c, s_ = sp.cos(alpha), sp.sin(alpha)
        if structure.gravity:
            potential += gravity * (
                mass * position[1] + (first + mean_shortening[0]) * s_ + a_phi * c
            )

        # the deflected end of this link, where the next one is clamped
        along = length + shortening
        velocity = (
            velocity
            + alpha_dot * sp.Matrix([-e_phi, along])
            + sp.Matrix([shortening_rate, e_phi_dot])
        )
        position = position + sp.Matrix([c * along - s_ * e_phi, s_ * along + c * e_phi])
        end_slope, end_slope_rate = next_slope, next_slope_rate
        rigid_angle = rigid_angle + theta[i - 1]
        tip_rigid = tip_rigid + length * sp.Matrix([sp.cos(rigid_angle), sp.sin(rigid_angle)])

    if structure.payload:
        payload_mass, payload_inertia = names["m_p"], names["J_p"]
        kinetic += payload_mass * (velocity[0] ** 2 + velocity[1] ** 2) / 2
        kinetic += payload_inertia * (alpha_dot + end_slope_rate) ** 2 / 2
        if structure.gravity:
            potential += gravity * payload_mass * position[1]

    # derivatives by one tree walk per expression (flexbvp.codegen.differentiate.jacobian):
    # SymPy's term-by-term diff was most of a cold derivation of a three-link arm
    # T is quadratic in qd, so its gradient is the momentum M qd itself; taking it from the
    # gradient spares the symbolic product M qd, which (with the one below) was most of this
    # function's time on a four-link arm
    momentum = list(jacobian([kinetic], qd))
    second = jacobian(momentum, qd)
    # the upper triangle mirrored, so that M is symmetric to the last bit
    mass_matrix = sp.Matrix(len(qd), len(qd), lambda i, j: second[min(i, j), max(i, j)])
    # Coriolis and centrifugal terms: d/dt(dT/dqd) - dT/dq with qdd = 0, the first term the
    # derivative of the momentum along qd
    rates = [directional_derivative(p, q, qd) for p in momentum]
    coriolis = sp.Matrix(rates) - jacobian([kinetic], q).T
    forcing = coriolis + jacobian([potential], q).T
    for i, link in enumerate(structure.links, start=1):
        if link.joint_damping:
            forcing[i - 1] += names[f"c_{i}"] * theta_dot[i - 1]
        if link.num_elastic:
            damping = _symmetric(names, "D", i, link.damping_pattern, link.num_elastic)
            block = slices[i - 1]
            rate = sp.Matrix(phi_dot_all[block])
            forcing[n + block.start : n + block.stop, 0] += damping * rate
    return SymbolicArm(
        structure=structure,
        q=q,
        qd=qd,
        params=params,
        mass_matrix=mass_matrix,
        forcing=forcing,
        kinetic=kinetic,
        potential=potential,
        tip_rigid=tip_rigid,
        tip_elastic=position,
    )
