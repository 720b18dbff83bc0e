"""A tip path must be twice continuously differentiable on ``[0, t_final]``.

The solver sees the path only through ``X''`` (the task constraint enters the reduced dynamics
differentiated twice) and through ``X(0)``, ``X'(0)`` at the start. A jump of ``X`` or a kink
(a jump of ``X'``) is therefore invisible to it: the solution follows a smoothed path that can be
far from the one asked for, and still converges. A jump of ``X''`` is a jump of the joints'
accelerations, which the collocation mesh can only resolve at great cost. This module finds such
points before anything is solved.

They are found in two steps:

1. **From the expression tree.** Of the whitelisted operations (:mod:`flexbvp.expressions`), only
   a few can be non-smooth where their argument is finite: ``abs(u)`` where ``u`` changes sign,
   ``sqrt(u)``, ``log(u)`` and a power ``u**c`` (``c`` not a whole number >= 0, or ``c``
   depending on t) where ``u`` vanishes, ``u/v`` where ``v`` vanishes, ``tan(u)`` where
   ``cos(u)`` does, ``asin(u)``/``acos(u)`` where ``u = +-1``, and ``atan2(y, x)`` where ``y`` or
   ``x`` vanishes (its branch cut). The zeros of each such argument on ``[0, t_final]`` are the
   candidate times: sign changes and touching zeros on a fine grid, refined by bisection.
2. **Numerically confirmed.** At each candidate, the one-sided values of ``X``, ``X'`` and
   ``X''`` at ``t -+ h`` for ``h`` from ``1e-3 t_final`` down to ``1e-10 t_final``: a jump is a
   difference between the two sides that stays put as ``h`` shrinks (a smooth function's
   difference shrinks with ``h``); a blow-up is a value that keeps growing. A candidate that is
   neither is smooth after all (``abs(t - 1)**3``, ``sqrt((t + 1)**2)``), and passes.

At ``t = 0`` and ``t = t_final`` only the inner side exists: there the value the formula gives at
the end itself must agree with its limit from inside (``abs(t)`` at ``t = 0`` gives ``X'(0) = 0``,
not the slope 1 the path has on ``[0, t_final]``).

A path in the path parameter ``s`` is checked the same way on ``s`` in ``[0, 1]`` (its
derivatives are in s); there the solver also differentiates ``X'(s)`` and ``X''(s)`` in s (the
timing law makes s a coordinate of the dynamics), so its derivatives up to the fourth must be
finite too.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..expressions import BinaryOp, Call, Expression, Node, Number, Time, UnaryOp

__all__ = ["PathBreak", "path_breaks", "tip_path_problem"]

# Points of [0, t_final] on which X, X' and X'' must be finite.
_FINITE_CHECK_POINTS = 201
# Grid on which the zeros of a candidate argument are bracketed.
_GRID_POINTS = 4001
# Bisection steps: 2**-60 of a grid cell is below the float spacing of any time in range.
_BISECTIONS = 60
# The one-sided offsets: eight decades down from 1e-3 t_final (less near another candidate or an
# end), so at least 1e-10 t_final, still 1e4 float spacings away from any time in [0, t_final].
_LARGEST_OFFSET = 1e-3
_DECADES = 8
# A candidate this close to an end (relative to t_final) is a break at the end itself.
_AT_END = 1e-9
# A difference between the sides below this fraction of the path's own scale (the largest
# |X|, |X'| or |X''| on the grid) is rounding, not a jump.
_NEGLIGIBLE = 1e-8
# A jump: the difference between the sides changed by less than this fraction over the last
# decade of h (a smooth function's difference shrinks tenfold there). With the smallest offset
# at 1e-10 t_final, a jump above about 1e-7 of the path's scale is told from its slope.
_SETTLED = 0.1
# A blow-up: the one-sided values grew by more than this factor over the last three decades.
_GROWTH = 1.5

_WHAT = ("its value", "its first derivative", "its second derivative", "its third derivative",
         "its fourth derivative")  # fmt: skip
_UNITS = ("m", "m/s", "m/s^2")
# the highest derivative that must be finite, by the path's variable
_FINITE_ORDER = {"t": 2, "s": 4}


@dataclass(frozen=True)
class PathBreak:
    """A point of ``[0, t_final]`` where a path is not twice continuously differentiable.

    Attributes
    ----------
    time : float
        Where (s).
    order : int
        Which of ``X``, ``X'``, ``X''`` (0, 1, 2) jumps or is unbounded there.
    before, after : float
        Its values just before and just after ``time``; at an end of the interval, the value
        the formula gives at the end itself and the limit from inside.
    unbounded : bool
        Whether it grows without bound toward ``time`` (or is not finite next to it).
    edge : str or None
        ``"start"`` or ``"end"`` if ``time`` is an end of ``[0, t_final]``.
    """

    time: float
    order: int
    before: float
    after: float
    unbounded: bool = False
    edge: str | None = None
    variable: str = "t"

    def describe(self) -> str:
        """What breaks, where, in words (without the field's name)."""
        what = _WHAT[self.order]
        # enough digits to tell a break near an end from it; a path in s has metres per unit s
        if self.variable == "s":
            unit, at, interval = "m", f"s = {self.time:.10g}", "[0, 1]"
        else:
            unit, at, interval = _UNITS[self.order], f"t = {self.time:.10g} s", "[0, t_final]"
        if self.unbounded:
            finite = np.isfinite(self.before) and np.isfinite(self.after)
            return f"{what} is {'unbounded' if finite else 'not finite'} near {at}"
        if self.edge is not None:
            return (
                f"{what} at {at}, the {self.edge} of {interval}, is {self.before:.6g} {unit} "
                f"by the formula but tends to {self.after:.6g} {unit} from inside (the path "
                "breaks exactly there)"
            )
        size = abs(self.after - self.before)
        values = f"by {size:.3g} {unit}, from {self.before:.6g} to {self.after:.6g}"
        if self.order == 0:
            return f"jumps at {at} ({values})"
        if self.order == 1:
            return f"has a kink at {at} (its first derivative jumps {values})"
        return f"its second derivative jumps at {at} ({values})"


def tip_path_problem(expression: Expression, t_final: float, variable: str = "t") -> str | None:
    """What makes ``expression`` unusable as a tip path on ``[0, t_final]``, or None.

    The solver needs ``X``, ``X'`` and ``X''`` finite everywhere on the interval and continuous;
    the sentence has no field name (validation prefixes it: ``task.tip.x: has a kink at ...``).
    A jump is named as one even where the formula is not finite at the jump itself (``(t -
    1)/abs(t - 1)`` at ``t = 1``); any other failure first as a value that is not finite on a
    grid, then as one that grows without bound between its points. With ``variable="s"`` the
    path is one in the path parameter and ``t_final`` the end of its interval (1): the
    derivatives up to the fourth must then be finite on the grid.
    """
    breaks = path_breaks(expression, t_final, variable)
    jumps = [point for point in breaks if not point.unbounded]
    if jumps:
        return _not_smooth(jumps, variable)
    not_finite = _first_not_finite(expression, t_final, variable)
    if not_finite is not None:
        return not_finite
    return _not_smooth(breaks, variable) if breaks else None


def _first_not_finite(expression: Expression, t_final: float, variable: str) -> str | None:
    t = np.linspace(0.0, t_final, _FINITE_CHECK_POINTS)
    interval = "[0, 1]" if variable == "s" else "[0, t_final]"
    for order, values in enumerate(expression.jet(t, _FINITE_ORDER[variable])):
        bad = ~np.isfinite(values)
        if bad.any():
            at = f"{variable} = {t[np.argmax(bad)]:.6g}"
            return f"{_WHAT[order]} is not finite at {at} (on {interval})"
    return None


def _not_smooth(breaks: list[PathBreak], variable: str) -> str:
    more = len(breaks) - 1
    also = f" (and {more} more such point{'s' * (more > 1)})" if more else ""
    interval = "[0, 1]" if variable == "s" else "[0, t_final]"
    return (
        f"{breaks[0].describe()}{also}: a tip path must be twice continuously differentiable "
        f"on {interval}, since the solver follows it through its second derivative only"
    )


def path_breaks(expression: Expression, t_final: float, variable: str = "t") -> list[PathBreak]:
    """Every point of ``[0, t_final]`` where ``expression`` (of ``variable``, t or s) is not
    twice continuously differentiable, in order, each with the lowest derivative that breaks
    there.

    Where the formula is not finite next to a candidate, the break is ``unbounded``.
    """
    arguments = list(_break_arguments(expression.tree))
    if not arguments:
        return []  # only smooth operations: nothing to look for (the paper's paths)
    t = np.linspace(0.0, t_final, _GRID_POINTS)
    candidates = np.unique(np.concatenate([_zeros(node, t, kind) for node, kind in arguments]))
    candidates = _merge_close(candidates, _AT_END * t_final)
    if candidates.size == 0:
        return []
    breaks = _confirm(expression, candidates, t_final, _scales(expression, t))
    return [replace(point, variable=variable) for point in breaks]


# --------------------------------------------------------------------------- candidates


def _break_arguments(node: Node):
    """``(g, kind)`` for each subexpression ``g`` of t at whose zeros ``node`` may break:
    ``kind`` is ``"sign"`` when only a change of sign matters (``abs``), ``"zero"`` when any
    zero does (touching zeros too: ``sqrt((t - 1)**2)`` is ``abs(t - 1)``)."""
    children = ()
    if isinstance(node, UnaryOp):
        children = (node.operand,)
    elif isinstance(node, BinaryOp):
        children = (node.left, node.right)
        if node.op == "/" and _varies(node.right):
            yield node.right, "zero"
        if node.op == "**" and _varies(node.left) and not _whole_power(node.right):
            yield node.left, "zero"
    elif isinstance(node, Call):
        children = node.args
        yield from _call_arguments(node)
    for child in children:
        yield from _break_arguments(child)


def _call_arguments(node: Call):
    u = node.args[0]
    if not any(_varies(arg) for arg in node.args):
        return
    if node.func == "abs":
        yield u, "sign"
    elif node.func in ("sqrt", "log"):
        yield u, "zero"
    elif node.func == "tan":
        yield Call("cos", (u,)), "zero"
    elif node.func in ("asin", "acos"):
        yield BinaryOp("-", Number(1.0), BinaryOp("**", u, Number(2.0))), "zero"
    elif node.func == "atan2":
        # the branch cut (y = 0, x < 0) and the origin
        yield node.args[0], "sign"
        yield node.args[1], "zero"


def _varies(node: Node) -> bool:
    """Whether ``t`` appears in ``node``."""
    if isinstance(node, Time):
        return True
    if isinstance(node, UnaryOp):
        return _varies(node.operand)
    if isinstance(node, BinaryOp):
        return _varies(node.left) or _varies(node.right)
    if isinstance(node, Call):
        return any(_varies(arg) for arg in node.args)
    return False


def _whole_power(exponent: Node) -> bool:
    """Whether ``u**exponent`` is smooth in u: a constant whole number >= 0."""
    if _varies(exponent):
        return False
    value = float(Expression("", exponent, False).jet(np.array([0.0]))[0][0])
    return np.isfinite(value) and value >= 0 and value.is_integer()


def _zeros(node: Node, t: np.ndarray, kind: str) -> np.ndarray:
    """The zeros of ``node`` on the grid's interval: sign changes (and exact zeros) refined by
    bisection; with ``kind == "zero"`` also the touching zeros, where ``g'`` changes sign and
    ``g`` is nearly zero."""
    g, dg, _ = _jet(node, t)
    zeros = [t[g == 0]]
    zeros.append(_bisect(node, t, g, derivative=False))
    if kind == "zero":
        touching = _bisect(node, t, dg, derivative=True)
        if touching.size:
            value = np.abs(_jet(node, touching)[0])
            size = np.max(np.abs(g[np.isfinite(g)]), initial=0.0)
            zeros.append(touching[value <= 1e-6 * size])
    return np.concatenate(zeros)


def _bisect(node: Node, t: np.ndarray, values: np.ndarray, derivative: bool) -> np.ndarray:
    """Refine every sign change of ``values`` (g, or g' with ``derivative``) between grid
    points by bisection; all brackets at once."""
    with np.errstate(invalid="ignore"):
        change = np.flatnonzero(values[:-1] * values[1:] < 0)
    if change.size == 0:
        return change.astype(float)
    low, high = t[change], t[change + 1]
    low_sign = np.sign(values[change])
    order = 1 if derivative else 0
    for _ in range(_BISECTIONS):
        middle = 0.5 * (low + high)
        same = np.sign(_jet(node, middle)[order]) == low_sign
        low, high = np.where(same, middle, low), np.where(same, high, middle)
    return 0.5 * (low + high)


def _merge_close(times: np.ndarray, distance: float) -> np.ndarray:
    if times.size < 2:
        return times
    keep = np.concatenate([[True], np.diff(times) > distance])
    return times[keep]


def _jet(node: Node, t: np.ndarray):
    return Expression("", node, True).jet(t)


# --------------------------------------------------------------------------- confirmation


def _scales(expression: Expression, t: np.ndarray) -> np.ndarray:
    """The path's own size in X, X' and X'' (largest finite value on the grid), the floor of
    what counts as a jump."""
    out = []
    for values in expression.jet(t):
        finite = np.abs(values[np.isfinite(values)])
        out.append(float(np.max(finite, initial=0.0)))
    # a constant X has X' = X'' = 0: measure them against X over the interval's time scale
    span = float(t[-1])
    out[1] = max(out[1], out[0] / span)
    out[2] = max(out[2], out[1] / span)
    return np.maximum(np.array(out), np.finfo(float).tiny)


def _confirm(expression, candidates, t_final, scales) -> list[PathBreak]:
    """The candidates at which X, X' or X'' jumps or blows up, each with the lowest such
    derivative; all candidates at once (a path can have thousands: ``abs(sin(40*t))``)."""
    # the offsets must reach neither the next candidate nor past an end
    gaps = np.diff(candidates, prepend=-np.inf, append=np.inf)
    reach = np.minimum(_LARGEST_OFFSET * t_final, 0.25 * np.minimum(gaps[:-1], gaps[1:]))
    edge = np.where(
        candidates <= _AT_END * t_final,
        "start",
        np.where(candidates >= t_final * (1 - _AT_END), "end", ""),
    )
    interior = edge == ""
    to_end = 0.5 * np.minimum(candidates, t_final - candidates)
    reach = np.where(interior, np.minimum(reach, to_end), reach)
    h = reach[:, None] * 10.0 ** -np.arange(_DECADES)
    time = np.where(edge == "start", 0.0, np.where(edge == "end", t_final, candidates))
    inward = np.where(edge == "end", -1.0, 1.0)[:, None]
    # one side: just before the candidate, or the formula at the end itself
    before = np.array(expression.jet(np.where(interior[:, None], time[:, None] - h, time[:, None])))
    after = np.array(expression.jet(time[:, None] + inward * h))
    order = np.full(len(candidates), -1)
    unbounded = np.zeros(len(candidates), bool)
    for k in (2, 1, 0):  # the lowest derivative that breaks wins
        jump, grows = _broken(before[k], after[k], scales[k])
        order = np.where(jump | grows, k, order)
        unbounded = np.where(jump | grows, grows & ~jump, unbounded)
    return [
        PathBreak(
            float(time[i]),
            int(order[i]),
            float(before[order[i], i, -1]),
            float(after[order[i], i, -1]),
            bool(unbounded[i]),
            edge[i] or None,
        )
        for i in np.flatnonzero(order >= 0)
    ]


def _broken(before: np.ndarray, after: np.ndarray, scale: float):
    """Which rows of one-sided values (shape (candidates, offsets), largest offset first) show
    a jump (the difference between the sides settles), and which a blow-up (a value not finite,
    or growing as the offset shrinks)."""
    size = np.maximum(np.abs(before), np.abs(after))
    with np.errstate(invalid="ignore"):
        grows = ~np.all(np.isfinite(size), axis=1) | (
            (size[:, -1] > _NEGLIGIBLE * scale) & (size[:, -1] > _GROWTH * size[:, -4])
        )
        difference = after - before
        last = np.abs(difference[:, -1])
        settled = np.abs(difference[:, -1] - difference[:, -2]) < _SETTLED * last
        jump = (last > _NEGLIGIBLE * scale) & settled & ~grows
    return jump, grows
