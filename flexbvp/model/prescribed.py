"""The elastic coordinates' response to a prescribed joint motion (docs/model.md).

With the joint angles given as functions of time, eq. (2) alone is an ordinary differential
equation for the elastic coordinates,

    M22(q) Phidd = -(M21(q) thdd + d2(q, qd)),    q = [theta(t); Phi],

cheap to integrate. It answers two questions about a planned motion: how a different model of the
same arm (one with geometric stiffening) deflects along it, and how the arm vibrates once the
joints stop and hold their final angles (the residual vibration).

Two ways to solve it. :func:`elastic_response` integrates it forward (DOP853), the model
evaluated one point at a time. :func:`collocated_response` solves the same initial-value problem
as a boundary problem over the whole motion by collocation (``scipy.integrate.solve_bvp``, all
conditions at ``t = 0``): each Newton iteration evaluates the model on every node in one call, so
on the paper's problem 1 it is several times faster, and more accurate at its tolerance. The
stiffening estimate uses it, and the integrator where it does not converge.
"""

from __future__ import annotations

import dataclasses

import numpy as np
from scipy.integrate import solve_bvp, solve_ivp
from scipy.interpolate import make_interp_spline

from .free_vibration import braked_rates, stiffness_matrix

# A quintic spline through the sampled angles: its second derivative (the joint accelerations)
# is smooth, so the integrators see no kinks between samples.
_SPLINE_DEGREE = 5
_RTOL, _ATOL_FRACTION = 1e-9, 1e-12
# The stiffened model's deflection only sizes a warning (how far to trust the plan, advised on
# when it is 10 % larger): a loose tolerance serves, and the solve computes it on every result
# whose links turn fast. Measured on the paper's problem 1 against DOP853 at rtol 1e-9 (peak
# 0.345910 m): DOP853 at rtol 1e-5 is 2.8e-4 (relative) off in the peak, collocation at tol
# 1e-4 7.5e-5 off, in 0.06 s instead of 0.7-1.0 s (the same machine, loaded; tests/
# test_prescribed.py holds both to 3e-4 of a tight integration on other motions too).
ESTIMATE_RTOL = 1e-5
ESTIMATE_TOL = 1e-4
# Collocation's first mesh (uniform; solve_bvp refines it where the residual asks) and its limit.
_FIRST_NODES = 201
_MAX_NODES = 100_000


