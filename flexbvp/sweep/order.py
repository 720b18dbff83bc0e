"""Which point starts from which: a forest over the sweep's grid (docs/sweep.md, "Neighbours").

Two points are neighbours when their grid indices differ by one in one field (in ``zip`` mode:
consecutive points). A few *roots*, spread evenly along a path that visits the grid row by row,
back and forth, are solved cold; every other point is reached from the nearest root by a
breadth-first walk over neighbours, and starts from the solution of the point it was reached
from (its *parent*): a continuation in the swept fields by one grid step. One root per worker
lets the workers start at once; each root then grows its own region.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

__all__ = ["Plan", "neighbour_plan", "serpentine"]


@dataclass(frozen=True)
class Plan:
    """``parents[k]``: the index of the point that point ``k`` starts from (None: a cold start);
    ``order``: every index, in the order the points are best started (roots first, then by
    distance from their root)."""

    parents: tuple[int | None, ...]
    order: tuple[int, ...]


def serpentine(shape: tuple[int, ...]) -> list[tuple[int, ...]]:
    """Every index of a grid of ``shape``, each one step from the last (a boustrophedon)."""
    if len(shape) == 1:
        return [(i,) for i in range(shape[0])]
    inner = serpentine(shape[1:])
    path = []
    for i in range(shape[0]):
        path += [(i, *rest) for rest in (inner if i % 2 == 0 else inner[::-1])]
    return path


def neighbour_plan(shape: tuple[int, ...], roots: int, neighbours: bool = True) -> Plan:
    """The plan of a grid of ``shape`` (row-major point numbers) with ``roots`` cold starts.

    Without ``neighbours`` every point is a root, in grid order.
    """
    total = math.prod(shape)
    if not neighbours:
        return Plan(tuple([None] * total), tuple(range(total)))
    strides = [math.prod(shape[j + 1 :]) for j in range(len(shape))]

    def number(index: tuple[int, ...]) -> int:
        return sum(i * s for i, s in zip(index, strides, strict=True))

    path = serpentine(shape)
    count = max(1, min(roots, total))
    seeds = [path[min(total - 1, int((j + 0.5) * total / count))] for j in range(count)]
    parents: list[int | None] = [None] * total
    seen = {number(seed) for seed in seeds}
    order = [number(seed) for seed in seeds]
    queue = deque(seeds)
    while queue:
        here = queue.popleft()
        for axis in range(len(shape)):
            for step in (-1, 1):
                there = list(here)
                there[axis] += step
                if not 0 <= there[axis] < shape[axis]:
                    continue
                k = number(tuple(there))
                if k in seen:
                    continue
                seen.add(k)
                parents[k] = number(here)
                order.append(k)
                queue.append(tuple(there))
    return Plan(tuple(parents), tuple(order))
