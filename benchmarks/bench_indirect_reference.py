"""The paper's problem 1 three ways in one run: flexbvp, a CasADi-built indirect reference, direct.

    python benchmarks/bench_indirect_reference.py [--repeats 3] [--intervals 200,400,800,1600]
                                                  [--output FILE]

(default output: benchmarks/results/indirect_reference.md). Needs the optional extra ``bench``
(CasADi): ``pip install -e ".[bench]"``; without it the script says so and exits 2.

Three solvers of ``paper-deflection`` (the cost ``F = x^T Q x + u^T R u`` with ``Q`` on the
elastic coordinates, R = 1e-6, eqs. 13-15 of the paper), side by side:

- **flexbvp**: ``flexbvp.solve`` with the problem's own settings (method ``auto``,
  tol 1e-6), the model and its generated code built once beforehand (the warm cache), as in
  ``bench_planner.py``: the direct starts from the coasting motion and from rest, the second
  solved in a forked process while the first is refined (docs/solver.md, "Several
  extremals"). Twice more: on one core (``SolveOptions(parallel=False)``: the starts in
  turn), and with the R-continuation as well (``solver.starts: [direct, continuation]``,
  which ``auto`` leaves out when the starts agree, as here).
- **The indirect reference** (``CasadiIndirect``): what a careful user would build by hand from
  CasADi expression graphs, without any of flexbvp's generated code or solvers. The reduced
  dynamics ``x' = f(t, x, u)`` on ``x = [theta, theta', Phi, Phi']`` are ``ChainArm``'s
  (``benchmarks/direct_casadi.py``: the arm written independently from the link's modal
  numbers, the dependent joint's acceleration from ``g'' = 0``, so that the task holds along
  every motion that starts on it). Pontryagin's conditions are formed with CasADi: the
  Hamiltonian ``H = F + lambda^T f``, the control from ``dH/du = 0`` (``f`` is affine in ``u``:
  one linear solve, exact), the costate equations ``lambda' = -dH/dx`` at that control, and the
  exact Jacobian of the state-costate right-hand side (its sparsity kept: only the nonzeros are
  evaluated). Both are CasADi Functions evaluated on all mesh points in one call (CasADi maps a
  Function over horizontally stacked arguments) and passed to ``scipy.integrate.solve_bvp`` with
  ``fun_jac`` and ``bc_jac``; boundary conditions ``x(0) = x0``, ``lambda(tf) = 0``. First guess:
  the ``u = 0`` motion integrated by DOP853 (``solve_ivp``) on 101 nodes, costates zero. A
  fixed continuation in R of 11 hand-picked steps (``SCHEDULE``: decades from 1 to 1e-4, a
  half-decade to 1e-5, then quarter-decades), each warm-started on the last solution and its
  mesh, the steps before the target to tol 1e-3 and the target to tol 1e-6.

  The costates are those of the cost divided by the current weight ``w`` (``mu = lambda / w``,
  the same optimum): the control ``u = -R^-1 B^T lambda / 2`` is set by a combination of costates
  several orders of magnitude below the costates themselves, and ``solve_bvp``'s error test,
  relative to ``1 + |f|``, is absolute on small components; unscaled, the continuation's mesh
  grows towards the node budget below R = 1e-4 and the solve at 1e-6 fails (ad hoc, on a
  schedule of decades and half-decades). With ``mu``, ``u`` is of order one.
- **The direct method** (``DirectProblem`` of ``benchmarks/direct_casadi.py``: Hermite-Simpson
  + IPOPT on the same CasADi model), at the mesh that reaches 1e-6 relative accuracy in the
  cost: the smallest N of ``--intervals`` whose cost differs from flexbvp's (tol 1e-6) by at
  most 1e-6, relative, in a first untimed round. Its time is IPOPT's solve (the NLP is built
  outside the timing, once).

Timing: a first, untimed round gives flexbvp's cost (the yardstick of accuracy) and the direct
mesh; then ``--repeats`` rounds, each timing flexbvp, the reference and the direct method one
after the other in the same process; medians. Set-up is outside the timing for all three
(flexbvp: ``planner.build``, the cache load; the reference: its CasADi graphs and Functions; the
direct method: the NLP) and reported apart. A run that did not converge is not a time. Beside
each wall time, the processor time (user + system of the process and of the forked start it
waited for): on a shared machine the load adds to the first, hardly to the second, so that the
ratio of processor times says what the ratio of wall times would be on an idle one (for the
runs on one core; a forked start adds its processor time where the wall time runs in parallel).
"""

