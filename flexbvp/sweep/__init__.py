"""Parameter studies: ``flexbvp sweep SWEEP.yaml -o OUT`` (docs/sweep.md).

- :mod:`~flexbvp.sweep.spec` -- the sweep file: :func:`load_sweep`, :class:`Sweep`;
- :mod:`~flexbvp.sweep.order` -- which point starts from which neighbour;
- :mod:`~flexbvp.sweep.point` -- one point, solved and written by a worker;
- :mod:`~flexbvp.sweep.run` -- :func:`run_sweep`: the folder, the workers, resumption;
- :mod:`~flexbvp.sweep.results` -- ``results.csv``, the figures and ``report.md``;
- :mod:`~flexbvp.sweep.progress` -- the progress bar.
"""

import importlib

#: Where each name lives. Loaded on first use: ``flexbvp check`` of a problem file asks only
#: whether the document is a sweep, and need not import the workers and the pool of ``run``.
_HOMES = {
    "SweepProgress": "progress",
    "SweepRun": "run",
    "check_points": "run",
    "run_sweep": "run",
    "Sweep": "spec",
    "SweepPoint": "spec",
    "is_sweep_file": "spec",
    "load_sweep": "spec",
    "parse_sweep": "spec",
    "with_neighbours": "spec",
}


def __getattr__(name: str):
    if name not in _HOMES:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(importlib.import_module(f".{_HOMES[name]}", __name__), name)
    globals()[name] = value
    return value


__all__ = [
    "Sweep",
    "SweepPoint",
    "SweepProgress",
    "SweepRun",
    "check_points",
    "is_sweep_file",
    "load_sweep",
    "parse_sweep",
    "run_sweep",
    "with_neighbours",
]
