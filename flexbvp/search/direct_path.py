"""The ``direct`` path: direct transcriptions from naive starts at the requested R, each refined
by the indirect method there (no continuation), the hybrid approach of von Stryk and Bulirsch.

They go first because they are cheap, and what they find bounds the work of every later path.
The starts after the first are solved in forked processes while the first is solved and refined
here (:mod:`flexbvp.search.background`, ``options.parallel``). When every start ends on one
minimum, the R-continuation is not run (``solver.starts: auto``; docs/solver.md, "The search").
"""

from __future__ import annotations

import dataclasses
import functools
import os
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import make_interp_spline

from ..direct import solve_direct, start_point, uniform_mesh
from ..direct.transcription import Transcription
from ..solvers.auto import Outcome
from ..solvers.continuation import continuation
from ..solvers.mesh import coarsen
from . import background
from .paths import run_bounded
from .state import Extremal, SearchState, states_close


@dataclass(frozen=True)
class DirectPolicy:
    """How the direct starts are made, and when one is an extremal already known."""

    # the naive starts (flexbvp.direct.starts), in the order solved
    starts: tuple[str, ...] = ("coasting", "rest")
    # the direct mesh: a transcription on it takes about a second; below the least, no path
    intervals: int = 100
    min_intervals: int = 10
    # a direct solution is a known extremal when its cost is within this (relative: the
    # trapezoid rule's error on that mesh) and its states within same_states of their ranges
    same_cost: float = 2e-2
    same_states: float = 5e-2
    # once a minimum is known, a refinement gets at most this many times its nodes: one that
    # needs more is not converging to a neighbour of it
    refine_nodes: int = 4
    # the refinement's first solve (unscaled, from the direct mesh) gets at most this many
    # times the direct mesh's nodes; the solves after it start from its converged solution
    start_nodes: int = 20


DIRECT_POLICY = DirectPolicy()


def refined_how(start: str) -> str:
    """How the extremal refined from the direct start ``start`` was found (its ``how``)."""
    return f"direct start ({start}) refined at the requested R"


