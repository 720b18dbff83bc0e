"""The search of a problem with limits: from the unconstrained optimum to the limited one.

The limits are smoothed by barriers weighted by ``eps`` (:mod:`flexbvp.ocp.limits`); the
constrained extremal is the limit ``eps -> 0`` (docs/solver.md, "Limits and free final time:
the design"). The path:

1. the problem without limits, solved as every problem is (:func:`flexbvp.solve`'s search);
2. when its optimum keeps every limit, it is the limited problem's optimum too (it is feasible
   and optimal for a larger set of motions), returned unchanged;
3. otherwise, the limited problem at a moderate ``eps`` (:data:`EPS_START`), by one of two
   ways (:data:`START`):

   - ``"direct"``: the direct transcription with the limits as inequalities
     (:func:`flexbvp.direct.solve_direct` with ``limits``, an interior point) on a uniform
     mesh (:data:`DIRECT_INTERVALS`), from the unconstrained optimum; its plan keeps every
     limit at every node, and it and its costate estimates warm-start one solve of the limited
     problem at the asked limits; where that solve fails, the direct optimum on a mesh
     :data:`DIRECT_REFINEMENT` times finer, from that plan, warm-starts one more. Where those
     solves fail, the same start at looser limits and the limits moved from there to the
     asked ones (:mod:`.looser_start`); where the direct method or that fails too, the
     continuation below follows;
   - ``"walk"``: a continuation in the limits themselves, from just beyond what the
     unconstrained optimum reached down to the asked values, warm-started from it.

   With ``solver.homotopy`` on limits (``limits.torque[0]``), the listed limits start at their
   ``from`` values instead (:class:`LimitHomotopy`) and move linearly to the asked ones, reached
   first, like the asked values, from beyond the unconstrained optimum when it goes past them;
4. then :func:`~flexbvp.solvers.smoothing.smooth_out` in ``eps`` down to :data:`EPS_TARGET`.

A continuation that stopped short (the limits not reached, or ``eps`` not driven to its
target), or a plan that leaves a limit, is a failure: the result is the last plan solved (at
the tightest limits, or the smallest ``eps``, reached), with
:data:`~flexbvp.diagnostics.STATUS_LIMITS` and a message naming the limits. The least-violating
plan takes the place of one at the tightest limits where it is found (:mod:`.least_violation`).
"""

from __future__ import annotations

import dataclasses
import time
from collections.abc import Callable

import numpy as np

from ..config.paths import field_path
from ..config.schema import Limits
from ..diagnostics import STATUS_LIMITS
from ..direct import solve_direct, uniform_mesh
from ..events import Note, Sink, emit, note_sink
from ..limits.activity import KIND_UNITS
from ..ocp.limits import LimitedProblem, LimitItem
from ..options import SolveOptions
from ..planner import Planning, build
from ..solution import Solution, SolverStats
from ..solvers.continuation import continuation
from ..solvers.smoothing import SmoothingSchedule, smooth_out
from .direct_answer import direct_plan_answer
from .homotopy import HOMOTOPY_POLICY
from .least_violation import elastic_plan
from .limit_homotopy import START_MARGIN, LimitHomotopy, between_items
from .limit_records import barrier_share, reached, solved_limits, step_dict
from .looser_start import start_from_looser_limits
from .smoothing_end import EPS_TARGET, SMOOTHING_RESUMES, smoothed_to_target

