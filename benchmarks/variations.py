"""Variations of the paper's problem 1 a user would try, each cross-checked by a direct method.

    python benchmarks/variations.py [--only REGEX] [--timeout S] [--intervals 400,800]
                                    [--output FILE]

(default output: benchmarks/results/variations.md). Each variation is the paper's two-link
deflection problem (``paper-deflection``: R = 1e-6, t_f = 2 s, x = 2 cos(t)) with one thing
changed: a tip payload, damping, another tip path, a task in y, another start, a softer or a
stiffer link 2; the last, ``three-link-xy``, is the arm of the ``three-link`` example (a rigid
link and two flexible ones, two dependent joints) on its x-y circle. For each one:

(a) ``flexbvp.solve(problem)`` with the default settings (``solver.starts: auto``), in a child
    process stopped after ``--timeout`` seconds: success, cost, J1, time, the number of
    extremals and local minima it lists and how it found the one it returned;
(b) the independent CasADi + IPOPT direct transcription of ``benchmarks/direct_casadi.py``
    (Hermite-Simpson, its model checked against flexbvp's at random states for every variation),
    from the naive start (the positions of the ``u = 0`` motion) and from flexbvp's answer, at
    each mesh of ``--intervals``; where the two finest converge, the cost is extrapolated by
    Richardson's rule for the method's order 4 (``J + (J - J_coarse) / 15`` for a mesh ratio of 2).

The table compares flexbvp's cost with the cheaper of the two direct costs: "agree" within
1e-4 relative, "flexbvp cheaper" when the direct method stopped on a dearer minimum, and
"direct cheaper: DEFECT or limitation" when the direct method found a cheaper one than flexbvp
returned (or flexbvp returned none). Needs CasADi (the optional extra ``bench``).
"""

from __future__ import annotations

import argparse
import math
import multiprocessing
import platform
import re
import shlex
import sys
import time
import traceback
from collections.abc import Callable
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "variations.md"
sys.path.insert(0, str(HERE))

from direct_casadi import (  # noqa: E402
    ChainArm,
    DirectProblem,
    _require_casadi,
    graded_mesh,
    write_report,
)

AGREE = 1e-4  # relative cost difference called agreement
# two meshes whose costs differ by more than this (relative) found different minima: the
# discretisation error at N = 400 is below 1e-5 on every variation that converged alike
SAME_MINIMUM = 1e-3
RICHARDSON_ORDER = 4  # Hermite-Simpson's order for the cost


# ----------------------------------------------------------------------------- the variations


def _payload(document: dict) -> None:
    document["robot"]["payload"] = {"mass": 0.05, "inertia": 1e-4}


def _payload_at_R(value: float) -> Callable[[dict], None]:
    def edit(document: dict) -> None:
        _payload(document)
        document["objective"]["R"] = value

    return edit


def _damping(document: dict) -> None:
    for link in document["robot"]["links"]:
        link["joint_damping"] = 0.1
    document["robot"]["links"][1]["damping_ratio"] = 0.05


def _path(expression: str) -> Callable[[dict], None]:
    def edit(document: dict) -> None:
        document["task"]["tip"] = {"x": expression}

    return edit


def _y_task(document: dict) -> None:
    # the start theta = (pi/3, 0.27) puts the tip at y = 5.61: the path starts there (theta2
    # projected onto it) and comes down by 2 m, x free
    document["task"]["tip"] = {"y": "5.6 - (1 - cos(pi*t/2))"}


def _start(theta1: float, theta2_guess: float) -> Callable[[dict], None]:
    def edit(document: dict) -> None:
        document["initial"]["theta"] = [theta1, theta2_guess]
        document["initial"]["consistency"] = "project"

    return edit


def _stiffness(factor: float) -> Callable[[dict], None]:
    def edit(document: dict) -> None:
        link = document["robot"]["links"][1]
        link["youngs_modulus"] = factor * float(link["youngs_modulus"])

    return edit


