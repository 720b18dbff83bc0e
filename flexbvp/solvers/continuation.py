"""Continuation: reach a hard problem through a chain of easier ones.

The arm's necessary conditions at the paper's control weight ``R = 1e-6`` are stiff and singularly
perturbed, and ``solve_bvp`` fails on them from a plain guess. They are easy at ``R = 1``, and a
solution at one ``R`` is a good first guess at a nearby one. :func:`continuation` walks a
homotopy parameter ``p`` from an easy ``start`` to the ``target`` in *geometric* steps (each a
factor), warm-starting every step from the last converged solution.

Which step to take is decided by a :class:`~flexbvp.solvers.step_control.StepController` under a
:class:`~flexbvp.solvers.step_control.StepPolicy` (first factor 10, growth after easy steps,
square root after a failure, node budget per step; :mod:`flexbvp.solvers.step_control`), which
never solves anything. :class:`ContinuationDriver` does the solving: it builds each step's
problem, its first guess and its scale, calls the method, and reports each outcome to the
controller. What the driver adds to the step rule:

Tolerances
    Every solve before the target -- the start included, unless it is the target
    (``schedule="off"``) -- only supplies a first guess, and is solved to the policy's loose
    tolerance (``StepPolicy.loose_tol``: ``max(tol, INTERMEDIATE_TOL)``, 1e-3 for the usual
    ``tol``): ``solve_bvp``'s nodes grow like ``tol^(-1/4)``, and what carries a continuation is
    Newton's basin, not the last digits. Only the target is solved to ``tol``, so its step
    tightens the tolerance and moves the parameter at once. A continuation that stalls returns its
    last converged solution, solved to the loose tolerance (``StepRecord.tol`` of every solve says
    what it was held to).

Node budget
    Each step after the start gets the budget of ``StepPolicy.node_budget`` (a few times the
    nodes of its re-meshed first guess, at the step's tolerance, at most ``max_nodes``): a step
    whose Newton iterates wander then fails fast and is shrunk, instead of refining the mesh for
    its iterates up to ``max_nodes``. The solves at ``start``, and the last-chance retry of a step
    that would otherwise stall the continuation, get the whole ``max_nodes``.
    ``StepRecord.max_nodes`` records each budget.

Predictor
    Once two solutions have converged (the start counts), the first guess of a step is the secant
    prediction in ``log p``: ``y_k + r (y_k - y_(k-1))`` on the step's mesh, with ``r`` the ratio
    of ``log(p_try / p_k)`` to the last step ``log(p_k / p_(k-1))``, at most ``_MAX_EXTRAPOLATION``
    (2). It is exact for a solution that depends linearly on ``log p``, and for one that is smooth
    in ``log p`` it is closer to the next solution than the plain warm start ``y_k``, so Newton
    starts nearer. The plain warm start is used instead when the prediction, or ``fun`` at it, is
    not finite (an extrapolated arm that cannot reach the path), and when either solution has no
    callable ``sol`` to evaluate on the new mesh (a method that returns none).
    ``StepRecord.predicted`` says which guess a step had.

Warm start and re-meshing
    Each step starts from the last converged solution, put on a new mesh by
    :func:`flexbvp.solvers.mesh.coarsen` (``remesh=True``): ``solve_bvp`` only inserts nodes, and
    without re-meshing a continuation ends with every node that any step needed. ``coarsen`` is
    told the step's tolerance, so the node count aims at what the solution needs at that
    tolerance (a mesh over-resolved by the Newton iterates of its own step comes back to that),
    except on the target's step, which tightens the tolerance: there the mesh is refined to what
    the residual model predicts for ``tol`` (at most half of ``max_nodes``; ``coarsen``'s
    ``max_nodes``), so that ``solve_bvp`` starts near its final mesh instead of growing the loose
    one in five to seven Newton-and-refine iterations; the step's node budget then counts those
    nodes without the tolerance factor. The predictor and the node budget work on the re-meshed
    guess.

Scaling (``scale="auto"``)
    Unless ``family(p)`` sets ``BVP.scale`` itself, each step gets ``BVP.scale`` from the last
    converged solution by :func:`auto_scale`. The first solve at ``start`` is unscaled (there is
    no converged solution to measure yet, and a first guess with zero costates says nothing about
    their size); when its auto scale has a component below ``RESCALE_START_BELOW`` (0.1), the
    start is solved once more, scaled, from its own solution re-meshed for the scale (refining
    allowed), so that the start solution -- and a ``schedule="off"`` solve -- is as accurate in
    the small components as every later step. When the *guess* already has such a component (a
    direct start's costates) and the start is the target, the unscaled solve is only a first
    guess and is held to the loose tolerance, and the scaled solve after it to the geometric
    mean of the loose tolerance and ``tol``: the small components of an unscaled solution may
    be wrong by 100 %, and a mesh predicted for ``tol`` from them is too (measured on the
    three-link arm of ``benchmarks/bench_scaling.py``: 571 nodes unscaled, 2449 scaled at 1e-3,
    then 23213 predicted and 23316 at the end in 2 iterations; straight from the unscaled
    solution, 3 iterations to 23953). Then the scaled solve to ``tol``. The intermediate
    tolerance makes that last solve, the dearest, one Newton iteration (``solve_bvp`` stops
    Newton at residuals 1.5 orders below ``tol``, which one step from a solution accurate to
    the mean reaches) on a mesh predicted from a more accurate solution: on problem 1, 1285
    nodes in one iteration, 0.17 s, against 1397 in two, 0.44 s, from the loose tolerance. It
    does not always: on the 4x2 arm of ``benchmarks/bench_scaling.py`` the last solve still
    takes two iterations (19095 nodes) and the intermediate one (6463 nodes, 13 s) is extra
    work, the whole solve 110 s against 89 s (one run each).
    Should the unscaled solution have no small component after all, it is solved once more,
    unscaled, to ``tol``.

Guard (``accept_step``)
    A step the method converged on is accepted unless ``accept_step(candidate)`` (a
    :class:`StepCandidate`: the parameter, the solution, the last accepted solution) refuses it by
    returning False or a string, the reason. A refused step counts as a failure: the controller
    shrinks the factor and the step is retried from the last accepted solution, nearer to it; a
    refusal below ``min_factor`` stalls the continuation. The solves at ``start`` are not guarded
    (there is no smaller step to retry).

Progress
    ``progress(line)`` gets one line per solve, naming the parameter as the caller does: with
    ``name="R"`` and ``display_scale=R_max``, a step at ``p`` is shown as ``R = R_max * p``. A step
    that ran out of its own node budget says so ("this step's node budget (600) exceeded"), not
    with the method's message about ``max_nodes``.
"""

