"""How the cost of an arm grows with its links and modes: derivation, code, evaluation, solve.

    python benchmarks/bench_scaling.py [--arms 2x2,3x2,3x3,4x2,5x4] [--points 1000]
                                       [--solve 2x2,3x2] [--objectives deflection,joint_velocity]
                                       [--methods collocation,collocation6] [--output FILE]

(default output: benchmarks/results/scaling.md, with the figure ``scaling.png`` beside it;
``--plot FILE.md`` draws the figure of a written table again). An arm ``NxM`` has ``N`` links:
link 1 a rigid aluminium tube (1 m), links 2..N flexible aluminium strips (1 m, 20 mm x 4 mm,
as in the ``three-link`` example) of ``M`` modes each. A two-link arm tracks an x path, a longer
one an x-y circle of radius 0.2 m, from rest, with joints 1..N-2 (N-1 for two links) redundant.
Every measurement runs in a fresh Python process on an empty or a warm code cache:

- *cold arm* / *cold ocp*: deriving the model (``M``, ``d``) and the necessary conditions with
  SymPy, generating, writing and importing their modules (``flexbvp.build`` on an empty cache,
  the two phases timed apart from its progress lines);
- *cached*: ``flexbvp.build`` in a new process on the warm cache;
- *rhs* / *jacobian*: the boundary problem's right-hand side and its Jacobian at ``--points``
  points (median of 7), per point;
- *solve* (only the arms in ``--solve``): ``flexbvp.solve`` with the default options at the
  paper's ``R = 1e-6`` and ``tol = 1e-6``, warm cache, once per objective of ``--objectives``
  (default the deflection objective; ``joint_velocity`` adds a pair of columns) and per
  boundary-value method of ``--methods`` (``solver.method``; default the problem file's, i.e.
  ``auto``, whose collocation is the fourth-order one; ``collocation6`` the sixth-order
  Lobatto collocation), the processes of one arm run in turn (objective by objective, the
  methods alternating), with the final mesh's nodes within ``END_WINDOW`` of either end and
  its smallest step (where a boundary layer's nodes would be), and the processor time of the
  solve (user + system, forked starts included) beside its wall time; and every process's peak
  resident memory.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import platform
import resource
import shutil
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
RESULTS = HERE / "results" / "scaling.md"
DEFAULT_ARMS = "2x1,2x2,2x4,3x1,3x2,3x3,3x4,4x2,4x4,5x2,5x4"
STRIP = {
    "density": 2710.0,
    "area": "0.02*0.004",
    "flexible": True,
    "youngs_modulus": "71e9",
    "second_moment": "0.02*0.004**3/12",
}


# The solves' trajectories are compared between methods at this many uniform points.
COMPARED = 401
# The nodes within this many seconds of t = 0 and t = tf are counted apart in a solve's cell
# (three widths of the boundary layer of R = 1e-6, about 3.4e-4 s).
END_WINDOW = 1e-3


def problem_document(links: int, modes: int, objective: str = "deflection") -> dict:
    """The problem file of arm ``links x modes`` (module docstring) as a mapping."""
    chain = [{"length": 1.0, "density": 2710.0, "area": 2.0e-4, "flexible": False}]
    chain += [{"length": 1.0, **STRIP, "modes": modes} for _ in range(links - 1)]
    elastic = modes * (links - 1)
    smooth = "pi*(1 - cos(pi*t/4))"  # 0 to 2 pi, at rest at both ends
    if links == 2:
        tip = {"x": "1.6 - 0.2*(1 - cos(pi*t/4))"}
        redundant = [1]
        theta = _elbow(1.6, 0.6, 0.0)
    else:
        centre = (0.45 * links, 0.3 * links)
        tip = {
            "x": f"{centre[0]} + 0.2*cos({smooth})",
            "y": f"{centre[1]} + 0.2*sin({smooth})",
        }
        redundant = list(range(1, links - 1))
        theta = _chain_ik(links, centre[0] + 0.2, centre[1])
    return {
        "name": f"chain-{links}x{modes}",
        "robot": {"gravity": 0.0, "links": chain},
        "task": {
            "t_final": 4.0,
            "tip": tip,
            "tip_point": "rigid",
            "redundant_joints": redundant,
        },
        "initial": {
            "theta": theta,
            "theta_dot": [0.0] * links,
            "phi": [0.0] * elastic,
            "phi_dot": [0.0] * elastic,
            "consistency": "project",
        },
        "objective": (
            {"kind": "deflection", "C": "identity", "R": 1e-6}
            if objective == "deflection"
            else {"kind": objective, "R": 1e-6}
        ),
        "solver": {"tol": 1e-6},
    }


def _elbow(x: float, y: float, base: float) -> list[float]:
    """Relative angles of two unit links, the first turned from ``base``, whose tip is at
    ``(x, y)`` relative to their base (elbow to the right of the line to the target)."""
    distance = math.hypot(x, y)
    inner = math.acos(max(-1.0, min(1.0, (distance**2 - 2.0) / 2.0)))
    first = math.atan2(y, x) - math.atan2(math.sin(inner), 1.0 + math.cos(inner))
    return [first - base, inner]


def _chain_ik(links: int, x: float, y: float) -> list[float]:
    """A configuration of ``links`` unit links with the tip at ``(x, y)``: the redundant links
    fanned at 0.5 rad, then 0.2 rad between each, and the last two by two-link IK."""
    angles, px, py, absolute = [], 0.0, 0.0, 0.0
    for k in range(links - 2):
        relative = 0.5 if k == 0 else 0.2
        absolute += relative
        angles.append(relative)
        px, py = px + math.cos(absolute), py + math.sin(absolute)
    last_two = _elbow(x - px, y - py, absolute)
    return angles + last_two


# ----------------------------------------------------------------------------- worker side


def _worker(mode: str, links: int, modes: int, points: int) -> dict:
    mode, _, objective = mode.partition(":")
    objective, _, method = objective.partition(":")
    import numpy as np

    import flexbvp

    document = problem_document(links, modes, objective or "deflection")
    problem = flexbvp.parse_problem(document, source="bench_scaling")
    marks: dict[str, float] = {}
    started = time.perf_counter()

    def progress(line: str) -> None:
        if line.startswith("arm code: generated") or line.startswith("arm code: cache hit"):
            marks["arm"] = time.perf_counter()

    planning = flexbvp.build(problem, progress)
    built = time.perf_counter()
    result: dict = {"build_s": built - started, "components": 2 * planning.ocp.layout.N}
    if mode == "cold":
        result["arm_s"] = marks.get("arm", started) - started
        result["ocp_s"] = built - marks.get("arm", started)
    if mode == "cached":
        bvp = planning.bvp(1.0)
        rng = np.random.default_rng(0)
        t = np.linspace(0.0, float(problem.task.t_final), points)
        guess_t, guess_y = planning.first_guess(flexbvp.SolveOptions.from_problem(problem))
        y = np.array([np.interp(t, guess_t, row) for row in guess_y])
        y *= 1.0 + 1e-3 * rng.standard_normal(y.shape)
        for name in ("fun", "fun_jac"):
            function = getattr(bvp, name)
            function(t, y)  # warm-up
            times = []
            for _ in range(7):
                t0 = time.perf_counter()
                value = function(t, y)
                times.append(time.perf_counter() - t0)
            if not np.all(np.isfinite(value)):
                raise SystemExit(f"{name} returned non-finite values")
            result[f"{name}_per_point_s"] = statistics.median(times) / points
    if mode == "solve":
        options = flexbvp.SolveOptions.from_problem(problem, method=method or None)
        cpu0 = _processor_seconds()
        t0 = time.perf_counter()
        solution = flexbvp.solve(problem, planning=planning, options=options)
        result["solve_s"] = time.perf_counter() - t0
        result["solve_cpu_s"] = _processor_seconds() - cpu0
        result["method"] = options.method
        result["load"] = os.getloadavg()[0]
        result["success"] = bool(solution.success)
        result["cost"] = float(solution.cost["total"])
        result["cost_repr"] = repr(float(solution.cost["total"]))
        result["nodes"] = int(solution.stats.nodes)
        # where the nodes are: a boundary layer at either end would hold many of them
        mesh = np.asarray(solution.mesh)
        ends = (mesh - mesh[0] < END_WINDOW) | (mesh[-1] - mesh < END_WINDOW)
        result["end_nodes"] = int(np.sum(ends))
        result["smallest_step"] = float(np.min(np.diff(mesh)))
        # the trajectory, for comparing the methods' optima (main, "agreement")
        sampled = solution.evaluate(np.linspace(0.0, float(problem.task.t_final), COMPARED))
        for key in ("theta", "theta_dot", "phi", "phi_dot", "u"):
            result[f"sampled_{key}"] = np.asarray(sampled[key]).tolist()
    result["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return result


def _processor_seconds() -> float:
    """User + system time of this process and its waited-for children (forked starts)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


