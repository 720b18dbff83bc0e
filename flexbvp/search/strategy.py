"""Several paths into a non-convex problem, and the best minimum among what they find.

The necessary conditions of these problems have several solutions (extremals): minima, dearer
minima and saddles. One continuation from the coasting motion finds one of them. The search runs
the paths that ``options.starts`` allows, each ending in an extremal (or a failure), and returns
the cheapest one that passes the second-order test (docs/solver.md, "Several extremals"):

1. ``direct``: direct transcriptions from naive starts at the requested R (:mod:`flexbvp.direct`),
   each refined by the indirect method there unless it is an extremal already found. They go
   first because they are cheap (a transcription on 100 intervals takes about a second). The
   starts after the first are solved in forked processes while the first is solved and
   refined here (:mod:`flexbvp.search.background`, ``options.parallel``).
2. ``continuation``: the R-continuation from the first guess with the default step rule,
   guarded (:class:`~flexbvp.search.guards.MinimumBranchGuard`); not run when the first guess
   is the minimum-velocity motion and a direct start found a minimum, nor, with ``starts``
   ``"auto"``, when every direct start ended on one minimum (:func:`_agreed_minimum`).
3. with states fixed at ``tf``: the free-end problem, then a continuation of the final values
   from its ``x(tf)`` to the asked ones (:mod:`flexbvp.search.final_values`), when no path so
   far ended on a minimum.
4. ``cautious``: the R-continuation with small steps (factors of at most ``10**0.5``), when no
   path so far ended on a minimum: large steps are what jump branches.
5. ``shooting``: with ``method: auto``, multiple shooting from the best iterate of the failed
   collocation paths (:mod:`flexbvp.solvers.auto`), when no path converged.

Extremals found by several paths are counted once. Every extremal is reported with how it was
found; a warning says when the default path found a dearer minimum than the one returned.

Polishing and the work bound
    Once a local minimum is known, every later path is solved to the loose tolerance of the
    continuation's intermediate steps (``StepPolicy.loose_tol``, 1e-3), guarded without Jacobi's
    condition (on a loose mesh it is not to be trusted, see ``SWEEP_TOL``), and refined to
    ``tol`` only when its end could be the result: cost within ``POLISH_MARGIN`` (1 %) of the
    cheapest minimum known. An end that is the extremal known already (cost within
    ``LOOSE_SAME_COST``, states within ``LOOSE_SAME_STATES``) is reported once; an end that
    cannot be the result is reported as it is, with its tolerance in its ``how`` and its
    second-order verdict swept over the mesh of ``SWEEP_TOL``. The tightening solve is the
    dearest of a path (the target's tolerance takes about ten times the nodes of the loose
    one); on the 3x2 arm of ``benchmarks/bench_scaling.py`` it was 48 s spent on a dearer
    minimum. The refinement starts from the loose solution on the mesh the residual model
    predicts for ``tol`` (:func:`flexbvp.solvers.mesh.coarsen`). Such a path may also use at
    most ``PATH_WORK`` (2) times the work of all the paths before it, in node-iterations
    (:attr:`~flexbvp.solvers.continuation.ContinuationResult.work`), which unlike
    ``time_limit`` does not depend on the machine's load; a continuation stopped by it is a
    failed path, not an extremal.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from types import SimpleNamespace

import numpy as np
from scipy.integrate import simpson
from scipy.interpolate import make_interp_spline

from ..exceptions import FlexbvpError
from ..solvers.auto import Outcome, continue_in_R, continue_with_fallback, shooting_fallback
from ..solvers.base import BVPSolution
from ..solvers.continuation import ContinuationResult, auto_scale
from ..solvers.mesh import coarsen
from ..solvers.step_control import StepPolicy
from . import background
from .final_values import ease_final_states
from .guards import COST_SAMPLES, MinimumBranchGuard, second_order_check
from .raised import continue_from_raised_direct

#: The step rule of the ``cautious`` path: factors of 10**0.25 at first, 10**0.5 at most.
CAUTIOUS_POLICY = StepPolicy(initial_factor=10**0.25, max_factor=10**0.5, max_steps=200)
#: Two extremals are one when their costs agree to this (relative) and their states to
#: ``SAME_STATES`` relative to each component's range.
SAME_COST = 1e-6
SAME_STATES = 1e-3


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
    verdict: str  # "local minimum", "not a minimum", "not checked"
    check: object = None  # the JacobiCheck behind the verdict
    fallback: str = ""  # what happened when the first method failed (method: auto)

    @property
    def converged(self) -> bool:
        return bool(self.result.success)

    @property
    def minimum(self) -> bool:
        return self.verdict == "local minimum"

    @property
    def solution(self) -> BVPSolution:
        return self.result.solution


@dataclass
class SearchOutcome:
    """What :func:`search` found: the chosen path's outcome and every distinct extremal."""

    chosen: Outcome
    extremals: list[Extremal]
    chosen_index: int | None
    notes: list[str] = field(default_factory=list)
    check: object = None  # the chosen extremal's JacobiCheck (None: not made)