from __future__ import annotations

import math
import numbers
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace
from functools import partial
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from . import get_method
from .base import BVP, BVPSolution
from .mesh import coarsen
from .step_control import (
    EASY_GROWTH,
    EASY_ITERATIONS,
    GROWTH_POWER,
    HOLD_AFTER_FAILURE,
    INITIAL_FACTOR,
    INTERMEDIATE_TOL,
    MAX_FACTOR,
    NODE_BUDGET_FLOOR,
    NODE_BUDGET_GROWTH,
    StepController,
    StepPolicy,
    Trial,
)

__all__ = [
    "EASY_GROWTH",
    "EASY_ITERATIONS",
    "GROWTH_POWER",
    "HOLD_AFTER_FAILURE",
    "INITIAL_FACTOR",
    "INTERMEDIATE_TOL",
    "MAX_FACTOR",
    "NODE_BUDGET_FLOOR",
    "NODE_BUDGET_GROWTH",
    "ContinuationDriver",
    "ContinuationResult",
    "StepCandidate",
    "StepController",
    "StepGuard",
    "StepPolicy",
    "StepRecord",
    "Trial",
    "auto_scale",
    "continuation",
]

#: A method: ``solve(bvp, t, y, *, tol, max_nodes, **options) -> BVPSolution``.
Method = Callable[..., BVPSolution]

# The start is solved again, scaled, only when some component's auto scale is below this: a
# component of magnitude 0.1 or more is held by the unscaled test to within a factor 10 of the
# accuracy `tol` promises, which is not worth a second solve.
RESCALE_START_BELOW = 0.1

# auto_scale bounds, see its docstring.
SCALE_RELATIVE_FLOOR = 1e-8
SCALE_ABSOLUTE_FLOOR = 1e-12

# What solve_bvp says when a solve would need more nodes than it was given.
_NODES_EXCEEDED = "The maximum number of mesh nodes is exceeded"


@dataclass(frozen=True)
class StepRecord:
    """One solve of a continuation.

    Attributes
    ----------
    p : float
        The parameter value solved at.
    success : bool
        The method converged and the step was accepted (not refused by ``accept_step``).
    nodes, niter : int
        From the method's :class:`~flexbvp.solvers.BVPSolution`.
    time_s : float
        Wall time of the step: building the problem, re-meshing and solving.
    message : str
        The method's message.
    factor : float
        ``p / p_previous`` as a number >= 1 (the direction does not matter); 1 for the solves at
        ``start``.
    tol : float
        The tolerance the step was solved to: the loose tolerance before the target, ``tol`` at
        it. NaN when not recorded.
    max_nodes : int
        The node budget the step was given (module docstring, "Node budget"); 0 when not
        recorded.
    predicted : bool
        Whether the first guess was the secant prediction (module docstring, "Predictor"), rather
        than the plain warm start or, at ``start``, the given guess.
    refused : str
        Why ``accept_step`` refused a step the method converged on; empty when it did not.
    """

    p: float
    success: bool
    nodes: int
    niter: int
    time_s: float
    message: str
    factor: float = 1.0
    tol: float = math.nan
    max_nodes: int = 0
    predicted: bool = False
    refused: str = ""


