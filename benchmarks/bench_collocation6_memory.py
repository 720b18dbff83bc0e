"""Peak memory of one ``collocation6`` Newton solve against its prediction.

    python benchmarks/bench_collocation6_memory.py [--examples three-link-1e-6,paper-deflection]
                                                   [--meshes 1000,2000,4000,8000]

For each example and mesh size ``m`` a fresh process builds the example (warm code cache),
interpolates its first guess onto ``m`` equispaced nodes and runs
:func:`flexbvp.solvers.lobatto.solve` with ``max_nodes = m`` at the example's R and ``tol``,
with the thinning of large warm starts, the merging of intervals and the restart from the
fourth-order solution switched off: Newton's iterations on that one mesh and its residual
control (status 1 when the residuals ask for a finer mesh). The measured peak is the process's
high-water mark of resident memory (``VmHWM``, reset through ``/proc/self/clear_refs`` just
before the solve) above its resident memory then, and ``VmPeak`` above ``VmSize`` for the
address space (which cannot be reset: it includes the set-up's peak); the predictions are
:func:`flexbvp.solvers.lobatto.newton_peak_bytes` and ``newton_address_space_bytes``, whose
constants are set from these measurements (rounded up above the largest ratio). Results:
``benchmarks/results/scaling.md``, section "collocation6".
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(ROOT))


def _status_kb(key: str) -> int:
    with open("/proc/self/status", encoding="ascii") as status:
        for line in status:
            if line.startswith(key):
                return int(line.split()[1])
    raise RuntimeError(f"no {key} in /proc/self/status")


def _worker(example: str, m: int) -> dict:
    import numpy as np

    import flexbvp
    from flexbvp.solvers import lobatto

    problem = flexbvp.load_example(example)
    planning = flexbvp.build(problem)
    options = flexbvp.SolveOptions.from_problem(problem)
    bvp, tol = planning.bvp(1.0), problem.solver.tol
    guess_t, guess_y = planning.first_guess(options)
    t = np.linspace(guess_t[0], guess_t[-1], m)
    y = np.array([np.interp(t, guess_t, row) for row in guess_y])
    # one mesh: no thinning of the guess's mesh, no merging after convergence
    lobatto._PRECOARSEN_NODES = 10**12
    lobatto._MERGE_PASSES = 0
    before, size_before = _status_kb("VmRSS"), _status_kb("VmSize")
    with open("/proc/self/clear_refs", "w", encoding="ascii") as reset:
        reset.write("5")
    started = time.perf_counter()
    solution = lobatto.solve(
        bvp, t, y, tol=tol, max_nodes=m, memory_limit=10**15, restart=False
    )
    elapsed = time.perf_counter() - started
    n = bvp.n
    return {
        "example": example,
        "m": m,
        "n": n,
        "status": solution.status,
        "niter": solution.niter,
        "time_s": elapsed,
        "peak_bytes": (_status_kb("VmHWM") - before) * 1024,
        "virtual_peak_bytes": (_status_kb("VmPeak") - size_before) * 1024,
        "predicted_bytes": lobatto.newton_peak_bytes(m, n),
        "predicted_virtual_bytes": lobatto.newton_address_space_bytes(m, n),
    }


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--examples", default="three-link-1e-6,paper-deflection")
    parser.add_argument("--meshes", default="1000,2000,4000,8000")
    parser.add_argument("--worker", nargs=2, metavar=("EXAMPLE", "M"))
    args = parser.parse_args(argv)
    if args.worker:
        print(json.dumps(_worker(args.worker[0], int(args.worker[1]))))
        return 0
    from flexbvp.solvers.memory import format_bytes

    print(
        "| example | n | nodes m | status | Newton iterations | measured peak (resident) | "
        "predicted | bytes per n^2 m | peak address space | predicted | time |"
    )
    print("|---|---|---|---|---|---|---|---|---|---|---|")
    env = dict(os.environ, MPLBACKEND="Agg")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH", "")]))
    for example in args.examples.split(","):
        for m in map(int, args.meshes.split(",")):
            command = [sys.executable, __file__, "--worker", example, str(m)]
            done = subprocess.run(command, env=env, capture_output=True, text=True, check=False)
            if done.returncode != 0:
                last = (done.stderr.strip().splitlines() or ["?"])[-1]
                print(f"| {example} | | {m} | exit {done.returncode}: {last} |", flush=True)
                continue
            r = json.loads(done.stdout.strip().splitlines()[-1])
            under = "" if r["predicted_bytes"] >= r["peak_bytes"] else " (UNDER)"
            v_under = "" if r["predicted_virtual_bytes"] >= r["virtual_peak_bytes"] else " (UNDER)"
            print(
                f"| {example} | {r['n']} | {m} | {r['status']} | {r['niter']} | "
                f"{format_bytes(r['peak_bytes'])} | {format_bytes(r['predicted_bytes'])}{under} | "
                f"{r['peak_bytes'] / (r['n'] ** 2 * m):.0f} | "
                f"{format_bytes(r['virtual_peak_bytes'])} | "
                f"{format_bytes(r['predicted_virtual_bytes'])}{v_under} | {r['time_s']:.1f} s |",
                flush=True,
            )
    return 0


if __name__ == "__main__":
    sys.exit(main())