#: The barriers' weight while the limits are moved (dimensionless: times the unconstrained
#: optimum's cost per second). Where the smoothing ends (EPS_TARGET, EPS_STATE_TARGET) is
#: :mod:`.smoothing_end`'s, for every search that smooths.
EPS_START = 1e-2
#: How step 3 of the module docstring starts: ``"direct"`` (the limited direct optimum, the walk
#: in the limits where it fails) or ``"walk"`` (the walk alone); measured by
#: ``benchmarks/bench_limited_start.py`` (benchmarks/results/limited_start.md).
START = "direct"
#: The direct start's mesh: uniform, of this many intervals (a start, refined by the indirect
#: solves: the unconstrained optimum's own mesh, refined to the tolerance, is far finer and
#: dearer).
DIRECT_INTERVALS = 200
#: Where the indirect solve from the direct plan fails, the direct optimum once more on a mesh
#: this many times finer, from that plan, and the indirect solve from it. On problem 1 under
#: ``|w_2(L_2)| <= 0.02`` m the plan on 200 intervals (cost 0.003574) is an optimum of that
#: transcription only: from it the one on 400 intervals descends to 0.0033142 (CasADi:
#: 0.0033110), and the indirect solve from it needs 797 nodes where the one from the coarse
#: plan ran past its budget of 1005 (it needs 2248: docs/solver.md, "The direct start of the
#: limited search").
DIRECT_REFINEMENT = 2
#: How far a state limit may be left, in parts of its size (the interpolant between the
#: nodes, the penalty's last digits): a plan beyond it is a failure.
STATE_TOLERANCE = 1e-4


def solve_with_limits(
    problem,
    options: SolveOptions,
    events: Sink | None,
    solve_free: Callable[[object], Solution],
    planning: Planning | None = None,
) -> Solution:
    """The answer to ``problem`` (with ``problem.limits.any``), ``solve_free(problem)`` being
    the search of a problem without limits; ``planning``, when given, is ``build(problem)``
    already at hand (not rebuilt)."""
    began = time.perf_counter()
    homotopy = problem.solver.homotopy
    if homotopy is not None and not all(is_limit(f.path) for f in homotopy.fields):
        homotopy = None  # a homotopy in other fields: the problem without limits takes it
    free_problem = dataclasses.replace(problem, limits=Limits())
    if homotopy is not None:
        free_problem = dataclasses.replace(
            free_problem, solver=dataclasses.replace(problem.solver, homotopy=None)
        )
    free = solve_free(free_problem)
    if planning is None:
        planning = build(problem, note_sink(events))
    free.problem = problem
    free.smoothing = None
    if not free.success:
        free.message = (
            f"{free.message} (the problem without limits did not converge, so the limits "
            "were not applied)"
        )
        return free
    ocp: LimitedProblem = planning.ocp
    excess = {item: item.excess(values) for item, values in reached(ocp.items, free).items()}
    over = {item: value for item, value in excess.items() if value >= 0}
    if not over:
        kept = "every limit holds on the optimum without limits: it is the optimum with them"
        if homotopy is not None:
            kept += " (the homotopy in the limits was not needed)"
        emit(events, Note(f"limits: {kept}"))
        free.diagnostics = dataclasses.replace(
            free.diagnostics, notes=(*free.diagnostics.notes, kept)
        )
        return free
    named = ", ".join(f"{item.label} (by {value:.4g})" for item, value in over.items())
    emit(events, Note(f"limits: the optimum without limits goes beyond {named}"))
    path = _LimitedPath(planning, options, events, began, free.cost["total"] / ocp.t_final)
    if homotopy is None:
        # the continuations' parameter at the asked limits: 1 from the direct start and the
        # walk, 2 from the looser limits (p = 1 + s) and the homotopy
        moved, done = None, 1.0
        if START == "direct" and not problem.task.t_final_free:
            moved = path.start_from_direct(free)
            if moved is not None and not _arrived(moved, 1.0):
                # a direct plan within the limits, but no indirect solve from it
                looser = start_from_looser_limits(path, free, over)
                if looser is not None:
                    moved, done = looser, 2.0
        if not _arrived(moved, done):
            moved, done = path.move(free, over), 1.0
    else:
        moved = path.move_by_homotopy(free, over, LimitHomotopy(ocp.items, homotopy, over))
        done = 2.0
    if not _arrived(moved, done):
        return path.stopped_moving(moved)
    return _checked(ocp.items, path.smooth(moved.solution))


