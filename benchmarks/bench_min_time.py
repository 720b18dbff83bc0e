"""The minimum-time reference: the paper's arm at rest to rest along the paper's path under
torque bounds, by the direct method with free final time.

    python benchmarks/bench_min_time.py [--intervals 400,800,1600] [--R 1e-4] [--torque 80,5]
                                        [--t-final-range 0.5,10] [--t-final-guess 2]
                                        [--output FILE.md] [--reference FILE.json]
                                        [--report-only]
    python benchmarks/bench_min_time.py --indirect [--output FILE.md] [--reference FILE.json]
                                        [--joint-velocity W1,W2] [--state-target EPS]

(defaults: the case below, ``benchmarks/results/min_time_direct.md`` and
``tests/data/min_time_reference.json``). Needs the optional extra ``bench`` (CasADi).
``--indirect`` solves ``flexbvp example minimum-time`` by flexbvp instead and compares it with
that reference (``min_time_indirect.py``; default output ``benchmarks/results/min_time.md``;
no CasADi needed).

The case (``minimum_time_case``): the arm of ``flexbvp example paper-deflection`` (rigid link 1
of 2 m, flexible link 2 of 4 m with two modes, no damping, no gravity, rigid tip point), the tip
on the path ``x = 2 cos(2 s)`` of the path parameter ``s`` in ``[0, 1]`` (y free, joint 1
redundant), from the paper's start (``theta = (pi/3, 0.27)``, ``theta_2`` projected onto the
task at ``s = 0``) at rest to ``s = 1`` at rest (``s' = 0``, ``theta' = 0``, ``Phi = 0``,
``Phi' = 0``; ``theta_1`` free). Cost ``tf + R int (u^2 + v^2) dt`` (``v = s''``, ``R_s = R``),
``tf`` in ``t_final_range``, ``|tau_i| <= T_i`` and ``s' >= 0`` at every node and midpoint.
The problem file states it with the fields of a path in s (``task.t_final: free``,
``objective.kind: time``); until the schema has them, the case is built here from the example
and these numbers, not read from a file.

``direct_casadi.PathTimingProblem`` transcribes it (Hermite-Simpson on a uniform mesh in
``tau = t / tf``, ``tf`` a decision variable, IPOPT). First the same problem without the torque
bounds on the coarsest mesh, whose peak torques say how far the bounds cut (``bound_from``);
then the bounded problem on each mesh. Each problem is first solved on ``START_INTERVALS``
from a smooth rest-to-rest timing law (the same optimum from first guesses of tf from 0.6 to
10 s), the coarsest mesh from that solution, each finer one from the previous mesh's. Per
mesh: ``tf``, the cost, the peak torques, the active arcs of each bound
(``bench_limits.limit_report``: collocation points within ``ACTIVE_MARGIN`` of the bound's
size; each junction where the torque reaches its bound, a line fitted to the points off the
arc within ``JUNCTION_FIT_RANGE`` of the bound extrapolated to zero) and whether ``s' >= 0``
binds inside ``(0, tf)``. With ``--refine`` the finest uniform mesh is solved again with each
of its intervals within ``REFINE_WINDOW`` intervals of an interior junction split 2, 4, ...
times (each refinement from the previous one's solution): the junctions' convergence with the
step there, and the reference's junctions from the finest refinement. Over the three finest
uniform meshes (ratio 2) ``tf`` and the cost are extrapolated by Richardson with the order
observed from them
(``p = log2((J1 - J2) / (J2 - J3))``); the error estimate is the larger of the extrapolation's
correction and the last refinement's change.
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

from bench_limits import active_arcs, largest_step, limit_report  # noqa: E402
from direct_casadi import (  # noqa: E402  (the benchmarks folder is not a package)
    ChainArm,
    PathTimingCase,
    PathTimingProblem,
    _require_casadi,
    command_line,
    write_report,
)

RESULTS = HERE / "results" / "min_time_direct.md"
REFERENCE = HERE.parent / "tests" / "data" / "min_time_reference.json"
SCHEMA_VERSION = 1
PATH = "2*cos(2*s)"
DEFAULT_R = 1e-4
DEFAULT_TORQUE = (80.0, 5.0)  # N m; the unbounded optimum reaches 115.6 and 7.29
DEFAULT_RANGE = (0.5, 10.0)
DEFAULT_GUESS = 2.0
DEFAULT_INTERVALS = [400, 800, 1600]
# the bounded problem is solved on this mesh first, from the smooth timing law: IPOPT gets there
# in seconds, and each reported mesh then starts near its optimum
START_INTERVALS = 100
# a collocation point is on an arc within this fraction of the bound's size. On an arc IPOPT
# keeps a gap of its barrier parameter over the point's multiplier, which scales with the
# local step and falls to zero at a junction: on the meshes refined around the junctions the
# gap reaches 1.3e-4 of the bound at the points next to a junction (alternating between nodes
# and midpoints, whose Simpson weights differ), and a tighter margin splits an arc there. Off
# an arc the torques leave their bounds at 130 (tau_2) to 1100 N m/s (tau_1), so 1e-3 of the
# bound is 4e-5 to 7e-5 s out; the junction itself is extrapolated from points beyond it
# (JUNCTION_FIT_RANGE).
ACTIVE_MARGIN = 1e-3
# A junction is where the torque reaches its bound: a straight line fitted (least squares) to
# the margins of the collocation points off the arc within this range of the bound's size, at
# least two (the first two beyond its lower end where fewer lie inside), extrapolated to zero
# (not clipped to the points around the junction: the true one may lie among the arc's last
# points, kept off the bound by IPOPT's gap). Not the first points off the arc: the kink of the
# torque at the junction lies inside one interval, and the points of that interval and of its
# neighbours (margins below about 2e-3 of the bound on the refined meshes) are off the line by
# the discretisation's local error; beyond 1e-2 of the bound the line's curvature shows.
# Measured on the refined meshes (x8 and x16 of 200 intervals): the fits agree to 4e-6 s, the
# first two points off the arc differ by up to 3e-5 s.
JUNCTION_FIT_RANGE = (2e-3, 1e-2)
# s' >= 0 has the bound 0, so its tolerance is absolute (1/s): IPOPT holds it at about 1e-8 on
# an arc, and s' (up to 2.9) leaves 0 tangentially, so a looser one would move a junction far
S_DOT_MARGIN = 1e-6
# a refined mesh splits every interval of the finest uniform mesh that lies within this many of
# its intervals of an interior junction found there (the junction moves by a small part of one
# interval from mesh to mesh, so it stays well inside the refined window)
REFINE_WINDOW = 4


def minimum_time_case(
    R: float = DEFAULT_R,
    torque: tuple[float | None, ...] | None = DEFAULT_TORQUE,
    t_final_range: tuple[float, float] = DEFAULT_RANGE,
    t_final_guess: float = DEFAULT_GUESS,
    joint_velocity: tuple[float | None, ...] | None = None,
) -> PathTimingCase:
    """The case of this script (see the module's docstring); ``torque=None``: no bounds;
    ``joint_velocity``: ``|theta_dot_i| <= w_i`` too (None: none), a state limit."""
    from flexbvp import load_example
    from flexbvp.config.schema import Final, Limits

    base = load_example("paper-deflection")
    rest = (0.0, 0.0)
    problem = dataclasses.replace(
        base,
        name="minimum-time",
        objective=dataclasses.replace(base.objective, R=((float(R),),)),
        final=Final(theta_dot=rest, phi=rest, phi_dot=rest),
        limits=Limits(
            torque=None if torque is None else tuple(torque),
            joint_velocity=None if joint_velocity is None else tuple(joint_velocity),
        ),
    )
    return PathTimingCase(
        problem=problem,
        path=(PATH,),
        t_final_range=tuple(float(v) for v in t_final_range),
        t_final_guess=float(t_final_guess),
        time_weight=1.0,
        R_s=float(R),
        s_dot=(0.0, 0.0),
        minimum_time=True,
    )


def problem_text(case: PathTimingCase) -> str:
    """The case as a problem file, in the fields of a path in s."""
    torque = case.problem.limits.torque
    rates = case.problem.limits.joint_velocity
    a, b = case.t_final_range
    R = case.problem.objective.R[0][0]
    lines = [
        "name: minimum-time",
        "robot:                            # the arm of `flexbvp example paper-deflection`",
        "  gravity: 0.0",
        "  links:",
        '    - {length: 2.0, density: 2710.0, area: "sqrt(12*50e-12)", flexible: false}',
        '    - {length: 4.0, density: 2710.0, area: "sqrt(12*50e-12)", flexible: true,',
        '       youngs_modulus: "71e9", second_moment: "50e-12", modes: 2, damping_ratio: 0.0}',
        "  payload: {mass: 0.0, inertia: 0.0}",
        "task:",
        "  t_final: free",
        f"  t_final_range: [{a:g}, {b:g}]",
        f"  t_final_guess: {case.t_final_guess:g}",
        f'  tip: {{x: "{case.path[0]}"}}',
        "  tip_point: rigid",
        "  redundant_joints: [1]",
        "  s_dot: [0.0, 0.0]",
        "initial:",
        '  theta: ["pi/3", 0.27]',
        "  theta_dot: [0.0, 0.0]",
        "  phi: 0.0",
        "  phi_dot: 0.0",
        "  consistency: project",
        "final:",
        "  theta_dot: [0.0, 0.0]",
        "  phi: [0.0, 0.0]",
        "  phi_dot: [0.0, 0.0]",
        "objective:",
        "  kind: time",
        f"  R: {R:g}",
        f"  R_s: {case.weight_s:g}",
        f"  time: {case.time_weight:g}",
    ]
    if torque is not None:
        lines += [
            "limits:",
            f"  torque: [{', '.join('null' if t is None else f'{t:g}' for t in torque)}]",
        ]
    if rates is not None:
        lines += [
            *([] if torque is not None else ["limits:"]),
            f"  joint_velocity: [{', '.join('null' if w is None else f'{w:g}' for w in rates)}]",
        ]
    return "\n".join(lines) + "\n"


# ----------------------------------------------------------------------------- analysis


def richardson_three(values: list[float], ratio: float = 2.0) -> dict:
    """Richardson over three meshes (coarse to fine, each ``ratio`` finer): the observed order
    ``log((J1 - J2) / (J2 - J3)) / log(ratio)`` where the two changes have one sign, the
    extrapolation ``J3 + (J3 - J2) / (ratio^p - 1)`` with it, and the error estimate (the
    larger of that correction and the last change). Without an order (changes of both signs,
    or none) the finest value stands, its error the largest change."""
    j1, j2, j3 = values
    d1, d2 = j1 - j2, j2 - j3
    out = {"values": list(values), "ratio": ratio}
    if d2 != 0 and d1 / d2 > 1:
        order = math.log(d1 / d2) / math.log(ratio)
        value = j3 + (j3 - j2) / (ratio**order - 1)
        out.update(order=order, value=value, error=max(abs(value - j3), abs(d2)))
    else:
        out.update(order=None, value=j3, error=max(abs(d1), abs(d2)))
    return out


def s_dot_interior(result: dict) -> dict:
    """Whether ``s' >= 0`` binds inside ``(0, tf)``: its smallest value there and its arcs
    (points within ``S_DOT_MARGIN`` of 0) other than the single points t = 0 and t = tf,
    where ``s' = 0`` is imposed."""
    t, tf = result["points_t"], result["t_final"]
    values = result["limited"][0]
    inside = (t > 0) & (t < tf)
    arcs = [
        arc
        for arc in active_arcs(t, values, S_DOT_MARGIN)
        # a single point's own time is its brackets' inner end
        if arc["points"] > 1 or 0 < arc["start_bracket"][1] < tf
    ]
    return {
        "min_inside": float(np.min(values[inside])),
        "binds_inside": bool(np.any(values[inside] <= S_DOT_MARGIN)),
        "tolerance": S_DOT_MARGIN,
        "arcs": arcs,
    }


def end_state(result: dict) -> dict:
    """The largest residual of the rest conditions at ``tf`` (theta', Phi, Phi', s', s - 1)."""
    return {
        "max_abs_theta_dot": float(np.max(np.abs(result["theta_dot"][:, -1]))),
        "max_abs_phi": float(np.max(np.abs(result["phi"][:, -1]))),
        "max_abs_phi_dot": float(np.max(np.abs(result["phi_dot"][:, -1]))),
        "s_dot": float(result["s_dot"][-1]),
        "s_minus_1": float(result["s"][-1] - 1.0),
    }


def fitted_junction(times, margin, edge: int, side: int, size: float):
    """The junction next to the arc's point ``edge`` on ``side`` (-1 before, +1 after): the
    line fitted to the margins of the points beyond ``edge`` within ``JUNCTION_FIT_RANGE`` of
    ``size`` extrapolated to zero (the module's constants), and the fitted points' times; None
    where the horizon ends first or the line does not rise away from the arc."""
    low, high = (fraction * size for fraction in JUNCTION_FIT_RANGE)
    k, chosen = edge + side, []
    while 0 <= k < times.size and margin[k] < high:
        if margin[k] >= low:
            chosen.append(k)
        k += side
    while len(chosen) < 2 and 0 <= k < times.size:
        chosen.append(k)  # too few inside the range: the next points beyond it
        k += side
    if len(chosen) < 2:
        return None
    slope, intercept = np.polyfit(times[chosen], margin[chosen], 1)
    if not slope * side > 0:
        return None
    return float(-intercept / slope), [float(times[j]) for j in chosen]


def refit_junctions(arc: dict, times, margin, size: float) -> None:
    """``arc``'s junctions inside ``(0, tf)`` by ``fitted_junction``; the estimates from the
    first points off the arc kept as ``start_first_off``, ``end_first_off``."""
    for key, side in (("start", -1), ("end", +1)):
        low, high = arc[key + "_bracket"]
        if not low < high:
            continue  # at an end of the horizon
        edge = int(np.searchsorted(times, high if side < 0 else low))
        found = fitted_junction(times, margin, edge, side, size)
        arc[key + "_first_off"] = arc[key]
        if found is not None:
            arc[key], arc[key + "_fit_points"] = found


def mesh_record(n: int, result: dict, direct: PathTimingProblem) -> dict:
    limits = limit_report(
        result, direct.path_names, direct.path_lower, direct.path_upper, ACTIVE_MARGIN
    )
    # which side of the bound each arc is on (the sign of the value at its points)
    for row, limit in enumerate(limits):
        values, times = result["limited"][row], result["points_t"]
        for arc in limit["arcs"]:
            inside = (times >= arc["start"]) & (times <= arc["end"])
            arc["side"] = "upper" if np.mean(values[inside]) > 0 else "lower"
            if limit["kind"] != "s_dot":
                size = max(abs(b) for b in limit["bound"] if b is not None)
                margin = np.minimum(
                    direct.path_upper[row] - values, values - direct.path_lower[row]
                )
                refit_junctions(arc, times, margin, size)
    step = largest_step(result["tau"]) * result["t_final"]
    return {
        "intervals": n,
        "success": result["success"],
        "status": result["status"],
        "iterations": result["iterations"],
        "time_s": result["time_s"],
        "t_final": result["t_final"],
        "cost": result["cost"],
        "control_integral": result["integral"],
        "largest_step": step,
        "max_abs_torque": [float(v) for v in np.max(np.abs(result["torque"]), axis=1)],
        "max_abs_phi": [float(v) for v in np.max(np.abs(result["phi"]), axis=1)],
        "theta_final": [float(v) for v in result["theta"][:, -1]],
        "end_state": end_state(result),
        "s_dot": s_dot_interior(result),
        "limits": [limit for limit in limits if limit["kind"] != "s_dot"],
    }


def coarse_start(ca, arm, case: PathTimingCase, progress) -> dict | None:
    """The case on ``START_INTERVALS`` from the smooth timing law: a start for finer meshes."""
    result = PathTimingProblem(ca, arm, case, START_INTERVALS).solve()
    progress(
        f"{START_INTERVALS} intervals (a start): {result['status']}, tf "
        f"{result['t_final']:.9g}, {result['time_s']:.1f} s"
    )
    return dict(result, intervals=START_INTERVALS) if result["success"] else None


def interior_junctions(record: dict) -> list[float]:
    """The junction times of a mesh's torque arcs strictly inside ``(0, tf)`` (an arc that runs
    to an end of the horizon has there no junction to locate)."""
    times = []
    for limit in record["limits"]:
        for arc in limit["arcs"]:
            for key in ("start", "end"):
                low, high = arc[key + "_bracket"]
                if low < high:
                    times.append(arc[key])
    return sorted(times)


def refined_mesh(
    intervals: int, junctions_tau: list[float], factor: int, window: int = REFINE_WINDOW
) -> np.ndarray:
    """Nodes in ``tau``: the uniform mesh of ``intervals``, each of its intervals that comes
    within ``window`` intervals of a junction (in ``tau``) split into ``factor`` equal ones."""
    base = np.linspace(0.0, 1.0, intervals + 1)
    reach = window / intervals
    pieces = [base[:1]]
    for a, b in zip(base[:-1], base[1:], strict=True):
        near = any(a < tj + reach and b > tj - reach for tj in junctions_tau)
        pieces.append(np.linspace(a, b, (factor if near else 1) + 1)[1:])
    mesh = np.concatenate(pieces)
    mesh[-1] = 1.0
    return mesh


def refine(
    ca, arm, case: PathTimingCase, finest: dict, record: dict, factors, progress, points=None
):
    """The case on meshes refined ``factors`` times around the interior junctions of the finest
    uniform mesh (``refined_mesh``), each started from the previous solution (the first from
    the uniform one): the junctions' convergence with the local step."""
    n = record["intervals"]
    junctions_tau = [tj / record["t_final"] for tj in interior_junctions(record)]
    previous, out = finest, []
    for factor in factors:
        mesh = refined_mesh(n, junctions_tau, factor)
        direct = PathTimingProblem(ca, arm, case, mesh.size - 1, mesh=mesh)
        direct.start_from(previous)
        result = direct.solve()
        refined = mesh_record(mesh.size - 1, result, direct)
        refined.update(
            factor=factor,
            base_intervals=n,
            window=REFINE_WINDOW,
            local_step=result["t_final"] / (n * factor),
            started_from=f"the {previous['intervals']}-interval solution",
        )
        # each junction must lie inside its refined window: its local step is then the fine one
        found = interior_junctions(refined)
        refined["junctions_in_windows"] = len(found) == len(junctions_tau) and all(
            abs(tj / result["t_final"] - tau_j) < REFINE_WINDOW / n
            for tj, tau_j in zip(found, junctions_tau, strict=True)
        )
        out.append(refined)
        if points is not None:
            points[f"x{factor}"] = (result["points_t"], result["limited"])
        progress(
            f"refined x{factor} ({mesh.size - 1} intervals): {result['status']}, tf "
            f"{result['t_final']:.10g}, {result['iterations']} iterations, "
            f"{result['time_s']:.1f} s; junctions " + ", ".join(f"{tj:.7f}" for tj in found)
        )
        if not result["success"]:
            break
        previous = dict(result, intervals=mesh.size - 1)
    return out


def junction_convergence(uniform: list[dict], refined: list[dict]) -> list[dict]:
    """Per junction (in ``junction_table``'s order): its time on each uniform mesh and each
    refined one with that mesh's step at the junction, and the change from the previous."""
    sequence = [(m["intervals"], "uniform", m["largest_step"], m) for m in uniform]
    sequence += [
        (m["intervals"], f"x{m['factor']} near the junctions", m["local_step"], m)
        for m in refined
        if m["success"]
    ]
    rows = []
    names = [
        (limit_index, arc_index, key)
        for limit_index, limit in enumerate(uniform[-1]["limits"])
        for arc_index, _ in enumerate(limit["arcs"])
        for key in ("start", "end")
    ]
    for limit_index, arc_index, key in names:
        limit = uniform[-1]["limits"][limit_index]
        arc = limit["arcs"][arc_index]
        low, high = arc[key + "_bracket"]
        if not low < high:
            continue  # at an end of the horizon: tf's own convergence
        values = []
        for intervals, mesh_kind, step, record in sequence:
            arcs = record["limits"][limit_index]["arcs"]
            if len(arcs) != len(limit["arcs"]):
                continue
            values.append(
                {
                    "intervals": intervals,
                    "mesh": mesh_kind,
                    "step": step,
                    "time": arcs[arc_index][key],
                }
            )
        for before, after in zip(values[:-1], values[1:], strict=True):
            after["change"] = after["time"] - before["time"]
        # from the finest uniform mesh on: how far the estimates spread as the step shrinks
        times = [v["time"] for v in values[len(uniform) - 1 :]]
        rows.append(
            {
                "limit": f"{limit['kind']} {limit['index'] + 1}",
                "side": arc["side"],
                "end_of_arc": key,
                "values": values,
                "spread": max(times) - min(times),
            }
        )
    return rows


def run(ca, case: PathTimingCase, intervals: list[int], progress, refine_factors=()) -> dict:
    from flexbvp.config.schema import Limits

    arm = ChainArm(ca, case.problem)
    # the same problem without torque bounds: how far the bounds cut
    free_case = dataclasses.replace(case, limits=Limits())
    free_direct = PathTimingProblem(ca, arm, free_case, intervals[0])
    start = coarse_start(ca, arm, free_case, progress)
    if start is not None:
        free_direct.start_from(start)
    free = free_direct.solve()
    progress(
        f"without torque bounds, {intervals[0]} intervals: {free['status']}, tf "
        f"{free['t_final']:.9g}, cost {free['cost']:.9g}, peaks "
        f"{np.max(np.abs(free['torque']), axis=1)}"
    )
    unbounded = mesh_record(intervals[0], free, free_direct)
    unbounded["started_from"] = f"the {START_INTERVALS}-interval solution"
    previous = coarse_start(ca, arm, case, progress)
    meshes = []
    points = {}  # per mesh the collocation points' times and the limited quantities there
    for n in intervals:
        started = time.perf_counter()
        direct = PathTimingProblem(ca, arm, case, n)
        build_s = time.perf_counter() - started
        if previous is not None:
            direct.start_from(previous)
        result = direct.solve()
        record = mesh_record(n, result, direct)
        record["build_s"] = build_s
        record["started_from"] = (
            f"the {previous['intervals']}-interval solution"
            if previous is not None
            else f"a rest-to-rest law s = 3 tau^2 - 2 tau^3 in tf = {case.t_final_guess:g} s"
        )
        meshes.append(record)
        points[str(n)] = (result["points_t"], result["limited"])
        arcs = "; ".join(
            (
                f"tau_{limit['index'] + 1}: "
                if limit["kind"] == "torque"
                else f"{limit['kind']} {limit['index'] + 1}: "
            )
            + ", ".join(f"[{a['start']:.5f}, {a['end']:.5f}]" for a in limit["arcs"])
            for limit in record["limits"]
        )
        progress(
            f"{n} intervals: {result['status']}, tf {result['t_final']:.10g}, cost "
            f"{result['cost']:.10g}, {result['iterations']} iterations, "
            f"{result['time_s']:.1f} s; arcs {arcs}"
        )
        previous = dict(result, intervals=n) if result["success"] else None
    out = {"unbounded": unbounded, "meshes": meshes, "finest": previous, "points": points}
    ok = all(m["success"] for m in meshes)
    out["success"] = ok
    if ok and len(meshes) >= 3:
        ratio = meshes[-1]["intervals"] / meshes[-2]["intervals"]
        out["t_final"] = richardson_three([m["t_final"] for m in meshes[-3:]], ratio)
        out["cost"] = richardson_three([m["cost"] for m in meshes[-3:]], ratio)
        out["junctions"] = junction_table(meshes)
    if ok and refine_factors:
        out["refined"] = refine(
            ca, arm, case, out["finest"], meshes[-1], refine_factors, progress, points
        )
    return out


def pairs_with(record: dict, uniform: dict) -> bool:
    """Whether a refined mesh's solution has the uniform mesh's arcs (as many per limit): on
    the finest refinements IPOPT's gap next to a junction can exceed ``ACTIVE_MARGIN`` and
    split an arc, and that mesh's junctions are then not the same junctions."""
    return [len(limit["arcs"]) for limit in record["limits"]] == [
        len(limit["arcs"]) for limit in uniform["limits"]
    ]


def usable_refinements(meshes: list[dict], refined: list[dict]) -> list[dict]:
    """The refinements the junctions are taken from: solved, with the uniform mesh's arcs."""
    return [m for m in refined if m["success"] and pairs_with(m, meshes[-1])]


def junction_table(meshes: list[dict]) -> list[dict]:
    """Each arc's junctions on the finest mesh with their brackets and their change from the
    next coarser mesh (when the arcs pair up)."""
    fine, coarse = meshes[-1], meshes[-2]
    rows = []
    for ours, theirs in zip(fine["limits"], coarse["limits"], strict=True):
        paired = len(ours["arcs"]) == len(theirs["arcs"])
        for k, arc in enumerate(ours["arcs"]):
            change = None
            if paired:
                other = theirs["arcs"][k]
                change = max(abs(arc["start"] - other["start"]), abs(arc["end"] - other["end"]))
            rows.append(
                {
                    "limit": f"{ours['kind']} {ours['index'] + 1}",
                    "side": arc["side"],
                    "start": arc["start"],
                    "end": arc["end"],
                    "start_bracket": arc["start_bracket"],
                    "end_bracket": arc["end_bracket"],
                    "change_from_coarser": change,
                }
            )
    return rows


# ----------------------------------------------------------------------------- output


def reference_document(case: PathTimingCase, outcome: dict, command: str) -> dict:
    import casadi

    how = (
        "benchmarks/direct_casadi.py PathTimingProblem (CasADi + IPOPT, Hermite-Simpson on a "
        "uniform mesh in tau = t/tf, tf a decision variable, s' >= 0 and the torque bounds at "
        "every node and midpoint), written by benchmarks/bench_min_time.py"
    )
    document = {
        "schema_version": SCHEMA_VERSION,
        "about": (
            "Minimum time of the paper's arm at rest to rest along x = 2 cos(2 s) under torque "
            "bounds, by the independent direct method with free final time. " + how + "."
        ),
        "casadi": casadi.__version__,
        "python": platform.python_version(),
        "command": command,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "problem": problem_text(case),
        "case": {
            "path": list(case.path),
            "R": float(case.problem.objective.R[0][0]),
            "R_s": case.weight_s,
            "time_weight": case.time_weight,
            "t_final_range": list(case.t_final_range),
            "t_final_guess": case.t_final_guess,
            "torque": list(case.problem.limits.torque),
            "joint_velocity": (
                None
                if case.problem.limits.joint_velocity is None
                else list(case.problem.limits.joint_velocity)
            ),
            "s_dot": list(case.s_dot),
        },
        "bound_from": {
            "unbounded_peak_torque": outcome["unbounded"]["max_abs_torque"],
            "unbounded_t_final": outcome["unbounded"]["t_final"],
            "unbounded_cost": outcome["unbounded"]["cost"],
            "source": f"the same problem without torque bounds, "
            f"{outcome['unbounded']['intervals']} intervals, by " + how,
        },
        "unbounded": outcome["unbounded"],
        "meshes": outcome["meshes"],
        "success": outcome["success"],
    }
    if "t_final" in outcome:
        intervals = [m["intervals"] for m in outcome["meshes"][-3:]]
        source = (
            f"Richardson extrapolation over {intervals} intervals with the order observed from "
            "the three (error: the larger of the correction and the last change), " + how
        )
        document["t_final"] = dict(outcome["t_final"], source=source)
        document["cost"] = dict(outcome["cost"], source=source)
        finest = outcome["meshes"][-1]
        document.update(junction_fields(outcome["meshes"], outcome.get("refined", [])))
        document["peak_torque"] = {
            "values": finest["max_abs_torque"],
            "source": f"largest |tau_i| over the collocation points, {finest['intervals']} "
            "intervals, " + how,
        }
        document["s_dot_binds_inside"] = {
            "value": finest["s_dot"]["binds_inside"],
            "min_inside": finest["s_dot"]["min_inside"],
            "arcs": finest["s_dot"]["arcs"],
            "source": f"collocation points inside (0, tf) with s' within {S_DOT_MARGIN:g} 1/s "
            f"of 0, {finest['intervals']} intervals, each junction extrapolated from the two "
            "points off the arc, within their bracket",
        }
    return document


def junction_fields(meshes: list[dict], refined: list[dict]) -> dict:
    """The reference's junction entries from the mesh records: ``junctions`` (from the finest
    usable refinement, else the finest uniform mesh), and with refinements
    ``junctions_uniform``, ``refined_meshes`` (each marked whether it is used) and
    ``junction_convergence``."""
    how = "benchmarks/direct_casadi.py PathTimingProblem (CasADi + IPOPT, Hermite-Simpson)"
    finest = meshes[-1]
    rule = (
        f"collocation points within {ACTIVE_MARGIN:g} of the bound's size are on an arc, "
        "each junction where the torque reaches its bound: a least-squares line through "
        f"the margins of the points off the arc between {JUNCTION_FIT_RANGE[0]:g} and "
        f"{JUNCTION_FIT_RANGE[1]:g} of the bound's size (at least two) extrapolated to "
        "zero (bracket: the last point on and the first off); "
    )
    uniform = {
        "arcs": junction_table(meshes),
        "step": finest["largest_step"],
        "source": f"the {finest['intervals']}-interval solution: "
        + rule
        + "change_from_coarser: against the next coarser mesh, "
        + how,
    }
    usable = usable_refinements(meshes, refined)
    if not usable:
        return {"junctions": uniform}
    for record in refined:
        record["used"] = any(record is m for m in usable)
    last = usable[-1]
    left_out = [m for m in refined if not m["used"]]
    return {
        "junctions_uniform": uniform,
        "refined_meshes": refined,
        "junction_convergence": junction_convergence(meshes, usable),
        "junctions": {
            "arcs": junction_table(meshes + usable),
            "step": last["local_step"],
            "source": f"the {finest['intervals']}-interval uniform mesh with each of its "
            f"intervals within {REFINE_WINDOW} intervals of an interior junction split into "
            f"{last['factor']} ({last['intervals']} intervals, step "
            f"{last['local_step']:.2e} s at the junctions), started from the coarser "
            "refinements in turn: "
            + rule
            + "change_from_coarser: against the previous refinement; "
            "junction_convergence: every mesh's value, its spread from the finest uniform mesh "
            "on; "
            + (
                "left out: "
                + ", ".join(
                    f"x{m['factor']} ({'arcs split' if m['success'] else m['status']})"
                    for m in left_out
                )
                + " (on an arc next to a junction IPOPT's gap, its barrier parameter over the "
                "point's multiplier, grows as the step shrinks); "
                if left_out
                else ""
            )
            + how,
        },
    }


def refresh_junctions(document: dict, command: str) -> dict:
    """``document`` with its junction entries made again from its own mesh records (no solve),
    and a note of the command that did it."""
    if "refined_meshes" not in document:
        return document
    document.update(junction_fields(document["meshes"], document["refined_meshes"]))
    document["junctions_refreshed"] = {
        "command": command,
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "what": "the junction entries made again from the mesh records above, no solve",
    }
    return document


def _s_dot_text(s_dot: dict) -> str:
    if not s_dot["binds_inside"]:
        return f"no (min {s_dot['min_inside']:.3g})"
    return "yes: " + _arcs(s_dot)


def _arcs(limit: dict) -> str:
    return ", ".join(f"[{a['start']:.5f}, {a['end']:.5f}]" for a in limit["arcs"]) or "none"


def markdown(document: dict) -> str:
    import casadi

    lines = [
        "# Minimum time along the paper's path under torque bounds (direct method)",
        "",
        f"`{document['command']}`, {document['date']}."
        + (
            f" Junction entries made again from the mesh records (no solve): "
            f"`{document['junctions_refreshed']['command']}`, "
            f"{document['junctions_refreshed']['date']}."
            if "junctions_refreshed" in document
            else ""
        ),
        "",
        f"Python {platform.python_version()}, casadi {casadi.__version__} (IPOPT, MUMPS), numpy "
        f"{np.__version__}. `benchmarks/direct_casadi.py`'s `PathTimingProblem`: Hermite-Simpson "
        "on a uniform mesh in tau = t / tf with tf a decision variable, s' >= 0 and the torque "
        "bounds at every node and midpoint, IPOPT tol 1e-10. Each problem first on "
        f"{START_INTERVALS} intervals from a rest-to-rest timing law, the coarsest mesh from "
        "that solution, each finer one from the previous mesh's. Arcs: collocation points within "
        f"{ACTIVE_MARGIN:g} of the bound's size; junctions where the torque reaches its bound, "
        "a line through the points off the arc between "
        f"{JUNCTION_FIT_RANGE[0]:g} and {JUNCTION_FIT_RANGE[1]:g} of the bound's size "
        "extrapolated to zero. Richardson over the three finest uniform meshes with the order "
        "they show; where the changes alternate in sign there is no order, the finest value "
        "stands and its error is the largest change.",
        "",
        "The problem (in the problem file's fields for a path in s):",
        "",
        "```yaml",
        document["problem"].rstrip(),
        "```",
        "",
        "| mesh | torque bounds | status | iterations | IPOPT time | tf (s) | cost | "
        "R int(u^2 + v^2) | peak abs(tau) (N m) | arcs of tau_1 (s) | arcs of tau_2 (s) | "
        "s' >= 0 binds inside | end residual |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    rows = [(document["unbounded"], "none")]
    rows += [(m, "yes") for m in document["meshes"]]
    rows += [(m, "yes") for m in document.get("refined_meshes", [])]
    for mesh, bounded in rows:
        arcs = {
            limit["index"]: _arcs(limit) for limit in mesh["limits"] if limit["kind"] == "torque"
        }
        residual = max(abs(v) for v in mesh["end_state"].values())
        name = str(mesh["intervals"])
        if "factor" in mesh:
            name += f" ({mesh['base_intervals']} x{mesh['factor']} near the junctions"
            name += ")" if mesh.get("used", True) else "; left out: its arcs split)"
        lines.append(
            f"| {name} | {bounded} | {mesh['status']} | {mesh['iterations']} | "
            f"{mesh['time_s']:.1f} s | {mesh['t_final']:.10f} | {mesh['cost']:.10f} | "
            f"{mesh['control_integral']:.8f} | "
            + ", ".join(f"{v:.6g}" for v in mesh["max_abs_torque"])
            + f" | {arcs.get(0, '')} | {arcs.get(1, '')} | "
            f"{_s_dot_text(mesh['s_dot'])} | {residual:.1e} |"
        )
    state_arcs = [
        (mesh, limit)
        for mesh, _ in rows
        for limit in mesh["limits"]
        if limit["kind"] != "torque" and limit["arcs"]
    ]
    if state_arcs:
        lines += ["", "| mesh | state limit | arcs (s) |", "|---|---|---|"]
        lines += [
            f"| {mesh['intervals']} | {limit['kind']} {limit['index'] + 1} | {_arcs(limit)} |"
            for mesh, limit in state_arcs
        ]
    if "t_final" in document:
        lines += [
            "",
            "| quantity | Richardson (finest if no order) | error estimate | observed order | "
            "meshes |",
            "|---|---|---|---|---|",
        ]
        for key in ("t_final", "cost"):
            entry = document[key]
            order = "" if entry["order"] is None else f"{entry['order']:.2f}"
            lines.append(
                f"| {key} | {entry['value']:.10f} | {entry['error']:.1e} | {order} | "
                + ", ".join(f"{v:.10f}" for v in entry["values"])
                + " |"
            )
        if "junction_convergence" in document:
            lines += junction_convergence_lines(document)
        lines += [
            "",
            f"Junctions on the finest mesh (step {document['junctions']['step']:.2e} s at the "
            "junctions), with their brackets and the change from the next coarser mesh:",
            "",
            "| limit | side | start (s) | bracket | end (s) | bracket | change from coarser (s) |",
            "|---|---|---|---|---|---|---|",
        ]
        for arc in document["junctions"]["arcs"]:
            change = arc["change_from_coarser"]
            lines.append(
                f"| {arc['limit']} | {arc['side']} | {arc['start']:.6f} | "
                f"[{arc['start_bracket'][0]:.6f}, "
                f"{arc['start_bracket'][1]:.6f}] | {arc['end']:.6f} | "
                f"[{arc['end_bracket'][0]:.6f}, {arc['end_bracket'][1]:.6f}] | "
                f"{'' if change is None else f'{change:.1e}'} |"
            )
    lines.append("")
    return "\n".join(lines)


def junction_convergence_lines(document: dict) -> list[str]:
    """The convergence table of the interior junctions over the uniform and refined meshes."""
    rows = document["junction_convergence"]
    meshes = rows[0]["values"]
    refined = document["refined_meshes"][0]
    lines = [
        "",
        f"Junctions inside (0, tf) on every mesh (s): the uniform ones, then the finest uniform "
        f"mesh with each of its intervals within {refined['window']} intervals of a junction "
        "split into 2, 4, ... (each started from the previous; a refinement whose arcs split "
        "is left out); the step is the mesh's at the junctions, the change (in parentheses) "
        "the one from the previous column. The discretisation's error at a junction falls with "
        "the step there, but IPOPT's gap on an arc next to a junction (its barrier parameter "
        "over the point's multiplier, which scales with the step) grows, and on the finest "
        "refinements it reaches the points the line is fitted to: the spread of the estimates "
        "from the finest uniform mesh on is the junction's uncertainty.",
        "",
        "| limit | side | end of arc | "
        + " | ".join(f"{m['intervals']} ({m['mesh']}, step {m['step']:.2e})" for m in meshes)
        + " | spread from the finest uniform mesh on |",
        "|---|---|---|" + "---|" * (len(meshes) + 1),
    ]
    for row in rows:
        cells = [
            f"{v['time']:.7f}" + (f" ({v['change']:+.1e})" if "change" in v else "")
            for v in row["values"]
        ]
        lines.append(
            f"| {row['limit']} | {row['side']} | {row['end_of_arc']} | "
            + " | ".join(cells)
            + f" | {row['spread']:.1e} |"
        )
    return lines


def _numbers(parser, text: str, what: str, count: int | None = None) -> list[float | None]:
    try:
        values = [None if v.strip() == "null" else float(v) for v in text.split(",")]
    except ValueError:
        parser.error(f"{what} must be comma-separated numbers (got {text!r})")
    if count is not None and len(values) != count:
        parser.error(f"{what} needs {count} values (got {text!r})")
    return values


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--intervals", default=",".join(map(str, DEFAULT_INTERVALS)))
    parser.add_argument(
        "--refine",
        default="",
        help="factors (e.g. 2,4,8,16): after the uniform meshes, the finest one with its "
        f"intervals within {REFINE_WINDOW} of an interior junction split that many times, "
        "for the junctions' convergence",
    )
    parser.add_argument("--R", type=float, default=DEFAULT_R, help="R = R_s")
    parser.add_argument("--torque", default=",".join(f"{t:g}" for t in DEFAULT_TORQUE))
    parser.add_argument("--t-final-range", default=",".join(f"{t:g}" for t in DEFAULT_RANGE))
    parser.add_argument("--t-final-guess", type=float, default=DEFAULT_GUESS)
    parser.add_argument(
        "--state-target",
        type=float,
        default=None,
        help="with --indirect: end the smoothing under a state limit at this eps instead of "
        "flexbvp.search.smoothing_end.EPS_STATE_TARGET (a measurement)",
    )
    parser.add_argument(
        "--joint-velocity",
        default=None,
        help="also |theta_dot_i| <= w_i (rad/s), one per joint, null for none (e.g. null,8): a "
        "state limit; with --indirect, added to the example's limits",
    )
    parser.add_argument(
        "--output", default=None, help=f"markdown file to write (default {RESULTS.name})"
    )
    parser.add_argument("--reference", default=str(REFERENCE), help="JSON reference file")
    parser.add_argument("--trajectory", default=None, help="also save the finest solution (.npz)")
    parser.add_argument(
        "--points",
        default=None,
        help="also save every mesh's collocation times and limited quantities (.npz)",
    )
    parser.add_argument(
        "--refresh-junctions",
        action="store_true",
        help="no solves: make the reference file's junction entries again from its mesh "
        "records, then write the markdown report",
    )
    parser.add_argument(
        "--report-only",
        action="store_true",
        help="no solves: write the markdown report of the reference file as it is",
    )
    parser.add_argument(
        "--indirect",
        action="store_true",
        help="solve the example by flexbvp and compare it with the reference file "
        "(default output min_time.md)",
    )
    args = parser.parse_args(argv)
    rates = (
        None
        if args.joint_velocity is None
        else tuple(_numbers(parser, args.joint_velocity, "--joint-velocity", 2))
    )
    if args.indirect:
        import min_time_indirect

        return min_time_indirect.main(
            args.output or min_time_indirect.RESULTS, args.reference, rates, argv, args.state_target
        )
    args.output = args.output or str(RESULTS)
    if args.refresh_junctions:
        document = json.loads(Path(args.reference).read_text(encoding="utf-8"))
        document = refresh_junctions(document, command_line("bench_min_time.py", argv))
        Path(args.reference).write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
        write_report(markdown(document), args.output, lambda m: print(m, file=sys.stderr))
        return 0
    if args.report_only:
        document = json.loads(Path(args.reference).read_text(encoding="utf-8"))
        write_report(markdown(document), args.output, lambda m: print(m, file=sys.stderr))
        return 0
    intervals = [int(v) for v in _numbers(parser, args.intervals, "--intervals")]
    if len(intervals) < 3 or intervals != sorted(intervals) or min(intervals) < 2:
        parser.error("--intervals needs at least three increasing mesh sizes")
    factors = [int(v) for v in _numbers(parser, args.refine, "--refine")] if args.refine else []
    if factors != sorted(set(factors)) or any(f < 2 for f in factors):
        parser.error("--refine needs increasing factors of at least 2")
    torque = _numbers(parser, args.torque, "--torque", 2)
    t_range = _numbers(parser, args.t_final_range, "--t-final-range", 2)
    if not 0 < t_range[0] <= t_range[1]:
        parser.error("--t-final-range needs 0 < a <= b")
    if not args.R > 0:
        parser.error("--R must be > 0")
    ca = _require_casadi("bench_min_time.py")

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    case = minimum_time_case(args.R, tuple(torque), tuple(t_range), args.t_final_guess, rates)
    outcome = run(ca, case, intervals, progress, factors)
    if args.trajectory and outcome["finest"] is not None:
        finest = outcome["finest"]
        keys = ("t", "theta", "theta_dot", "phi", "phi_dot", "s", "s_dot", "u", "points_t")
        np.savez(args.trajectory, torque=finest["torque"], **{k: finest[k] for k in keys})
    if args.points:
        arrays = {}
        for label, (times, limited) in outcome["points"].items():
            arrays[f"t_{label}"], arrays[f"limited_{label}"] = times, limited
        np.savez(args.points, **arrays)
    command = command_line("bench_min_time.py", argv)
    document = reference_document(case, outcome, command)
    reference = Path(args.reference)
    reference.parent.mkdir(parents=True, exist_ok=True)
    reference.write_text(json.dumps(document, indent=1) + "\n", encoding="utf-8")
    progress(f"reference values written to {reference}")
    write_report(markdown(document), args.output, progress)
    return 0 if outcome["success"] else 1


if __name__ == "__main__":
    sys.exit(main())
