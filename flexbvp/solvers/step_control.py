"""The step rule of a continuation, apart from any solving.

A continuation (:mod:`flexbvp.solvers.continuation`) walks a homotopy parameter ``p`` from an easy
``start`` to the ``target`` in geometric steps: each step multiplies or divides ``p`` by a factor.
Which factor to try next, and what to do after a step converged or failed, is decided here, by two
small objects that never call a solver:

:class:`StepPolicy`
    The rule's constants (first factor, growth after an easy success, shrink after a failure, the
    smallest factor, the tolerance of the solves before the target, the node budget of a step,
    the most solves). Frozen: one value describes one rule.
:class:`StepController`
    Where a continuation is: the last accepted parameter, the waypoints still ahead, the factor
    to try next. Frozen too: :meth:`~StepController.next_trial` says what to try,
    :meth:`~StepController.accept` and :meth:`~StepController.reject` return the controller after
    the outcome, so any sequence of outcomes can be replayed and tested without a solver.

The rule (``StepPolicy()``)
    The first step is a factor ``initial_factor`` (10). After an easy success -- at most
    ``easy_iterations`` solver iterations and at most ``easy_growth`` times the nodes of the
    solution it started from -- the factor is raised to the power ``growth_power`` (10 -> 31.6 ->
    100), at most ``max_factor``; after a harder success, and (``hold_after_failure``) after the
    first success that follows a failure, it is kept: a factor that just had to be shrunk is known
    to be near the edge, and growing it at once mostly buys another failure. After a failure the
    factor that failed is raised to the power ``shrink_power`` (its square root: 10 -> 3.16 ->
    1.78 -> 1.33 ...). When that would be below ``min_factor`` the continuation has stalled
    (:attr:`StepController.stalled`); the driver first gives such a step one last chance with a
    larger node budget (:meth:`StepController.is_last_chance`; the budget is the driver's,
    ``flexbvp.solvers.continuation_driver``). A step never goes past a waypoint or
    the target: the last one lands on it exactly.

A listed schedule
    Intermediate values to pass through: each is tried directly from the previous one (the factor
    is the whole distance), and when such a step fails it is subdivided by the rule above (never
    past the listed value) before the next value is tried.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Sequence
from dataclasses import dataclass, replace

__all__ = ["INTERMEDIATE_TOL", "StepController", "StepPolicy", "Trial"]

INITIAL_FACTOR = 10.0
GROWTH_POWER = 1.5
MAX_FACTOR = 100.0
EASY_ITERATIONS = 3
EASY_GROWTH = 2.0
# The first success after a failure keeps its factor instead of growing it (see "The rule").
HOLD_AFTER_FAILURE = True
SHRINK_POWER = 0.5
MIN_FACTOR = 1.02
MAX_STEPS = 100

# Solves before the target only supply first guesses, so they are solved to this looser
# tolerance (unless tol is looser still): nodes grow like tol^(-1/4) and Newton's basin is what
# matters there, not the last digits. The target itself is solved to tol.
INTERMEDIATE_TOL = 1e-3

# Node budget of a step (StepPolicy.node_budget): a few times the nodes of its warm start, at the
# step's tolerance, and never less than the floor. Tuned on the arm's deflection problem: floors
# of 2000, 1000, 600 and 300 nodes took 46k, 29k, 18k and 16k node-iterations to R = 1e-6.
NODE_BUDGET_GROWTH = 5
NODE_BUDGET_FLOOR = 600


@dataclass(frozen=True)
class StepPolicy:
    """The constants of the step rule (module docstring, "The rule").

    Attributes
    ----------
    initial_factor : float
        The factor of the first step after the start (> 1).
    growth_power : float
        After an easy success the factor ``f`` becomes ``f ** growth_power`` (>= 1).
    max_factor : float
        The largest factor growth reaches (>= ``initial_factor``).
    easy_iterations : int
        A success is easy when it took at most this many solver iterations ...
    easy_growth : float
        ... and at most this many times the nodes of the solution it started from.
    hold_after_failure : bool
        The first success after a failure keeps its factor, even when it was easy.
    shrink_power : float
        After a failure the factor ``f`` becomes ``f ** shrink_power`` (in (0, 1)).
    min_factor : float
        The smallest factor (> 1): a failure that would shrink the factor below it stalls the
        continuation.
    max_steps : int
        The most solves of one continuation, failures and the solves at the start included.
    intermediate_tol : float or None
        The tolerance of every solve before the target; None: ``max(tol, INTERMEDIATE_TOL)``
        (:meth:`loose_tol`).
    node_budget_growth, node_budget_floor : float, int
        The node budget rule, :meth:`node_budget`.
    """

    initial_factor: float = INITIAL_FACTOR
    growth_power: float = GROWTH_POWER
    max_factor: float = MAX_FACTOR
    easy_iterations: int = EASY_ITERATIONS
    easy_growth: float = EASY_GROWTH
    hold_after_failure: bool = HOLD_AFTER_FAILURE
    shrink_power: float = SHRINK_POWER
    min_factor: float = MIN_FACTOR
    max_steps: int = MAX_STEPS
    intermediate_tol: float | None = None
    node_budget_growth: float = NODE_BUDGET_GROWTH
    node_budget_floor: int = NODE_BUDGET_FLOOR

    def __post_init__(self) -> None:
        def number(name: str, low: float, *, strict: bool = True) -> None:
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise ValueError(f"`{name}` must be a number, got {value!r}.")
            ok = math.isfinite(value) and (value > low if strict else value >= low)
            if not ok:
                relation = ">" if strict else ">="
                raise ValueError(
                    f"`{name}` must be a finite number {relation} {low:g}, got {value}."
                )

        number("min_factor", 1.0)
        number("initial_factor", 1.0)
        number("growth_power", 1.0, strict=False)
        number("max_factor", self.initial_factor, strict=False)
        number("easy_growth", 0.0)
        number("node_budget_growth", 0.0)
        if not (0.0 < self.shrink_power < 1.0):
            raise ValueError(f"`shrink_power` must lie in (0, 1), got {self.shrink_power!r}.")
        for name in ("max_steps", "easy_iterations", "node_budget_floor"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise ValueError(f"`{name}` must be a positive integer, got {value!r}.")
            object.__setattr__(self, name, int(value))
        if self.intermediate_tol is not None:
            loose = self.intermediate_tol
            if isinstance(loose, bool) or not (
                isinstance(loose, numbers.Real) and math.isfinite(loose) and loose > 0
            ):
                raise ValueError(
                    f"`intermediate_tol` must be a finite number > 0 or None, got {loose}."
                )

    def loose_tol(self, tol: float) -> float:
        """The tolerance of the solves before the target, for a target solved to ``tol``."""
        if self.intermediate_tol is None:
            return max(tol, INTERMEDIATE_TOL)
        return float(self.intermediate_tol)

    def is_easy(self, niter: int, nodes: int, nodes_before: int) -> bool:
        """Whether a success on ``nodes`` nodes in ``niter`` iterations, from a solution on
        ``nodes_before`` nodes, was easy (it lets the factor grow)."""
        return niter <= self.easy_iterations and nodes <= self.easy_growth * nodes_before

    def node_budget(self, m: int, tol_from: float, tol_to: float, max_nodes: int) -> int:
        """The node budget of a step whose first guess has ``m`` nodes.

        ``min(max_nodes, max(floor, growth * m * (tol_from / tol_to)^(1/4)))``, ``floor`` and
        ``growth`` the policy's ``node_budget_floor`` and ``node_budget_growth``, ``tol_from``
        the tolerance the warm start was solved to and ``tol_to`` the step's own (the last factor
        counts only when ``tol_to`` is tighter, on the target's step).

        A step whose Newton iterates wander makes ``solve_bvp`` refine the mesh for the iterates,
        not for the solution, and can fill ``max_nodes`` before it gives up; with a budget of a few
        times the nodes the warm start needs, such a step fails fast and is shrunk instead. Nodes
        grow like ``tol^(-1/4)``: the target's step, which tightens the tolerance as well, needs
        ``(tol_from / tol_to)^(1/4)`` times the nodes for that alone (5.6 for 1e-3 -> 1e-6), and
        failing it for want of nodes would only shrink it, step by step.
        """
        growth = self.node_budget_growth * max(1.0, tol_from / tol_to) ** 0.25
        return int(min(max_nodes, max(self.node_budget_floor, math.ceil(growth * m))))


@dataclass(frozen=True)
class Trial:
    """A step the controller proposes.

    Attributes
    ----------
    p : float
        The parameter value to solve at.
    factor : float
        ``exp(log_step)``: the step as a factor >= 1, whatever its direction.
    log_step : float
        ``|log(p / current)|``, ``current`` the last accepted value.
    tol : float
        The tolerance to solve to: ``tol`` at the target, the policy's loose one before it.
    tol_from : float
        The tolerance the solution at ``current`` was solved to.
    """

    p: float
    factor: float
    log_step: float
    tol: float
    tol_from: float


@dataclass(frozen=True)
class StepController:
    """Where a continuation is, and which step comes next (module docstring).

    Build one with :meth:`begin`; then, until :attr:`done`, ask :meth:`next_trial`, solve, and
    replace the controller by :meth:`accept` or :meth:`reject` of that trial. After a rejection
    that leaves :attr:`stalled` true the continuation has to stop.

    Attributes
    ----------
    policy : StepPolicy
    target : float
    tol : float
        The tolerance of the solve at ``target``.
    current : float
        The last accepted parameter value (``start`` before any step).
    waypoints : tuple of float
        The values still to reach, in order, ending with ``target``; empty when done.
    adaptive : bool
        False for a listed schedule: each waypoint is first tried in one step.
    log_factor : float
        The log of the factor the next step tries (before it is cut to land on a waypoint).
    recovering : bool
        The last outcome was a rejection.
    """

    policy: StepPolicy
    target: float
    tol: float
    current: float
    waypoints: tuple[float, ...]
    adaptive: bool
    log_factor: float
    recovering: bool = False

    @classmethod
    def begin(
        cls,
        policy: StepPolicy,
        start: float,
        target: float,
        tol: float,
        schedule: str | Sequence[float] = "auto",
    ) -> StepController:
        """The controller of a continuation from ``start`` (already solved) to ``target``.

        ``schedule``: ``"auto"`` (adaptive steps), ``"off"`` (``start`` is taken to be
        ``target``: nothing to step) or a sequence of intermediate values, strictly monotone from
        ``start`` towards ``target`` (values equal to ``start`` or ``target`` are allowed at the
        ends and add nothing).
        """
        start = _positive_float("start", start)
        target = _positive_float("target", target)
        if isinstance(schedule, str) and schedule == "off":
            start = target
        waypoints, adaptive = _waypoints(schedule, start, target)
        log_factor = math.log(policy.initial_factor)
        if not adaptive and waypoints:
            log_factor = abs(math.log(waypoints[0] / start))
        return cls(policy, target, float(tol), start, tuple(waypoints), adaptive, log_factor)

    @property
    def done(self) -> bool:
        """Whether the target has been reached."""
        return not self.waypoints

    @property
    def next_factor(self) -> float:
        """The factor the next step tries (before it is cut to land on a waypoint)."""
        return math.exp(self.log_factor)

    @property
    def stalled(self) -> bool:
        """Whether the next factor is below ``policy.min_factor``: the continuation stops."""
        return math.exp(self.log_factor) < self.policy.min_factor

    def tol_at(self, p: float) -> float:
        """The tolerance a solve at ``p`` is held to."""
        return self.tol if p == self.target else self.policy.loose_tol(self.tol)

    def next_trial(self) -> Trial:
        """The next step: the current factor towards the next waypoint, cut to land on it."""
        if self.done:
            raise RuntimeError("the continuation has reached its target: there is no next step")
        waypoint, current = self.waypoints[0], self.current
        direction = 1.0 if waypoint > current else -1.0
        remaining = abs(math.log(waypoint / current))
        if self.log_factor >= remaining * (1.0 - 1e-12):
            p, log_step = waypoint, remaining
        else:
            # 12 significant digits: 1e-2 / 10 is then 0.001, not 0.0009999999999999998, in
            # records, messages and whatever the problem family does with p.
            p = float(f"{current * math.exp(direction * self.log_factor):.12g}")
            log_step = self.log_factor
        return Trial(p, math.exp(log_step), log_step, self.tol_at(p), self.tol_at(current))

    def is_last_chance(self, trial: Trial) -> bool:
        """Whether rejecting ``trial`` would stall the continuation."""
        return math.exp(self.policy.shrink_power * trial.log_step) < self.policy.min_factor

    def accept(self, trial: Trial, *, easy: bool) -> StepController:
        """The controller after ``trial`` converged and was accepted; ``easy``: by
        :meth:`StepPolicy.is_easy`."""
        policy = self.policy
        log_factor = self.log_factor
        if easy and not (policy.hold_after_failure and self.recovering):
            log_factor = min(policy.growth_power * log_factor, math.log(policy.max_factor))
        waypoints = self.waypoints
        if trial.p == waypoints[0]:
            waypoints = waypoints[1:]
            if not self.adaptive and waypoints:
                log_factor = abs(math.log(waypoints[0] / trial.p))
        return replace(
            self, current=trial.p, waypoints=waypoints, log_factor=log_factor, recovering=False
        )

    def reject(self, trial: Trial) -> StepController:
        """The controller after ``trial`` failed or was refused: the factor shrinks."""
        return replace(self, log_factor=self.policy.shrink_power * trial.log_step, recovering=True)


def _positive_float(name: str, value: float) -> float:
    """``value`` as a float, or a ValueError naming ``name`` unless it is finite and > 0."""
    value = float(value)
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"`{name}` must be a finite number > 0, got {value}.")
    return value


def _waypoints(
    schedule: str | Sequence[float], start: float, target: float
) -> tuple[list[float], bool]:
    """The values to pass through (ending with ``target``) and whether steps are adaptive."""
    if isinstance(schedule, str):
        if schedule not in ("auto", "off"):
            raise ValueError(f"`schedule` must be 'auto', 'off' or a sequence, got {schedule!r}.")
        return ([] if start == target else [target]), True
    values = [float(v) for v in schedule]
    lo, hi = min(start, target), max(start, target)
    for v in values:
        if not (math.isfinite(v) and lo <= v <= hi):
            raise ValueError(
                f"`schedule` values must lie between start = {start:g} and target = {target:g}, "
                f"got {v:g}."
            )
    # Distances from start, measured towards the target: they must strictly increase.
    distance = [abs(math.log(v / start)) for v in values]
    if any(d2 <= d1 for d1, d2 in zip(distance, distance[1:], strict=False)):
        raise ValueError(
            f"`schedule` must be strictly monotone from start = {start:g} to target = {target:g}, "
            f"got {values}."
        )
    inner = [v for v in values if v not in (start, target)]
    return inner + ([] if start == target else [target]), False
