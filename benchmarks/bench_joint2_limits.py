"""Problem 1 under bounds on the elbow's torque: this tree against an earlier commit.

    python benchmarks/bench_joint2_limits.py [--bounds 0.5,0.3,0.25,0.2] [--against COMMIT]
                                             [--timeout 600] [--out FILE]
                                             [--polish-scale round-off|auto]
    python benchmarks/bench_joint2_limits.py --direct-plans 0.25,0.2 [--intervals 200]
                                             [--out FILE]
    python benchmarks/bench_joint2_limits.py --walk-stall 0.2 [--out FILE]
    python benchmarks/bench_joint2_limits.py --crossings 0.215 [--out FILE]

Problem 1 (``paper-deflection``) with ``limits.torque: [null, B]`` (``|tau_2| <= B`` N m; the
unconstrained optimum peaks at 0.926 N m on joint 2, the feasible edge lies near 0.18 N m,
benchmarks/results/joint2_edge.md), each bound solved cold by ``flexbvp.solve`` with default
settings in a fresh Python process, by this tree and, with ``--against``, by ``COMMIT``'s tree
(``git archive`` into a temporary folder, removed afterwards), the two alternated bound by
bound, both on the shared generated-code cache (warmed by an untimed solve without limits
first). A process still running after ``--timeout`` seconds of wall time is stopped; its
row says so. Per solve: the processor time of the whole process (user + system, from the
operating system's accounting of the child, so it counts a stopped process too), whether it
converged, the eps the smoothing reached, the cost and its difference from the direct
method's Richardson value in ``tests/data/limits_reference.json`` (cases ``p1-torque2-B``,
``benchmarks/bench_limits.py``), the largest ``|tau_2| - B`` on the mesh and 4001 samples, the
final mesh's nodes, the nodes summed over every solve of the search (``stats.steps``) and the
solves per phase.

``--polish-scale auto``: the smoothing's polish tests the residual with the auto scale alone,
not raised by ``flexbvp.solvers.smoothing.round_off_scale`` (whether a case needs it).

``--direct-plans``: no indirect solve; the direct plans at each bound instead, each simulated
with its own control (:func:`direct_plans`): whether a plan that keeps the bound at its
collocation points keeps it along the motion its control drives.

``--walk-stall B``: the search's walk in the limits alone (at ``eps = 1e-2``, from the
unconstrained optimum, as :func:`flexbvp.solve` runs it where the direct start fails), and on
the plan it stopped at, the control law at that plan's states at its own bound and at tighter
ones (:func:`walk_stall`): where the limited torque's coefficient in the control crosses zero.

``--crossings B``: where ``a = d tau_2 / du`` changes sign on the plans the search starts from
at ``B`` (the direct optimum on 200 uniform intervals from the unconstrained optimum, and on 400
from that plan, as :meth:`flexbvp.search.limited._LimitedPath.start_from_direct` solves them)
and on ``flexbvp.solve``'s answer (:func:`crossings`): ``c = tau_2(u = 0)`` there against the
bound. Where ``a = 0`` no control moves the torque, so a state with ``c`` beyond the bound has
no admissible control at all.

Written to ``benchmarks/results/joint2_limits.md`` by default (``--out``).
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

ROOT = Path(__file__).resolve().parent.parent
RESULTS = ROOT / "benchmarks" / "results" / "joint2_limits.md"
REFERENCE = ROOT / "tests" / "data" / "limits_reference.json"

# What each process runs (its tree first on the path): one cold solve, a JSON line.
WORKER = """
import dataclasses, json, sys
import numpy as np
if sys.argv[2:] == ["auto"]:  # the polish with the auto scale alone (--polish-scale auto)
    import flexbvp.solvers.smoothing as smoothing
    from flexbvp.solvers.continuation_records import auto_scale
    smoothing.round_off_scale = lambda bvp, t, y, tol: auto_scale(y)
from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
bound = float(sys.argv[1])
problem = dataclasses.replace(load_example("paper-deflection"), limits=Limits(torque=(None, bound)))
solution = solve(problem)
peak = max(float(np.max(np.abs(p["tau"][1]))) for p in (solution.evaluate(solution.mesh),
                                                         solution.samples))
