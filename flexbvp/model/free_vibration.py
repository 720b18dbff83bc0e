"""What the arm does after the motion: its free vibration with the joints braked at ``tf``
(docs/outputs.md, "Residual vibration").

The joints are stopped at ``tf`` at once, an impulsive constraint: the impulse acts on the joint
rows of eq. (2) only, so the elastic part of the generalised momentum, ``M21 thd + M22 Phid``, is
the same just before and just after, with ``thd = 0`` after (:func:`braked_rates`)::

    M22 Phid+ = M22 Phid- + M21 thd-.

A beam that arrives moving with its joint keeps its momentum: stopping the joint is what sets it
swinging. Then, with every joint locked, the elastic rows of eq. (2) alone govern the links,
``M22 Phi'' + d2(q, qd) = 0``, ``q = [theta(tf), Phi]``, ``qd = [0, Phi']``. In the arm's
linear small-deflection model these are linear in ``Phi`` up to terms of second order in the
small elastic motion (the elastic Coriolis terms), and the vibration is that of

    M Phi'' + D Phi' + K Phi + g = 0,

``M = M22`` at ``Phi = 0``, ``K`` and ``D`` the model's own linear terms (its stiffness with any
gravity stiffening, its modal damping: derivatives of ``d2`` at rest, exact for terms linear in
``Phi``, ``Phi'``) and ``g`` the static load. :func:`braked_vibration` solves it exactly: about
the static deflection ``-K^-1 g``, in the modes of ``K v = w^2 M v``, as the propagator
``exp(A h)`` of the first-order system over one sample step, applied step by step. The window's
length is a number of periods of the slowest mode.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.linalg import block_diag, eigh, expm

#: Samples of the window (uniform); enough for 5 periods of the slowest mode and its harmonics.
WINDOW_SAMPLES = 1001


@dataclass(frozen=True)
class FreeVibration:
    """The locked arm's vibration after ``tf``.

    Attributes
    ----------
    t : ndarray, shape (m,)
        Times after ``tf`` (s), from 0.
    phi : ndarray, shape (r, m)
        Elastic coordinates.
    tip_deflection : ndarray, shape (m,)
        ``|elastic tip - rigid tip|`` (m).
    period : float
        Period of the slowest mode of the locked arm (s); NaN for a rigid arm.
    energy : float
        Elastic plus kinetic energy at ``tf`` (J), of the arm as it arrives (joint rates included:
        what the brake absorbs and what the beam keeps).
    """

    t: np.ndarray
    phi: np.ndarray
    tip_deflection: np.ndarray
    period: float
    energy: float

    @property
    def largest(self) -> float:
        """The largest tip deflection in the window (m); 0 for an empty window."""
        return float(np.max(self.tip_deflection)) if self.tip_deflection.size else 0.0


def stiffness_matrix(arm) -> np.ndarray:
    """The block-diagonal modal stiffness ``K`` of every flexible link, shape (r, r)."""
    blocks = [props.modal_stiffness for props in arm.properties if props.flexible]
    return block_diag(*blocks) if blocks else np.zeros((0, 0))


def locked_frequencies(arm, theta) -> np.ndarray:
    """Natural frequencies (rad/s, ascending) of the arm with its joints locked at ``theta``."""
    n, r = arm.num_joints, arm.num_elastic
    if r == 0:
        return np.zeros(0)
    q = np.concatenate([np.asarray(theta, float), np.zeros(r)])
    mass = arm.mass_matrix(q)[n:, n:]
    values = eigh(stiffness_matrix(arm), mass, eigvals_only=True)
    return np.sqrt(np.clip(values, 0.0, None))


def braked_rates(arm, q, qd) -> np.ndarray:
    """``Phid+``, shape (r,): the elastic rates just after the joints are stopped at once in the
    state ``q, qd`` (shape (nq,)), from ``M22 Phid+ = M22 Phid- + M21 thd-`` (module docstring).
    """
    n = arm.num_joints
    q, qd = np.asarray(q, dtype=float), np.asarray(qd, dtype=float)
    mass = arm.mass_matrix(q)
    return qd[n:] + np.linalg.solve(mass[n:, n:], mass[n:, :n] @ qd[:n])


@dataclass(frozen=True)
class LockedArm:
    """The linear elastic equations of the arm with its joints locked at ``theta``:
    ``M Phi'' + D Phi' + K Phi + g = 0``, each matrix shape (r, r), ``g`` shape (r,)."""

    mass: np.ndarray
    damping: np.ndarray
    stiffness: np.ndarray
    load: np.ndarray

    @classmethod
    def at(cls, arm, theta) -> LockedArm:
        """The model's own linear terms at rest at ``theta``: ``d2`` at ``Phi = Phi' = 0``
        (the load) and its central differences in ``Phi`` and ``Phi'`` (exact for terms linear
        in them, and the terms of second order in the rates cancel)."""
        n, r = arm.num_joints, arm.num_elastic
        rest = np.concatenate([np.asarray(theta, dtype=float), np.zeros(r)])[:, None]
        step = 1e-6 * max(p.length for p in arm.properties)
        shifts = np.zeros((n + r, 2 * r))  # columns +step e_k, then -step e_k, k elastic
        shifts[n:, :r] = step * np.eye(r)
        shifts[n:, r:] = -step * np.eye(r)
        still = np.zeros_like(shifts)
        d2_moved = arm.partitioned(rest + shifts, still)["d2"]
        d2_rated = arm.partitioned(rest + still, shifts)["d2"]
        stiffness = (d2_moved[:, :r] - d2_moved[:, r:]) / (2 * step)
        damping = (d2_rated[:, :r] - d2_rated[:, r:]) / (2 * step)
        at_rest = arm.partitioned(rest, np.zeros_like(rest))
        return cls(
            mass=at_rest["M22"][:, :, 0],
            damping=damping,
            stiffness=0.5 * (stiffness + stiffness.T),
            load=at_rest["d2"][:, 0],
        )

    def frequencies(self) -> np.ndarray:
        """Undamped natural frequencies (rad/s, ascending), from ``K v = w^2 M v``."""
        values = eigh(self.stiffness, self.mass, eigvals_only=True)
        return np.sqrt(np.clip(values, 0.0, None))

    def response(self, t, phi0, phi_dot0) -> np.ndarray:
        """``Phi`` at the uniform times ``t`` (from 0, shape (m,)) from ``Phi(0), Phi'(0)``,
        shape (r, m): exact, in the modes ``V`` (``V^T M V = I``, ``V^T K V = diag(w^2)``)."""
        r = self.mass.shape[0]
        values, modes = eigh(self.stiffness, self.mass)
        static = -np.linalg.solve(self.stiffness, self.load)
        # modal coordinates xi = V^T M (Phi - static): xi'' + C xi' + diag(w^2) xi = 0
        xi = modes.T @ self.mass @ (np.asarray(phi0, dtype=float) - static)
        xi_dot = modes.T @ self.mass @ np.asarray(phi_dot0, dtype=float)
        system = np.block(
            [[np.zeros((r, r)), np.eye(r)], [-np.diag(values), -(modes.T @ self.damping @ modes)]]
        )
        state = np.empty((2 * r, t.size))
        state[:, 0] = np.concatenate([xi, xi_dot])
        if t.size > 1:
            propagator = expm(system * (t[1] - t[0]))
            for k in range(1, t.size):
                state[:, k] = propagator @ state[:, k - 1]
        return static[:, None] + modes @ state[:r]


