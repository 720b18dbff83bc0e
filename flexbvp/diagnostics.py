"""What a user must know about a result, computed once by the solve (docs/outputs.md).

:func:`diagnose` looks at a finished trajectory and returns its :class:`Diagnostics`: the
warnings (what asks the user to act), the notes (what is worth knowing and asks for nothing),
Jacobi's second-order check, the stiffened model's deflection along the same joint motion, the
residual vibration after ``tf`` and the tracking check. The solve calls it once
(the constructor of :class:`flexbvp.solution.Solution`) and the result only reads what it returned.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from .exceptions import FlexbvpError
from .model.free_vibration import FreeVibration, braked_vibration
from .solvers.conjugate_points import JacobiCheck, jacobi_check

# Thresholds of the warnings and notes (docs/outputs.md, "warnings")
_DEFLECTION_FRACTION = 0.05  # tip deflection above 5 % of the link length
_RATE_FRACTION = 0.5  # link angular rate above half the first natural frequency
# The control term's share of the cost above which a note says so. At the paper's own R the
# share is 10 % to 40 % on most problems: a property of the objective, not a fault, so a note.
_CONTROL_SHARE = 0.10
# The stiffened model's deflection is worth planning with only when it is materially larger than
# the plan's: by more than 10 %. Smaller or within that, the plan's linear model is on the safe
# side or as close as its other approximations (few modes, small deflections) allow.
_STIFFENING_MARGIN = 1.10
# The distance to a singular configuration (singular_distance: 0 singular, 1 far) below which the
# result says so: 0.05 is the paper's arm with its second link 3 degrees from the x axis.
_SINGULAR_DISTANCE = 0.05
# The tracking bound is TRACKING_TOLERANCES tolerances of the reach (docs/outputs.md), and not
# below round-off of it.
_TRACKING_TOLERANCES = 1.0
_ROUND_OFF = 1e3 * np.finfo(float).eps
#: ``status`` of a result of a problem with limits whose smoothing did not reach its end (the
#: limits not moved to the asked values, or the barriers' weight not driven to its target):
#: not a solution of the limited problem, whatever the solver said of the last solve
#: (flexbvp.search.limited). The methods' own codes are 0 to 6, the tracking check's 10.
STATUS_LIMITS = 11


@dataclass(frozen=True)
class Tracking:
    """How far the tip is from the path, against the bound a converged solve keeps.

    The reduced dynamics put the task only in the acceleration, ``J qdd + Jdot qd = X''`` (eq.
    9): a solution that satisfies its equations to the tolerance ``tol`` has its joint angles
    right to about ``tol`` (rad, the solver's scaled residual), and a joint angle error moves
    the tip by at most the arm's reach times it. The bound is therefore ``tol * reach``; the
    shipped examples stay far below it (``benchmarks/results/tracking.md``). A path with a jump
    or a kink in ``X`` or ``X'`` is invisible in ``X''`` and leaves the tip off by the jump.
    """

    max_error: float  # m, on the result's uniform samples
    time: float  # s, where the largest error is
    bound: float  # m
    #: why the tip is off the path, in words (:func:`off_path_cause`); empty when it is not
    cause: str = ""

    @property
    def off_path(self) -> bool:
        return not (self.max_error <= self.bound)  # NaN is off the path too

    def describe(self) -> str:
        why = f"; {self.cause}" if self.cause else ""
        return (
            f"the tip is off the path: tracking error up to {self.max_error:.3g} m "
            f"(at t = {self.time:.4g} s), above the bound {self.bound:.3g} m (the solver's "
            f"tolerance times the arm's reach): the motion does not do the task{why}"
        )

    def to_dict(self) -> dict:
        return {
            "max_error": self.max_error,
            "time": self.time,
            "bound": self.bound,
            "off_path": self.off_path,
        }


@dataclass(frozen=True)
class Diagnostics:
    """What :func:`diagnose` found (every field read-only)."""

    warnings: tuple[str, ...]
    notes: tuple[str, ...]
    second_order: JacobiCheck
    stiffening_estimate: dict | None
    residual: FreeVibration | None
    tracking: Tracking


def tracking_bound(tol: float, reach: float) -> float:
    """The largest tracking error (m) a result solved to ``tol`` may have (:class:`Tracking`)."""
    return _TRACKING_TOLERANCES * max(float(tol), _ROUND_OFF) * float(reach)


def diagnose(
    solution, *, notes=(), second_order: JacobiCheck | None = None, stiffening: bool = True
) -> Diagnostics:
    """The diagnostics of ``solution`` (a :class:`flexbvp.solution.Solution`), computed once.

    Parameters
    ----------
    notes : sequence of str
        What the search has to say about the result: listed first among the warnings.
    second_order : JacobiCheck, optional
        Jacobi's check already made on this trajectory (not made again).
    stiffening : bool
        Whether to estimate the stiffened model's deflection when a link turns fast (a forward
        simulation of another model of the arm).
    """
    try:
        s = solution.samples
    except (FlexbvpError, ValueError) as error:  # a failed iterate the arm cannot follow
        return _not_evaluable(solution, notes, error)
    arm = solution.arm
    warnings, infos = list(notes), []
    if solution.projection is not None and solution.projection.changed:
        warnings.append(solution.projection.describe())
    warnings += _link_warnings(arm, s)
    estimate = _stiffening_estimate(solution, s) if stiffening else None
    if estimate is not None and "stiffened_max_tip_deflection" in estimate:
        listed = warnings if _stiffening_matters(estimate) else infos
        listed.append(_describe_stiffening(estimate))
    cost = solution.cost
    if cost["total"] > 0 and cost["control"] > _CONTROL_SHARE * cost["total"]:
        infos.append(
            f"the control term u^T R u is {100 * cost['control'] / cost['total']:.0f} % of the "
            "cost (above 10 %): the objective is traded against the control effort; a smaller R "
            "weights the objective more"
        )
    singular = _singular_warning(solution, s)
    if singular:
        warnings.append(singular)
    check = second_order if second_order is not None else _second_order(solution)
    if check.conjugate_point is not None or (solution.success and not check.checked):
        warnings.append(check.describe())
    tracking = _tracking(solution, s)
    if tracking.off_path:
        warnings.append(tracking.describe())
    if not solution.success:
        warnings.append(f"the solver did not converge: {solution.message}")
    return Diagnostics(
        warnings=tuple(warnings),
        notes=tuple(infos),
        second_order=check,
        stiffening_estimate=estimate,
        residual=_residual(solution),
        tracking=tracking,
    )


def _not_evaluable(solution, notes, error) -> Diagnostics:
    why = f"the trajectory cannot be evaluated: {error}"
    warnings = [*notes, why]
    if not solution.success:
        warnings.append(f"the solver did not converge: {solution.message}")
    return Diagnostics(
        warnings=tuple(warnings),
        notes=(),
        second_order=JacobiCheck.not_available(why),
        stiffening_estimate=None,
        residual=None,
        tracking=Tracking(float("nan"), float("nan"), float("nan")),
    )


def _link_warnings(arm, s) -> list[str]:
    found = []
    for index, (props, block) in enumerate(
        zip(arm.properties, arm.elastic_slices(), strict=True), start=1
    ):
        if not props.flexible:
            continue
        tip = np.max(np.abs(s["phi"][block].T @ props.tip_value))
        if tip > _DEFLECTION_FRACTION * props.length:
            found.append(
                f"link {index}: tip deflection reaches {tip:.3g} m, "
                f"{100 * tip / props.length:.1f} % of its length, above 5 %: beyond that the "
                "linear small-deflection model is not accurate"
            )
        first = props.natural_frequencies[0]
        rate = float(np.max(np.abs(s["link_rates"][index - 1])))
        threshold = _RATE_FRACTION * first
        # a stiffened link has no centrifugal softening to exploit
        if rate > threshold and not props.geometric_stiffening:
            found.append(
                f"link {index} turns at up to {rate:.3g} rad/s, above {threshold:.3g} rad/s "
                f"(half its first natural frequency, {first:.3g} rad/s): there the linear "
                "model's centrifugal softening is not physical and the planned motion may exploit "
                "it; check the result with a geometrically exact model (flexbvp verify)"
            )
    return found


def _fast_links(arm, s) -> list[int]:
    """The flexible links without stiffening that turn faster than half their first natural
    frequency (1-based)."""
    return [
        index
        for index, props in enumerate(arm.properties, start=1)
        if props.flexible
        and not props.geometric_stiffening
        and np.max(np.abs(s["link_rates"][index - 1]))
        > _RATE_FRACTION * props.natural_frequencies[0]
    ]


def _stiffening_estimate(solution, s) -> dict | None:
    """``None`` unless some link turns fast (:func:`_fast_links`); then the tip deflection of the
    stiffened model along the same joint motion, by a forward simulation of its elastic
    coordinates (:func:`flexbvp.model.prescribed.stiffened_tip_deflection`)."""
    fast = _fast_links(solution.arm, s)
    if not fast:
        return None
    from .model.prescribed import stiffened_tip_deflection

    planned = float(np.max(s["tip_deflection"]))
    estimate = {"links": fast, "planned_max_tip_deflection": planned}
    try:
        stiffened = stiffened_tip_deflection(
            solution.problem.robot, s["t"], s["theta"], s["phi"][:, 0], s["phi_dot"][:, 0]
        )
    except (RuntimeError, np.linalg.LinAlgError) as error:
        estimate["not_available"] = str(error)
        return estimate
    peak = float(np.max(stiffened))
    estimate["stiffened_max_tip_deflection"] = peak
    estimate["ratio"] = peak / planned if planned > 0 else None
    return estimate


def _stiffening_matters(estimate: dict) -> bool:
    ratio = estimate["ratio"]
    return ratio is None or ratio > _STIFFENING_MARGIN


def _describe_stiffening(estimate: dict) -> str:
    said = (
        "with geometric stiffening (docs/model.md) the same joint motion deflects the tip by up "
        f"to {estimate['stiffened_max_tip_deflection']:.3g} m"
    )
    ratio, planned = estimate["ratio"], estimate["planned_max_tip_deflection"]
    if ratio is None:
        return f"{said}, where the plan has none: plan with geometric_stiffening: true"
    said += f", {ratio:.3g} times the planned {planned:.3g} m"
    if ratio > _STIFFENING_MARGIN:
        return f"{said}: plan with geometric_stiffening: true, and check with flexbvp verify"
    return f"{said}: not materially more (within 10 %), so the plan's model serves here"


def _singular_warning(solution, s) -> str | None:
    """Say so when the motion comes close to a configuration where the dependent joints cannot
    follow the task: the reduced dynamics cannot pass it, and an optimum that presses against it
    may stand for a cheaper motion beyond it."""
    distance, time = singular_distance(solution, s)
    if not distance < _SINGULAR_DISTANCE:
        return None
    return (
        f"the motion comes close to a singular configuration (distance {distance:.2g} at "
        f"t = {time:.4g} s, on a scale where 1 is far and 0 is singular): a cheaper motion may "
        "exist toward or through it, which the reduced dynamics cannot reach; add joint limits "
        "to keep the arm away from it, or choose other redundant_joints"
    )


def singular_distance(solution, s=None) -> tuple[float, float]:
    """The smallest distance to a singular configuration along the motion, and its time.

    The distance is ``|det J_d| / prod_k reach_k``: ``J_d`` the block of the task Jacobian (the
    constrained coordinates of the tip point the task uses, by the dependent joints), ``reach_k``
    the length of the links from dependent joint ``k`` to the tip, the longest its column can
    be. By Hadamard's inequality it lies in ``[0, 1]``, 0 at a singular configuration: for the
    paper's arm (``x`` tracked by joint 2) it is ``|sin(theta_1 + theta_2)|``, for a two-link
    elbow tracking ``x, y`` it is ``l_1 |sin theta_2| / (l_1 + l_2)``. ``(1, 0)`` when no joint
    is dependent.
    """
    s = solution.samples if s is None else s
    layout, task, arm = solution.layout, solution.problem.task, solution.arm
    dependent = list(layout.dependent)
    if not dependent:
        return 1.0, 0.0
    lengths = np.array([props.length for props in arm.properties])
    reach = np.array([lengths[k:].sum() for k in dependent])
    q = np.vstack([s["theta"], s["phi"]])
    jacobian = arm.kinematics(q)[f"jacobian_{task.tip_point}"]
    rows = [{"x": 0, "y": 1}[c] for c in task.coordinates]
    block = np.moveaxis(jacobian[rows][:, dependent], -1, 0)  # (m, s, s)
    with np.errstate(invalid="ignore"):  # a failed iterate may hold NaN
        distance = np.abs(np.linalg.det(block)) / np.prod(reach)
    finite = np.isfinite(distance)
    if not np.any(finite):  # a failed iterate: nothing to say
        return float("nan"), float("nan")
    k = int(np.argmin(np.where(finite, distance, np.inf)))
    return float(distance[k]), float(s["t"][k])


def _second_order(solution) -> JacobiCheck:
    """Jacobi's condition along the trajectory (:mod:`flexbvp.solvers.conjugate_points`).

    States fixed at ``tf`` (``final:``) enter as perturbations that vanish there.
    """
    ocp, R_scale = solution.ocp, solution.R_scale

    def jacobian(t):
        y = solution.y(t)
        if not np.all(np.isfinite(y)):
            raise ValueError("the trajectory has non-finite values")
        return ocp.rhs_jacobian(t, y, R_scale)

    try:
        return jacobi_check(solution.mesh, jacobian, fixed=list(ocp.final))
    except (ValueError, FlexbvpError) as error:
        # a failed solve's iterate may leave the workspace or hold non-finite values
        return JacobiCheck.not_available(str(error))


def _tracking(solution, s) -> Tracking:
    error = s["tracking_error"]
    reach = sum(props.length for props in solution.arm.properties)
    bound = tracking_bound(solution.problem.solver.tol, reach)
    if not np.all(np.isfinite(error)):
        k = int(np.flatnonzero(~np.isfinite(error))[0])
        tracking = Tracking(float("nan"), float(s["t"][k]), bound)
    else:
        k = int(np.argmax(error))
        tracking = Tracking(float(error[k]), float(s["t"][k]), bound)
    if not tracking.off_path:
        return tracking
    return dataclasses.replace(tracking, cause=off_path_cause(solution))


def off_path_cause(solution) -> str:
    """Why the tip of ``solution`` can be off its path, in words.

    A path that is not twice continuously differentiable (a jump, a kink, a jump of ``X''``:
    :func:`flexbvp.config.tip_path.path_breaks`) cannot be followed, since the solver sees it
    through ``X''`` only. A smooth path is left by a result that is not a solution: the
    least-violating plan of a problem with limits (:data:`STATUS_LIMITS`), an iterate of a solve
    that did not converge; or, converged, by a drift of the solve's own.
    """
    from .config.tip_path import path_breaks

    breaks = [
        (coordinate, point)
        for coordinate, expression in solution.problem.task.tip
        for point in path_breaks(expression, solution.t_final)
    ]
    if breaks:
        coordinate, first = breaks[0]
        more = len(breaks) - 1
        also = f" (and {more} more such point{'s' * (more > 1)})" if more else ""
        return (
            f"the path is not twice continuously differentiable: {coordinate}(t) "
            f"{first.describe()}{also}, and a path the solver sees through its second "
            "derivative only cannot be followed there"
        )
    smooth = "the path is twice continuously differentiable"
    if solution.status == STATUS_LIMITS:
        return f"{smooth}: {_limited_plan(solution.smoothing or {})}, and it does not follow it"
    if not solution.success:
        return f"{smooth}: the solve did not converge, and its last iterate does not follow it"
    return (
        f"{smooth}: the error is the solve's own (the task enters the dynamics through X'' "
        "only, and the result drifted from it by more than solver.tol allows)"
    )


def _limited_plan(smoothing: dict) -> str:
    """What a limited search that ended short wrote (:mod:`flexbvp.search.limited`), in words."""
    kind = str((smoothing.get("plan") or {}).get("kind", ""))
    if kind.startswith("least-violating"):
        return "this is the least-violating plan, not a solution of the limited problem"
    if kind == "tightest-reached":
        return "this is the plan at the tightest limits reached, not a solution of the asked ones"
    reached, target = smoothing.get("reached"), smoothing.get("target")
    if reached is not None and target is not None and reached != target:
        name = smoothing.get("parameter", "eps")
        return (
            f"this is the plan at the smallest smoothing reached ({name} = {reached:.3g}, "
            f"target {target:.3g}), not a solution of the limited problem"
        )
    return "this plan is not a solution of the limited problem"


def _residual(solution) -> FreeVibration | None:
    """The free vibration after ``tf`` with the joints braked there
    (:func:`flexbvp.model.free_vibration.braked_vibration`); None when the trajectory cannot be
    evaluated at ``tf``."""
    s = solution.evaluate(np.array([solution.t_final]))
    q = np.concatenate([s["theta"][:, -1], s["phi"][:, -1]])
    qd = np.concatenate([s["theta_dot"][:, -1], s["phi_dot"][:, -1]])
    if not (np.all(np.isfinite(q)) and np.all(np.isfinite(qd))):
        return None
    periods = float(solution.problem.output.residual_periods)
    return braked_vibration(solution.arm, q, qd, periods)