phases = {}
for step in solution.stats.steps:
    phase = step.get("phase", "without limits")
    phases[phase] = phases.get(phase, 0) + 1
smoothing = solution.smoothing or {}
print(json.dumps({
    "success": bool(solution.success), "message": solution.message,
    "cost": float(solution.cost["total"]), "excess": peak - bound,
    "eps": smoothing.get("reached"), "nodes": int(solution.stats.nodes),
    "nodes_solved": int(sum(step["nodes"] for step in solution.stats.steps)),
    "phases": phases,
}))
"""

WARM = """
from flexbvp import load_example, solve
solve(load_example("paper-deflection"))
"""


def run(tree: Path, code: str, args: list[str], timeout: float) -> tuple[dict | None, float]:
    """``code`` in a fresh process of ``tree``: its JSON answer (None when stopped or failed)
    and the processor time it used."""
    env = {**os.environ, "PYTHONPATH": str(tree), "MPLBACKEND": "Agg"}
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    process = subprocess.Popen(
        [sys.executable, "-P", "-c", code, *args],
        cwd=tree,
        env=env,
        stdout=subprocess.PIPE,
        stderr=subprocess.DEVNULL,
        text=True,
    )
    try:
        out, _ = process.communicate(timeout=timeout)
    except subprocess.TimeoutExpired:
        process.kill()
        process.communicate()
        out = None
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    seconds = (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)
    if out is None or process.returncode != 0:
        return None, seconds
    lines = [line for line in out.splitlines() if line.startswith("{")]
    return (json.loads(lines[-1]) if lines else None), seconds


def reference_costs() -> dict[float, float]:
    cases = json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]
    return {
        float(case["limits"]["torque"][1]): case["cost"]
        for name, case in cases.items()
        if name.startswith("p1-torque2-") and case.get("success")
    }


def row(
    tree_name: str,
    bound: float,
    answer: dict | None,
    seconds: float,
    timeout: float,
    reference: float | None,
) -> str:
    if answer is None:
        return (
            f"| {bound:g} | {tree_name} | stopped after {timeout:g} s (or crashed) | "
            f"{seconds:.1f} |  |  |  |  |  |  |  |"
        )
    versus = "" if reference is None else f"{answer['cost'] / reference - 1:.1e}"
    phases = ", ".join(f"{k} {v}" for k, v in answer["phases"].items())
    eps = "" if answer["eps"] is None else f"{answer['eps']:g}"
    return (
        f"| {bound:g} | {tree_name} | {'yes' if answer['success'] else 'no'} | {seconds:.1f} | "
        f"{eps} | {answer['cost']:.10g} | {versus} | {answer['excess']:.1e} | "
        f"{answer['nodes']} | {answer['nodes_solved']} | {phases} |"
    )


def simulated_peak(ocp, nodes, control, x0) -> tuple[float, float, np.ndarray]:
    """The motion ``control(t)`` drives from ``x0`` (DOP853, tolerances 1e-10, steps of at most
    an eighth of the shortest interval): its largest ``|tau_2|`` on 40001 samples, where, and
    its states at ``nodes``."""
    from scipy.integrate import solve_ivp

    def rate(t, x):
        return ocp.state_derivative(np.atleast_1d(t), x[:, None], control(t)[:, None])[:, 0]

    motion = solve_ivp(
        rate,
        (nodes[0], nodes[-1]),
        x0,
        method="DOP853",
        rtol=1e-10,
        atol=1e-12,
        dense_output=True,
        max_step=float(np.min(np.diff(nodes))) / 8,
    )
    t = np.linspace(nodes[0], nodes[-1], 40001)
    x = motion.sol(t)
    u = np.column_stack([control(s) for s in t])
    lay = ocp.layout
    qdd = ocp.accelerations(t, x, u)
    tau = ocp.arm.torques(x[lay.position_index], x[lay.velocity_index], qdd)[1]
    k = int(np.argmax(np.abs(tau)))
    return float(abs(tau[k])), float(t[k]), motion.sol(nodes)


def direct_plans(bounds: list[float], intervals: int) -> list[str]:
    """Rows of the direct plans at each bound, each simulated with its own control:

    - flexbvp's direct method (the trapezoid on ``intervals`` uniform intervals, the interior
      point) by a continuation in the bound: from the unconstrained optimum at 0.25 N m, then
      by factors of at most 1.08 down to the bound, each solve from the last plan; its control
      linear between the nodes (the transcription's own interpolant);
    - CasADi + IPOPT (``benchmarks/direct_casadi.py``, the ``bench`` extra; Hermite-Simpson on
      ``intervals`` graded intervals, the bound at every node and midpoint) from its
      unconstrained optimum; its control the quadratic through each interval's node, midpoint
      and node (Hermite-Simpson's).

    Per plan: the cost, the largest ``|u|``, ``|tau_2|`` at its collocation points, the largest
    ``|tau_2|`` along the simulated motion (where), and how far that motion's states are from the
    plan's at the nodes."""
    import dataclasses

    from flexbvp import load_example, solve
    from flexbvp.config.schema import Limits
    from flexbvp.direct import solve_direct, uniform_mesh
    from flexbvp.planner import build

    example = load_example("paper-deflection")
    free = solve(example)
    rows = []
    for bound in bounds:
        ocp = build(dataclasses.replace(example, limits=Limits(torque=(None, bound)))).ocp
        item = ocp.items[0]
        t = uniform_mesh(ocp.t_final, intervals)
        x, u = free.y(t)[: ocp.layout.N], free.evaluate(t)["u"]
        chain = [bound]  # from 0.25 N m (where the direct start converges) down to the bound
        while chain[0] < 0.25:
            chain.insert(0, min(chain[0] * 1.08, 0.25))
        for value in chain:
            at = dataclasses.replace(item, lower=-value, upper=value, size=value)
            plan = solve_direct(ocp, t, x, u, limits=(at,))
            if not plan.success:
                break
            x, u = plan.x, plan.u
        at_points = _torque_2(ocp, t, plan.x, plan.u)
        peak, where, states = simulated_peak(
            ocp,
            t,
            lambda s, t=t, u=plan.u: np.array([np.interp(s, t, row) for row in u]),
            plan.x[:, 0],
        )
        rows.append(
            _plan_row(
                bound,
                f"flexbvp, trapezoid, {intervals} uniform",
                plan.message,
                plan.cost,
                plan.u,
                at_points,
                peak,
                where,
                np.max(np.abs(states - plan.x)),
            )
        )
        rows.append(_casadi_plan_row(example, ocp, bound, intervals))
        print(rows[-2], rows[-1], sep="\n", flush=True)
    return rows


def _torque_2(ocp, t, x, u) -> float:
    lay = ocp.layout
    qdd = ocp.accelerations(t, x, u)
    return float(
        np.max(np.abs(ocp.arm.torques(x[lay.position_index], x[lay.velocity_index], qdd)[1]))
    )


def _plan_row(bound, method, status, cost, u, at_points, peak, where, off) -> str:
    return (
        f"| {bound:g} | {method} | {status} | {cost:.6g} | {np.max(np.abs(u)):.4g} | "
        f"{at_points:.6g} | {peak:.4g} (t = {where:.4f} s) | {off:.2g} |"
    )


def _casadi_plan_row(example, ocp, bound: float, intervals: int) -> str:
    import dataclasses

    try:
        import casadi as ca
    except ImportError:
        return f"| {bound:g} | CasADi | not installed (the bench extra) |  |  |  |  |  |"
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from direct_casadi import ChainArm, DirectProblem

    from flexbvp.config.schema import Limits

    arm = ChainArm(ca, example)
    free = DirectProblem(ca, arm, example, intervals, full_model=True)
    free.solve()
    start = [free.opti.debug.value(v) for v in free.vars]
    limited = DirectProblem(
        ca, arm, dataclasses.replace(example, limits=Limits(torque=(None, bound))), intervals
    )
    for variable, value in zip(limited.vars, start, strict=True):
        limited.opti.set_initial(variable, value)
    plan = limited.solve()
    nodes = plan["t"]
    mid = np.atleast_2d(np.array(limited.opti.debug.value(limited.vars[5])))[0]
    ends = plan["u"][0]

    def control(s):  # Hermite-Simpson's control: quadratic through node, midpoint, node
        k = int(np.clip(np.searchsorted(nodes, s, side="right") - 1, 0, nodes.size - 2))
        xi = (s - nodes[k]) / (nodes[k + 1] - nodes[k])
        return np.array(
            [
                ends[k] * (1 - xi) * (1 - 2 * xi)
                + mid[k] * 4 * xi * (1 - xi)
                + ends[k + 1] * xi * (2 * xi - 1)
            ]
        )

    x0 = np.concatenate(
        [plan["theta"][:, 0], plan["theta_dot"][:, 0], plan["phi"][:, 0], plan["phi_dot"][:, 0]]
    )
    peak, where, states = simulated_peak(ocp, nodes, control, x0)
    lay = ocp.layout
    off = np.max(np.abs(states[lay.position_index][: plan["theta"].shape[0]] - plan["theta"]))
    every = np.concatenate([ends, mid])
    return _plan_row(
        bound,
        f"CasADi, Hermite-Simpson, {intervals} graded",
        plan["status"],
        plan["cost"],
        every,
        float(np.max(np.abs(plan["torque"][1]))),
        peak,
        where,
        off,
    )


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounds", default="0.5,0.3,0.25,0.2")
    parser.add_argument("--against", default=None, help="an earlier commit to compare with")
    parser.add_argument("--timeout", type=float, default=600.0, help="wall seconds per solve")
    parser.add_argument("--out", default=str(RESULTS))
    parser.add_argument(
        "--polish-scale",
        choices=("round-off", "auto"),
        default="round-off",
        help="the smoothing polish's scale: round_off_scale (the default) or the auto scale",
    )
    parser.add_argument("--direct-plans", default=None, help="bounds: the direct plans alone")
    parser.add_argument("--intervals", type=int, default=200, help="the direct plans' mesh")
    parser.add_argument("--walk-stall", default=None, help="a bound: where the walk stops")
    parser.add_argument(
        "--crossings", default=None, help="a bound: where d tau_2 / du vanishes on the plans"
    )
    args = parser.parse_args(argv)
    if args.crossings:
        return write_crossings(args, argv)
    if args.walk_stall:
        return write_walk_stall(args, argv)
    if args.direct_plans:
        return write_direct_plans(args, argv)
    bounds = [float(b) for b in args.bounds.split(",") if b.strip()]
    references = reference_costs()
    trees: list[tuple[str, Path]] = []
    with tempfile.TemporaryDirectory() as scratch:
        if args.against:
            earlier = Path(scratch) / "earlier"
            earlier.mkdir()
            archive = subprocess.run(
                ["git", "-C", str(ROOT), "archive", args.against],
                check=True,
                capture_output=True,
            ).stdout
            subprocess.run(["tar", "-x", "-C", str(earlier)], input=archive, check=True)
            trees.append((f"`{args.against}`", earlier))
        trees.append(("this tree", ROOT))
        for _, tree in trees:
            run(tree, WARM, [], args.timeout)
        rows = []
        for bound in bounds:
            for name, tree in trees:
                extra = ["auto"] if args.polish_scale == "auto" else []
                answer, seconds = run(tree, WORKER, [str(bound), *extra], args.timeout)
                rows.append(row(name, bound, answer, seconds, args.timeout, references.get(bound)))
                print(rows[-1], flush=True)
    command = "python benchmarks/bench_joint2_limits.py " + " ".join(argv or sys.argv[1:])
    text = "\n".join(
        [
            "# Problem 1 under bounds on the elbow's torque (|tau_2| <= B)",
            "",
            f"`{command.strip()}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
            f"Python {platform.python_version()}.",
            "",
            "Each row one cold `flexbvp.solve` in a fresh process (default settings). Processor "
            "time: the whole process, user + system. Cost against the direct method: "
            "the Richardson value of `tests/data/limits_reference.json` (`p1-torque2-B`). "
            "Nodes solved: summed over every solve of the search.",
            "",
            "| bound (N m) | tree | converged | processor time (s) | eps reached | cost | "
            "cost vs direct (relative) | largest abs(tau_2) - B (N m) | final nodes | "
            "nodes solved | solves per phase |",
            "|---|---|---|---|---|---|---|---|---|---|---|",
            *rows,
            "",
        ]
    )
    Path(args.out).write_text(text, encoding="utf-8")
    print(f"written to {args.out}")
    return 0


def walk_stall(bound: float) -> list[str]:
    """Lines of the report of ``--walk-stall``: where the walk in the limits stops at ``bound``,
    and on the plan it stopped at, ``a = d tau_2 / du`` and ``c = tau_2(u = 0)`` where ``a``
    changes sign, and the control law's largest ``|u|`` (where) at that plan's states and
    costates, at its own bound and at bounds tighter by its walk's last factors."""
    import dataclasses

    from flexbvp import load_example, solve
    from flexbvp.config.schema import Limits
    from flexbvp.options import SolveOptions
    from flexbvp.planner import build
    from flexbvp.search import limited
    from flexbvp.search.limit_records import reached

    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(None, bound))
    )
    free = solve(dataclasses.replace(problem, limits=Limits()))
    planning = build(problem)
    ocp = planning.ocp
    over = {item: item.excess(v) for item, v in reached(ocp.items, free).items()}
    scale = free.cost["total"] / ocp.t_final
    path = limited._LimitedPath(planning, SolveOptions(), None, time.perf_counter(), scale)
    moved = path.move(free, over)
    t, y, factor = moved.solution.t, moved.solution.y, float(moved.parameter)
    lines = [
        f"The walk at {bound:g} N m: {moved.message}.",
        "",
        "| bound (N m) | largest abs(u) of the law at the stopped plan's states (rad/s^2) | at t "
        "(s) | abs(tau_2) there (N m) |",
        "|---|---|---|---|",
    ]
    item = ocp.items[0]
    captured = {}
    for trial in (factor, *(f for f in (1.06, 1.048, 1.0) if f < factor)):
        law = path.base.at(items=(item.widened(trial),))
        solve_law = law._affine_law

        def first_call(R, g, slope, offset, lower, upper, solve_law=solve_law, trial=trial):
            # the first call is at every point (the long-double one only at the tight ones)
            captured.setdefault(trial, (slope[:, 0, 0].copy(), offset[:, 0].copy()))
            return solve_law(R, g, slope, offset, lower, upper)

        law._affine_law = first_call
        at = law._law(t, y, 1.0)
        k = int(np.argmax(np.abs(at.u[:, 0])))
        lines.append(
            f"| {bound * trial:.6g} | {abs(at.u[k, 0]):.4g} | {t[k]:.4f} | "
            f"{abs(at.values[k, 0]):.6g} |"
        )
    a, c = captured[factor]
    lines += [
        "",
        "Where `a = d tau_2 / du` changes sign on the stopped plan (its bound "
        f"{bound * factor:.6g} N m):",
        "",
    ]
    for k in np.flatnonzero(np.sign(a[1:]) != np.sign(a[:-1])):
        lines.append(
            f"- between t = {t[k]:.5f} and {t[k + 1]:.5f} s: a = {a[k]:.3g}, {a[k + 1]:.3g} "
            f"N m s^2; c = {c[k]:.6g}, {c[k + 1]:.6g} N m"
        )
    return lines


