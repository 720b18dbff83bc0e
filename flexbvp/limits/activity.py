"""What a result did with its limits: per bounded item the bound, the values reached, the
violation, and the arcs where the limit is active (``summary.json["limits"]``, ``report.md``,
the figures; docs/outputs.md).

What is measured
----------------
Every bounded item of every kind of ``problem.limits`` is one :class:`LimitActivity`: the torque
of a joint (``tau`` row ``j``), the rate or the angle of a joint (``theta_dot``, ``theta``), the
control of a redundant joint (``u`` row ``k``, in ``task.redundant_joints``' order) and the tip
deflection ``w_i(L_i)`` of a flexible link (row ``i`` of ``arm.tip_deflection_rows() @ phi``).
Its values are taken on a grid of the solution's mesh nodes and :data:`SUBDIVISIONS` points
inside every mesh interval (the interpolant between nodes, where state limits can be crossed),
and once more at the nodes alone: the controls and the torques are what the solver imposes at
the nodes, so their bound must hold there to round-off, and ``violation_at_nodes`` says whether
it does.

The margin of a value ``v`` to a bound ``[lo, hi]`` is ``m = min(v - lo, hi - v)``: positive
inside, negative outside; the violation is ``max(0, -m)``. The bound's size ``s``, against which
margins and the tolerance are relative, is its half-width ``(hi - lo) / 2`` when both ends are
finite (``b`` for the symmetric bound ``b``), ``|end|`` for a one-sided bound, and 1 (in the
limit's unit) for a one-sided bound at 0.

When a limit is active
----------------------
A limit is active where its margin is at most ``tol = rtol * s`` (default
:data:`ACTIVE_RTOL`, 1e-3): a relative distance, not contact, because a solution obtained by a
barrier, a penalty or a saturation function (docs/solver.md) approaches its bounds on the arcs
without ever reaching them, by a standoff that falls with the smoothing parameter. ``rtol`` must
exceed that standoff (each arc reports its closest margin, so a reader sees the standoff) and be
well below any margin a user would call slack. Each side (lower, upper) is treated on its own.

- An **active interval** is a maximal interval on which ``m <= tol``. Its ends are the junction
  times: where ``m = tol``, located by Brent's method on the dense interpolant between the two
  grid points that bracket the change (to ``1e-12 tf``, far below the mesh spacing); an interval
  that reaches ``0`` or ``tf`` starts or ends there. A margin that dips within ``tol`` between
  two grid points is found by refining each grid minimum of the margin below ``10 tol``.
- It is a **touch** (a contact at one instant, reported at its time) rather than an **arc** when
  its margin has the shape of a contact: the part of the interval within a tenth of the way from
  its closest margin ``m0`` to ``tol`` (``m <= m0 + (tol - m0) / 10``) is less than half the
  interval. A quadratic contact gives ``1/sqrt(10) = 0.32``; an arc that is flat (a standoff of
  constant size) for longer than its approach gives more than 1/2. An interval that goes beyond
  the bound by more than ``tol`` is always an arc: the value crossed the bound and came back.
- Each interval gives ``time``, where its margin is smallest (bounded Brent minimisation
  around the best of 129 uniform points), and ``margin``, that smallest margin relative to ``s``.

Where the bound is reached
--------------------------
The junction times by the tolerance rule lie outside the true ones by about ``tol`` over the
rate at which the value leaves its bound (for a torque of 80 N m leaving its bound at 1000 N m/s
and ``rtol = 1e-3``, 8e-5 s), and driving the smoothing further does not shrink that: the
value never reaches the bound, so no rule can find the junction as a crossing of it. Each arc's
``start_at_bound`` and ``end_at_bound`` are the junctions extrapolated to the bound from the
margin outside the arc: the crossings ``t2``, ``t4``, ``t8`` of ``m = 2 tol, 4 tol, 8 tol``,
walking away from the arc, fit the margin ``c |t - tj|^p`` of a junction at ``tj`` with ``p``
unknown (the gaps ``g1 = |t4 - t2|``, ``g2 = |t8 - t4|`` have the ratio ``q = 2^(1/p)``), which
puts the junction ``g1 / (q - 1)`` inside ``t2``: for a value leaving its bound linearly
(``p = 1``, as a mixed constraint does with a regularised control) ``2 t2 - t4``, for a
tangential approach (``p = 2``) further in. The fit starts at ``2 tol``, not ``tol``: near a
junction the barrier's multiplier is small and its standoff far larger than on the arc (a few
tenths of ``tol`` at the junctions of a torque limit smoothed to ``eps = 1e-7``, against 1e-4
of ``tol`` on the arc), so the margin at ``tol`` still shows the smoothing. The estimate stays
between the junction at ``tol`` and the arc's deepest point; where the margin turns back
before ``8 tol`` or the gaps do not widen (``q <= 1``), or at ``0`` and ``tf``, the junction by
the tolerance rule stands. A touch reaches the bound, if at all, at its ``time``: both are that.
"""