def _arrived(moved, at: float) -> bool:
    """Whether a continuation's result ``moved`` reached the asked limits, its parameter
    ``at``."""
    return moved is not None and moved.success and moved.parameter == at


def _checked(items, solution: Solution) -> Solution:
    """``solution``, a failure if it leaves a limit (:func:`_beyond`)."""
    beyond = _beyond(items, solution) if solution.success else {}
    if beyond:
        failed(
            solution,
            "the plan leaves "
            + ", ".join(
                f"{item.label} by {value:.3g} ({value / item.size:.2g} of its size)"
                for item, value in beyond.items()
            ),
        )
    return solution


def failed(solution: Solution, message: str) -> None:
    """``solution`` marked as a failure of the limits (:data:`STATUS_LIMITS`) with ``message``,
    its diagnostics' warning restated (they were drawn up with the solve's own message)."""
    said = f"the solver did not converge: {solution.message}"
    solution.success, solution.status, solution.message = False, STATUS_LIMITS, message
    warnings = [w for w in solution.diagnostics.warnings if w != said]
    warnings.append(f"the solver did not converge: {message}")
    solution.diagnostics = dataclasses.replace(solution.diagnostics, warnings=tuple(warnings))


def solve_limits_from_plan(
    problem, options: SolveOptions, events: Sink | None, plan, smoothing: dict
) -> Solution:
    """``problem`` (with limits) from a plan of the same problem at other limits: a sweep's
    neighbour, whose problem differs from this one only in the limits' values.

    ``plan`` is the neighbour's ``(t, y)`` and ``smoothing`` its record (``Solution.smoothing``,
    ``summary.json["limits"]["smoothing"]``), the smoothing driven to its end. The problem without
    limits is then the neighbour's too, and so is the barriers' ``cost_scale``: with no problem
    without limits solved, the limits move linearly from the neighbour's ``solved_limits`` to
    the asked ones at ``eps`` = :data:`EPS_START`, each step warm-started (the first from the
    neighbour's plan at the end of its smoothing), then ``eps`` is driven to its target as in
    :func:`solve_with_limits`, and the result checked as there.
    """
    began = time.perf_counter()
    planning = build(problem, note_sink(events))
    ocp: LimitedProblem = planning.ocp
    path = _LimitedPath(planning, options, events, began, float(smoothing["cost_scale"]))
    solved = smoothing.get("solved_limits") or {}
    start = tuple(
        dataclasses.replace(item, lower=_side(lower, item.lower), upper=_side(upper, item.upper))
        for item, (lower, upper) in (
            (item, solved.get(item.label, (item.lower, item.upper))) for item in ocp.items
        )
    )
    moved = path.move_from(plan, start)
    if not (moved.success and moved.parameter == 2.0):
        return path.stopped_moving(moved)
    return _checked(ocp.items, path.smooth(moved.solution))


def _side(recorded, asked: float) -> float:
    """A side of a recorded bound (None: open), as the limit's item holds it."""
    if recorded is None:
        return -np.inf if asked < 0 else np.inf
    return float(recorded)


