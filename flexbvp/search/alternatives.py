"""The search's answer against another path's: which is returned, and every extremal listed.

The paths that run after :func:`flexbvp.search.loop.search` (the homotopy from the unloaded
arm, :mod:`flexbvp.search.automatic`; the start from fewer modes, :mod:`flexbvp.search.modes`)
each end in a :class:`~flexbvp.solution.Solution` of the asked problem. :func:`the_better` keeps
the better minimum of the two and lists both extremals in ``Solution.extremals`` (docs/solver.md,
"Several extremals").
"""

from __future__ import annotations

from ..solution import Solution

#: Two answers are the same extremal when their costs agree to this (relative).
SAME_COST = 1e-6


def is_minimum(solution: Solution) -> bool:
    """Converged at the asked R, and Jacobi's condition holds."""
    return bool(solution.success) and bool(solution.second_order.minimum)


def verdict(solution: Solution) -> str:
    """The second-order verdict as ``summary.json["extremals"]`` states it."""
    check = solution.second_order
    if not getattr(check, "checked", False):
        return "not checked"
    return "local minimum" if check.minimum else "not a minimum"


def the_better(found: Solution | None, reached: Solution, how: str) -> Solution:
    """``reached`` (what the path ``how`` found) if it is a cheaper minimum than ``found`` (the
    search's answer; None when the search did not run), else ``found``; either way with every
    distinct extremal of both listed, the returned one marked ``chosen``."""
    if not reached.success:
        if found is None:
            reached.extremals = []
            return reached
        found.extra_warnings.append(f"the {how} did not reach the asked problem: {reached.message}")
        return found
    entry = _extremal_entry(reached, how, verdict(reached))
    if found is None:
        reached.extremals = [{**entry, "chosen": True}]
        return reached
    better = is_minimum(reached) and (
        not is_minimum(found) or reached.cost["total"] < found.cost["total"]
    )
    listed = [dict(e) for e in found.extremals]
    known = [e for e in listed if _same_cost(e["cost"], reached.cost["total"])]
    if better:
        for e in listed:
            e["chosen"] = e is (known[0] if known else None)
        reached.extremals = listed + ([] if known else [{**entry, "chosen": True}])
        before = (
            f"the search found a dearer local minimum ({found.cost['total']:.6g})"
            if is_minimum(found)
            else "no path of the search ended on a local minimum"
        )
        reached.extra_warnings.append(
            f"{before}; the {how} found one of cost {reached.cost['total']:.6g}, which is returned"
        )
        return reached
    if not known:
        found.extremals = listed + [entry]
    return found


def _same_cost(a: float, b: float) -> bool:
    return abs(a - b) <= SAME_COST * max(abs(a), abs(b), 1e-300)


def _extremal_entry(solution: Solution, how: str, verdict_: str) -> dict:
    metrics = solution.metrics
    return {
        "cost": solution.cost["total"],
        "J_deflection": metrics["J_deflection"],
        "J_joint_velocity": metrics["J_joint_velocity"],
        "second_order": verdict_,
        "how": how,
        "method": solution.stats.method,
        "chosen": False,
    }
