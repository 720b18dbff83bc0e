"""A whole problem document -> a :class:`~flexbvp.config.Problem`: each section parsed by its
module, every problem of every section reported at once.

This is :func:`~flexbvp.config.parse_problem` without the one check that needs a valid problem
first, the homotopy's start problem (:mod:`.validation`).
"""

from __future__ import annotations

from typing import Any

from ..exceptions import ConfigError
from .limits import limit_items, parse_limits
from .motion import parse_final, parse_initial, parse_task
from .objective import parse_objective
from .output import check_name, parse_output
from .reader import Problems, Section, describe, keys_of
from .robot import parse_robot
from .schema import Problem
from .solver import parse_solver

__all__ = ["parse_document"]


def parse_document(document: Any, source: str, problems: Problems) -> Problem | None:
    """The problem of ``document``, or None after reporting every problem to ``problems``.

    Raises ConfigError at once (one line, naming ``source``) if ``document`` is not a mapping.
    """
    if not isinstance(document, dict):
        raise ConfigError(
            [
                f"{source}: expected a mapping with robot, task, initial, ..., got "
                f"{describe(document)}"
            ],
            source,
        )
    top = Section(document, "", keys_of(Problem), problems)
    for key in ("robot", "task", "initial"):
        top.require(key)
    name = top.string("name", "flexbvp-problem")
    if name is not None:
        check_name(name, problems)
    robot, n, r = parse_robot(top.data["robot"], problems) if top.has("robot") else (None,) * 3
    task, s = parse_task(top.data["task"], n, problems) if top.has("task") else (None, None)
    initial = parse_initial(top.data["initial"], n, r, problems) if top.has("initial") else None
    final = parse_final(top.data.get("final"), n, r, problems)
    objective = parse_objective(top.data.get("objective"), n, r, s, problems, task)
    solver = parse_solver(top.data.get("solver"), problems)
    output = parse_output(top.data.get("output"), problems)
    limits = parse_limits(top.data.get("limits"), limit_items(robot, task), problems)
    if problems.lines:
        return None
    return Problem(
        name=name,
        robot=robot,
        task=task,
        initial=initial,
        final=final,
        objective=objective,
        solver=solver,
        output=output,
        limits=limits,
    )