def braked_vibration(arm, q, qd, periods: float) -> FreeVibration:
    """The arm's free vibration after its joints are braked in the state ``q, qd`` at ``tf``,
    over ``periods`` periods of its slowest mode (module docstring).

    Parameters
    ----------
    arm : flexbvp.model.arm.Arm
    q, qd : ndarray, shape (nq,)
        ``[theta, Phi]`` and its rates at ``tf``, just before the brake (joint rates included).
    periods : float
        Length of the window in periods of the slowest mode (0: an empty window).
    """
    n, r = arm.num_joints, arm.num_elastic
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    kinetic, _ = arm.energy(q, qd)
    energy = float(kinetic) + 0.5 * float(q[n:] @ stiffness_matrix(arm) @ q[n:])
    if r == 0:
        return FreeVibration(np.zeros(0), np.zeros((0, 0)), np.zeros(0), float("nan"), energy)
    locked = LockedArm.at(arm, q[:n])
    slowest = float(locked.frequencies()[0])
    period = 2.0 * np.pi / slowest if slowest > 0 else float("nan")
    if periods <= 0 or not slowest > 0:
        empty = np.zeros(0)
        return FreeVibration(empty, np.zeros((r, 0)), empty, period, energy)
    t = np.linspace(0.0, periods * period, WINDOW_SAMPLES)
    phi = locked.response(t, q[n:], braked_rates(arm, q, qd))
    held = np.vstack([np.repeat(q[:n, None], t.size, axis=1), phi])
    return FreeVibration(t, phi, tip_deflection(arm, held), period, energy)


#: Below this (m) the deflection is taken to first order in Phi: the difference of two tip
#: positions of metres would round a deflection of 1e-16 m and less to nothing.
_LINEAR_BELOW = 1e-6


def tip_deflection(arm, q) -> np.ndarray:
    """``|elastic tip - rigid tip|`` at configurations ``q`` of shape (nq, m), shape (m,).

    Small deflections are evaluated to first order, ``|dh_elastic/dPhi Phi|`` (exact to
    ``O(|Phi|^2)``), so that an arm brought to rest shows its tiny residual and not rounding.
    """
    n = arm.num_joints
    kin = arm.kinematics(q)
    exact = np.linalg.norm(kin["tip_elastic"] - kin["tip_rigid"], axis=0)
    linear = np.linalg.norm(np.einsum("ikm,km->im", kin["jacobian_elastic"][:, n:], q[n:]), axis=0)
    return np.where(linear < _LINEAR_BELOW, linear, exact)