class JointMotion:
    """Joint angles sampled on ``t`` (shape (n, m)), as a smooth function of time.

    After the last sample the joints hold their final angles (rates and accelerations zero).
    """

    def __init__(self, t: np.ndarray, theta: np.ndarray):
        self.t_final = float(t[-1])
        self._spline = make_interp_spline(t, np.asarray(theta, dtype=float).T, k=_SPLINE_DEGREE)
        self._final = np.asarray(theta, dtype=float)[:, -1]

    def __call__(self, t) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``theta, theta_dot, theta_ddot`` at ``t``: each shape (n,) or (n, len(t))."""
        t_array = np.asarray(t, dtype=float)
        inside = np.minimum(t_array, self.t_final)
        held = t_array > self.t_final
        values = [self._spline(inside, nu=k).T for k in range(3)]
        values[0] = np.where(held, self._final.reshape((-1,) + (1,) * t_array.ndim), values[0])
        for k in (1, 2):
            values[k] = np.where(held, 0.0, values[k])
        return tuple(values)


def elastic_response(arm, motion: JointMotion, t_eval, phi0, phi_dot0, rtol: float = _RTOL):
    """``Phi, Phidot`` (each (r, len(t_eval))) of ``arm`` with its joints moving as ``motion``,
    integrated to the relative tolerance ``rtol``.

    ``t_eval`` starts at 0; past ``motion.t_final`` the joints hold still. A motion that ends
    with the joints still turning is braked at once, the elastic momentum kept
    (:func:`flexbvp.model.free_vibration.braked_rates`); the integration restarts there.
    """
    r = arm.num_elastic
    t_eval = np.asarray(t_eval, dtype=float)

    def rhs(t, y):
        theta, theta_dot, theta_ddot = motion(t)
        q = np.concatenate([theta, y[:r]])
        qd = np.concatenate([theta_dot, y[r:]])
        parts = arm.partitioned(q, qd)
        load = parts["M12"].T @ theta_ddot + parts["d2"]
        return np.concatenate([y[r:], np.linalg.solve(parts["M22"], -load)])

    y = np.concatenate([np.asarray(phi0, dtype=float), np.asarray(phi_dot0, dtype=float)])
    scale = max(float(np.max(np.abs(y))), 1e-3 * max(p.length for p in arm.properties))
    pieces, start = [], 0.0
    for stop in sorted({min(motion.t_final, t_eval[-1]), t_eval[-1]}):
        if stop <= start:
            continue
        inside = t_eval[(t_eval >= start) & (t_eval <= stop)]
        if pieces:
            inside = inside[inside > start]
        solved = solve_ivp(
            rhs,
            (start, stop),
            y,
            method="DOP853",
            t_eval=inside,
            rtol=rtol,
            atol=_ATOL_FRACTION * scale,
            dense_output=True,
        )
        if not solved.success:
            raise RuntimeError(f"the elastic response could not be integrated: {solved.message}")
        pieces.append(solved.y)
        y, start = solved.sol(stop), stop
        if stop == motion.t_final:
            y = _stopped(arm, motion, y)
    values = np.hstack(pieces) if pieces else y[:, None]
    return values[:r], values[r:]


def collocated_response(
    arm, motion: JointMotion, t_eval, phi0, phi_dot0, tol: float = ESTIMATE_TOL
) -> tuple[np.ndarray, np.ndarray]:
    """``Phi, Phidot`` (each (r, len(t_eval))) of ``arm`` with its joints moving as ``motion``,
    by collocation over ``[0, t_eval[-1]]`` (module docstring) to ``solve_bvp``'s ``tol``, in
    units of the response's size.

    ``t_eval`` starts at 0 and ends at or before ``motion.t_final`` (the brake at ``t_final`` is
    :func:`elastic_response`'s). Raises RuntimeError when the collocation does not converge.

    ``solve_bvp`` measures the residual against ``1 + |f|``: for deflections far below a metre
    that is an absolute test, loose on them. The coordinates are therefore divided by the size
    of the response, taken from its quasi-static part (:func:`_response_scale`), so that ``tol``
    is relative to the response however little the arm deflects.
    """
    r = arm.num_elastic
    t_eval = np.asarray(t_eval, dtype=float)
    if t_eval[-1] > motion.t_final * (1 + 1e-12):
        raise ValueError("collocated_response ends at the motion's end (elastic_response brakes)")
    y0 = np.concatenate([np.asarray(phi0, dtype=float), np.asarray(phi_dot0, dtype=float)])

    def rates(t, y):
        theta, theta_dot, theta_ddot = motion(t)
        parts = arm.partitioned(np.vstack([theta, y[:r]]), np.vstack([theta_dot, y[r:]]))
        load = np.einsum("jim,jm->im", parts["M12"], theta_ddot) + parts["d2"]
        masses = np.moveaxis(parts["M22"], -1, 0)
        return np.vstack([y[r:], -np.linalg.solve(masses, load.T[:, :, None])[:, :, 0].T])

    t = np.linspace(0.0, t_eval[-1], _FIRST_NODES)
    scale = _response_scale(arm, rates, t, y0)[:, None]
    solved = solve_bvp(
        lambda t, z: rates(t, z * scale) / scale,
        lambda z0, z_end: z0 - y0 / scale[:, 0],
        t,
        np.repeat(y0[:, None] / scale, t.size, axis=1),
        tol=tol,
        max_nodes=_MAX_NODES,
    )
    if solved.status != 0:
        raise RuntimeError(f"the elastic response could not be collocated: {solved.message}")
    values = solved.sol(t_eval) * scale
    return values[:r], values[r:]


def _response_scale(arm, rates, t: np.ndarray, y0: np.ndarray) -> np.ndarray:
    """One size for the elastic coordinates and one for their rates, shape (2r,): the larger of
    the start's and of the quasi-static response's, ``Phi_s = -K^-1 (M21 thdd + d2)`` at
    ``Phi = Phi' = 0`` along the motion (the deflection the joints' motion forces, one call of
    the model on all of ``t``), its rates by differences; at least 1e-12 of the longest link."""
    r = arm.num_elastic
    forcing = rates(t, np.zeros((2 * r, t.size)))[r:]  # -M22^-1 (M21 thdd + d2) at rest
    mass = arm.partitioned(np.zeros(arm.num_coordinates), np.zeros(arm.num_coordinates))["M22"]
    static = np.linalg.solve(stiffness_matrix(arm), mass @ forcing)
    floor = 1e-12 * max(p.length for p in arm.properties)
    sizes = [
        max(float(np.max(np.abs(static))), float(np.max(np.abs(y0[:r]))), floor),
        max(float(np.max(np.abs(np.gradient(static, t, axis=1)))), float(np.max(np.abs(y0[r:]))),
            floor),
    ]
    return np.repeat(sizes, r)


def _stopped(arm, motion: JointMotion, y: np.ndarray) -> np.ndarray:
    """The elastic state just after the joints stop at ``t_final``
    (:func:`flexbvp.model.free_vibration.braked_rates`)."""
    r = arm.num_elastic
    theta, theta_dot, _ = motion(motion.t_final)
    q = np.concatenate([theta, y[:r]])
    qd = np.concatenate([theta_dot, y[r:]])
    return np.concatenate([y[:r], braked_rates(arm, q, qd)])


def tip_deflection(arm, motion: JointMotion, t, phi) -> np.ndarray:
    """``|tip_elastic - tip_rigid|`` at ``t`` (shape (m,)) for elastic coordinates ``phi``."""
    theta = motion(t)[0]
    kinematics = arm.kinematics(np.vstack([theta, phi]))
    return np.linalg.norm(kinematics["tip_elastic"] - kinematics["tip_rigid"], axis=0)


def stiffened_tip_deflection(robot, t, theta, phi0, phi_dot0, progress=None) -> np.ndarray:
    """The tip deflection (shape (m,)) of ``robot`` with geometric stiffening on every flexible
    link, its joints moving as ``theta`` (shape (n, m)) on ``t``, from the elastic state
    ``phi0, phi_dot0``: what a stiffened model says of a motion planned without it, to
    :data:`ESTIMATE_TOL` (:func:`collocated_response`; where that fails, integrated to
    :data:`ESTIMATE_RTOL`)."""
    from .arm import Arm

    arm = Arm(stiffened_robot(robot), progress)
    motion = JointMotion(t, theta)
    try:
        phi, _ = collocated_response(arm, motion, t, phi0, phi_dot0)
    except RuntimeError:  # a response collocation cannot follow: integrate it instead
        phi, _ = elastic_response(arm, motion, t, phi0, phi_dot0, rtol=ESTIMATE_RTOL)
    return tip_deflection(arm, motion, t, phi)


def stiffened_robot(robot):
    """``robot`` with geometric stiffening on every flexible link."""
    links = tuple(
        dataclasses.replace(link, geometric_stiffening=True) if link.flexible else link
        for link in robot.links
    )
    return dataclasses.replace(robot, links=links)
