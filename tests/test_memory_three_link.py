"""The three-link joint-velocity example under ``ulimit -v 4000000`` (4 GB of address space),
as a whole ``flexbvp solve`` process: it solves, or it ends with exit 1 and a message naming
the memory limit; never exit 3 (an internal error). docs/solver.md, "Memory".

The example is ``three-link-1e-6`` (28-component boundary problem, R = 1e-6, tol 1e-6) with
``objective: {kind: joint_velocity, R: 1e-6}``. The reference cost is the independent direct
transcription's (``benchmarks/bench_large_direct.py``: CasADi + IPOPT, Hermite-Simpson on 800
and 1600 graded intervals, 0.347243761151825 and 0.3472437593270012, Richardson-extrapolated
for the method's order 4; ``benchmarks/results/large_direct.md``).
"""

from __future__ import annotations

import json
import os
import resource
import subprocess
import sys
import time

import pytest
from cli_helpers import example_file

from flexbvp.solvers import memory

#: The direct transcription's extrapolated optimum (module docstring).
DIRECT_COST = 0.3472437593270012 + (0.3472437593270012 - 0.347243761151825) / 15
ADDRESS_SPACE = 4_000_000 * 1024  # ulimit -v 4000000 (kilobytes)

LONG = pytest.mark.skipif(
    os.environ.get("FLEXBVP_LONG_TESTS") != "1",
    reason="a solve of about a minute of processor time; FLEXBVP_LONG_TESTS=1 runs it",
)


def _limit_address_space():
    resource.setrlimit(resource.RLIMIT_AS, (ADDRESS_SPACE, resource.RLIM_INFINITY))


@LONG
def test_three_link_joint_velocity_under_4_gb_of_address_space_solves_or_names_the_limit(
    tmp_path,
):
    problem = example_file(
        tmp_path,
        "three-link-1e-6",
        replace=[("  kind: deflection\n  C: identity\n", "  kind: joint_velocity\n")],
    )
    out = tmp_path / "out"
    started = time.perf_counter()
    done = subprocess.run(
        [sys.executable, "-m", "flexbvp", "solve", str(problem), "-o", str(out), "--no-plots"],
        capture_output=True,
        text=True,
        preexec_fn=_limit_address_space,
        check=False,
    )
    elapsed = time.perf_counter() - started
    assert done.returncode in (0, 1), done.stderr[-3000:]
    assert "internal error" not in done.stderr
    if done.returncode == 1:
        assert "memory limit" in done.stderr, done.stderr[-3000:]
    # The default (auto) solves this 28-component problem by collocation6, whose banded
    # factorisation reserves no more address space than it uses: its optimum's Newton solves
    # (about 6000 nodes, about 1 GB resident) fit 4 GB, where solve_bvp's (about 25 000 nodes,
    # SuperLU reserving ten times its resident memory) did not. With the machine's own memory
    # ample for that, the solve must succeed.
    total = memory.machine_memory()
    if done.returncode == 1 and total is not None and total < 2 * ADDRESS_SPACE:
        return  # the resident limit (a fraction of a small machine's memory) may bind first
    assert done.returncode == 0, done.stderr[-3000:]
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is True
    assert summary["objective"] == "joint_velocity"
    cost = summary["cost"]["total"]
    assert abs(cost - DIRECT_COST) <= 1e-7 * DIRECT_COST, (cost, DIRECT_COST, elapsed)
