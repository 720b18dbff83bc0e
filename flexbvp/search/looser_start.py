"""The direct start at looser limits, then the continuation in the limits to the asked ones.

Where the indirect solve from the direct plan at the asked limits fails (from the coarse plan
and from the refined one, :meth:`flexbvp.search.limited._LimitedPath.from_direct`), the same
start is made at limits between the asked ones and where the walk in the limits starts (each
limit the optimum without limits goes beyond widened by a part :data:`LOOSER_PARTS` of the
walk's widening, the nearest the asked limits first), and from the first of those that
converges, the limits move linearly to the asked ones at the same ``eps``, each step
warm-started from the last (as from a sweep's neighbour: ``phase: "homotopy"`` in
``stats.steps``, ``s`` the part of the way from the looser limits to the asked ones).

Why: under a tight state limit the direct plan on the start's meshes can be an optimum of its
transcription only, with an arc structure the indirect solve does not find from it, while at
a somewhat looser limit the direct plan is good enough and the optimum's arcs then move with
the limit (docs/solver.md, "The direct start at looser limits", has the case that showed it:
problem 1 under ``|w_2(L_2)| <= 0.015`` m).
"""

from __future__ import annotations

import time

from ..events import Note, emit
from .limit_homotopy import START_MARGIN

#: The looser limits tried, as parts of the way from the asked limits to the walk's start (each
#: limit the optimum without limits goes beyond, widened by ``1 + part (w - 1)`` where ``w``
#: is the walk's start widening), nearest the asked limits first: each is a direct start (up
#: to two direct solves and two indirect ones), so a few, halving the distance to the asked
#: limits each time.
LOOSER_PARTS = (1 / 8, 1 / 4, 1 / 2)


def start_from_looser_limits(path, free, over: dict):
    """The limited problem at ``EPS_START`` and ``path``'s limits, reached from a direct start
    at looser limits (module docstring): the continuation's result at ``p = 2`` (its
    ``parameter``) on success, else the last one tried (a failure), or None when no direct
    start at looser limits converged.

    ``path`` is the :class:`~flexbvp.search.limited._LimitedPath` of the asked limits, ``free``
    the optimum without limits, ``over`` the limits it goes beyond, with by how much."""
    widening = {
        item: 1.0 + (1.0 + START_MARGIN) * value / item.size for item, value in over.items()
    }
    deadline = path.settings.deadline
    for part in LOOSER_PARTS:
        if deadline is not None and time.perf_counter() >= deadline:
            return None
        looser = tuple(
            item.widened(1.0 + part * (widening[item] - 1.0)) if item in widening else item
            for item in path.items
        )
        where = ", ".join(
            f"{item.label} [{item.lower:.6g}, {item.upper:.6g}]"
            for asked, item in zip(path.items, looser, strict=True)
            if asked in widening
        )
        emit(path.events, Note(f"limits: the direct start at looser limits, {where}"))
        rung = path.at_limits(looser)
        moved = rung.start_from_direct(free)
        path.steps += rung.steps
        if moved is None or not (moved.success and moved.parameter == 1.0):
            continue
        emit(path.events, Note(f"limits: from {where} to the asked limits"))
        return path.move_from((moved.solution.t, moved.solution.y), looser)
    return None
