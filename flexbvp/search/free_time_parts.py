"""The parts of the free-time search (:mod:`flexbvp.search.free_time`) that solve nothing:
the fixed-time problem in scaled time, the search's records (:class:`Phase`,
:class:`FreeTimeResult`), the path of the time weight in the release, and small helpers."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field

import numpy as np

from ..events import Step, emit
from ..solvers.base import BVP, BVPSolution
from ..solvers.continuation_records import StepRecord, auto_scale
from ..solvers.free_time import AutonomousProblem
from ..solvers.mesh import coarsen
from ..solvers.settings import ContinuationSettings

__all__ = ["FreeTimeResult", "Phase", "Plan", "WeightPath", "fixed_final_time"]


def fixed_final_time(problem: AutonomousProblem, t_final: float) -> BVP:
    """``problem`` with ``tf = t_final`` held, in ``tau = t / tf`` on ``[0, 1]``:
    ``dy/dtau = tf f(y)`` and the fixed-time boundary conditions."""
    tf = float(t_final)

    def fun(tau, y):
        return tf * np.asarray(problem.fun(y), dtype=float)

    def fun_jac(tau, y):
        return tf * np.asarray(problem.fun_jac(y), dtype=float)

    return BVP(fun, problem.bc, 0.0, 1.0, int(problem.n), fun_jac=fun_jac, bc_jac=problem.bc_jac)


@dataclass(frozen=True)
class Plan:
    """A plan of the problem with tf free, the start of :func:`solve_free_time` in place of the
    fixed-time phases (the direct method's within the limits).

    Attributes
    ----------
    tau : ndarray, shape (m,)
        From 0 to 1.
    y : ndarray, shape (n, m)
        The states and costate estimates (physical time).
    t_final : float
    """

    tau: np.ndarray
    y: np.ndarray
    t_final: float

    def side(self, t_range: tuple[float, float]) -> str | None:
        """The bound of ``t_range`` the plan's tf is at (to ``1e-9`` relative), or None."""
        low, high = t_range
        if self.t_final <= low * (1.0 + 1e-9):
            return "lower"
        return "upper" if self.t_final >= high * (1.0 - 1e-9) else None


@dataclass(frozen=True)
class Phase:
    """One phase of the search, for the record.

    Attributes
    ----------
    name : str
        "fixed", "release", "smoothing" or "bound".
    success : bool
    message : str
    t_final : float
        tf at the phase's end (its last solution).
    eps : float or None
        The barriers' weight the phase ended at.
    steps : list of StepRecord
        Its solves (a single solve: one record).
    time_s : float
    """

    name: str
    success: bool
    message: str
    t_final: float
    eps: float | None
    steps: list = field(default_factory=list)
    time_s: float = 0.0


@dataclass
class FreeTimeResult:
    """What :func:`solve_free_time` returns, converged or not.

    Attributes
    ----------
    success : bool
        The whole path ran: tf released (or a bound found active with the right KKT sign), the
        smoothing at its target.
    status : int
        0, or :data:`STATUS_FIXED_TIME`, :data:`STATUS_RELEASE`, ``STATUS_LIMITS`` (the
        smoothing stopped short), :data:`STATUS_BOUND`, or the method's own code.
    message : str
    t_final : float
        The last solution's tf (s).
    bound : {"lower", "upper"} or None
        The bound of the range tf is held at, or None (tf interior, the transversality holds;
        or tf given: ``t_range`` None).
    stationarity : float
        ``w + H(tf)``: zero (to the solve's tolerance) inside the range, ``>= 0`` at the lower
        bound, ``<= 0`` at the upper.
    hamiltonian_spread : float
        ``max |H - H(tf)|`` over the mesh: how constant the Hamiltonian is (it is along an
        extremal of an autonomous problem).
    solution : BVPSolution
        The last solution in ``tau`` on ``[0, 1]`` (``n`` rows: tf is ``t_final``).
    eps : float or None
        The barriers' weight of ``solution`` (None without limits).
    phases : list of Phase
    weight : float
    t_range : (float, float)
    """

    success: bool
    status: int
    message: str
    t_final: float
    bound: str | None
    stationarity: float
    hamiltonian_spread: float
    solution: BVPSolution
    eps: float | None
    phases: list[Phase]
    weight: float
    t_range: tuple[float, float]

    @property
    def steps(self) -> list:
        """Every solve of every phase, in order."""
        return [step for phase in self.phases for step in phase.steps]

    @property
    def mesh(self) -> np.ndarray:
        """The solution's mesh in physical time, on ``[0, t_final]``."""
        return self.t_final * np.asarray(self.solution.t, dtype=float)

    def sol(self, t) -> np.ndarray:
        """The solution at physical times ``t`` (s) in ``[0, t_final]``."""
        return np.asarray(self.solution.sol(np.asarray(t, dtype=float) / self.t_final))


@dataclass(frozen=True)
class WeightPath:
    """Phase 2's continuation parameter ``q`` and the weight ``w(q)`` it stands for: ``q = w``
    itself from ``w0`` to ``w`` when both are positive (steps by factors), else ``q`` in
    ``[1, 2]`` with ``w(q) = w0 + (q - 1)(w - w0)`` (the continuation's parameter is positive
    and moves by factors)."""

    natural: float  # w0 = -H0: the weight at which the fixed-time extremal is the optimum
    asked: float

    @property
    def geometric(self) -> bool:
        return self.natural > 0.0 and self.asked > 0.0

    @property
    def start(self) -> float:
        return self.natural if self.geometric else 1.0

    @property
    def target(self) -> float:
        return self.asked if self.geometric else 2.0

    def weight(self, q: float) -> float:
        if self.geometric:
            return float(q)
        return self.natural + (float(q) - 1.0) * (self.asked - self.natural)

    def settings(self, settings: ContinuationSettings) -> ContinuationSettings:
        """The first step the whole way (Newton from the fixed-time solution), shortened only
        when it fails."""
        whole = max(self.target / self.start, self.start / self.target)
        if whole <= 1.0 + 1e-12:
            return settings.replace(schedule="off")
        policy = dataclasses.replace(
            settings.policy,
            initial_factor=whole,
            max_factor=max(whole, settings.policy.max_factor),
        )
        return settings.replace(schedule="auto", policy=policy, name="time weight")


def split_final_time(solution: BVPSolution) -> tuple[BVPSolution, float]:
    """A solution in ``z = [y; tf]`` as ``(solution in y, tf)``."""
    tf = float(np.asarray(solution.y)[-1, 0])
    full = solution.sol
    n = solution.y.shape[0] - 1
    solution.y = np.asarray(solution.y)[:n]
    solution.sol = lambda x: np.asarray(full(x))[:n]
    return solution, tf


def warm_start(solution: BVPSolution, tol: float, max_nodes: int):
    """``solution`` on the mesh its residual predicts for ``tol`` (collocation only ever adds
    nodes: a walk of warm starts would ratchet them up)."""
    t, y = np.asarray(solution.t), np.asarray(solution.y)
    if not callable(solution.sol) or t.size < 4:
        return t, y
    return coarsen(t, y, solution.sol, scale=auto_scale(y), tol=tol, max_nodes=max_nodes)


def secant_zero(t0: float, f0: float, t1: float, f1: float) -> float:
    """The zero of the line through ``(t0, f0)`` and ``(t1, f1)`` (``f0 f1 < 0``)."""
    return float(t0 - f0 * (t1 - t0) / (f1 - f0))


def step_record(solution: BVPSolution, p: float = 1.0):
    """A single solve as a continuation's :class:`StepRecord` (at ``p``)."""
    return StepRecord(
        float(p),
        bool(solution.success),
        int(solution.nodes),
        int(solution.niter),
        float(solution.time_s),
        str(solution.message),
    )


def walk_step_event(events, steps, factor: float) -> None:
    """The walk's last solve (``steps[-1]``) as a :class:`~flexbvp.events.Step`, as a
    continuation's step is reported."""
    step = steps[-1]
    emit(
        events,
        Step(
            len(steps),
            step.p,
            f"t_final = {step.p:.6g} s",
            f"factor {factor:.3g}",
            "converged" if step.success else "failed",
            "" if step.success else step.message,
            step.nodes,
            step.niter,
            step.time_s,
            factor,
            kind="walk",
        ),
    )
