"""The ``task``, ``initial`` and ``final`` sections: the tip path and the states at both ends.

A tip path is given in the time ``t`` or in the path parameter ``s`` in [0, 1] (then the planner
also chooses the timing law s(t), docs/problem-file.md); only a path in s may have a free final
time (``t_final: free`` with ``t_final_range``) and path speeds ``s_dot`` at its ends.
"""

from __future__ import annotations

from typing import Any

from ..exceptions import ExpressionError
from ..expressions import parse_expression
from .ranges import physical
from .reader import (
    Problems,
    Section,
    between,
    checked,
    describe,
    ge,
    keys_of,
    plural,
    to_float,
    to_int,
    to_vector,
)
from .schema import Final, Initial, Task
from .tip_path import tip_path_problem

__all__ = [
    "CONSISTENCY_RULES",
    "FREE",
    "TASK_KEYS",
    "TIP_POINTS",
    "parse_final",
    "parse_initial",
    "parse_task",
]

#: The values of ``task.tip_point`` and of ``initial.consistency``.
TIP_POINTS = ("rigid", "elastic")
CONSISTENCY_RULES = ("project", "strict")
#: The value of ``task.t_final`` that makes the final time an unknown.
FREE = "free"
#: The keys of the task section (``t_final_guess`` is the file's name of a free ``t_final``).
TASK_KEYS = ("t_final", "t_final_range", "t_final_guess", "tip", "tip_point",
             "redundant_joints", "s_dot")  # fmt: skip


def parse_task(value: Any, n: int | None, problems: Problems) -> tuple[Task | None, int | None]:
    """The task, and s when it is known."""
    mark = problems.mark()
    sec = Section(value, "task", TASK_KEYS, problems)
    free = isinstance(sec.data.get("t_final"), str) and sec.data["t_final"].strip() == FREE
    t_final = None if free else sec.number("t_final", check=physical("t_final"))
    tip_point = sec.choice("tip_point", TIP_POINTS, "rigid")
    tip = _parse_tip(sec, t_final, problems)
    s = len(tip) if tip else None
    in_s = tip is not None and any(expression.depends_on_s for _, expression in tip)
    if free:
        t_range, t_final = _parse_free_time(sec, tip is not None and not in_s, problems)
    else:
        for key in ("t_final_range", "t_final_guess"):
            if sec.has(key):
                problems.add(sec.path_of(key), "only with t_final: free")
        t_range = None
    s_dot = _parse_s_dot(sec, tip is not None and not in_s, problems)

    redundancy = None
    if n is not None and s is not None:
        redundancy = n - s
        if redundancy < 1:
            problems.add(
                "task.tip",
                f"the arm has {plural(n, 'joint')} and the task constrains "
                f"{plural(s, 'coordinate')}: there is no redundancy",
            )
            redundancy = None
    joints = _parse_redundant_joints(sec, n, redundancy, problems)
    if problems.since(mark) or tip is None or t_final is None:
        return None, s
    return Task(t_final, tip, tip_point, joints, free, t_range, s_dot), s


def _parse_free_time(sec: Section, in_t: bool, problems: Problems):
    """``(t_final_range, first guess)`` of a free final time, or Nones after reporting."""
    if in_t:
        problems.add(
            "task.t_final",
            "free needs a tip path in s (a path in t fixes the timing: write the tip as a "
            "function of the path parameter s in [0, 1])",
        )
    if not sec.has("t_final_range"):
        sec.require("t_final_range")
        return None, None
    path = sec.path_of("t_final_range")
    t_range = to_vector(sec.data["t_final_range"], path, problems, 2, "[min, max] in s", False)
    if t_range is None:
        return None, None
    bad = [checked(problems, f"{path}[{k}]", v, physical("t_final")) for k, v in enumerate(t_range)]
    if None in bad:
        return None, None
    low, high = t_range
    if not low < high:
        problems.add(path, f"must have min < max (got [{low!r}, {high!r}])")
        return None, None
    guess = sec.number("t_final_guess", default=high, check=between(low, high))
    return (low, high), guess


def _parse_s_dot(sec: Section, in_t: bool, problems: Problems):
    """The path speeds at t = 0 and t_final (None where free), (0.0, None) by default."""
    if not sec.has("s_dot"):
        return (0.0, None)
    path = sec.path_of("s_dot")
    if in_t:
        problems.add(path, "only for a tip path in s (a path in t fixes its speed)")
        return None
    raw = sec.data["s_dot"]
    if not isinstance(raw, (list, tuple)) or len(raw) != 2:
        got = f"{len(raw)} values" if isinstance(raw, (list, tuple)) else describe(raw)
        expected = "[at t = 0, at t_final], a number >= 0 or null each"
        problems.add(path, f"expected {expected}, got {got}")
        return None
    mark = problems.mark()
    speeds = []
    for k, entry in enumerate(raw):
        if entry is None:  # free at that end
            speeds.append(None)
            continue
        value = to_float(entry, f"{path}[{k}]", problems)
        speeds.append(checked(problems, f"{path}[{k}]", value, ge(0)))
    return None if problems.since(mark) else tuple(speeds)


