"""What the search knows while it runs: :class:`SearchState`, and the extremals it has found.

Every path of the search (:mod:`flexbvp.search.paths`) reads the state to decide whether it is
wanted and records what it finds in it: the distinct extremals, the failures, the notes, the
work spent, the singular configurations met. The choice of the result is the state's
(:meth:`SearchState.outcome`: the cheapest minimum). docs/solver.md, "The search", says why
each rule is what it is.
"""

from __future__ import annotations

import functools
import time
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np

from ..events import Note, SingularCrossing, Sink, emit, note_sink
from ..exceptions import FlexbvpError
from ..ocp.costs import solution_integrals as costs
from ..options import SolveOptions
from ..planner import Planning, Start, build, schedule_of, solution_of, start_of
from ..solution import Solution
from ..solvers.auto import Outcome, collocation_of, continue_with_fallback
from ..solvers.base import BVPSolution
from ..solvers.continuation import ContinuationResult, auto_scale
from ..solvers.mesh import coarsen
from ..solvers.settings import ContinuationSettings
from ..solvers.step_control import StepPolicy
from .guards import MinimumBranchGuard, second_order_check


@dataclass(frozen=True)
class SearchPolicy:
    """The search's tuning: when two extremals are one, and what a path may cost once a
    minimum is known (docs/solver.md, "Polishing and the work bound")."""

    # two extremals are one when their costs agree to this (relative) and their states to
    # same_states of each component's range
    same_cost: float = 1e-6
    same_states: float = 1e-3
    # Jacobi's condition is swept over a mesh at least as fine as the residual model gives a
    # solution at this tolerance: a loose solution's own mesh is too coarse for the sweep
    sweep_tol: float = 1e-6
    # once a minimum is known, a loose path's end is refined only when its cost is within this
    # of the cheapest minimum (the loose cost is accurate to far better than 1 %) ...
    polish_margin: float = 1e-2
    # ... and it is a known extremal when its cost and states agree with it this well
    loose_same_cost: float = 1e-2
    loose_same_states: float = 1e-2
    # once a minimum is known, a path may use this many times the work of all paths before it
    path_work: float = 2
    # the cautious path's step rule: large steps are what jump branches
    cautious: StepPolicy = StepPolicy(initial_factor=10**0.25, max_factor=10**0.5, max_steps=200)


SEARCH_POLICY = SearchPolicy()


@dataclass
class Extremal:
    """One solution of the necessary conditions, and how it was found."""

    how: str
    result: ContinuationResult
    method: str
    cost: float
    state_cost: float
    J_deflection: float
    J_joint_velocity: float
    verdict: str  # "local minimum", "not a minimum", "not checked" (at a loose tol: "... at tol")
    check: object = None  # the JacobiCheck behind the verdict
    fallback: str = ""  # what happened when the first method failed (method: auto)

    @property
    def converged(self) -> bool:
        return bool(self.result.success)

    @property
    def minimum(self) -> bool:
        return self.verdict.startswith("local minimum")

    @property
    def solution(self) -> BVPSolution:
        return self.result.solution


@dataclass
class SearchOutcome:
    """What the search found: the chosen path's outcome and every distinct extremal."""

    chosen: Outcome
    extremals: list[Extremal]
    chosen_index: int | None
    notes: list[str] = field(default_factory=list)
    check: object = None  # the chosen extremal's JacobiCheck (None: not made)
    crossings: list = field(default_factory=list)  # times iterates met a singular reduction


def states_close(x: np.ndarray, other: np.ndarray, rtol: float) -> bool:
    """States (N, m) that agree to ``rtol`` of each component's range over ``x``."""
    span = np.maximum(np.ptp(x, axis=1), 1e-12)[:, None]
    return bool(np.max(np.abs(other - x) / span) <= rtol)


def predicted_mesh(solution: BVPSolution, tol: float, most: int):
    """``(t, y)`` of ``solution`` on the mesh the residual model predicts for ``tol`` under its
    own auto scale, at most ``most`` nodes (:func:`flexbvp.solvers.mesh.coarsen`, refining)."""
    t, y = np.asarray(solution.t), np.asarray(solution.y)
    return coarsen(t, y, solution.sol, scale=auto_scale(y), tol=tol, max_nodes=most)


def _rank(extremal: Extremal) -> tuple:
    """Sort key: converged minima by cost, then other converged extremals, then failures."""
    if extremal.converged and extremal.minimum and np.isfinite(extremal.cost):
        return (0, extremal.cost)
    if extremal.converged and np.isfinite(extremal.cost):
        return (1, extremal.cost)
    return (2, 0.0)


