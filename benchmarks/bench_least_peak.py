"""The least-peak plan against independent methods: the smallest excess a motion needs.

    python benchmarks/bench_least_peak.py [--out FILE] [--skip-torque]

Three problems, each solved by flexbvp's least-peak direct method
(``flexbvp.direct.least_peak.solve_least_peak``, trapezoid, uniform meshes, from the
unconstrained direct optimum) and by an independent method:

1. the double integrator rest to rest (D = 1 m in T = 1 s) under ``|u| <= 3``: the linear
   program ``min B s.t. |u_k| <= B`` on the same trapezoidal transcription (SciPy's HiGHS) and
   the continuous closed form ``4 D / T^2 = 4`` (bang-bang);
2. problem 1 under ``|theta_dot_i| <= 0.01`` rad/s (no motion follows the path): CasADi + IPOPT
   on the same least-peak problem (``benchmarks/direct_casadi.py``, ``least_peak``;
   Hermite-Simpson, graded meshes) and the closed-form lower bound ``(2 - 0.04) / 6`` rad/s;
3. problem 1 under ``|tau_2| <= 0.05`` N m, below the elbow torque's feasible edge: CasADi +
   IPOPT at several weights of its second term.

The second term's weight is given relative to the unconstrained optimum's cost ``J_0`` for both
(CasADi's objective is ``sum b + delta_c J / 1e-3``: ``delta = delta_c J_0 / 1e-3``). Processor
times (``time.process_time``) of each solve alone, on whatever machine runs it.

Written to ``benchmarks/results/least_peak.md`` by default (``--out``).
"""

from __future__ import annotations

import argparse
import dataclasses
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

from test_direct_inequalities import DoubleIntegrator, _box  # noqa: E402
from test_elastic_mode import _least_bound  # noqa: E402

from flexbvp import load_example  # noqa: E402
from flexbvp.config.schema import Limits  # noqa: E402
from flexbvp.direct import solve_direct, start_point, uniform_mesh  # noqa: E402
from flexbvp.direct.least_peak import solve_least_peak  # noqa: E402
from flexbvp.planner import build  # noqa: E402

RESULTS = ROOT / "benchmarks" / "results" / "least_peak.md"
#: CasADi's second-term weights (its objective's scale, J / 1e-3)
CASADI_DELTAS = (5.4e-3, 5.4e-4, 5.4e-5, 1e-7)


def double_integrator_rows() -> list[dict]:
    rows = []
    for intervals in (20, 40, 80):
        t = uniform_mesh(1.0, intervals)
        item = _box("acceleration", -3.0, 3.0)
        problem = DoubleIntegrator()
        free = solve_direct(problem, t, np.zeros((2, t.size)), np.zeros((1, t.size)))
        started = time.process_time()
        plan = solve_least_peak(problem, t, free.x, free.u, (item,))
        cpu = time.process_time() - started
        rows.append(
            {
                "case": f"double integrator, {intervals} intervals",
                "flexbvp": 3.0 * (1 + plan.peaks[item]),
                "share": plan.cost_share,
                "iterations": plan.iterations,
                "cpu": cpu,
                "reference": f"LP {_least_bound(t):.10g}; closed form 4",
            }
        )
    return rows


def _flexbvp_p1(limits: Limits, item_index: int, meshes, max_iterations: int) -> list[dict]:
    problem = dataclasses.replace(load_example("paper-deflection"), limits=limits)
    planning = build(problem)
    ocp = planning.ocp
    rows = []
    for intervals in meshes:
        t = uniform_mesh(ocp.t_final, intervals)
        free = solve_direct(ocp, t, *start_point(planning, t, "coasting"))
        started = time.process_time()
        plan = solve_least_peak(ocp, t, free.x, free.u, ocp.items, max_iterations=max_iterations)
        cpu = time.process_time() - started
        item = ocp.items[item_index]
        rows.append(
            {
                "intervals": intervals,
                "least": item.upper + plan.peaks.get(item, 0.0) * item.size,
                "share": plan.cost_share,
                "message": plan.message,
                "iterations": plan.iterations,
                "cpu": cpu,
                "J0": free.cost,
            }
        )
    return rows


