"""The limits against what is known before a solve: the start, the final state asked for, and
the tip path (docs/problem-file.md, "limits").

A limit that the start already breaks, that the final state asked for breaks, or that the task
makes impossible at some time cannot be met by any plan, so :func:`check_limits` refuses it
before anything is solved, with one line per problem naming the limit, the item, the value and
the time. Torque and acceleration limits are not checked here: both depend on the control u,
which only the solve chooses.

The path check asks, at times sampled densely over ``[0, tf]``, whether some configuration
inside the joint-angle box puts the rigid tip (all deflections zero, whichever
``task.tip_point``; as the workspace check of :mod:`flexbvp.ocp.task`) on ``X(t)``. That is a
bounded least-squares problem in the joint angles, solved for every time at once by a projected
Levenberg-Marquardt iteration from several starts in the box; a time it leaves unsolved is
tried again by SciPy's bounded least squares from more starts before it counts as failed. It does
not ask whether the box holds one *continuous* motion through all the times (a path may need a
jump between branches of the inverse kinematics): that is left to the solve.
"""

from __future__ import annotations

import numpy as np

from ..config.limits import count_problems
from ..exceptions import ConfigError
from ..ocp.task import describe_point, path_samples

__all__ = [
    "check_limits",
    "closest_rigid_configurations",
    "final_problems",
    "path_problems",
    "rigid_tip",
    "start_problems",
]

# times of [0, tf] at which the path is checked (as the workspace check samples it)
_PATH_SAMPLES = 2001
# a tip this far from X(t), relative to the reach of the arm, counts as on the path
_ON_PATH = 1e-6
# a value beyond its bound by less than this, relative to (1 + |bound|), is rounding
_ROUNDING = 1e-12
# random starts in the box for the times the first starts leave unsolved
_RANDOM_STARTS = 30
_ITERATIONS = 200
_UNITS = {"joint_angle": "rad", "joint_velocity": "rad/s", "tip_deflection": "m"}


def check_limits(problem, arm, x0: np.ndarray, projected: bool = False) -> None:
    """Refuse limits the start, the asked final state or the tip path break.

    Parameters
    ----------
    problem : flexbvp.config.Problem
    arm : flexbvp.model.arm.Arm
    x0 : ndarray, shape (2(n + r),)
        The consistent start (after projection onto the path), ``[theta, theta_dot, Phi,
        Phi_dot]``.
    projected : bool
        Whether ``x0`` is the given start projected onto the path (the messages say so).

    Raises
    ------
    ConfigError
        One line per problem, each beginning with the limit's path (``limits.joint_angle[1]``).
    """
    limits = problem.limits
    if not limits.any:
        return
    # a Limits built in code has not been through the reader's count check
    counts = count_problems(limits, problem.robot, problem.task)
    if counts:
        raise ConfigError(counts)
    lines = start_problems(limits, arm, x0, projected) + final_problems(limits, arm, problem)
    lengths = [link.length for link in problem.robot.links]
    lines += path_problems(limits, problem.task, lengths, x0[: arm.num_joints])
    if lines:
        raise ConfigError(lines)


def _outside(value: float, lo: float, hi: float) -> bool:
    return value < lo - _ROUNDING * (1 + abs(lo)) or value > hi + _ROUNDING * (1 + abs(hi))


def _range_text(lo: float, hi: float, unit: str) -> str:
    left = "(-inf" if np.isinf(lo) else f"[{lo:.6g}"
    right = "inf)" if np.isinf(hi) else f"{hi:.6g}]"
    return f"{left}, {right} {unit}"


def _state_values(limits, arm, theta, theta_dot, phi):
    """``(kind, index, what, value, lo, hi)`` of every bounded item, for the parts of a state
    given (None for a part not given)."""
    values = []
    for kind, vector, symbol in (("joint_angle", theta, "theta"),
                                 ("joint_velocity", theta_dot, "theta_dot")):  # fmt: skip
        if vector is None:
            continue
        for index, lo, hi in limits.intervals(kind):
            values.append((kind, index, f"{symbol}_{index + 1}", float(vector[index]), lo, hi))
    if phi is not None and limits.intervals("tip_deflection"):
        deflections = arm.tip_deflection_rows() @ np.asarray(phi, dtype=float)
        for index, lo, hi in limits.intervals("tip_deflection"):
            link = arm.flexible_links[index] + 1
            what = f"the tip deflection of link {link}"
            values.append(("tip_deflection", index, what, float(deflections[index]), lo, hi))
    return values