# ----------------------------------------------------------------------------- driver side


def _run(mode: str, links: int, modes: int, cache: Path, points: int, timeout: float) -> dict:
    env = dict(os.environ, FLEXBVP_CACHE_DIR=str(cache), MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    command = [sys.executable, str(Path(__file__).resolve()), "--worker", mode]
    command += [str(links), str(modes), str(points)]
    try:
        done = subprocess.run(
            command, env=env, capture_output=True, text=True, check=False, timeout=timeout
        )
    except subprocess.TimeoutExpired:
        return {"error": f"more than {timeout:g} s"}
    if done.returncode != 0:
        last = (done.stderr.strip().splitlines() or ["?"])[-1]
        return {"error": f"exit {done.returncode}: {last}"}
    return json.loads(done.stdout.strip().splitlines()[-1])


def _seconds(value) -> str:
    if value is None:
        return "–"
    if value >= 1.0:
        return f"{value:.2f} s"
    if value >= 1e-3:
        return f"{value * 1e3:.1f} ms"
    return f"{value * 1e6:.1f} µs"


def _row(name: str, cold: dict, cached: dict, solves: list[dict | None]) -> str:
    def cell(record: dict, key: str, text=_seconds) -> str:
        if "error" in record:
            return record["error"]
        return text(record.get(key))

    def memory(record: dict | None) -> str:
        if record is None or "error" in record:
            return "–"
        return f"{record['peak_rss_mb']:.0f} MB"

    def solve(solved: dict | None) -> str:
        if solved is None:
            return "–"
        return solved.get("error") or (
            f"{_seconds(solved['solve_s'])}{_processor(solved)}, "
            f"{'converged' if solved['success'] else 'FAILED'}, "
            f"{solved['nodes']} nodes{_ends(solved)}, cost {solved['cost_repr']}"
        )

    cells = [
        name,
        str(cold.get("components", cached.get("components", "?"))),
        cell(cold, "arm_s"),
        cell(cold, "ocp_s"),
        memory(cold),
        cell(cached, "build_s"),
        cell(cached, "fun_per_point_s"),
        cell(cached, "fun_jac_per_point_s"),
    ]
    for solved in solves:
        cells += [solve(solved), memory(solved)]
    return "| " + " | ".join(cells) + " |"


def _processor(solved: dict) -> str:
    if "solve_cpu_s" not in solved:
        return ""
    return f" ({_seconds(solved['solve_cpu_s'])} processor, load {solved['load']:.1f})"


def _ends(solved: dict) -> str:
    if "end_nodes" not in solved:
        return ""
    return (
        f" ({solved['end_nodes']} within {END_WINDOW * 1e3:g} ms of the ends, smallest step "
        f"{solved['smallest_step']:.2g} s)"
    )


_UNITS = {"µs": 1e-6, "ms": 1e-3, "s": 1.0}


def _parse_seconds(cell: str) -> float | None:
    """``"731.7 ms"`` -> 0.7317; the start of a solve cell (``"87.58 s, converged, ..."``);
    None for a cell without a time (an error, ``–``)."""
    words = cell.replace(",", " ").split()
    if len(words) >= 2 and words[1] in _UNITS:
        try:
            return float(words[0]) * _UNITS[words[1]]
        except ValueError:
            return None
    return None


def plot_table(table: Path) -> Path:
    """Draw the table's times against the boundary problem's size, next to it as ``.png``."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    rows = [
        [c.strip() for c in line.strip().strip("|").split("|")]
        for line in table.read_text(encoding="utf-8").splitlines()
        if line.startswith("| ") and line[2].isdigit()
    ]
    series = {
        "cold derivation (arm + ocp code)": lambda r: _sum(
            _parse_seconds(r[2]), _parse_seconds(r[3])
        ),
        "cached build": lambda r: _parse_seconds(r[5]),
        "Jacobian, 1000 points": lambda r: _scaled(_parse_seconds(r[7]), 1000),
        "solve (R = 1e-6, tol 1e-6)": lambda r: _parse_seconds(r[8]),
    }
    figure, axes = plt.subplots(figsize=(7, 4.5))
    for label, value in series.items():
        points = sorted(
            (int(r[1]), value(r), r[0]) for r in rows if r[1].isdigit() and value(r) is not None
        )
        if points:
            axes.plot([p[0] for p in points], [p[1] for p in points], "o-", label=label)
            if label.startswith("cold"):
                for size, seconds, name in points:
                    axes.annotate(name, (size, seconds), textcoords="offset points", xytext=(3, 4))
    axes.set_xscale("log")
    axes.set_yscale("log")
    axes.set_xlabel("boundary problem components (2 x state size)")
    axes.set_ylabel("seconds")
    axes.set_title("flexbvp: cost against links x modes")
    axes.grid(True, which="both", alpha=0.3)
    axes.legend()
    figure.tight_layout()
    target = table.with_suffix(".png")
    figure.savefig(target, dpi=110)
    plt.close(figure)
    return target


def _sum(a: float | None, b: float | None) -> float | None:
    return None if a is None or b is None else a + b


def _scaled(a: float | None, factor: float) -> float | None:
    return None if a is None else a * factor


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--arms", default=DEFAULT_ARMS, help="comma-separated LINKSxMODES")
    parser.add_argument("--solve", default="", help="arms to solve too (comma-separated)")
    parser.add_argument(
        "--objectives", default="deflection", help="objectives of the solves (comma-separated)"
    )
    parser.add_argument(
        "--methods",
        default="",
        help="solver.method of the solves (comma-separated; default: the problem file's)",
    )
    parser.add_argument("--points", type=int, default=1000)
    parser.add_argument("--timeout", type=float, default=1800.0, help="seconds per process")
    parser.add_argument("--output", default=str(RESULTS))
    parser.add_argument("--plot", metavar="TABLE", help="only draw the figure of a table")
    parser.add_argument("--worker", nargs=4, metavar=("MODE", "LINKS", "MODES", "POINTS"))
    args = parser.parse_args(argv)
    if args.plot:
        print(plot_table(Path(args.plot)))
        return 0
    if args.worker:
        mode, links, modes, points = args.worker
        print(json.dumps(_worker(mode, int(links), int(modes), int(points))))
        return 0

    def parse(text: str) -> list[tuple[int, int]]:
        arms = []
        for item in filter(None, (part.strip() for part in text.split(","))):
            links, _, modes = item.partition("x")
            if not (links.isdigit() and modes.isdigit() and int(links) >= 2 and int(modes) >= 1):
                parser.error(f"an arm is LINKSxMODES with LINKS >= 2, MODES >= 1 (got {item!r})")
            arms.append((int(links), int(modes)))
        return arms

    arms, to_solve = parse(args.arms), set(parse(args.solve))
    objectives = [k.strip() for k in args.objectives.split(",") if k.strip()]
    methods = [k.strip() for k in args.methods.split(",") if k.strip()] or [""]
    solve_columns = [(k, method) for k in objectives for method in methods]
    command = "python benchmarks/bench_scaling.py " + " ".join(
        argv if argv is not None else sys.argv[1:]
    )
    header = [
        "# Scaling with links and modes",
        "",
        f"`{command.strip()}`, {time.strftime('%Y-%m-%d %H:%M')}; Python "
        f"{platform.python_version()}, {os.cpu_count()} CPUs; one process per cell (module "
        "docstring of `benchmarks/bench_scaling.py`).",
        "",
        "| arm (links x modes) | BVP components | cold arm code | cold ocp code | peak memory "
        "(cold) | cached build | rhs per point | Jacobian per point | "
        + " | ".join(
            f"solve{'' if k == 'deflection' else ', ' + k}{', ' + method if method else ''} "
            "(R = 1e-6, tol 1e-6) | peak memory (solve)"
            for k, method in solve_columns
        )
        + " |",
        "|---|---|---|---|---|---|---|---|" + "---|---|" * len(solve_columns),
    ]
    output = Path(args.output)
    output.parent.mkdir(parents=True, exist_ok=True)
    lines: list[str] = []
    agreements: list[str] = []
    for links, modes in arms:
        name = f"{links}x{modes}"
        cache = Path(tempfile.mkdtemp(prefix="flexbvp-scaling-"))
        try:
            cold = _run("cold", links, modes, cache, args.points, args.timeout)
            cached = _run("cached", links, modes, cache, args.points, args.timeout)
            solves: list[dict | None] = [None] * len(solve_columns)
            if (links, modes) in to_solve and "error" not in cold:
                solves = [
                    _run(f"solve:{k}:{method}", links, modes, cache, args.points, args.timeout)
                    for k, method in solve_columns
                ]
        finally:
            shutil.rmtree(cache, ignore_errors=True)
        line = _row(name, cold, cached, solves)
        print(line, file=sys.stderr, flush=True)
        lines.append(line)
        if len(methods) > 1:
            agreements += _agreement(name, solve_columns, solves)
        # written after every arm, so that a run stopped early keeps the rows it measured
        output.write_text("\n".join(header + lines + agreements) + "\n", encoding="utf-8")
        plot_table(output)
    print(output.read_text(encoding="utf-8"))
    return 0


def _agreement(name: str, columns: list, solves: list) -> list[str]:
    """Per objective, how far each method's optimum is from the first method's: the costs'
    relative difference, and the largest difference of each sampled quantity relative to its
    largest value over the trajectory (components together)."""
    import numpy as np

    lines = []
    by_objective: dict[str, list] = {}
    for (objective, method), solved in zip(columns, solves, strict=True):
        if solved is not None and "error" not in solved and solved.get("success"):
            by_objective.setdefault(objective, []).append((method, solved))
    for objective, solved in by_objective.items():
        (first, reference), *others = solved
        for method, other in others:
            parts = [
                f"cost {abs(other['cost'] - reference['cost']) / abs(reference['cost']):.1e}"
            ]
            for key in ("theta", "theta_dot", "phi", "phi_dot", "u"):
                a = np.asarray(reference.get(f"sampled_{key}", []), dtype=float)
                b = np.asarray(other.get(f"sampled_{key}", []), dtype=float)
                if a.size and a.shape == b.shape:
                    size = max(float(np.max(np.abs(a))), 1e-300)
                    parts.append(f"{key} {float(np.max(np.abs(a - b))) / size:.1e}")
            lines.append(
                f"\n{name} {objective}: {method or 'default'} against {first or 'default'}, "
                "relative differences: " + ", ".join(parts)
            )
    return lines


if __name__ == "__main__":
    sys.exit(main())
