"""The solving half of a continuation: :class:`ContinuationDriver` solves the steps a
:class:`~flexbvp.solvers.step_control.StepController` proposes (docs/solver.md, "The
continuation": tolerances, node budgets, the predictor, warm starts and re-meshing, scaling,
the guard), and reports every solve as a :class:`~flexbvp.events.Step`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from functools import partial

import numpy as np
from numpy.typing import ArrayLike

from ..events import Sink, Step
from . import get_method
from .base import BVP, BVPSolution, NonFiniteGuess, guess_result
from .continuation_records import (
    OWN_MESH_MOST,
    ContinuationResult,
    StepCandidate,
    StepGuard,
    StepRecord,
    auto_scale,
    short_of_a_newton_failure,
    work_of,
)
from .mesh import coarsen
from .settings import ContinuationSettings, Method
from .step_control import StepController, Trial
from .step_prediction import finite_at, secant_prediction

# The start is solved again, scaled, only when some component's auto scale is below this: a
# component of magnitude 0.1 or more is held by the unscaled test to within a factor 10 of the
# accuracy `tol` promises, which is not worth a second solve.
RESCALE_START_BELOW = 0.1

# The last chance of a step that would otherwise stall the continuation gets at most this many
# times the most nodes of the solutions the continuation accepted (never less than the step's
# own budget, never more than ``max_nodes``): a step past what the problem allows has no
# solution for its Newton iterates to converge to, and the method refines the mesh for them
# until the budget runs out; the rescues measured needed less than the most accepted nodes
# (benchmarks/results/last_chance.md).
LAST_CHANCE_NODES_PER_ACCEPTED_NODE = 10
# ... and at least this many: a continuation of small meshes says little about the nodes a layer
# that forms at the next step needs, and a failed solve on this many nodes takes seconds.
LAST_CHANCE_MIN_NODES = 10_000


@dataclass(frozen=True)
class ContinuationDriver:
    """Solves the steps a :class:`~flexbvp.solvers.step_control.StepController` proposes.

    Everything a continuation needs besides the step rule: the problem family, its
    :class:`~flexbvp.solvers.settings.ContinuationSettings` (the method and its options, the node
    limit, scaling, re-meshing, the bounds), the guard and the sink that gets every solve as a
    :class:`~flexbvp.events.Step`. One driver can :meth:`run` any number of continuations.
    """

    family: Callable[[float], BVP]
    settings: ContinuationSettings = field(default_factory=ContinuationSettings)
    events: Sink | None = None
    accept_step: StepGuard | None = None
    _solve: Method = field(init=False, repr=False, compare=False)
    _fixed_scale: np.ndarray | None = field(init=False, repr=False, compare=False)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_solve", _resolve_method(self.settings.method))
        scale = self.settings.scale
        fixed = None if scale is None or isinstance(scale, str) else np.asarray(scale, float)
        object.__setattr__(self, "_fixed_scale", fixed)
        if self.events is not None and not callable(self.events):
            raise ValueError("`events` must be callable or None.")
        if self.accept_step is not None and not callable(self.accept_step):
            raise ValueError("`accept_step` must be callable or None.")

    # the settings a step reads, by their names
    max_nodes = property(lambda self: self.settings.max_nodes)
    scale = property(lambda self: self.settings.scale)
    remesh = property(lambda self: self.settings.remesh)
    name = property(lambda self: self.settings.name)
    display_scale = property(lambda self: self.settings.display_scale)
    deadline = property(lambda self: self.settings.deadline)
    max_work = property(lambda self: self.settings.max_work)
    start_nodes = property(lambda self: self.settings.start_nodes)
    method_options = property(lambda self: self.settings.method_options)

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
                    else f"failed ({self._why(record, solved.last_chance)})"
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
        first = run.solve(p, bvp, (t, y), began, max_nodes=max(budget, len(t)), tol=first_tol)
        if not first.record.success:
            return run.result(
                first.solution,
                False,
                f"the solve at the start value {self._at(p)} failed: {self._why(first.record)}; "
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
        if not small:
            # the guess was small, its solution is not: the unscaled solve once more, at tol
            return self._start_again_to_tol(run, start, first_tol, tol)
        return self._start_scaled(run, controller, start, first_tol, tol)

    def _start_again_to_tol(
        self, run: _Run, start: _Accepted, first_tol: float, tol: float
    ) -> _Accepted | ContinuationResult:
        """The unscaled start solved once more, to ``tol``, from its loose solution."""
        p, bvp, began = start.p, start.bvp, time.perf_counter()
        t_again, y_again = self._remeshed(start.solution, bvp, bvp, tol, refine=True)
        again = run.solve(
            p,
            bvp,
            (t_again, y_again),
            began,
            max_nodes=self._start_again_nodes(len(t_again), first_tol, tol),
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

    def _start_scaled(
        self,
        run: _Run,
        controller: StepController,
        start: _Accepted,
        first_tol: float,
        tol: float,
    ) -> _Accepted | ContinuationResult:
        """The start solved again with the auto scale of its unscaled solution ``start``: to
        ``tol``, or, when that was loose, to an intermediate tolerance first."""
        p, unscaled, began = start.p, start.bvp, time.perf_counter()
        loose = first_tol != tol
        bvp = self._problem(p, start.solution)
        smallest = f"{np.min(bvp.scale):.3g}"
        # the scale changes what every interval must meet: a mesh made for it; from a loose
        # unscaled solve first to an intermediate tolerance, scaled, whose small components
        # (wrong by up to 100 % unscaled) then predict the mesh of tol
        middle = math.sqrt(first_tol * tol)
        solved, scaled_tol = (start.solution, unscaled), (middle if loose else tol)
        for stage in ("start again, auto-scaled", "start again, to tol")[: 1 + loose]:
            t_scaled, y_scaled = self._remeshed(*solved, bvp, scaled_tol, refine=True)
            polished = run.solve(
                p,
                bvp,
                (t_scaled, y_scaled),
                began,
                max_nodes=self._start_again_nodes(len(t_scaled), first_tol, scaled_tol),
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

    def _start_again_nodes(self, nodes: int, tol_from: float, tol: float) -> int:
        """A start's second solve's budget: ``max_nodes``, or with ``start_nodes`` a step's."""
        if self.start_nodes is None:
            return self.max_nodes
        return max(nodes, self.settings.policy.node_budget(nodes, tol_from, tol, self.max_nodes))

    def _solve_step(
        self,
        run: _Run,
        controller: StepController,
        trial: Trial,
        conv: _Accepted,
        previous: _Accepted | None,
    ) -> _Solved | None:
        """Solve ``trial`` from the last accepted solution ``conv`` within its node budget, and
        once more with the last chance's budget (:meth:`_last_chance_nodes`) when failing it
        would stall the continuation. None when ``max_steps`` leaves no room for that retry."""
        began = time.perf_counter()
        bvp = self._problem(trial.p, conv.solution)
        # a step that tightens the tolerance (the target's) starts on the mesh predicted for it
        refine = trial.tol < trial.tol_from
        # short of where the method failed, the last solution's own mesh: a coarsened one can
        # under-resolve layers that sharpen along the path (docs/solver.md, "Warm start and
        # re-meshing"); after a step out of nodes or refused, re-meshed as ever
        keep_mesh = not refine and short_of_a_newton_failure(run.steps, conv.p, controller.target)
        t, y, predicted = self._first_guess(trial, bvp, conv, previous, refine, keep_mesh)
        # ... whose nodes already include what the tighter tolerance needs
        tol_from = trial.tol if refine and self.remesh else trial.tol_from
        budget = controller.policy.node_budget(len(t), tol_from, trial.tol, self.max_nodes)
        step = _StepOf(trial, predicted, conv)
        solved = run.solve(trial.p, bvp, (t, y), began, max_nodes=budget, step=step)
        out_of_chances = controller.is_last_chance(trial)
        last_chance = self._last_chance_nodes(run, budget)
        if solved.solution.success or last_chance <= budget or not out_of_chances:
            # a last chance with the step's own budget would repeat the same solve
            return solved
        if len(run.steps) >= controller.policy.max_steps:
            return None
        step = replace(step, last_chance=True)
        return run.solve(
            trial.p, bvp, (t, y), time.perf_counter(), max_nodes=last_chance, step=step
        )

    def _last_chance_nodes(self, run: _Run, budget: int) -> int:
        """The node budget of a step's last chance: ``LAST_CHANCE_NODES_PER_ACCEPTED_NODE``
        times the most nodes of the solutions accepted so far, at least ``LAST_CHANCE_MIN_NODES``
        and the step's ``budget``, at most ``max_nodes``.

        The accepted solutions measure what the problem needs; a step whose Newton iterates
        wander makes the method refine the mesh for the iterates, and with all of ``max_nodes``
        it can take minutes to fail (benchmarks/results/last_chance.md).
        """
        most = max((s.nodes for s in run.steps if s.success), default=0)
        capped = max(LAST_CHANCE_MIN_NODES, LAST_CHANCE_NODES_PER_ACCEPTED_NODE * most)
        return min(self.max_nodes, max(budget, capped))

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
        keep_mesh: bool = False,
    ) -> tuple[np.ndarray, np.ndarray, bool]:
        """The mesh and first guess of ``trial``, and whether it is the secant prediction: the
        re-meshed warm start, or with ``keep_mesh`` the own mesh if small (OWN_MESH_MOST)."""
        t, y = self._remeshed(conv.solution, conv.bvp, bvp, trial.tol, refine=refine)
        small = max(OWN_MESH_MOST * t.size, self.settings.policy.node_budget_floor)
        if keep_mesh and conv.solution.t.size <= small:
            t, y = conv.solution.t, conv.solution.y
        if not (
            previous is not None and callable(conv.solution.sol) and callable(previous.solution.sol)
        ):
            return t, y, False
        secant = secant_prediction(
            conv.solution.sol,
            previous.solution.sol,
            t,
            math.log(trial.p / conv.p),
            math.log(conv.p / previous.p),
        )
        if not finite_at(bvp, t, secant):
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

    def _why(self, record: StepRecord, last_chance: bool = False) -> str:
        """Why a solve failed, in the continuation's terms; ``last_chance``: the solve was a
        step's last chance."""
        if record.max_nodes < self.max_nodes and record.out_of_nodes:
            if last_chance:
                return f"the last chance's budget ({record.max_nodes} nodes) exceeded"
            return f"this step's node budget ({record.max_nodes}) exceeded"
        return record.message