from __future__ import annotations

import argparse
import functools
import os
import platform
import resource
import statistics
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from direct_casadi import (  # noqa: E402
    ChainArm,
    DirectProblem,
    _require_casadi,
    _solve_affine,
    command_line,
    parse_intervals,
    state_weight,
    write_report,
)

RESULTS = HERE / "results" / "indirect_reference.md"
PROBLEM = "paper-deflection"
# the control weight's largest eigenvalue at each step: decades while they converge easily, then
# shorter steps, where the boundary layers of the optimum sharpen fastest
SCHEDULE = (1.0, 1e-1, 1e-2, 1e-3, 1e-4, 10**-4.5, 1e-5, 10**-5.25, 10**-5.5, 10**-5.75, 1e-6)
STEP_TOL = 1e-3  # the steps before the target only supply a first guess
MAX_NODES = 100000
ACCURACY = 1e-6  # relative accuracy in cost asked of the direct method
TARGET_RATIO = 1 / 3  # flexbvp's wall time over the reference's (also on one core)
TARGET_RATIO_FORKED = 1 / 5  # the same with the second direct start forked onto a free core


class CasadiIndirect:
    """Pontryagin's boundary problem of the planning problem, in CasADi, solved by ``solve_bvp``.

    Built once (CasADi graphs and Functions: set-up); ``solve`` runs the first guess and the
    continuation in R and returns the solution with its cost.
    """

    def __init__(self, ca, problem, arm: ChainArm | None = None):
        self.ca = ca
        self.arm = arm = arm or ChainArm(ca, problem)
        n, r = arm.n, arm.r
        self.n, self.r = n, r
        self.N = N = 2 * (n + r)
        Q = state_weight(problem, n, r)
        R = np.asarray(problem.objective.R, dtype=float)
        self.target_weight = float(np.max(np.linalg.eigvalsh(R)))
        R_unit = R / self.target_weight  # R = w R_unit along the continuation
        self.t_final = float(problem.task.t_final)

        t, x = ca.SX.sym("t"), ca.SX.sym("x", N)
        mu, u = ca.SX.sym("mu", N), ca.SX.sym("u", len(arm.redundant))
        w = ca.SX.sym("w")
        theta, theta_dot = x[:n], x[n : 2 * n]
        phi, phi_dot = x[2 * n : 2 * n + r], x[2 * n + r :]
        theta_ddot, phi_ddot = arm.accelerations(
            t, ca.vertcat(theta, phi), ca.vertcat(theta_dot, phi_dot), u
        )
        f = ca.vertcat(theta_dot, theta_ddot, phi_dot, phi_ddot)
        state_cost = ca.bilin(ca.sparsify(ca.DM(Q)), x, x)
        # H / w with mu = lambda / w: the same extremals, costates of the size of u
        hamiltonian = state_cost / w + ca.bilin(ca.DM(R_unit), u, u) + ca.dot(mu, f)
        control = _solve_affine(ca, ca.gradient(hamiltonian, u), u)
        y = ca.vertcat(x, mu)
        rhs = ca.substitute(ca.vertcat(f, -ca.gradient(hamiltonian, x)), u, control)
        jacobian = ca.jacobian(rhs, y)
        self.jacobian_rows, self.jacobian_cols = jacobian.sparsity().get_triplet()
        options = {"cse": True}
        self.rhs = ca.Function("rhs", [t, y, w], [rhs], options)
        self.rhs_jacobian = ca.Function(
            "rhs_jacobian_nonzeros", [t, y, w], [ca.vertcat(*jacobian.nonzeros())], options
        )
        self.running_cost = ca.Function(
            "running_cost", [t, y, w], [state_cost + w * ca.bilin(ca.DM(R_unit), control, control)]
        )
        self.coasting = ca.Function("coasting", [t, x], [ca.substitute(f, u, ca.SX.zeros(u.shape))])

        # the start on the task: dependent angles projected, their rates from g' = 0
        angles, rates = arm.initial_dependent(problem)
        x0 = np.zeros(N)
        x0[:n] = np.asarray(problem.initial.theta, dtype=float)
        x0[n : 2 * n] = np.asarray(problem.initial.theta_dot, dtype=float)
        x0[arm.dependent_joints] = angles
        x0[[n + j for j in arm.dependent_joints]] = rates
        x0[2 * n : 2 * n + r] = np.asarray(problem.initial.phi, dtype=float)
        x0[2 * n + r :] = np.asarray(problem.initial.phi_dot, dtype=float)
        self.x0 = x0
        self._bc_a = np.zeros((2 * N, 2 * N))
        self._bc_a[:N, :N] = np.eye(N)
        self._bc_b = np.zeros((2 * N, 2 * N))
        self._bc_b[N:, N:] = np.eye(N)

    # the boundary problem at weight w, in solve_bvp's shapes
    def _fun(self, w: float):
        def fun(t, y):
            return self.rhs(t[None, :], y, w).full()

        return fun

    def _fun_jac(self, w: float):
        size = 2 * self.N

        def fun_jac(t, y):
            nonzeros = self.rhs_jacobian(t[None, :], y, w).full()
            jac = np.zeros((size, size, t.size))
            jac[self.jacobian_rows, self.jacobian_cols, :] = nonzeros
            return jac

        return fun_jac

    def _bc(self, ya, yb):
        return np.concatenate([ya[: self.N] - self.x0, yb[self.N :]])

    def _bc_jac(self, ya, yb):
        return self._bc_a, self._bc_b

    def first_guess(self, nodes: int = 101):
        from scipy.integrate import solve_ivp

        coast = solve_ivp(
            lambda t, x: self.coasting(t, x).full().ravel(),
            (0.0, self.t_final),
            self.x0,
            method="DOP853",
            rtol=1e-8,
            atol=1e-10,
            dense_output=True,
        )
        if coast.status != 0:
            raise RuntimeError(f"the u = 0 motion could not be integrated: {coast.message}")
        t = np.linspace(0.0, self.t_final, nodes)
        return t, np.vstack([coast.sol(t), np.zeros((self.N, nodes))])

    def solve(self, schedule=SCHEDULE, tol: float = 1e-6) -> dict:
        from scipy.integrate import solve_bvp

        if not np.isclose(schedule[-1], self.target_weight, rtol=1e-12):
            raise ValueError(f"the schedule must end at the problem's R ({self.target_weight:g})")
        started = time.perf_counter()
        t, y = self.first_guess()
        steps, solution = [], None
        for k, weight in enumerate(schedule):
            last = k == len(schedule) - 1
            step_started = time.perf_counter()
            solution = solve_bvp(
                self._fun(weight),
                self._bc,
                t,
                y,
                fun_jac=self._fun_jac(weight),
                bc_jac=self._bc_jac,
                tol=tol if last else STEP_TOL,
                max_nodes=MAX_NODES,
            )
            steps.append(
                {
                    "R": weight,
                    "status": solution.status,
                    "nodes": solution.x.size,
                    "refinements": solution.niter,
                    "time_s": time.perf_counter() - step_started,
                }
            )
            if solution.status != 0:
                return {
                    "success": False,
                    "message": f"R = {weight:.3g}: {solution.message}",
                    "steps": steps,
                }
            t, y = solution.x, solution.y
        elapsed = time.perf_counter() - started
        cost, J1 = self._cost(solution, schedule[-1])
        return {
            "success": True,
            "time_s": elapsed,
            "cost": cost,
            "J_deflection": J1,
            "nodes": solution.x.size,
            "steps": steps,
        }

    def _cost(self, solution, weight: float) -> tuple[float, float]:
        """``int F dt`` and ``J1 = int Phi^T Phi dt`` by Simpson's rule on every interval, the
        midpoints from the collocation interpolant (Lobatto IIIA's own stage)."""
        t, y = solution.x, solution.y
        h = np.diff(t)
        mid = t[:-1] + h / 2
        y_mid = solution.sol(mid)
        elastic = slice(2 * self.n, 2 * self.n + self.r)

        def simpson(nodes, mids):
            return float(np.sum(h / 6 * (nodes[:-1] + 4 * mids + nodes[1:])))

        def cost_at(times, values):
            return self.running_cost(times[None, :], values, weight).full().ravel()

        cost = simpson(cost_at(t, y), cost_at(mid, y_mid))
        J1 = simpson(np.sum(y[elastic] ** 2, axis=0), np.sum(y_mid[elastic] ** 2, axis=0))
        return cost, J1