def _parse_tip(sec: Section, t_final: float | None, problems: Problems):
    if not sec.has("tip"):
        sec.require("tip")
        return None
    mark = problems.mark()
    tip_sec = Section(sec.data["tip"], "task.tip", ("x", "y"), problems)
    if not tip_sec.data:
        if not problems.since(mark):  # an unknown key or a non-mapping says enough
            problems.add("task.tip", "must constrain at least one of x, y")
        return None
    pairs = []
    for coordinate in ("x", "y"):  # x before y, whatever the order in the file
        if coordinate not in tip_sec.data:
            continue
        path = f"task.tip.{coordinate}"
        try:
            expression = parse_expression(
                tip_sec.data[coordinate], allow_t=True, allow_s=True, path=path
            )
        except ExpressionError as error:
            problems.add_line(str(error))
            continue
        # a path in s is checked on s in [0, 1], one in t on [0, t_final] (unknown when free:
        # a free final time needs a path in s, which is reported instead)
        end = 1.0 if expression.depends_on_s else t_final
        if end is not None:
            problem = tip_path_problem(expression, end, variable=expression.variable or "t")
            if problem is not None:
                problems.add(path, problem)
                continue
        pairs.append((coordinate, expression))
    variables = {coordinate: e.variable for coordinate, e in pairs if e.variable is not None}
    if len(set(variables.values())) > 1:
        uses = " and ".join(f"{c} uses {v}" for c, v in variables.items())
        problems.add("task.tip", f"{uses}: a tip path uses t or s, never both")
        return None
    return tuple(pairs) if len(pairs) == len(tip_sec.data) and pairs else None


def _parse_redundant_joints(sec, n, redundancy, problems) -> tuple[int, ...]:
    if not sec.has("redundant_joints"):
        return tuple(range(1, redundancy + 1)) if redundancy else ()
    path = sec.path_of("redundant_joints")
    raw = sec.data["redundant_joints"]
    if not isinstance(raw, (list, tuple)):
        raw = [raw]  # a single index is a one-element list
    joints = []
    for i, value in enumerate(raw):
        index = checked(
            problems,
            f"{path}[{i}]",
            to_int(value, f"{path}[{i}]", problems),
            between(1, n) if n is not None else None,
        )
        if index is None:
            continue
        if index in joints:
            problems.add(path, f"joint {index} is listed twice")
        joints.append(index)
    if redundancy is not None and len(raw) != redundancy:
        expected = "1 index" if redundancy == 1 else f"{redundancy} indices"
        problems.add(path, f"expected {expected} (n - s = {redundancy}), got {len(raw)}")
    return tuple(joints)


def parse_initial(value: Any, n: int | None, r: int | None, problems: Problems):
    """The state at t = 0 (n joints, r elastic coordinates; None where not known)."""
    mark = problems.mark()
    sec = Section(value, "initial", keys_of(Initial), problems)
    per_joint, per_elastic = "one per joint", "one per elastic coordinate"
    theta = None
    if sec.has("theta"):
        theta = to_vector(sec.data["theta"], "initial.theta", problems, n, per_joint, False)
    else:
        sec.require("theta")
    vectors = {}
    for key, length, what in (
        ("theta_dot", n, per_joint),
        ("phi", r, per_elastic),
        ("phi_dot", r, per_elastic),
    ):
        raw = sec.data.get(key, 0.0)
        vectors[key] = to_vector(raw, sec.path_of(key), problems, length, what, True)
    consistency = sec.choice("consistency", CONSISTENCY_RULES, "project")
    if problems.since(mark):
        return None
    return Initial(theta, vectors["theta_dot"], vectors["phi"], vectors["phi_dot"], consistency)


def parse_final(value: Any, n: int | None, r: int | None, problems: Problems):
    """The state components fixed at t_final (a block left out is free)."""
    mark = problems.mark()
    sec = Section(value, "final", keys_of(Final), problems)
    vectors = {}
    for key, length, what in (
        ("theta", n, "one per joint"),
        ("theta_dot", n, "one per joint"),
        ("phi", r, "one per elastic coordinate"),
        ("phi_dot", r, "one per elastic coordinate"),
    ):
        if sec.has(key):
            vectors[key] = to_vector(sec.data[key], sec.path_of(key), problems, length, what, True)
    return None if problems.since(mark) else Final(**vectors)