@dataclass(frozen=True)
class StepCandidate:
    """A converged step, before it is accepted: what ``accept_step`` is shown.

    Attributes
    ----------
    p : float
        The parameter value of the step.
    factor : float
        The step as a factor >= 1.
    bvp : BVP
        The problem solved (``family(p)``, with its scale).
    solution : BVPSolution
        The method's converged solution at ``p``.
    previous_p : float
        The last accepted parameter value, the step's start.
    previous : BVPSolution
        The last accepted solution.
    """

    p: float
    factor: float
    bvp: BVP
    solution: BVPSolution
    previous_p: float
    previous: BVPSolution


#: ``accept_step(candidate) -> True`` accepts a converged step; ``False`` or a string (the
#: reason) refuses it.
StepGuard = Callable[[StepCandidate], bool | str]


@dataclass
class ContinuationResult:
    """What :func:`continuation` returns, whether it reached the target or not.

    Attributes
    ----------
    solution : BVPSolution
        The last converged solution, or the failed start solve when nothing converged. Unless it
        is at the target it was solved to the loose tolerance, not ``tol``.
    success : bool
        True if and only if the target was reached.
    message : str
    parameter : float or None
        The parameter value of ``solution`` when it converged, else None.
    steps : list of StepRecord
        Every solve, in order, failures included.
    total_time_s : float
    """

    solution: BVPSolution
    success: bool
    message: str
    parameter: float | None
    steps: list[StepRecord] = field(default_factory=list)
    total_time_s: float = 0.0

    @property
    def work(self) -> int:
        """Node-iterations: the sum of ``nodes * niter`` over :attr:`steps`, failures included.
        Each of a method's iterations costs about in proportion to its nodes (collocation: one
        Newton solve on the mesh; shooting: one on the arcs), so this measures the work of the
        continuation apart from the machine and its load."""
        return _work(self.steps)


def _work(steps: Sequence[StepRecord]) -> int:
    return int(sum(step.nodes * max(step.niter, 1) for step in steps))


def auto_scale(y: ArrayLike) -> np.ndarray:
    """Component scales for ``BVP.scale`` from a solution.

    ``scale_i = clip(max_t |y_i|, floor, 1)`` with
    ``floor = min(1, max(1e-12, 1e-8 * max_ij |y_ij|))`` (all ones if ``y`` is all zero).

    - Capped at 1: a component of magnitude 1 or more is left as it is. ``solve_bvp``'s test
      ``|r| <= tol (1 + |f|)`` is already relative for large values; the defect scaling repairs
      is that it is absolute for small ones. Auto scaling so only ever tightens the accuracy of a
      component relative to an unscaled solve, never loosens it.
    - The relative floor keeps a component that is zero (or roundoff) in this solution -- a
      decoupled coordinate, a costate that vanishes by symmetry -- from getting a scale of 0 or
      of its noise. ``1e-8`` is about ``sqrt(machine eps)``: in a finite-difference Jacobian a
      step of ``sqrt(eps) * scale`` in a component smaller than that relative to the largest one
      is lost in the rounding of the function values, so a smaller scale buys no accuracy, only
      noise. The absolute floor keeps the scales of a solution that is tiny everywhere finite
      multiples of each other; a solution that is exactly zero says nothing about magnitudes and
      gets scale 1 throughout.

    Parameters
    ----------
    y : array_like, shape (n, m)

    Returns
    -------
    scale : ndarray, shape (n,)
    """
    peak = np.max(np.abs(np.asarray(y, dtype=float)), axis=1)
    if not np.any(peak > 0):
        return np.ones_like(peak)
    floor = min(1.0, max(SCALE_ABSOLUTE_FLOOR, SCALE_RELATIVE_FLOOR * float(np.max(peak))))
    return np.clip(peak, floor, 1.0)