from __future__ import annotations

import weakref
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

__all__ = [
    "ACTIVE_RTOL",
    "KIND_UNITS",
    "SUBDIVISIONS",
    "ActiveInterval",
    "dense_grid",
    "LimitActivity",
    "limit_activity",
    "limits_summary",
]

#: the active tolerance, relative to the bound's size (module docstring)
ACTIVE_RTOL = 1e-3
#: points inside every mesh interval at which the values are taken, besides the nodes
SUBDIVISIONS = 8
#: the unit of each kind's values and bounds (as the problem file gives them, SI)
KIND_UNITS = {
    "torque": "N m",
    "joint_velocity": "rad/s",
    "joint_angle": "rad",
    "acceleration": "rad/s^2",
    "tip_deflection": "m",
}
_KINDS = tuple(KIND_UNITS)  # the problem file's order (flexbvp.config.schema.Limits.KINDS)
_CORE_SHARE = 0.1  # how far from m0 toward tol the core of an interval reaches
_TOUCH_CORE = 0.5  # an interval whose core is a smaller share of it is a touch
_CANDIDATE = 10.0  # grid minima of the margin below this many tolerances are refined
_REFINE_POINTS = 129  # uniform points on which an interval's closest margin is first sought
_TIME_TOL = 1e-12  # junction and closest times, relative to tf
_LEVELS = (2.0, 4.0, 8.0)  # the margins, in tolerances, whose crossings extrapolate to the bound


@dataclass(frozen=True)
class ActiveInterval:
    """One interval where a limit is active (module docstring).

    Attributes
    ----------
    side : {"lower", "upper"}
        Which end of the bound.
    start, end : float
        The junction times (s), or 0 and ``tf`` where the interval reaches them.
    time : float
        Where the margin is smallest (s): the touch's instant, the arc's deepest point.
    margin : float
        That margin relative to the bound's size (negative: beyond the bound).
    touch : bool
        A contact at ``time`` rather than an arc.
    start_at_bound, end_at_bound : float
        The junctions extrapolated to where the value reaches its bound (module docstring);
        ``start`` and ``end`` where that cannot be done, ``time`` for a touch.
    """

    side: str
    start: float
    end: float
    time: float
    margin: float
    touch: bool
    start_at_bound: float
    end_at_bound: float

    def to_dict(self) -> dict:
        return {
            "side": self.side,
            "kind": "touch" if self.touch else "arc",
            "start": self.start,
            "end": self.end,
            "start_at_bound": self.start_at_bound,
            "end_at_bound": self.end_at_bound,
            "time": self.time,
            "margin": self.margin,
        }


