"""The tracking error of every shipped example against the bound a result must keep.

Solves each example once with its own settings and prints, as one JSON line each, whether it
converged, its largest tracking error on 20001 uniform points, ``tol``, the reach (the sum of
the link lengths) and the error as a fraction of the bound ``tol * reach``
(docs/outputs.md, "Tracking").

Usage: ``PYTHONPATH=. python benchmarks/bench_tracking.py NAME [NAME ...]``
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

import flexbvp
from flexbvp.examples import load_example


def main(names) -> int:
    for name in names:
        problem = load_example(name)
        started = time.perf_counter()
        solution = flexbvp.solve(problem)
        error = solution.evaluate(np.linspace(0, solution.t_final, 20001))["tracking_error"]
        reach = sum(link.length for link in problem.robot.links)
        tol = problem.solver.tol
        record = {
            "name": name,
            "success": solution.success,
            "time": time.perf_counter() - started,
            "max_tracking_error": float(error.max()),
            "tol": tol,
            "reach": reach,
            "ratio_to_tol_reach": float(error.max()) / (tol * reach),
            "tip_point": problem.task.tip_point,
        }
        print(json.dumps(record), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