class DirectPath:
    """The ``direct`` path (module docstring)."""

    name = "direct"

    def __init__(self, policy: DirectPolicy = DIRECT_POLICY) -> None:
        self.policy = policy

    def wanted(self, state: SearchState) -> bool:
        # a guess the caller gave is the path they asked for: no other starts then
        options = state.options
        guess_is_free = state.schedule == "auto" or options.starts != "auto"
        return self.name in options.paths and guess_is_free

    def run(self, state: SearchState) -> Extremal | None:
        policy, ocp = self.policy, state.ocp
        # the refinement starts on the direct mesh: leave it room within the node budget
        intervals = min(policy.intervals, state.options.max_nodes // 2)
        last = None
        if intervals >= policy.min_intervals:
            mesh = uniform_mesh(ocp.t_final, intervals)
            # the first guess (the coasting motion, or what replaced it) on the direct mesh
            start = state.start
            coasting = np.array([np.interp(mesh, start.t, row) for row in start.y[: ocp.layout.N]])
            for direct in self._solved(state, mesh, coasting):
                last = self._refine(state, direct) or last
        if state.options.starts == "auto":
            state.agreed = self._agreed_minimum(state)
            if state.agreed is not None:
                state.say(
                    f"the {len(state.direct_ends)} direct starts all ended on the minimum of cost "
                    f"{state.agreed.cost:.6g}; the R-continuation is not run (solver.starts "
                    "lists it to run it)"
                )
        return last

    def _solved(self, state: SearchState, mesh, coasting):
        """The usable direct solutions, each new one once, in the order of ``policy.starts``;
        the starts after the first solved meanwhile on the other cores."""
        planning, ocp = state.planning, state.ocp

        here = os.getpid()

        def solve_start(name: str):
            x, u = start_point(planning, mesh, name, coasting=coasting)
            direct = solve_direct(ocp, mesh, x, u, R_scale=1.0, start=name)
            if os.getpid() == here:
                return direct
            # what goes back from a forked process: the transcription holds the generated code
            return dataclasses.replace(direct, transcription=None)

        cores = background.free_cores() - 1
        later = {}
        for name in self.policy.starts[1:]:
            later[name] = background.Background(
                functools.partial(solve_start, name), fork=state.options.parallel and cores > 0
            )
            cores -= later[name].forked
        try:
            solutions = []
            for name in self.policy.starts:
                if state.out_of_time():
                    return
                direct = later[name].result() if name in later else solve_start(name)
                if direct.transcription is None:  # it came from a forked process
                    direct.transcription = Transcription(ocp, direct.t, direct.R_scale)
                state.say(
                    f"direct start {name}: {direct.message}, cost {direct.cost:.8g}, "
                    f"{direct.iterations} iterations, {direct.time_s:.2f} s"
                )
                # an SQP that ran out of iterations near a minimum is still a good first guess
                if not (np.isfinite(direct.cost) and np.all(np.isfinite(direct.x))):
                    continue
                state.direct_ends.append(direct)
                if any(self._matches(state, direct, other, 1e-6) for other in solutions):
                    continue
                solutions.append(direct)
                if state.out_of_time():
                    return
                yield direct
        finally:
            for handle in later.values():
                handle.cancel()

    def _refine(self, state: SearchState, direct) -> Extremal | None:
        """The indirect method at the requested R from ``direct``, unless it is a known
        extremal or its motion crosses a singular configuration."""
        policy, ocp = self.policy, state.ocp
        if any(self._matches(state, direct, e) for e in state.found):
            state.say(f"direct start {direct.start}: the extremal found before; not refined")
            return None
        crossing = ocp.singular_crossing(direct.t, direct.x)
        if crossing is not None:
            # between two nodes the direct motion stepped over a configuration the reduced
            # dynamics cannot pass: no extremal of the boundary problem is near it
            state.crossed(crossing, "direct start")
            state.say(
                f"direct start {direct.start}: its motion passes through a configuration where "
                f"the dependent joints cannot follow the task (near t = {crossing:.4g} s); "
                "not refined"
            )
            return None
        first_nodes = policy.start_nodes * direct.t.size
        # within the refinement's first budget, and leaving it room within the node limit
        most = max(direct.t.size, min(first_nodes, state.options.max_nodes // 2))
        t, y = refinement_mesh(*direct.bvp_guess(), state.settings.loose_tol, most)

        # a refinement is one solve at the requested R: the step guard and the work bound,
        # which act between the steps of a continuation, do not apply to it; its node budget
        # bounds it
        def refine(settings, guard) -> Outcome:
            known = [
                e.solution.nodes
                for e in state.found
                if e.minimum and e.method in ("collocation", "collocation6")
            ]
            most = settings.max_nodes if not known else policy.refine_nodes * max(known)
            budget = settings.replace(
                max_nodes=min(settings.max_nodes, most),
                schedule="off",
                max_work=None,
                start_nodes=first_nodes,
            )
            result = continuation(state.family, 1.0, 1.0, t, y, budget, events=state.events)
            return Outcome(result, state.first_method)

        return run_bounded(state, refined_how(direct.start), refine)

    def _matches(self, state: SearchState, direct, other, rtol: float | None = None) -> bool:
        """A direct solution on a coarse mesh that is ``other`` (a converged Extremal, or
        another direct solution): costs within ``rtol``, states within ``same_states``."""
        rtol = self.policy.same_cost if rtol is None else rtol
        if isinstance(other, Extremal):
            if not other.converged:
                return False
            x = np.asarray(other.solution.sol(direct.t))[: state.ocp.layout.N]
        else:
            x = other.x
        if abs(direct.cost - other.cost) > rtol * max(abs(other.cost), 1e-300):
            return False
        return states_close(x, direct.x, self.policy.same_states)

    def _agreed_minimum(self, state: SearchState) -> Extremal | None:
        """The local minimum the first direct start was refined to, when every start gave a
        usable direct solution, each after the first is the first's (the same KKT point: costs
        within 1e-6) or matches that minimum, and no start found a cheaper one; else None.

        Starts as different as the coasting motion and the arm at rest, converging to one
        minimum, say that its basin holds both: the R-continuation would be a third opinion,
        the dearest. The first start's own direct solution is not compared with its
        refinement: on the coarse direct mesh an elastic mode's states may differ by more than
        ``same_states`` from the refined ones.
        """
        ends, found = state.direct_ends, state.found
        if len(ends) < len(self.policy.starts):
            return None
        first = ends[0]
        reached = [e for e in found if e.how.startswith(refined_how(first.start))]
        if not reached or not reached[0].minimum:
            return None
        minimum = reached[0]
        if any(e.minimum and e.cost < minimum.cost for e in found):
            return None
        for direct in ends[1:]:
            if not (
                self._matches(state, direct, first, 1e-6) or self._matches(state, direct, minimum)
            ):
                return None
        return minimum


def refinement_mesh(
    t: np.ndarray, y: np.ndarray, tol: float, most: int
) -> tuple[np.ndarray, np.ndarray]:
    """A direct solution's guess ``(t, y)`` on the mesh the residual model predicts for ``tol``
    from its cubic spline (:func:`flexbvp.solvers.mesh.coarsen`), never coarser than ``t``, at
    most ``most`` nodes: on the direct mesh itself collocation cannot see what the coarse
    trapezoid rule smeared (an elastic mode of a few intervals' period)."""
    spline = make_interp_spline(t, y.T, k=3)
    mesh, values = coarsen(t, y, lambda s: spline(s).T, tol=tol, max_nodes=most)
    if mesh.size <= t.size:
        return t, y
    return mesh, values
