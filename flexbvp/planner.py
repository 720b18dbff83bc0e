"""From a problem to the boundary problem a search solves, and from its answer to a Solution.

:func:`preflight` runs every check that needs no solve (in :mod:`flexbvp.problem_checks`, which
imports no solver, for ``flexbvp check``); :func:`build` derives (or loads from the code cache)
the arm's dynamics and the necessary conditions into a :class:`Planning`;
:func:`start_of` gives the first guess and where the R-continuation starts; :func:`solution_of`
turns what the search found into a :class:`~flexbvp.solution.Solution`. The search itself
(:mod:`flexbvp.search`) stands above this module and calls it; nothing here solves.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .exceptions import (
    ConfigError,
    GuessTimeLimitError,
    IntegrationError,
    NoFirstGuessError,
    SingularReductionError,
)
from .model.arm import Arm
from .ocp.final_states import FinalStates
from .ocp.generated_code import ocp_module
from .ocp.limits import limited_problem
from .ocp.objective import control_weight, state_weight
from .ocp.problem import OptimalControlProblem
from .ocp.redundancy import minimum_velocity_motion
from .ocp.task import Projection
from .ocp.timing import problem_on_path
from .options import SolveOptions
from .problem_checks import Preflight, preflight, start_scaling  # noqa: F401 (their old home)
from .solution import Solution, SolverStats
from .solver_steps import solver_step
from .solvers import BVP, BVPSolution
from .solvers.initial_guess import forward_guess


@dataclass
class Planning:
    """A problem built and ready to solve: arm, reduced dynamics, weights, start."""

    problem: object
    arm: Arm
    ocp: OptimalControlProblem
    projection: Projection
    # the final states enforced, and the ones dropped as implied by the task
    final_states: FinalStates = field(default_factory=FinalStates)

    def bvp(self, R_scale: float, on_singular: Callable[[float | None], None] | None = None) -> BVP:
        """The boundary problem at control weight ``R_scale * R``.

        A Newton iterate can pass through a configuration where the dependent joints cannot
        follow the task; there the right-hand side is undefined, which the solver must see as
        a failed iterate (non-finite values), not as an error of the problem.
        ``on_singular(time)`` is told each time (the search keeps them; the planning is not
        changed by a solve).
        """
        ocp = self.ocp
        return BVP(
            fun=_undefined_as_nan(
                lambda t, y: ocp.rhs(t, y, R_scale), lambda y: y.shape, on_singular
            ),
            bc=ocp.bc,
            a=0.0,
            b=ocp.t_final,
            n=2 * ocp.layout.N,
            fun_jac=_undefined_as_nan(
                lambda t, y: ocp.rhs_jacobian(t, y, R_scale),
                lambda y: (y.shape[0],) + y.shape,
                on_singular,
            ),
            bc_jac=ocp.bc_jacobian,
        )

    def first_guess(
        self, options: SolveOptions | None = None, progress: Callable[[str], None] | None = None
    ) -> tuple[np.ndarray, np.ndarray]:
        """``(t, y)`` of :meth:`first_guess_and_kind`."""
        t, y, _ = self.first_guess_and_kind(options, progress)
        return t, y

    def first_guess_and_kind(
        self, options: SolveOptions | None = None, progress: Callable[[str], None] | None = None
    ) -> tuple[np.ndarray, np.ndarray, str]:
        """The ``u = 0`` motion (the redundant joints coast) with zero costates.

        Sampled on at most half of ``options.max_nodes`` so that the solver has room to refine.
        When coasting cannot follow the task, or needs more than ``options.guess_time_limit``
        seconds of processor time, the rigid arm's minimum-velocity motion replaces it (kind
        ``"minimum velocity"``).
        """
        options = options or SolveOptions()
        ocp = self.ocp
        nu = ocp.layout.controls
        # on a tip path in s the path coordinate follows a cubic timing law (its acceleration
        # is the last control); the arm's redundant joints coast as on a path in t
        timing = timing_law(ocp) if ocp.layout.timing else None

        def coast(t, x):
            x = np.asarray(x, dtype=float)
            column = x.ndim == 1
            xs = x[:, None] if column else x
            u = np.zeros((nu, xs.shape[1]))
            if timing is not None:
                u[-1] = timing(np.atleast_1d(t))
            xdot = ocp.state_derivative(np.atleast_1d(t), xs, u)
            return xdot[:, 0] if column else xdot

        nodes = max(2, min(options.guess_nodes, options.max_nodes // 2))
        try:
            t, y = forward_guess(
                coast,
                ocp.x0,
                0.0,
                ocp.t_final,
                n_costates=ocp.layout.N,
                nodes=nodes,
                time_limit=options.guess_time_limit,
                progress=progress,
            )
            return t, y, "coasting"
        except GuessTimeLimitError as error:
            if timing is not None:
                raise NoFirstGuessError(f"no first guess could be built: {error}") from None
            # a final time far too long for the arm is refused before (preflight); this is an
            # arm whose elastic modes make the coasting motion slow to integrate
            why = f"the coasting motion is too slow to integrate ({error})"
            coasting = str(error)
        except (SingularReductionError, IntegrationError) as error:
            if timing is not None:  # the minimum-velocity motion is a path in t's
                raise NoFirstGuessError(
                    "no first guess could be built: with s on its cubic timing law, the "
                    f"coasting arm cannot follow the path ({error})"
                ) from None
            why = f"coasting cannot follow the task ({error})"
            coasting = str(error)
        (progress or (lambda message: None))(
            f"first guess: {why}; using the rigid arm's minimum-velocity motion instead"
        )
        return (*self._minimum_velocity_guess(nodes, coasting), "minimum velocity")

    def _minimum_velocity_guess(self, nodes: int, coasting: str) -> tuple[np.ndarray, np.ndarray]:
        ocp = self.ocp
        lay = ocp.layout
        theta0 = ocp.x0[lay.state_blocks["theta"]]
        try:
            t, theta, theta_dot = minimum_velocity_motion(
                self.arm, self.problem.task, theta0, nodes
            )
        except IntegrationError as error:
            raise NoFirstGuessError(
                f"no first guess could be built: coasting stopped ({coasting}) and so did the "
                f"rigid arm's minimum-velocity motion ({error})"
            ) from None
        y = np.zeros((2 * lay.N, t.size))
        y[lay.state_blocks["theta"]] = theta
        y[lay.state_blocks["theta_dot"]] = theta_dot
        return t, y


def timing_law(ocp) -> Callable[[np.ndarray], np.ndarray]:
    """``s_ddot(t)`` of the first guess on a tip path in s: the cubic ``s(t)`` on ``[0, tf]``
    from ``s(0) = 0`` at the start's ``s_dot(0)`` to ``s(tf) = 1`` at the fixed final
    ``s_dot(tf)`` (0 when free: the cubic then comes to rest at the end of the path)."""
    lay = ocp.layout
    tf = float(ocp.t_final)
    start = float(ocp.x0[lay.path_index + 1]) * tf  # ds/dtau at tau = 0
    end = float(ocp.final.get(lay.path_index + 1, 0.0)) * tf

    def acceleration(t: np.ndarray) -> np.ndarray:
        tau = np.asarray(t, dtype=float) / tf
        # the second derivative of the cubic Hermite basis: s(tau) = h01 + start h10 + end h11
        d2 = (6 - 12 * tau) + start * (6 * tau - 4) + end * (6 * tau - 2)
        return d2 / tf**2

    return acceleration


def _undefined_as_nan(function, shape, on_singular):
    def guarded(t, y):
        try:
            return function(t, y)
        except SingularReductionError as error:
            # told so that a failed solve can say when the arm could not follow the task
            if on_singular is not None:
                on_singular(error.time)
            return np.full(shape(y), np.nan)

    return guarded


def build(problem, progress: Callable[[str], None] | None = None) -> Planning:
    """Derive (or load from the cache) everything ``problem`` needs, without solving."""
    say = progress or (lambda message: None)
    checked = preflight(problem, say)
    arm = checked.arm
    module = ocp_module(arm.structure, problem.task.coordinates, problem.task.tip_point, say)
    redundant = tuple(j - 1 for j in problem.task.redundant_joints)
    n, r = arm.num_joints, arm.num_elastic
    if problem.task.path_parameter == "s":
        # the timing law planned too; s_dot >= 0 is a limit of every such problem, smoothed
        # with the file's (flexbvp.search.timing_law)
        ocp = problem_on_path(problem, arm, module, checked.x0, _path_ends(problem, checked))
        ocp = limited_problem(ocp, problem.limits, say)
    else:
        ocp = OptimalControlProblem(
            arm,
            module,
            problem.task.tip_jets,
            redundant,
            state_weight(problem.objective, n, r),
            control_weight(problem.objective),
            checked.x0,
            problem.task.t_final,
            checked.final.fixed,
        )
        if problem.limits.any:  # barriers; the search sets their weight (search.limited)
            ocp = limited_problem(ocp, problem.limits, say)
    return Planning(
        problem=problem,
        arm=arm,
        ocp=ocp,
        projection=checked.projection,
        final_states=checked.final,
    )


def _path_ends(problem, checked) -> dict[int, float]:
    """The fixed final components of a tip path in s: the arm's, and ``s(tf) = 1`` with
    ``s_dot(tf)`` when given (the path's end is where the motion ends)."""
    arm_size = 2 * (checked.arm.num_joints + checked.arm.num_elastic)
    final = dict(checked.final.fixed)
    final.setdefault(arm_size, 1.0)
    speed = problem.task.s_dot[1]
    if speed is not None:
        final.setdefault(arm_size + 1, float(speed))
    return final


def _schedule(setting):
    if setting in ("auto", "off"):
        return setting
    return tuple(float(v) for v in setting)


@dataclass(frozen=True)
class Start:
    """Where a search starts: the first guess ``(t, y)`` and what it is (``kind``: "coasting",
    "minimum velocity" or "given"), the first R scaling ``start`` of the R-continuation, its
    ``schedule``, and ``R_max`` (the largest eigenvalue of R, the unit of the events)."""

    t: np.ndarray
    y: np.ndarray
    kind: str
    start: float
    schedule: str | tuple[float, ...]
    R_max: float


def schedule_of(options: SolveOptions, guess=None, guess_R_scale: float | None = None):
    """The R-continuation's schedule: ``options.continuation``, "off" for a ``guess`` at the
    requested R when the schedule is "auto"."""
    schedule = _schedule(options.continuation)
    if guess is not None and guess_R_scale is None and schedule == "auto":
        return "off"
    return schedule


def start_of(
    planning: Planning,
    options: SolveOptions,
    guess: tuple[np.ndarray, np.ndarray] | None = None,
    guess_R_scale: float | None = None,
    progress: Callable[[str], None] | None = None,
) -> Start:
    """The :class:`Start` of a solve: the coasting first guess (or the rigid arm's minimum-
    velocity motion, :meth:`Planning.first_guess_and_kind`), or ``guess``, checked.

    A ``guess`` is at the requested R: the solve then starts there (no continuation, unless
    ``options.continuation`` lists values), or at ``guess_R_scale`` times it with the
    continuation ``options`` ask for.
    """
    say = progress or (lambda message: None)
    R_max, start = start_scaling(planning.ocp.R, options)
    schedule = schedule_of(options, guess, guess_R_scale)
    if guess is None:
        say("first guess: the coasting motion (u = 0)")
        t, y, kind = planning.first_guess_and_kind(options, say)
    else:
        kind = "given"
        t, y = _checked_guess(guess, planning.ocp)
        if guess_R_scale is not None:
            start = float(guess_R_scale)
    if schedule == "off":
        start = 1.0
    return Start(t, y, kind, start, schedule, R_max)


def solution_of(planning: Planning, found, started: float, R_max: float, start: float) -> Solution:
    """The :class:`~flexbvp.solution.Solution` of what a search ``found`` (a
    :class:`flexbvp.search.state.SearchOutcome`), begun at ``time.perf_counter()`` ``started``
    from the R scaling ``start``; ``R_max`` is the largest eigenvalue of R."""
    outcome = found.chosen
    result = outcome.result
    final: BVPSolution = result.solution
    R_scale = 1.0 if result.success else (result.parameter or start)
    stats = SolverStats(
        method=outcome.method,
        time_s=time.perf_counter() - started,
        nodes=int(final.nodes),
        iterations=int(sum(step.niter for step in result.steps)),
        max_residual=float(final.max_residual),
        continuation_steps=len(result.steps),
        steps=[solver_step(step, R_scale=step.p) for step in result.steps],
        fallback=outcome.fallback,
    )
    notes = [*planning.final_states.notes(), *found.notes]
    times = [t for t in found.crossings if t is not None]
    if not result.success and times:
        notes.append(
            "solver iterates reached configurations where the dependent joints cannot follow the "
            f"task ({len(found.crossings)} times, first at t = {min(times):.4g} s): the "
            "optimum may want to pass through a singular configuration; a different choice of "
            "redundant_joints may help"
        )
    if not result.success and result.parameter is not None and result.parameter != 1.0:
        notes.append(
            "the trajectory returned is the last converged continuation step, at "
            f"R = {result.parameter * R_max:.3g} instead of {R_max:.3g}"
        )
    # the result owns what it reports, diagnosed once (flexbvp.diagnostics)
    return Solution(
        planning,
        _with_message(final, result),
        stats,
        R_scale=R_scale,
        extremals=[
            _extremal_dict(e, k == found.chosen_index) for k, e in enumerate(found.extremals)
        ],
        second_order=found.check if result.success else None,
        notes=notes,
    )


def _checked_guess(guess, ocp):
    t, y = (np.asarray(a, dtype=float) for a in guess)
    rows = 2 * ocp.layout.N
    if t.ndim != 1 or y.shape != (rows, t.size):
        raise ConfigError(
            [
                f"guess: expected t of shape (m,) and y of shape ({rows}, m), "
                f"got {t.shape} and {y.shape}"
            ]
        )
    for name, values in (("t", t), ("y", y)):
        bad = np.argwhere(~np.isfinite(values))
        if bad.size:
            raise ConfigError(
                [
                    f"guess: {name} must be finite, but {name}{list(map(int, bad[0]))} is "
                    f"{values[tuple(bad[0])]} ({len(bad)} non-finite values)"
                ]
            )
    if not (abs(t[0]) <= 1e-12 * ocp.t_final and abs(t[-1] - ocp.t_final) <= 1e-9 * ocp.t_final):
        raise ConfigError(
            [f"guess: t must run from 0 to t_final = {ocp.t_final:g} (got {t[0]:g} to {t[-1]:g})"]
        )
    return t, y


def _with_message(final: BVPSolution, result) -> BVPSolution:
    final.success = bool(result.success)
    final.message = result.message if not result.success else final.message
    if not result.success and final.status == 0:
        final.status = 2
    return final


def _extremal_dict(extremal, chosen: bool) -> dict:
    return {
        "cost": extremal.cost,
        "J_deflection": extremal.J_deflection,
        "J_joint_velocity": extremal.J_joint_velocity,
        "second_order": extremal.verdict,
        "how": extremal.how,
        "method": extremal.method,
        "chosen": chosen,
    }