def _three_link_xy(document: dict) -> None:
    """The arm and circle of the ``three-link`` example in place of p1's arm and task, with two
    modes per flexible link, the deflection cost at ``THREE_LINK_R`` and p1's solver settings.

    A rigid link and two flexible strips with a 50 g payload, the tip on a circle of radius
    0.2 m in x and y (joint 1 redundant), from rest on the path and back to rest at t = 4 s.
    """
    from flexbvp import load_example

    arm = load_example("three-link").to_dict()
    for link in arm["robot"]["links"][1:]:
        link["modes"] = 2
    document["robot"], document["task"] = arm["robot"], arm["task"]
    document["initial"] = {"theta": arm["initial"]["theta"], "consistency": "project"}
    document["objective"] = {"kind": "deflection", "C": "identity", "R": THREE_LINK_R}


# R of the three-link row: the paper's 1e-6 is out of reach of flexbvp's default solve in the
# suite's 300 s on a shared 2-core machine (aimed at it, the continuation in R had reached
# 1.5e-4 after 617 s); at 1e-3 it converged in 553 s (benchmarks/README.md).
THREE_LINK_R = 1e-3


def _final_time(value: float) -> Callable[[dict], None]:
    def edit(document: dict) -> None:
        document["task"]["t_final"] = value

    return edit


def _unchanged(document: dict) -> None:
    pass


def _rest_task(R: float, at_rest: bool) -> Callable[[dict], None]:
    """The rest-to-rest example's task (x from 2 to 1.5 m in 4 s) at control weight R, brought
    to rest at t_final or with the paper's free end."""

    def edit(document: dict) -> None:
        document["task"]["t_final"] = 4.0
        document["task"]["tip"] = {"x": "2 - 0.25*(1 - cos(pi*t/4))"}
        document["objective"]["R"] = R
        if at_rest:
            document["final"] = {"theta_dot": [0.0, 0.0], "phi": 0.0, "phi_dot": 0.0}

    return edit


#: name -> (edit of p1's document, what it changes)
VARIATIONS: dict[str, tuple[Callable[[dict], None], str]] = {
    "p1": (_unchanged, "the paper's problem 1 itself"),
    "payload": (_payload, "tip payload 0.05 kg, 1e-4 kg m^2"),
    "payload-R1e-4": (_payload_at_R(1e-4), "the payload at R = 1e-4 (tests/test_search.py)"),
    "damping": (_damping, "joint_damping 0.1 N m s/rad (both joints), damping_ratio 0.05"),
    "path-cosine-dip": (
        _path("2 - 0.25*(1 - cos(pi*t/2))"),
        "x = 2 - 0.25 (1 - cos(pi t / 2))",
    ),
    "path-slow-cosine": (_path("2*cos(0.8*t)"), "x = 2 cos(0.8 t)"),
    "path-swing": (_path("1.8 + 0.2*cos(pi*t)"), "x = 1.8 + 0.2 cos(pi t)"),
    "y-task": (_y_task, "y = 5.6 - (1 - cos(pi t / 2)), x free"),
    "start-theta1-45deg": (_start(math.pi / 4, 0.6), "theta1(0) = pi/4, theta2 projected"),
    "start-theta1-90deg": (_start(math.pi / 2, -0.5), "theta1(0) = pi/2, theta2 projected"),
    "tf-3": (_final_time(3.0), "t_final = 3 s (two local minima, tests/test_search.py)"),
    "link2-0.3E": (_stiffness(0.3), "link 2 Young's modulus x 0.3"),
    "link2-3E": (_stiffness(3.0), "link 2 Young's modulus x 3"),
    "three-link-xy": (
        _three_link_xy,
        "three links (rigid, 2 flexible with 2 modes), 50 g payload, x-y circle from rest, "
        f"R = {THREE_LINK_R:g}",
    ),
    "rest-free-R1e-4": (
        _rest_task(1e-4, False),
        "x = 2 - 0.25 (1 - cos(pi t / 4)), tf = 4 s, R = 1e-4, free end",
    ),
    "rest-to-rest-R1e-4": (
        _rest_task(1e-4, True),
        "the same, at rest at tf (theta_dot, phi, phi_dot = 0)",
    ),
    "rest-free-R1e-6": (_rest_task(1e-6, False), "x as above, tf = 4 s, R = 1e-6, free end"),
    "rest-to-rest-R1e-6": (_rest_task(1e-6, True), "the same, at rest at tf"),
}


