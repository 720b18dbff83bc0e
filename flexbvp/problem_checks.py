"""Every check of a problem that needs no solve (``flexbvp check`` runs exactly these).

Apart from the planner (:mod:`flexbvp.planner`, which runs them first too) so that checking a
file loads the arm's generated code and NumPy, never a solver: no SciPy, no SymPy on the cached
path, ``flexbvp check`` in a fraction of a second.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from .exceptions import ConfigError
from .limits.feasibility import check_limits
from .model.arm import Arm
from .ocp.final_states import FinalStates, resolve_final_states
from .ocp.objective import control_weight
from .ocp.task import Projection, check_reachable, check_resolvable, consistent_initial_state
from .options import SolveOptions


@dataclass(frozen=True)
class Preflight:
    """What every check that needs no solve produced: the arm and the consistent start."""

    arm: Arm
    x0: np.ndarray
    projection: Projection
    final: FinalStates = field(default_factory=FinalStates)


def preflight(problem, progress: Callable[[str], None] | None = None) -> Preflight:
    """Run every check of ``problem`` that needs no solve (``flexbvp check`` runs exactly this).

    The path must stay in the workspace, the start must lie on it (or be projected onto it), and
    the motion must be resolvable by a mesh of reasonable size, and the final states asked for
    must agree with the task at ``tf`` (:mod:`flexbvp.ocp.final_states`). Raises ConfigError.
    """
    say = progress or (lambda message: None)
    check_reachable(problem.task, [link.length for link in problem.robot.links])
    _check_schedule(problem)
    arm = Arm(problem.robot, progress=say)
    check_resolvable(problem.task, arm, problem.solver.max_nodes)
    redundant = tuple(j - 1 for j in problem.task.redundant_joints)
    x0, projection = consistent_initial_state(arm, problem.task, problem.initial, redundant)
    final = resolve_final_states(arm, problem.task, problem.final, redundant)
    check_limits(problem, arm, x0, projection.changed)  # start, final state, path in the limits
    return Preflight(arm, x0, projection, final)


def start_scaling(R: np.ndarray, options: SolveOptions) -> tuple[float, float]:
    """``(R_max, start)``: the largest eigenvalue of R and the first R scaling visited."""
    R_max = float(np.max(np.linalg.eigvalsh(R)))
    return R_max, max(1.0, options.start_control_weight / R_max)


def _check_schedule(problem) -> None:
    """A listed continuation must run from the first R scaling down to the requested R (1)."""
    options = SolveOptions.from_problem(problem)
    if isinstance(options.continuation, str):
        return
    _, start = start_scaling(control_weight(problem.objective), options)
    values = [float(v) for v in options.continuation]
    inside = all(1.0 <= v <= start * (1 + 1e-12) for v in values)
    monotone = all(a > b for a, b in zip(values, values[1:], strict=False))
    if not (inside and monotone):
        raise ConfigError(
            [
                "solver.continuation: the R scalings must decrease strictly from at most "
                f"{start:g} (where the continuation starts) to 1 (the requested R); got {values}"
            ]
        )