def _sign_changes(ocp, t, x, u, bound: float) -> list[str]:
    """Where ``a = d tau_2 / du`` changes sign between nodes of the plan ``(t, x, u)``: ``c =
    tau_2(u = 0)`` interpolated linearly to the zero of ``a``, against the bound, and ``tau_2``
    and ``u`` at the nodes either side."""
    lay = ocp.layout

    def torque(control):
        qdd = ocp.accelerations(t, x, control)
        return ocp.arm.torques(x[lay.position_index], x[lay.velocity_index], qdd)[1]

    c = torque(np.zeros_like(u))
    a = torque(np.ones_like(u)) - c  # tau_2 is affine in u at a given state
    tau = torque(u)
    lines = []
    for k in np.flatnonzero(np.sign(a[1:]) != np.sign(a[:-1])):
        share = a[k] / (a[k] - a[k + 1])
        where = t[k] + share * (t[k + 1] - t[k])
        at_zero = c[k] + share * (c[k + 1] - c[k])
        lines.append(
            f"| {where:.5f} | {a[k]:.3g}, {a[k + 1]:.3g} | {c[k]:.6f}, {c[k + 1]:.6f} | "
            f"{abs(at_zero) - bound:+.2e} | {tau[k]:.6f}, {tau[k + 1]:.6f} | "
            f"{u[0, k]:.4g}, {u[0, k + 1]:.4g} |"
        )
    return lines


