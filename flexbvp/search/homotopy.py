"""Homotopy in any numeric field of a problem: reach the asked problem from one that solves.

Continuation in the control weight R (:func:`flexbvp.solve`) is one path into the arm's
non-convex boundary problem. When it fails on the problem asked -- a payload, a softer link, a
longer motion -- it often succeeds on a neighbour (no payload, the paper's stiffness), and that
neighbour's solution is a good first guess for a problem a little nearer the one asked. This
module walks that chain:

:class:`HomotopyPath`
    The family ``problem_at(s)``, ``s`` in [0, 1]: at ``s = 0`` every listed field has its start
    value, at ``s = 1`` the asked one, in between each field is interpolated -- geometrically
    when both ends are positive and differ by more than a factor :data:`GEOMETRIC_ABOVE` (a
    stiffness from 71e9 to 21e9 Pa walks in equal ratios), linearly otherwise (a payload from 0).
    Every ``problem_at(s)`` is validated as a problem file is (docs/problem-file.md).
:func:`solve_by_homotopy`
    Solves ``problem_at(0)`` by the search (:func:`flexbvp.search.loop.search`), then
    continues in ``s`` from 0 to 1 at each problem's own R, warm-starting each step from the last
    one, by :func:`flexbvp.solvers.continuation.continuation`.

The fields are real numbers of the problem; the whole numbers (``modes``, ``elements``,
``redundant_joints``) set the state layout and cannot be continued in, so every ``problem_at(s)``
has the start problem's layout and a solution of one is a first guess for the next. A start value
may change the arm's *structure* -- the terms its generated code has, e.g. no payload at all when
the asked payload is not zero; the layout is the same and the homotopy still works, and
:attr:`HomotopyPath.notes` says so.

``task.t_final`` may be a field: the continuation's problems are then posed in the time
``tau = t * t_final(1) / t_final(s)`` on the asked interval ``[0, t_final(1)]``, so that all of
them share one interval and the last one, at ``s = 1``, is the asked problem itself.
"""

from __future__ import annotations

import math
import time
from collections import OrderedDict
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, fields, replace

import numpy as np

from ..config.schema import Homotopy, HomotopyField, Problem
from ..config.validation import field_value, parse_problem, with_field_values
from ..events import Event, Sink, Step, fan_out, log_event, note_sink, text_sink
from ..exceptions import ConfigError
from ..model.links import link_properties
from ..model.structure import arm_structure
from ..options import SolveOptions
from ..planner import Planning, build
from ..solution import Solution, SolverStats
from ..solvers import BVP
from ..solvers.continuation import (
    ContinuationResult,
    StepGuard,
    StepRecord,
    auto_scale,
    continuation,
)
from ..solvers.step_control import StepPolicy
from .loop import search

__all__ = [
    "GEOMETRIC_ABOVE",
    "HOMOTOPY_POLICY",
    "NODES_PER_START_NODE",
    "HomotopyPath",
    "solve_by_homotopy",
]

#: A positive field whose two ends differ by more than this factor is interpolated
#: geometrically (equal ratios per unit of ``s``); any other linearly.
GEOMETRIC_ABOVE = 10.0

#: The step rule in ``p = 1 + s`` (:mod:`flexbvp.solvers.step_control`): the first step is
#: ``s = 0 -> 0.1``, steps grow to at most a factor 1.25 in ``p`` (a step in ``s`` of 0.25 to
#: 0.5), and a continuation whose step falls below a factor 1.005 (a step in ``s`` of 0.005 to
#: 0.01) has stalled.
HOMOTOPY_POLICY = StepPolicy(initial_factor=1.1, max_factor=1.25, min_factor=1.005)

#: No solve of the homotopy gets more than this many times the nodes of the start problem's
#: solution (nor more than ``max_nodes``): the problems along the path are its neighbours, and a
#: solve that needs far more nodes than they do is wandering (the last-chance retry of a stalled
#: step otherwise fills all of ``max_nodes``).
NODES_PER_START_NODE = 10

# Units of the fields, by the last key of their path (docs/problem-file.md).
_UNITS = {
    "length": "m",
    "density": "kg/m^3",
    "area": "m^2",
    "mass_per_length": "kg/m",
    "youngs_modulus": "Pa",
    "second_moment": "m^4",
    "joint_damping": "N m s/rad",
    "gravity": "m/s^2",
    "mass": "kg",
    "inertia": "kg m^2",
    "t_final": "s",
}
# How many plannings (one per value of s) a solve keeps: the continuation builds each step's
# problem more than once (its solve, a retry, the scaled start), and the last few are enough.
_PLANNINGS_KEPT = 4


