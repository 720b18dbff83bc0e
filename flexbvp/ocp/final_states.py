"""The states fixed at t_final (``final:``) against what the task already fixes there.

The reduced dynamics keep the tip on the path: any solution has ``X_e(q(tf)) = X(tf)`` and
``J(q(tf)) qd(tf) = X'(tf)`` (eqs. 4 and 9). A request that fixes every coordinate the tip
depends on therefore either repeats these ``s`` equations (the dependent joint's rate once the
others are fixed, say) or contradicts them. A repeated condition makes the boundary conditions
singular (two equal rows), so it is dropped with a note; a contradiction is refused naming the
field (docs/problem-file.md, ``final``).

Positions and rates are resolved separately, positions first: the task's ``s`` position
equations leave the free coordinates to the solve when the Jacobian columns of the coordinates
not fixed have rank ``s``. Where they have less, the fixed ones must satisfy what remains: the
free coordinates are fitted to the path by Gauss-Newton and the leftover is the contradiction.
Rates the same way, linearly, at the final configuration when the positions decide it.

On a tip path in s (``flexbvp.ocp.timing``) the path's end is ``X(1)``: ``s(tf) = 1`` is always
fixed, and ``s_dot(tf)`` when ``task.s_dot`` gives it, the tip's final velocity then being
``X'(1) s_dot(tf)``. A free ``s_dot(tf)`` is one more rate the task's rate equations can take up
(its column ``-X'(1)`` joins the Jacobian's), so fixing every joint rate then drops nothing:
``s_dot(tf)`` follows from them. Rest to rest (``s_dot(tf) = 0``, every rate fixed at zero) drops
the dependent joint's rate, as on a path in t.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..exceptions import ConfigError
from .task import tip_at

_TIP_ROWS = {"x": 0, "y": 1}
# A request within this of the path (m, m/s) is consistent with it: far below any tolerance
# asked of the solver, far above the rounding of the kinematics.
_CONSISTENT = 1e-9
# a Jacobian column below this (relative to the largest) does not move the tip
_RANK_TOLERANCE = 1e-9


@dataclass(frozen=True)
class FinalStates:
    """The fixed components ``{index in x: value}`` the solve enforces, and what was dropped."""

    fixed: dict = field(default_factory=dict)
    dropped: tuple[str, ...] = ()

    def notes(self) -> list[str]:
        if not self.dropped:
            return []
        return [
            f"final: {', '.join(self.dropped)} dropped as fixed by the task already (the tip "
            "stays on X(t) with velocity X'(t), so with the other final values given it "
            "cannot differ; enforcing it twice would make the boundary conditions singular)"
        ]


def _names(n: int, r: int) -> list[str]:
    """The problem file's name of each component of ``q`` (0-based as in messages)."""
    return [f"theta[{i}]" for i in range(n)] + [f"phi[{j}]" for j in range(r)]


def _rank(matrix: np.ndarray) -> int:
    if matrix.size == 0:
        return 0
    values = np.linalg.svd(matrix, compute_uv=False)
    scale = max(float(values[0]), 1e-300)
    return int(np.sum(values > _RANK_TOLERANCE * scale))


def _redundant(jacobian, fixed_cols, order) -> list[int]:
    """The fixed columns (taken in ``order``) to release until the rest have rank s."""
    s = jacobian.shape[0]
    free = [k for k in range(jacobian.shape[1]) if k not in fixed_cols]
    released = []
    for k in order:
        if _rank(jacobian[:, free]) >= s:
            break
        if _rank(jacobian[:, free + [k]]) > _rank(jacobian[:, free]):
            free.append(k)
            released.append(k)
    return released