def _costs(ocp, solution: BVPSolution) -> tuple[float, float, float, float]:
    """``(cost, state cost, J1, J2)`` of a solution at the requested R, from one evaluation."""
    t = np.linspace(0.0, ocp.t_final, COST_SAMPLES)
    y = np.asarray(solution.sol(t))
    with np.errstate(all="ignore"):
        state, control = ocp.running_cost(t, y, 1.0)
    parts = ocp.layout.state_parts(y[: ocp.layout.N])
    return (
        float(simpson(state + control, x=t)),
        float(simpson(state, x=t)),
        float(simpson(np.sum(parts["phi"] ** 2, axis=0), x=t)),
        float(simpson(np.sum(parts["theta_dot"] ** 2, axis=0), x=t)),
    )


def _extremal(ocp, how: str, outcome: Outcome, guard: MinimumBranchGuard | None) -> Extremal:
    result = outcome.result
    verdict = "not checked"
    check = None
    cost = states = j1 = j2 = float("nan")
    if result.success:
        try:
            cost, states, j1, j2 = _costs(ocp, result.solution)
        except (FlexbvpError, ValueError):  # e.g. a singular reduction: unusable, not a crash
            cost = states = float("nan")
        if guard is not None and guard.checked and guard.checked[0] is result.solution:
            check = guard.checked[1]
        else:
            check = second_order_check(ocp, _swept(result), 1.0)
        if check is not None and check.checked:
            verdict = "local minimum" if check.minimum else "not a minimum"
    return Extremal(
        how, result, outcome.method, cost, states, j1, j2, verdict, check, outcome.fallback
    )


#: Jacobi's condition is swept over a mesh at least as fine as the one the residual model gives
#: a solution at this tolerance (flexbvp.solvers.mesh.coarsen): the sweep's Magnus steps need
#: short intervals where the system is stiff, and a loose solution's own mesh has long ones
#: (measured on the paper's joint-velocity problem at tol 1e-3: on its own 126 nodes the sweep
#: finds a conjugate point at 1.64 s; on 500, 1000, 2000 or 4000 uniform nodes, or the 987 of
#: this rule, none, as at tol 1e-6).
SWEEP_TOL = 1e-6


def _swept(result: ContinuationResult):
    """``result.solution``, or, when it was solved looser than ``SWEEP_TOL``, the same
    interpolant on the mesh predicted for ``SWEEP_TOL``: what Jacobi's condition is swept over."""
    solution = result.solution
    solved_to = result.steps[-1].tol if result.steps else float("nan")
    if not (solved_to > SWEEP_TOL and callable(solution.sol)):
        return solution
    mesh, _ = _predicted_mesh(solution, SWEEP_TOL, 50 * np.size(solution.t))
    return SimpleNamespace(t=mesh, sol=solution.sol)


def _predicted_mesh(solution: BVPSolution, tol: float, most: int):
    """``(t, y)`` of ``solution`` on the mesh the residual model predicts for ``tol`` under its
    own auto scale, at most ``most`` nodes (:func:`flexbvp.solvers.mesh.coarsen`, refining)."""
    t, y = np.asarray(solution.t), np.asarray(solution.y)
    return coarsen(t, y, solution.sol, scale=auto_scale(y), tol=tol, max_nodes=most)


def _states_close(x: np.ndarray, other: np.ndarray, rtol: float) -> bool:
    """States (N, m) that agree to ``rtol`` of each component's range over ``x``."""
    span = np.maximum(np.ptp(x, axis=1), 1e-12)[:, None]
    return bool(np.max(np.abs(other - x) / span) <= rtol)