# ----------------------------------------------------------------------------- the run


def _flexbvp(problem, planning, **changes) -> dict:
    """``flexbvp.solve`` with the problem's options, ``changes`` (``SolveOptions`` fields) made."""
    from flexbvp import SolveOptions, solve

    options = SolveOptions.from_problem(problem).replace(**changes)
    started = time.perf_counter()
    solution = solve(problem, planning=planning, options=options)
    elapsed = time.perf_counter() - started
    if not solution.success:
        return {"success": False, "message": solution.message}
    return {
        "success": True,
        "time_s": elapsed,
        "cost": solution.cost["total"],
        "J_deflection": solution.metrics["J_deflection"],
        "nodes": solution.stats.nodes,
        "steps": len(solution.stats.steps),
        "failed_steps": sum(not s["success"] for s in solution.stats.steps),
    }


def _relative(a: float, b: float) -> float:
    return abs(a - b) / abs(b)


def _variant_row(label: str, wall: str, run: dict, default: dict) -> str:
    """A table row of a flexbvp variant, compared with the default's last run."""
    return (
        f"| {label} | {wall} | {run['cost']:.9g} | {run['J_deflection']:.9g} "
        f"| {_relative(run['cost'], default['cost']):.1e}, "
        f"{_relative(run['J_deflection'], default['J_deflection']):.1e} | {run['nodes']} nodes, "
        f"{run['steps']} solves ({run['failed_steps']} failed) | |"
    )


