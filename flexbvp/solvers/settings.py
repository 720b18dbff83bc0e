"""How a continuation is run, as one frozen object: :class:`ContinuationSettings`.

:func:`flexbvp.solvers.continuation.continuation` and the R-continuations of
:mod:`flexbvp.solvers.auto` take everything but the problem family, its two ends, the first
guess, the events and the guard from here. A caller builds it once (the planner from its
``SolveOptions``) and derives a variant with :meth:`~ContinuationSettings.replace` or
:meth:`~ContinuationSettings.loosened`, never by rewriting the options it came from.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .base import BVPSolution
from .step_control import StepPolicy

__all__ = ["ContinuationSettings", "Method"]

#: A method: ``solve(bvp, t, y, *, tol, max_nodes, **options) -> BVPSolution``.
Method = Callable[..., BVPSolution]


@dataclass(frozen=True)
class ContinuationSettings:
    """Every setting of a continuation besides its family, ends, guess, events and guard.

    Attributes
    ----------
    method : str or callable
        A name in ``flexbvp.solvers.METHODS`` or a function with the method contract.
    method_options : mapping
        Passed to the method (``bc_tol`` for collocation, ``arcs`` for shooting); an option the
        method does not take is its ``TypeError``, not ignored.
    tol : float
        The tolerance at the target (every earlier solve: ``policy.loose_tol(tol)``).
    max_nodes : int
        The most nodes any solve may use (docs/solver.md, "Node budget").
    schedule : "auto", "off" or tuple of float
        Adaptive steps, one solve at the target, or the listed parameter values.
    policy : StepPolicy
        The step rule (:mod:`flexbvp.solvers.step_control`).
    deadline : float or None
        A ``time.perf_counter()`` value after which no further step starts.
    max_work : int or None
        No further step starts once the solves used more node-iterations than this.
    display_scale : float
        Events show the parameter ``p`` as ``name = display_scale * p`` (the R-continuation:
        ``R = R_max p``); it changes nothing else.
    name : str
        The parameter's name in events and messages.
    scale : "auto", ndarray or None
        Each step's ``BVP.scale``: from the last converged solution, fixed, or none.
    remesh : bool
        Re-mesh every warm start with :func:`flexbvp.solvers.mesh.coarsen`.
    start_nodes : int or None
        The node budget of the first solve at the start (None: ``max_nodes``).
    fallback_options : mapping or None
        ``method: auto``: multiple shooting's options for the retry after collocation fails
        (:func:`flexbvp.solvers.auto.continue_with_fallback`); None: no retry.
    fallback_method : str or callable
        The method of that retry (``"shooting"``; another with the method contract in tests).
    """

    method: str | Method = "collocation"
    method_options: Mapping[str, Any] = field(default_factory=dict)
    tol: float = 1e-6
    max_nodes: int = 100000
    schedule: str | tuple[float, ...] = "auto"
    policy: StepPolicy = field(default_factory=StepPolicy)
    deadline: float | None = None
    max_work: int | None = None
    display_scale: float = 1.0
    name: str = "p"
    scale: str | np.ndarray | None = "auto"
    remesh: bool = True
    start_nodes: int | None = None
    fallback_options: Mapping[str, Any] | None = None
    fallback_method: str | Method = "shooting"

    def __post_init__(self) -> None:
        if not isinstance(self.policy, StepPolicy):
            raise TypeError(f"`policy` must be a StepPolicy, got {type(self.policy)!r}")
        if isinstance(self.scale, str) and self.scale != "auto":
            raise ValueError(f"`scale` must be 'auto', an array or None, got {self.scale!r}.")
        if not isinstance(self.name, str) or not self.name:
            raise ValueError(f"`name` must be a non-empty string, got {self.name!r}.")
        shown = float(self.display_scale)
        if not (math.isfinite(shown) and shown > 0):
            raise ValueError(f"`display_scale` must be a finite number > 0, got {shown}.")
        if not isinstance(self.schedule, str) and isinstance(self.schedule, Sequence):
            object.__setattr__(self, "schedule", tuple(float(v) for v in self.schedule))

    def replace(self, **changes) -> ContinuationSettings:
        return dataclasses.replace(self, **changes)

    @property
    def loose_tol(self) -> float:
        """The tolerance of the solves before the target (``policy.loose_tol(tol)``)."""
        return self.policy.loose_tol(self.tol)

    def loosened(self) -> ContinuationSettings:
        """These settings at the loose tolerance: what a path that only needs to know where it
        ends is solved to (docs/solver.md, "Polishing and the work bound")."""
        loose = self.loose_tol
        return self if loose <= self.tol else self.replace(tol=loose)

    def shooting(self) -> ContinuationSettings:
        """The fallback's continuation: multiple shooting with its options, under the default
        step rule, with no work bound and the whole node budget at the start."""
        return self.replace(
            method=self.fallback_method,
            method_options=dict(self.fallback_options or {}),
            policy=StepPolicy(),
            max_work=None,
            start_nodes=None,
            scale="auto",
        )