class _LimitedPath:
    """Steps 3 and 4 of the module docstring on one planning of the limited problem."""

    def __init__(self, planning: Planning, options, events, began: float, cost_scale: float):
        self.planning, self.options, self.events, self.began = planning, options, events, began
        self.items = planning.ocp.items
        self.base = planning.ocp.at(eps=EPS_START, cost_scale=cost_scale)
        deadline = None if options.time_limit is None else began + options.time_limit
        self.settings = options.continuation_settings(1.0, deadline).replace(
            schedule="auto", name="limits"
        )
        self.widening: dict[LimitItem, float] = {}
        self.steps: list = []
        # the limits at the continuation's parameter, of the leg that runs (or ran last)
        self.leg_items: Callable[[float], tuple[LimitItem, ...]] = self.items_at
        self.leg_start = 1.0

    def at_limits(self, items: tuple[LimitItem, ...]) -> _LimitedPath:
        """A path like this one (its barriers' scale, options, events, clock) at ``items``."""
        planning = dataclasses.replace(self.planning, ocp=self.planning.ocp.at(items=items))
        return _LimitedPath(planning, self.options, self.events, self.began, self.base.cost_scale)

    def planned(self, limited: LimitedProblem) -> Planning:
        return dataclasses.replace(self.planning, ocp=limited)

    def items_at(self, p: float) -> tuple[LimitItem, ...]:
        """The limits at continuation parameter ``p``: each one the free optimum went beyond
        widened by ``min(p, its start)``, the others at the move's target."""
        return tuple(
            item.widened(min(p, self.widening[item])) if item in self.widening else item
            for item in self.target
        )

    def move(self, free: Solution, over: dict[LimitItem, float], target=None):
        """The continuation in the limits at ``EPS_START``, from beyond what ``free`` reached
        (by ``START_MARGIN`` of the excess) down to ``target`` (default: the asked limits),
        at ``p = 1``."""
        self.target = self.items if target is None else target
        self.widening = {
            item: 1.0 + (1.0 + START_MARGIN) * value / item.size for item, value in over.items()
        }
        self.leg_items, self.leg_start = self.items_at, max(self.widening.values())
        return self._continue(free.mesh, free.y_mesh, 1.0, "limits")

    def start_from_direct(self, free: Solution):
        """The limited problem at ``EPS_START`` and the asked limits (``p = 1``), in one solve
        from the direct method's optimum within them (started from ``free``); None when the
        direct method does not converge."""
        ocp = self.planning.ocp
        t = uniform_mesh(ocp.t_final, DIRECT_INTERVALS)
        x = free.y(t)[: ocp.layout.N]
        direct = solve_direct(ocp, t, x, free.evaluate(t)["u"], limits=self.items)
        emit(
            self.events,
            Note(
                f"limits: the direct method within the limits on {t.size} nodes: "
                f"{direct.message}, cost {direct.cost:.8g}, {direct.iterations} iterations"
            ),
        )
        if not direct.success:
            return None
        return self.from_direct(direct)

    def from_direct(self, direct):
        """The limited problem at ``EPS_START`` and this path's limits (``p = 1``), in one solve
        from the direct plan ``direct`` within them (:meth:`_solve_from_direct`); where that
        fails, once more from the direct optimum on a mesh :data:`DIRECT_REFINEMENT` times
        finer, started from ``direct``: a coarse mesh's plan under a state limit can be an
        optimum of its transcription only (docs/solver.md, "The direct start of the limited
        search")."""
        moved = self._solve_from_direct(direct)
        if moved.success:
            return moved
        refined = self._refined_direct(direct)
        if refined is None:
            return moved
        if not refined.success:
            why = f"the direct method on {refined.t.size} nodes from it: {refined.message}"
            return dataclasses.replace(moved, message=f"{moved.message}; {why}")
        again = self._solve_from_direct(refined)
        if again.success:
            return again
        # the failure from the plan given, with the refinement's after it
        why = f"nor from the direct optimum on {refined.t.size} nodes: {again.message}"
        return dataclasses.replace(moved, message=f"{moved.message}; {why}")

    def _refined_direct(self, direct):
        """The direct optimum within this path's limits on a uniform mesh of
        :data:`DIRECT_REFINEMENT` times the intervals of ``direct``'s, started from its plan
        (interpolated linearly); None when the deadline has passed."""
        deadline = self.settings.deadline
        if deadline is not None and time.perf_counter() >= deadline:
            return None
        ocp = self.planning.ocp
        t = uniform_mesh(ocp.t_final, DIRECT_REFINEMENT * (direct.t.size - 1))
        x, u = (np.array([np.interp(t, direct.t, row) for row in z]) for z in (direct.x, direct.u))
        refined = solve_direct(ocp, t, x, u, limits=self.items)
        emit(
            self.events,
            Note(
                f"limits: the direct method within the limits on {t.size} nodes, from its plan "
                f"on {direct.t.size}: {refined.message}, cost {refined.cost:.8g}, "
                f"{refined.iterations} iterations"
            ),
        )
        return refined

    def _solve_from_direct(self, direct):
        """One solve from the direct plan ``direct``, on a continuation step's node budget at
        the loose tolerance (without one, a plan from which the junctions are not found
        refines to the node limit: docs/solver.md, "The direct start of the limited search")."""
        self.leg_items, self.leg_start = (lambda p: self.items), 1.0
        t, y = direct.bvp_guess()
        loose = self.settings.loosened()
        budget = loose.policy.node_budget(t.size, loose.tol, loose.tol, loose.max_nodes)
        solving = f"the indirect solve from the direct plan at eps = {EPS_START:g}"
        emit(self.events, Note(f"limits: {solving} (at most {budget} nodes)"))
        moved = self._continue(t, y, 1.0, "direct", schedule="off", start_nodes=budget)
        if not moved.success:
            emit(self.events, Note(f"limits: {solving} did not converge: {moved.message}"))
        return moved

    def move_by_homotopy(self, free: Solution, over, homotopy: LimitHomotopy):
        """``solver.homotopy`` on limits: to its start limits (by :meth:`move`, when ``free``
        goes beyond them), then linearly in ``s`` to the asked ones, at ``p = 1 + s``."""
        start = homotopy.items_at(0.0)
        beyond = {
            item: value
            for item, value in (
                (item, item.excess(values)) for item, values in reached(start, free).items()
            )
            if value >= 0
        }
        t, y = free.mesh, free.y_mesh
        if beyond:
            emit(self.events, Note(f"limits: to the homotopy's start, {homotopy.describe(0.0)}"))
            first = self.move(free, beyond, target=start)
            if not (first.success and first.parameter == 1.0):
                return first
            t, y = first.solution.t, first.solution.y
        self.leg_items, self.leg_start = (lambda p: homotopy.items_at(p - 1.0)), 1.0
        steps = homotopy.steps
        schedule = "auto" if steps == "auto" else tuple(1.0 + k / steps for k in range(1, steps))
        emit(self.events, Note(f"limits: homotopy from {homotopy.describe(0.0)}"))
        return self._continue(t, y, 2.0, "homotopy", schedule=schedule, policy=HOMOTOPY_POLICY)

    def _continue(self, t, y, end: float, phase: str, **settings):
        moved = continuation(
            lambda p: self.planned(self.base.at(items=self.leg_items(p))).bvp(1.0),
            self.leg_start,
            end,
            t,
            y,
            # only a way to the smoothing's start: solved to the loose tolerance
            self.settings.loosened().replace(**settings),
            events=self.events,
        )
        self.steps += [(phase, step) for step in moved.steps]
        return moved

    def stopped_moving(self, moved) -> Solution:
        """The answer when the limits could not be moved to the asked values: the plan at the
        least-violating limits (:meth:`least_violating`), or where that cannot be found, the
        plan at the tightest limits reached."""
        tightest = self._tightest_reached(moved)
        found, failure = self.least_violating(tightest)
        if found is not None:
            return found
        failed(
            tightest,
            f"{tightest.message}; no least-violating plan was found ({failure}), so the plan "
            "written is the one at the tightest limits reached",
        )
        tightest.smoothing["plan"] = {"kind": "tightest-reached", "failure": failure}
        return tightest

    def least_violating(self, tightest: Solution) -> tuple[Solution | None, str | None]:
        """The limited problem at the least-violating limits (:mod:`.least_violation`), from
        the plan ``tightest`` at the tightest limits reached: ``(solution, None)`` (the direct
        plan where the indirect solve fails), or ``(None, why not)``."""
        outcome = elastic_plan(
            self.planning.ocp, self.items, tightest, DIRECT_INTERVALS, self.settings.deadline
        )
        if outcome.failure is not None:
            return None, outcome.failure
        relaxation = outcome.relaxation
        method = {"least-peak": "its least-peak plan", "l1": "its elastic mode"}[relaxation.sense]
        found = f"the direct method, {method}" + (
            f": {relaxation.describe(KIND_UNITS)}" if relaxation.any else " keeps every limit"
        )
        emit(self.events, Note(f"limits: {found}, cost {outcome.direct.cost:.8g}"))
        if outcome.is_least_peak_plan:  # no optimum at the relaxed limits: that plan, written
            steps = [step_dict(phase, step) for phase, step in self.steps]
            return direct_plan_answer(self, outcome, steps, outcome.direct_failure), None
        path = self.at_limits(relaxation.relaxed)
        path.steps = list(self.steps)

        def direct_plan(why: str) -> Solution:  # step 3 failed: step 2's plan itself
            steps = [step_dict(phase, step) for phase, step in path.steps]
            return direct_plan_answer(self, outcome, steps, f"the indirect solve from it {why}")

        moved = path.from_direct(outcome.direct)
        if not (moved.success and moved.parameter == 1.0):
            return direct_plan(f"did not converge: {moved.message}"), None
        solution = _checked(relaxation.relaxed, path.smooth(moved.solution))
        if not solution.success:
            return direct_plan(f"failed: {solution.message}"), None
        solution.smoothing["plan"] = relaxation.record()
        if relaxation.any:
            failed(
                solution,
                f"the limits cannot be met: {relaxation.describe(KIND_UNITS)}; the plan written "
                "is the optimum at those least-violating limits",
            )
        return solution, None

    def _tightest_reached(self, moved) -> Solution:
        """The plan the move stopped at, a failure that says how far it is from the asked
        limits."""
        p = moved.parameter
        at = self.leg_items(p if p is not None else self.leg_start)
        where = ", ".join(
            f"{item.label} [{m.lower:.6g}, {m.upper:.6g}]"
            for item, m in zip(self.items, at, strict=True)
        )
        solution = self._result(
            self.base.at(items=at),
            moved.solution,
            # the smoothing never started: the limits were not reached
            {**self._record(None), "steps": 0},
            False,
            f"the limits could not be moved to the asked values (the last reached: {where}); "
            "they may be too tight to be met",
        )
        # the plan kept is the one at the tightest limits reached: say how far it is from the
        # asked ones, limit by limit
        excess = {
            item: item.excess(values) for item, values in reached(self.items, solution).items()
        }
        beyond = ", ".join(
            f"{item.label} by {value:.4g} ({value / item.size:.3g} of its size)"
            for item, value in excess.items()
            if value > 0
        )
        if beyond:
            failed(
                solution,
                f"{solution.message}; the plan kept, at the tightest limits reached, leaves "
                f"{beyond}",
            )
        return solution

    def move_from(self, plan, start: tuple[LimitItem, ...]):
        """The continuation in the limits at ``EPS_START`` from ``start`` to the asked ones,
        linearly in ``s`` (``p = 1 + s``), from ``plan`` (``(t, y)``): a plan of the same
        problem at the limits ``start`` (:func:`solve_limits_from_plan`)."""
        self.leg_items, self.leg_start = (lambda p: between_items(start, self.items, p - 1.0)), 1.0
        return self._continue(*plan, 2.0, "homotopy", policy=HOMOTOPY_POLICY)

    def smooth(self, guess) -> Solution:
        """``smooth_out`` in ``eps`` from ``EPS_START`` to its target at the asked limits
        (:func:`~.smoothing_end.smoothed_to_target`: ``EPS_STATE_TARGET`` under a state limit,
        else ``EPS_TARGET``, made again to ``EPS_TARGET`` where the deeper one is not reached)."""
        limited = self.base.at(items=self.items)

        def smooth_to(target: float) -> tuple[Solution, str | None, float | None]:
            smoothing = self._smooth_out(limited, guess.t, guess.y, target)
            solution = self._smoothed(limited, smoothing, target)
            short = None if solution.success else smoothing.message
            return solution, short, smoothing.deepest

        return smoothed_to_target(limited, smooth_to, self.events)

    def _smooth_out(self, limited, t, y, target: float):
        smoothing = smooth_out(
            lambda eps: self.planned(limited.at(eps=eps)).bvp(1.0),
            SmoothingSchedule(EPS_START, target, name="eps", resumes=SMOOTHING_RESUMES),
            t,
            y,
            self.settings,
            events=self.events,
        )
        self.steps += [("eps", step) for step in smoothing.continuation.steps]
        return smoothing

    def _smoothed(self, limited, smoothing, target: float) -> Solution:
        """The :class:`Solution` of a smoothing toward ``target``; a failure says where it
        stopped."""
        reached_eps = smoothing.reached
        record = {
            **self._record(reached_eps, target),
            "steps": sum(phase == "eps" for phase, _ in self.steps),
        }
        stopped = reached_eps if reached_eps is not None else EPS_START
        failure = f"the smoothing of the limits {', '.join(i.label for i in self.items)} " + (
            f"reached its target eps = {target:g}, but not to the tolerance: {smoothing.message}"
            if reached_eps == target and not smoothing.polished
            else f"stopped at eps = {stopped:.3g} before its target {target:g}: the plan "
            "does not meet the limits' optimality conditions"
        )
        return self._result(
            limited.at(eps=stopped), smoothing.solution, record, smoothing.success, failure
        )

    @staticmethod
    def _record(reached_eps: float | None, target: float = EPS_TARGET) -> dict:
        return {
            "parameter": "eps",
            "start": EPS_START,
            "target": target,
            "reached": reached_eps,
        }

    def _result(self, limited, bvp_solution, smoothing, success, failure) -> Solution:
        """The :class:`Solution` of the path: a failure keeps its plan, and says why."""
        bvp_solution.success = bool(success and bvp_solution.success)
        if not bvp_solution.success:
            bvp_solution.status = STATUS_LIMITS
            bvp_solution.message = failure
        steps = self.steps
        stats = SolverStats(
            method=self.settings.method if isinstance(self.settings.method, str) else "custom",
            time_s=time.perf_counter() - self.began,
            nodes=int(np.size(bvp_solution.t)),
            iterations=int(sum(step.niter for _, step in steps)),
            max_residual=float(getattr(bvp_solution, "max_residual", np.nan)),
            continuation_steps=len(steps),
            steps=[step_dict(phase, step) for phase, step in steps],
        )
        solution = Solution(self.planned(limited), bvp_solution, stats)
        solution.smoothing = {
            **smoothing,
            # what rebuilds the plan's control law: the barriers' weight is eps * cost_scale,
            # and the limits it solves (wider than asked when the move stopped short)
            "cost_scale": limited.cost_scale,
            "solved_limits": solved_limits(limited.items),
            # the barriers' and penalties' part of the smoothed cost (not in solution.cost)
            "barrier_cost": barrier_share(limited, bvp_solution),
        }
        return solution


def is_limit(path: str) -> bool:
    """Whether a homotopy's field ``path`` names a limit (``limits.torque[0]``)."""
    return field_path(path)[0] == "limits"


def _beyond(items, solution: Solution) -> dict[LimitItem, float]:
    """The limits that ``solution`` leaves, with how far: a torque or acceleration limit by
    more than round-off, a state limit by more than :data:`STATE_TOLERANCE` of its size."""
    out = {}
    for item, values in reached(items, solution).items():
        allowed = (STATE_TOLERANCE if item.row is not None else 1e-12) * item.size
        excess = item.excess(values)
        if not excess <= allowed:
            out[item] = excess
    return out
