"""Where a bound on problem 1's joint-2 torque stops being feasible, by three methods.

    python benchmarks/bench_joint2_edge.py [--bounds 0.25,0.2,...] [--elastic-bound 0.05]
                                           [--intervals 200] [--peak-intervals 200]
                                           [--only-peaks] [--out FILE]

Problem 1 (``paper-deflection``) with ``|tau_2| <= T`` (joint 2 drives the flexible link; the
unconstrained optimum peaks at 0.926 N m there):

1. the torque-free motions (``tau_j = 0`` along the task, ``u`` solving the affine
   ``tau_j(x, u) = 0``, integrated by DOP853 until ``|u|`` passes 1e6 rad/s^2 or tf): how far
   each gets (tests/test_joint2_torque_limits.py);
2. CasADi + IPOPT (the ``bench`` extra, benchmarks/direct_casadi.py; Hermite-Simpson on a
   graded mesh of ``--intervals``) at each bound, from the unconstrained optimum: IPOPT's
   status, the cost and the peak;
3. flexbvp's own direct method (trapezoid on a uniform mesh of half as many intervals, the
   plain interior point) at each bound from its unconstrained optimum: with the l1 merit's line
   search (``solve_direct``, the default) and with the filter line search
   (``interior_point(..., line_search="filter")`` on the same NLP), and CasADi + IPOPT on that
   same trapezoidal NLP (written out as in 5) from the same start: the reference for both;
4. the interior point's elastic mode at ``--elastic-bound``, at the search's penalty
   (``flexbvp.search.least_violation.ELASTIC_PENALTY``) and at a tenth of a thousandth of it:
   whether it converges, and the peak of its plan (the l1-least-violating plan's);
5. the least peak at ``--elastic-bound`` (``min p s.t. |tau_2| <= B + p B``, plus ``delta J /
   J_0``) on one uniform mesh of ``--peak-intervals``, from several starts (the unconstrained
   trapezoidal optimum, the coasting motion, the direct optimum at 0.25 N m): flexbvp's
   least-peak direct method (``flexbvp.direct.least_peak.solve_least_peak``, the search's
   iteration limits, with the interior point's l1 merit line search and with its filter line
   search) against CasADi + IPOPT on the same NLP, written out here: flexbvp's
   trapezoidal transcription of the reduced dynamics (the same states, the same rule, the same
   nodes, the torque at the nodes), the model CasADi's own (``benchmarks/direct_casadi.py``'s
   ``ChainArm``, checked there against flexbvp's), at ``delta = 1e-2`` (flexbvp's first cost
   share) and ``1e-6`` (its last).

Processor times are of this process (``time.process_time``), on whatever the machine runs.
Written to ``benchmarks/results/joint2_edge.md`` by default (``--out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import itertools
import platform
import sys
import time
from pathlib import Path

import numpy as np
from scipy.integrate import solve_ivp

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from unactuated_motion import zero_torque_control  # noqa: E402

from flexbvp import load_example  # noqa: E402
from flexbvp.config.schema import Limits  # noqa: E402
from flexbvp.direct import (  # noqa: E402
    solve_direct,
    start_point,
    trapezoid_weights,
    uniform_mesh,
)
from flexbvp.direct.inequalities import TranscribedLimits  # noqa: E402
from flexbvp.direct.interior_point import interior_point  # noqa: E402
from flexbvp.direct.least_peak import solve_least_peak  # noqa: E402
from flexbvp.direct.transcription import Transcription  # noqa: E402
from flexbvp.planner import build  # noqa: E402
from flexbvp.search.least_violation import (  # noqa: E402
    ELASTIC_PENALTY,
    PEAK_ITERATIONS,
    PEAK_WARM_ITERATIONS,
)

RESULTS = ROOT / "benchmarks" / "results" / "joint2_edge.md"
RUNAWAY = 1e6  # rad/s^2


def torque_free(planning, joint: int) -> dict:
    """How far the motion with ``tau_joint = 0`` along the task gets (module docstring, 1)."""
    ocp = planning.ocp

    def control(t, x):
        return zero_torque_control(planning, joint, t, x)

    def rhs(t, x):
        u = np.array([[control(t, x)]])
        return ocp.state_derivative(np.atleast_1d(t), x.reshape(-1, 1), u)[:, 0]

    def runaway(t, x):
        return RUNAWAY - abs(control(t, x))

    runaway.terminal = True
    started = time.process_time()
    motion = solve_ivp(
        rhs, (0.0, ocp.t_final), ocp.x0, method="DOP853", rtol=1e-9, atol=1e-12, events=runaway
    )
    return {
        "end": float(motion.t[-1]),
        "ran_away": motion.status == 1,
        "cpu": time.process_time() - started,
    }


def casadi_solves(bounds, intervals: int) -> list[dict]:
    """Module docstring, 2."""
    import casadi as ca
    from direct_casadi import ChainArm, DirectProblem

    problem = load_example("paper-deflection")
    arm = ChainArm(ca, problem)
    free = DirectProblem(ca, arm, problem, intervals, full_model=True)
    free.solve()
    start = [free.opti.debug.value(v) for v in free.vars]
    rows = []
    for bound in bounds:
        limited = dataclasses.replace(problem, limits=Limits(torque=(None, bound)))
        direct = DirectProblem(ca, arm, limited, intervals)
        for variable, value in zip(direct.vars, start, strict=True):
            direct.opti.set_initial(variable, value)
        started = time.process_time()
        result = direct.solve()
        rows.append(
            {
                "bound": bound,
                "status": result["status"],
                "iterations": result["iterations"],
                "cost": result["cost"],
                "peak": float(np.max(np.abs(result["torque"][1]))),
                "cpu": time.process_time() - started,
            }
        )
    return rows


def limited_problem(bound: float):
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(None, bound))
    )
    return build(problem)


def flexbvp_solves(bounds, intervals: int) -> list[dict]:
    """Module docstring, 3."""
    rows = []
    for bound in bounds:
        planning = limited_problem(bound)
        ocp = planning.ocp
        t = uniform_mesh(ocp.t_final, intervals)
        free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
        started = time.process_time()
        plan = solve_direct(ocp, t, free.x, free.u, limits=ocp.items)
        rows.append(_row(plan, started, bound=bound))
    return rows


def filter_solves(bounds, intervals: int) -> list[dict]:
    """Module docstring, 3, by the interior point's filter line search
    (``line_search="filter"``): the NLP ``solve_direct`` builds, with the same options."""
    rows = []
    for bound in bounds:
        planning = limited_problem(bound)
        ocp = planning.ocp
        t = uniform_mesh(ocp.t_final, intervals)
        free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
        nlp = Transcription(ocp, t)
        limits = TranscribedLimits(nlp, ocp.items)
        started = time.process_time()
        outcome = interior_point(
            nlp.hessian,
            nlp.constraints,
            nlp.constraint_values,
            limits.jacobian,
            limits.values,
            nlp.pack(free.x, free.u),
            weights=limits.node_weights(),
            curvature=nlp.curvature,
            inequality_curvature=limits.curvature,
            scale=nlp.variable_scale,
            max_iterations=500,
            kkt_order=nlp.kkt_order(),
            line_search="filter",
        )
        (torque,) = limits.limit_values(outcome.z).values()
        rows.append(
            {
                "bound": bound,
                "status": outcome.message,
                "iterations": outcome.iterations,
                "cost": nlp.cost_split(outcome.z)["total"],
                "peak": float(np.max(np.abs(torque))),
                "cpu": time.process_time() - started,
            }
        )
    return rows


def _row(plan, started: float, **labels) -> dict:
    """One table row of a direct solve begun at processor time ``started``."""
    (torque,) = plan.limits.limit_values(plan.transcription.pack(plan.x, plan.u)).values()
    return {
        **labels,
        "status": plan.message,
        "iterations": plan.iterations,
        "cost": plan.cost,
        "peak": float(np.max(np.abs(torque))),
        "cpu": time.process_time() - started,
    }


def elastic_solves(bound: float, intervals: int) -> list[dict]:
    """Module docstring, 4."""
    planning = limited_problem(bound)
    ocp = planning.ocp
    t = uniform_mesh(ocp.t_final, intervals)
    free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
    rows = []
    for penalty in (ELASTIC_PENALTY, 1e-3 * ELASTIC_PENALTY):
        started = time.process_time()
        plan = solve_direct(
            ocp, t, free.x, free.u, limits=ocp.items, elastic=penalty, max_iterations=1000
        )
        rows.append(_row(plan, started, bound=bound, penalty=penalty))
    return rows


#: The bound the least-peak starts are solved at (module docstring, 5): feasible, binding.
PEAK_START_BOUND = 0.25
#: CasADi's second-term weights (module docstring, 5).
CASADI_SHARES = (1e-2, 1e-6)


def peak_starts(bound: float, intervals: int):
    """The planning at ``bound``, its mesh, the unconstrained optimum's cost ``J_0`` and the
    least-peak starts of the module docstring (5), ``{name: (x, u)}``."""
    planning = limited_problem(bound)
    ocp = planning.ocp
    t = uniform_mesh(ocp.t_final, intervals)
    coasting = start_point(planning, t, "coasting")
    free = solve_direct(ocp, t, *coasting)
    within = limited_problem(PEAK_START_BOUND).ocp
    feasible = solve_direct(within, t, free.x, free.u, limits=within.items)
    assert free.success and feasible.success, (free.message, feasible.message)
    starts = {
        "unconstrained optimum": (free.x, free.u),
        "coasting": coasting,
        f"direct optimum at {PEAK_START_BOUND:g} N m": (feasible.x, feasible.u),
    }
    return planning, t, free.cost, starts


def flexbvp_least_peaks(planning, t, cost_unit: float, starts: dict) -> list[dict]:
    """Module docstring, 5: flexbvp's least-peak method from each start, with each of the
    interior point's line searches."""
    ocp = planning.ocp
    (item,) = ocp.items
    rows = []
    for (name, (x, u)), line_search in itertools.product(starts.items(), ("merit", "filter")):
        started = time.process_time()
        plan = solve_least_peak(
            ocp,
            t,
            x,
            u,
            ocp.items,
            max_iterations=PEAK_ITERATIONS,
            warm_iterations=PEAK_WARM_ITERATIONS,
            cost_unit=cost_unit,
            line_search=line_search,
        )
        (torque,) = plan.limit_values().values()
        rows.append(
            {
                "start": name,
                "method": f"flexbvp, {line_search}",
                "share": plan.cost_share,
                "status": plan.message,
                "iterations": plan.iterations,
                "least": float(np.max(np.abs(torque))),
                "cost": plan.cost,
                "cpu": time.process_time() - started,
            }
        )
    return rows


