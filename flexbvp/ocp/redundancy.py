"""A first guess that exists where coasting fails: the rigid arm's minimum-velocity motion.

The coasting guess (the redundant joints keep their initial rates, u = 0) can drive the
dependent joints into a configuration where they cannot follow the task. The rigid arm's
redundancy resolution of least joint velocity, ``theta' = J(theta)^+ (X'(t) + k (X(t) -
h(theta)))`` (``J`` the rigid tip Jacobian of the constrained coordinates, ``h`` the rigid tip,
``k`` a small feedback gain that keeps the tip on the path against integration drift), moves all
joints together and stays regular wherever ``J`` has full rank: inside the workspace, which
:func:`flexbvp.ocp.task.check_reachable` has already checked. It needs no flexible dynamics, and
it is the optimum of the joint-velocity objective for a rigid arm without the boundary
conditions on the rates.
"""

from __future__ import annotations

import numpy as np

from ..exceptions import IntegrationError

_TIP_ROWS = {"x": 0, "y": 1}
# feedback gain (1/s) of the drift correction, relative to 1/tf
_GAIN = 10.0


def minimum_velocity_motion(
    arm, task, theta0, nodes: int
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(t, theta, theta_dot)`` on ``nodes`` uniform times of ``[0, tf]``.

    Raises IntegrationError when the integration stops (a rank-deficient Jacobian on the way).
    """
    from scipy.integrate import solve_ivp  # here: `flexbvp check` needs no integrator

    n, r = arm.num_joints, arm.num_elastic
    rows = [_TIP_ROWS[c] for c in task.coordinates]
    gain = _GAIN / task.t_final
    zeros = np.zeros(r)

    def rates(t: float, theta: np.ndarray) -> np.ndarray:
        q = np.concatenate([theta, zeros])
        kin = arm.kinematics(q, np.zeros(n + r))
        jacobian = kin["jacobian_rigid"][rows][:, :n]
        X, Xd, _ = (a[:, 0] for a in task.tip_jets(np.array([t])))
        error = X - kin["tip_rigid"][rows]
        return np.linalg.pinv(jacobian) @ (Xd + gain * error)

    t = np.linspace(0.0, task.t_final, nodes)
    solved = solve_ivp(
        rates,
        (0.0, task.t_final),
        np.asarray(theta0, float),
        t_eval=t,
        method="DOP853",
        rtol=1e-8,
        atol=1e-10,
    )
    if solved.status != 0 or not np.all(np.isfinite(solved.y)):
        raise IntegrationError(
            f"the rigid arm's minimum-velocity motion stopped at t = {solved.t[-1]:.4g} s: "
            f"{solved.message}",
            time=float(solved.t[-1]) if solved.t.size else 0.0,
        )
    theta = solved.y
    theta_dot = np.stack([rates(tk, theta[:, k]) for k, tk in enumerate(t)], axis=1)
    return t, theta, theta_dot