class SearchState:
    """One solve's search: the problem, its options and events, and everything found so far.

    The planning and the first guess are built when a path first asks for them (a search of
    only the ``modes`` path never needs the asked arm's). ``solution`` is an answer a path gave
    as a whole :class:`~flexbvp.solution.Solution` (the paths that solve another problem on
    the way: ``modes``, ``homotopy``); :meth:`answer` returns it, or the choice among the
    extremals.
    """

    def __init__(
        self,
        problem,
        options: SolveOptions,
        events: Sink | None,
        *,
        planning: Planning | None = None,
        guess: tuple[np.ndarray, np.ndarray] | None = None,
        guess_R_scale: float | None = None,
        policy: SearchPolicy = SEARCH_POLICY,
    ) -> None:
        self.problem, self.options, self.events, self.policy = problem, options, events, policy
        self.began = time.perf_counter()
        self.given = guess is not None or planning is not None  # the caller chose the path
        self._planning, self._guess, self._guess_R_scale = planning, guess, guess_R_scale
        self.found: list[Extremal] = []
        self.failures: list[Extremal] = []
        self.notes: list[str] = []
        self.crossings: list = []
        self.spent = 0  # node-iterations of every path so far
        self.main: Extremal | None = None  # where the default path (the R-continuation) ended
        self.main_path = ""
        self.direct_ends: list = []  # every usable direct solution, in the order solved
        self.agreed: Extremal | None = None  # the minimum every direct start agreed on
        self.solution: Solution | None = None
        self.ran = False  # whether a path of the planning's problem ran

    # ----------------------------------------------------------------- what the paths read

    @functools.cached_property
    def planning(self) -> Planning:
        return self._planning or build(self.problem, note_sink(self.events))

    @property
    def ocp(self):
        return self.planning.ocp

    @functools.cached_property
    def start(self) -> Start:
        return start_of(
            self.planning, self.options, self._guess, self._guess_R_scale, note_sink(self.events)
        )

    @functools.cached_property
    def deadline(self) -> float | None:
        """When the search must stop: its clock starts once the problem is built and the first
        guess made (``options.time_limit`` bounds the search, not the derivation)."""
        self.start  # noqa: B018 - built first: the clock starts after it
        limit = self.options.time_limit
        return None if limit is None else time.perf_counter() + limit

    @property
    def schedule(self):
        """The R-continuation's schedule, known before any guess is built."""
        return schedule_of(self.options, self._guess, self._guess_R_scale)

    @functools.cached_property
    def settings(self) -> ContinuationSettings:
        """The R-continuation's settings at the asked tolerance, schedule and deadline."""
        return self.options.continuation_settings(self.start.R_max, self.deadline).replace(
            schedule=self.start.schedule, method=self.first_method
        )

    @functools.cached_property
    def guard(self) -> MinimumBranchGuard | None:
        return MinimumBranchGuard(self.ocp) if self.options.guard else None

    @functools.cached_property
    def loose_guard(self) -> MinimumBranchGuard | None:
        # on a loose mesh Jacobi's condition is not to be trusted (SearchPolicy.sweep_tol)
        return MinimumBranchGuard(self.ocp, jacobi=False) if self.options.guard else None

    def family(self, p: float):
        """The boundary problem at control weight ``p R``; its singular crossings kept here."""
        return self.planning.bvp(p, self.crossed)

    def crossed(self, time_: float | None, source: str = "iterate") -> None:
        self.crossings.append(time_)
        emit(self.events, SingularCrossing(time_, source))

    def out_of_time(self) -> bool:
        deadline = self.deadline
        return deadline is not None and time.perf_counter() > deadline

    @property
    def settled(self) -> bool:
        """Whether some path ended on a local minimum."""
        return any(e.minimum for e in self.found)

    @property
    def first_method(self) -> str:
        method = self.options.method  # auto's collocation by the boundary problem's size
        return collocation_of(method, self.planning.bvp(1.0).n if method == "auto" else 0)

    def say(self, message: str) -> None:
        emit(self.events, Note(message))

    # ----------------------------------------------------------------- what the paths write

    def record(self, how: str, outcome: Outcome) -> Extremal:
        """The extremal ``outcome`` ended on, checked and listed once (or a failure)."""
        extremal = self.extremal(how, outcome)
        if extremal.converged:
            if any(self._same(extremal, other) for other in self.found):
                self.say(f"{how}: the same extremal as before (cost {extremal.cost:.6g})")
            else:
                self.found.append(extremal)
                self.say(f"{how}: an extremal of cost {extremal.cost:.6g}, {extremal.verdict}")
        else:
            self.failures.append(extremal)
        return extremal

    def extremal(self, how: str, outcome: Outcome, *, check: bool = True) -> Extremal:
        """``outcome`` as an :class:`Extremal`: its costs and (``check``) its second-order
        verdict."""
        result = outcome.result
        verdict, jacobi = "not checked", None
        cost = states = j1 = j2 = float("nan")
        if result.success:
            try:
                cost, states, j1, j2 = costs(self.ocp, result.solution)
            except (FlexbvpError, ValueError):  # e.g. a singular reduction: unusable, no crash
                cost = states = float("nan")
            if check:
                guard = self.guard
                if guard is not None and guard.checked and guard.checked[0] is result.solution:
                    jacobi = guard.checked[1]
                else:
                    jacobi = second_order_check(self.ocp, self.swept(result), 1.0)
                if jacobi is not None and jacobi.checked:
                    verdict = "local minimum" if jacobi.minimum else "not a minimum"
        return Extremal(
            how, result, outcome.method, cost, states, j1, j2, verdict, jacobi, outcome.fallback
        )

    def swept(self, result: ContinuationResult):
        """``result.solution``, or, when it was solved looser than ``policy.sweep_tol``, the
        same interpolant on the mesh predicted for it: what Jacobi's condition is swept over."""
        solution = result.solution
        solved_to = result.steps[-1].tol if result.steps else float("nan")
        if not (solved_to > self.policy.sweep_tol and callable(solution.sol)):
            return solution
        mesh, _ = predicted_mesh(solution, self.policy.sweep_tol, 50 * np.size(solution.t))
        return SimpleNamespace(t=mesh, sol=solution.sol)

    def _same(self, a: Extremal, b: Extremal) -> bool:
        if not (a.converged and b.converged):
            return False
        policy = self.policy
        if abs(a.cost - b.cost) > policy.same_cost * max(abs(a.cost), abs(b.cost), 1e-300):
            return False
        return self.close_states(a, b, policy.same_states)

    def close_states(self, a: Extremal, b: Extremal, rtol: float) -> bool:
        """Whether ``b``'s states agree with ``a``'s to ``rtol`` of each component's range."""
        t = np.linspace(0.0, self.ocp.t_final, 201)
        xa = np.asarray(a.solution.sol(t))[: self.ocp.layout.N]
        xb = np.asarray(b.solution.sol(t))[: self.ocp.layout.N]
        return states_close(xa, xb, rtol)

    # ----------------------------------------------------------------- the choice

    def outcome(self) -> SearchOutcome:
        """The cheapest minimum found (else the best extremal or failure), and every extremal;
        the plain R-continuation when no path ran."""
        everything = self.found + self.failures
        if self.out_of_time():
            self.notes.append(
                f"the time limit ({self.options.time_limit:g} s) ended the search; the result is "
                "the best found until then"
            )
        if not everything:  # nothing ran (no path allowed): the plain continuation
            start = self.start
            outcome = continue_with_fallback(
                self.family,
                start.start,
                start.t,
                start.y,
                self.settings,
                events=self.events,
                accept_step=self.guard,
            )
            everything = [self.extremal("R-continuation from the first guess", outcome)]
        chosen = min(everything, key=_rank)
        # the extremal the default path ended on (one found before by another path, maybe)
        ended = self.main if self.main is not None and self.main.converged else None
        if ended is not None and ended is not chosen and chosen.minimum:
            kind = "a local minimum" if ended.minimum else "an extremal"
            self.notes.append(
                f"the {self.main_path} found {kind} of cost {ended.cost:.6g}; "
                f"{chosen.how} found a cheaper minimum ({chosen.cost:.6g}), which is returned"
            )
        index = self.found.index(chosen) if chosen in self.found else None
        return SearchOutcome(
            Outcome(chosen.result, chosen.method, chosen.fallback),
            self.found,
            index,
            self.notes,
            chosen.check,
            self.crossings,
        )

    def answer(self) -> Solution:
        """The solve's answer: a path's whole Solution, or the choice among the extremals."""
        if self.solution is None:
            start = self.start
            found = self.outcome()
            self.solution = solution_of(self.planning, found, self.began, start.R_max, start.start)
        return self.solution