def continuation(
    family: Callable[[float], BVP],
    start: float,
    target: float,
    t: ArrayLike,
    y: ArrayLike,
    *,
    method: str | Method = "collocation",
    tol: float = 1e-6,
    max_nodes: int = 100000,
    schedule: str | Sequence[float] = "auto",
    scale: str | ArrayLike | None = "auto",
    progress: Callable[[str], None] | None = None,
    max_steps: int | None = None,
    min_factor: float | None = None,
    remesh: bool = True,
    intermediate_tol: float | None = None,
    policy: StepPolicy | None = None,
    accept_step: StepGuard | None = None,
    name: str = "p",
    display_scale: float = 1.0,
    deadline: float | None = None,
    max_work: int | None = None,
    start_nodes: int | None = None,
    **method_options: Any,
) -> ContinuationResult:
    """Solve ``family(target)`` by continuation from ``family(start)``.

    A :class:`ContinuationDriver` run by a :class:`~flexbvp.solvers.step_control.StepController`
    from ``start`` to ``target`` under ``policy``.

    Parameters
    ----------
    family : callable
        ``family(p) -> BVP`` for a parameter value ``p > 0``. Every ``BVP`` must have the same
        ``n``, ``a`` and ``b``.
    start, target : float
        Positive parameter values. ``start`` should be a well-conditioned problem that the method
        solves from ``(t, y)``; ``p`` moves from it to ``target`` by factors, in either direction.
    t : array_like, shape (m,)
    y : array_like, shape (n, m)
        First guess for the solve at ``start``.
    method : str or callable
        A name in ``flexbvp.solvers.METHODS`` or a function with the method contract
        ``solve(bvp, t, y, *, tol, max_nodes, **options) -> BVPSolution``.
    tol : float
        The tolerance of the solve at ``target`` (every earlier solve: ``policy.loose_tol(tol)``).
    max_nodes : int
        The most nodes any solve may use: the solves at ``start`` and the last-chance retry of a
        step get all of it, every other step a smaller budget (module docstring, "Node budget").
    schedule : "auto", "off" or sequence of float
        ``"auto"``: adaptive steps. ``"off"``: one solve at ``target`` from ``(t, y)`` (``start``
        is not used; the scaled re-solve of the start still applies). A sequence: intermediate
        values, strictly monotone from ``start`` towards ``target`` (values equal to ``start`` or
        ``target`` are allowed at the ends and add nothing); each is tried directly from the
        previous one, and when such a step fails it is subdivided by the adaptive rule before the
        next value is tried (:mod:`flexbvp.solvers.step_control`).
    scale : "auto", ndarray of shape (n,), or None
        ``"auto"``: each step's ``BVP.scale`` from the last converged solution by
        :func:`auto_scale`. An array: that scale for every step. ``None``: the driver sets no
        scale. In every case a ``BVP.scale`` that ``family`` sets itself is kept.
    progress : callable or None
        ``progress(line)`` is called once per solve with a one-line summary.
    max_steps, min_factor, intermediate_tol : optional
        Shorthands for the fields of ``policy`` of the same names, which they override when
        given: the most solves in total (failures and the solves at ``start`` included; default
        100), the smallest step factor (> 1) before the continuation gives up (default 1.02), the
        tolerance of the solves before the target, the start included (default
        ``max(tol, INTERMEDIATE_TOL)``; the target is always solved to ``tol``).
    remesh : bool
        Re-mesh the warm start of every step with :func:`flexbvp.solvers.mesh.coarsen`.
    policy : StepPolicy or None
        The step rule; None: ``StepPolicy()``.
    accept_step : callable or None
        ``accept_step(candidate: StepCandidate) -> bool | str``, asked about every step after the
        start that the method converged on: True accepts it, False or a string (the reason)
        refuses it, and the step is retried with a smaller factor (module docstring, "Guard").
        None accepts every converged step.
    name, display_scale : str, float
        How progress lines and messages show the parameter: ``name = display_scale * p`` (e.g.
        ``name="R"``, ``display_scale=R_max`` for a continuation in ``p = R / R_max``).
    deadline : float or None
        A ``time.perf_counter()`` value after which no further step is started: the run ends
        with the last accepted solution, ``success`` False and a message that says so.
    max_work : int or None
        The same for work: no further step is started once the solves so far used more than
        this many node-iterations (:attr:`ContinuationResult.work`). A machine-independent
        bound, unlike ``deadline``.
    start_nodes : int or None
        The node budget of the first solve at ``start`` (None: ``max_nodes``); the solves after
        it, the scaled re-solves of the start included, start from a converged solution and get
        ``max_nodes``.
    **method_options
        Passed to the method (e.g. ``bc_tol``, ``verbose`` for collocation). Options the method
        does not take are a ``TypeError`` from the method, not ignored.

    Returns
    -------
    ContinuationResult
        Never raises for non-convergence.
    """
    policy = _with_shorthands(
        StepPolicy() if policy is None else policy, max_steps, min_factor, intermediate_tol
    )
    controller = StepController.begin(policy, start, target, tol, schedule)
    driver = ContinuationDriver(
        family,
        method,
        max_nodes=max_nodes,
        scale=scale,
        remesh=remesh,
        progress=progress,
        accept_step=accept_step,
        name=name,
        display_scale=display_scale,
        deadline=deadline,
        max_work=max_work,
        start_nodes=start_nodes,
        method_options=method_options,
    )
    return driver.run(controller, t, y)


