"""What a continuation records: each solve (:class:`StepRecord`), the step a guard is shown
(:class:`StepCandidate`), the run's result (:class:`ContinuationResult`), and the component
scales a step is solved with (:func:`auto_scale`).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import ArrayLike

from .base import BVP, BVPSolution

# auto_scale bounds, see its docstring.
SCALE_RELATIVE_FLOOR = 1e-8
SCALE_ABSOLUTE_FLOOR = 1e-12

# What solve_bvp says when a solve would need more nodes than it was given: the one place its
# message is read (StepRecord.out_of_nodes).
NODES_EXCEEDED = "The maximum number of mesh nodes is exceeded"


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

    @property
    def out_of_nodes(self) -> bool:
        """Whether the method stopped because the step's node budget was exceeded."""
        return self.message.startswith(NODES_EXCEEDED)

    @property
    def did_not_converge(self) -> bool:
        """Whether the method itself failed on the step: not for its node budget, nor refused
        by ``accept_step`` after converging."""
        return not self.success and not self.out_of_nodes and not self.refused


#: Short of a failed value (:func:`short_of_a_newton_failure`) the own mesh is kept only while it
#: is small: at most a step's least node budget (``StepPolicy.node_budget_floor``), or this many
#: times the nodes of the mesh ``coarsen`` gives the step. The stalled plans needed their own
#: meshes, a few times the coarsened ones; a mesh refined far beyond what the solution needs
#: (as a last chance's, for Newton iterates that wandered) only makes every later step dearer
#: (docs/solver.md, "Warm start and re-meshing"; benchmarks/results/smoothing_stalls.md).
OWN_MESH_MOST = 3


def short_of_a_newton_failure(steps: Sequence[StepRecord], p: float, target: float) -> bool:
    """Whether a walk accepted at ``p`` has not yet passed, towards ``target``, the last of
    ``steps`` on which the method failed to converge, and its last step did not fail for its
    node budget nor was refused. The continuation driver then keeps the last solution's own
    mesh for the next step, the retreat and the steps back to the failed value alike: the mesh
    coarsened for that value is where the method failed (docs/solver.md, "Warm start and
    re-meshing")."""
    failed = [step.p for step in steps if step.did_not_converge]
    if not failed or not (steps[-1].success or steps[-1].did_not_converge):
        return False
    return abs(math.log(target / p)) > abs(math.log(target / failed[-1]))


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
        return work_of(self.steps)


def work_of(steps: Sequence[StepRecord]) -> int:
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