def _casadi_trapezoid(planning, t):
    """flexbvp's trapezoidal NLP written for CasADi (module docstring, 5): ``(ca, opti, X, U,
    torque of the limited joint on the nodes, the cost)``, the dynamics and the start state
    imposed, no limit yet."""
    import casadi as ca
    from direct_casadi import ChainArm

    ocp = planning.ocp
    (item,) = ocp.items
    arm = ChainArm(ca, planning.problem)
    n, r, N, nu, m = arm.n, arm.r, ocp.layout.N, ocp.layout.controls, t.size
    # flexbvp's state order: x = [theta, theta', Phi, Phi']
    time_, x, u = ca.SX.sym("t"), ca.SX.sym("x", N), ca.SX.sym("u", nu)
    q = ca.vertcat(x[:n], x[2 * n : 2 * n + r])
    qd = ca.vertcat(x[n : 2 * n], x[2 * n + r :])
    theta_ddot, phi_ddot = arm.accelerations(time_, q, qd, u)
    f = ca.Function("f", [time_, x, u], [ca.vertcat(qd[:n], theta_ddot, qd[n:], phi_ddot)])
    torque = ca.Function("tau", [time_, x, u], [arm.torques(time_, q, qd, u)[item.index]])
    running = ca.Function(
        "L", [x, u], [ca.bilin(ca.DM(ocp.Q), x, x) + ca.bilin(ca.DM(ocp.R), u, u)]
    )
    half_steps = ca.repmat(ca.DM(np.diff(t)).T / 2, N, 1)
    times = ca.DM(t).T
    opti = ca.Opti()
    X, U = opti.variable(N, m), opti.variable(nu, m)
    F = f.map(m)(times, X, U)
    opti.subject_to(X[:, 1:] == X[:, :-1] + half_steps * (F[:, :-1] + F[:, 1:]))
    opti.subject_to(X[:, 0] == ca.DM(ocp.x0))
    cost = ca.dot(ca.DM(trapezoid_weights(t)), running.map(m)(X, U).T)
    return (
        ca,
        opti,
        X,
        U,
        torque.map(m)(times, X, U),
        cost,
        lambda X_, U_: torque.map(m)(times, X_, U_),
    )