def crossings(bound: float) -> list[str]:
    """Lines of the report of ``--crossings``: :func:`_sign_changes` on the search's two direct
    starts at ``bound`` and on ``flexbvp.solve``'s answer (at its nodes; its control the
    law's)."""
    import dataclasses

    from flexbvp import load_example, solve
    from flexbvp.config.schema import Limits
    from flexbvp.direct import solve_direct, uniform_mesh
    from flexbvp.planner import build

    example = load_example("paper-deflection")
    problem = dataclasses.replace(example, limits=Limits(torque=(None, bound)))
    free = solve(example)
    ocp = build(problem).ocp
    lay = ocp.layout
    header = [
        "| a = 0 at t (s) | a at the nodes either side (N m s^2) | c at them (N m) | "
        "abs(c) - B at the zero of a (N m) | tau_2 at them (N m) | u at them (rad/s^2) |",
        "|---|---|---|---|---|---|",
    ]
    lines = []
    t = uniform_mesh(ocp.t_final, 200)
    plan = solve_direct(ocp, t, free.y(t)[: lay.N], free.evaluate(t)["u"], limits=ocp.items)
    plans = [plan]
    if plan.success:  # the refined start, from that plan (linear interpolation)
        fine = uniform_mesh(ocp.t_final, 400)
        x, u = (np.array([np.interp(fine, plan.t, row) for row in z]) for z in (plan.x, plan.u))
        plans.append(solve_direct(ocp, fine, x, u, limits=ocp.items))
    for plan in plans:
        lines += [
            f"The direct plan on {plan.t.size - 1} uniform intervals: {plan.message}, cost "
            f"{plan.cost:.8g}, {plan.iterations} iterations.",
            "",
            *header,
            *_sign_changes(ocp, plan.t, plan.x, plan.u, bound),
            "",
        ]
    solution = solve(problem)
    nodes = solution.mesh
    lines += [
        f"flexbvp.solve: {solution.message} (eps reached "
        f"{(solution.smoothing or {}).get('reached')}), cost {solution.cost['total']:.10g}, "
        f"{nodes.size} nodes.",
        "",
        *header,
        *_sign_changes(
            ocp, nodes, solution.y(nodes)[: lay.N], solution.evaluate(nodes)["u"], bound
        ),
        "",
    ]
    return lines


