"""Problem files: YAML (or the equivalent dict) -> frozen dataclasses with every default filled in.

The format is described in docs/problem-file.md. The package, from the bottom up:

- :mod:`~flexbvp.config.schema` -- the frozen dataclasses (:class:`Problem`, :class:`Robot`,
  :class:`Link`, :class:`Task`, ...) that a validated problem is made of;
- :mod:`~flexbvp.config.reader` -- the generic reader: typed values out of a document's
  mappings, every problem collected, one line each, naming the field;
- :mod:`~flexbvp.config.ranges` -- the value ranges of the physical inputs (:data:`RANGES`);
- the section parsers: :mod:`~flexbvp.config.robot`, :mod:`~flexbvp.config.motion` (task,
  initial and final states; the tip path's checks in :mod:`~flexbvp.config.tip_path`),
  :mod:`~flexbvp.config.objective`, :mod:`~flexbvp.config.solver`,
  :mod:`~flexbvp.config.output` and :mod:`~flexbvp.config.limits`, put together by
  :mod:`~flexbvp.config.document`;
- :mod:`~flexbvp.config.fields` -- numeric fields addressed by dotted path
  (``robot.links[1].youngs_modulus``): read one, or change several and validate the result;
- :mod:`~flexbvp.config.validation` -- :func:`parse_problem`: the whole validation;
- :mod:`~flexbvp.config.yaml_io` -- :func:`load_problem` and :func:`parse_problem_text` (safe,
  size-capped YAML reading) and :func:`dump_problem` (the ``config.resolved.yaml`` of a run).

:meth:`Problem.to_dict` gives back a plain document that :func:`parse_problem` turns into an equal
:class:`Problem`.
"""

from .schema import Final, Initial, Link, Objective, Output, Payload, Problem, Robot, Solver, Task
from .validation import MAX_ELEMENTS, MAX_MODES, MAX_NATURAL_FREQUENCY, RANGES, parse_problem
from .yaml_io import MAX_FILE_BYTES, dump_problem, load_problem, parse_problem_text

__all__ = [
    "MAX_ELEMENTS",
    "MAX_FILE_BYTES",
    "MAX_MODES",
    "MAX_NATURAL_FREQUENCY",
    "RANGES",
    "Final",
    "Initial",
    "Link",
    "Objective",
    "Output",
    "Payload",
    "Problem",
    "Robot",
    "Solver",
    "Task",
    "dump_problem",
    "load_problem",
    "parse_problem",
    "parse_problem_text",
]