def _direct_mesh(ca, arm, problem, ladder, yardstick: float, progress) -> tuple[dict, list]:
    """The smallest mesh of ``ladder`` whose direct cost is within ``ACCURACY`` of
    ``yardstick`` (relative), built and solved once; every rung tried, for the report."""
    rungs, chosen = [], None
    for intervals in ladder:
        started = time.perf_counter()
        direct = DirectProblem(ca, arm, problem, intervals)
        build_s = time.perf_counter() - started
        result = direct.solve()
        rung = {
            "intervals": intervals,
            "build_s": build_s,
            "success": result["success"],
            "status": result["status"],
            "time_s": result["time_s"],
            "iterations": result["iterations"],
            "cost": result["cost"],
            "rel": _relative(result["cost"], yardstick) if result["success"] else None,
        }
        rungs.append(rung)
        progress(
            f"direct, {intervals} intervals: "
            + (
                f"cost {result['cost']:.9g}, rel. diff. {rung['rel']:.1e}, {result['time_s']:.2f} s"
                if result["success"]
                else f"failed ({result['status']})"
            )
        )
        if result["success"] and rung["rel"] <= ACCURACY:
            chosen = {"direct": direct, **rung}
            break
    if chosen is None:  # not reached: time the finest mesh that converged, and say so
        finest = [r for r in rungs if r["success"]]
        if not finest:
            raise SystemExit("the direct method did not converge on any mesh; no time")
        rung = finest[-1]
        chosen = {"direct": DirectProblem(ca, arm, problem, rung["intervals"]), **rung}
    return chosen, rungs