def _ipopt(ca, opti, solved):
    """Solve ``opti`` by IPOPT (tolerance 1e-10): the solution (the last iterate where IPOPT
    does not succeed), its status, iterations and processor time."""
    options = {"print_level": 0, "sb": "yes", "tol": 1e-10, "max_iter": 3000}
    opti.solver("ipopt", {"print_time": False, "expand": True}, options)
    started = time.process_time()
    try:
        solution = opti.solve()
    except RuntimeError:  # IPOPT did not succeed: its last iterate
        solution = opti.debug
    cpu = time.process_time() - started
    stats = opti.stats()
    return solution, str(stats.get("return_status", "")), int(stats.get("iter_count", -1)), cpu


def casadi_trapezoid_solves(bounds, intervals: int) -> list[dict]:
    """IPOPT on flexbvp's own trapezoidal NLP (uniform ``intervals``) at each bound, from
    flexbvp's unconstrained trapezoidal optimum: the reference for item 3's costs."""
    rows = []
    for bound in bounds:
        planning = limited_problem(bound)
        ocp = planning.ocp
        (item,) = ocp.items
        t = uniform_mesh(ocp.t_final, intervals)
        free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
        ca, opti, X, U, tau, cost, torque_of = _casadi_trapezoid(planning, t)
        opti.subject_to(opti.bounded(item.lower, tau, item.upper))
        opti.minimize(cost)
        opti.set_initial(X, free.x)
        opti.set_initial(U, free.u)
        solution, status, iterations, cpu = _ipopt(ca, opti, None)
        U_plan = np.atleast_2d(solution.value(U))
        plan_torque = np.array(torque_of(solution.value(X), U_plan)).ravel()
        rows.append(
            {
                "bound": bound,
                "status": status,
                "iterations": iterations,
                "cost": float(solution.value(cost)),
                "peak": float(np.max(np.abs(plan_torque))),
                "cpu": cpu,
            }
        )
    return rows


