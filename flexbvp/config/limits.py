"""The ``limits`` section: what the real arm can do, one bound per joint, redundant joint or
flexible link (docs/problem-file.md, "limits").

Each kind is a list with one item per thing it limits, in a fixed order:

- ``torque`` (N m), ``joint_velocity`` (rad/s), ``joint_angle`` (rad): per joint, base to tip;
- ``acceleration`` (rad/s^2, a box on the control u): per redundant joint, in
  ``task.redundant_joints``' order;
- ``tip_deflection`` (m): per flexible link, base to tip.

An item is a positive number ``b`` (the range ``[-b, b]``), a pair ``[lo, hi]`` with
``lo < hi`` whose either side may be null (no bound on that side), or null (no limit on that
item). One number in place of the list bounds every item alike (``joint_velocity: 2.0``); a
pair in its place is refused, since on an arm of two joints it reads as two symmetric bounds
as well as one range. The form is kept as given (a number stays a number, a pair a pair), so
that :meth:`~flexbvp.config.Problem.to_dict` gives the file back and ``limits.torque[0]`` (or
``limits.joint_angle[1][0]``) names one number for a homotopy or a sweep.

Whether the start, the asked final state and the tip path fit inside the limits needs the arm
and the consistent start: :mod:`flexbvp.limits.feasibility` checks that before a solve.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

from .reader import Problems, Section, describe, keys_of, plural, to_float
from .schema import Bound, Limits, Robot, Task

__all__ = ["LimitItems", "limit_items", "parse_limits"]


@dataclass(frozen=True)
class LimitItems:
    """What one kind of limit is given for: how many items, and what they are.

    ``count`` is None when the part of the document it depends on failed (then the number of
    items is not checked); ``names`` lists the items for messages ("joint 2", "link 2").
    """

    count: int | None
    per: str  # "joint", "redundant joint", "flexible link"
    order: str  # the order of the items, for messages
    owner: str = "arm"  # what has the items: the arm, or the task (redundant joints)
    names: tuple[str, ...] = ()


def limit_items(robot: Robot | None, task: Task | None) -> dict[str, LimitItems]:
    """``{kind: LimitItems}`` for the arm and task of a document (None where they failed)."""
    n = None if robot is None else robot.num_joints
    joints = LimitItems(n, "joint", "base to tip", names=_named("joint", range(1, (n or 0) + 1)))
    redundant = None if task is None else task.redundant_joints
    acceleration = LimitItems(
        None if redundant is None else len(redundant),
        "redundant joint",
        "in task.redundant_joints' order",
        "task",
        _named("joint", redundant or ()),
    )
    flexible = None
    if robot is not None:
        flexible = [k for k, link in enumerate(robot.links, start=1) if link.flexible]
    deflection = LimitItems(
        None if flexible is None else len(flexible),
        "flexible link",
        "base to tip",
        names=_named("link", flexible or ()),
    )
    return {
        "torque": joints,
        "joint_velocity": joints,
        "joint_angle": joints,
        "acceleration": acceleration,
        "tip_deflection": deflection,
    }


def _named(word: str, numbers) -> tuple[str, ...]:
    return tuple(f"{word} {k}" for k in numbers)


def parse_limits(value: Any, items: dict[str, LimitItems], problems: Problems) -> Limits | None:
    """The limits of ``value`` (the ``limits`` section, None if absent), or None after
    reporting every problem to ``problems``."""
    mark = problems.mark()
    sec = Section(value, "limits", keys_of(Limits), problems)
    kinds = {}
    for kind in Limits.KINDS:
        if sec.has(kind):
            kinds[kind] = _parse_kind(sec.data[kind], f"limits.{kind}", items[kind], problems)
    if problems.since(mark):
        return None
    return Limits(**kinds)


def _parse_kind(value: Any, path: str, items: LimitItems, problems: Problems):
    """One kind's list of bounds (or one number for every item)."""
    if items.count == 0:
        problems.add(path, f"the {items.owner} has no {items.per}, so there is nothing to limit")
        return None
    if isinstance(value, (list, tuple)):
        bounds = [_parse_bound(item, f"{path}[{i}]", problems) for i, item in enumerate(value)]
        if items.count is not None and len(bounds) != items.count:
            problems.add(path, _count_message(path, len(bounds), items))
            return None
        return tuple(bounds)
    if isinstance(value, dict):
        problems.add(path, f"expected {_expected(items)}, got a mapping")
        return None
    # one number for every item; a number that is not valid is reported as it is
    bound = _parse_symmetric(value, path, problems)
    if bound is None or items.count is None:
        return None
    return (bound,) * items.count