def _write_report(args, argv, lines: list[str]) -> int:
    """``lines`` under the command and the date, to ``args.out`` and to the terminal."""
    command = "python benchmarks/bench_joint2_limits.py " + " ".join(argv or sys.argv[1:])
    stamp = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    text = "\n".join(
        [f"`{command.strip()}`, {stamp}; Python {platform.python_version()}.", "", *lines, ""]
    )
    Path(args.out).write_text(text, encoding="utf-8")
    print(text)
    return 0


def write_crossings(args, argv) -> int:
    return _write_report(args, argv, crossings(float(args.crossings)))


def write_walk_stall(args, argv) -> int:
    return _write_report(args, argv, walk_stall(float(args.walk_stall)))


def write_direct_plans(args, argv) -> int:
    bounds = [float(b) for b in args.direct_plans.split(",") if b.strip()]
    rows = direct_plans(bounds, args.intervals)
    command = "python benchmarks/bench_joint2_limits.py " + " ".join(argv or sys.argv[1:])
    text = "\n".join(
        [
            f"`{command.strip()}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; "
            f"Python {platform.python_version()}.",
            "",
            "| bound (N m) | method | status | cost | largest abs(u) (rad/s^2) | "
            "largest abs(tau_2) at its collocation points (N m) | largest abs(tau_2) along "
            "the motion its control drives (N m) | that motion's states off the plan's at the "
            "nodes |",
            "|---|---|---|---|---|---|---|---|",
            *rows,
            "",
        ]
    )
    Path(args.out).write_text(text, encoding="utf-8")
    print(f"written to {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
