"""Bounded memory (docs/solver.md, "Memory"): the collocation solve's meshes are held to what
``solver.memory_limit`` (and ``ulimit -v``) allows, and running out of memory is a failed solve.

The closed-form boundary layer ``eps y'' = y`` (tests/bvp_cases.py) needs far more than 40 nodes
at ``tol = 1e-6`` (its layer is 0.01 wide); a limit sized for 40 nodes must stop it before a
Newton solve on more, naming the limit. What a Newton solve costs per node is measured, not
derived (benchmarks/bench_memory.py); these tests size their limits through the same model.
"""

from __future__ import annotations

import json
import re
import subprocess
import sys
import textwrap

import numpy as np
import pytest
import scipy.integrate._bvp as scipy_bvp
from bvp_cases import boundary_layer
from cli_helpers import example_file, run

from flexbvp.config.reader import Problems
from flexbvp.config.solver import parse_memory_size, parse_solver
from flexbvp.options import SolveOptions
from flexbvp.solvers import collocation, memory, solve_problem

STATUS_OUT_OF_MEMORY = 5
STATUS_MEMORY_LIMIT = 7


def test_a_limit_for_40_nodes_stops_the_layer_before_a_larger_mesh():
    case = boundary_layer(1e-4)
    free = collocation.solve(case.bvp, case.t_guess, case.y_guess, tol=1e-6)
    assert free.success and free.nodes > 40  # what the limit below must prevent
    limit = memory.newton_peak_bytes(40, case.bvp.n)
    held = collocation.solve(case.bvp, case.t_guess, case.y_guess, tol=1e-6, memory_limit=limit)
    assert not held.success
    assert held.status == STATUS_MEMORY_LIMIT
    assert held.nodes <= 40
    assert held.niter >= 1
    assert "memory limit of" in held.message and "at most 40 nodes" in held.message
    assert held.message.endswith("raise solver.memory_limit or loosen tol")


def test_a_first_mesh_over_the_limit_is_refused_before_any_newton_solve():
    case = boundary_layer(1e-4)
    calls = []
    real_splu = scipy_bvp.splu

    def counted(*args, **kwargs):
        calls.append(1)
        return real_splu(*args, **kwargs)

    scipy_bvp.splu = counted
    try:
        refused = collocation.solve(
            case.bvp, case.t_guess, case.y_guess, memory_limit=memory.newton_peak_bytes(5, 2)
        )
    finally:
        scipy_bvp.splu = real_splu
    assert refused.status == STATUS_MEMORY_LIMIT and not refused.success
    assert calls == []
    assert "the first mesh has 11 nodes" in refused.message
    np.testing.assert_array_equal(refused.y, case.y_guess)


def test_the_limit_reaches_collocation_through_solve_problem_and_auto():
    case = boundary_layer(1e-4)
    limit = memory.newton_peak_bytes(40, 2)
    held = solve_problem(
        case.bvp, case.t_guess, case.y_guess, tol=1e-6, method="collocation", memory_limit=limit
    )
    assert held.status == STATUS_MEMORY_LIMIT
    with pytest.raises(ValueError, match="does not take the option"):
        solve_problem(case.bvp, case.t_guess, case.y_guess, method="shooting", memory_limit=limit)


class _FailingFactor:
    """A factorisation whose triangular solves fail as SuperLU's do when malloc fails."""

    def __init__(self, message):
        self.message = message

    def solve(self, rhs):
        raise RuntimeError(self.message)


@pytest.mark.parametrize(
    "failure",
    [
        RuntimeError("Malloc fails for work in dgstrs()."),
        MemoryError(),
    ],
)
def test_an_allocation_failure_in_the_linear_solve_is_a_failed_solve(monkeypatch, failure):
    case = boundary_layer(1e-2)

    def failing_splu(matrix, *args, **kwargs):
        if isinstance(failure, RuntimeError):
            return _FailingFactor(str(failure))
        raise failure

    monkeypatch.setattr(scipy_bvp, "splu", failing_splu)
    result = collocation.solve(case.bvp, case.t_guess, case.y_guess)
    assert not result.success and result.status == STATUS_OUT_OF_MEMORY
    assert result.message.startswith("out of memory")


def test_another_runtime_error_of_the_linear_solve_is_not_hidden(monkeypatch):
    case = boundary_layer(1e-2)
    monkeypatch.setattr(scipy_bvp, "splu", lambda *a, **k: _FailingFactor("something else"))
    with pytest.raises(RuntimeError, match="something else"):
        collocation.solve(case.bvp, case.t_guess, case.y_guess)


