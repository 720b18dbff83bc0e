"""Where the points of the deformed arm are, computed numerically (no SymPy).

This is the kinematics of docs/model.md written directly in NumPy: used to draw the arm with its
links in their deflected shape, and, being independent of the symbolic derivation, as a check of it
(the kinetic energy integrated over these points must equal ``1/2 qd^T M(q) qd``; for a link
with geometric stiffening, to second order in the elastic coordinates). It works with
complex ``q`` too, so velocities can be taken by complex-step differentiation.
"""

from __future__ import annotations

import numpy as np


def _rotate(angle, vector):
    c, s = np.cos(angle), np.sin(angle)
    return np.stack([c * vector[0] - s * vector[1], s * vector[0] + c * vector[1]])


def link_points(arm, q, stations=None):
    """Points along every link of the deformed arm.

    Parameters
    ----------
    arm : flexbvp.model.arm.Arm
    q : array_like, shape (nq,) or (nq, m)
        ``[theta, Phi]``; may be complex.
    stations : list of array_like, optional
        For each link, the positions ``xi`` along it (default: 41 points from 0 to ``L``).

    Returns
    -------
    list of ndarray
        For each link, shape ``(2, len(xi))`` or ``(2, len(xi), m)``: base-frame coordinates.
    """
    q = np.asarray(q)
    n = arm.num_joints
    theta, phi = q[:n], q[n:]
    position = np.zeros((2,) + q.shape[1:], dtype=q.dtype)
    alpha = np.zeros(q.shape[1:], dtype=q.dtype)
    end_slope = np.zeros(q.shape[1:], dtype=q.dtype)
    points = []
    for i, (props, block) in enumerate(zip(arm.properties, arm.elastic_slices(), strict=True)):
        alpha = alpha + theta[i] + end_slope
        xi = (
            np.linspace(0.0, props.length, 41)
            if stations is None
            else np.asarray(stations[i], dtype=float)
        )
        coords = phi[block]
        if props.flexible:
            w = np.tensordot(props.basis.values(xi), coords, axes=(0, 0))  # (len(xi), ...)
            end_w = np.tensordot(props.tip_value, coords, axes=(0, 0))
            end_slope = np.tensordot(props.tip_slope, coords, axes=(0, 0))
            # the foreshortening of a stiffened link (zero otherwise)
            u = props.axial_shortening(xi, coords)
            end_u = props.axial_shortening(np.array([props.length]), coords)[0]
        else:
            w = np.zeros(xi.shape + q.shape[1:], dtype=q.dtype)
            end_w = np.zeros(q.shape[1:], dtype=q.dtype)
            end_slope = np.zeros(q.shape[1:], dtype=q.dtype)
            u = end_u = 0.0
        along = np.broadcast_to(xi.reshape(xi.shape + (1,) * (q.ndim - 1)), w.shape) + u
        local = np.stack([along, w])
        points.append(position[:, None] + _rotate(alpha[None], local))
        position = position + _rotate(
            alpha, np.stack([np.full(alpha.shape, props.length, dtype=q.dtype) + end_u, end_w])
        )
    return points


def joint_positions(arm, q):
    """Joints and tip of the deformed arm: shape ``(n + 1, 2)`` or ``(n + 1, 2, m)``."""
    stations = [np.array([0.0, p.length]) for p in arm.properties]
    points = link_points(arm, q, stations)
    return np.stack([p[:, 0] for p in points] + [points[-1][:, 1]])
