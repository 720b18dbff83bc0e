"""How a problem is solved: one explicit, immutable options object (docs/solver.md).

A problem file's ``solver:`` section fills it (:meth:`SolveOptions.from_problem`); a library
caller may build or ``replace`` one and pass it to :func:`flexbvp.solve`. Nothing else steers
the solve: no module-level switches.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import TYPE_CHECKING

from .config.schema import SEARCH_PATHS

if TYPE_CHECKING:  # imported where used: `flexbvp check` reads the options but runs no solver
    from .solvers.settings import ContinuationSettings

METHODS = ("auto", "collocation", "collocation6", "shooting")
STARTS = SEARCH_PATHS


@dataclass(frozen=True)
class SolveOptions:
    """Every setting of a solve.

    Attributes
    ----------
    method : {"auto", "collocation", "collocation6", "shooting"}
        ``auto``: collocation, then (if ``fallback``) multiple shooting from its best iterate;
        ``collocation6``: the sixth-order collocation (:mod:`flexbvp.solvers.lobatto`).
    tol : float
        Tolerance of the boundary-value method at the requested R.
    max_nodes : int
        Largest collocation mesh (the continuation gives each step a smaller budget).
    continuation : "auto", "off" or tuple of float
        Continuation in R: adaptive steps, none (start at the requested R), or the list of R
        scalings to visit (each a multiple of the requested R, ending at 1).
    start_control_weight : float
        The continuation starts where the largest eigenvalue of R equals this: the control term
        then outweighs the state term by orders of magnitude, so the optimum is a small
        correction of the coasting first guess.
    fallback : bool
        With ``method = "auto"``: try multiple shooting after collocation fails.
    arcs : int or None
        Number of shooting arcs (None: placed from the growth and oscillation rates).
    dense_unknowns : int or None
        Shooting's linear algebra: a dense solve up to this many unknowns, sparse LU beyond
        (None: the method's default).
    guess_nodes : int
        Nodes of the first guess (at most half of ``max_nodes``).
    guess_time_limit : float
        Seconds the first guess may take; a guess that needs longer is refused as input that
        cannot be planned in reasonable time (naming ``task.t_final``).
    starts : "auto" or tuple of str
        The paths of the search for the best minimum (:mod:`flexbvp.search.strategy`):
        ``"continuation"``, ``"cautious"``, ``"direct"``, ``"shooting"``, ``"modes"``,
        ``"homotopy"``; ``"auto"``: all of them (``cautious`` only when ``continuation`` did not
        end on a minimum, ``shooting`` only when nothing converged, ``modes`` and ``homotopy``
        only when no other path ended on a minimum; :mod:`flexbvp.search.modes`,
        :mod:`flexbvp.search.automatic`).
    guard : bool
        Refuse continuation steps that leave the branch of minima
        (:class:`flexbvp.search.guards.MinimumBranchGuard`).
    time_limit : float or None
        Seconds the whole solve may take; when they run out the best result so far is returned,
        marked as such (None: no limit).
    memory_limit : int or None
        Bytes each collocation solve may use (None: a fraction of the machine's memory;
        :mod:`flexbvp.solvers.memory`).
    parallel : bool
        Solve the search's direct starts at once, each after the first in a forked process,
        where that is safe (Linux, a second core, no other thread in the process;
        :mod:`flexbvp.search.background`); False: in turn. The result is the same.
    """

    method: str = "auto"
    tol: float = 1e-6
    max_nodes: int = 100000
    continuation: str | tuple[float, ...] = "auto"
    start_control_weight: float = 1.0
    fallback: bool = True
    arcs: int | None = None
    dense_unknowns: int | None = None
    guess_nodes: int = 101
    guess_time_limit: float = 60.0
    starts: str | tuple[str, ...] = "auto"
    guard: bool = True
    time_limit: float | None = None
    parallel: bool = True
    memory_limit: int | None = None

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {', '.join(METHODS)} (got {self.method!r})")
        if not (self.tol > 0 and self.max_nodes >= 4 and self.start_control_weight > 0):
            raise ValueError("tol and start_control_weight must be > 0 and max_nodes >= 4")
        if not (self.guess_nodes >= 2 and self.guess_time_limit > 0):
            raise ValueError("guess_nodes must be >= 2 and guess_time_limit > 0")
        if self.time_limit is not None and not self.time_limit > 0:
            raise ValueError(f"time_limit must be > 0 s (got {self.time_limit})")
        if self.starts != "auto":
            if isinstance(self.starts, str):
                object.__setattr__(self, "starts", (self.starts,))
            unknown = [name for name in self.starts if name not in STARTS]
            if unknown or not self.starts:
                raise ValueError(
                    f"starts must be 'auto' or a list of {', '.join(STARTS)} (got {self.starts!r})"
                )

    @classmethod
    def from_problem(cls, problem, **overrides) -> SolveOptions:
        """The options that ``problem.solver`` asks for, with ``overrides`` (None: not set)."""
        solver = problem.solver
        settings = {
            "method": solver.method,
            "tol": solver.tol,
            "max_nodes": solver.max_nodes,
            "continuation": solver.continuation,
            "arcs": solver.arcs,
            "starts": getattr(solver, "starts", "auto"),
            "time_limit": getattr(solver, "time_limit", None),
            "memory_limit": getattr(solver, "memory_limit", None),
        }
        settings.update({key: value for key, value in overrides.items() if value is not None})
        return cls(**settings)

    @property
    def paths(self) -> tuple[str, ...]:
        """The search paths ``starts`` allows (all of :data:`STARTS` for ``"auto"``)."""
        return STARTS if self.starts == "auto" else tuple(self.starts)

    def continuation_settings(
        self, display_scale: float = 1.0, deadline: float | None = None
    ) -> ContinuationSettings:
        """The R-continuation these options ask for (:mod:`flexbvp.solvers.settings`): its
        method and the method's options, ``tol``, ``max_nodes``, the schedule, ``deadline``;
        ``display_scale`` (the largest eigenvalue of R) shows ``p`` as ``R = display_scale p``;
        with ``method: auto`` and ``fallback``, shooting's options for the retry."""
        from .solvers.settings import ContinuationSettings

        shooting: dict = {"arcs": self.arcs} if self.arcs else {}
        if self.dense_unknowns is not None:
            shooting["dense_unknowns"] = self.dense_unknowns
        method = self.method if self.method in ("shooting", "collocation6") else "collocation"
        schedule = self.continuation
        return ContinuationSettings(
            method=method,
            method_options=shooting if method == "shooting" else self._collocation_options,
            tol=self.tol,
            max_nodes=self.max_nodes,
            schedule=schedule if isinstance(schedule, str) else tuple(map(float, schedule)),
            deadline=deadline,
            display_scale=display_scale,
            name="R",
            fallback_options=shooting if self.method == "auto" and self.fallback else None,
        )

    @property
    def _collocation_options(self) -> dict:
        return {} if self.memory_limit is None else {"memory_limit": self.memory_limit}

    def replace(self, **changes) -> SolveOptions:
        return dataclasses.replace(self, **changes)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)