def _is_geometric(start: float, end: float) -> bool:
    """Whether a field from ``start`` to ``end`` is interpolated geometrically."""
    return start > 0 and end > 0 and max(start, end) > GEOMETRIC_ABOVE * min(start, end)


def _interpolated(start: float, end: float, s: float) -> float:
    """The value at ``s`` of a field running from ``start`` (s = 0) to ``end`` (s = 1)."""
    if s <= 0.0:
        return start
    if s >= 1.0:
        return end
    if _is_geometric(start, end):
        return start * math.exp(s * math.log(end / start))
    return start + s * (end - start)


@dataclass(frozen=True)
class _End:
    """One field of a homotopy: its path, its start value and the asked one."""

    path: str
    start: float
    end: float

    @property
    def geometric(self) -> bool:
        return _is_geometric(self.start, self.end)

    @property
    def unit(self) -> str:
        return _UNITS.get(self.path.rsplit(".", 1)[-1], "")


class HomotopyPath:
    """The problems from a start problem (``s = 0``) to the asked one (``s = 1``).

    Parameters
    ----------
    problem : Problem
        The asked problem. Its ``solver.homotopy`` (if any) is not used here: the fields are
        ``fields``.
    fields : iterable of HomotopyField, of ``(path, start)`` pairs, or a mapping
        ``{path: start}``
        The fields to continue in and their start values; paths as in a problem file
        (``robot.payload.mass``, ``robot.links[1].youngs_modulus``, ``objective.R[0][0]``;
        indices 0-based, as in validation messages).
    steps : "auto" or int
        Adaptive steps in ``s``, or that many equal ones (kept by :func:`solve_by_homotopy`).

    Raises
    ------
    ConfigError
        With the messages a problem file with this ``solver.homotopy`` gets: a path naming no
        number that can be continued in, a path listed twice, a start value equal to the asked
        one, a start problem that is invalid.

    Attributes
    ----------
    asked : Problem
        The asked problem, as given: ``problem_at(1)``.
    target : Problem
        The asked problem without ``solver.homotopy`` (every ``problem_at(s)`` with ``s < 1``
        has none either).
    start : Problem
        ``problem_at(0)``.
    homotopy : Homotopy
        The fields (paths in their canonical form) and ``steps``.
    notes : list of str
        What the homotopy changes besides numbers: an arm structure that differs between start
        and target (another generated code; the same state layout).
    """

    def __init__(
        self,
        problem: Problem,
        fields: Iterable[HomotopyField | tuple[str, float]] | Mapping[str, float],
        *,
        steps: str | int = "auto",
    ) -> None:
        pairs = fields.items() if isinstance(fields, Mapping) else fields
        listed = []
        for item in pairs:
            path, start = (item.path, item.start) if isinstance(item, HomotopyField) else item
            listed.append({"path": path, "from": start})
        document = problem.to_dict()
        document["solver"]["homotopy"] = {"fields": listed, "steps": steps}
        checked = parse_problem(document, "<homotopy>")  # ConfigError as for a problem file
        self.homotopy: Homotopy = checked.solver.homotopy
        self.asked: Problem = problem
        self.target: Problem = replace(checked, solver=replace(checked.solver, homotopy=None))
        self._ends = tuple(
            _End(field.path, field.start, field_value(self.target, field.path))
            for field in self.homotopy.fields
        )
        self.start: Problem = self.problem_at(0.0)
        self.notes: list[str] = _structure_notes(self.start, self.target)

    @property
    def paths(self) -> tuple[str, ...]:
        """The fields' paths, in order."""
        return tuple(end.path for end in self._ends)

    @property
    def geometric(self) -> tuple[bool, ...]:
        """Whether each field is interpolated geometrically (else linearly)."""
        return tuple(end.geometric for end in self._ends)

    def values_at(self, s: float) -> dict[str, float]:
        """``{path: value}`` at ``s`` in [0, 1]: the start values at 0, the asked ones at 1."""
        s = _checked_s(s)
        return {end.path: _interpolated(end.start, end.end, s) for end in self._ends}

    def problem_at(self, s: float) -> Problem:
        """The problem at ``s`` in [0, 1]: validated, every derived value recomputed.

        Raises ConfigError if it is invalid (possible in between only for fields whose valid
        values do not form an interval, e.g. entries of a matrix interpolated geometrically).
        """
        s = _checked_s(s)
        if s == 1.0:
            return self.asked
        return with_field_values(self.target, self.values_at(s), f"<homotopy at s = {s:.6g}>")

    def describe(self, s: float) -> str:
        """The fields at ``s``, as progress lines show them: ``robot.payload.mass = 0.0125 kg``."""
        values = self.values_at(s)
        parts = []
        for end in self._ends:
            unit = f" {end.unit}" if end.unit else ""
            parts.append(f"{end.path} = {values[end.path]:.6g}{unit}")
        return ", ".join(parts)

    def time_ratio(self, s: float) -> float:
        """``t_final(s) / t_final(1)``: how time is stretched at ``s`` (1 if not a field)."""
        values = self.values_at(s)
        if "task.t_final" not in values:
            return 1.0
        return values["task.t_final"] / self.target.task.t_final


