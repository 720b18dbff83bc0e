"""The ``task``, ``initial`` and ``final`` sections: the tip path and the states at both ends."""

from __future__ import annotations

from typing import Any

from ..exceptions import ExpressionError
from ..expressions import parse_expression
from .ranges import physical
from .reader import Problems, Section, between, checked, keys_of, plural, to_int, to_vector
from .schema import Final, Initial, Task
from .tip_path import tip_path_problem

__all__ = ["CONSISTENCY_RULES", "TIP_POINTS", "parse_final", "parse_initial", "parse_task"]

#: The values of ``task.tip_point`` and of ``initial.consistency``.
TIP_POINTS = ("rigid", "elastic")
CONSISTENCY_RULES = ("project", "strict")


def parse_task(value: Any, n: int | None, problems: Problems) -> tuple[Task | None, int | None]:
    """The task, and s when it is known."""
    mark = problems.mark()
    sec = Section(value, "task", keys_of(Task), problems)
    t_final = sec.number("t_final", check=physical("t_final"))
    tip_point = sec.choice("tip_point", TIP_POINTS, "rigid")
    tip = _parse_tip(sec, t_final, problems)
    s = len(tip) if tip else None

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
    return Task(t_final, tip, tip_point, joints), s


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
            expression = parse_expression(tip_sec.data[coordinate], allow_t=True, path=path)
        except ExpressionError as error:
            problems.add_line(str(error))
            continue
        if t_final is not None:
            problem = tip_path_problem(expression, t_final)
            if problem is not None:
                problems.add(path, problem)
                continue
        pairs.append((coordinate, expression))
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