def start_problems(limits, arm, x0: np.ndarray, projected: bool = False) -> list[str]:
    """Lines for the start's joint angles, rates and tip deflections outside their limits."""
    n, r = arm.num_joints, arm.num_elastic
    theta, theta_dot, phi = x0[:n], x0[n : 2 * n], x0[2 * n : 2 * n + r]
    start = "the start projected onto the path" if projected else "the start"
    lines = []
    for kind, index, what, value, lo, hi in _state_values(limits, arm, theta, theta_dot, phi):
        if _outside(value, lo, hi):
            unit = _UNITS[kind]
            lines.append(
                f"limits.{kind}[{index}]: {start} has {what} = {value:.6g} {unit} at t = 0 s, "
                f"outside {_range_text(lo, hi, unit)}"
            )
    return lines


def final_problems(limits, arm, problem) -> list[str]:
    """Lines for the final state asked for (``final:``) outside a limit."""
    final, tf = problem.final, problem.task.t_final
    given = {"joint_angle": "final.theta", "joint_velocity": "final.theta_dot",
             "tip_deflection": "final.phi"}  # fmt: skip
    lines = []
    for kind, index, what, value, lo, hi in _state_values(
        limits, arm, final.theta, final.theta_dot, final.phi
    ):
        if _outside(value, lo, hi):
            unit = _UNITS[kind]
            lines.append(
                f"limits.{kind}[{index}]: {given[kind]} asks for {what} = {value:.6g} {unit} at "
                f"t_final = {tf:g} s, outside {_range_text(lo, hi, unit)}"
            )
    return lines


# ---------------------------------------------------------------- the path inside the joint box


def rigid_tip(theta: np.ndarray, lengths: np.ndarray, rows: list[int]):
    """The rigid tip ``h(theta) = sum_i L_i [cos, sin](theta_1 + ... + theta_i)`` in the
    constrained coordinates, and its Jacobian: shapes (..., s) and (..., s, n)."""
    absolute = np.cumsum(theta, axis=-1)
    link_ends = lengths * np.stack([np.cos(absolute), np.sin(absolute)], axis=-2)  # (..., 2, n)
    tip = link_ends.sum(axis=-1)
    # joint j turns every link from j outwards: d tip / d theta_j = sum_{i >= j} L_i [-sin, cos]
    turned = np.stack([-link_ends[..., 1, :], link_ends[..., 0, :]], axis=-2)
    jacobian = np.flip(np.cumsum(np.flip(turned, axis=-1), axis=-1), axis=-1)
    return tip[..., rows], jacobian[..., rows, :]


def _projected_levenberg_marquardt(target, start, lo, hi, lengths, rows):
    """For each row of ``target`` (shape (m, s)) the joint angles in ``[lo, hi]`` whose rigid tip
    is closest to it, from ``start`` (m, n): a Levenberg-Marquardt step on the joints that are
    not held at a bound by the gradient, projected onto the box, taken only when it lowers the
    miss. A row stops once on the path or once its miss no longer falls (a minimum of the miss
    off the path). Returns the angles and the miss (m,)."""
    theta = np.clip(start, lo, hi)
    tip, jacobian = rigid_tip(theta, lengths, rows)
    residual = tip - target
    cost = np.sum(residual**2, axis=-1)
    scale = float(np.sum(lengths)) ** 2
    damping = np.full(len(theta), 1e-6 * scale)
    eye = np.eye(len(rows))
    tolerance = (_ON_PATH * float(np.sum(lengths))) ** 2
    active = np.flatnonzero(cost > tolerance)
    for _ in range(_ITERATIONS):
        if active.size == 0:
            break
        th, jac, res, mu = theta[active], jacobian[active], residual[active], damping[active]
        gradient = np.einsum("msn,ms->mn", jac, res)
        held = ((th <= lo) & (gradient > 0)) | ((th >= hi) & (gradient < 0))
        free_jacobian = jac * ~held[:, None, :]
        normal = np.einsum("msn,mtn->mst", free_jacobian, free_jacobian) + mu[:, None, None] * eye
        multiplier = np.linalg.solve(normal, -res[..., None])[..., 0]
        trial = np.clip(th + np.einsum("msn,ms->mn", free_jacobian, multiplier), lo, hi)
        trial_tip, trial_jacobian = rigid_tip(trial, lengths, rows)
        trial_residual = trial_tip - target[active]
        trial_cost = np.sum(trial_residual**2, axis=-1)
        better = trial_cost < cost[active]
        fell = cost[active] - trial_cost
        taken = active[better]
        theta[taken], jacobian[taken] = trial[better], trial_jacobian[better]
        residual[taken], cost[taken] = trial_residual[better], trial_cost[better]
        damping[active] = np.clip(np.where(better, mu / 3, mu * 4), 1e-12 * scale, None)
        stalled = (better & (fell <= 1e-9 * cost[active])) | (damping[active] > 1e10 * scale)
        active = active[(cost[active] > tolerance) & ~stalled]
    return theta, np.sqrt(cost)