@dataclass(frozen=True)
class LimitActivity:
    """What a solution did with one bounded item (module docstring).

    Attributes
    ----------
    kind : str
        One of :data:`KIND_UNITS`.
    item : int
        1-based position in the problem file's list of that kind.
    name : str
        The quantity, as ``trajectory.csv`` names it (``tau_2``, ``theta_dot_1``, ``theta_3``,
        ``u_1``), or ``w_2(L_2)`` for the tip deflection of link 2.
    number : int
        The joint (1-based) the item is of, or for ``tip_deflection`` the link.
    lo, hi : float
        The bound, infinite where open.
    size, tolerance : float
        The bound's size and the absolute active tolerance.
    largest, smallest : float
        The extreme values on the dense grid, refined between its points inside the active
        intervals; ``largest_at_nodes``, ``smallest_at_nodes`` at the mesh nodes alone.
    violation, violation_at_nodes : float
        The largest violation (>= 0; 0 inside), as ``largest``, and at the nodes alone.
    margin : float
        The smallest margin relative to ``size``, as ``largest`` (negative when violated).
    intervals : tuple of ActiveInterval
        In time order.
    """

    kind: str
    item: int
    name: str
    number: int
    lo: float
    hi: float
    size: float
    tolerance: float
    largest: float
    smallest: float
    largest_at_nodes: float
    smallest_at_nodes: float
    violation: float
    violation_at_nodes: float
    margin: float
    intervals: tuple[ActiveInterval, ...]

    @property
    def unit(self) -> str:
        return KIND_UNITS[self.kind]

    @property
    def violated(self) -> bool:
        """Beyond the bound somewhere (by any amount), or not known to be within it (NaN)."""
        return not self.violation <= 0

    @property
    def arcs(self) -> tuple[ActiveInterval, ...]:
        return tuple(interval for interval in self.intervals if not interval.touch)

    @property
    def touches(self) -> tuple[ActiveInterval, ...]:
        return tuple(interval for interval in self.intervals if interval.touch)

    def to_dict(self) -> dict:
        """The entry of ``summary.json["limits"]["items"]`` (open ends as null)."""
        return {
            "kind": self.kind,
            "item": self.item,
            "name": self.name,
            ("link" if self.kind == "tip_deflection" else "joint"): self.number,
            "unit": self.unit,
            "bound": [_finite_or_none(self.lo), _finite_or_none(self.hi)],
            "size": self.size,
            "max": self.largest,
            "min": self.smallest,
            "max_at_nodes": self.largest_at_nodes,
            "min_at_nodes": self.smallest_at_nodes,
            "violation": self.violation,
            "violation_at_nodes": self.violation_at_nodes,
            "relative_violation": self.violation / self.size,
            "margin": self.margin,
            "tolerance": self.tolerance,
            "active": [interval.to_dict() for interval in self.intervals],
        }


def _finite_or_none(value: float) -> float | None:
    return float(value) if np.isfinite(value) else None


@dataclass(frozen=True)
class _Item:
    """A bounded item and how to read its values from :meth:`Solution.evaluate`'s dict."""

    kind: str
    item: int
    name: str
    number: int
    lo: float
    hi: float
    values: Callable[[dict], np.ndarray]

    @property
    def size(self) -> float:
        if np.isfinite(self.lo) and np.isfinite(self.hi):
            half = 0.5 * (self.hi - self.lo)
            return half if half > 0 else max(abs(self.lo), 1.0)
        end = self.hi if np.isfinite(self.hi) else self.lo
        return abs(end) if end != 0 else 1.0

    def margin(self, samples: dict, side: str) -> np.ndarray:
        v = self.values(samples)
        return v - self.lo if side == "lower" else self.hi - v


def _row(key: str, row: int) -> Callable[[dict], np.ndarray]:
    return lambda samples: np.asarray(samples[key][row], dtype=float)


def _deflection(rows: np.ndarray, row: int) -> Callable[[dict], np.ndarray]:
    return lambda samples: rows[row] @ np.asarray(samples["phi"], dtype=float)


#: kind -> the key of Solution.evaluate whose row ``index`` it bounds (the tip deflection is
#: a combination of ``phi``'s rows instead)
_ROWS = {
    "torque": "tau",
    "joint_velocity": "theta_dot",
    "joint_angle": "theta",
    "acceleration": "u",
}