def _checked_s(s: float) -> float:
    s = float(s)
    if not 0.0 <= s <= 1.0:
        raise ValueError(f"s must lie in [0, 1], got {s}")
    return s


def _structure_notes(start: Problem, target: Problem) -> list[str]:
    """A line when the start problem's arm has other terms in its generated code than the
    target's (a payload, gravity, damping present in one and not the other)."""

    def structure(problem: Problem):
        robot = problem.robot
        properties = [link_properties(link) for link in robot.links]
        payload = robot.payload
        return arm_structure(properties, robot.gravity, payload.mass, payload.inertia)

    before, after = structure(start), structure(target)
    if before == after:
        return []
    differs = [f.name for f in fields(before) if getattr(before, f.name) != getattr(after, f.name)]
    what = ", ".join("link terms (damping)" if name == "links" else name for name in differs)
    return [
        f"the start problem's arm differs in structure from the asked one ({what}): its "
        "generated code is another, its state layout the same"
    ]


# =========================================================================== the solve


def solve_by_homotopy(
    problem: Problem,
    fields: Iterable[HomotopyField | tuple[str, float]] | Mapping[str, float] | None = None,
    *,
    steps: str | int | None = None,
    options: SolveOptions | None = None,
    progress: Callable[[str], None] | None = None,
    events: Sink | None = None,
    accept_step: StepGuard | None = None,
    deadline: float | None = None,
    start_mesh: tuple[np.ndarray, np.ndarray] | None = None,
) -> Solution:
    """Solve ``problem`` by a homotopy from a start problem that differs in ``fields``.

    Parameters
    ----------
    problem : Problem
        The asked problem.
    fields : optional
        As for :class:`HomotopyPath`; default: ``problem.solver.homotopy.fields``.
    steps : "auto" or int, optional
        Adaptive steps in ``s`` or that many equal ones (each subdivided when it fails);
        default: ``problem.solver.homotopy.steps``, else "auto".
    options : SolveOptions, optional
        Default :meth:`SolveOptions.from_problem`. The start problem is solved with them (its
        continuation in R included); the homotopy by ``options.method`` (collocation for
        "auto"), to ``options.tol`` at ``s = 1`` and the loose tolerance of a continuation before.
    progress : callable, optional
        One line per solve; the homotopy's lines name ``s`` and every field's value.
    events : callable, optional
        Every event (:mod:`flexbvp.events`); the homotopy's steps are
        :class:`~flexbvp.events.Step` events of kind ``"homotopy"``. Every event also goes to
        the ``"flexbvp"`` logger.
    accept_step : callable, optional
        Asked about every converged step in ``s`` (:func:`flexbvp.solvers.continuation.
        continuation`); a refused step is retried nearer the last accepted one.
    deadline : float, optional
        A ``time.perf_counter()`` value: the homotopy stops at its last converged step then.
    start_mesh : (t, y), optional
        A converged solution of the start problem already at hand, on its mesh (``t`` shape
        (m,) over the start problem's ``[0, t_final]``, ``y = [x; lambda]``; e.g. a neighbour's
        in a parameter sweep, docs/sweep.md): the homotopy starts from it, and the start problem
        is not solved again.

    Returns
    -------
    Solution
        Of the asked problem when the homotopy reached ``s = 1``. Otherwise ``success`` is False
        and it is the best reached: the start problem's result when that failed, else the last
        converged step's problem and trajectory; the message says at which ``s`` it stopped.
        ``stats.steps`` lists every solve of both phases; each has ``phase`` ("start" for the
        start problem's continuation in R, "homotopy" for the steps in ``s``, which also have
        ``s`` and ``fields``).

    Raises
    ------
    ConfigError
        If the fields are not a valid homotopy of ``problem`` (see :class:`HomotopyPath`), or
        ``problem`` has limits (:func:`flexbvp.solve` reaches them from the problem without).
    """
    sink = fan_out(log_event, events, None if progress is None else text_sink(progress))
    return homotopy_solve(
        problem,
        fields,
        steps=steps,
        options=options,
        events=sink,
        accept_step=accept_step,
        deadline=deadline,
        start_mesh=start_mesh,
    )


