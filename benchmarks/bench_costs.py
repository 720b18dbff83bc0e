"""The reported cost against an accurate integral of the same solution.

Solves a problem once (default: the ``three-link-1e-6`` example with the joint-velocity
objective, whose boundary layer at ``t = 0`` the mesh resolves with steps of a few
microseconds) and integrates the running cost of the returned interpolant three ways:

- as reported (``cost.total``: Gauss-Legendre on the solution's mesh, flexbvp.ocp.costs);
- composite Simpson with 2k subintervals inside every mesh interval (k = 32 and 64): an
  independent rule, converged when the two agree;
- Simpson's rule on 4001 uniform samples (what the results reported before).

It also lists the chosen extremal's cost from the search's table (``extremals``), which must be
``cost.total``. Writes ``results/costs.md``.

Usage: ``PYTHONPATH=. python benchmarks/bench_costs.py [PROBLEM.yaml] [--output FILE]``
"""

from __future__ import annotations

import argparse
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import simpson

import flexbvp
from flexbvp._version import __version__
from flexbvp.config import load_problem
from flexbvp.examples import example_text


def _default_problem():
    text = example_text("three-link-1e-6").replace("kind: deflection", "kind: joint_velocity")
    path = Path("three-link-1e-6-joint-velocity.yaml")
    path.write_text(text.replace("name: three-link-1e-6", "name: three-link-1e-6-jv"), "utf-8")
    try:
        return load_problem(path)
    finally:
        path.unlink()


def refined_simpson(solution, k: int) -> float:
    """Composite Simpson with ``2 k`` subintervals inside every mesh interval."""
    ocp, mesh = solution.ocp, solution.mesh
    s = np.linspace(0.0, 1.0, 2 * k + 1)
    weights = np.ones(2 * k + 1)
    weights[1:-1:2], weights[2:-1:2] = 4.0, 2.0
    weights /= 6.0 * k
    total = 0.0
    for start in range(0, mesh.size - 1, 500):
        a, b = mesh[start : start + 501][:-1], mesh[start : start + 501][1:]
        t = (a[:, None] + (b - a)[:, None] * s[None, :]).ravel()
        state, control = ocp.running_cost(t, solution.y(t), solution.R_scale)
        total += float(np.sum((b - a) * ((state + control).reshape(a.size, -1) @ weights)))
    return total


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("problem", nargs="?")
    parser.add_argument("--output", default=str(Path(__file__).parent / "results" / "costs.md"))
    args = parser.parse_args(argv)
    problem = load_problem(args.problem) if args.problem else _default_problem()
    started = time.perf_counter()
    solution = flexbvp.solve(problem)
    elapsed = time.perf_counter() - started
    assert solution.success, solution.message  # a failed solve is not a measurement
    fine32, fine64 = refined_simpson(solution, 32), refined_simpson(solution, 64)
    t = np.linspace(0.0, solution.t_final, 4001)
    state, control = solution.ocp.running_cost(t, solution.y(t), solution.R_scale)
    uniform = float(simpson(state + control, x=t))
    chosen = next(e for e in solution.extremals if e["chosen"])
    reported = solution.cost["total"]
    rows = [
        ("reported `cost.total` (Gauss-Legendre on the mesh)", reported),
        ("composite Simpson, 64 subintervals per mesh interval", fine32),
        ("composite Simpson, 128 subintervals per mesh interval", fine64),
        ("Simpson on 4001 uniform samples", uniform),
        ("the chosen extremal's `cost` (`extremals`)", chosen["cost"]),
    ]
    lines = [
        "# The reported cost against an accurate integral of the same solution",
        "",
        f"`PYTHONPATH=. python benchmarks/bench_costs.py {args.problem or ''}`".replace(" `", "`")
        + f", {time.strftime('%Y-%m-%d %H:%M')}, flexbvp {__version__}, Python "
        f"{platform.python_version()}, numpy {np.__version__}.",
        "",
        f"Problem `{problem.name}`: solved in {elapsed:.0f} s, {solution.mesh.size} mesh nodes, "
        f"smallest mesh interval {np.min(np.diff(solution.mesh)):.3g} s.",
        "",
        "| integral | value | relative to the 128-subinterval Simpson |",
        "|---|---|---|",
    ]
    lines += [f"| {name} | {value:.16g} | {value / fine64 - 1:.2e} |" for name, value in rows]
    Path(args.output).write_text("\n".join(lines) + "\n", encoding="utf-8")
    print("\n".join(lines))
    return 0


if __name__ == "__main__":
    sys.exit(main())
