"""Peak memory of a collocation solve against its prediction, and a solve under ``ulimit -v``.

    python benchmarks/bench_memory.py calibrate [--examples three-link-1e-6,paper-deflection]
                                                [--meshes 500,1000,2000,4000,8000,16000]
                                                [--method collocation|collocation6]
    python benchmarks/bench_memory.py ulimit [--limit-kb 4000000] [--objective joint_velocity]
                                             [--method collocation]

``calibrate``: for each example and mesh size ``m``, a fresh process builds the example (warm
code cache), interpolates its first guess onto ``m`` equispaced nodes and runs one
:func:`flexbvp.solvers.collocation.solve` with ``max_nodes = m`` at the example's R and
``tol``: Newton's iterations on that one mesh, which is what ``solve_bvp`` does between two
refinements. The measured peak is the process's high-water mark of resident memory (``VmHWM``,
reset through ``/proc/self/clear_refs`` just before the solve) above its resident memory then;
the prediction is :func:`flexbvp.solvers.memory.newton_peak_bytes`. Also printed: the sparse
LU's non-zeros (``L.nnz + U.nnz`` of the last factorisation) per entry ``n^2 m``.

``calibrate --method collocation6`` measures the sixth-order method the same way:
:func:`flexbvp.solvers.lobatto.solve` with ``max_nodes = m``, the thinning of large warm
starts, the merging of intervals and the restart from the fourth-order solution switched off
(Newton's iterations on that one mesh and its residual control), against
:func:`flexbvp.solvers.lobatto.newton_peak_bytes` and ``newton_address_space_bytes`` (of the
factorisation the problem gets: banded with separated boundary conditions, as the examples
have, else SuperLU). ``VmPeak`` cannot be reset: the address space includes the set-up's peak.

``ulimit``: ``flexbvp solve`` of the ``three-link-1e-6`` example (with ``--objective``, default
the joint-velocity objective) in a process whose address space is limited to ``--limit-kb``
kB (``ulimit -v``); prints its exit code, time, peak memory and last line. It must be 0 or 1,
never 3.

Results: ``benchmarks/results/memory.md``.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
# this tree's flexbvp, in this process as in the ones it starts (_environment)
sys.path.insert(0, str(ROOT))


def _status_kb(key: str) -> int:
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith(key):
                return int(line.split()[1])
    raise RuntimeError(f"no {key} in /proc/self/status")


def _problem_on(example: str, m: int):
    """The example's boundary problem at its R, its first guess on ``m`` equispaced nodes and
    its ``tol`` (or the two-component layer)."""
    import numpy as np

    import flexbvp
    from flexbvp.examples import load_example

    if example == "layer":
        return _layer(m)
    problem = load_example(example)
    planning = flexbvp.build(problem)
    options = flexbvp.SolveOptions.from_problem(problem)
    bvp, tol = planning.bvp(1.0), problem.solver.tol
    guess_t, guess_y = planning.first_guess(options)
    t = np.linspace(guess_t[0], guess_t[-1], m)
    y = np.array([np.interp(t, guess_t, row) for row in guess_y])
    return bvp, t, y, tol


def _worker_collocation6(example: str, m: int) -> dict:
    from flexbvp.solvers import lobatto
    from flexbvp.solvers.lobatto_equations import separated_ends

    bvp, t, y, tol = _problem_on(example, m)
    # one mesh: no thinning of the guess's mesh, no merging after convergence
    lobatto._PRECOARSEN_NODES = 10**12
    lobatto._MERGE_PASSES = 0
    banded = separated_ends(*bvp.bc_jac(y[:, 0], y[:, -1])) is not None
    before, size_before = _status_kb("VmRSS"), _status_kb("VmSize")
    with open("/proc/self/clear_refs", "w", encoding="ascii") as reset:
        reset.write("5")
    started = time.perf_counter()
    solution = lobatto.solve(bvp, t, y, tol=tol, max_nodes=m, memory_limit=10**15, restart=False)
    elapsed = time.perf_counter() - started
    peak = (_status_kb("VmHWM") - before) * 1024
    n = bvp.n
    return {
        "example": example,
        "m": m,
        "n": n,
        "status": solution.status,
        "niter": solution.niter,
        "time_s": elapsed,
        "peak_bytes": peak,
        "virtual_peak_bytes": (_status_kb("VmPeak") - size_before) * 1024,
        "predicted_bytes": lobatto.newton_peak_bytes(m, n),
        "predicted_virtual_bytes": lobatto.newton_address_space_bytes(m, n, banded=banded),
        "bytes_per_entry": peak / (n * n * m),
        "factorisation": "banded" if banded else "SuperLU",
    }


def _worker(example: str, m: int) -> dict:
    import scipy.integrate._bvp as scipy_bvp

    from flexbvp.solvers import collocation, memory

    bvp, t, y, tol = _problem_on(example, m)

    factors = []
    original = scipy_bvp.splu

    def counted(matrix, *args, **kwargs):
        lu = original(matrix, *args, **kwargs)
        factors.append((int(matrix.nnz), int(lu.L.nnz + lu.U.nnz)))
        return lu

    scipy_bvp.splu = counted
    before, size_before = _status_kb("VmRSS"), _status_kb("VmSize")
    with open("/proc/self/clear_refs", "w", encoding="ascii") as reset:
        reset.write("5")
    started = time.perf_counter()
    solution = collocation.solve(bvp, t, y, tol=tol, max_nodes=m, memory_limit=10**15)
    elapsed = time.perf_counter() - started
    peak = (_status_kb("VmHWM") - before) * 1024
    # VmPeak cannot be reset: it is the larger of the set-up's peak and the solve's
    virtual = (_status_kb("VmPeak") - size_before) * 1024
    n = bvp.n
    return {
        "example": example,
        "m": m,
        "n": n,
        "status": solution.status,
        "niter": solution.niter,
        "time_s": elapsed,
        "peak_bytes": peak,
        "virtual_peak_bytes": virtual,
        "predicted_bytes": memory.newton_peak_bytes(m, n),
        "predicted_virtual_bytes": memory.newton_address_space_bytes(m, n),
        "bytes_per_entry": peak / (n * n * m),
        "jacobian_nnz": factors[-1][0] if factors else 0,
        "lu_nnz": factors[-1][1] if factors else 0,
        "factorisations": len(factors),
    }


def _layer(m: int):
    """``1e-6 y'' = y``, ``y(0) = 1``, ``y(1) = 0`` (two components), a perturbed exact solution
    on ``m`` equispaced nodes and ``tol = 1e-10``: the smallest ``n``, where the per-node share
    of the memory (the state, residuals, indices) weighs most against the ``n^2 m`` blocks."""
    import numpy as np

    from flexbvp.solvers import BVP

    eps = 1e-6
    k = 1.0 / np.sqrt(eps)

    def fun(t, y):
        return np.vstack([y[1], y[0] / eps])

    def fun_jac(t, y):
        jac = np.zeros((2, 2, y.shape[1]))
        jac[0, 1], jac[1, 0] = 1.0, 1.0 / eps
        return jac

    def bc(ya, yb):
        return np.array([ya[0] - 1.0, yb[0]])

    t = np.linspace(0.0, 1.0, m)
    exact = np.vstack([np.exp(-k * t), -k * np.exp(-k * t)])
    y = exact * (1.0 + 1e-3 * np.sin(7.0 * t))
    return BVP(fun=fun, bc=bc, a=0.0, b=1.0, n=2, fun_jac=fun_jac), t, y, 1e-10


def _environment() -> dict:
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    return env


def calibrate(examples: list[str], meshes: list[int], method: str = "collocation") -> list[str]:
    last_column = "factorisation" if method == "collocation6" else "LU non-zeros per n^2 m"
    rows = [
        f"`{method}`:",
        "",
        "| example | n | nodes m | Newton iterations | measured peak (resident) | predicted | "
        f"bytes per n^2 m | peak address space | predicted | {last_column} | time |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    from flexbvp.solvers.memory import format_bytes

    for example in examples:
        for m in meshes:
            command = [sys.executable, __file__, "worker", example, str(m), "--method", method]
            done = subprocess.run(
                command, env=_environment(), capture_output=True, text=True, check=False
            )
            if done.returncode != 0:
                last = (done.stderr.strip().splitlines() or ["?"])[-1]
                rows.append(f"| {example} | | {m} | exit {done.returncode}: {last} | | | | | |")
                print(rows[-1], file=sys.stderr, flush=True)
                continue
            r = json.loads(done.stdout.strip().splitlines()[-1])
            nn = r["n"] ** 2 * r["m"]
            under = "" if r["predicted_bytes"] >= r["peak_bytes"] else " (UNDER)"
            virtual_under = (
                "" if r["predicted_virtual_bytes"] >= r["virtual_peak_bytes"] else " (UNDER)"
            )
            iterations = (
                f"{r['niter']}"
                if method == "collocation6"
                else f"{r['niter']} ({r['factorisations']} LU)"
            )
            last = r["factorisation"] if method == "collocation6" else f"{r['lu_nnz'] / nn:.2f}"
            rows.append(
                f"| {example} | {r['n']} | {m} | {iterations} | "
                f"{format_bytes(r['peak_bytes'])} | {format_bytes(r['predicted_bytes'])}{under} | "
                f"{r['bytes_per_entry']:.0f} | {format_bytes(r['virtual_peak_bytes'])} | "
                f"{format_bytes(r['predicted_virtual_bytes'])}{virtual_under} | "
                f"{last} | {r['time_s']:.1f} s |"
            )
            print(rows[-1], file=sys.stderr, flush=True)
    return rows


def under_ulimit(limit_kb: int, objective: str, method: str | None) -> list[str]:
    import yaml

    from flexbvp.examples import example_text

    document = yaml.safe_load(example_text("three-link-1e-6"))
    document["objective"] = {"kind": objective, "R": document["objective"]["R"]}
    if objective == "deflection":
        document["objective"]["C"] = "identity"
    folder = Path(tempfile.mkdtemp(prefix="flexbvp-ulimit-"))
    problem_file = folder / "problem.yaml"
    problem_file.write_text(yaml.safe_dump(document), encoding="utf-8")

    def limit_address_space() -> None:
        resource.setrlimit(resource.RLIMIT_AS, (limit_kb * 1024, limit_kb * 1024))

    command = [sys.executable, "-m", "flexbvp", "solve", str(problem_file), "--no-plots"]
    command += ["-o", str(folder / "out")] + ([] if method is None else ["--method", method])
    started = time.perf_counter()
    done = subprocess.run(
        command,
        env=_environment(),
        capture_output=True,
        text=True,
        check=False,
        preexec_fn=limit_address_space,
    )
    elapsed = time.perf_counter() - started
    peak = resource.getrusage(resource.RUSAGE_CHILDREN).ru_maxrss / 1024.0
    last = (done.stdout.strip().splitlines() or done.stderr.strip().splitlines() or ["?"])[-1]
    out = folder / "out"
    written = sorted(p.name for p in out.glob("*")) if out.exists() else []
    return [
        f"`ulimit -v {limit_kb}`, three-link-1e-6, objective {objective}, method "
        f"{method or 'auto'}: exit {done.returncode}, "
        f"{elapsed:.1f} s, peak resident {peak:.0f} MB, output files {len(written)}",
        "",
        "    " + last,
        "",
        "stderr (last 8 lines):",
        "",
        *("    " + line for line in done.stderr.strip().splitlines()[-8:]),
    ]


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True)
    cal = sub.add_parser("calibrate")
    cal.add_argument("--examples", default="three-link-1e-6,paper-deflection,layer")
    cal.add_argument("--meshes", default="500,1000,2000,4000,8000,16000")
    cal.add_argument("--method", default="collocation", choices=("collocation", "collocation6"))
    lim = sub.add_parser("ulimit")
    lim.add_argument("--limit-kb", type=int, default=4000000)
    lim.add_argument("--objective", default="joint_velocity")
    lim.add_argument("--method", default=None, help="flexbvp solve --method (default: the file's)")
    work = sub.add_parser("worker")
    work.add_argument("example")
    work.add_argument("m", type=int)
    work.add_argument("--method", default="collocation")
    args = parser.parse_args(argv)
    if args.command == "worker":
        worker = _worker_collocation6 if args.method == "collocation6" else _worker
        print(json.dumps(worker(args.example, args.m)))
        return 0
    if args.command == "calibrate":
        meshes = [int(m) for m in args.meshes.split(",")]
        rows = calibrate(args.examples.split(","), meshes, args.method)
    else:
        rows = under_ulimit(args.limit_kb, args.objective, args.method)
    print("\n".join(rows))
    return 0


if __name__ == "__main__":
    sys.exit(main())
