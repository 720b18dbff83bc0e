"""Problem 1 planned with geometric stiffening and more modes, by the start from fewer modes.

    python benchmarks/bench_modes.py [--modes 5,6] [--check-modes 8,10] [--with-search]
                                     [--output FILE]

(default output: benchmarks/results/modes.md). For each number of modes ``m`` on link 2: the
paper's problem 1 (``flexbvp example paper-deflection``) with ``geometric_stiffening: true`` on
link 2 and ``modes: m``, solved with ``solver.starts: [modes]`` (docs/solver.md, "Several
extremals": the arm with two modes, then rungs of two more, each refined at the requested R);
with ``--with-search`` also by the default search (the R-continuation from the coasting motion
first), for the time and the extremal. Each plan is then

- replayed in Exudyn by ``flexbvp verify`` (extra ``verify``; skipped without it): the peak tip
  deflection planned and replayed, the criterion being agreement within 10 %;
- driven, joint angles as planned, through the stiffened model with ``--check-modes`` modes
  (:func:`flexbvp.model.prescribed.elastic_response`): what the modes the plan lacks would add.
  A plan that leans on its truncation deflects more there than it planned.

Times are of one run each, on whatever else the machine is doing: ad-hoc figures, not medians.
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

from flexbvp import __version__, load_example, load_problem, parse_problem, solve, write_output
from flexbvp.model.arm import Arm
from flexbvp.model.prescribed import JointMotion, elastic_response, tip_deflection
from flexbvp.rundata import load_run
from flexbvp.verify import exudyn_available, verify

RESULTS = Path(__file__).resolve().parent / "results" / "modes.md"


def stiffened_problem(modes: int, starts="auto"):
    """Problem 1 with geometric stiffening and ``modes`` modes on link 2."""
    document = load_example("paper-deflection").to_dict()
    link = document["robot"]["links"][1]
    link.update(modes=modes, geometric_stiffening=True)
    document["name"] = f"stiffened-{modes}-modes"
    document["initial"]["phi"] = document["initial"]["phi_dot"] = 0.0
    document["objective"]["C"] = "identity"
    document["solver"]["starts"] = starts
    return parse_problem(document, source=document["name"])


def with_more_modes(folder: Path, modes: int) -> float:
    """The peak tip deflection over ``[0, t_final]`` of the plan in ``folder`` with its joint
    angles driving the same arm with ``modes`` modes on every flexible link, from rest."""
    problem = load_problem(folder / "config.resolved.yaml")
    links = tuple(
        dataclasses.replace(link, modes=modes) if link.flexible else link
        for link in problem.robot.links
    )
    arm = Arm(dataclasses.replace(problem.robot, links=links))
    run = load_run(folder)
    motion = JointMotion(run.t, run.series("theta"))
    r = arm.num_elastic
    phi, _ = elastic_response(arm, motion, run.t, np.zeros(r), np.zeros(r))
    return float(np.max(tip_deflection(arm, motion, run.t, phi)))


def measure(modes: int, starts, check_modes, root: Path) -> dict:
    problem = stiffened_problem(modes, starts)
    label = "modes" if starts != "auto" else "search"
    print(f"{problem.name}, starts {starts}: solving", file=sys.stderr, flush=True)
    started = time.perf_counter()
    solution = solve(problem)
    elapsed = time.perf_counter() - started
    folder = root / f"{problem.name}-{label}"
    write_output(solution, folder, plots=False)
    row = {
        "modes": modes,
        "how": "`starts: [modes]`" if starts != "auto" else "default search",
        "success": solution.success,
        "time_s": elapsed,
        "cost": solution.cost["total"],
        "minimum": solution.success and bool(solution.second_order.minimum),
        "planned": float(solution.metrics["max_tip_deflection"]),
        "found_by": next((e["how"] for e in solution.extremals if e["chosen"]), ""),
    }
    if exudyn_available():
        replay = verify(folder, plots=False)
        row["replayed"] = replay["replayed_max_tip_deflection"]
        row["difference"] = replay["max_tip_deflection_difference"]
    row["more_modes"] = {k: with_more_modes(folder, k) for k in check_modes}
    return row


def table(rows: list[dict], check_modes) -> str:
    more = " | ".join(f"{k} modes, same joints" for k in check_modes)
    lines = [
        "| modes | solved by | converged | time | cost | local minimum | planned peak | "
        f"replayed peak | replayed / planned | {more} |",
        "|---" * (9 + len(check_modes)) + "|",
    ]
    for row in rows:
        replayed = row.get("replayed")
        ratio = f"{replayed / row['planned']:.3f}" if replayed is not None else ""
        shown = f"{replayed:.4g} m" if replayed is not None else "(no Exudyn)"
        others = " | ".join(f"{value:.4g} m" for value in row["more_modes"].values())
        lines.append(
            f"| {row['modes']} | {row['how']} | {'yes' if row['success'] else '**no**'} | "
            f"{row['time_s']:.0f} s | {row['cost']:.6g} | {'yes' if row['minimum'] else 'no'} | "
            f"{row['planned']:.4g} m | {shown} | {ratio} | {others} |"
        )
    return "\n".join(lines)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--modes", default="6", help="modes on link 2, comma-separated")
    parser.add_argument("--check-modes", default="8,10", help="modes of the truncation check")
    parser.add_argument("--with-search", action="store_true", help="also the default search")
    parser.add_argument("--output", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    counts = [int(v) for v in args.modes.split(",")]
    check_modes = [int(v) for v in args.check_modes.split(",")]
    rows = []
    with tempfile.TemporaryDirectory(prefix="bench-modes-") as root:
        for modes in counts:
            rows.append(measure(modes, ["modes"], check_modes, Path(root)))
            if args.with_search:
                rows.append(measure(modes, "auto", check_modes, Path(root)))
            args.output.write_text(report(rows, check_modes), encoding="utf-8")
    print(report(rows, check_modes))
    return 0


def report(rows, check_modes) -> str:
    return "\n".join(
        [
            "# Problem 1 with geometric stiffening, planned with more modes, and verified",
            "",
            f"`{' '.join(['python benchmarks/bench_modes.py', *sys.argv[1:]])}`, "
            f"{time.strftime('%Y-%m-%d %H:%M')}.",
            "",
            f"Python {platform.python_version()}, flexbvp {__version__}. Problem 1 with "
            "`geometric_stiffening: true` and `modes: m` on link 2; replayed by `flexbvp verify` "
            "(12 ANCF elements); the last columns drive the stiffened arm with more modes by the "
            "planned joint angles, from rest. One run each, ad hoc (not medians).",
            "",
            table(rows, check_modes),
            "",
        ]
    )


if __name__ == "__main__":
    sys.exit(main())
