"""Driving a smoothing parameter to its end: :class:`SmoothingSchedule` and :func:`smooth_out`.

A constraint smoothed by ``eps`` (:mod:`flexbvp.solvers.constraints`) is a family of
unconstrained boundary problems ``family(eps)``; the constrained extremal is their limit. The
family is walked from a well-conditioned ``start`` down to ``target`` by the continuation of
:mod:`flexbvp.solvers.continuation` (its step rule, warm starts and secant predictor), and the
result says which ``eps`` was reached: a continuation that stopped short is a failure, whatever
its last solution looks like.

The walk and the polish are two phases (docs/solver.md, "Driving eps to its end"):

1. **the walk**, every step to the loose tolerance, the one at ``target`` included: each step
   is only a first guess of the next, and a step that failed is a step in ``eps`` to shorten.
   A walk that stalls between ``start`` and ``target`` (its step factor cut below the least)
   is resumed from the plan it stalled at, up to ``schedule.resumes`` times while each gets
   further: a new walk, whose step factor starts again at the first step's and whose
   predictor has no secant through the failed neighbourhood (docs/solver.md, "Where the
   smoothing ends");
2. **the polish** at ``target``, from the loose tolerance to ``tol``: one solve within the
   node budget of a step that tightens the tolerance, with the scale of
   :func:`round_off_scale` (the auto scale, raised for a component whose right-hand side
   carries more round-off than ``tol`` allows at its magnitude). A polish that fails is a
   failure of the smoothing: no shorter step in ``eps`` can help a tolerance that cannot be
   met at ``target`` itself.

Tightening the tolerance on the last step in ``eps``, as the continuation does by itself, mixes
the two: a step that fails for want of nodes at ``tol`` is shortened in ``eps``, and the
continuation then crawls towards the target in ever shorter steps, each refining to a larger
node budget (docs/solver.md, "The elbow's torque").
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable

import numpy as np
from numpy.typing import ArrayLike

from ..events import Note, Sink, emit
from .base import BVP, BVPSolution
from .continuation import continuation
from .continuation_records import ContinuationResult, auto_scale
from .settings import ContinuationSettings

__all__ = ["SmoothingResult", "SmoothingSchedule", "round_off_scale", "smooth_out"]


@dataclasses.dataclass(frozen=True)
class SmoothingSchedule:
    """Where a smoothing parameter starts and where it must end.

    Attributes
    ----------
    start : float
        A value at which the smoothed problem is well-conditioned and solves from a rough
        guess (> 0).
    target : float
        The value the result must reach (> 0, below ``start``): the smoothing left at the end.
    name : str
        The parameter's name in events and messages.
    resumes : int
        How many times a walk that stalls short of ``target`` is resumed from where it
        stalled, while each resumption gets further (>= 0).
    """

    start: float = 1.0
    target: float = 1e-4
    name: str = "eps"
    resumes: int = 0

    def __post_init__(self) -> None:
        for field_name in ("start", "target"):
            value = float(getattr(self, field_name))
            if not (math.isfinite(value) and value > 0):
                raise ValueError(f"`{field_name}` must be a finite number > 0, but is {value}.")
        if isinstance(self.resumes, bool) or not isinstance(self.resumes, int) or self.resumes < 0:
            raise ValueError(f"`resumes` must be an integer >= 0, but is {self.resumes!r}.")
        if not self.target < self.start:
            raise ValueError(
                f"`target` ({self.target:g}) must be below `start` ({self.start:g}): the "
                "smoothing is driven towards zero."
            )


@dataclasses.dataclass(frozen=True)
class SmoothingResult:
    """The outcome of :func:`smooth_out`.

    Attributes
    ----------
    success : bool
        True if and only if ``reached == target`` and the solve there converged to ``tol``.
    reached : float or None
        The smallest ``eps`` with a converged solution (None: not even the start).
    target : float
    solution : BVPSolution
        The solution at ``reached`` (or the failed start solve).
    continuation : ContinuationResult
        Every solve, for the record (the walk's, then the polish's).
    polished : bool
        Whether the solve at ``reached`` met ``tol`` (False: the loose tolerance only, when
        the walk stopped short or the polish failed).
    """

    success: bool
    reached: float | None
    target: float
    solution: BVPSolution
    continuation: ContinuationResult
    polished: bool = True

    @property
    def message(self) -> str:
        return self.continuation.message

    @property
    def deepest(self) -> float | None:
        """The smallest value of the parameter that any step tried, converged or not (None:
        no step). A target looser than this was never seen by the step rule, which sees its
        target only in a step that reaches it: a smoothing made again to that target would
        take the same steps."""
        return min((step.p for step in self.continuation.steps), default=None)


def smooth_out(
    family: Callable[[float], BVP],
    schedule: SmoothingSchedule,
    t: ArrayLike,
    y: ArrayLike,
    settings: ContinuationSettings | None = None,
    *,
    events: Sink | None = None,
) -> SmoothingResult:
    """Solve ``family(schedule.target)`` by continuation from ``family(schedule.start)``.

    Parameters
    ----------
    family : callable
        ``family(eps) -> BVP``, every one of the same size and interval.
    schedule : SmoothingSchedule
    t, y : array_like
        The first guess at ``schedule.start``.
    settings : ContinuationSettings, optional
        How each step is solved (its ``name`` is replaced by the schedule's).
    events : callable, optional
        ``events(step)`` gets a :class:`~flexbvp.events.Step` for every solve, and a
        :class:`~flexbvp.events.Note` where a stalled walk is resumed.

    Returns
    -------
    SmoothingResult
        Never raises for non-convergence.
    """
    settings = ContinuationSettings() if settings is None else settings
    settings = settings.replace(name=schedule.name)
    loose = settings.loosened()
    target = schedule.target
    walk = _walk(family, schedule, t, y, loose, events)
    reached = walk.parameter
    if not (walk.success and reached == target):
        return SmoothingResult(False, reached, target, walk.solution, walk, loose is settings)
    if loose is settings:  # the loose tolerance is tol itself: nothing to polish
        return SmoothingResult(True, reached, target, walk.solution, walk)
    solved = walk.solution
    # one solve, within the budget of the step that tightens the tolerance from the loose
    # one (what the last step in eps had when it tightened it itself), with the auto scale
    # raised where the right-hand side's round-off would keep a component from the test
    budget = settings.policy.node_budget(len(solved.t), loose.tol, settings.tol, settings.max_nodes)
    scale = round_off_scale(family(target), solved.t, solved.y, settings.tol)
    polish = continuation(
        family,
        target,
        target,
        solved.t,
        solved.y,
        settings.replace(schedule="off", scale=scale, start_nodes=budget),
        events=events,
    )
    steps = [*walk.steps, *polish.steps]
    if polish.success:
        solved = polish.solution
    polished = bool(polish.success)
    message = (
        f"reached the target {schedule.name} = {target:g} and polished it to tol = {settings.tol:g}"
        if polished
        else f"reached the target {schedule.name} = {target:g} at the loose tolerance "
        f"{loose.tol:g}, but the solve there could not be brought to tol = {settings.tol:g}: "
        f"{polish.message}"
    )
    record = ContinuationResult(
        solution=solved,
        success=polished,
        message=message,
        parameter=target,
        steps=steps,
        total_time_s=sum(step.time_s for step in steps),
    )
    return SmoothingResult(polished, target, target, record.solution, record, polished)


def _walk(family, schedule: SmoothingSchedule, t, y, loose, events) -> ContinuationResult:
    """Phase 1: the continuation from ``schedule.start`` to ``schedule.target`` at the loose
    tolerance, resumed where it stalls (module docstring); every walk's steps on the record."""
    target = schedule.target
    walk = continuation(family, schedule.start, target, t, y, loose, events=events)
    steps = list(walk.steps)
    for _ in range(schedule.resumes):
        at = walk.parameter
        if walk.success or at is None or not target < at < schedule.start:
            break
        say = f"the smoothing stalled at {schedule.name} = {at:.3g}; resumed from there"
        emit(events, Note(say))
        resumed = continuation(
            family, at, target, walk.solution.t, walk.solution.y, loose, events=events
        )
        steps += resumed.steps
        if resumed.parameter is None or not resumed.parameter < at:
            break
        walk = resumed
    return dataclasses.replace(walk, steps=steps, total_time_s=sum(s.time_s for s in steps))


#: The share of ``tol`` that a component's round-off may take of its residual test
#: (:func:`round_off_scale`).
ROUND_OFF_SHARE = 0.1


def round_off_scale(bvp: BVP, t: np.ndarray, y: np.ndarray, tol: float) -> np.ndarray:
    """:func:`~flexbvp.solvers.continuation_records.auto_scale` of ``y``, each component
    raised (never above 1) to where the round-off of its right-hand side along ``(t, y)`` is
    :data:`ROUND_OFF_SHARE` of ``tol``.

    Collocation tests the residual of ``y_i / scale_i``: a component whose ``fun`` carries
    round-off ``eta_i`` cannot pass it below ``eta_i / scale_i``, and there every refinement
    of the mesh only adds nodes that fail it again, until the node limit. A smoothed limit
    makes such round-off where its barrier turns a state function into the control law with a
    large gain (docs/solver.md, "Driving eps to its end": the torque limit whose control
    coefficient crosses zero on an active arc, where the barrier's gap, of size ``eps``, is
    the difference of torque terms a hundred times larger; formed in long double since, see
    "The elbow's torque", it no longer needs the raised scale). The scale so raised asks of
    the component what its right-hand side can give; elsewhere it is the auto scale.

    The round-off is measured as the part of ``fun(t, y + d) - fun(t, y)`` that the
    Jacobian does not explain, for a relative perturbation ``d`` of ``2^-36`` with random
    signs (the second-order part is far below it), at the nodes and the midpoints.
    """
    scale = auto_scale(y)
    if bvp.fun_jac is None:
        return scale
    t = np.asarray(t, dtype=float)
    y = np.asarray(y, dtype=float)
    middle = 0.5 * (t[1:] + t[:-1])
    points = np.concatenate([t, middle])
    values = np.hstack([y, 0.5 * (y[:, 1:] + y[:, :-1])])
    signs = np.random.default_rng(0).choice([-1.0, 1.0], size=values.shape)
    step = signs * np.maximum(np.abs(values), scale[:, None]) * 2.0**-36
    with np.errstate(all="ignore"):
        base = np.asarray(bvp.fun(points, values), dtype=float)
        moved = np.asarray(bvp.fun(points, values + step), dtype=float)
        jac = np.asarray(bvp.fun_jac(points, values), dtype=float)
        unexplained = np.abs(moved - base - np.einsum("ijm,jm->im", jac, step))
    unexplained = np.where(np.isfinite(unexplained), unexplained, 0.0)
    needed = np.max(unexplained, axis=1) / (ROUND_OFF_SHARE * float(tol))
    return np.minimum(np.maximum(scale, needed), np.maximum(scale, 1.0))