@dataclass(frozen=True)
class ContinuationDriver:
    """Solves the steps a :class:`~flexbvp.solvers.step_control.StepController` proposes.

    Everything a continuation needs besides the step rule: the problem family, the method and
    its options, the node limit, scaling, re-meshing, the guard and the progress lines (module
    docstring). One driver can :meth:`run` any number of continuations.

    Attributes
    ----------
    family : callable
        ``family(p) -> BVP``.
    method : str or callable
        A method name (:func:`flexbvp.solvers.get_method`) or a function with the method contract.
    max_nodes : int
    scale : "auto", ndarray or None
    remesh : bool
    progress : callable or None
    accept_step : callable or None
    name : str
    display_scale : float
    deadline : float or None
    max_work : int or None
    start_nodes : int or None
    method_options : dict
        See :func:`continuation` for each.
    """

    family: Callable[[float], BVP]
    method: str | Method = "collocation"
    max_nodes: int = 100000
    scale: str | ArrayLike | None = "auto"
    remesh: bool = True
    progress: Callable[[str], None] | None = None
    accept_step: StepGuard | None = None
    name: str = "p"
    display_scale: float = 1.0
    deadline: float | None = None
    max_work: int | None = None
    start_nodes: int | None = None
    method_options: dict[str, Any] = field(default_factory=dict)
    _solve: Method = field(init=False, repr=False, compare=False)
    _fixed_scale: np.ndarray | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_solve", _resolve_method(self.method))
        fixed_scale = None
        if isinstance(self.scale, str):
            if self.scale != "auto":
                raise ValueError(f"`scale` must be 'auto', an array or None, got {self.scale!r}.")
        elif self.scale is not None:
            fixed_scale = np.asarray(self.scale, dtype=float)
        object.__setattr__(self, "_fixed_scale", fixed_scale)
        if self.progress is not None and not callable(self.progress):
            raise ValueError("`progress` must be callable or None.")
        if self.accept_step is not None and not callable(self.accept_step):
            raise ValueError("`accept_step` must be callable or None.")
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"`name` must be a non-empty string, got {self.name!r}.")
        shown = float(self.display_scale)
        if not (math.isfinite(shown) and shown > 0):
            raise ValueError(f"`display_scale` must be a finite number > 0, got {shown}.")

    def run(self, controller: StepController, t: ArrayLike, y: ArrayLike) -> ContinuationResult:
        """Solve at ``controller.current`` from ``(t, y)``, then every step to the target.

        Returns
        -------
        ContinuationResult
            Never raises for non-convergence.
        """
        run = _Run(self)
        policy = controller.policy
        start = self._solve_start(run, controller, t, y)
        if isinstance(start, ContinuationResult):
            return start
        conv, previous = start, None  # the last two accepted solutions
        while not controller.done:
            if len(run.steps) >= policy.max_steps:
                return run.stopped(conv, controller)
            if self._out_of_time():
                return self._timed_out(run, conv.solution, conv.p, controller)
            if self.max_work is not None and run.work > self.max_work:
                return run.result(
                    conv.solution,
                    False,
                    f"the work bound ({self.max_work} node-iterations) ended the continuation "
                    f"at {self._at(conv.p)} (target {self._value(controller.target)}) after "
                    f"{run.work}",
                    conv.p,
                )
            trial = controller.next_trial()
            solved = self._solve_step(run, controller, trial, conv, previous)
            if solved is None:
                return run.stopped(conv, controller)
            if solved.record.success:
                easy = policy.is_easy(solved.niter, solved.nodes, conv.solution.nodes)
                controller = controller.accept(trial, easy=easy)
                conv, previous = _Accepted(trial.p, solved.solution, solved.bvp), conv
                continue
            controller = controller.reject(trial)
            if controller.stalled:
                record = solved.record
                outcome = (
                    f"was refused ({record.refused})"
                    if record.refused
                    else f"failed ({self._why(record)})"
                )
                return run.result(
                    conv.solution,
                    False,
                    f"continuation stalled at {self._at(conv.p)} (target "
                    f"{self._value(controller.target)}): the step to {self._at(trial.p)} "
                    f"{outcome} and the next factor {controller.next_factor:.4g} would be below "
                    f"min_factor = {policy.min_factor:g}",
                    conv.p,
                )
        failed = sum(not s.success for s in run.steps)
        return run.result(
            conv.solution,
            True,
            f"reached the target {self._at(controller.target)} in {len(run.steps)} solves "
            f"({failed} failed)",
            controller.target,
        )

    def _out_of_time(self) -> bool:
        return self.deadline is not None and time.perf_counter() > self.deadline

    def _timed_out(
        self, run: _Run, solution: BVPSolution, p: float, controller: StepController
    ) -> ContinuationResult:
        """The result when the deadline passed: ``solution``, the last converged, at ``p``."""
        return run.result(
            solution,
            False,
            f"the time limit ended the continuation at {self._at(p)} (target "
            f"{self._value(controller.target)})",
            p,
        )

    def _solve_start(
        self, run: _Run, controller: StepController, t: ArrayLike, y: ArrayLike
    ) -> _Accepted | ContinuationResult:
        """The start: unscaled (or as ``family``/``scale`` say), then once more scaled when the
        auto scale says so (module docstring, "Scaling"). A result when it failed."""
        p, tol = controller.current, controller.tol_at(controller.current)
        began = time.perf_counter()
        bvp = self._problem(p, None)
        auto = isinstance(self.scale, str)
        # a guess already small in some component will be solved again, scaled: at the target
        # (schedule "off") the unscaled solve then only has to be a first guess of that one
        again = auto and bvp.scale is None and _smallest_scale(y) < RESCALE_START_BELOW
        first_tol = controller.policy.loose_tol(controller.tol) if again else tol
        budget = (
            self.max_nodes if self.start_nodes is None else min(self.start_nodes, self.max_nodes)
        )
        first = run.solve(p, bvp, t, y, began, max_nodes=max(budget, len(t)), tol=first_tol)
        if not first.record.success:
            return run.result(
                first.solution,
                False,
                f"the solve at the start value {self._at(p)} failed: {first.record.message}; "
                "start from a better-conditioned value or a better guess",
                None,
            )
        start = _Accepted(p, first.solution, bvp)
        small = _smallest_scale(first.solution.y) < RESCALE_START_BELOW
        loose = first_tol != tol
        if not (auto and bvp.scale is None and (small or loose)):
            return start
        if len(run.steps) >= controller.policy.max_steps:
            return start if not loose else run.stopped(start, controller)
        if self._out_of_time():
            return self._timed_out(run, first.solution, p, controller)
        began = time.perf_counter()
        if not small:
            # the guess was small, its solution is not: the unscaled solve once more, at tol
            t_again, y_again = self._remeshed(first.solution, bvp, bvp, tol, refine=True)
            again = run.solve(
                p,
                bvp,
                t_again,
                y_again,
                began,
                max_nodes=self.max_nodes,
                tol=tol,
                note="start again, to tol",
            )
            if not again.record.success:
                return run.result(
                    again.solution,
                    False,
                    f"the solve at the start value {self._at(p)} converged to {first_tol:g} but "
                    f"not to tol = {tol:g}: {again.record.message}",
                    None,
                )
            return _Accepted(p, again.solution, bvp)
        unscaled, bvp = bvp, self._problem(p, first.solution)
        smallest = f"{np.min(bvp.scale):.3g}"
        # the scale changes what every interval must meet: a mesh made for it; from a loose
        # unscaled solve first to an intermediate tolerance, scaled, whose small components
        # (wrong by up to 100 % unscaled) then predict the mesh of tol
        middle = math.sqrt(first_tol * tol)
        solved, scaled_tol = (first.solution, unscaled), (middle if loose else tol)
        for stage in ("start again, auto-scaled", "start again, to tol")[: 1 + loose]:
            t_scaled, y_scaled = self._remeshed(*solved, bvp, scaled_tol, refine=True)
            polished = run.solve(
                p,
                bvp,
                t_scaled,
                y_scaled,
                began,
                max_nodes=self.max_nodes,
                tol=scaled_tol,
                note=f"{stage}, smallest scale {smallest}",
            )
            if not polished.record.success:
                break
            solved, scaled_tol, began = (polished.solution, bvp), tol, time.perf_counter()
            bvp = self._problem(p, polished.solution)
            smallest = f"{np.min(bvp.scale):.3g}"
            if loose and stage != "start again, to tol" and self._out_of_time():
                return self._timed_out(run, polished.solution, p, controller)
        if not polished.record.success:
            return run.result(
                solved[0],
                False,
                f"the solve at the start value {self._at(p)} converged unscaled but failed with "
                f"the auto scale (smallest {smallest}): {polished.record.message}; pass "
                "scale=None or set BVP.scale in family",
                p,
            )
        return _Accepted(p, polished.solution, solved[1])

    def _solve_step(
        self,
        run: _Run,
        controller: StepController,
        trial: Trial,
        conv: _Accepted,
        previous: _Accepted | None,
    ) -> _Solved | None:
        """Solve ``trial`` from the last accepted solution ``conv`` within its node budget, and
        once more with all of ``max_nodes`` when failing it would stall the continuation.
        None when ``max_steps`` leaves no room for that retry."""
        began = time.perf_counter()
        bvp = self._problem(trial.p, conv.solution)
        # a step that tightens the tolerance (the target's) starts on the mesh predicted for it
        refine = trial.tol < trial.tol_from
        t, y, predicted = self._first_guess(trial, bvp, conv, previous, refine)
        # ... whose nodes already include what the tighter tolerance needs
        tol_from = trial.tol if refine and self.remesh else trial.tol_from
        budget = controller.policy.node_budget(len(t), tol_from, trial.tol, self.max_nodes)
        step = dict(trial=trial, predicted=predicted, previous=conv)
        solved = run.solve(trial.p, bvp, t, y, began, max_nodes=budget, **step)
        out_of_chances = controller.is_last_chance(trial)
        if solved.solution.success or budget >= self.max_nodes or not out_of_chances:
            return solved
        if len(run.steps) >= controller.policy.max_steps:
            return None
        return run.solve(trial.p, bvp, t, y, time.perf_counter(), max_nodes=self.max_nodes, **step)

    def _remeshed(
        self, solution: BVPSolution, solved: BVP, bvp: BVP, tol: float, *, refine: bool
    ) -> tuple[np.ndarray, np.ndarray]:
        """``solution`` (of ``solved``) on a mesh for ``bvp`` at ``tol`` by
        :func:`~flexbvp.solvers.mesh.coarsen`; ``refine``: the mesh may grow, to at most half
        of ``max_nodes`` (module docstring, "Warm start and re-meshing")."""
        t, y = solution.t, solution.y
        if not self.remesh:
            return t, y
        yp = np.asarray(solved.fun(t, y), dtype=float)
        most = max(len(t), self.max_nodes // 2) if refine else None
        return coarsen(t, y, yp, scale=bvp.scale, tol=tol, max_nodes=most)

    def _first_guess(
        self,
        trial: Trial,
        bvp: BVP,
        conv: _Accepted,
        previous: _Accepted | None,
        refine: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """The mesh and first guess of ``trial`` (re-meshed warm start or secant prediction),
        and whether it is the prediction (module docstring, "Predictor" and "Warm start")."""
        t, y = self._remeshed(conv.solution, conv.bvp, bvp, trial.tol, refine=refine)
        if not (
            previous is not None and callable(conv.solution.sol) and callable(previous.solution.sol)
        ):
            return t, y, False
        secant = _secant_prediction(
            conv.solution.sol,
            previous.solution.sol,
            t,
            math.log(trial.p / conv.p),
            math.log(conv.p / previous.p),
        )
        if not _finite_at(bvp, t, secant):
            return t, y, False
        return t, secant, True

    def _problem(self, p: float, reference: BVPSolution | None) -> BVP:
        """``family(p)`` with the scale this driver gives it; ``reference``: last converged."""
        bvp = self.family(p)
        if not isinstance(bvp, BVP):
            raise TypeError(f"family(p) must return a flexbvp.solvers.BVP, got {type(bvp)!r}")
        if bvp.scale is None:
            if self._fixed_scale is not None:
                bvp = replace(bvp, scale=self._fixed_scale)
            elif isinstance(self.scale, str) and reference is not None:
                bvp = replace(bvp, scale=auto_scale(reference.y))
        return bvp

    def _value(self, p: float, spec: str = ".3g") -> str:
        return f"{self.display_scale * p:{spec}}"

    def _at(self, p: float, spec: str = ".3g") -> str:
        """``p`` as the caller names it: ``"R = 1e-06"``."""
        return f"{self.name} = {self._value(p, spec)}"

    def _why(self, record: StepRecord) -> str:
        """Why a solve failed, in the continuation's terms."""
        if record.max_nodes < self.max_nodes and record.message.startswith(_NODES_EXCEEDED):
            return f"this step's node budget ({record.max_nodes}) exceeded"
        return record.message


@dataclass(frozen=True)
class _Accepted:
    """An accepted solution of a continuation, the problem it solves, and its parameter."""

    p: float
    solution: BVPSolution
    bvp: BVP


@dataclass(frozen=True)
class _Solved:
    """One solve: the problem, the method's solution, and its record."""

    bvp: BVP
    solution: BVPSolution
    record: StepRecord

    @property
    def niter(self) -> int:
        return self.solution.niter

    @property
    def nodes(self) -> int:
        return self.solution.nodes


class _Run:
    """The record of one continuation: its solves, in order, and its clock."""

    def __init__(self, driver: ContinuationDriver) -> None:
        self.driver = driver
        self.steps: list[StepRecord] = []
        self.clock = time.perf_counter()

    @property
    def work(self) -> int:
        """Node-iterations so far (:attr:`ContinuationResult.work`)."""
        return _work(self.steps)

    def solve(
        self,
        p: float,
        bvp: BVP,
        t: ArrayLike,
        y: ArrayLike,
        began: float,
        *,
        max_nodes: int,
        tol: float | None = None,
        trial: Trial | None = None,
        predicted: bool = False,
        previous: _Accepted | None = None,
        note: str = "start",
    ) -> _Solved:
        """Solve ``bvp`` from ``(t, y)``, ask the guard, record and report the solve.

        ``trial``: the step this solve is of, with its tolerance (None at the start, with ``tol``
        and described by ``note``); ``previous``: the step's last accepted solution, for the
        guard.
        """
        driver = self.driver
        if trial is not None:
            tol = trial.tol
        sol = driver._solve(bvp, t, y, tol=tol, max_nodes=max_nodes, **driver.method_options)
        refused = ""
        if sol.success and trial is not None and driver.accept_step is not None:
            candidate = StepCandidate(p, trial.factor, bvp, sol, previous.p, previous.solution)
            refused = _refusal(driver.accept_step(candidate))
        elapsed = time.perf_counter() - began
        record = StepRecord(
            p=p,
            success=bool(sol.success) and not refused,
            nodes=int(sol.nodes),
            niter=int(sol.niter),
            time_s=elapsed,
            message=str(sol.message),
            factor=1.0 if trial is None else trial.factor,
            tol=float(tol),
            max_nodes=int(max_nodes),
            predicted=predicted,
            refused=refused,
        )
        self.steps.append(record)
        if driver.progress is not None:
            if record.success:
                outcome = "converged"
            elif record.refused:
                outcome = f"converged but refused ({record.refused})"
            else:
                outcome = f"failed ({driver._why(record)})"
            how = note if trial is None else f"factor {trial.factor:.3g}"
            driver.progress(
                f"continuation step {len(self.steps)}: {driver._at(p, '.4g')} ({how}) "
                f"{outcome}, {record.nodes} nodes, {record.niter} iterations, {elapsed:.2f} s"
            )
        return _Solved(bvp, sol, record)

    def stopped(self, conv: _Accepted, controller: StepController) -> ContinuationResult:
        """The result when ``max_steps`` runs out, ``conv`` the last accepted solution."""
        driver = self.driver
        return self.result(
            conv.solution,
            False,
            f"continuation stopped after max_steps = {controller.policy.max_steps} solves at "
            f"{driver._at(conv.p)} (target {driver._value(controller.target)})",
            conv.p,
        )

    def result(
        self, solution: BVPSolution, success: bool, message: str, parameter: float | None
    ) -> ContinuationResult:
        return ContinuationResult(
            solution=solution,
            success=success,
            message=message,
            parameter=parameter,
            steps=self.steps,
            total_time_s=time.perf_counter() - self.clock,
        )


def _smallest_scale(y: ArrayLike) -> float:
    """The smallest component of :func:`auto_scale` of ``y``."""
    return float(np.min(auto_scale(y)))


def _refusal(verdict: object) -> str:
    """The reason in a guard's verdict; empty when it accepts."""
    if verdict is True:
        return ""
    if verdict is False:
        return "refused by accept_step"
    if isinstance(verdict, str):
        return verdict or "refused by accept_step"
    raise TypeError(
        f"accept_step must return True, False or a reason (str), got {type(verdict).__name__}"
    )


def _with_shorthands(
    policy: StepPolicy,
    max_steps: int | None,
    min_factor: float | None,
    intermediate_tol: float | None,
) -> StepPolicy:
    """``policy`` with the fields :func:`continuation` was given directly."""
    if not isinstance(policy, StepPolicy):
        raise TypeError(f"`policy` must be a StepPolicy or None, got {type(policy)!r}")
    changes: dict[str, Any] = {}
    if max_steps is not None:
        if isinstance(max_steps, bool) or not isinstance(max_steps, numbers.Integral):
            raise ValueError(f"`max_steps` must be a positive integer, got {max_steps!r}.")
        changes["max_steps"] = int(max_steps)
    if min_factor is not None:
        changes["min_factor"] = float(min_factor)
    if intermediate_tol is not None:
        changes["intermediate_tol"] = float(intermediate_tol)
    return replace(policy, **changes) if changes else policy


# The secant predictor extrapolates at most this many previous steps ahead: further out the
# linear model of the solution's dependence on log p is no better than the plain warm start.
_MAX_EXTRAPOLATION = 2.0


def _finite_at(bvp: BVP, t: np.ndarray, y: np.ndarray) -> bool:
    """Whether ``y`` and ``bvp.fun(t, y)`` are finite: an extrapolation may leave fun's domain."""
    if not np.all(np.isfinite(y)):
        return False
    with np.errstate(all="ignore"):
        return bool(np.all(np.isfinite(np.asarray(bvp.fun(t, y), dtype=float))))


def _secant_prediction(
    sol_now: Callable[[np.ndarray], np.ndarray],
    sol_before: Callable[[np.ndarray], np.ndarray],
    t: np.ndarray,
    log_step: float,
    log_previous_step: float,
) -> np.ndarray:
    """First guess at the next parameter by linear extrapolation in ``log p``.

    The solution path ``y(t; log p)`` is smooth between folds; extrapolating along the secant of
    the last two converged solutions starts Newton nearer the next solution than the plain warm
    start (the special case of a zero ratio).

    Parameters
    ----------
    sol_now, sol_before : callable
        The interpolants of the last and the one-but-last converged solutions.
    t : ndarray, shape (m,)
        The mesh of the step.
    log_step, log_previous_step : float
        ``log(p_try / p_now)`` and ``log(p_now / p_before)``: same sign, non-zero.

    Returns
    -------
    y : ndarray, shape (n, m)
    """
    ratio = min(log_step / log_previous_step, _MAX_EXTRAPOLATION)
    now = np.asarray(sol_now(t), dtype=float)
    before = np.asarray(sol_before(t), dtype=float)
    return now + ratio * (now - before)


def _resolve_method(method: str | Method) -> Method:
    if isinstance(method, str):
        solve = get_method(method)
        if method == "shooting":
            # A failed step is retried closer by the step rule, the continuation's own
            # refinement; shooting's (more arcs, same step) would only repeat the failure at
            # several times the cost. ``method_options`` may still ask for it.
            return partial(solve, refinements=0)
        return solve
    if callable(method):
        return method
    raise TypeError(f"`method` must be a method name or a callable, got {type(method)!r}")