def homotopy_solve(
    problem: Problem,
    fields: Iterable[HomotopyField | tuple[str, float]] | Mapping[str, float] | None = None,
    *,
    steps: str | int | None = None,
    options: SolveOptions | None = None,
    events: Sink | None = None,
    accept_step: StepGuard | None = None,
    deadline: float | None = None,
    start_mesh: tuple[np.ndarray, np.ndarray] | None = None,
) -> Solution:
    """:func:`solve_by_homotopy` with its events sent to ``events`` as they are (the search's
    own sink, which logs them already)."""
    if problem.limits.any:
        # the barriers would stay at one weight along the path: the limits are reached only
        # by the search of flexbvp.search.limited (flexbvp.solve), from the problem without them
        raise ConfigError(
            "limits: a homotopy to a problem with limits is not supported; flexbvp.solve "
            "reaches the limits from the problem without them (a solver.homotopy on limits.* "
            "chooses how)"
        )
    began = time.perf_counter()
    say = note_sink(events)
    if fields is None:
        if problem.solver.homotopy is None:
            raise ValueError("no fields given and the problem has no solver.homotopy")
        fields = problem.solver.homotopy.fields
        steps = problem.solver.homotopy.steps if steps is None else steps
    path = HomotopyPath(problem, fields, steps="auto" if steps is None else steps)
    options = options or SolveOptions.from_problem(path.target)
    for note in path.notes:
        say(f"homotopy: {note}")
    if start_mesh is None:
        say(f"homotopy: solving the start problem (s = 0: {path.describe(0.0)})")
        first = search(path.start, options, events)
        start_steps = [{"phase": "start", **step} for step in first.stats.steps]
        if not first.success:
            first.message = (
                f"homotopy stopped at s = 0: the start problem ({path.describe(0.0)}) did not "
                f"converge: {first.message}"
            )
            first.stats.steps = start_steps
            return first
        t_start, y_start = first.mesh, first.y_mesh
    else:
        say(f"homotopy: from the given solution of the start problem ({path.describe(0.0)})")
        t_start, y_start = (np.asarray(a, dtype=float) for a in start_mesh)
        start_steps = []

    # the start is scaled as the start problem's solution says (what the continuation would
    # otherwise find out by solving it once more)
    family = _Family(path, start_scale=auto_scale(y_start))
    ratio = path.time_ratio(0.0)
    say(f"homotopy in s from 0 to 1 ({', '.join(path.paths)}), at each problem's own R")
    steps_ = path.homotopy.steps
    schedule = "auto" if steps_ == "auto" else tuple(1.0 + k / steps_ for k in range(1, steps_))
    # the homotopy by options.method (collocation for auto), with no fallback
    settings = options.continuation_settings(deadline=deadline).replace(
        max_nodes=min(options.max_nodes, NODES_PER_START_NODE * max(t_start.size, 100)),
        schedule=schedule,
        policy=HOMOTOPY_POLICY,
        name="p",
        fallback_options=None,
    )
    method = settings.method
    result = continuation(
        family,
        1.0,
        2.0,
        t_start / ratio,
        y_start,
        settings,
        events=_relabelled(path, events),
        accept_step=accept_step,
    )
    homotopy_steps = [_step_dict(record, path) for record in result.steps]
    all_steps = start_steps + homotopy_steps
    final = result.solution
    stats = SolverStats(
        method=method,
        time_s=time.perf_counter() - began,
        nodes=int(final.nodes),
        iterations=int(sum(step["iterations"] for step in all_steps)),
        max_residual=float(final.max_residual),
        continuation_steps=len(all_steps),
        steps=all_steps,
    )
    failed = sum(not record.success for record in result.steps)
    if result.success:
        final.message = (
            f"reached the asked problem by homotopy in {', '.join(path.paths)} from s = 0 "
            f"({path.describe(0.0)}) in {len(result.steps)} solves ({failed} failed), "
            + (
                "from the given solution of the start problem"
                if start_mesh is not None
                else f"after {len(start_steps)} solves of the start problem"
            )
        )
        return Solution(family.planning(1.0), final, stats, R_scale=1.0)
    return _stopped(path, family, result, stats)