def _same(ocp, a: Extremal, b: Extremal) -> bool:
    if not (a.converged and b.converged):
        return False
    if abs(a.cost - b.cost) > SAME_COST * max(abs(a.cost), abs(b.cost), 1e-300):
        return False
    t = np.linspace(0.0, ocp.t_final, 201)
    xa = np.asarray(a.solution.sol(t))[: ocp.layout.N]
    xb = np.asarray(b.solution.sol(t))[: ocp.layout.N]
    return _states_close(xa, xb, SAME_STATES)


def _rank(extremal: Extremal) -> tuple:
    """Sort key: converged minima by cost, then other converged extremals, then failures."""
    if extremal.converged and extremal.minimum and np.isfinite(extremal.cost):
        return (0, extremal.cost)
    if extremal.converged and np.isfinite(extremal.cost):
        return (1, extremal.cost)
    return (2, 0.0)


#: Once a minimum is known, a path solved to the loose tolerance is refined to ``tol`` only when
#: it ends on a minimum whose cost is within this of the cheapest one known (relative): the loose
#: cost is accurate to far better than 1 % (measured on the 3x2 arm: 3.615195e-5 at 1e-3,
#: 3.61519e-5 at 1e-6).
POLISH_MARGIN = 1e-2
#: ... and an extremal solved to the loose tolerance is one known already when its cost agrees
#: with it to ``LOOSE_SAME_COST`` (relative) and its states to ``LOOSE_SAME_STATES`` of each
#: component's range.
LOOSE_SAME_COST = 1e-2
LOOSE_SAME_STATES = 1e-2
#: Once a minimum is known, a path may use at most this many times the work (node-iterations,
#: :attr:`~flexbvp.solvers.continuation.ContinuationResult.work`) of all the paths before it.
PATH_WORK = 2


def _rough_extremal(ocp, how: str, outcome: Outcome) -> Extremal:
    """A path's end solved to the loose tolerance: its costs, its second-order verdict not yet
    made (Jacobi's condition on a loose mesh is not to be trusted, see ``SWEEP_TOL``)."""
    result = outcome.result
    cost = states = j1 = j2 = float("nan")
    if result.success:
        try:
            cost, states, j1, j2 = _costs(ocp, result.solution)
        except (FlexbvpError, ValueError):
            pass
    return Extremal(
        how, result, outcome.method, cost, states, j1, j2, "not checked", None, outcome.fallback
    )


def _close(ocp, rough: Extremal, known: Extremal) -> bool:
    """Whether ``rough``, solved to the loose tolerance, is the converged extremal ``known``."""
    if not known.converged:
        return False
    if abs(rough.cost - known.cost) > LOOSE_SAME_COST * max(abs(known.cost), 1e-300):
        return False
    t = np.linspace(0.0, ocp.t_final, 201)
    x = np.asarray(rough.solution.sol(t))[: ocp.layout.N]
    x_known = np.asarray(known.solution.sol(t))[: ocp.layout.N]
    return _states_close(x_known, x, LOOSE_SAME_STATES)


#: The direct starts of the ``direct`` path (flexbvp.direct.starts) and their mesh.
DIRECT_STARTS = ("coasting", "rest")
DIRECT_INTERVALS = 100
DIRECT_MIN_INTERVALS = 10
#: A direct solution is the extremal already found, and needs no refinement, when its cost is
#: within this (relative; the trapezoid rule's error at DIRECT_INTERVALS) and its states agree.
DIRECT_SAME_COST = 2e-2
DIRECT_SAME_STATES = 5e-2
#: Once a minimum is known, a direct start's refinement gets at most this many times its nodes:
#: one that needs more is not converging to a neighbour of it (measured: a refinement of the
#: rest-to-rest example at R = 1e-6 ran to 72901 nodes in 140 s and failed, twice).
DIRECT_REFINE_NODES = 4
#: The first solve of a refinement (unscaled, from the direct mesh) gets at most this many times
#: the direct mesh's nodes; the solves after it start from its converged solution. Measured: on
#: the 3x2 arm of benchmarks/bench_scaling.py that solve takes 571 nodes from 101; on the
#: rest-to-rest example at R = 1e-6 the refinement of an SQP that ran out of iterations, with
#: the whole of max_nodes, ran for minutes without converging.
DIRECT_START_NODES = 20


