"""Direct starts at a raised control weight, continued in R down to the weight asked.

Both usual ways in assume something that a deflected tip on a path does not give. The
R-continuation starts from the coasting motion (``u = 0``) at a large R, where the optimum is
close to it; a direct start is refined at the requested R, where the boundary layers are
thinnest. With ``task.tip_point: elastic`` the dependent joints must cancel the tip's
deflection, and the zero dynamics of a flexible link whose tip is held on a path are
non-minimum-phase: the coasting motion has a real, unstable eigenvalue (about +18 1/s on the
paper's arm) and its elastic coordinates grow by orders of magnitude within ``tf``, so the
continuation's first solve fails; and at the paper's R = 1e-6 the refinement of a direct start
on 100 intervals does not converge either. At a control weight a few decades larger the direct
transcription resolves the optimum and its refinement converges; from there the continuation
in R reaches the weight asked (docs/solver.md, "Unstable zero dynamics").

This path runs when no other path ended on a minimum: the direct starts of the ``direct`` path
solved at R scalings ``RAISE_FACTOR``, ``RAISE_FACTOR**2``, ... (below the continuation's
start), each usable one refined there and continued in R to 1, until one reaches it.
"""

from __future__ import annotations

import time
from collections.abc import Callable

import numpy as np

from ..solvers.auto import Outcome, continue_in_R

#: How much each rung of the ladder raises R (two decades: one rung takes the paper's R = 1e-6
#: to 1e-4, where its elastic-tip example is solved by a direct start alone).
RAISE_FACTOR = 100.0


def raised_scalings(start: float, factor: float = RAISE_FACTOR) -> list[float]:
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


def continue_from_raised_direct(
    planning,
    coasting: np.ndarray,
    mesh: np.ndarray,
    options,
    start: float,
    R_max: float,
    progress: Callable[[str], None],
    deadline: float | None = None,
) -> tuple[str, Outcome] | None:
    """The first direct start at a raised R whose continuation in R reaches the R asked, as
    ``(how, outcome)``; the last failed one when none does; None when no start was usable.

    ``coasting`` (N, m): the first guess's states on the direct ``mesh``; ``start``: the
    R-continuation's first scaling (the ladder stays below it).
    """
    from ..direct import solve_direct, start_point

    ocp = planning.ocp
    method = "shooting" if options.method == "shooting" else "collocation"
    last = None
    for scaling in raised_scalings(start):
        for name in ("coasting", "rest"):
            if deadline is not None and time.perf_counter() > deadline:
                return last
            x, u = start_point(planning, mesh, name, coasting=coasting)
            direct = solve_direct(ocp, mesh, x, u, R_scale=scaling, start=name)
            progress(
                f"direct start {name} at R = {scaling * R_max:.3g}: {direct.message}, cost "
                f"{direct.cost:.8g}, {direct.iterations} iterations, {direct.time_s:.2f} s"
            )
            if not direct.success or ocp.singular_crossing(direct.t, direct.x) is not None:
                continue
            t, y = direct.bvp_guess()
            result = continue_in_R(
                planning.bvp,
                scaling,
                t,
                y,
                options.replace(method=method),
                "auto",
                R_max,
                progress,
                deadline=deadline,
                start_nodes=min(options.max_nodes // 2, 20 * t.size),
            )
            last = (raised_how(name, scaling, R_max), Outcome(result, method))
            if result.success:
                return last
    return last
