"""The ``objective`` section: the cost's weights (eq. 13-15)."""

from __future__ import annotations

from typing import Any

import numpy as np

from .reader import Problems, Section, keys_of, to_matrix
from .schema import Matrix, Objective

__all__ = ["OBJECTIVE_KINDS", "parse_objective"]

#: The values of ``objective.kind``.
OBJECTIVE_KINDS = ("deflection", "joint_velocity", "custom")


def parse_objective(value: Any, n, r, s, problems: Problems) -> Objective | None:
    """The cost's kind and weights, sized by n, r and s (None where not known)."""
    mark = problems.mark()
    sec = Section(value, "objective", keys_of(Objective), problems)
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
    redundancy = n - s if n is not None and s is not None and n > s else None
    R = to_matrix(sec.data.get("R", 1e-6), "objective.R", problems, redundancy, True)
    if problems.since(mark) or R is None:
        return None
    return Objective(kind, C, Q, R)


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
