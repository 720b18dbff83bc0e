"""The motion of an arm on its task with one joint's torque held at zero, and its cost.

    python benchmarks/unactuated_motion.py [--example paper-deflection] [--joint 0]

In the reduced dynamics ``xdot = f(t, x, u)`` the joint torques are affine in the redundant
accelerations ``u`` for a given state (eq. 1 with the task's accelerations, eq. 8), so with one
redundant joint the control that makes ``tau_j = 0`` is ``u = -tau_j(x, 0) / (tau_j(x, 1) -
tau_j(x, 0))`` wherever that slope is not zero. Integrated from the start state, it gives the one
motion along the task whose joint ``j`` is unactuated. Where it reaches ``tf`` it keeps ``|tau_j|
<= B`` for every ``B >= 0``: **no positive bound on that joint's torque is too tight to be met**,
and the bounded optimum's cost can never exceed this motion's cost (it is feasible for every
bound), which is the limit of that cost as ``B -> 0`` when the bounded optima approach it.

This is independent of the planner's search: no costate, no optimisation, no mesh; only the arm
model and the task, integrated by SciPy's DOP853 at two tolerances (their difference is the
integration error's scale). The torque sweep's figure draws the cost it gives
(``benchmarks/torque_sweep.py``), and ``tests/test_torque_edge.py`` checks the bounded optima
against it.
"""

from __future__ import annotations

import argparse
from dataclasses import dataclass

import numpy as np
from scipy.integrate import solve_ivp

from flexbvp import build, load_example

#: The tolerances of the two integrations (relative; absolute 1e-2 of it).
TOLERANCES = (1e-8, 1e-10)


@dataclass(frozen=True)
class UnactuatedMotion:
    """The motion with ``tau_joint = 0``: where it ended, its cost, and its states at ``t``."""

    joint: int
    reached: float  # the time the integration reached (tf when the motion exists)
    t_final: float
    cost: float  # int x^T Q x + u^T R u dt, the objective's running cost, at the finer tolerance
    cost_change: float  # |cost at the finer tolerance - cost at the coarser|
    t: np.ndarray
    x: np.ndarray  # (N, len(t))
    u: np.ndarray  # (len(t),)

    @property
    def exists(self) -> bool:
        return self.reached >= self.t_final * (1.0 - 1e-12)


def _joint_torque(planning, joint: int, t: float, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """``tau_joint`` at one time and state for each control value of ``u`` (shape (k,))."""
    ocp, arm = planning.ocp, planning.arm
    k = u.size
    states = np.repeat(x[:, None], k, axis=1)
    qdd = ocp.accelerations(np.full(k, t), states, u[None, :])
    q, qd = ocp.split(states)
    return arm.torques(q, qd, qdd[: ocp.layout.arm_nq])[joint]


def zero_torque_control(planning, joint: int, t: float, x: np.ndarray) -> float:
    """The redundant acceleration that makes ``tau_joint`` zero (module docstring)."""
    at_zero, at_one = _joint_torque(planning, joint, t, x, np.array([0.0, 1.0]))
    return float(-at_zero / (at_one - at_zero))


def unactuated_motion(planning, joint: int, samples: int = 201) -> UnactuatedMotion:
    """The motion of ``planning`` (:func:`flexbvp.build`) with joint ``joint``'s torque zero."""
    ocp = planning.ocp
    if ocp.layout.controls != 1:
        raise ValueError("one redundant joint is needed for a unique unactuated motion")
    Q, R = ocp.Q, float(np.asarray(ocp.R).reshape(-1)[0])

    def rhs(t, z):
        x = z[:-1]
        u = zero_torque_control(planning, joint, t, x)
        dx = ocp.state_derivative(np.array([t]), x[:, None], np.array([[u]]))[:, 0]
        return np.concatenate([dx, [x @ Q @ x + R * u * u]])

    z0 = np.concatenate([ocp.x0, [0.0]])
    runs = [
        solve_ivp(
            rhs,
            (0.0, ocp.t_final),
            z0,
            method="DOP853",
            rtol=tol,
            atol=1e-2 * tol,
            dense_output=True,
        )
        for tol in TOLERANCES
    ]
    fine = runs[-1]
    t = np.linspace(0.0, fine.t[-1], samples)
    z = fine.sol(t)
    u = np.array([zero_torque_control(planning, joint, ti, z[:-1, i]) for i, ti in enumerate(t)])
    return UnactuatedMotion(
        joint=joint,
        reached=float(min(run.t[-1] for run in runs)),
        t_final=float(ocp.t_final),
        cost=float(fine.y[-1, -1]),
        cost_change=float(abs(fine.y[-1, -1] - runs[0].y[-1, -1])),
        t=t,
        x=z[:-1],
        u=u,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--example", default="paper-deflection")
    parser.add_argument("--joint", type=int, default=0, help="0-based joint index")
    args = parser.parse_args(argv)
    motion = unactuated_motion(build(load_example(args.example)), args.joint)
    state = "exists over" if motion.exists else "ends early in"
    print(
        f"{args.example}, tau_{args.joint + 1} = 0: the motion {state} [0, {motion.reached:g}] s "
        f"of [0, {motion.t_final:g}] s; cost {motion.cost:.10g} "
        f"(tolerances {TOLERANCES[0]:g} and {TOLERANCES[1]:g} differ by {motion.cost_change:.1e})"
    )
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