@dataclass(frozen=True)
class _Accepted:
    """An accepted solution of a continuation, the problem it solves, and its parameter."""

    p: float
    solution: BVPSolution
    bvp: BVP


@dataclass(frozen=True)
class _StepOf:
    """What a solve of a step (not of the start) is of: its trial, whether its guess is the
    secant prediction, the last accepted solution, which the guard compares with, and whether
    the solve is the step's last chance."""

    trial: Trial
    predicted: bool
    previous: _Accepted
    last_chance: bool = False


@dataclass(frozen=True)
class _Solved:
    """One solve: the problem, the method's solution, its record, and whether it was a step's
    last chance."""

    bvp: BVP
    solution: BVPSolution
    record: StepRecord
    last_chance: bool = False

    @property
    def niter(self) -> int:
        return self.solution.niter

    @property
    def nodes(self) -> int:
        return self.solution.nodes


#: The status of a solve whose guess the problem's callbacks returned non-finite values at
#: (collocation's status for a non-finite iterate).
_STATUS_NONFINITE_GUESS = 4


class _Run:
    """The record of one continuation: its solves, in order, and its clock."""

    def __init__(self, driver: ContinuationDriver) -> None:
        self.driver = driver
        self.steps: list[StepRecord] = []
        self.clock = time.perf_counter()

    @property
    def work(self) -> int:
        """Node-iterations so far (:attr:`ContinuationResult.work`)."""
        return work_of(self.steps)

    def solve(
        self,
        p: float,
        bvp: BVP,
        guess: tuple[ArrayLike, ArrayLike],
        began: float,
        *,
        max_nodes: int,
        tol: float | None = None,
        step: _StepOf | None = None,
        note: str = "start",
    ) -> _Solved:
        """Solve ``bvp`` from ``guess = (t, y)``, ask the guard, record and report the solve.

        ``step``: the step this solve is of, with its tolerance (None at the start, with ``tol``
        and described by ``note``).
        """
        driver = self.driver
        t, y = guess
        trial = None if step is None else step.trial
        predicted = False if step is None else step.predicted
        previous = None if step is None else step.previous
        if trial is not None:
            tol = trial.tol
        try:
            sol = driver._solve(bvp, t, y, tol=tol, max_nodes=max_nodes, **driver.method_options)
        except NonFiniteGuess as error:
            # a predicted guess may leave the problem's domain (a limit's barrier beyond its
            # pole): the step failed, and the step control shortens it
            sol = guess_result(
                t,
                y,
                _method_name(driver.settings.method),
                _STATUS_NONFINITE_GUESS,
                str(error),
                time.perf_counter() - began,
            )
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
        if driver.events is not None:
            if record.success:
                outcome, reason = "converged", ""
            elif record.refused:
                outcome, reason = "refused", record.refused
            else:
                last_chance = step is not None and step.last_chance
                outcome, reason = "failed", driver._why(record, last_chance)
            driver.events(
                Step(
                    index=len(self.steps),
                    p=p,
                    where=driver._at(p, ".4g"),
                    how=note if trial is None else f"factor {trial.factor:.3g}",
                    outcome=outcome,
                    reason=reason,
                    nodes=record.nodes,
                    iterations=record.niter,
                    time_s=elapsed,
                    factor=record.factor,
                    start=trial is None,
                )
            )
        return _Solved(bvp, sol, record, step is not None and step.last_chance)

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
        elapsed = time.perf_counter() - self.clock
        return ContinuationResult(solution, success, message, parameter, self.steps, elapsed)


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


def _method_name(method) -> str:
    """A method's name for a result: its own, or the function's."""
    return method if isinstance(method, str) else getattr(method, "__name__", "method")
