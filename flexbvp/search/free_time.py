"""The search for a free final time: :func:`solve_free_time` on a family of autonomous problems.

A problem with ``tf`` free in ``[a, b]`` and the cost ``w tf + int L dt`` is a family
``family(eps) -> AutonomousProblem`` (:mod:`flexbvp.solvers.free_time`), ``eps`` the weight of
the barriers that smooth its limits (None when it has none). The answer is found in phases,
all in the scaled time ``tau = t / tf`` in ``[0, 1]``, so that a solution of one phase is the
next phase's guess whatever its ``tf``:

1. ``fixed``: the problem at the guess ``tf = t_guess`` (at the first ``eps`` of the
   smoothing), tf held. Its Hamiltonian ``H0`` is constant along the extremal and says how
   the cost of the fixed-time optimum changes with ``tf``: ``dJ/dtf = H0``, so the total
   ``F(tf) = w tf + J(tf)`` has ``F'(t_guess) = w + H0``.
2. ``walk`` and ``release``: fixed-time solves from ``t_guess`` towards the bound that
   ``F'`` points away from (steps by factors of at most 1.5, :data:`WALK_POLICY`), until
   ``F' = w + H`` changes sign; the fixed-time problem at the secant estimate of its zero; then
   tf becomes the unknown ``p = [tf]`` with the transversality ``H(tf) + w = 0``. The
   fixed-time extremal solves the released problem exactly for the weight ``w0 = -H`` (at
   which its tf is stationary), so it is reached by a continuation in the weight from ``w0``
   to ``w``: the transversality's target ``H(tf) = -w(c)``, ``w(c)`` going from ``w0`` to
   ``w``, its first step the whole way (Newton). After the walk ``w0`` is close to ``w`` and
   that one step is all it takes; without it (the walk stalled), the steps shorten as the
   continuation's rule says. The weights move by factors when ``w0`` and ``w`` are both
   positive (``tf`` follows a power of the weight: the rest-to-rest energy optimum's ``tf ~
   w^(-1/4)``), along ``w0 + c (w - w0)`` otherwise. Why the walk: where the motion is slow,
   ``J(tf)`` is flat, ``dtf/dw = -1 / J''(tf)`` is large and Newton's first step in ``p``
   form throws tf far from the guess, where it may not converge at all; each fixed-time
   problem is as well posed as the guess's, and gives ``F'`` for free.
3. ``smoothing`` and ``polish`` (with limits): ``eps`` driven from its start to its target
   (:func:`~flexbvp.solvers.smoothing.smooth_out`) at the loose tolerance, then one solve at
   the asked tolerance with the whole node budget; tf free (as a constant state of the
   continuation's family, :func:`~flexbvp.solvers.free_time.parameters_as_states`) or held at
   the bound that phase 2 found active. The limits are released at the moderate ``eps`` of the
   smoothing's start, where the barriers keep every solve smooth, and sharpened with tf free.
4. ``bound``: ``tf`` is kept inside ``[a, b]``. When the stationary point lies beyond a bound
   (or the continuation of phase 2 carries tf past it), the answer is the fixed-time problem at
   that bound, and it is a minimum over the range only if the KKT condition holds there:
   ``F'(a) = w + H(a) >= 0`` at the lower bound, ``F'(b) = w + H(b) <= 0`` at the upper
   (its multiplier is ``|w + H|``). A bound whose sign is wrong at the smoothing's end is
   released again (the optimum moved inside as ``eps`` fell); one that stays wrong is a
   failure.

With ``t_range`` None the final time is held at ``t_guess`` throughout: phases 1 and 3 only
(with limits to smooth; without them, phase 1 alone).

**From a plan with tf free** (``start`` a :class:`Plan`: the direct method's within the
limits, :func:`flexbvp.direct.free_time.solve_direct_free_time`): phases 1 and 2 are one solve
with tf free (phase ``direct``; tf held when the plan's is at a bound) at the smoothing's first
``eps`` from its states and costate estimates; a failure there is :data:`STATUS_RELEASE`.

Every failure is a status with a message (:data:`STATUS_FIXED_TIME`, :data:`STATUS_RELEASE`,
:data:`~flexbvp.diagnostics.STATUS_LIMITS`, :data:`STATUS_BOUND`) and the last solution the
search had; ``success`` only at the end of the whole path.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..diagnostics import STATUS_LIMITS
from ..events import Note, Sink, emit
from ..solvers.api import solve_problem
from ..solvers.base import BVPSolution
from ..solvers.continuation import continuation
from ..solvers.free_time import (
    AutonomousProblem,
    ParameterMethod,
    free_final_time,
    parameters_as_states,
)
from ..solvers.settings import ContinuationSettings
from ..solvers.smoothing import SmoothingSchedule, smooth_out
from ..solvers.step_control import StepController, StepPolicy
from .free_time_parts import (
    FreeTimeResult,
    Phase,
    Plan,
    WeightPath,
    fixed_final_time,
    secant_zero,
    split_final_time,
    step_record,
    walk_step_event,
    warm_start,
)

__all__ = [
    "STATUS_BOUND",
    "STATUS_FIXED_TIME",
    "STATUS_RELEASE",
    "FreeTimeResult",
    "Phase",
    "Plan",
    "fixed_final_time",
    "solve_free_time",
]

#: The fixed-time problem at the guess did not converge: tf was never released.
STATUS_FIXED_TIME = 12
#: The continuation in the weight (phase 2) stopped short of ``w`` inside the range.
STATUS_RELEASE = 13
#: tf at a bound of the range, but the fixed-time solve there failed, or the KKT sign is wrong
#: (the bound is not a minimum over the range).
STATUS_BOUND = 14

#: The walk in tf (phase 2): short steps, so that the zero of ``w + H`` is bracketed closely
#: and the released problem's Newton starts near it.
WALK_POLICY = StepPolicy(initial_factor=1.25, max_factor=1.5, node_budget_floor=2000)
#: ``_End.bound`` of a final time that is not free at all.
_HELD = "held"
#: ``t_guess`` is at a bound when it is within this (relative) of it.
_AT_BOUND = 1e-12

Family = Callable[[float | None], AutonomousProblem]


@dataclass
class _End:
    """Where a phase left the search: a solution in ``tau``, its tf, and whether tf is free
    or held at a bound."""

    solution: BVPSolution
    t_final: float
    eps: float | None
    bound: str | None = None


class _Failed(Exception):
    """A phase that ended the search (internal: carried to :func:`solve_free_time`'s result)."""

    def __init__(self, status: int, message: str, end: _End) -> None:
        super().__init__(message)
        self.status, self.message, self.end = status, message, end


def solve_free_time(
    family: Family,
    t_guess: float,
    t_range: tuple[float, float] | None,
    weight: float,
    *,
    start: tuple[np.ndarray, np.ndarray] | Plan,
    options: ContinuationSettings | None = None,
    smoothing: SmoothingSchedule | None = None,
    events: Sink | None = None,
) -> FreeTimeResult:
    """The free-final-time optimum of ``family`` on ``tf`` in ``t_range`` (module docstring).

    Parameters
    ----------
    family : callable
        ``family(eps) -> AutonomousProblem``; called with None when ``smoothing`` is None.
    t_guess : float
        The first tf (s), inside ``t_range``.
    t_range : (float, float) or None
        ``0 < a < b``; None: tf held at ``t_guess`` (no release).
    weight : float
        ``w`` of the cost ``w tf + int L dt`` (``>= 0``).
    start : (t, y) or Plan
        A guess of the fixed-time problem at ``t_guess``: ``t`` shape (m,) from 0 to
        ``t_guess`` (s), ``y`` shape (n, m); a converged solution of it is solved again in one
        iteration. Or a plan with tf free (module docstring, "From a plan"; needs ``t_range``).
    options : ContinuationSettings, optional
        The method (a name of ``flexbvp.solvers.METHODS``), its options, ``tol``, ``max_nodes``,
        the step ``policy`` and the ``deadline`` of every solve; its schedule, scale and name
        are set per phase.
    smoothing : SmoothingSchedule, optional
        ``eps`` from ``start`` to ``target`` (phase 3); None: ``family(None)``, no smoothing.
    events : callable, optional
        Gets every continuation step and a note per phase.
    Returns
    -------
    FreeTimeResult
        Never raises for non-convergence. Raises ``ValueError`` for a malformed range, guess,
        weight or method.
    """
    held = t_range is None
    low, high = (float(t_guess),) * 2 if held else (float(v) for v in t_range)
    if not (held or (0.0 < low < high and math.isfinite(high))):
        raise ValueError(f"`t_range` must be 0 < a < b, finite, but is {t_range}.")
    if not (low <= float(t_guess) <= high and float(t_guess) > 0):
        raise ValueError(f"`t_guess` ({t_guess:g}) must lie in `t_range` [{low:g}, {high:g}].")
    if not (math.isfinite(weight) and weight >= 0.0):
        raise ValueError(f"`weight` must be a finite number >= 0, but is {weight}.")
    options = ContinuationSettings() if options is None else options
    if not isinstance(options.method, str):
        raise ValueError(f"`options.method` must be a method's name, got {options.method!r}.")
    search = _FreeTimeSearch(family, float(weight), (low, high), options, smoothing, events)
    if isinstance(start, Plan) and held:
        raise ValueError("A `Plan` start needs a `t_range`.")
    return search.run(float(t_guess), start, held)


class _FreeTimeSearch:
    """The phases of the module docstring on one family; :meth:`run` is the driver."""

    def __init__(self, family, weight, t_range, options, smoothing, events) -> None:
        self.family, self.weight, self.t_range = family, weight, t_range
        self.options, self.smoothing, self.events = options, smoothing, events
        self.phases: list[Phase] = []
        self._problems: dict = {}

    # ----------------------------------------------------------------- the driver

    def run(self, t_guess: float, start, held: bool) -> FreeTimeResult:
        plan = start if isinstance(start, Plan) else None
        if plan is None:
            t, y = (np.asarray(a, dtype=float) for a in start)
            if t.ndim != 1 or y.ndim != 2 or y.shape[1] != t.size or t.size < 2:
                raise ValueError(
                    f"`start` must be (t, y) with t shape (m,) and y shape (n, m), got "
                    f"{t.shape} and {y.shape}."
                )
            if not (abs(t[0]) <= 1e-12 * t_guess and abs(t[-1] - t_guess) <= 1e-9 * t_guess):
                raise ValueError(f"`start`: t must run from 0 to t_guess = {t_guess:g}.")
        eps = None if self.smoothing is None else self.smoothing.start
        try:
            if plan is not None:  # phases 1 and 2 in one solve (module docstring)
                end = self.from_plan(eps, plan)
            else:
                end = self.fixed(eps, t_guess, t / t_guess, y)
                if held:
                    end.bound = _HELD
                    return self.result(self.smooth(end) if self.smoothing else end, 0, "")
                end = self.release(end)
            if self.smoothing is not None:
                end = self.smooth(end)
            end = self.settle(end)
        except _Failed as failed:
            return self.result(failed.end, failed.status, failed.message)
        return self.result(end, 0, self.described(end))

    def from_plan(self, eps, plan: Plan) -> _End:
        """One solve at ``eps`` from ``plan``: tf free, or held at the bound its tf is at."""
        began = time.perf_counter()
        tau, y, side = np.asarray(plan.tau, float), np.asarray(plan.y), plan.side(self.t_range)
        if side is not None:
            bound = self.t_range[0 if side == "lower" else 1]
            found = _End(self.solve_fixed(eps, bound, tau, y, None), bound, eps, side)
        else:
            options = self.options
            bvp = parameters_as_states(free_final_time(self.problem(eps), self.weight), 1)
            z = np.vstack([y, np.full(tau.size, float(plan.t_final))])
            shared = {"tol": options.tol, "max_nodes": options.max_nodes, **options.method_options}
            solved = ParameterMethod(options.method, 1)(
                bvp, tau, z, time_limit=self.time_left(), **shared
            )
            found = _End(*split_final_time(solved), eps)
        solution = found.solution
        steps = [step_record(solution, found.t_final)]
        self.record("direct", solution.success, solution.message, found, steps, began)
        if not solution.success:
            raise _Failed(
                STATUS_RELEASE,
                "the problem with t_final free did not converge from the plan "
                f"({solution.message})",
                found,
            )
        return found  # at a bound, its KKT sign is checked at the smoothing's end (settle)

    # ----------------------------------------------------------------- the phases

    def fixed(self, eps, t_final: float, tau, y, name: str = "fixed") -> _End:
        """The problem at ``eps`` with tf held at ``t_final``, from ``(tau, y)``."""
        began = time.perf_counter()
        solution = self.solve_fixed(eps, t_final, tau, y, self.options.tol)
        end = _End(solution, t_final, eps)
        self.record(
            name, solution.success, solution.message, end, [step_record(solution, t_final)], began
        )
        if not solution.success:
            raise _Failed(
                STATUS_FIXED_TIME if name == "fixed" else STATUS_BOUND,
                f"the problem with t_final held at {t_final:.6g} s did not converge "
                f"({solution.message})",
                end,
            )
        return end

    def release(self, end: _End) -> _End:
        """Phase 2 from the fixed-time solution ``end``: tf free, or the active bound."""
        eps, tf = end.eps, end.t_final
        slope = self.stationarity(end)
        low, high = self.t_range
        # at a bound already, with F' pointing out of the range: the bound is a KKT point
        if (tf <= low * (1 + _AT_BOUND) and slope >= 0) or (
            tf >= high * (1 - _AT_BOUND) and slope <= 0
        ):
            return self.at_bound(end, "lower" if slope >= 0 else "upper")
        end = self.walk(end)
        if end.bound is not None:
            return end
        began = time.perf_counter()
        path = WeightPath(-self.hamiltonian(end)[0], self.weight)
        z = np.vstack([end.solution.y, np.full(end.solution.t.size, tf)])
        result = continuation(
            lambda q: parameters_as_states(free_final_time(self.problem(eps), path.weight(q)), 1),
            path.start,
            path.target,
            end.solution.t,
            z,
            self.parameter_settings(path.settings(self.options)),
            events=self.events,
        )
        released = (
            _End(*split_final_time(result.solution), eps) if result.parameter is not None else end
        )
        self.record("release", result.success, result.message, released, list(result.steps), began)
        side = self.outside(released.t_final)
        if side is not None:  # the stationary point, or the path to it, beyond a bound
            return self.at_bound(released, side)
        if not result.success:
            reached = (
                ""
                if result.parameter is None
                else f" (reached {path.weight(result.parameter):.4g})"
            )
            raise _Failed(
                STATUS_RELEASE,
                f"t_final could not be released: the continuation in the time weight from "
                f"{path.weight(path.start):.4g} to {self.weight:g}{reached} stopped "
                f"({result.message})",
                released,
            )
        return released

    def walk(self, end: _End) -> _End:
        """Phase 2a: fixed-time solves from ``end`` towards the bound that ``F' = w + H``
        points away from, until ``F'`` changes sign; then the fixed-time solution at the
        secant estimate of its zero. At the bound with ``F'`` of one sign all the way, the
        bound (its KKT sign holds); stalled before either, the last solution."""
        slope = self.stationarity(end)
        side = "lower" if slope > 0 else "upper"
        target = self.t_range[0 if side == "lower" else 1]
        if slope == 0.0 or end.t_final == target:
            return end
        began = time.perf_counter()
        loose = self.options.policy.loose_tol(self.options.tol)
        controller = StepController.begin(WALK_POLICY, end.t_final, target, loose)
        steps, last, last_slope = [], end, slope
        while not controller.done:
            trial = controller.next_trial()
            tau, y = warm_start(last.solution, loose, self.options.max_nodes)
            # a step's node budget, as a continuation's: a tf below what the limits allow has
            # no solution, and its Newton iterates would fill the whole budget first
            solved_on = np.size(last.solution.t)  # the last solve's own mesh, not the coarsened
            budget = WALK_POLICY.node_budget(solved_on, loose, loose, self.options.max_nodes)
            solution = self.solve_fixed(end.eps, trial.p, tau, y, loose, budget)
            steps.append(step_record(solution, trial.p))
            walk_step_event(self.events, steps, trial.factor)
            if not solution.success:
                controller = controller.reject(trial)
                if controller.stalled:
                    break
                continue
            easy = WALK_POLICY.is_easy(solution.niter, solution.nodes, np.size(tau))
            controller = controller.accept(trial, easy=easy)
            here = _End(solution, trial.p, end.eps)
            here_slope = self.stationarity(here)
            if np.sign(here_slope) != np.sign(slope):
                return self.bracketed(last, last_slope, here, here_slope, steps, began)
            last, last_slope = here, here_slope
        reached = controller.done
        message = (
            f"w + H kept its sign to the {side} bound"
            if reached
            else f"the fixed-time problem stopped converging at t_final = {last.t_final:.6g} s"
        )
        self.record("walk", reached, message, last, steps, began)
        return self.at_bound(last, side) if reached else last

    def bracketed(self, one: _End, f_one: float, other: _End, f_other: float, steps, began):
        """The walk's end: ``w + H`` changed sign between ``one`` and ``other``; the
        fixed-time problem at the secant estimate of its zero, at the asked tolerance."""
        root = secant_zero(one.t_final, f_one, other.t_final, f_other)
        near = other if abs(f_other) < abs(f_one) else one
        solution = self.solve_fixed(near.eps, root, near.solution.t, near.solution.y, None)
        steps.append(step_record(solution, root))
        walk_step_event(self.events, steps, max(root / near.t_final, near.t_final / root))
        found = _End(solution, root, near.eps) if solution.success else near
        message = (
            f"w + H changed sign between t_final = {one.t_final:.6g} and {other.t_final:.6g} s"
        )
        self.record("walk", True, message, found, steps, began)
        return found

    def solve_fixed(
        self, eps, t_final: float, tau, y, tol: float | None, max_nodes: int | None = None
    ) -> BVPSolution:
        """One solve of the problem at ``eps`` with tf held at ``t_final`` (to ``tol`` on at
        most ``max_nodes``, default the asked ones)."""
        tol = self.options.tol if tol is None else tol
        max_nodes = self.options.max_nodes if max_nodes is None else max_nodes
        return solve_problem(
            fixed_final_time(self.problem(eps), t_final),
            tau,
            y,
            method=self.options.method,
            tol=tol,
            max_nodes=max_nodes,
            time_limit=self.time_left(),
            **dict(self.options.method_options),
        )

    def at_bound(self, end: _End, side: str) -> _End:
        """The fixed-time problem at the bound ``side`` from ``end``, and its KKT sign."""
        bound = self.t_range[0 if side == "lower" else 1]
        held = self.fixed(end.eps, bound, end.solution.t, end.solution.y, name="bound")
        held.bound = side
        if not self.kkt_holds(held):
            raise _Failed(STATUS_BOUND, self.kkt_failure(held), held)
        return held

    def smooth(self, end: _End) -> _End:
        """Phase 3: ``eps`` to the smoothing's target, tf free or held at ``end.bound``."""
        began = time.perf_counter()
        schedule = self.smoothing
        w = self.weight
        # to the target at the loose tolerance, then one solve at the asked one (polish): the
        # continuation's last step would otherwise sharpen eps and the tolerance at once, on
        # a step's node budget, where the limits' layers want many more nodes
        loose = self.options.loosened()
        if end.bound is None:
            z = np.vstack([end.solution.y, np.full(end.solution.t.size, end.t_final)])
            result = smooth_out(
                lambda eps: parameters_as_states(free_final_time(self.problem(eps), w), 1),
                schedule,
                end.solution.t,
                z,
                self.parameter_settings(loose),
                events=self.events,
            )
            solution, tf = split_final_time(result.solution)
        else:
            tf = end.t_final
            result = smooth_out(
                lambda eps: fixed_final_time(self.problem(eps), tf),
                schedule,
                end.solution.t,
                end.solution.y,
                loose,
                events=self.events,
            )
            solution = result.solution
        reached = result.reached if result.reached is not None else schedule.start
        smoothed = _End(solution, tf, reached, end.bound)
        self.record(
            "smoothing",
            result.success,
            result.message,
            smoothed,
            list(result.continuation.steps),
            began,
        )
        if not result.success:
            raise _Failed(
                STATUS_LIMITS,
                f"the smoothing of the limits stopped at eps = {reached:.3g} before its target "
                f"{schedule.target:g} ({result.message})",
                smoothed if result.reached is not None else end,
            )
        return self.polish(smoothed) if loose.tol > self.options.tol else smoothed

    def polish(self, end: _End) -> _End:
        """The smoothing's end solved again at the asked tolerance, with the whole node
        budget: tf free (in ``p`` form) or held."""
        began = time.perf_counter()
        options, problem = self.options, self.problem(end.eps)
        shared = {"tol": options.tol, "max_nodes": options.max_nodes, **options.method_options}
        t, y = end.solution.t, end.solution.y
        if end.bound is None:
            bvp = parameters_as_states(free_final_time(problem, self.weight), 1)
            z = np.vstack([y, np.full(np.size(t), end.t_final)])
            solution, tf = split_final_time(ParameterMethod(options.method, 1)(bvp, t, z, **shared))
        else:
            solution, tf = self.solve_fixed(end.eps, end.t_final, t, y, None), end.t_final
        polished = _End(solution, tf, end.eps, end.bound)
        steps = [step_record(solution, end.eps)]
        self.record("polish", solution.success, solution.message, polished, steps, began)
        if not solution.success:
            raise _Failed(
                STATUS_LIMITS,
                f"the smoothing of the limits reached eps = {end.eps:g} at the loose tolerance "
                f"{self.options.loosened().tol:g}, but the solve there at tol = {options.tol:g} "
                f"did not converge ({solution.message})",
                end,
            )
        return polished

    def settle(self, end: _End) -> _End:
        """Phase 4 at the last ``eps``: a free tf inside the range, a bound with its KKT sign
        (released once more when the sign turned as ``eps`` fell)."""
        if end.bound is None:
            side = self.outside(end.t_final)
            return end if side is None else self.at_bound(end, side)
        if self.kkt_holds(end):
            return end
        emit(self.events, Note(f"t_final: {self.kkt_failure(end)}; released again"))
        # free again from the bound: inside the range, or at a bound whose sign holds
        return self.release(_End(end.solution, end.t_final, end.eps))

    # ----------------------------------------------------------------- what they share

    def problem(self, eps) -> AutonomousProblem:
        if eps not in self._problems:
            self._problems = {eps: self.family(eps)}  # the last one only: a family may be large
        return self._problems[eps]

    def hamiltonian(self, end: _End) -> tuple[float, float]:
        """``H(tf)`` and ``max |H - H(tf)|`` over the mesh of ``end``."""
        H, _ = self.problem(end.eps).hamiltonian(np.asarray(end.solution.y, dtype=float))
        H = np.asarray(H, dtype=float)
        return float(H[-1]), float(np.max(np.abs(H - H[-1])))

    def stationarity(self, end: _End) -> float:
        """``F'(tf) = w + H(tf)``."""
        return self.weight + self.hamiltonian(end)[0]

    def kkt_holds(self, end: _End) -> bool:
        if end.bound == _HELD:
            return True
        slope = self.stationarity(end)
        return slope >= 0.0 if end.bound == "lower" else slope <= 0.0

    def kkt_failure(self, end: _End) -> str:
        slope = self.stationarity(end)
        wanted = ">= 0" if end.bound == "lower" else "<= 0"
        return (
            f"t_final at the {end.bound} bound {end.t_final:.6g} s of t_final_range is not a "
            f"minimum over the range: w + H(t_final) = {slope:.4g}, where it must be {wanted}"
        )

    def outside(self, tf: float) -> str | None:
        low, high = self.t_range
        return "lower" if tf < low else "upper" if tf > high else None

    def time_left(self) -> float | None:
        deadline = self.options.deadline
        return None if deadline is None else max(deadline - time.perf_counter(), 1e-3)

    def parameter_settings(self, settings: ContinuationSettings) -> ContinuationSettings:
        """``settings`` for a family in ``z = [y; tf]``: each solve in ``p`` form, unscaled
        (collocation takes no component scale together with ``p``)."""
        return settings.replace(
            method=ParameterMethod(self.options.method, 1), scale=None, fallback_options=None
        )

    def record(self, name, success, message, end: _End, steps, began) -> None:
        elapsed = time.perf_counter() - began
        phase = Phase(name, bool(success), str(message), end.t_final, end.eps, steps, elapsed)
        self.phases.append(phase)
        state = "converged" if success else "stopped"
        emit(self.events, Note(f"t_final, {name}: {state} at t_final = {end.t_final:.6g} s"))

    def described(self, end: _End) -> str:
        if end.bound == _HELD:
            return f"t_final = {end.t_final:.6g} s, given"
        if end.bound is None:
            return f"t_final = {end.t_final:.6g} s, free inside t_final_range"
        return (
            f"t_final = {end.t_final:.6g} s, at the {end.bound} bound of t_final_range "
            f"(w + H(t_final) = {self.stationarity(end):.4g}: the optimum lies beyond it)"
        )

    def result(self, end: _End, status: int, message: str) -> FreeTimeResult:
        solution = end.solution
        try:
            H, spread = self.hamiltonian(end)
        except (ValueError, FloatingPointError, ArithmeticError):
            H, spread = float("nan"), float("nan")
        success = status == 0 and bool(solution.success)
        if not success:
            solution.success = False
            if status != 0:
                solution.status = status
            solution.message = message
        return FreeTimeResult(
            success=success,
            status=0 if success else (status or solution.status or STATUS_RELEASE),
            message=message or self.described(end),
            t_final=float(end.t_final),
            bound=None if end.bound == _HELD else end.bound,
            stationarity=self.weight + H,
            hamiltonian_spread=spread,
            solution=solution,
            eps=end.eps,
            phases=self.phases,
            weight=self.weight,
            t_range=self.t_range,
        )