def build_problem(name: str):
    """p1 through ``to_dict`` -> the variation's edit -> ``parse_problem`` (validated again)."""
    from flexbvp import load_example, parse_problem

    edit, _ = VARIATIONS[name]
    document = load_example("paper-deflection").to_dict()
    edit(document)
    document["name"] = f"variation-{name}"
    return parse_problem(document, source=f"variations:{name}")


# ----------------------------------------------------------------------------- (a) flexbvp


def _flexbvp_child(name: str, intervals: list[int], connection, verbose: bool) -> None:
    """Solve with the default settings; send a summary and the answer on each direct mesh
    (``verbose``: flexbvp's progress messages on stderr)."""
    try:
        import flexbvp

        problem = build_problem(name)
        started = time.perf_counter()
        solution = flexbvp.solve(
            problem,
            progress=(lambda message: print(f"  {name}: {message}", file=sys.stderr, flush=True))
            if verbose
            else None,
        )
        elapsed = time.perf_counter() - started
        extremals = list(solution.extremals)
        chosen = next((e for e in extremals if e.get("chosen")), None)
        out = {
            "state": "done",
            "success": bool(solution.success),
            "message": str(solution.message),
            "time_s": elapsed,
            "cost": float(solution.cost["total"]),
            "J1": float(solution.metrics["J_deflection"]),
            "extremals": len(extremals),
            "minima": sum(e.get("second_order") == "local minimum" for e in extremals),
            "how": chosen.get("how", "") if chosen else "",
            "second_order": chosen.get("second_order", "") if chosen else "",
            "listed": [
                {k: e.get(k) for k in ("cost", "J_deflection", "second_order", "how")}
                for e in extremals
            ],
            "trajectory": {},
        }
        keys = ("theta", "theta_dot", "phi", "phi_dot", "u")
        tf = float(problem.task.t_final)
        for n in intervals:
            mesh = graded_mesh(tf, n)
            mid = mesh[:-1] + np.diff(mesh) / 2
            out["trajectory"][n] = {
                part: {k: np.asarray(v) for k, v in solution.evaluate(times).items() if k in keys}
                for part, times in (("mesh", mesh), ("mid", mid))
            }
    except Exception as error:  # a crash is an outcome of the row, not of the benchmark
        out = {
            "state": "error",
            "message": f"{type(error).__name__}: {error}",
            "traceback": traceback.format_exc(),
        }
    connection.send(out)
    connection.close()


def run_flexbvp(name: str, intervals: list[int], timeout: float, verbose: bool = False) -> dict:
    context = multiprocessing.get_context("fork")
    receiver, sender = context.Pipe(duplex=False)
    child = context.Process(
        target=_flexbvp_child, args=(name, intervals, sender, verbose), daemon=True
    )
    started = time.perf_counter()
    child.start()
    sender.close()
    out = None
    if receiver.poll(timeout):
        try:
            out = receiver.recv()
        except EOFError:
            out = None
    child.join(5.0)
    if child.is_alive():
        child.terminate()
        child.join()
    if out is None:
        elapsed = time.perf_counter() - started
        timed_out = elapsed >= timeout
        out = {
            "state": "timeout" if timed_out else "error",
            "message": f"no result within {timeout:g} s"
            if timed_out
            else f"child exited {child.exitcode}",
            "time_s": elapsed,
        }
    return out


# ----------------------------------------------------------------------------- (b) direct


def _interpolant(result: dict):
    """A direct solution as a start for another mesh: linear interpolation of its nodes."""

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


