"""What a limited solve records: the values a plan's limited quantities reach, the barriers'
share of its cost, the limits it solves and its steps, as :class:`~flexbvp.solution.Solution`
and ``summary.json`` keep them (used by :mod:`flexbvp.search.limited` and
:mod:`flexbvp.search.timing_law`)."""

from __future__ import annotations

import numpy as np

from ..ocp.costs import integrate_on_mesh
from ..ocp.limits import LimitedProblem, LimitItem
from ..solver_steps import solver_step

__all__ = ["barrier_share", "reached", "solved_limits", "step_dict"]


def reached(items, solution) -> dict[LimitItem, np.ndarray]:
    """Each limited quantity of ``solution`` (any plan of the arm), at its mesh nodes and
    uniform samples: the torque ``tau_j``, the control ``u_i``, or the state row ``c^T x``."""
    out = {}
    for points in (solution.evaluate(solution.mesh), solution.samples):
        x = np.vstack([points[name] for name in ("theta", "theta_dot", "phi", "phi_dot")])
        for item in items:
            if item.kind == "torque":
                values = points["tau"][item.index]
            elif item.kind == "acceleration":
                values = points["u"][item.index]
            else:
                values = item.row @ x
            out[item] = np.concatenate([out.get(item, np.empty(0)), values])
    return out


def barrier_share(ocp: LimitedProblem, solution) -> float:
    """``int eps (barriers + penalties) dt`` on the solution's mesh: what the smoothing adds to
    the problem's own cost."""
    total = integrate_on_mesh(
        solution.t, solution.sol, lambda t, y: ocp.barrier_cost(t, y, 1.0)[None, :]
    )
    return float(total[0])


def solved_limits(items) -> dict[str, list[float | None]]:
    """``{label: [lower, upper]}`` of ``items`` (None for an open side), as JSON keeps them."""
    return {
        item.label: [float(side) if np.isfinite(side) else None for side in sides]
        for item, sides in ((item, (item.lower, item.upper)) for item in items)
    }


_STEP_FIELD = {"limits": "limit factor", "direct": "limit factor", "homotopy": "s", "eps": "eps"}


def step_dict(phase: str, step) -> dict:
    """A step of the path as ``SolverStats.steps`` holds it: at the requested R, in ``phase``
    ("limits": the factor the moved limits are widened by, "direct": the solve from the direct
    method's plan at the asked limits, factor 1; "homotopy": ``s`` of
    ``solver.homotopy`` on limits; "eps": the barriers' weight)."""
    value = float(step.p) - 1.0 if phase == "homotopy" else float(step.p)
    return solver_step(step, phase=phase, fields={_STEP_FIELD[phase]: value})