def _items(solution) -> list[_Item]:
    """Every bounded item of the solution's problem, in the problem file's order."""
    limits = solution.problem.limits
    items = []
    for kind in _KINDS:
        for index, lo, hi in limits.intervals(kind):
            k = index + 1
            if kind in _ROWS:
                key = _ROWS[kind]
                # u_k drives the k-th redundant joint; the other kinds' item k is joint k
                joint = solution.problem.task.redundant_joints[index] if key == "u" else k
                item = _Item(kind, k, f"{key}_{k}", int(joint), lo, hi, _row(key, index))
            else:
                link = solution.arm.flexible_links[index] + 1
                rows = solution.arm.tip_deflection_rows()
                item = _Item(kind, k, f"w_{link}(L_{link})", link, lo, hi, _deflection(rows, index))
            items.append(item)
    return items


def dense_grid(mesh: np.ndarray, subdivisions: int = SUBDIVISIONS) -> np.ndarray:
    """The mesh nodes and ``subdivisions`` uniform points inside every mesh interval; the
    nodes are every ``subdivisions + 1``-th point."""
    mesh = np.asarray(mesh, dtype=float)
    steps = np.linspace(0.0, 1.0, subdivisions + 2)[:-1]
    inner = mesh[:-1, None] + np.diff(mesh)[:, None] * steps[None, :]
    return np.append(inner.ravel(), mesh[-1])


class _Side:
    """The margin of one item to one end of its bound, as a function of time."""

    def __init__(self, solution, item: _Item, side: str, tolerance: float):
        self.solution, self.item, self.side, self.tolerance = solution, item, side, tolerance

    def __call__(self, t) -> np.ndarray:
        samples = self.solution.evaluate(np.atleast_1d(np.asarray(t, dtype=float)))
        return self.item.margin(samples, self.side)

    def at(self, t: float) -> float:
        return float(self(t)[0])

    def junction(self, outside: float, inside: float, xtol: float) -> float:
        """The time between ``outside`` (margin above tol) and ``inside`` where m = tol."""

        def excess(t):
            return self.at(t) - self.tolerance

        if not (excess(outside) > 0 >= excess(inside)):
            # the grid's margin and this one's differ by round-off right at tol: no change to
            # locate between the two points, the grid's point stands
            return float(inside)
        from scipy.optimize import brentq  # here: result_files, which check loads, imports us

        a, b = sorted((outside, inside))
        return float(brentq(excess, a, b, xtol=xtol))

    def crossing(self, level: float, after: float, t, m, k: int, step: int, xtol: float):
        """Walking from ``after`` (margin below ``level``) over the grid from index ``k`` by
        ``step``: the first time where the margin reaches ``level``, or None where it turns back
        or the grid ends first."""
        inner = after
        while m[k] < level:
            following = k + step
            if not 0 <= following < t.size or m[following] < m[k]:
                return None
            inner, k = t[k], following
        from scipy.optimize import brentq

        def excess(time):
            return self.at(time) - level

        if not excess(inner) < 0 <= excess(t[k]):
            return float(t[k])  # round-off at the level: the grid's point stands
        a, b = sorted((inner, t[k]))
        return float(brentq(excess, a, b, xtol=xtol))

    def at_bound(self, junction: float, deepest: float, t, m, k: int, step: int, xtol: float):
        """The junction ``junction`` (``m = tol``, grid index ``k`` the first point beyond it,
        away from the arc in the direction ``step``) extrapolated to ``m = 0`` (module
        docstring); ``junction`` itself where that cannot be done."""
        crossings = [junction]
        for level in _LEVELS:
            if not 0 <= k < t.size:
                return junction  # the horizon ends first
            found = self.crossing(level * self.tolerance, crossings[-1], t, m, k, step, xtol)
            if found is None:
                return junction
            crossings.append(found)
            while 0 <= k < t.size and (t[k] - found) * step <= 0:
                k += step  # the next grid point beyond this crossing
        nearest, middle, farthest = crossings[1:]
        gap_1, gap_2 = abs(middle - nearest), abs(farthest - middle)
        if not gap_1 > 0 or not gap_2 > gap_1:
            return junction
        inside = gap_1 * gap_1 / (gap_2 - gap_1)  # g1 / (q - 1) with q = g2 / g1
        estimate = nearest - step * inside
        low, high = sorted((junction, deepest))
        return float(min(max(estimate, low), high))

    def closest(self, start: float, end: float, xtol: float) -> tuple[float, float]:
        """``(time, margin)`` of the smallest margin on ``[start, end]``."""
        if end <= start:
            return start, self.at(start)
        t = np.linspace(start, end, _REFINE_POINTS)
        m = self(t)
        k = int(np.argmin(m))
        lo, hi = t[max(k - 1, 0)], t[min(k + 1, t.size - 1)]
        from scipy.optimize import minimize_scalar

        found = minimize_scalar(self.at, bounds=(lo, hi), method="bounded",
                                options={"xatol": xtol})  # fmt: skip
        if found.fun < m[k]:
            return float(found.x), float(found.fun)
        return float(t[k]), float(m[k])

    def is_touch(self, start: float, end: float, closest: float) -> bool:
        """Whether the interval has the shape of a contact (module docstring)."""
        tol = self.tolerance
        if closest < -tol:
            return False  # crossed the bound and came back: an arc
        if end <= start:
            return True
        core = closest + _CORE_SHARE * (tol - closest)
        m = self(np.linspace(start, end, _REFINE_POINTS))
        return float(np.mean(m <= core)) < _TOUCH_CORE