def singular_crossings(arm, result: dict) -> int:
    """How often the dependent joints pass a configuration where the task cannot fix them
    (``det dg/dtheta_d = 0``) between two mesh nodes.

    The dependent angles are algebraic variables of the transcription, tied to the task only at
    the nodes and midpoints: they can change branch between two of them at no cost. A motion of
    the arm cannot (their accelerations are unbounded there), so a solution that does is an
    artefact of the mesh.
    """
    rest = np.zeros(arm.n)
    slopes = np.array(
        [
            np.linalg.det(np.atleast_2d(np.array(arm.dependent(t, theta, rest)[1])))
            for t, theta in zip(result["t"], result["theta"].T, strict=True)
        ]
    )
    return int(np.count_nonzero(np.diff(np.sign(slopes)) != 0))


def _mesh_row(arm, n: int, result: dict, answer, started_from: str) -> dict:
    row = {
        "crossings": singular_crossings(arm, result),
        "intervals": n,
        "from": started_from,
        "success": result["success"],
        "status": result["status"],
        "iterations": result["iterations"],
        "time_s": result["time_s"],
        "cost": result["cost"],
        "J1": result["J_deflection"],
        "dependent_0_offset": result["dependent_0_offset"],
    }
    if answer is not None and answer.get("trajectory"):
        mine = answer["trajectory"][n]["mesh"]
        row["theta_diff"] = float(np.max(np.abs(mine["theta"] - result["theta"])))
    return row


def run_direct(ca, arm, problem, intervals: list[int], start: str, answer, timeout: float):
    """Direct solves on each mesh from one start; Richardson over the two finest if both
    converged to the same minimum.

    When a coarser mesh converged to a cheaper minimum than the next finer one (costs apart by
    more than ``SAME_MINIMUM``), the finer mesh is solved again from the coarser solution, and
    the cheaper of its two solutions is kept (both are listed).
    """
    rows, kept = [], []
    for n in intervals:
        direct = DirectProblem(ca, arm, problem, n, max_seconds=timeout)
        if start == "flexbvp":
            traj = answer["trajectory"][n]
            direct.start_from(
                lambda times, traj=traj, n=n: traj["mesh" if times.size == n + 1 else "mid"]
            )
        result = direct.solve()
        row = _mesh_row(arm, n, result, answer, start)
        rows.append(row)
        previous = kept[-1] if kept else None
        if (
            previous is not None
            and previous[0]["success"]
            and not previous[0]["crossings"]
            and (not row["success"] or previous[0]["cost"] < row["cost"] * (1 - SAME_MINIMUM))
        ):
            again = DirectProblem(ca, arm, problem, n, max_seconds=min(timeout, 60.0))
            again.start_from(_interpolant(previous[1]))
            second = again.solve()
            other = _mesh_row(arm, n, second, answer, f"N = {previous[0]['intervals']} solution")
            rows.append(other)
            if other["success"] and (not row["success"] or other["cost"] < row["cost"]):
                row, result = other, second
        kept.append((row, result))
    out = {"start": start, "meshes": rows, "time_s": sum(r["time_s"] for r in rows)}
    # a solution that changes the dependent joints' branch between nodes is not a motion of the arm
    rows = [{**row, "success": row["success"] and not row["crossings"]} for row, _ in kept]
    converged = [r for r in rows if r["success"]]
    if (
        len(rows) >= 2
        and rows[-1]["success"]
        and rows[-2]["success"]
        and abs(rows[-1]["cost"] - rows[-2]["cost"]) <= SAME_MINIMUM * abs(rows[-1]["cost"])
    ):
        fine, coarse = rows[-1], rows[-2]
        ratio = fine["intervals"] / coarse["intervals"]
        factor = ratio**RICHARDSON_ORDER - 1
        out["cost"] = fine["cost"] + (fine["cost"] - coarse["cost"]) / factor
        out["J1"] = fine["J1"] + (fine["J1"] - coarse["J1"]) / factor
        out["extrapolated"] = True
        out["mesh_change"] = abs(fine["cost"] - coarse["cost"]) / abs(fine["cost"])
    elif converged:
        out["cost"], out["J1"] = converged[-1]["cost"], converged[-1]["J1"]
        out["extrapolated"] = False
    else:
        out["cost"] = out["J1"] = None
        out["extrapolated"] = False
    return out