def resolve_final_states(arm, task, final, redundant) -> FinalStates:
    """The components of ``final`` to enforce (see the module).

    Parameters
    ----------
    arm : flexbvp.model.arm.Arm
    task : flexbvp.config.Task
    final : flexbvp.config.Final
    redundant : sequence of int
        0-based redundant joints; a dropped component is a dependent joint's where possible.

    Raises
    ------
    ConfigError
        A final value the task contradicts, or rates that cannot be checked because the final
        configuration is left to the solve.
    """
    n, r = arm.num_joints, arm.num_elastic
    nq = n + r
    names = _names(n, r)
    rows = [_TIP_ROWS[c] for c in task.coordinates]
    label = task.tip_point
    # along: the direction of a free path speed at the end (a path in s), else no column
    X, Xd, along = tip_at(task, "end")
    path_end: dict[int, float] = {}
    if task.path_parameter == "s":
        path_end[2 * nq] = 1.0  # s(tf) = 1; s, s_dot sit after the arm's state (ocp.timing)
        if task.s_dot[1] is not None:
            path_end[2 * nq + 1] = float(task.s_dot[1])
    position = {}
    for block, offset in (("theta", 0), ("phi", n)):
        values = getattr(final, block)
        if values is not None:
            position.update({offset + k: float(v) for k, v in enumerate(values)})
    rate = {}
    for block, offset in (("theta_dot", 0), ("phi_dot", n)):
        values = getattr(final, block)
        if values is not None:
            rate.update({offset + k: float(v) for k, v in enumerate(values)})
    # dependent joints first, then the elastic coordinates, then the redundant joints
    dependent = [j for j in range(n) if j not in redundant]
    order = dependent + list(range(n, nq)) + [j for j in range(n) if j in redundant]

    def kinematics(q):
        kin = arm.kinematics(q, np.zeros(nq))
        return kin[f"tip_{label}"][rows], kin[f"jacobian_{label}"][rows]

    # a configuration to judge ranks at: the fixed positions, the rest at a generic value
    generic = np.full(nq, 0.3)
    generic[n:] = 0.0
    for k, v in position.items():
        generic[k] = v
    _, jac = kinematics(generic)

    dropped_q = _redundant(jac, set(position), [k for k in order if k in position])
    # the fixed positions decide the tip (in some direction) when the free coordinates cannot
    # move it there: e.g. every coordinate fixed, where the rank test above releases nothing
    # at a singular configuration such as a stretched arm
    free_q = [k for k in range(nq) if k not in position]
    determined = bool(position) and _rank(jac[:, free_q]) < jac.shape[0]
    final_q = None
    if dropped_q or determined:
        # the requested values with the coordinates left free fitted to the path's end
        final_q = _fit_free(kinematics, generic, set(position), X)
        miss = float(np.linalg.norm(kinematics(final_q)[0] - X))
        if miss > _CONSISTENT:
            raise ConfigError(
                [
                    f"final: theta / phi put the {label} tip {miss:.3g} m from the path's end "
                    f"X(tf) = {_vector(X)} m ({_list(names, dropped_q or sorted(position))} "
                    "would have to differ); leave final.theta out or give angles on the path"
                ]
            )
        _, jac = kinematics(final_q)
    # a free s_dot(tf) is one more rate in J qd - X'(1) s_dot = 0: its column joins J's
    jac = np.hstack([jac, -along])
    dropped_v = _redundant(jac, set(rate), [k for k in order if k in rate])
    if dropped_v:
        values = np.array([rate.get(k, 0.0) for k in range(nq)])
        moving = [k for k in rate if np.any(jac[:, k])]
        if final_q is None and any(values[k] != 0.0 for k in moving):
            raise ConfigError(
                [
                    "final: theta_dot / phi_dot fix every rate the tip velocity depends on, "
                    "to values that can be checked against X'(tf) only at a known final "
                    "configuration; fix final.theta too, or leave final.theta_dot out"
                ]
            )
        # the rates left free fitted to X'(tf): what they cannot make up is the contradiction
        cols = sorted(rate)
        free_cols = [k for k in range(jac.shape[1]) if k not in rate]
        residual = Xd - jac[:, cols] @ values[cols]
        if free_cols:
            residual = residual - jac[:, free_cols] @ np.linalg.lstsq(
                jac[:, free_cols], residual, rcond=None
            )[0]
        miss = float(np.linalg.norm(residual))
        if miss > _CONSISTENT:
            raise ConfigError(
                [
                    f"final: theta_dot / phi_dot give the {label} tip a velocity {miss:.3g} m/s "
                    f"off the path's X'(tf) = {_vector(Xd)} m/s "
                    f"({_list(names, dropped_v, True)} would have to differ); leave "
                    "final.theta_dot out or give rates consistent with the path"
                ]
            )
    fixed = {}
    for k, v in position.items():
        if k not in dropped_q:
            fixed[_x_index(k, n, r, rate=False)] = v
    for k, v in rate.items():
        if k not in dropped_v:
            fixed[_x_index(k, n, r, rate=True)] = v
    fixed.update(path_end)
    dropped = tuple(f"final.{names[k]}" for k in dropped_q) + tuple(
        f"final.{_rate_name(names[k])}" for k in dropped_v
    )
    return FinalStates(dict(sorted(fixed.items())), dropped)


def _fit_free(kinematics, generic, fixed, X):
    """``generic`` with its coordinates not in ``fixed`` fitted to ``X`` by Gauss-Newton."""
    q = generic.copy()
    free = [k for k in range(q.size) if k not in fixed]
    if not free:
        return q
    for _ in range(50):
        tip, jac = kinematics(q)
        step = np.linalg.lstsq(jac[:, free], X - tip, rcond=None)[0]
        q[free] += step
        if np.linalg.norm(step) <= 1e-14:
            break
    return q


def _x_index(k: int, n: int, r: int, *, rate: bool) -> int:
    """Index in ``x = [theta, theta_dot, Phi, Phi_dot]`` of coordinate ``k`` of ``q`` (or of
    its rate)."""
    if k < n:
        return k + (n if rate else 0)
    return 2 * n + (k - n) + (r if rate else 0)


def _rate_name(name: str) -> str:
    block, index = name.split("[")
    return f"{block}_dot[{index}"


def _list(names, indices, rate: bool = False) -> str:
    return " and ".join(f"final.{_rate_name(names[k]) if rate else names[k]}" for k in indices)


def _vector(values) -> str:
    return "(" + ", ".join(f"{v:.6g}" for v in values) + ")"
