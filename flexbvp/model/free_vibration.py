"""What the arm does after the motion: its free vibration with the joints held at their final
angles (docs/outputs.md, "Residual vibration").

With every joint locked, ``theta = theta(tf)`` and ``theta' = theta'' = 0``, the elastic rows of
eq. (2) alone govern the links,

    M22(q) Phi'' + d2(q, qd) = 0,    q = [theta(tf), Phi],  qd = [0, Phi'],

started from ``Phi(tf), Phi'(tf)``. (The joint rows then give the holding torques, not needed
here.) The window's length is a number of periods of the slowest mode of the locked arm, from
``K v = w^2 M22 v`` at the final configuration.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp
from scipy.linalg import block_diag, eigh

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
        Elastic plus kinetic energy at ``tf`` (J), of the arm as it arrives (joint rates included).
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


def free_vibration(arm, q, qd, periods: float) -> FreeVibration:
    """Simulate the locked arm for ``periods`` periods of its slowest mode from the state at tf.

    Parameters
    ----------
    arm : flexbvp.model.arm.Arm
    q, qd : ndarray, shape (nq,)
        ``[theta, Phi]`` and its rates at ``tf``.
    periods : float
        Length of the window in periods of the slowest mode (0: an empty window).
    """
    n, r = arm.num_joints, arm.num_elastic
    q, qd = np.asarray(q, float), np.asarray(qd, float)
    stiffness = stiffness_matrix(arm)
    kinetic, _ = arm.energy(q, qd)
    energy = float(kinetic) + 0.5 * float(q[n:] @ stiffness @ q[n:])
    frequencies = locked_frequencies(arm, q[:n])
    if r == 0 or periods <= 0 or frequencies[0] <= 0:
        empty = np.zeros(0)
        period = 2 * np.pi / frequencies[0] if r and frequencies[0] > 0 else float("nan")
        return FreeVibration(empty, np.zeros((r, 0)), empty, period, energy)
    period = 2.0 * np.pi / float(frequencies[0])
    theta = q[:n]

    def rates(_t, state):
        phi, phi_dot = state[:r], state[r:]
        q_now = np.concatenate([theta, phi])
        blocks = arm.partitioned(q_now, np.concatenate([np.zeros(n), phi_dot]))
        return np.concatenate([phi_dot, np.linalg.solve(blocks["M22"], -blocks["d2"])])

    start = np.concatenate([q[n:], qd[n:]])
    # the motion is tiny after a good stop: tolerances relative to its own amplitude
    amplitude = max(float(np.max(np.abs(q[n:]))), float(np.max(np.abs(qd[n:]))) / frequencies[0])
    t = np.linspace(0.0, periods * period, WINDOW_SAMPLES)
    if amplitude == 0.0:
        phi = np.zeros((r, t.size))
    else:
        solved = solve_ivp(
            rates,
            (0.0, t[-1]),
            start,
            t_eval=t,
            method="DOP853",
            rtol=1e-10,
            atol=1e-12 * amplitude,
        )
        phi = solved.y[:r]
    locked = np.vstack([np.repeat(theta[:, None], t.size, axis=1), phi])
    return FreeVibration(t, phi, tip_deflection(arm, locked), period, energy)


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