# ----------------------------------------------------------------------------- one row


def run_variation(
    ca, name: str, intervals: list[int], timeout: float, progress, verbose: bool = False
) -> dict:
    from flexbvp.planner import build

    problem = build_problem(name)
    planning = build(problem)  # generates (or loads) this arm's model code outside the timing
    progress(f"{name}: flexbvp (default settings, timeout {timeout:g} s) ...")
    answer = run_flexbvp(name, intervals, timeout, verbose)
    if answer["state"] == "done":
        progress(
            f"{name}: flexbvp {'converged' if answer['success'] else 'FAILED'}, cost "
            f"{answer['cost']:.6g}, {answer['time_s']:.1f} s, {answer['extremals']} extremals, "
            f"{answer['minima']} minima, via {answer['how']!r}"
        )
    else:
        progress(f"{name}: flexbvp {answer['state']}: {answer['message']}")
    arm = ChainArm(ca, problem)
    check = arm.check_against_flexbvp(planning)
    progress(
        f"{name}: CasADi model vs flexbvp: M {check['mass_matrix']:.1e}, d {check['forcing']:.1e},"
        f" xdot {check['xdot']:.1e}, path {check['path']:.1e}"
    )
    usable = answer["state"] == "done" and np.isfinite(answer.get("cost", np.nan))
    directs = {}
    for start in ("naive", "flexbvp"):
        if start == "flexbvp" and not usable:
            continue
        directs[start] = run_direct(
            ca, arm, problem, intervals, start, answer if usable else None, timeout
        )
        d = directs[start]
        progress(
            f"{name}: direct from {start}: "
            + ", ".join(
                f"N {r['intervals']} {'ok' if r['success'] else 'FAILED ' + r['status']} "
                f"{r['cost']:.7g} ({r['iterations']} it, {r['time_s']:.1f} s, "
                f"{r['crossings']} branch changes)"
                for r in d["meshes"]
            )
        )
    return {
        "name": name,
        "description": VARIATIONS[name][1],
        "flexbvp": answer,
        "check": check,
        "direct": directs,
    }


def verdict(row: dict) -> tuple[str, str, float | None]:
    """(verdict, cheaper side, signed relative difference flexbvp vs the best direct cost)."""
    answer = row["flexbvp"]
    costs = [d["cost"] for d in row["direct"].values() if d["cost"] is not None]
    best = min(costs) if costs else None
    flex_ok = answer["state"] == "done" and answer["success"]
    if best is None:
        return ("no direct optimum" if flex_ok else "neither converged"), "", None
    if not flex_ok:
        return "direct cheaper: DEFECT or limitation", "direct (flexbvp none)", None
    relative = (answer["cost"] - best) / abs(best)
    if abs(relative) <= AGREE:
        return "agree", "same", relative
    if relative > 0:
        return "direct cheaper: DEFECT or limitation", "direct", relative
    return "flexbvp cheaper", "flexbvp", relative


# ----------------------------------------------------------------------------- the report


def _cost(value) -> str:
    return "" if value is None or not np.isfinite(value) else f"{value:.7g}"


def _direct_cell(d: dict | None) -> str:
    if d is None:
        return "(no flexbvp answer)"
    notes = [
        f"N {r['intervals']} from {r['from']}: {_cost(r['cost'])}, θ_d changes branch between "
        "nodes (mesh artefact, not used)"
        for r in d["meshes"]
        if r["success"] and r["crossings"]
    ] + [
        f"N {r['intervals']} from {r['from']}: {r['status']}"
        for r in d["meshes"]
        if not r["success"]
    ]
    if d["cost"] is None:
        return "**no**: " + "; ".join(notes)
    text = _cost(d["cost"])
    if not d["extrapolated"]:
        text += " (finest usable mesh, not extrapolated)"
    if notes:
        text += " [" + "; ".join(notes) + "]"
    return text