def _runs(active: np.ndarray) -> list[tuple[int, int]]:
    """``(first, last)`` indices of every run of True in ``active``."""
    padded = np.concatenate([[False], active, [False]])
    changes = np.flatnonzero(np.diff(padded.astype(int)))
    return list(zip(changes[::2], changes[1::2] - 1, strict=True))


def _merged(spans: list[tuple[float, float]]) -> list[tuple[float, float]]:
    """``spans`` in time order, overlapping ones joined (two grid minima of one dip, e.g. the
    two equal points either side of it, refine to the same interval)."""
    merged: list[tuple[float, float]] = []
    for start, end in sorted(spans):
        if merged and start <= merged[-1][1]:
            merged[-1] = (merged[-1][0], max(merged[-1][1], end))
        else:
            merged.append((start, end))
    return merged


def _intervals(side: _Side, t: np.ndarray, m: np.ndarray) -> list[ActiveInterval]:
    """The active intervals of one side, from its margin ``m`` on the grid ``t``."""
    tol, size = side.tolerance, side.item.size
    xtol = _TIME_TOL * max(t[-1], 1.0)
    spans = []
    # per junction the grid index of the first point beyond it, away from its interval (None
    # at the ends of the horizon and for a dip between grid points)
    beyond: dict[tuple[float, int], int] = {}
    for first, last in _runs(m <= tol):
        start = t[0] if first == 0 else side.junction(t[first - 1], t[first], xtol)
        end = t[-1] if last == t.size - 1 else side.junction(t[last + 1], t[last], xtol)
        if first > 0:
            beyond[(start, -1)] = first - 1
        if last < t.size - 1:
            beyond[(end, +1)] = last + 1
        spans.append((start, end))
    # a dip within tol between two grid points: refine the grid's local minima near tol
    inner = np.arange(1, t.size - 1)
    minima = inner[(m[inner] <= m[inner - 1]) & (m[inner] <= m[inner + 1])]
    for k in minima[(m[minima] > tol) & (m[minima] < _CANDIDATE * tol)]:
        time, closest = side.closest(t[k - 1], t[k + 1], xtol)
        if closest <= tol:
            spans.append((side.junction(t[k - 1], time, xtol), side.junction(t[k + 1], time, xtol)))
    out = []
    for start, end in _merged(spans):
        time, closest = side.closest(start, end, xtol)
        touch = side.is_touch(start, end, closest)
        reached = [time, time]
        if not touch:
            for slot, (junction, step) in enumerate(((start, -1), (end, +1))):
                k = beyond.get((junction, step))
                reached[slot] = (
                    junction if k is None else side.at_bound(junction, time, t, m, k, step, xtol)
                )
        out.append(
            ActiveInterval(
                side.side, float(start), float(end), time, closest / size, touch, *reached
            )
        )
    return out