def _start_window(lo: np.ndarray, hi: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A finite box holding every configuration of the joint box up to whole turns: the box
    itself where it is narrower than a turn, else one turn from its finite side (or around 0)."""
    low = np.where(np.isfinite(lo), lo, np.where(np.isfinite(hi), hi - 2 * np.pi, -np.pi))
    high = np.where(np.isfinite(hi), hi, low + 2 * np.pi)
    high = np.minimum(high, low + 2 * np.pi)
    return low, high


# the unsolved targets searched from every start together, in their order (so that a path that
# fails pays for the targets up to its first failure only)
_CHUNK = 64


def closest_rigid_configurations(targets, lo, hi, lengths, rows, first=None):
    """Per target point (rows of ``targets``, shape (m, s)), the joint angles inside the box
    ``[lo, hi]`` whose rigid tip comes closest to it, and how far it stays (m,), up to the first
    target that stays off: the targets after it are left at an infinite miss.

    Parameters
    ----------
    targets : ndarray, shape (m, s)
        Points in the constrained coordinates (``rows`` of x, y: 0 for x, 1 for y).
    lo, hi : ndarray, shape (n,)
        The joint-angle box (infinite where a side is unbounded).
    lengths : ndarray, shape (n,)
    rows : list of int
    first : ndarray, shape (n,), optional
        A configuration to start every target from before the others (e.g. the start's).

    Every target is searched from ``first`` and the box's centre, one still off the path from
    the configuration found for the nearest target on it (the targets are times along a path),
    then from :data:`_RANDOM_STARTS` seeded random points of the box, and last by
    ``scipy.optimize.least_squares`` (bounded, trust-region reflective) from the configurations
    found for the nearest targets and from its own best so far. "Off" is a miss above
    :data:`_ON_PATH` times the reach.
    """
    targets = np.atleast_2d(np.asarray(targets, dtype=float))
    lo, hi = np.asarray(lo, dtype=float), np.asarray(hi, dtype=float)
    lengths = np.asarray(lengths, dtype=float)
    m, n = len(targets), len(lengths)
    tolerance = _ON_PATH * float(np.sum(lengths))
    low, high = _start_window(lo, hi)
    random = np.random.default_rng(0).uniform(low, high, size=(_RANDOM_STARTS, n))
    centre = 0.5 * (low + high)

    best = np.zeros((m, n))
    miss = np.full(m, np.inf)

    def search(index, starts):
        """Targets ``index`` from each of ``starts``, all in one batch; keep the closest."""
        open_ = index[miss[index] > tolerance]
        if open_.size == 0:
            return
        starts = np.asarray(starts, dtype=float)
        repeated = np.repeat(open_, len(starts))
        theta, distance = _projected_levenberg_marquardt(
            targets[repeated], np.tile(starts, (open_.size, 1)), lo, hi, lengths, rows
        )
        distance = distance.reshape(open_.size, len(starts))
        pick = np.argmin(distance, axis=1)
        closest = distance[np.arange(open_.size), pick]
        improved = closest < miss[open_]
        chosen = theta.reshape(open_.size, len(starts), n)[np.arange(open_.size), pick]
        best[open_[improved]], miss[open_[improved]] = chosen[improved], closest[improved]

    search(np.arange(m), ([first] if first is not None else []) + [centre])
    # targets along a path: the configuration found for the nearest target on it is a close start
    for _ in range(4):
        open_, solved = np.flatnonzero(miss > tolerance), np.flatnonzero(miss <= tolerance)
        if open_.size == 0 or solved.size == 0:
            break
        nearest = solved[np.abs(open_[:, None] - solved[None, :]).argmin(axis=1)]
        theta, distance = _projected_levenberg_marquardt(
            targets[open_], best[nearest], lo, hi, lengths, rows
        )
        improved = distance < miss[open_]
        if not np.any(distance[improved] <= tolerance):
            break
        best[open_[improved]], miss[open_[improved]] = theta[improved], distance[improved]
    still_open = np.flatnonzero(miss > tolerance)
    for chunk in np.array_split(still_open, max(1, -(-still_open.size // _CHUNK))):
        search(chunk, random)
        for k in chunk[miss[chunk] > tolerance]:
            _refine(k, targets, best, miss, lo, hi, lengths, rows, tolerance, random[:3])
            if miss[k] > tolerance:
                miss[k + 1 :] = np.inf  # the first target off the path: the rest are not needed
                return best, miss
    return best, miss


def _refine(k, targets, best, miss, lo, hi, lengths, rows, tolerance, extra) -> None:
    """Target ``k`` once more by SciPy's bounded least squares, from the configurations of the
    nearest targets on the path, its own best so far and ``extra``."""
    from scipy.optimize import least_squares  # not at import: scipy.optimize loads slowly

    solved = np.flatnonzero(miss <= tolerance)
    near = solved[np.argsort(np.abs(solved - k))[:4]]
    for start in [*best[near], best[k], *extra]:
        fit = least_squares(
            lambda theta: rigid_tip(theta, lengths, rows)[0] - targets[k],
            np.clip(start, lo, hi),
            jac=lambda theta: rigid_tip(theta, lengths, rows)[1],
            bounds=(lo, hi),
            method="trf",
            xtol=1e-12,
            ftol=1e-12,
            gtol=1e-12,
            max_nfev=100,  # enough to reach the path; a miss that stays is not refined further
        )
        distance = float(np.linalg.norm(fit.fun))
        if distance < miss[k]:
            best[k], miss[k] = fit.x, distance
        if miss[k] <= tolerance:
            return


def path_problems(limits, task, lengths, start=None) -> list[str]:
    """A line if, at some time of ``[0, tf]``, no configuration inside the joint ranges puts the
    rigid tip on the path (the first such time); ``start``, the start's joint angles, is the
    first configuration tried at every time."""
    bounded = limits.intervals("joint_angle")
    if not bounded:
        return []
    n = len(lengths)
    lo = np.array([limits.interval("joint_angle", i)[0] for i in range(n)])
    hi = np.array([limits.interval("joint_angle", i)[1] for i in range(n)])
    lengths = np.asarray(lengths, dtype=float)
    rows = [{"x": 0, "y": 1}[c] for c in task.coordinates]
    t, X = path_samples(task, _PATH_SAMPLES)  # over s in [0, 1] for a path in s
    best, miss = closest_rigid_configurations(X.T, lo, hi, lengths, rows, start)
    tolerance = _ON_PATH * float(np.sum(lengths))
    missed = np.flatnonzero(miss > tolerance)
    if missed.size == 0:
        return []
    k = int(missed[0])
    where = ", ".join(f"{c} = {X[i, k]:.6g} m" for i, c in enumerate(task.coordinates))
    at_bound = [
        f"theta_{j + 1} at its bound {best[k, j]:.6g} rad (limits.joint_angle[{j}])"
        for j in range(n)
        if np.isclose(best[k, j], lo[j], rtol=0, atol=1e-9)
        or np.isclose(best[k, j], hi[j], rtol=0, atol=1e-9)
    ]
    closest = f"the closest, with {' and '.join(at_bound)}," if at_bound else "the closest"
    return [
        f"limits.joint_angle: no configuration of the rigid arm inside the joint ranges puts "
        f"the tip on the path at {describe_point(task, t[k], 6)} ({where}); {closest} is "
        f"{miss[k]:.3g} m off"
    ]