def _seconds(value) -> str:
    return "" if value is None else f"{value:.1f} s"


def _flexbvp_root() -> str:
    import flexbvp

    root = Path(flexbvp.__file__).resolve().parent.parent
    return "the repository" if root == HERE.parent else str(root)


def report(rows: list[dict], command: str, intervals: list[int], timeout: float) -> str:
    from importlib import metadata

    import casadi

    lines = [
        "# Variations of the paper's problem 1: flexbvp against an independent direct method",
        "",
        f"`{command}`, {time.strftime('%Y-%m-%d %H:%M')}, one solve at a time on a shared "
        "2-core machine.",
        "",
        f"Python {platform.python_version()}, {platform.machine()}, flexbvp "
        f"{metadata.version('flexbvp')} (from `{_flexbvp_root()}`), casadi {casadi.__version__} "
        f"(IPOPT, MUMPS), numpy {np.__version__}.",
        "",
        "Each row is `paper-deflection` (R = 1e-6, t_f = 2 s) with one change, but "
        "three-link-xy: the `three-link` example's arm (two modes per flexible link) and x-y "
        "circle, at the R given. flexbvp: "
        "`flexbvp.solve(problem)` with default settings, in a child process stopped after "
        f"{timeout:g} s. Direct: `benchmarks/direct_casadi.py`'s Hermite-Simpson transcription "
        f"(CasADi + IPOPT, tol 1e-10), N = {', '.join(map(str, intervals))} intervals, from the "
        "naive start (positions of the u = 0 motion) and from flexbvp's answer; the cost is "
        "Richardson-extrapolated (order 4) over the two finest meshes where both converged. "
        f'Verdict: "agree" within {AGREE:g} relative of the cheaper direct cost.',
        "",
        "| variation | change | flexbvp cost | flexbvp J1 | direct cost (naive start) | "
        "direct cost (from flexbvp) | rel. diff. flexbvp vs best direct | cheaper minimum | "
        "flexbvp time | direct time (naive / from flexbvp) | verdict |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        answer = row["flexbvp"]
        decision, side, relative = verdict(row)
        if answer["state"] == "done":
            flex = _cost(answer["cost"]) + ("" if answer["success"] else " (**not converged**)")
            j1 = _cost(answer["J1"])
        else:
            flex, j1 = f"**{answer['state']}**: {answer['message']}", ""
        naive, warm = row["direct"].get("naive"), row["direct"].get("flexbvp")
        lines.append(
            f"| {row['name']} | {row['description']} | {flex} | {j1} | {_direct_cell(naive)} | "
            f"{_direct_cell(warm)} | "
            f"{'' if relative is None else f'{relative:+.2e}'} | {side} | "
            f"{_seconds(answer.get('time_s'))} | {_seconds(naive['time_s'] if naive else None)}"
            f" / {_seconds(warm['time_s'] if warm else None)} | {decision} |"
        )
    lines += [
        "",
        "rel. diff. = (flexbvp cost - cheaper direct cost) / cheaper direct cost. Times: flexbvp's "
        "`solve` (model generation cached beforehand), and the sum of the IPOPT solves over the "
        "meshes (NLP build not included).",
        "",
        "## How flexbvp found its answer",
        "",
        "| variation | success | extremals listed | local minima | returned one: found by | "
        "its second-order verdict | message |",
        "|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        a = row["flexbvp"]
        if a["state"] != "done":
            lines.append(f"| {row['name']} | {a['state']} | | | | | {a['message']} |")
            continue
        lines.append(
            f"| {row['name']} | {'yes' if a['success'] else 'no'} | {a['extremals']} | "
            f"{a['minima']} | {a['how']} | {a['second_order']} | {a['message']} |"
        )
    lines += [
        "",
        "Extremals flexbvp listed (cost, J1, second-order verdict, how found):",
        "",
    ]
    for row in rows:
        a = row["flexbvp"]
        if a["state"] != "done":
            continue
        listed = "; ".join(
            f"{_cost(e['cost'])} (J1 {_cost(e['J_deflection'])}, {e['second_order']}, {e['how']})"
            for e in a["listed"]
        )
        lines.append(f"- {row['name']}: {listed}")
    lines += [
        "",
        "## Direct method, per mesh",
        "",
        "Model check first: the CasADi model (from `link_properties` numbers, payload and damping "
        "terms included) against flexbvp's generated functions at random states on the task, and "
        "the CasADi path with its two derivatives against `task.tip_jets`; largest relative "
        "differences.",
        "",
        "| variation | M(q) | d(q, qd) | reduced xdot | path jets |",
        "|---|---|---|---|---|",
    ]
    for row in rows:
        c = row["check"]
        if c is None:
            continue
        lines.append(
            f"| {row['name']} | {c['mass_matrix']:.1e} | {c['forcing']:.1e} | {c['xdot']:.1e} "
            f"| {c['path']:.1e} |"
        )
    lines += [
        "",
        "| variation | start | N | started from | success | IPOPT iterations | time | cost | J1 | "
        "max abs Δθ to flexbvp (rad) | θ_d(0) − projected start | branch changes of θ_d |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for row in rows:
        for start, d in row["direct"].items():
            for r in d["meshes"]:
                ok = "yes" if r["success"] else f"**no** ({r['status']})"
                diff = f"{r['theta_diff']:.1e}" if "theta_diff" in r else ""
                lines.append(
                    f"| {row['name']} | {start} | {r['intervals']} | {r['from']} | {ok} | "
                    f"{r['iterations']} | "
                    f"{r['time_s']:.2f} s | {r['cost']:.8g} | {_cost(r['J1'])} | "
                    f"{diff} | "
                    f"{r['dependent_0_offset']:.1e} | {r['crossings']} |"
                )
    lines.append("")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", default=None, help="run the variations whose name matches")
    parser.add_argument(
        "--timeout", type=float, default=300.0, help="seconds per flexbvp solve and IPOPT solve"
    )
    parser.add_argument("--intervals", default="400,800", help="comma-separated mesh sizes")
    parser.add_argument("--output", default=str(RESULTS), help="markdown file to write")
    parser.add_argument(
        "--verbose", action="store_true", help="flexbvp's progress messages on stderr"
    )
    args = parser.parse_args(argv)
    ca = _require_casadi()
    try:
        intervals = [int(v) for v in args.intervals.split(",") if v.strip()]
    except ValueError:
        parser.error(f"--intervals must be comma-separated integers (got {args.intervals!r})")
    names = [n for n in VARIATIONS if args.only is None or re.search(args.only, n)]
    if not names:
        parser.error(f"no variation matches {args.only!r}; they are: {', '.join(VARIATIONS)}")

    def progress(message: str) -> None:
        print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)

    rows = []
    for name in names:
        try:
            rows.append(run_variation(ca, name, intervals, args.timeout, progress, args.verbose))
        except Exception as error:  # e.g. the problem is refused: a row, not the end of the run
            progress(f"{name}: {type(error).__name__}: {error}")
            rows.append(
                {
                    "name": name,
                    "description": VARIATIONS[name][1],
                    "flexbvp": {"state": "error", "message": f"{type(error).__name__}: {error}"},
                    "check": None,
                    "direct": {},
                }
            )
    prefix = "PYTHONPATH=. " if _flexbvp_root() == "the repository" else ""
    command = (
        prefix
        + "python benchmarks/variations.py "
        + shlex.join(argv if argv is not None else sys.argv[1:])
    )
    write_report(report(rows, command.strip(), intervals, args.timeout), args.output, progress)
    return 0


if __name__ == "__main__":
    sys.exit(main())
