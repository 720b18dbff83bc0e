"""``solver.homotopy`` on limits: the limits along the continuation's ``s`` in [0, 1]
(:class:`LimitHomotopy`), and the linear move of one set of limits to another
(:func:`between_items`), for :mod:`flexbvp.search.limited`."""

from __future__ import annotations

import dataclasses

from ..config.paths import field_path
from ..ocp.limits import LimitItem

__all__ = ["START_MARGIN", "LimitHomotopy", "between_items"]

#: The limits start this much further out than what the unconstrained optimum reached (in
#: parts of the excess), so the first limited solve has every limit inactive.
START_MARGIN = 0.1


class LimitHomotopy:
    """``solver.homotopy`` on limits: the limits at ``s`` in [0, 1] of the continuation.

    A field names one limit's number: ``limits.torque[0]`` a symmetric bound ``[-v, v]``,
    ``limits.joint_angle[1][0]`` one side of a range. At ``s = 0`` a listed limit is at its
    ``from`` (without ``from``: where the search starts it, just beyond what the optimum without
    limits reached); every other limit that optimum goes beyond starts there too, and the rest
    are as asked throughout. Each bound moves linearly in ``s`` to the asked one.
    """

    def __init__(self, items: tuple[LimitItem, ...], homotopy, over: dict[LimitItem, float]):
        self.asked, self.steps = items, homotopy.steps
        default = {
            item: item.widened(1.0 + (1.0 + START_MARGIN) * value / item.size)
            for item, value in over.items()
        }
        start = [default.get(item, item) for item in items]
        for field in homotopy.fields:
            _, kind, index, *side = field_path(field.path)
            k = next(k for k, item in enumerate(items) if item.kind == kind and item.index == index)
            if field.start is None:
                continue
            value = float(field.start)
            lower, upper = (-value, value) if not side else (start[k].lower, start[k].upper)
            if side == [0]:
                lower = value
            elif side == [1]:
                upper = value
            start[k] = dataclasses.replace(start[k], lower=lower, upper=upper)
        self.start = tuple(start)

    def items_at(self, s: float) -> tuple[LimitItem, ...]:
        return between_items(self.start, self.asked, s)

    def describe(self, s: float) -> str:
        """The limits that move, at ``s``: ``limits.torque.0 [-63.2, 63.2]``."""
        return ", ".join(
            f"{item.label} [{item.lower:.6g}, {item.upper:.6g}]"
            for item, first, end in zip(self.items_at(s), self.start, self.asked, strict=True)
            if (first.lower, first.upper) != (end.lower, end.upper)
        )


def between_items(start, end, s: float) -> tuple[LimitItem, ...]:
    """The limits ``end`` with each bound moved linearly from ``start``'s (s = 0) to their own
    (s = 1)."""
    s = min(1.0, max(0.0, s))
    return tuple(
        dataclasses.replace(
            item,
            lower=_between(first.lower, item.lower, s),
            upper=_between(first.upper, item.upper, s),
        )
        for first, item in zip(start, end, strict=True)
    )


def _between(start: float, end: float, s: float) -> float:
    """Linear from ``start`` (s = 0) to ``end`` (s = 1); an open side stays open."""
    return end if start == end or s >= 1.0 else start + s * (end - start)