def casadi_least_peaks(planning, t, cost_unit: float, starts: dict) -> list[dict]:
    """Module docstring, 5: CasADi + IPOPT on flexbvp's least-peak NLP from each start, at
    each of ``CASADI_SHARES``."""
    ocp = planning.ocp
    (item,) = ocp.items
    rows = []
    for share in CASADI_SHARES:
        for name, (x_start, u_start) in starts.items():
            ca, opti, X, U, tau, cost, torque_of = _casadi_trapezoid(planning, t)
            peak = opti.variable()
            opti.subject_to(tau <= item.upper + peak * item.size)
            opti.subject_to(tau >= item.lower - peak * item.size)
            opti.subject_to(peak >= 0)
            opti.minimize(peak + share / cost_unit * cost)
            opti.set_initial(X, x_start)
            opti.set_initial(U, u_start)
            at_start = np.array(torque_of(x_start, u_start)).ravel()
            excess = max(float(np.max(np.abs(at_start))) - item.upper, 0.0) / item.size
            opti.set_initial(peak, excess)
            solution, status, iterations, cpu = _ipopt(ca, opti, None)
            U_plan = np.atleast_2d(solution.value(U))
            plan_torque = np.array(torque_of(solution.value(X), U_plan)).ravel()
            rows.append(
                {
                    "start": name,
                    "method": "CasADi",
                    "share": share,
                    "status": status,
                    "iterations": iterations,
                    "least": float(np.max(np.abs(plan_torque))),
                    "cost": float(solution.value(cost)),
                    "cpu": cpu,
                }
            )
    return rows