def _processor_time() -> float:
    """User + system seconds of this process and of its waited-for children (forked starts)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def _with_processor_time(solve) -> dict:
    """``solve()``'s result with ``processor_s``: what the load on a shared machine changes
    least (it adds to the wall time, hardly to the processor time of a computation)."""
    started = _processor_time()
    result = solve()
    result["processor_s"] = _processor_time() - started
    return result


def _summary(runs: list[dict]) -> dict:
    times = [run["time_s"] for run in runs]
    return {
        "median": statistics.median(times),
        "min": min(times),
        "max": max(times),
        "processor": statistics.median(run["processor_s"] for run in runs),
        "last": runs[-1],
    }


#: flexbvp's other rows: ``SolveOptions`` changed.
VARIANTS = {
    "flexbvp-in-turn": {"parallel": False},
    "flexbvp-continuation": {"starts": ("direct", "continuation")},
}


def run(args, progress) -> dict:
    from flexbvp import load_example
    from flexbvp.planner import build

    ca = _require_casadi("bench_indirect_reference.py")
    load_start = os.getloadavg()
    problem = load_example(PROBLEM)
    started = time.perf_counter()
    planning = build(problem)  # cache warm-up / load: set-up, not timed
    flexbvp_build_s = time.perf_counter() - started
    started = time.perf_counter()
    reference = CasadiIndirect(ca, problem)
    reference_build_s = time.perf_counter() - started
    check = reference.arm.check_against_flexbvp(planning)
    progress(
        f"CasADi model vs flexbvp: M {check['mass_matrix']:.1e}, d {check['forcing']:.1e}, "
        f"xdot {check['xdot']:.1e}; reference built in {reference_build_s:.2f} s"
    )

    # the untimed round: flexbvp's cost is the yardstick, the direct mesh is chosen by it
    first = _flexbvp(problem, planning)
    if not first["success"]:
        raise SystemExit(f"flexbvp did not converge ({first['message']}); no time")
    progress(f"flexbvp (untimed round): cost {first['cost']:.9g}, {first['time_s']:.2f} s")
    first_reference = reference.solve()
    if not first_reference["success"]:
        raise SystemExit(f"the reference did not converge ({first_reference['message']}); no time")
    progress(
        f"reference (untimed round): cost {first_reference['cost']:.9g}, "
        f"{first_reference['time_s']:.2f} s"
    )
    chosen, rungs = _direct_mesh(
        ca, reference.arm, problem, args.intervals, first["cost"], progress
    )

    runs = {"flexbvp": [], **{name: [] for name in VARIANTS}, "reference": [], "direct": []}
    for k in range(args.repeats):
        outcome = {"flexbvp": _with_processor_time(lambda: _flexbvp(problem, planning))}
        for name, changes in VARIANTS.items():
            solve = functools.partial(_flexbvp, problem, planning, **changes)
            outcome[name] = _with_processor_time(solve)
        outcome["reference"] = _with_processor_time(reference.solve)
        outcome["direct"] = _with_processor_time(chosen["direct"].solve)
        for name, result in outcome.items():
            if not result["success"]:
                raise SystemExit(
                    f"{name} did not converge in round {k + 1} "
                    f"({result.get('message', result.get('status'))}); no time"
                )
            runs[name].append(result)
        progress(
            f"round {k + 1}: flexbvp {outcome['flexbvp']['time_s']:.2f} s (in turn "
            f"{outcome['flexbvp-in-turn']['time_s']:.2f} s, with the R-continuation "
            f"{outcome['flexbvp-continuation']['time_s']:.2f} s), reference "
            f"{outcome['reference']['time_s']:.2f} s, direct {outcome['direct']['time_s']:.2f} s"
        )
    return {
        "load_start": load_start,
        "load_end": os.getloadavg(),
        "check": check,
        "build": {
            "flexbvp": flexbvp_build_s,
            "reference": reference_build_s,
            "direct": chosen["build_s"],
        },
        "chosen": {k: v for k, v in chosen.items() if k != "direct"},
        "rungs": rungs,
        "summary": {name: _summary(values) for name, values in runs.items()},
        "instructions": (reference.rhs.n_instructions(), reference.rhs_jacobian.n_instructions()),
        "jacobian_nonzeros": len(reference.jacobian_rows),
    }


def _fmt_load(load) -> str:
    return ", ".join(f"{v:.2f}" for v in load)


def report(result: dict, args, command: str) -> str:
    import casadi
    import scipy

    import flexbvp  # the version run: this tree's, whatever pip's metadata says

    s = result["summary"]
    yardstick = s["flexbvp"]["last"]["cost"]
    ratio = s["flexbvp"]["median"] / s["reference"]["median"]
    ratio_direct = s["flexbvp"]["median"] / s["direct"]["median"]
    ratio_in_turn = s["flexbvp-in-turn"]["median"] / s["reference"]["median"]
    chosen = result["chosen"]
    reached = chosen["rel"] is not None and chosen["rel"] <= ACCURACY
    fb, ref, direct = (s[k]["last"] for k in ("flexbvp", "reference", "direct"))

    def wall(name):
        v = s[name]
        return f"{v['median']:.2f} s | {v['min']:.2f} to {v['max']:.2f} s | {v['processor']:.2f} s"

    processor_ratio = s["flexbvp"]["processor"] / s["reference"]["processor"]
    processor_ratio_in_turn = s["flexbvp-in-turn"]["processor"] / s["reference"]["processor"]

    lines = [
        "# The paper's problem 1: flexbvp, a CasADi-built indirect reference, the direct method",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M')}; all three in one process, alternating "
        f"(flexbvp, reference, direct) in each of {args.repeats} timed rounds after an untimed "
        "first round; "
        "medians.",
        "",
        f"Machine: {platform.platform()}, {os.cpu_count()} CPUs, shared; load average (1, 5, 15 "
        f"min) {_fmt_load(result['load_start'])} at the start, {_fmt_load(result['load_end'])} at "
        f"the end. Python {platform.python_version()}, flexbvp {flexbvp.__version__}, "
        f"casadi {casadi.__version__}, numpy {np.__version__}, scipy {scipy.__version__}.",
        "",
        "| method | wall (median) | min to max | processor (median) | cost ∫F dt "
        "| J1 = ∫Φ'Φ dt | rel. diff. to flexbvp: cost, J1 | mesh | set-up (not timed) |",
        "|---|---|---|---|---|---|---|---|---|",
        f"| flexbvp (`flexbvp.solve`, warm cache) | {wall('flexbvp')} | {fb['cost']:.9g} "
        f"| {fb['J_deflection']:.9g} | | {fb['nodes']} nodes, {fb['steps']} continuation steps "
        f"({fb['failed_steps']} failed) | {result['build']['flexbvp']:.2f} s (`planner.build`) |",
        *(
            _variant_row(label, wall(name), s[name]["last"], fb)
            for name, label in (
                (
                    "flexbvp-in-turn",
                    "flexbvp, forked start disabled (`parallel=False`: the starts in turn)",
                ),
                (
                    "flexbvp-continuation",
                    "flexbvp, with the R-continuation (`starts: [direct, continuation]`)",
                ),
            )
        ),
        f"| indirect reference (CasADi + `solve_bvp`) | {wall('reference')} | {ref['cost']:.9g} "
        f"| {ref['J_deflection']:.9g} | {_relative(ref['cost'], yardstick):.1e}, "
        f"{_relative(ref['J_deflection'], fb['J_deflection']):.1e} "
        f"| {ref['nodes']} nodes, {len(ref['steps'])} continuation steps "
        f"| {result['build']['reference']:.2f} s (graphs, Functions) |",
        f"| direct (CasADi + IPOPT, Hermite-Simpson) | {wall('direct')} | {direct['cost']:.9g} "
        f"| {direct['J_deflection']:.9g} | {_relative(direct['cost'], yardstick):.1e}, "
        f"{_relative(direct['J_deflection'], fb['J_deflection']):.1e} "
        f"| {chosen['intervals']} intervals, {direct['iterations']} IPOPT iterations "
        f"| {result['build']['direct']:.2f} s (NLP) |",
        "",
        f"**flexbvp / reference = {ratio:.2f}** (target <= {TARGET_RATIO:.2f}: "
        f"{'met' if ratio <= TARGET_RATIO else 'missed'}; <= {TARGET_RATIO_FORKED:.2f}: "
        f"{'met' if ratio <= TARGET_RATIO_FORKED else 'missed'}); flexbvp / direct = "
        f"{ratio_direct:.2f}; **with the forked start disabled flexbvp / reference = "
        f"{ratio_in_turn:.2f}** (target <= {TARGET_RATIO:.2f}: "
        f"{'met' if ratio_in_turn <= TARGET_RATIO else 'missed'}). "
        f"Processor time (user + system, forked start included): flexbvp / reference = "
        f"{processor_ratio:.2f}, with the forked start disabled {processor_ratio_in_turn:.2f}. "
        "The paper's J1 for problem 1 is reported in the README "
        '("The paper\'s example").',
        "",
        "The reference's continuation (its last timed run; refinements: `solve_bvp`'s mesh "
        "iterations):",
        "",
        "| R | tol | nodes | refinements | time |",
        "|---|---|---|---|---|",
    ]
    for k, step in enumerate(ref["steps"]):
        tol = "1e-6" if k == len(ref["steps"]) - 1 else f"{STEP_TOL:g}"
        lines.append(
            f"| {step['R']:.3g} | {tol} | {step['nodes']} | {step['refinements']} "
            f"| {step['time_s']:.2f} s |"
        )
    lines += [
        "",
        f"The reference's right-hand side is {result['instructions'][0]} CasADi instructions per "
        f"point, its Jacobian's {result['jacobian_nonzeros']} nonzeros "
        f"{result['instructions'][1]}; its model agrees with flexbvp's to "
        f"{result['check']['xdot']:.1e} in the reduced xdot (relative max, "
        f"{result['check']['points']} states on the task; M {result['check']['mass_matrix']:.1e}, "
        f"d {result['check']['forcing']:.1e}).",
        "",
        f"The direct mesh: the smallest N of `--intervals` whose cost is within {ACCURACY:g} "
        "(relative) of flexbvp's, one solve each in the untimed round"
        + ("" if reached else " (**not reached**: the finest mesh that converged is timed)")
        + ":",
        "",
        "| intervals | cost | rel. diff. to flexbvp | IPOPT time | iterations | NLP build |",
        "|---|---|---|---|---|---|",
    ]
    for rung in result["rungs"]:
        if rung["success"]:
            lines.append(
                f"| {rung['intervals']} | {rung['cost']:.9g} | {rung['rel']:.1e} "
                f"| {rung['time_s']:.2f} s | {rung['iterations']} | {rung['build_s']:.2f} s |"
            )
        else:
            lines.append(
                f"| {rung['intervals']} | **no** ({rung['status']}) | | | {rung['iterations']} "
                f"| {rung['build_s']:.2f} s |"
            )
    lines += [
        "",
        "The IPOPT times of this table are each NLP's first solve, which includes the set-up "
        "CasADi does there (the NLP expanded into one SX graph, its derivatives formed); the timed "
        "rounds solve the built NLP again from the same start (the same iterations).",
    ]
    return "\n".join(lines) + "\n"


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=3, help="timed rounds (median)")
    parser.add_argument(
        "--intervals",
        default="200,400,800,1600",
        help="comma-separated direct meshes, tried in order until one reaches 1e-6 in cost",
    )
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    args = parser.parse_args(argv)
    _require_casadi("bench_indirect_reference.py")
    if args.repeats < 1:
        parser.error("--repeats must be >= 1")
    args.intervals = parse_intervals(parser, args.intervals)

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    result = run(args, progress)
    command = command_line("bench_indirect_reference.py", argv)
    write_report(report(result, args, command), args.output, progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
