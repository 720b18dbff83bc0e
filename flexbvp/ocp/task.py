"""The task constraint at t = 0: checking an initial state and projecting it onto the path.

``initial.consistency`` (docs/problem-file.md): ``project`` moves the dependent joints (and their
velocities) so that the tip is on ``X(0)`` with velocity ``X'(0)``; ``strict`` refuses a start
that is off. For a path in the path parameter s the start is ``X(s = 0)`` with velocity
``X'(s = 0) s_dot(0)`` (``task.s_dot``); where ``s_dot(0)`` is free, any velocity along
``X'(s = 0)`` is on the task, and the projection takes the least-squares speed along it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ConfigError

_TIP_ROWS = {"x": 0, "y": 1}
# How far from the path a start may be and still count as on it (m and m/s): far below any
# tolerance the boundary solver is asked for, far above the rounding of a projected start.
_ON_PATH = 1e-10


@dataclass(frozen=True)
class Projection:
    """What the projection changed: joint index (1-based) -> (given, projected)."""

    theta: dict = field(default_factory=dict)
    theta_dot: dict = field(default_factory=dict)
    position_error: float = 0.0  # the tip's distance from X(0) before projection (m)
    velocity_error: float = 0.0

    @property
    def changed(self) -> bool:
        return bool(self.theta or self.theta_dot)

    def to_dict(self) -> dict:
        if not self.changed:
            return {}
        return {
            "theta": {str(k): {"given": a, "projected": b} for k, (a, b) in self.theta.items()},
            "theta_dot": {
                str(k): {"given": a, "projected": b} for k, (a, b) in self.theta_dot.items()
            },
            "tip_position_error_before_m": self.position_error,
            "tip_velocity_error_before_m_per_s": self.velocity_error,
        }

    def describe(self) -> str:
        parts = [f"theta_{k} {a:.6g} -> {b:.6g}" for k, (a, b) in self.theta.items()]
        parts += [f"theta_dot_{k} {a:.6g} -> {b:.6g}" for k, (a, b) in self.theta_dot.items()]
        return (
            f"initial state projected onto the task (tip was {self.position_error:.3g} m "
            f"off the path and {self.velocity_error:.3g} m/s off its velocity): " + ", ".join(parts)
        )


def _task_kinematics(arm, task, q, qd):
    kin = arm.kinematics(q, qd)
    label = task.tip_point
    rows = [_TIP_ROWS[c] for c in task.coordinates]
    return kin[f"tip_{label}"][rows], kin[f"jacobian_{label}"][rows]


def tip_at(task, end: str) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """What the task fixes of the tip at ``end``, ``"start"`` (t = 0) or ``"end"`` (t = tf).

    Returns
    -------
    X, Xd : ndarray, shape (dim,)
        The tip's position and velocity there: ``X(t)``, ``X'(t)`` for a path in t;
        ``X(s)``, ``X'(s) s_dot`` for a path in s (s = 0 or 1), ``Xd = 0`` if ``s_dot`` is free
        there.
    along : ndarray, shape (dim, k)
        The directions the velocity may have besides ``Xd`` (k = 0, or k = 1 with
        ``X'(s)`` where ``s_dot`` is free).
    """
    none = np.zeros((task.dimension, 0))
    if task.path_parameter == "t":
        t = 0.0 if end == "start" else task.t_final
        X, Xd, _ = (a[:, 0] for a in task.tip_jets(np.array([t])))
        return X, Xd, none
    s, speed = (0.0, task.s_dot[0]) if end == "start" else (1.0, task.s_dot[1])
    X, slope = (a[:, 0] for a in task.path_jets(np.array([s]), order=1))
    if speed is None:
        return X, np.zeros_like(X), slope[:, None]
    return X, slope * speed, none


def _off(residual: np.ndarray, along: np.ndarray) -> np.ndarray:
    """The part of ``residual`` no combination of the columns of ``along`` removes."""
    if along.shape[1] == 0:
        return residual
    return residual - along @ np.linalg.lstsq(along, residual, rcond=None)[0]


def consistent_initial_state(arm, task, initial, redundant):
    """``x0`` on the task at t = 0, and the :class:`Projection` that made it so.

    Parameters
    ----------
    arm : flexbvp.model.arm.Arm
    task, initial : flexbvp.config.Task, flexbvp.config.Initial
    redundant : sequence of int
        0-based redundant joints; the others are moved.

    Raises
    ------
    ConfigError
        ``strict`` consistency and a start off the path, or no configuration on the path near
        the given one.
    """
    n = arm.num_joints
    dependent = [j for j in range(n) if j not in redundant]
    theta = np.array(initial.theta, dtype=float)
    theta_dot = np.array(initial.theta_dot, dtype=float)
    phi = np.array(initial.phi, dtype=float)
    phi_dot = np.array(initial.phi_dot, dtype=float)
    X, Xd, along = tip_at(task, "start")

    def residuals(th, thd):
        q, qd = np.concatenate([th, phi]), np.concatenate([thd, phi_dot])
        tip, jac = _task_kinematics(arm, task, q, qd)
        return tip - X, _off(jac @ qd - Xd, along), jac

    position, velocity, jac = residuals(theta, theta_dot)
    position_error, velocity_error = (
        float(np.linalg.norm(position)),
        float(np.linalg.norm(velocity)),
    )
    if position_error <= _ON_PATH and velocity_error <= _ON_PATH:
        return np.concatenate([theta, theta_dot, phi, phi_dot]), Projection()
    if initial.consistency == "strict":
        raise ConfigError(
            [
                f"initial: the start is off the task (tip {position_error:.3g} m from X(0), "
                f"velocity {velocity_error:.3g} m/s from X'(0)) and initial.consistency is "
                "strict; fix initial.theta / initial.theta_dot or use consistency: project"
            ]
        )
    projected = theta.copy()
    # Newton on the dependent joints: the closest solution branch to the given angles
    for _ in range(50):
        position, _, jac = residuals(projected, theta_dot)
        if np.linalg.norm(position) <= 1e-14:
            break
        step = np.linalg.lstsq(jac[:, dependent], -position, rcond=None)[0]
        projected[dependent] += step
        if np.linalg.norm(step) <= 1e-15:
            break
    position, _, jac = residuals(projected, theta_dot)
    if np.linalg.norm(position) > _ON_PATH:
        raise ConfigError(
            [
                "initial.theta: no configuration of the dependent joints puts the tip on X(0) "
                f"near the given angles (still {np.linalg.norm(position):.3g} m off)"
            ]
        )
    projected_dot = theta_dot.copy()
    # velocities: J_d thetad_d = X'(0) - (the rest of J qd), up to a free speed along the path
    q, qd = np.concatenate([projected, phi]), np.concatenate([projected_dot, phi_dot])
    _, jac = _task_kinematics(arm, task, q, qd)
    velocity = jac @ qd - Xd
    columns = np.hstack([jac[:, dependent], -along])
    step = np.linalg.lstsq(columns, -velocity, rcond=None)[0]
    projected_dot[dependent] += step[: len(dependent)]
    changes_theta = {
        j + 1: (float(theta[j]), float(projected[j])) for j in dependent if projected[j] != theta[j]
    }
    changes_dot = {
        j + 1: (float(theta_dot[j]), float(projected_dot[j]))
        for j in dependent
        if abs(projected_dot[j] - theta_dot[j]) > 1e-15
    }
    projection = Projection(changes_theta, changes_dot, position_error, velocity_error)
    return np.concatenate([projected, projected_dot, phi, phi_dot]), projection


# points of [0, tf] (or of [0, 1] for a path in s) on which a path is checked against the reach
# of the arm
_REACH_SAMPLES = 2001


def path_samples(task, count: int) -> tuple[np.ndarray, np.ndarray]:
    """``(parameter, X)``: ``count`` points of the path, uniform in its parameter (t over
    ``[0, t_final]``, or s over ``[0, 1]``), and the tip positions there, shape (dim, count)."""
    if task.path_parameter == "s":
        s = np.linspace(0.0, 1.0, count)
        return s, task.path_jets(s, order=0)[0]
    t = np.linspace(0.0, task.t_final, count)
    return t, task.tip_jets(t)[0]


def describe_point(task, value: float, digits: int = 4) -> str:
    """``t = 1.5 s`` or, for a path in s, ``s = 0.25``: where on the path a message means."""
    if task.path_parameter == "s":
        return f"s = {value:.{digits}g}"
    return f"t = {value:.{digits}g} s"


def check_reachable(task, lengths) -> None:
    """Refuse a tip path that leaves the workspace of the rigid arm, naming the first time (or
    the first s, for a path in s).

    With one constrained coordinate the path must stay within ``|X| <= sum(L)``; with both,
    within the annulus ``max(0, 2 max(L) - sum(L)) <= |X| <= sum(L)``. At the boundary itself the
    dependent joints would have to move infinitely fast, so the boundary counts as outside.
    """
    reach = float(sum(lengths))
    # one coordinate: the free one makes up any shortfall, so only the outer bound applies
    inner = max(0.0, 2.0 * max(lengths) - reach) if task.dimension == 2 else 0.0
    t, X = path_samples(task, _REACH_SAMPLES)
    distance = np.linalg.norm(X, axis=0)
    outside = (distance >= reach * (1.0 - 1e-9)) | (
        distance <= inner * (1.0 + 1e-9) if inner > 0 else np.zeros(t.shape, bool)
    )
    if np.any(outside):
        k = int(np.argmax(outside))
        what = "|X|" if task.dimension == 1 else "the distance from the base"
        raise ConfigError(
            [
                f"task.tip: the path leaves the workspace at {describe_point(task, t[k])} "
                f"({what} = {distance[k]:.4g} m; "
                f"the arm reaches from {inner:.4g} m to {reach:.4g} m)"
            ]
        )


#: A mesh needs this many nodes per period of the slowest elastic mode, at the least.
NODES_PER_PERIOD = 10


def check_resolvable(task, arm, max_nodes: int) -> None:
    """Refuse a final time so long that no mesh of ``max_nodes`` nodes can follow the motion.

    Even the slowest elastic mode (the first of the most flexible link) must get
    :data:`NODES_PER_PERIOD` nodes per period: a ``t_final`` in the wrong units (milliseconds
    for seconds) fails here at once instead of after minutes of integrating a first guess. A
    free final time is checked at the longest it may take, the upper end of its range.
    """
    frequencies = [
        float(props.natural_frequencies[0]) for props in arm.properties if props.flexible
    ]
    if not frequencies:
        return
    slowest = min(frequencies)
    longest = task.t_final_range[1] if task.t_final_free else task.t_final
    field = "task.t_final_range[1]" if task.t_final_free else "task.t_final"
    periods = longest * slowest / (2.0 * np.pi)
    if periods * NODES_PER_PERIOD > max_nodes:
        raise ConfigError(
            [
                f"{field} = {longest:g} s spans {periods:.3g} periods of the slowest "
                f"elastic mode ({slowest:.4g} rad/s); a mesh of solver.max_nodes = "
                f"{max_nodes} nodes resolves at most {max_nodes // NODES_PER_PERIOD}: "
                "is the final time in seconds?"
            ]
        )
