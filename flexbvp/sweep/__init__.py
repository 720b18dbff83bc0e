"""Parameter studies: ``flexbvp sweep SWEEP.yaml -o OUT`` (docs/sweep.md).

- :mod:`~flexbvp.sweep.spec` -- the sweep file: :func:`load_sweep`, :class:`Sweep`;
- :mod:`~flexbvp.sweep.order` -- which point starts from which neighbour;
- :mod:`~flexbvp.sweep.point` -- one point, solved and written by a worker;
- :mod:`~flexbvp.sweep.run` -- :func:`run_sweep`: the folder, the workers, resumption;
- :mod:`~flexbvp.sweep.results` -- ``results.csv``, the figures and ``report.md``;
- :mod:`~flexbvp.sweep.progress` -- the progress bar.
"""

from .progress import SweepProgress
from .run import SweepRun, check_points, run_sweep
from .spec import Sweep, SweepPoint, is_sweep_file, load_sweep, parse_sweep, with_neighbours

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