def _s_of(p: float) -> float:
    """``s`` of the continuation's parameter ``p = 1 + s`` (12 digits, as the steps are)."""
    return min(1.0, max(0.0, round(p - 1.0, 12)))


class _Family:
    """``family(p)``: the boundary problem of ``problem_at(p - 1)`` at its own R, in the time
    of the asked interval (module docstring)."""

    def __init__(self, path: HomotopyPath, start_scale: np.ndarray | None = None) -> None:
        self.path = path
        self.start_scale = start_scale
        self._plannings: OrderedDict[float, Planning] = OrderedDict()

    def planning(self, s: float) -> Planning:
        if s in self._plannings:
            self._plannings.move_to_end(s)
            return self._plannings[s]
        planning = build(self.path.problem_at(s))
        self._plannings[s] = planning
        while len(self._plannings) > _PLANNINGS_KEPT:
            self._plannings.popitem(last=False)
        return planning

    def __call__(self, p: float) -> BVP:
        s = _s_of(p)
        bvp = self.planning(s).bvp(1.0)
        if s == 0.0 and self.start_scale is not None:
            bvp = replace(bvp, scale=self.start_scale)
        ratio = self.path.time_ratio(s)
        if ratio == 1.0:
            return bvp
        return _stretched(bvp, ratio)


def _stretched(bvp: BVP, ratio: float) -> BVP:
    """``bvp`` on ``[a, b] / ratio``: ``y(tau) = y(ratio * tau)``, so ``dy/dtau = ratio f``."""

    def fun(tau, y):
        return ratio * np.asarray(bvp.fun(ratio * np.asarray(tau), y))

    fun_jac = None
    if bvp.fun_jac is not None:

        def fun_jac(tau, y):
            return ratio * np.asarray(bvp.fun_jac(ratio * np.asarray(tau), y))

    return replace(bvp, fun=fun, fun_jac=fun_jac, a=bvp.a / ratio, b=bvp.b / ratio)


def _relabelled(path: HomotopyPath, events: Sink | None) -> Sink | None:
    """``events`` with the continuation's steps in the homotopy's terms: ``s`` and the fields
    for ``p = 1 + s``, a step's size in ``s``."""
    if events is None:
        return None

    def relabel(event: Event) -> None:
        if isinstance(event, Step):
            s = _s_of(event.p)
            how = event.how if event.start else f"step in s {event.p * (1 - 1 / event.factor):.3g}"
            where = f"s = {s:.4g}, {path.describe(s)}"
            event = replace(event, kind="homotopy", where=where, how=how)
        events(event)

    return relabel


def _step_dict(record: StepRecord, path: HomotopyPath) -> dict:
    s = _s_of(record.p)
    return {
        "phase": "homotopy",
        "s": s,
        "fields": path.values_at(s),
        "R_scale": 1.0,
        "success": bool(record.success),
        "nodes": int(record.nodes),
        "iterations": int(record.niter),
        "time_s": float(record.time_s),
        "message": str(record.message),
        "refused": str(record.refused),
    }


def _stopped(
    path: HomotopyPath, family: _Family, result: ContinuationResult, stats: SolverStats
) -> Solution:
    """The best a homotopy that did not reach ``s = 1`` has: its last converged step."""
    s = _s_of(result.parameter) if result.parameter is not None else 0.0
    last = result.steps[-1] if result.steps else None
    why = ""
    if last is not None and not last.success:
        reason = last.refused or last.message
        if not last.refused and last.out_of_nodes and last.max_nodes:
            reason = (
                f"it needed more than {last.max_nodes} nodes, the homotopy's limit of "
                f"{NODES_PER_START_NODE} times the start solution's or max_nodes"
            )
        why = f": the step to s = {_s_of(last.p):.4g} failed ({reason})"
    elif len(result.steps) >= HOMOTOPY_POLICY.max_steps:
        why = f": {HOMOTOPY_POLICY.max_steps} solves were not enough"
    final = result.solution
    ratio = path.time_ratio(s)
    if ratio != 1.0 and final.sol is not None:
        interpolant = final.sol
        final = replace(final, t=final.t * ratio, sol=lambda t: interpolant(np.asarray(t) / ratio))
    final.success = False
    final.status = final.status or 2
    final.message = (
        f"homotopy stopped at s = {s:.4g} ({path.describe(s)}), short of the asked problem "
        f"(s = 1){why}; the trajectory is that of the problem at s = {s:.4g}"
    )
    return Solution(family.planning(s), final, stats, R_scale=1.0)