def report(
    args,
    free_motions,
    casadi_rows,
    flexbvp_rows,
    elastic_rows,
    peak_rows,
    trapezoid_rows,
    filter_rows,
) -> str:
    lines = [
        "# Problem 1 under a bound on the joint-2 torque: where plans stop existing",
        "",
        f"`python benchmarks/bench_joint2_edge.py --bounds {args.bounds} --elastic-bound "
        f"{args.elastic_bound:g} --intervals {args.intervals} --peak-intervals "
        f"{args.peak_intervals}`, "
        f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; Python "
        f"{platform.python_version()}. The unconstrained optimum's joint-2 peak: 0.926 N m.",
        "",
        "## The torque-free motions (u solving tau_j = 0, DOP853, until |u| > 1e6 rad/s^2)",
        "",
        "| joint held torque-free | reaches t (s) | ran away | processor time (s) |",
        "|---|---|---|---|",
    ]
    for joint, row in free_motions.items():
        lines.append(f"| {joint + 1} | {row['end']:.4f} | {row['ran_away']} | {row['cpu']:.1f} |")
    for title, rows in (
        (f"CasADi + IPOPT, Hermite-Simpson, {args.intervals} graded intervals", casadi_rows),
        (
            f"flexbvp's direct method, trapezoid, {args.intervals // 2} uniform intervals "
            "(the l1 merit's line search, the default)",
            flexbvp_rows,
        ),
        (
            'flexbvp\'s direct method, the same NLP, the filter line search (line_search="filter")',
            filter_rows,
        ),
        (
            f"CasADi + IPOPT on flexbvp's trapezoidal NLP ({args.intervals // 2} uniform "
            "intervals), from the same start",
            trapezoid_rows,
        ),
    ):
        lines += [
            "",
            f"## {title}",
            "",
            "| bound (N m) | status | iterations | cost | peak abs(tau_2) (N m) | "
            "processor time (s) |",
            "|---|---|---|---|---|---|",
        ]
        for row in rows:
            lines.append(
                f"| {row['bound']:g} | {row['status']} | {row['iterations']} | "
                f"{row['cost']:.6g} | {row['peak']:.6g} | {row['cpu']:.1f} |"
            )
    lines += [
        "",
        f"## The elastic mode at {elastic_rows[0]['bound']:g} N m, "
        f"{args.intervals} uniform intervals, from the unconstrained optimum",
        "",
        "| penalty (relative to the start's cost) | status | iterations | cost | "
        "peak abs(tau_2) (N m) | processor time (s) |",
        "|---|---|---|---|---|---|",
    ]
    for row in elastic_rows:
        lines.append(
            f"| {row['penalty']:g} | {row['status']} | {row['iterations']} | "
            f"{row['cost']:.6g} | {row['peak']:.6g} | {row['cpu']:.1f} |"
        )
    return "\n".join(lines) + "\n" + peak_report(args, peak_rows)


def peak_report(args, peak_rows) -> str:
    """The table of the module docstring's item 5."""
    lines = [
        "",
        f"## The least peak at {args.elastic_bound:g} N m, one trapezoidal NLP on "
        f"{args.peak_intervals} uniform intervals, from several starts",
        "",
        "flexbvp: the least-peak method with the search's iteration limits, its cost shares "
        "1e-2, 1e-4, 1e-6 in turn (the share reached is the last that converged), with the "
        "interior point's l1 merit line search (the default) and its filter line search; "
        "CasADi + IPOPT: the same NLP at one share each.",
        "",
        "| start | method | cost share (reached) | status | iterations | least peak abs(tau_2) "
        "(N m) | cost | processor time (s) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for row in peak_rows:
        lines.append(
            f"| {row['start']} | {row['method']} | {row['share']} | {row['status']} | "
            f"{row['iterations']} | {row['least']:.6g} | {row['cost']:.6g} | {row['cpu']:.1f} |"
        )
    return "\n".join(lines) + "\n"


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--bounds", default="0.25,0.2,0.19,0.18,0.15,0.1,0.05")
    parser.add_argument("--elastic-bound", type=float, default=0.05)
    parser.add_argument("--intervals", type=int, default=200)
    parser.add_argument("--peak-intervals", type=int, default=200)
    parser.add_argument(
        "--only-peaks", action="store_true", help="only the least peaks (module docstring, 5)"
    )
    parser.add_argument("--out", type=Path, default=RESULTS)
    args = parser.parse_args(argv)
    bounds = [float(b) for b in args.bounds.split(",")]
    planning = limited_problem(bounds[0])
    peak_setup = peak_starts(args.elastic_bound, args.peak_intervals)
    peak_rows = flexbvp_least_peaks(*peak_setup) + casadi_least_peaks(*peak_setup)
    if args.only_peaks:
        text = (
            "# Problem 1 under a bound on the joint-2 torque: the least peak\n\n"
            f"`python benchmarks/bench_joint2_edge.py --only-peaks --elastic-bound "
            f"{args.elastic_bound:g} --peak-intervals {args.peak_intervals}`, "
            f"{time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; Python "
            f"{platform.python_version()}.\n" + peak_report(args, peak_rows)
        )
    else:
        free_motions = {joint: torque_free(planning, joint) for joint in (0, 1)}
        casadi_rows = casadi_solves(bounds, args.intervals)
        flexbvp_rows = flexbvp_solves(bounds, args.intervals // 2)
        filter_rows = filter_solves(bounds, args.intervals // 2)
        trapezoid_rows = casadi_trapezoid_solves(bounds, args.intervals // 2)
        elastic_rows = elastic_solves(args.elastic_bound, args.intervals)
        text = report(
            args,
            free_motions,
            casadi_rows,
            flexbvp_rows,
            elastic_rows,
            peak_rows,
            trapezoid_rows,
            filter_rows,
        )
    args.out.write_text(text, encoding="utf-8")
    print(text)


if __name__ == "__main__":
    main()