def _expected(items: LimitItems) -> str:
    return f"a list with one item per {items.per} ({items.order}), or one number for all"


def count_problems(limits: Limits, robot: Robot, task: Task) -> list[str]:
    """One line per kind of ``limits`` whose number of items is not the arm's (or the task's),
    each beginning with the kind's path: the reader checks this for a file, this for limits
    built in code."""
    lines = []
    for kind, items in limit_items(robot, task).items():
        bounds = getattr(limits, kind)
        if bounds is None or items.count is None:
            continue
        path = f"limits.{kind}"
        if items.count == 0:
            lines.append(
                f"{path}: the {items.owner} has no {items.per}, so there is nothing to limit"
            )
        elif len(bounds) != items.count:
            lines.append(f"{path}: {_count_message(path, len(bounds), items)}")
    return lines


def _count_message(path: str, given: int, items: LimitItems) -> str:
    """Wrong number of items: how many there are, and which item limits nothing."""
    has = f"the {items.owner} has {plural(items.count, items.per)}"
    if items.names:
        has += f" ({', '.join(items.names)})"
    rule = f"one item per {items.per}, {items.order}, null for one without a limit"
    if given > items.count:
        return (
            f"{plural(given, 'item')} but {has}: {path}[{items.count}] would limit a "
            f"{items.per} that does not exist (give {rule})"
        )
    return f"{plural(given, 'item')} but {has}: give {rule}"


def _parse_bound(value: Any, path: str, problems: Problems) -> Bound:
    """One item: a positive number, a pair [lo, hi] with lo < hi, or None."""
    if value is None:
        return None
    if isinstance(value, (list, tuple)):
        return _parse_pair(value, path, problems)
    if isinstance(value, dict):
        problems.add(path, "expected a number, a pair [lo, hi] or null, got a mapping")
        return None
    return _parse_symmetric(value, path, problems)


def _parse_symmetric(value: Any, path: str, problems: Problems) -> float | None:
    if isinstance(value, bool):
        problems.add(path, "expected a number, a pair [lo, hi] or null, got a bool")
        return None
    bound = to_float(value, path, problems)
    if bound is not None and bound <= 0:
        problems.add(
            path,
            f"must be > 0 (got {bound!r}): a number b is the range [-b, b]; "
            "write [lo, hi] for a range off zero",
        )
        return None
    return bound


def _parse_pair(value, path: str, problems: Problems) -> tuple[float | None, float | None] | None:
    if len(value) != 2:
        problems.add(path, f"expected a pair [lo, hi], got a list of {len(value)}")
        return None
    mark = problems.mark()
    sides = []
    for k, side in enumerate(value):
        if side is None:
            sides.append(None)
        elif isinstance(side, bool) or isinstance(side, (list, tuple, dict)):
            problems.add(f"{path}[{k}]", f"expected a number or null, got {describe(side)}")
        else:
            sides.append(to_float(side, f"{path}[{k}]", problems))
    if problems.since(mark):
        return None
    lo, hi = sides
    if lo is None and hi is None:
        problems.add(path, "[null, null] bounds neither side: write null for no limit")
        return None
    if lo is not None and hi is not None and not lo < hi:
        problems.add(path, f"expected [lo, hi] with lo < hi, got [{lo!r}, {hi!r}]")
        return None
    return lo, hi