def _casadi_p1(limits: Limits, row: int, meshes, deltas) -> list[dict]:
    import casadi as ca
    from direct_casadi import ChainArm, DirectProblem

    problem = load_example("paper-deflection")
    arm = ChainArm(ca, problem)
    limited = dataclasses.replace(problem, limits=limits)
    rows = []
    for intervals in meshes:
        free = DirectProblem(ca, arm, problem, intervals, full_model=True)
        free.solve()
        start = [free.opti.debug.value(v) for v in free.vars]
        for delta in deltas:
            direct = DirectProblem(ca, arm, limited, intervals, least_peak=delta)
            for variable, value in zip(direct.vars, start, strict=True):
                direct.opti.set_initial(variable, value)
            started = time.process_time()
            result = direct.solve()
            cpu = time.process_time() - started
            peaks = result["peaks"]
            rows.append(
                {
                    "intervals": intervals,
                    "delta_c": delta,
                    "peak": float(peaks[row]),
                    "status": result["status"],
                    "iterations": result["iterations"],
                    "cost": result["cost"],
                    "cpu": cpu,
                }
            )
    return rows


def report(di_rows, rate_rows, rate_casadi, torque_rows, torque_casadi, command: str) -> str:
    lines = [
        "# The least-peak plan against independent methods",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}; Python "
        f"{platform.python_version()}.",
        "",
        "## The double integrator rest to rest under |u| <= 3",
        "",
        "| case | flexbvp least bound | cost share reached | iterations | processor time (s) "
        "| reference |",
        "|---|---|---|---|---|---|",
    ]
    for r in di_rows:
        lines.append(
            f"| {r['case']} | {r['flexbvp']:.10g} | {r['share']} | {r['iterations']} | "
            f"{r['cpu']:.2f} | {r['reference']} |"
        )

    def flexbvp_table(rows, unit):
        out = [
            f"| flexbvp, uniform intervals | least bound ({unit}) | cost share reached | "
            "iterations | processor time (s) | outcome |",
            "|---|---|---|---|---|---|",
        ]
        for r in rows:
            out.append(
                f"| {r['intervals']} | {r['least']:.8g} | {r['share']} | {r['iterations']} | "
                f"{r['cpu']:.1f} | {r['message']} |"
            )
        return out

    def casadi_table(rows, bound, size, unit, J0):
        out = [
            f"| CasADi, graded intervals | delta_c (delta = delta_c J_0 / 1e-3) | least bound "
            f"({unit}) | status | iterations | cost | processor time (s) |",
            "|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            out.append(
                f"| {r['intervals']} | {r['delta_c']:g} ({r['delta_c'] * J0 / 1e-3:.2g}) | "
                f"{bound + r['peak'] * size:.8g} | {r['status']} | {r['iterations']} | "
                f"{r['cost']:.6g} | {r['cpu']:.1f} |"
            )
        return out

    J0 = rate_rows[0]["J0"]
    lines += [
        "",
        "## Problem 1 under |theta_dot_i| <= 0.01 rad/s (joint 1's least bound; joint 2 kept)",
        "",
        "Closed-form lower bound: (2 - 0.04) / 6 = 0.326667 rad/s.",
        "",
        *flexbvp_table(rate_rows, "rad/s"),
        "",
        *casadi_table(rate_casadi, 0.01, 0.01, "rad/s", J0),
    ]
    if torque_rows is not None:
        lines += [
            "",
            "## Problem 1 under |tau_2| <= 0.05 N m (below the elbow torque's edge)",
            "",
            *flexbvp_table(torque_rows, "N m"),
            "",
            *casadi_table(torque_casadi, 0.05, 0.05, "N m", J0),
        ]
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=RESULTS)
    parser.add_argument("--skip-torque", action="store_true", help="leave out problem 3")
    args = parser.parse_args(argv)
    command = "python benchmarks/bench_least_peak.py" + (
        " --skip-torque" if args.skip_torque else ""
    )
    di_rows = double_integrator_rows()
    print("double integrator done", flush=True)
    rates = Limits(joint_velocity=(0.01, 0.01))
    rate_rows = _flexbvp_p1(rates, 0, (100, 200, 400), 500)
    rate_casadi = _casadi_p1(rates, 0, (100, 200), (1e-7,))
    print("joint rates done", flush=True)
    torque_rows = torque_casadi = None
    if not args.skip_torque:
        torque = Limits(torque=(None, 0.05))
        torque_rows = _flexbvp_p1(torque, 0, (100, 200), 1500)
        torque_casadi = _casadi_p1(torque, 0, (100, 200), CASADI_DELTAS)
    text = report(di_rows, rate_rows, rate_casadi, torque_rows, torque_casadi, command)
    args.out.write_text(text, encoding="utf-8")
    print(text)
    return 0


if __name__ == "__main__":
    sys.exit(main())
