"""How the free-time search starts on ``flexbvp example minimum-time``: the direct plan with
tf free within the limits, against the phases from the guess alone.

    python benchmarks/bench_min_time_start.py [--output FILE.md] [--repeats 1]

Each run is ``flexbvp solve`` of the example (``--no-plots``) in a process of its own, with
``flexbvp.search.timing_law.START`` set to ``"guess"`` or ``"direct"``, the two taken in turn
(``--repeats`` pairs); per run the processor time of that process (user + system, from
``resource.getrusage`` of the child: what the machine's load changes least), its wall time and
the machine's load average, and from its ``summary.json`` ``t_final``, the cost, the end state
and the phases of the search. The table goes to ``benchmarks/results/min_time_start.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "min_time_start.md"
COMMAND = "python benchmarks/bench_min_time_start.py"

RUN = """
import sys
import flexbvp.search.timing_law as timing_law
timing_law.START = sys.argv[1]
from flexbvp.cli import main
sys.exit(main(["solve", sys.argv[2], "-o", sys.argv[3], "--no-plots", "--quiet"]))
"""


def run_once(start: str, problem_file: Path, folder: Path) -> dict:
    """One solve in a child process; its processor time and what it found."""
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    load = os.getloadavg()[0]
    began = time.perf_counter()
    completed = subprocess.run(
        [sys.executable, "-c", RUN, start, str(problem_file), str(folder)],
        capture_output=True,
        text=True,
        check=False,
    )
    wall = time.perf_counter() - began
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    cpu = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if completed.returncode != 0:
        raise SystemExit(f"the solve with START = {start} failed:\n{completed.stderr[-2000:]}")
    summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    with open(folder / "trajectory.csv", encoding="utf-8") as table:
        header = table.readline().strip().split(",")
        last = table.readlines()[-1].strip().split(",")
    end = {name: abs(float(v)) for name, v in zip(header, last, strict=True) if name in _END}
    search = summary.get("t_final_search") or {}
    return {
        "start": start,
        "cpu_s": cpu,
        "wall_s": wall,
        "load": load,
        "t_final": summary["t_final"],
        "cost": summary["cost"]["total"],
        "end": end,
        "phases": [(p["name"], p["steps"], p["t_final"]) for p in search.get("phases", [])],
        "speed_limited": (search.get("path_speed") or {}).get("limited"),
    }


#: The end state checked (every velocity and elastic coordinate at rest): trajectory.csv's
#: columns at t_final.
_END = ("theta_dot_1", "theta_dot_2", "phi_1", "phi_2", "phi_dot_1", "phi_dot_2", "s_dot")


def write(rows: list[dict], output: Path) -> None:
    lines = [
        "# How the free-time search starts: the direct plan within the limits, or the guess",
        "",
        f"`{COMMAND}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}. Python "
        f"{platform.python_version()}, numpy {np.__version__}, {os.cpu_count()} cores. "
        "`flexbvp solve` of `flexbvp example minimum-time` (`--no-plots`), each run a process "
        "of its own, the two starts in turn; processor time of the process (user + system), "
        "its wall time and the 1-minute load average when it began (the machine is shared: "
        "the processor time is the figure to compare). From the guess the search solves the "
        "whole path twice: without `s_dot >= 0`, then, the motion running backwards, with it; "
        "from the direct start the sharp direct plan (tf free, every limit) shows `s_dot >= 0` "
        "binding and the search takes it from its start. The phases listed are those of the "
        "last solve of the path.",
        "",
        "| start | processor time (s) | wall (s) | load | t_final (s) | cost | "
        "largest end velocity or elastic coordinate | s_dot >= 0 solved with | phases (solves) |",
        "|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        phases = ", ".join(f"{name} ({steps})" for name, steps, _ in row["phases"])
        lines.append(
            f"| {row['start']} | {row['cpu_s']:.1f} | {row['wall_s']:.0f} | {row['load']:.1f} | "
            f"{row['t_final']:.10f} | {row['cost']:.10f} | {max(row['end'].values()):.1e} | "
            f"{'yes' if row['speed_limited'] else 'no'} | {phases} |"
        )
    guess = [r for r in rows if r["start"] == "guess"]
    direct = [r for r in rows if r["start"] == "direct"]
    if guess and direct:
        ratio = np.mean([r["cpu_s"] for r in direct]) / np.mean([r["cpu_s"] for r in guess])
        d_tf = max(abs(a["t_final"] - b["t_final"]) for a in guess for b in direct)
        d_cost = max(abs(a["cost"] - b["cost"]) for a in guess for b in direct)
        lines += [
            "",
            f"Processor time, direct over guess: {ratio:.2f}. Largest difference between the "
            f"two starts' answers: t_final {d_tf:.1e} s, cost {d_cost:.1e}.",
        ]
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text("\n".join(lines) + "\n", encoding="utf-8")


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--output", type=Path, default=RESULTS)
    parser.add_argument("--repeats", type=int, default=1)
    args = parser.parse_args(argv)
    rows = []
    with tempfile.TemporaryDirectory() as scratch:
        problem_file = Path(scratch) / "minimum-time.yaml"
        text = subprocess.run(
            [sys.executable, "-m", "flexbvp", "example", "minimum-time"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout
        problem_file.write_text(text, encoding="utf-8")
        for repeat in range(args.repeats):
            for start in ("guess", "direct"):
                folder = Path(scratch) / f"{start}-{repeat}"
                rows.append(run_once(start, problem_file, folder))
                print(rows[-1], flush=True)
                write(rows, args.output)
    return 0


if __name__ == "__main__":
    sys.exit(main())