def _direct_paths(planning, guess, found, options, method, R_max, progress, deadline, ends):
    """Direct transcriptions from naive starts at the requested R, each refined by the indirect
    method there (no continuation): the hybrid approach of von Stryk and Bulirsch. Every usable
    direct solution is appended to ``ends``."""
    from ..direct import solve_direct, start_point, uniform_mesh
    from ..direct.transcription import Transcription

    ocp = planning.ocp
    # the refinement starts on the direct mesh: leave it room within the node budget
    intervals = min(DIRECT_INTERVALS, options.max_nodes // 2)
    if intervals < DIRECT_MIN_INTERVALS:
        return
    mesh = uniform_mesh(ocp.t_final, intervals)
    # the first guess (the coasting motion, or what replaced it) on the direct mesh
    t_guess, y_guess = guess
    coasting = np.array([np.interp(mesh, t_guess, row) for row in y_guess[: ocp.layout.N]])

    def solve_start(name: str):
        x, u = start_point(planning, mesh, name, coasting=coasting)
        direct = solve_direct(ocp, mesh, x, u, R_scale=1.0, start=name)
        # what goes back from a forked process: the transcription holds the generated code
        return dataclasses.replace(direct, transcription=None)

    # the starts after the first are solved on the other cores while the first is solved and
    # refined here (flexbvp.search.background); the rest in turn
    cores = background.free_cores() - 1
    later = {}
    for name in DIRECT_STARTS[1:]:
        later[name] = background.Background(
            functools.partial(solve_start, name), fork=options.parallel and cores > 0
        )
        cores -= later[name].forked
    try:
        solutions = []
        for name in DIRECT_STARTS:
            if deadline is not None and time.perf_counter() > deadline:
                return
            direct = later[name].result() if name in later else solve_start(name)
            direct.transcription = Transcription(ocp, direct.t, direct.R_scale)
            progress(
                f"direct start {name}: {direct.message}, cost {direct.cost:.8g}, "
                f"{direct.iterations} iterations, {direct.time_s:.2f} s"
            )
            # an SQP that ran out of iterations near a minimum is still a good first guess
            usable = np.isfinite(direct.cost) and np.all(np.isfinite(direct.x))
            if not usable:
                continue
            ends.append(direct)
            if any(_matches(ocp, direct, other, 1e-6) for other in solutions):
                continue
            solutions.append(direct)
            if deadline is not None and time.perf_counter() > deadline:
                return
            if any(_matches(ocp, direct, e) for e in found):
                progress(f"direct start {direct.start}: the extremal found before; not refined")
                continue
            crossing = ocp.singular_crossing(direct.t, direct.x)
            if crossing is not None:
                # between two nodes the direct motion stepped over a configuration the reduced
                # dynamics cannot pass: no extremal of the boundary problem is near it (measured on
                # the three-link example with two modes per link at R = 1e-6: the refinement of
                # such a start failed after 20 Newton iterations on 8995 nodes, 46 s)
                planning.singular_events.append(crossing)
                progress(
                    f"direct start {direct.start}: its motion passes through a configuration where "
                    f"the dependent joints cannot follow the task (near t = {crossing:.4g} s); "
                    "not refined"
                )
                continue
            first_nodes = DIRECT_START_NODES * direct.t.size
            # within the refinement's first budget, and leaving it room within the node limit
            most = max(direct.t.size, min(first_nodes, options.max_nodes // 2))
            t, y = _refinement_mesh(*direct.bvp_guess(), StepPolicy().loose_tol(options.tol), most)

            # a refinement is one solve at the requested R: the step guard and the work bound,
            # which act between the steps of a continuation, do not apply to it; its node budget
            # bounds it

            def refine(asked, accept=None, max_work=None, t=t, y=y, first_nodes=first_nodes):
                known = [e.solution.nodes for e in found if e.minimum and e.method == "collocation"]
                most = asked.max_nodes if not known else DIRECT_REFINE_NODES * max(known)
                budget = asked.replace(max_nodes=min(asked.max_nodes, most))
                result = continue_in_R(
                    planning.bvp,
                    1.0,
                    t,
                    y,
                    budget,
                    "off",
                    R_max,
                    progress,
                    deadline=deadline,
                    start_nodes=first_nodes,
                )
                return Outcome(result, method)

            yield _refined_how(direct.start), refine
    finally:
        for handle in later.values():
            handle.cancel()


def _agreed_minimum(ocp, ends: list, found: list[Extremal]) -> Extremal | None:
    """The local minimum the first direct start was refined to, when every one of
    ``DIRECT_STARTS`` gave a usable direct solution (``ends``, in the order solved), each after
    the first is the first's (the same KKT point: costs within 1e-6) or matches that minimum,
    and no start found a cheaper one; else None.

    Starts as different as the coasting motion and the arm at rest, converging to one minimum,
    say that its basin holds both: the R-continuation from the coasting motion would be a third
    opinion, the dearest (on problem 1 about 2 s, against 1 s for the rest of the search; on
    the three-link example 80 s against 40 s), and in every case measured it found no cheaper
    minimum (benchmarks/variations.py). Starts that disagree (problem 1 at tf = 3 s: two
    minima) leave the continuation to run. The first start's own direct solution is not
    compared with its refinement: on 100 intervals an elastic mode's states may differ by more
    than ``DIRECT_SAME_STATES`` from the refined ones (the three-link example).
    """
    if len(ends) < len(DIRECT_STARTS):
        return None
    first = ends[0]
    reached = [e for e in found if e.how.startswith(_refined_how(first.start))]
    if not reached or not reached[0].minimum:
        return None
    minimum = reached[0]
    if any(e.minimum and e.cost < minimum.cost for e in found):
        return None
    for direct in ends[1:]:
        if not (_matches(ocp, direct, first, 1e-6) or _matches(ocp, direct, minimum)):
            return None
    return minimum


def _refined_how(start: str) -> str:
    """How the extremal refined from the direct start ``start`` was found (its ``how``)."""
    return f"direct start ({start}) refined at the requested R"


def _refinement_mesh(
    t: np.ndarray, y: np.ndarray, tol: float, most: int
) -> tuple[np.ndarray, np.ndarray]:
    """A direct solution's guess ``(t, y)`` on the mesh the residual model predicts for ``tol``
    from its cubic spline (:func:`flexbvp.solvers.mesh.coarsen`), never coarser than ``t``, at
    most ``most`` nodes.

    The refinement's first solve is held to ``tol``, unscaled. On the direct mesh itself
    collocation cannot see what the coarse trapezoid rule smeared (an elastic mode of a few
    intervals' period): measured on the 3x2 arm of benchmarks/bench_scaling.py (joint-velocity
    objective, 101 nodes), Newton's iterates wandered to 8078 nodes and failed; from the 367
    nodes predicted for 1e-3 it converged in 6 iterations on 1449.
    """
    spline = make_interp_spline(t, y.T, k=3)
    mesh, values = coarsen(t, y, lambda s: spline(s).T, tol=tol, max_nodes=most)
    if mesh.size <= t.size:
        return t, y
    return mesh, values


def _matches(ocp, direct, other, rtol: float = DIRECT_SAME_COST) -> bool:
    """A direct solution on a coarse mesh that is ``other`` (a converged Extremal, or another
    direct solution): costs within ``rtol``, states within 5 % of each component's range."""
    if isinstance(other, Extremal):
        if not other.converged:
            return False
        x = np.asarray(other.solution.sol(direct.t))[: ocp.layout.N]
    else:
        x = other.x
    if abs(direct.cost - other.cost) > rtol * max(abs(other.cost), 1e-300):
        return False
    return _states_close(x, direct.x, DIRECT_SAME_STATES)


def search(
    planning,
    start: float,
    t: np.ndarray,
    y: np.ndarray,
    options,
    schedule: str | Sequence[float],
    R_max: float,
    progress: Callable[[str], None],
    *,
    guess_kind: str = "coasting",
) -> SearchOutcome:
    """Run the paths ``options.starts`` allows from the first guess ``(t, y)``; see the module.

    ``planning.bvp(p)`` is the boundary problem at control weight ``p R``; ``start`` the first
    ``p`` of the R-continuation. ``guess_kind`` says what ``(t, y)`` is: ``"coasting"``, or
    ``"minimum velocity"`` when coasting could not follow the task. The continuation from a large
    R then starts from a motion its optimum does not want (at large R the optimum is close to
    coasting, which is not possible there), so the direct starts go first, and the continuation
    runs only when they find no minimum.
    """
    family, ocp = planning.bvp, planning.ocp
    began = time.perf_counter()
    deadline = None if options.time_limit is None else began + options.time_limit
    allowed = options.paths
    guard = MinimumBranchGuard(ocp) if options.guard else None
    found: list[Extremal] = []
    failures: list[Extremal] = []
    notes: list[str] = []

    def record(how: str, outcome: Outcome) -> Extremal:
        extremal = _extremal(ocp, how, outcome, guard)
        if extremal.converged:
            if any(_same(ocp, extremal, other) for other in found):
                progress(f"{how}: the same extremal as before (cost {extremal.cost:.6g})")
            else:
                found.append(extremal)
                progress(f"{how}: an extremal of cost {extremal.cost:.6g}, {extremal.verdict}")
        else:
            failures.append(extremal)
        return extremal

    def out_of_time() -> bool:
        return deadline is not None and time.perf_counter() > deadline

    loose_guard = MinimumBranchGuard(ocp, jacobi=False) if options.guard else None
    spent = [0]  # node-iterations of every path so far

    def run_path(how: str, runner: Callable[..., Outcome]) -> Extremal:
        """Run a path; once a minimum is known, to the loose tolerance only, within a work
        bound, and refined to ``tol`` only when it could be the result (module docstring,
        "Polishing and the work bound")."""
        minima = [e.cost for e in found if e.minimum]
        if not minima:
            outcome = runner(options, guard, None)
            spent[0] += outcome.result.work
            return record(how, outcome)
        loose = StepPolicy().loose_tol(options.tol)
        asked = options.replace(tol=loose) if loose > options.tol else options
        outcome = runner(asked, loose_guard, PATH_WORK * spent[0])
        spent[0] += outcome.result.work
        rough = _rough_extremal(ocp, how, outcome)
        if not rough.converged:
            failures.append(rough)
            return rough
        same = [e for e in found if _close(ocp, rough, e)]
        if same:
            progress(
                f"{how}: the extremal found before (cost {rough.cost:.6g} at tol {loose:g}, "
                f"{same[0].cost:.6g} at tol {options.tol:g})"
            )
            return same[0]
        if rough.cost > (1.0 + POLISH_MARGIN) * min(minima):
            rough.how = f"{how} (solved to tol {loose:g}, dearer than a minimum: not refined)"
            rough.check = second_order_check(ocp, _swept(rough.result), 1.0)
            if rough.check is not None and rough.check.checked:
                rough.verdict = "local minimum" if rough.check.minimum else "not a minimum"
            found.append(rough)
            progress(
                f"{how}: an extremal of cost {rough.cost:.6g} at tol {loose:g}; not refined to "
                f"tol {options.tol:g}, the minimum of cost {min(minima):.6g} is cheaper"
            )
            return rough
        if loose <= options.tol:  # solved to tol already
            return record(how, outcome)
        progress(
            f"{how}: cost {rough.cost:.6g} at tol {loose:g}; refining it to tol {options.tol:g}"
        )
        # from the mesh the residual model predicts for tol (flexbvp.solvers.mesh, "Refining")
        scale = auto_scale(rough.solution.y)
        most = max(np.size(rough.solution.t), options.max_nodes // 2)
        t_start, y_start = _predicted_mesh(rough.solution, options.tol, most)
        polished = continue_in_R(
            family,
            1.0,
            t_start,
            y_start,
            options,
            "off",
            R_max,
            progress,
            deadline=deadline,
            scale=scale,
        )
        spent[0] += polished.work
        polished.steps = list(outcome.result.steps) + list(polished.steps)
        return record(how, Outcome(polished, outcome.method, outcome.fallback))

    first = "shooting" if options.method == "shooting" else "collocation"
    # a guess the caller gave is the path they asked for: no other starts then
    guess_is_free = schedule == "auto" or options.starts != "auto"
    main_path, main = "", None
    direct_ends: list = []
    if "direct" in allowed and guess_is_free:
        # the cheap paths first: what they find bounds the work of the continuation
        for how, refine in _direct_paths(
            planning, (t, y), found, options, first, R_max, progress, deadline, direct_ends
        ):
            run_path(how, refine)
    agreed = _agreed_minimum(ocp, direct_ends, found) if options.starts == "auto" else None
    if agreed is not None:
        progress(
            f"the {len(direct_ends)} direct starts all ended on the minimum of cost "
            f"{agreed.cost:.6g}; the R-continuation is not run (solver.starts lists it to run it)"
        )
    without_continuation = agreed is not None or (
        guess_kind == "minimum velocity" and any(e.minimum for e in found)
    )
    if "continuation" in allowed and not without_continuation and not out_of_time():
        main_path = "R-continuation from the first guess"

        def continue_from_guess(asked, accept, max_work) -> Outcome:
            return continue_with_fallback(
                family,
                start,
                t,
                y,
                asked.replace(fallback=False),
                schedule,
                R_max,
                progress,
                accept_step=accept,
                deadline=deadline,
                max_work=max_work,
            )

        main = run_path(main_path, continue_from_guess)
    if ocp.final and not any(e.minimum for e in found) and schedule == "auto" and not out_of_time():
        how = "continuation of the final values from the free-end solution"
        result = ease_final_states(
            planning, start, t, y, options, schedule, R_max, progress, deadline=deadline
        )
        record(how, Outcome(result, first))
    settled = any(e.minimum for e in found)
    # small steps cannot help when the solve at the start itself failed (the same solve again)
    started = main is None or main.converged or main.result.parameter is not None
    if (
        "cautious" in allowed
        and not settled
        and started
        and schedule == "auto"
        and not out_of_time()
    ):
        how = "R-continuation in small steps"
        progress(
            f"{how}: from the first guess, factors of at most {CAUTIOUS_POLICY.max_factor:.3g}"
        )
        result = continue_in_R(
            family,
            start,
            t,
            y,
            options,
            schedule,
            R_max,
            progress,
            policy=CAUTIOUS_POLICY,
            accept_step=guard,
            deadline=deadline,
        )
        record(how, Outcome(result, first))
    if (
        "direct" in allowed
        and guess_is_free
        and not any(e.minimum for e in found)
        and schedule == "auto"
        and not out_of_time()
    ):
        intervals = min(DIRECT_INTERVALS, options.max_nodes // 2)
        mesh = np.linspace(0.0, ocp.t_final, intervals + 1)
        coasting = np.array([np.interp(mesh, t, row) for row in y[: ocp.layout.N]])
        raised = continue_from_raised_direct(
            planning, coasting, mesh, options, start, R_max, progress, deadline
        )
        if raised is not None:
            record(*raised)
    if (
        "shooting" in allowed
        and not found
        and options.method == "auto"
        and options.fallback
        and failures
        and not out_of_time()
    ):
        best = max(failures, key=lambda e: -(e.result.parameter or np.inf))
        outcome = shooting_fallback(
            family, start, t, y, best.result, options, schedule, R_max, progress, deadline
        )
        record("multiple shooting from the best collocation iterate", outcome)
    if out_of_time():
        notes.append(
            f"the time limit ({options.time_limit:g} s) ended the search; the result is the best "
            "found until then"
        )
    everything = found + failures
    if not everything:  # nothing ran (no path allowed): the plain continuation
        outcome = continue_with_fallback(
            family,
            start,
            t,
            y,
            options,
            schedule,
            R_max,
            progress,
            accept_step=guard,
            deadline=deadline,
        )
        everything = [_extremal(ocp, "R-continuation from the first guess", outcome, guard)]
    chosen = min(everything, key=_rank)
    # the extremal the default path ended on (one found before by another path, maybe)
    ended = main if main is not None and main.converged else None
    if ended is not None and ended is not chosen and chosen.minimum:
        kind = "a local minimum" if ended.minimum else "an extremal"
        notes.append(
            f"the {main_path} found {kind} of cost {ended.cost:.6g}; "
            f"{chosen.how} found a cheaper minimum ({chosen.cost:.6g}), which is returned"
        )
    index = found.index(chosen) if chosen in found else None
    return SearchOutcome(
        Outcome(chosen.result, chosen.method, chosen.fallback),
        found,
        index,
        notes,
        chosen.check,
    )
