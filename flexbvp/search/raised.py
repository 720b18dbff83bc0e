"""The ``raised`` path: direct starts at a raised control weight, continued in
R down to the weight asked, when no path of the search ended on a minimum.

Both usual ways in assume something that a deflected tip on a path does not give. The
R-continuation starts from the coasting motion (``u = 0``) at a large R, where the optimum is
close to it; a direct start is refined at the requested R, where the boundary layers are
thinnest. With ``task.tip_point: elastic`` the zero dynamics are non-minimum-phase: the coasting
motion is unstable and the continuation's first solve fails, and at a small R the refinement of
a direct start on its coarse mesh does not converge either. At a control weight a few decades
larger the direct transcription resolves the optimum and its refinement converges; from there
the continuation in R reaches the weight asked (docs/solver.md, "Unstable zero dynamics").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..direct import solve_direct, start_point, uniform_mesh
from ..solvers.auto import Outcome
from ..solvers.continuation import continuation
from .direct_path import DIRECT_POLICY, DirectPolicy
from .state import Extremal, SearchState


@dataclass(frozen=True)
class RaisedPolicy:
    """Which raised control weights are tried."""

    # each rung raises R by this factor: two decades take the paper's R = 1e-6 to 1e-4, where
    # its elastic-tip example is solved by a direct start alone
    factor: float = 100.0


def raised_scalings(start: float, factor: float = RaisedPolicy.factor) -> list[float]:
    """The R scalings tried, ``factor, factor**2, ...`` strictly below ``start`` (the first
    scaling of the R-continuation, where the problem is nearest its coasting motion)."""
    scalings = []
    value = factor
    while value < start * (1.0 - 1e-12):
        scalings.append(value)
        value *= factor
    return scalings


def raised_how(start: str, scaling: float, R_max: float) -> str:
    """How an extremal reached from the direct start ``start`` at ``scaling R`` was found."""
    return f"direct start ({start}) at R = {scaling * R_max:.3g}, continued in R"


class RaisedDirectPath:
    """Direct starts at R scalings ``factor, factor**2, ...`` (below the continuation's start),
    each usable one refined there and continued in R to the weight asked, until one reaches it.
    Runs (``solver.starts``: ``raised``) when no other path ended on a minimum."""

    name = "raised"

    def __init__(
        self, policy: RaisedPolicy = RaisedPolicy(), direct: DirectPolicy = DIRECT_POLICY
    ) -> None:
        self.policy, self.direct = policy, direct

    def wanted(self, state: SearchState) -> bool:
        if self.name not in state.options.paths or state.settled or state.out_of_time():
            return False
        # a guess the caller gave is the path they asked for; a listed schedule is followed
        return state.schedule == "auto" and state.start.schedule == "auto"

    def run(self, state: SearchState) -> Extremal | None:
        ocp, start = state.ocp, state.start
        intervals = min(self.direct.intervals, state.options.max_nodes // 2)
        if intervals < self.direct.min_intervals:
            return None
        mesh = uniform_mesh(ocp.t_final, intervals)
        coasting = np.array([np.interp(mesh, start.t, row) for row in start.y[: ocp.layout.N]])
        last = None
        for scaling in raised_scalings(start.start, self.policy.factor):
            for name in self.direct.starts:
                if state.out_of_time():
                    return last
                last = self._continued(state, mesh, coasting, name, scaling) or last
                if last is not None and last.converged:
                    return last
        return last

    def _continued(self, state: SearchState, mesh, coasting, name: str, scaling: float):
        """The direct start ``name`` at ``scaling R``, continued in R to 1 (None when the
        direct solution is not usable)."""
        ocp = state.ocp
        x, u = start_point(state.planning, mesh, name, coasting=coasting)
        direct = solve_direct(ocp, mesh, x, u, R_scale=scaling, start=name)
        R_max = state.start.R_max
        state.say(
            f"direct start {name} at R = {scaling * R_max:.3g}: {direct.message}, cost "
            f"{direct.cost:.8g}, {direct.iterations} iterations, {direct.time_s:.2f} s"
        )
        if not direct.success or ocp.singular_crossing(direct.t, direct.x) is not None:
            return None
        t, y = direct.bvp_guess()
        settings = state.settings.replace(
            schedule="auto",
            fallback_options=None,
            start_nodes=min(state.options.max_nodes // 2, self.direct.start_nodes * t.size),
        )
        result = continuation(state.family, scaling, 1.0, t, y, settings, events=state.events)
        return state.record(raised_how(name, scaling, R_max), Outcome(result, state.first_method))