def test_the_address_space_limit_caps_the_default():
    # In a child process (the test process's own limit must stay as it is): with RLIMIT_AS a
    # little above the present size, the default limit is what is left, and the layer problem
    # (10123 nodes at tol 1e-10 without a limit; 56 MiB of address space hold about 580),
    # which without a limit would grow its mesh until an allocation fails, is stopped by the
    # memory limit instead.
    script = textwrap.dedent(
        """
        import json, resource, sys
        sys.path.insert(0, "tests")
        from bvp_cases import boundary_layer
        from flexbvp.solvers import collocation, memory
        size = memory._process_size()
        room = 56 * 2**20
        resource.setrlimit(resource.RLIMIT_AS, (size + room, resource.RLIM_INFINITY))
        limit = memory.budget().address_space
        case = boundary_layer(1e-6)
        result = collocation.solve(
            case.bvp, case.t_guess, case.y_guess, tol=1e-10, max_nodes=10**8
        )
        print(json.dumps({"limit": limit, "room": room, "status": result.status,
                          "message": result.message}))
        """
    )
    done = subprocess.run(
        [sys.executable, "-c", script], capture_output=True, text=True, check=True
    )
    record = json.loads(done.stdout.strip().splitlines()[-1])
    assert 0 < record["limit"] <= record["room"]
    assert record["status"] == STATUS_MEMORY_LIMIT, record["message"]
    assert "of address space (what ulimit -v leaves) reached" in record["message"]
    assert record["message"].endswith("raise ulimit -v or loosen tol")


def test_memory_sizes_read_with_their_units():
    assert parse_memory_size("4 GB") == 4 * 10**9
    assert parse_memory_size("512MiB") == 512 * 2**20
    assert parse_memory_size("1.5 gib") == int(1.5 * 2**30)
    assert parse_memory_size("4 parsecs") is None
    assert parse_memory_size("4") is None  # a plain number is bytes, read as a number


def _solver_section(value):
    problems = Problems()
    solver = parse_solver(value, problems)
    return solver, problems.lines


@pytest.mark.parametrize(
    ("value", "expected"),
    [(None, None), ("4 GB", 4 * 10**9), (2e9, 2 * 10**9), ("2**31", 2**31), ("64 MiB", 2**26)],
)
def test_solver_memory_limit_is_parsed(value, expected):
    solver, lines = _solver_section({} if value is None else {"memory_limit": value})
    assert lines == []
    assert solver.memory_limit == expected


@pytest.mark.parametrize(
    ("value", "message"),
    [
        ("4 parsecs", r"solver\.memory_limit: unknown unit 'parsecs'"),
        (4, r"solver\.memory_limit must be at least 1000000 bytes"),
        ("-1 GB", r"solver\.memory_limit must be at least 1000000 bytes .*got '-1 GB'"),
        (True, r"solver\.memory_limit: expected a number or an expression, got a bool"),
    ],
)
def test_a_bad_memory_limit_is_one_line_naming_the_field(value, message):
    solver, lines = _solver_section({"memory_limit": value})
    assert solver is None
    assert len(lines) == 1
    assert re.search(message, lines[0]), lines


def test_solve_options_pass_the_limit_to_collocation_only():
    options = SolveOptions(memory_limit=10**9)
    assert options.continuation_settings().method_options == {"memory_limit": 10**9}
    assert SolveOptions().continuation_settings().method_options == {}
    shooting = SolveOptions(method="shooting", memory_limit=10**9)
    assert "memory_limit" not in shooting.continuation_settings().method_options


def test_a_tiny_memory_limit_ends_the_solve_with_exit_1_naming_it(tmp_path):
    problem = example_file(
        tmp_path,
        "paper-deflection",
        extra="solver:\n  method: collocation\n  starts: [continuation]\n  memory_limit: 20 MB\n",
    )
    out = tmp_path / "out"
    code, stdout, stderr = run(["solve", str(problem), "-o", str(out), "--no-plots"])
    assert code == 1, stderr
    assert "memory limit of 20 MB (solver.memory_limit)" in stderr
    assert "internal error" not in stderr
    # a complete folder of a result that did not converge, never a half-written one
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is False
    assert {"summary.json", "trajectory.csv", "solution.npz"} <= {p.name for p in out.iterdir()}


def test_under_ulimit_v_a_solve_exits_0_or_1_never_3(tmp_path):
    # The cheap case of benchmarks/bench_memory.py's `ulimit`: the paper's joint-velocity
    # problem in a process limited to 1.5 GiB of address space (the three-link arm's own run is
    # the benchmark's).
    problem = example_file(tmp_path, "paper-joint-velocity")
    script = textwrap.dedent(
        f"""
        import resource, sys
        resource.setrlimit(resource.RLIMIT_AS, (1500 * 2**20, resource.RLIM_INFINITY))
        from flexbvp.cli import main
        sys.exit(main(["solve", {str(problem)!r}, "-o", {str(tmp_path / "out")!r},
                       "--no-plots", "--quiet"]))
        """
    )
    done = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True)
    assert done.returncode in (0, 1), done.stderr
    assert "internal error" not in done.stderr


def test_shooting_out_of_memory_is_a_failed_solve_naming_the_limit(monkeypatch):
    # multiple shooting's memory is not predicted; an allocation that fails in it (the
    # three-link arm's shooting fallback under ulimit -v 4000000 did) is a failed solve
    import flexbvp.solvers.api as api
    import flexbvp.solvers.shooting as shooting  # api imports it when shooting is asked for

    def exhausted(*args, **kwargs):
        raise MemoryError

    monkeypatch.setattr(shooting, "solve", exhausted)
    case = boundary_layer(1e-2)
    result = solve_problem(case.bvp, case.t_guess, case.y_guess, method="shooting")
    assert not result.success and result.status == api.SHOOTING_OUT_OF_MEMORY
    assert result.method == "shooting"
    assert result.message.startswith("out of memory: an allocation of multiple shooting failed")
    assert "memory limit of" in result.message
    np.testing.assert_array_equal(result.y, case.y_guess)