def _activity(solution, item: _Item, samples: dict, t: np.ndarray, nodes) -> LimitActivity:
    values = item.values(samples)
    size = item.size
    tolerance = ACTIVE_RTOL * size
    margin = np.minimum(values - item.lo, item.hi - values)
    intervals = []
    for side in ("lower", "upper"):
        if np.isfinite(item.lo if side == "lower" else item.hi):
            edge = _Side(solution, item, side, tolerance)
            intervals += _intervals(edge, t, item.margin(samples, side))
    intervals.sort(key=lambda interval: interval.start)
    # the intervals' closest margins are refined between grid points: the true extremes there
    largest, smallest = float(np.max(values)), float(np.min(values))
    for interval in intervals:
        value = interval.margin * size
        if interval.side == "upper":
            largest = max(largest, item.hi - value)
        else:
            smallest = min(smallest, item.lo + value)
    # NaN (an unusable iterate) stays NaN: a violation that cannot be measured is not 0
    worst = float(np.min(np.append(margin, [i.margin * size for i in intervals])))
    return LimitActivity(
        kind=item.kind,
        item=item.item,
        name=item.name,
        number=item.number,
        lo=item.lo,
        hi=item.hi,
        size=size,
        tolerance=tolerance,
        largest=largest,
        smallest=smallest,
        largest_at_nodes=float(np.max(values[nodes])),
        smallest_at_nodes=float(np.min(values[nodes])),
        violation=_violation(worst),
        violation_at_nodes=_violation(float(np.min(margin[nodes]))),
        margin=worst / size,
        intervals=tuple(intervals),
    )


def _violation(margin: float) -> float:
    """How far beyond the bound a smallest margin is: 0 inside, NaN when not a number."""
    return margin if np.isnan(margin) else max(0.0, -margin)


def limit_activity(solution, *, subdivisions: int = SUBDIVISIONS) -> list[LimitActivity]:
    """What ``solution`` did with each bounded item of its problem's limits.

    Parameters
    ----------
    solution : flexbvp.solution.Solution
        Or any object with ``evaluate(t)`` (a dict with ``tau, theta, theta_dot`` (n, m),
        ``u`` (n - s, m), ``phi`` (r, m)), ``mesh``, ``problem`` (``limits`` and
        ``task.redundant_joints``) and ``arm`` (``flexible_links``, ``tip_deflection_rows``).
    subdivisions : int
        Points inside every mesh interval besides the nodes.

    Returns
    -------
    list of LimitActivity
        One per bounded item, in the problem file's order (kinds as
        :data:`KIND_UNITS` lists them); empty when the problem has no limits.
    """
    key = (solution.problem.limits, subdivisions)
    try:
        known = _MEASURED.get(solution)
    except TypeError:  # an object that cannot be referred to weakly: measured every time
        known = None
    if known is not None and known[0] == key:
        return list(known[1])
    items = _items(solution)
    if not items:
        return []
    t = dense_grid(solution.mesh, subdivisions)
    nodes = np.arange(0, t.size, subdivisions + 1)
    samples = solution.evaluate(t)
    found = [_activity(solution, item, samples, t, nodes) for item in items]
    try:
        _MEASURED[solution] = (key, tuple(found))
    except TypeError:
        pass
    return found


# What limit_activity found per solution, with the limits it was measured against: the summary,
# the report and three figures of one run ask for it, and each measure evaluates the trajectory
# a few hundred times. A solution's trajectory never changes (it is a snapshot), so only its
# limits are compared.
_MEASURED: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()


def limits_summary(solution, activity: list[LimitActivity] | None = None) -> dict:
    """``summary.json["limits"]``: the tolerance rule, one entry per bounded item and the
    smoothing record of the solve (``solution.smoothing``, null when it has none)."""
    if activity is None:
        activity = limit_activity(solution)
    smoothing = getattr(solution, "smoothing", None)
    smoothing = None if smoothing is None else dict(smoothing)
    # which plan a solve that could not meet its limits wrote (flexbvp.search.least_violation)
    plan = None if smoothing is None else smoothing.pop("plan", None)
    return {
        "active_relative_tolerance": ACTIVE_RTOL,
        "items": [entry.to_dict() for entry in activity],
        "smoothing": smoothing,
        "plan": plan,
    }
