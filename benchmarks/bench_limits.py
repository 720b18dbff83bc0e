"""Reference optima under limits, by the independent direct method of ``direct_casadi.py``.

    python benchmarks/bench_limits.py [--cases p1-torque-0.8,p1-torque-0.6,...]
                                      [--intervals 400,800,1600] [--merge] [--no-flexbvp]
                                      [--compare] [--output FILE.md] [--reference FILE.json]

(defaults: every case, each on its own meshes (400,800,1600 intervals for problem 1),
``benchmarks/results/limits_direct.md`` and ``tests/data/limits_reference.json``). Needs the
optional extra ``bench`` (CasADi).

Each case is a problem with ``limits`` (``flexbvp.config.schema.Limits``) solved by
``direct_casadi.DirectProblem``: Hermite-Simpson on the graded mesh, the limits imposed at every
node and midpoint (torque from the CasADi model's full dynamics, tip deflection from the modes'
tip values), IPOPT. The coarsest mesh starts from the positions of the ``u = 0`` motion (or,
where a case says so, from another case's finest plan or from flexbvp's plan: the start picks
which of the transcription's local optima IPOPT reaches), each finer one from the previous
solution. Per case:

- the cost on each mesh and its Richardson extrapolation over the two finest (Hermite-Simpson's
  order 4 for the cost, ``J + (J - J_coarse) / 15`` at a mesh ratio of 2). The error estimate
  written with it is the larger of that correction and the last refinement's change
  ``|J_finest - J_coarse|``: junctions that fall between nodes spoil the clean order 4 (on
  problem 1 with the tighter torque bound the three meshes' costs do not change monotonically),
  and then the correction alone would claim too much. With three meshes the observed order
  ``log2((J_1 - J_2) / (J_2 - J_3))`` is written where the changes have one sign;
- per limit, on the finest mesh: the largest value reached on either side, the largest
  violation, and the active arcs. A collocation point is on an arc when its margin to the bound
  is below ``ACTIVE_MARGIN`` of the bound's size (IPOPT ends with active constraints within
  about 1e-8 of it, the points next to an arc are a mesh step away and farther by orders of
  magnitude); a junction lies between the last point on the arc and the first off it, so it is
  known to that spacing (written as ``bracket``), and its estimate extrapolates the margin of
  the two points off the arc linearly to zero (inside the bracket).

The torque cases are the paper's problem 1 with a bound on the joint of larger peak torque at
0.8 and 0.6 of that peak, where the peak is that of flexbvp's unconstrained optimum
(``flexbvp.solve``, its ``metrics["max_abs_torque"]``): the bound is a number of the case, fixed
by that solve, and written into the reference file with it.

If the importable flexbvp solves problems with limits (its solution then carries
``smoothing``), each case is also solved by ``flexbvp.solve`` with default settings
(``--compare`` does only that, against the cases of the reference file) and compared: relative
cost difference to the extrapolated direct cost, junction times against the finest direct
mesh's, and the largest value against the bound. flexbvp's limited quantities are evaluated
here from its trajectory (its mesh and a dense grid), not read from its own report.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import platform
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE))

from direct_casadi import (  # noqa: E402  (the benchmarks folder is not a package)
    ChainArm,
    DirectProblem,
    _require_casadi,
    command_line,
    write_report,
)

RESULTS = HERE / "results" / "limits_direct.md"
# flexbvp's answers with the limits, kept across runs so that the report shows every case
COMPARISONS = HERE / "results" / "limits_flexbvp.json"
REFERENCE = HERE.parent / "tests" / "data" / "limits_reference.json"
RICHARDSON_ORDER = 4  # Hermite-Simpson's order for the cost
ACTIVE_MARGIN = 1e-6  # of the bound's size: a collocation point this close is on the arc
SCHEMA_VERSION = 1
# p1's R = 1e-6 boundary layer at t = 0 needs the graded mesh's fine end (benchmarks/README.md)
DEFAULT_INTERVALS = [400, 800, 1600]
#: a case's ``start_from`` that starts its coarsest mesh from flexbvp's plan of the problem
FLEXBVP_START = "flexbvp"


# ----------------------------------------------------------------------------- the cases


def _unconstrained_p1() -> dict:
    """Problem 1 solved by flexbvp without limits: its cost and peak torque per joint."""
    from flexbvp import load_example, solve

    problem = load_example("paper-deflection")
    solution = solve(problem)
    if not solution.success:
        raise SystemExit(f"flexbvp did not solve problem 1 without limits: {solution.message}")
    peaks = [float(v) for v in solution.metrics["max_abs_torque"]]
    return {
        "problem": problem,
        "cost": float(solution.cost["total"]),
        "peak_torque": peaks,
        "how": "flexbvp.solve(load_example('paper-deflection')), metrics['max_abs_torque']",
    }


def _torque_case(fraction: float):
    def build(context: dict) -> dict:
        from flexbvp.config.schema import Limits

        if "p1" not in context:
            context["p1"] = _unconstrained_p1()
        base = context["p1"]
        joint = int(np.argmax(base["peak_torque"]))
        bound = fraction * base["peak_torque"][joint]
        torque = [None] * len(base["peak_torque"])
        torque[joint] = bound
        limits = Limits(torque=tuple(torque))
        return {
            "example": "paper-deflection",
            "problem": dataclasses.replace(base["problem"], limits=limits),
            "limits": limits,
            "description": f"abs(tau_{joint + 1}) <= {fraction:g} x unconstrained peak "
            f"= {bound:.6g} N m",
            "bound_from": {
                "fraction": fraction,
                "joint": joint + 1,
                "unconstrained_peak_torque": base["peak_torque"],
                "unconstrained_cost": base["cost"],
                "how": base["how"],
            },
        }

    return build


def _joint_torque_case(joint: int, bound: float, start_from: str | None = None):
    """Problem 1 with ``|tau_joint| <= bound`` N m (joint 1-based): the elbow's bounds, where
    the torque's control coefficient is small and the cost rises steeply toward the feasible
    edge near 0.18 N m (benchmarks/results/joint2_edge.md). ``start_from``: the case whose
    finest plan starts the coarsest mesh (when it was run before, in the same command)."""

    def build(context: dict) -> dict:
        from flexbvp import load_example
        from flexbvp.config.schema import Limits

        torque = [None] * joint
        torque[joint - 1] = bound
        limits = Limits(torque=tuple(torque))
        return {
            "example": "paper-deflection",
            "problem": dataclasses.replace(load_example("paper-deflection"), limits=limits),
            "limits": limits,
            "description": f"abs(tau_{joint}) <= {bound:g} N m (unconstrained peak 0.926 N m)",
            "bound_from": {
                "joint": joint,
                "how": "the bound in N m, as asked; the unconstrained optimum's joint-2 peak "
                "is 0.926 N m (flexbvp.solve of paper-deflection, metrics['max_abs_torque'])",
            },
            "start_from": start_from,
        }

    return build


def _tip_deflection_case(bound: float, intervals: tuple[int, ...] = (800, 1600, 3200)):
    def build(context: dict) -> dict:
        from flexbvp import load_example
        from flexbvp.config.schema import Limits

        limits = Limits(tip_deflection=(bound,))
        return {
            "example": "paper-deflection",
            "problem": dataclasses.replace(load_example("paper-deflection"), limits=limits),
            "limits": limits,
            "description": f"abs(w_2(L_2)) <= {bound:g} m (unconstrained optimum: 0.0538 m)",
            # a state limit of order 2 touches at points between nodes: the cost converges at
            # about order 2 there (400/800/1600 intervals), so one mesh finer
            "intervals": list(intervals),
        }

    return build


def _joint_rate_case(joint: int, bound: float):
    """Problem 1 with ``|theta_dot_joint| <= bound`` rad/s (joint 1-based): a state limit of
    order one, active on arcs (the unconstrained optimum's joint-1 rate reaches 4.91 rad/s)."""

    def build(context: dict) -> dict:
        from flexbvp import load_example
        from flexbvp.config.schema import Limits

        rates = [None] * 2
        rates[joint - 1] = bound
        limits = Limits(joint_velocity=tuple(rates))
        return {
            "example": "paper-deflection",
            "problem": dataclasses.replace(load_example("paper-deflection"), limits=limits),
            "limits": limits,
            "description": f"abs(theta_dot_{joint}) <= {bound:g} rad/s",
        }

    return build


def _joint_angle_case(joint: int, bounds: tuple[float, float]):
    """Problem 1 with ``theta_joint`` in ``bounds`` rad (joint 1-based): a state limit of order
    two (the unconstrained optimum's theta_2 runs from 0.271 to 1.797 rad)."""

    def build(context: dict) -> dict:
        from flexbvp import load_example
        from flexbvp.config.schema import Limits

        ranges = [None] * 2
        ranges[joint - 1] = tuple(bounds)
        limits = Limits(joint_angle=tuple(ranges))
        return {
            "example": "paper-deflection",
            "problem": dataclasses.replace(load_example("paper-deflection"), limits=limits),
            "limits": limits,
            "description": f"theta_{joint} in [{bounds[0]:g}, {bounds[1]:g}] rad",
            # two local optima: on 800 and 1600 intervals IPOPT from the u = 0 motion, or from
            # the 400-interval plan, ends on one with a short arc (cost 0.0029541), on 400 from
            # u = 0 and on 1600 from flexbvp's plan on one with a long arc (0.0025360), the
            # lower (benchmarks/results/smoothing_end.md); this starts from flexbvp's plan
            "intervals": [1600, 3200],
            "start_from": FLEXBVP_START,
        }

    return build


def _elbow_case(upper: float):
    def build(context: dict) -> dict:
        from flexbvp import load_example
        from flexbvp.config.schema import Limits

        limits = Limits(joint_angle=(None, None, (None, upper)))
        return {
            "example": "three-link",
            "problem": dataclasses.replace(load_example("three-link"), limits=limits),
            "limits": limits,
            "description": f"theta_3 <= {upper:g} rad (the elbow stays bent; it starts at "
            "-1.4797 rad)",
            # R = 1e-3: a boundary layer of width about sqrt(R / c), far wider than p1's
            "intervals": [200, 400, 800],
        }

    return build


def _combined_case(limits: dict, description: str):
    """Problem 1 with several kinds of limit at once (``limits``: ``Limits``' keyword
    arguments): a torque bound's arcs next to a state limit's."""

    def build(context: dict) -> dict:
        from flexbvp import load_example
        from flexbvp.config.schema import Limits

        chosen = Limits(**limits)
        return {
            "example": "paper-deflection",
            "problem": dataclasses.replace(load_example("paper-deflection"), limits=chosen),
            "limits": chosen,
            "description": description,
        }

    return build


CASES = {
    "p1-torque-0.8": _torque_case(0.8),
    "p1-torque-0.6": _torque_case(0.6),
    "p1-torque2-0.5": _joint_torque_case(2, 0.5),
    "p1-torque2-0.3": _joint_torque_case(2, 0.3),
    "p1-torque2-0.25": _joint_torque_case(2, 0.25),
    "p1-torque2-0.215": _joint_torque_case(2, 0.215),
    "p1-torque2-0.2125": _joint_torque_case(2, 0.2125),
    "p1-torque2-0.2": _joint_torque_case(2, 0.2, start_from="p1-torque2-0.25"),
    # the state limits of docs/solver.md, "Where the smoothing ends" (bench_smoothing_end.py)
    "p1-joint-rate1-3": _joint_rate_case(1, 3.0),
    "p1-joint-rate2-4": _joint_rate_case(2, 4.0),
    "p1-tip-deflection-0.03": _tip_deflection_case(0.03),
    "p1-joint-angle2-0-1.6": _joint_angle_case(2, (0.0, 1.6)),
    "three-link-elbow": _elbow_case(-1.2),
    "three-link-elbow-1.4": _elbow_case(-1.4),
    "p1-tip-deflection-0.04": _tip_deflection_case(0.04),
    "p1-tip-deflection-0.02": _tip_deflection_case(0.02),
    "p1-joint-rate1-2": _joint_rate_case(1, 2.0),
    # at 0.015 m the touches still move by 3 ms from 1600 to 3200 intervals and the cost rises
    # by 7.8e-7 (it fell from 800 to 1600): one mesh finer again
    "p1-tip-deflection-0.015": _tip_deflection_case(0.015, (800, 1600, 3200, 6400)),
    "p1-torque1-45-rate2-4": _combined_case(
        {"torque": (45.0, None), "joint_velocity": (None, 4.0)},
        "abs(tau_1) <= 45 N m (unconstrained peak 70.16 N m) and abs(theta_dot_2) <= 4 rad/s",
    ),
}


# ----------------------------------------------------------------------------- analysis


def richardson(coarse: float, fine: float, ratio: float) -> float:
    return fine + (fine - coarse) / (ratio**RICHARDSON_ORDER - 1)


def active_arcs(times: np.ndarray, margin: np.ndarray, tolerance: float) -> list[dict]:
    """The arcs where ``margin <= tolerance`` (collocation points in time order): each with its
    junction estimates ``[start, end]`` and their brackets (the spacing that holds them)."""
    on = margin <= tolerance
    arcs = []
    k = 0
    while k < on.size:
        if not on[k]:
            k += 1
            continue
        first = k
        while k + 1 < on.size and on[k + 1]:
            k += 1
        last = k
        start, start_bracket = _junction(times, margin, first, -1)
        end, end_bracket = _junction(times, margin, last, +1)
        arcs.append(
            {
                "start": start,
                "end": end,
                "start_bracket": start_bracket,
                "end_bracket": end_bracket,
                "points": last - first + 1,
            }
        )
        k += 1
    return arcs


def _junction(times, margin, edge: int, side: int) -> tuple[float, list[float]]:
    """The junction next to the arc's point ``edge`` on ``side`` (-1 before, +1 after): the
    margin of the two points off the arc extrapolated linearly to zero, within the bracket
    between ``edge`` and its neighbour; the end of the horizon if the arc reaches it."""
    off = edge + side
    if off < 0 or off >= times.size:
        return float(times[edge]), [float(times[edge]), float(times[edge])]
    bracket = sorted([float(times[edge]), float(times[off])])
    beyond = off + side
    estimate = float(times[off])
    if 0 <= beyond < times.size and margin[beyond] != margin[off]:
        slope = (margin[beyond] - margin[off]) / (times[beyond] - times[off])
        estimate = float(times[off] - margin[off] / slope)
    return min(max(estimate, bracket[0]), bracket[1]), bracket


def limit_report(
    result: dict, names, lower, upper, active_margin: float = ACTIVE_MARGIN
) -> list[dict]:
    """Per limit of a direct solution: bound, extreme values, violation, active arcs (points
    within ``active_margin`` of the bound's size)."""
    times = result["points_t"]
    out = []
    for row, ((kind, index), lo, hi) in enumerate(zip(names, lower, upper, strict=True)):
        values = result["limited"][row]
        size = max(abs(b) for b in (lo, hi) if math.isfinite(b))
        margin = np.minimum(hi - values, values - lo)
        violation = float(max(0.0, -np.min(margin)))
        out.append(
            {
                "kind": kind,
                "index": index,
                "bound": [_finite(lo), _finite(hi)],
                "min_value": float(np.min(values)),
                "max_value": float(np.max(values)),
                "max_abs_value": float(np.max(np.abs(values))),
                "max_violation": violation,
                "active_tolerance": active_margin * size,
                "arcs": active_arcs(times, margin, active_margin * size),
            }
        )
    return out


def _finite(value: float) -> float | None:
    return float(value) if math.isfinite(value) else None


def _interpolant(result: dict):
    """A direct solution as a start for a finer mesh: linear interpolation of its nodes."""

    def trajectory(times):
        def at(values):
            values = np.atleast_2d(values)
            return np.vstack([np.interp(times, result["t"], row) for row in values])

        return {
            "theta": at(result["theta"]),
            "theta_dot": at(result["theta_dot"]),
            "phi": at(result["phi"]),
            "phi_dot": at(result["phi_dot"]),
            "u": at(result["u"]),
        }

    return trajectory


def _flexbvp_plan(problem):
    """``flexbvp.solve``'s plan of ``problem`` as a start for the direct method."""
    from flexbvp import solve

    solution = solve(problem)
    if not solution.success:
        raise SystemExit(f"flexbvp's plan to start from did not converge: {solution.message}")
    return solution.evaluate


def largest_step(mesh: np.ndarray) -> float:
    return float(np.max(np.diff(mesh)))


# ----------------------------------------------------------------------------- one case


def run_case(ca, name: str, intervals: list[int] | None, context: dict, progress) -> dict:
    case = CASES[name](context)
    problem = case["problem"]
    intervals = intervals or case.get("intervals") or DEFAULT_INTERVALS
    arm = ChainArm(ca, problem)
    # a case may start from another's finest plan (run before it): a bound near the feasible
    # edge, where IPOPT from the motion u = 0 finds the problem locally infeasible
    finest = context.setdefault("finest", {})
    meshes, previous, last = [], finest.get(case.get("start_from")), None
    # or from flexbvp's plan: where the direct method has more than one local optimum, the
    # start picks the basin; the optimum reached is still the transcription's own
    start = _flexbvp_plan(problem) if case.get("start_from") == FLEXBVP_START else None
    for n in intervals:
        direct = DirectProblem(ca, arm, problem, n)
        if previous is not None:
            direct.start_from(_interpolant(previous))
        elif start is not None:
            direct.start_from(start)
        result = direct.solve()
        limits = limit_report(result, direct.path_names, direct.path_lower, direct.path_upper)
        mesh = {
            "intervals": n,
            "success": result["success"],
            "status": result["status"],
            "iterations": result["iterations"],
            "time_s": result["time_s"],
            "cost": result["cost"],
            "J_deflection": result["J_deflection"],
            "control": result["control"],
            "largest_step": largest_step(direct.mesh),
            "max_abs_torque": None
            if result["torque"] is None
            else [float(v) for v in np.max(np.abs(result["torque"]), axis=1)],
            "limits": limits,
        }
        meshes.append(mesh)
        progress(
            f"{name}: {n} intervals: {result['status']}, cost {result['cost']:.9g}, "
            f"{result['iterations']} iterations, {result['time_s']:.1f} s"
        )
        if result["success"]:
            previous, last = result, result
        else:
            previous = None
    if last is not None:
        finest[name] = last
    converged = [m for m in meshes if m["success"]]
    out = {
        "example": case["example"],
        "description": case["description"],
        "limits": dataclasses.asdict(case["limits"]),
        "bound_from": case.get("bound_from"),
        "start_from": case.get("start_from"),
        "meshes": meshes,
        "success": len(converged) >= 2 and meshes[-1]["success"] and meshes[-2]["success"],
    }
    if out["success"]:
        coarse, fine = meshes[-2], meshes[-1]
        ratio = fine["intervals"] / coarse["intervals"]
        cost = richardson(coarse["cost"], fine["cost"], ratio)
        out["cost"] = cost
        out["richardson_correction"] = cost - fine["cost"]
        # the last refinement's change: the correction alone is only an error estimate where
        # the cost converges at order 4, which a junction between nodes can spoil
        out["cost_error_estimate"] = max(
            abs(cost - fine["cost"]), abs(fine["cost"] - coarse["cost"])
        )
        out["J_deflection"] = richardson(coarse["J_deflection"], fine["J_deflection"], ratio)
        out["richardson"] = {
            "order": RICHARDSON_ORDER,
            "meshes": [coarse["intervals"], fine["intervals"]],
        }
        if len(converged) >= 3 and meshes[-3]["success"]:
            differences = (meshes[-3]["cost"] - coarse["cost"], coarse["cost"] - fine["cost"])
            if differences[1] != 0 and differences[0] / differences[1] > 0:
                out["richardson"]["observed_order"] = math.log(
                    differences[0] / differences[1]
                ) / math.log(ratio)
        out["limits_finest"] = fine["limits"]
        out["junction_step"] = fine["largest_step"]
    out["_last"] = last
    out["_problem"] = problem
    return out


# ----------------------------------------------------------------------------- flexbvp


# on flexbvp's answer a point counts as on an arc within this fraction of the bound's size: an
# interior-point or barrier method keeps a small gap to the bound, and at the torque's rate near
# problem 1's junctions (about 1e3 N m/s) this moves a junction by about 1e-5 s, far below the
# finest direct mesh's step
FLEXBVP_ACTIVE_MARGIN = 1e-4
DENSE_POINTS = 20001


def flexbvp_source() -> str:
    """Which flexbvp answered: its folder's git commit (and whether it had local changes)."""
    import subprocess

    import flexbvp

    folder = Path(flexbvp.__file__).resolve().parent
    try:
        head = subprocess.run(
            ["git", "-C", str(folder), "rev-parse", "--short", "HEAD"],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
        dirty = subprocess.run(
            ["git", "-C", str(folder), "status", "--porcelain", "--", "."],
            capture_output=True,
            text=True,
            check=True,
        ).stdout.strip()
    except (OSError, subprocess.CalledProcessError):
        return "flexbvp (not a git checkout)"
    return f"flexbvp at {head}" + (" with local changes" if dirty else "")


def flexbvp_with_limits(problem) -> dict | None:
    """``flexbvp.solve`` on the limited problem, if the importable flexbvp takes limits (it
    then attaches ``smoothing`` to a limited solution); None otherwise. Every limited quantity
    is evaluated here from the solution's trajectory (its mesh and a dense uniform grid), not
    taken from flexbvp's own report, and analysed as the direct solutions are."""
    from flexbvp import solve
    from flexbvp.planner import build

    planning = build(problem)  # set-up, outside the timing
    started = time.perf_counter()
    try:
        solution = solve(problem, planning=planning)
    except Exception as error:  # the comparison reports whatever stopped it
        return {"success": False, "message": f"{type(error).__name__}: {error}"}
    elapsed = time.perf_counter() - started
    if not hasattr(solution, "smoothing"):
        return None
    times = np.union1d(solution.mesh, np.linspace(0.0, solution.t_final, DENSE_POINTS))
    s = solution.evaluate(times)
    quantities = {
        "torque": s["tau"],
        "joint_velocity": s["theta_dot"],
        "joint_angle": s["theta"],
        "acceleration": s["u"],
        "tip_deflection": planning.arm.tip_deflection_rows() @ s["phi"],
    }
    limits = []
    for kind in problem.limits.KINDS:
        for index, lo, hi in problem.limits.intervals(kind):
            values = np.atleast_2d(quantities[kind])[index]
            size = max(abs(b) for b in (lo, hi) if math.isfinite(b))
            margin = np.minimum(hi - values, values - lo)
            limits.append(
                {
                    "kind": kind,
                    "index": index,
                    "max_abs_value": float(np.max(np.abs(values))),
                    "max_violation": float(max(0.0, -np.min(margin))),
                    "closest": float(np.min(margin)),
                    "arcs": active_arcs(times, margin, FLEXBVP_ACTIVE_MARGIN * size),
                }
            )
    return {
        "success": bool(solution.success),
        "message": solution.message,
        "time_s": elapsed,
        "cost": float(solution.cost["total"]),
        "limits": limits,
    }


# ----------------------------------------------------------------------------- output


def reference_document(results: dict, command: str, previous: dict | None) -> dict:
    import casadi

    cases = dict(previous.get("cases", {})) if previous else {}
    for name, result in results.items():
        cases[name] = {
            key: value
            for key, value in result.items()
            if not key.startswith("_") and key != "flexbvp"
        }
        cases[name]["command"] = command
        cases[name]["date"] = time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime())
    return {
        "schema_version": SCHEMA_VERSION,
        "about": (
            "Optima of problems with limits by the independent direct method of "
            "benchmarks/direct_casadi.py (CasADi + IPOPT, Hermite-Simpson on a graded mesh, "
            "limits at every node and midpoint); written by benchmarks/bench_limits.py. cost: "
            "Richardson extrapolation (order 4) over the two finest meshes, "
            "cost_error_estimate its correction; limits_finest: per limit on the finest mesh, "
            "arcs with junction estimates and brackets (s)."
        ),
        "casadi": casadi.__version__,
        "python": platform.python_version(),
        "cases": cases,
    }


def _arcs_text(arcs: list[dict]) -> str:
    if not arcs:
        return "none"
    return ", ".join(f"[{a['start']:.4f}, {a['end']:.4f}]" for a in arcs)


def markdown(document: dict, comparisons: dict, command: str) -> str:
    """The report: every case of the reference ``document`` (each with the command that wrote
    it), then flexbvp's answers ``comparisons`` (case name -> ``flexbvp_with_limits``) against
    them."""
    import casadi

    results = document["cases"]

    lines = [
        "# Optima under limits by the direct method (CasADi + IPOPT)",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M UTC', time.gmtime())}.",
        "",
        f"Python {platform.python_version()}, casadi {casadi.__version__} (IPOPT, MUMPS), numpy "
        f"{np.__version__}. `benchmarks/direct_casadi.py`'s Hermite-Simpson transcription on its "
        "graded mesh (w = 0.9), IPOPT tol 1e-10 on the scaled cost, each limit imposed at every "
        "node and midpoint; the coarsest mesh from the u = 0 motion, each finer one from the "
        "previous solution. Cost: Richardson (order 4) over the two finest meshes; error "
        "estimate = the larger of that correction and the last refinement's change. Arcs: "
        "collocation points within "
        f"{ACTIVE_MARGIN:g} of the bound's size; junction = margin extrapolated to zero "
        "between the last point on and the first off the arc.",
        "",
        "| case | limit | mesh | status | iterations | IPOPT time | cost | J1 | peak per joint "
        "abs(tau) (N m) | largest value of the limit | violation | active arcs (s) |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, result in results.items():
        for mesh in result["meshes"]:
            peak = (
                ", ".join(f"{v:.6g}" for v in mesh["max_abs_torque"])
                if mesh["max_abs_torque"]
                else ""
            )
            for limit in mesh["limits"]:
                lines.append(
                    f"| {name} | {limit['kind']} {limit['index'] + 1} "
                    f"{_bound_text(limit['bound'])} | {mesh['intervals']} | {mesh['status']} | "
                    f"{mesh['iterations']} | {mesh['time_s']:.1f} s | {mesh['cost']:.10g} | "
                    f"{mesh['J_deflection']:.8g} | {peak} | {limit['max_abs_value']:.8g} | "
                    f"{limit['max_violation']:.1e} | {_arcs_text(limit['arcs'])} |"
                )
    lines += [
        "",
        "| case | what | cost (Richardson) | error estimate | observed order | finest mesh: "
        "largest step (s) | arcs on the finest mesh, junction brackets (s) |",
        "|---|---|---|---|---|---|---|",
    ]
    for name, result in results.items():
        if not result["success"]:
            lines.append(f"| {name} | {result['description']} | failed | | | | |")
            continue
        observed = result["richardson"].get("observed_order")
        brackets = "; ".join(
            f"{limit['kind']} {limit['index'] + 1}: "
            + (
                ", ".join(
                    f"[{a['start_bracket'][0]:.4f}, {a['start_bracket'][1]:.4f}] to "
                    f"[{a['end_bracket'][0]:.4f}, {a['end_bracket'][1]:.4f}]"
                    for a in limit["arcs"]
                )
                or "none"
            )
            for limit in result["limits_finest"]
        )
        lines.append(
            f"| {name} | {result['description']} | {result['cost']:.10g} | "
            f"{result['cost_error_estimate']:.1e} | "
            f"{'' if observed is None else f'{observed:.2f}'} | {result['junction_step']:.2e} "
            f"| {brackets} |"
        )
    lines += ["", "Written by:", ""]
    lines += sorted({f"- `{r['command']}` ({r['date']})" for r in results.values()})
    if comparisons:
        lines += ["", *comparison_table(results, comparisons)]
    lines.append("")
    return "\n".join(lines)


def _bound_text(bound: list) -> str:
    lo, hi = bound
    if lo is not None and hi is not None and lo == -hi:
        return f"abs <= {hi:.6g}"
    return f"[{'-inf' if lo is None else f'{lo:.6g}'}, {'inf' if hi is None else f'{hi:.6g}'}]"


def comparison_table(results: dict, comparisons: dict) -> list[str]:
    lines = [
        "flexbvp with the limits (`flexbvp.solve`, default settings) against the direct "
        "method. flexbvp's trajectory is evaluated on its mesh and "
        f"{DENSE_POINTS} uniform points; a point is on an arc within "
        f"{FLEXBVP_ACTIVE_MARGIN:g} of the bound's size (the direct method's arcs: "
        f"{ACTIVE_MARGIN:g}).",
        "",
        "| case | flexbvp | time | cost | rel. diff. to direct (Richardson) | direct error "
        "estimate (rel.) | junctions: largest difference to the finest direct mesh (s) | that "
        "mesh's largest step (s) | largest value / bound | violation | closest to the bound "
        "| which flexbvp, when |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for name, answer in comparisons.items():
        result = results[name]
        if not answer["success"]:
            lines.append(
                f"| {name} | **no**: {answer['message']} | | | | | | | | | | "
                f"{answer.get('source', '')}, {answer.get('date', '')} |"
            )
            continue
        relative = (answer["cost"] - result["cost"]) / abs(result["cost"])
        junctions = junction_difference(result["limits_finest"], answer["limits"])
        values = "; ".join(
            f"{theirs['max_abs_value']:.9g} / {_bound_text(ours['bound'])}"
            for theirs, ours in zip(answer["limits"], result["limits_finest"], strict=True)
        )
        violation = "; ".join(f"{theirs['max_violation']:.1e}" for theirs in answer["limits"])
        closest = "; ".join(f"{theirs['closest']:.1e}" for theirs in answer["limits"])
        lines.append(
            f"| {name} | converged | {answer['time_s']:.1f} s | {answer['cost']:.10g} | "
            f"{relative:+.2e} | {result['cost_error_estimate'] / abs(result['cost']):.1e} | "
            f"{junctions} | {result['junction_step']:.2e} | {values} | {violation} | "
            f"{closest} | {answer['source']}, {answer['date']} |"
        )
    commands = sorted({f"- `{a['command']}`" for a in comparisons.values()})
    return [*lines, "", "flexbvp's answers by:", "", *commands]


def junction_difference(direct: list[dict], flexbvp: list[dict]) -> str:
    """The largest junction-time difference between flexbvp's arcs and the direct method's,
    limit by limit (text; says so where the arcs do not pair up)."""
    worst = 0.0
    for ours, theirs in zip(direct, flexbvp, strict=True):
        if len(ours["arcs"]) != len(theirs["arcs"]):
            return f"{len(theirs['arcs'])} arcs against {len(ours['arcs'])} ({ours['kind']})"
        for a, b in zip(ours["arcs"], theirs["arcs"], strict=True):
            worst = max(worst, abs(a["start"] - b["start"]), abs(a["end"] - b["end"]))
    return f"{worst:.2e}"


# ----------------------------------------------------------------------------- main


def problem_of(case: dict):
    """A reference case's problem: its example with the limits the case recorded (the bound
    numbers as written, not recomputed)."""
    from flexbvp import load_example
    from flexbvp.config.schema import Limits

    def bounds(values):
        if values is None:
            return None
        return tuple(tuple(b) if isinstance(b, list) else b for b in values)

    limits = Limits(**{kind: bounds(case["limits"].get(kind)) for kind in Limits.KINDS})
    return dataclasses.replace(load_example(case["example"]), limits=limits)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--cases", default=None, help="comma-separated case names (default: all)")
    parser.add_argument(
        "--intervals",
        default=None,
        help="comma-separated meshes (default: per case; 400,800,1600 for problem 1)",
    )
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    parser.add_argument("--reference", default=str(REFERENCE), help="JSON reference file")
    parser.add_argument(
        "--comparisons", default=str(COMPARISONS), help="JSON file of flexbvp's answers"
    )
    parser.add_argument(
        "--merge", action="store_true", help="keep the reference file's other cases"
    )
    parser.add_argument(
        "--no-flexbvp", action="store_true", help="skip flexbvp's solve with the limits"
    )
    parser.add_argument(
        "--compare",
        action="store_true",
        help="no direct solves: compare flexbvp with the reference file's cases",
    )
    args = parser.parse_args(argv)
    reference = Path(args.reference)
    previous = None
    if (args.merge or args.compare) and reference.exists():
        previous = json.loads(reference.read_text(encoding="utf-8"))
    if args.compare and previous is None:
        parser.error(f"--compare needs the reference file {reference}")
    known = list(previous["cases"]) if args.compare else list(CASES)
    names = [n.strip() for n in (args.cases or ",".join(known)).split(",") if n.strip()]
    unknown = [n for n in names if n not in known]
    if unknown:
        parser.error(f"unknown case(s) {', '.join(unknown)}; known: {', '.join(known)}")
    intervals = None
    if args.intervals is not None:
        try:
            intervals = [int(v) for v in args.intervals.split(",") if v.strip()]
        except ValueError:
            parser.error(f"--intervals must be comma-separated integers (got {args.intervals!r})")
        if len(intervals) < 2 or min(intervals) < 2 or intervals != sorted(intervals):
            parser.error("--intervals needs at least two increasing mesh sizes >= 2")
    ca = _require_casadi("bench_limits.py")

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    command = command_line("bench_limits.py", argv)
    if args.compare:
        document = previous
    else:
        context, results = {}, {}
        for name in names:
            results[name] = run_case(ca, name, intervals, context, progress)
        document = reference_document(results, command, previous)
        reference.parent.mkdir(parents=True, exist_ok=True)
        reference.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
        progress(f"reference values written to {reference}")
    comparisons = {}
    stored = Path(args.comparisons)
    if stored.exists():
        comparisons = json.loads(stored.read_text(encoding="utf-8"))
    # an answer compared with a reference that has since been recomputed is dropped
    comparisons = {
        name: answer
        for name, answer in comparisons.items()
        if name in document["cases"]
        and answer.get("reference_date") == document["cases"][name]["date"]
    }
    if not args.no_flexbvp:
        for name in names:
            case = document["cases"][name]
            if not case["success"]:
                continue
            progress(f"{name}: flexbvp.solve with the limits ...")
            answer = flexbvp_with_limits(problem_of(case))
            if answer is None:
                progress("this flexbvp does not take limits: no comparison")
                break
            answer.update(
                source=flexbvp_source(),
                command=command,
                date=time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
                reference_date=case["date"],
            )
            comparisons[name] = answer
            progress(f"{name}: flexbvp {answer.get('message', '')}")
        stored.parent.mkdir(parents=True, exist_ok=True)
        stored.write_text(json.dumps(comparisons, indent=1) + "\n", encoding="utf-8")
    write_report(markdown(document, comparisons, command), args.output, progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
