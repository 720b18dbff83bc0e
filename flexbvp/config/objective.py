"""The ``objective`` section: the cost's weights (eq. 13-15), and the weight of the final time.

``kind: time`` is the minimum-time problem along a path in s: no state cost, ``tf`` weighted by
``objective.time`` (1 by default), the small R (and R_s) regularising the control.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .reader import POSITIVE, Problems, Section, ge, to_matrix
from .schema import Matrix, Objective, Task

__all__ = ["OBJECTIVE_KEYS", "OBJECTIVE_KINDS", "parse_objective"]

#: The values of ``objective.kind``.
OBJECTIVE_KINDS = ("deflection", "joint_velocity", "custom", "time")
#: The keys of the objective section (``time`` is the weight of tf, ``Objective.time_weight``).
OBJECTIVE_KEYS = ("kind", "C", "Q", "R", "R_s", "time")


def parse_objective(
    value: Any, n, r, s, problems: Problems, task: Task | None = None
) -> Objective | None:
    """The cost's kind and weights, sized by n, r and s (None where not known); ``task`` (None
    if unknown or invalid) decides what needs a path in s and a free final time."""
    mark = problems.mark()
    sec = Section(value, "objective", OBJECTIVE_KEYS, problems)
    kind = sec.choice("kind", OBJECTIVE_KINDS, "deflection")
    C = Q = None
    if kind in ("deflection", "joint_velocity"):
        if sec.has("Q"):
            problems.add("objective.Q", f"only for kind: custom (kind is {kind}; use C)")
        if kind == "deflection" and r == 0:
            problems.add("objective.kind", "deflection needs a flexible link (the arm has none)")
        else:
            size = r if kind == "deflection" else n
            C = to_matrix(sec.data.get("C", "identity"), "objective.C", problems, size, False)
    elif kind == "custom":
        if sec.has("C"):
            problems.add("objective.C", "only for kinds deflection and joint_velocity (use Q)")
        if sec.has("Q"):
            Q = _parse_q(sec.data["Q"], n, r, problems)
        else:
            problems.add("objective.Q", "is required for kind: custom")
    elif kind == "time":
        for key in ("C", "Q"):
            if sec.has(key):
                problems.add(f"objective.{key}", "not for kind: time (its only state cost is tf)")
    redundancy = n - s if n is not None and s is not None and n > s else None
    R = to_matrix(sec.data.get("R", 1e-6), "objective.R", problems, redundancy, True)
    R_s, time_weight = _timing_weights(sec, kind, R, task, problems)
    if problems.since(mark) or R is None:
        return None
    return Objective(kind, C, Q, R, R_s, time_weight)


def _timing_weights(sec: Section, kind, R, task: Task | None, problems: Problems):
    """``(R_s, time_weight)``: the weight of s_ddot^2 (for a path in s only, by default R's
    mean diagonal entry) and that of tf (for a free final time only, 1 by default for
    ``kind: time``)."""
    in_s = task is not None and task.path_parameter == "s"
    R_s = None
    if sec.has("R_s"):
        R_s = sec.number("R_s", check=POSITIVE)
        if task is not None and not in_s:
            problems.add("objective.R_s", "only for a tip path in s (it weights s_ddot^2)")
    elif in_s and R:
        R_s = float(np.mean(np.diag(np.array(R))))
    time_weight = sec.number(
        "time", default=1.0 if kind == "time" else 0.0, check=POSITIVE if kind == "time" else ge(0)
    )
    if task is not None and not task.t_final_free:
        if kind == "time":
            problems.add("objective.kind", "time needs task.t_final: free")
        elif time_weight:
            problems.add("objective.time", "a weight of tf needs task.t_final: free")
    return R_s, time_weight


def _parse_q(value: Any, n, r, problems: Problems) -> Matrix | None:
    if n is None or r is None:
        return None
    if not isinstance(value, dict):
        return to_matrix(value, "objective.Q", problems, 2 * (n + r), False)
    blocks = {"theta": n, "theta_dot": n, "phi": r, "phi_dot": r}
    sec = Section(value, "objective.Q", tuple(blocks), problems)
    full = np.zeros((2 * (n + r), 2 * (n + r)))
    start, failed = 0, False
    for key, size in blocks.items():
        if sec.has(key):
            block = to_matrix(sec.data[key], sec.path_of(key), problems, size, False)
            if block is None:
                failed = True
            elif size:
                full[start : start + size, start : start + size] = block
        start += size
    return None if failed else tuple(tuple(float(x) for x in row) for row in full)
