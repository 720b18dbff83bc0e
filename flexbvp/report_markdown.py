"""``report.md``: a run's output folder explained in one page a person can read.

The numbers are the ones of ``summary.json`` (the same :class:`~flexbvp.solution.Solution`
properties), laid out for reading: the problem in brief, the metrics, what the solver did, the
warnings a user must see and the figures, linked relatively so that the folder can be moved or
published as it is.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ._version import __version__
from .limits.activity import ACTIVE_RTOL, limit_activity

__all__ = ["write_report_markdown"]

_OBJECTIVES = {
    "deflection": "minimum elastic deflection, Q = diag(0, 0, C, 0) (eq. 14)",
    "joint_velocity": "minimum joint velocity, Q = diag(0, C, 0, 0) (eq. 15)",
    "custom": "custom Q",
    "time": "minimum time, Q = 0",
}
# figure file -> caption, in reading order (plots.FIGURES names them; the captions say what
# the paper's corresponding figure is)
_FIGURES = {
    "tracking_error.png": (
        "Tracking error: distance of the tip from the prescribed path (the paper's Figs. 2 and 5)."
    ),
    "tip_deflection.png": (
        "Elastic deflection of the tip and of each flexible link's end (Figs. 3 and 6)."
    ),
    "configurations.png": (
        "Configurations along the path, flexible links in their deflected shape (Fig. 4)."
    ),
    "joints.png": "Joint angles and velocities.",
    "control_torques.png": (
        "Control u (accelerations of the redundant joints) and joint torques (eq. 1)."
    ),
    "costates.png": "Costates λ (eq. 19).",
    "residual_vibration.png": (
        "Tip deflection during the motion and after it, the joints braked at tf (the beam keeps "
        "its momentum)."
    ),
    "animation.gif": "The arm moving along its path.",
}


def _g(value, digits: int = 6) -> str:
    if value is None:
        return "–"
    value = float(value)
    if math.isnan(value):
        return "nan"
    return f"{value:.{digits}g}"


def _vector(values) -> str:
    return "[" + ", ".join(_g(v) for v in values) + "]"


def _matrix(matrix) -> str:
    a = np.atleast_2d(np.asarray(matrix, dtype=float))
    if a.size == 1:
        return _g(a.item(), 4)
    if np.allclose(a, np.diag(np.diag(a))):
        d = np.diag(a)
        if np.allclose(d, 1.0):
            return "I"
        return "diag" + _vector(d)
    return "[" + "; ".join(" ".join(_g(v, 4) for v in row) for row in a) + "]"


def _table(header: list[str], rows: list[list[str]], align: str | None = None) -> list[str]:
    align = align or "l" + "r" * (len(header) - 1)
    rule = "|" + "|".join("---:" if a == "r" else "---" for a in align) + "|"
    lines = ["| " + " | ".join(header) + " |", rule]
    lines += [
        "| " + " | ".join(str(cell).replace("|", "\\|") for cell in row) + " |" for row in rows
    ]
    return lines + [""]


def _problem_section(solution) -> list[str]:
    problem = solution.problem
    arm = solution.arm
    task = problem.task
    lines = ["## Problem", ""]
    n, r = arm.num_joints, arm.num_elastic
    s = task.dimension
    lines.append(
        f"Planar arm of {n} link(s), {r} elastic coordinate(s); the tip follows {s} coordinate(s), "
        f"so the arm is redundant by {n - s}. Gravity {_g(problem.robot.gravity)} m/s² along −y"
        f"{' (horizontal plane)' if problem.robot.gravity == 0 else ''}."
    )
    lines.append("")
    rows = []
    for index, (link, props) in enumerate(
        zip(problem.robot.links, arm.properties, strict=True), start=1
    ):
        if props.flexible:
            kind = f"flexible, {props.num_elastic} {link.discretization}"
            detail = f"E = {_g(link.youngs_modulus, 4)} Pa, I = {_g(link.second_moment, 4)} m⁴"
            frequencies = ", ".join(_g(w, 4) for w in props.natural_frequencies)
        else:
            kind, detail, frequencies = "rigid", "", "–"
        rows.append(
            [str(index), kind, _g(props.length), _g(props.mass, 4), detail or "–", frequencies]
        )
    lines += _table(
        ["link", "kind", "length (m)", "mass (kg)", "stiffness", "natural frequencies (rad/s)"],
        rows,
        "llrrll",
    )
    payload = problem.robot.payload
    if payload.mass or payload.inertia:
        lines += [f"Payload at the tip: {_g(payload.mass)} kg, {_g(payload.inertia)} kg·m².", ""]
    on_path = task.path_parameter == "s"
    variable = "s" if on_path else "t"
    path = ", ".join(
        f"{coordinate}({variable}) = {expression.source}" for coordinate, expression in task.tip
    )
    redundant = ", ".join(str(j) for j in task.redundant_joints)
    initial = problem.initial
    span = (
        f"for 0 ≤ s ≤ 1, the timing law s(t) planned on 0 ≤ t ≤ {_g(solution.t_final)} s"
        if on_path
        else f"for 0 ≤ t ≤ {_g(task.t_final)} s"
    )
    lines += [
        f"- **Task**: {path} {span}, on the {task.tip_point} tip"
        f" ({'eq. 6' if task.tip_point == 'rigid' else 'deflected tip'});"
        f" control u = acceleration of joint(s) {redundant}"
        f"{' and s̈ of the path' if on_path else ''}.",
        *_final_time_lines(solution),
        f"- **Initial state**: θ(0) = {_vector(initial.theta)} rad,"
        f" θ̇(0) = {_vector(initial.theta_dot)} rad/s, Φ(0) = {_vector(initial.phi)} m,"
        f" Φ̇(0) = {_vector(initial.phi_dot)} m/s (consistency: {initial.consistency}).",
    ]
    projection = solution.projection
    if projection is not None and projection.changed:
        lines.append(f"- **Projected start**: {projection.describe()}.")
    fixed = [
        (name, getattr(problem.final, name)) for name in ("theta", "theta_dot", "phi", "phi_dot")
    ]
    fixed = [(name, value) for name, value in fixed if value is not None]
    if fixed:
        lines.append(
            "- **Final state fixed**: "
            + ", ".join(f"{name}(tf) = {_vector(value)}" for name, value in fixed)
            + "."
        )
    lines += [_objective_line(solution), ""]
    return lines


def _objective_line(solution) -> str:
    objective = solution.problem.objective
    R = np.asarray(objective.R, dtype=float) * solution.R_scale
    w = float(getattr(objective, "time_weight", 0.0))
    if objective.kind == "time":
        weight = ""
    elif objective.C is not None:
        weight = f"C = {_matrix(objective.C)}, "
    else:
        weight = f"Q = {_matrix(objective.Q)}, "
    kind = _OBJECTIVES.get(objective.kind, objective.kind)
    line = f"- **Objective**: {kind}; {weight}R = {_matrix(R)}"
    if solution.problem.task.path_parameter != "s":
        return line + "; cost J = ∫ (xᵀQx + uᵀRu) dt (eq. 13)."
    R_s = solution.ocp.R[-1, -1] * solution.R_scale
    cost = "∫ (xᵀQx + uᵀRu + R_s s̈²) dt"
    cost = f"w·tf + {cost}, w = {_g(w)}" if w > 0 else cost
    return line + f", R_s = {_g(R_s, 4)}; cost {cost}."


def _final_time_lines(solution) -> list[str]:
    """tf on a tip path in s: given, or free in its range (inside it, or at a bound)."""
    task = solution.problem.task
    if not task.t_final_free:
        return []
    low, high = task.t_final_range
    record = solution.free_time or {}
    bound, slope = record.get("bound"), record.get("stationarity")
    if bound is None:
        where = (
            f"inside the range: the transversality H(tf) + w = 0 holds (w + H(tf) = {_g(slope, 3)})"
        )
    else:
        sign = "≥ 0" if bound == "lower" else "≤ 0"
        where = (
            f"**at the {bound} bound of the range**: the optimum lies beyond it"
            f" (w + H(tf) = {_g(slope, 4)}, {sign}: the bound's KKT condition)"
        )
    return [
        f"- **Final time**: free in [{_g(low)}, {_g(high)}] s (first guess {_g(task.t_final)} s);"
        f" tf = {_g(solution.t_final, 8)} s, {where}."
    ]


def _metrics_section(solution) -> list[str]:
    cost, metrics = solution.cost, solution.metrics
    share = 100 * cost["control"] / cost["total"] if cost["total"] > 0 else float("nan")
    rows = [
        ["cost J = ∫F dt", _g(cost["total"])],
        ["state term ∫xᵀQx dt", _g(cost["state"])],
        ["control term ∫uᵀRu dt", f"{_g(cost['control'])} ({_g(share, 3)} % of J)"],
        ["J1 = ∫ΦᵀΦ dt (m²·s)", _g(metrics["J_deflection"])],
        ["J2 = ∫θ̇ᵀθ̇ dt (rad²/s)", _g(metrics["J_joint_velocity"])],
        ["max tip deflection (m)", _g(metrics["max_tip_deflection"], 4)],
        ["max tracking error (m)", _g(metrics["max_tracking_error"], 3)],
    ]
    rows += [
        [f"max abs τ_{i} (N·m)", _g(v, 4)] for i, v in enumerate(metrics["max_abs_torque"], start=1)
    ]
    rows += _residual_rows(solution)
    return ["## Results", ""] + _table(["quantity", "value"], rows)


_LIMIT_KINDS = {
    "torque": "torque",
    "joint_velocity": "joint velocity",
    "joint_angle": "joint angle",
    "acceleration": "control (acceleration)",
    "tip_deflection": "tip deflection",
}


def _bound_text(entry) -> str:
    ends = ["−∞" if not np.isfinite(entry.lo) else _g(entry.lo, 4),
            "∞" if not np.isfinite(entry.hi) else _g(entry.hi, 4)]  # fmt: skip
    return f"[{ends[0]}, {ends[1]}]"


def _interval_text(interval, *, at_bound: bool) -> str:
    """An active interval: an arc between its junctions where the value reaches its bound
    (``at_bound``) or where its margin is the active tolerance, or a touch at its time."""
    side = "lower" if interval.side == "lower" else "upper"
    if interval.touch:
        return f"touch at {_g(interval.time, 6)} s ({side})"
    start, end = (
        (interval.start_at_bound, interval.end_at_bound)
        if at_bound
        else (interval.start, interval.end)
    )
    return f"{_g(start, 6)}–{_g(end, 6)} s ({side})"


def _intervals_text(entry, *, at_bound: bool) -> str:
    return "; ".join(_interval_text(i, at_bound=at_bound) for i in entry.intervals) or "never"


def _limits_section(solution) -> list[str]:
    """Per bounded item: the bound, the values reached, the violation and the active arcs
    (flexbvp.limits.activity, as summary.json["limits"])."""
    if not solution.problem.limits.any:
        return []
    activity = limit_activity(solution)
    rows = []
    for entry in activity:
        owner = "link" if entry.kind == "tip_deflection" else "joint"
        violation = _g(entry.violation, 3)
        if entry.violated:
            violation = f"**{violation}** ({_g(100 * entry.violation / entry.size, 3)} %)"
        rows.append(
            [
                f"{_LIMIT_KINDS[entry.kind]} `{entry.name}` ({owner} {entry.number})",
                f"{_bound_text(entry)} {entry.unit}",
                f"{_g(entry.smallest, 4)} … {_g(entry.largest, 4)}",
                violation,
                _g(entry.violation_at_nodes, 3),
                _intervals_text(entry, at_bound=True),
                _intervals_text(entry, at_bound=False),
            ]
        )
    lines = ["## Limits", ""]
    violated = [entry for entry in activity if entry.violated]
    if violated:
        names = ", ".join(
            f"`{entry.name}` by {_g(entry.violation, 3)} {entry.unit}" for entry in violated
        )
        lines += [f"**The plan violates {len(violated)} of its {len(activity)} limit(s)**: "
                  f"{names}.", ""]  # fmt: skip
    else:
        lines += [f"The plan keeps all {len(activity)} limit(s).", ""]
    header = ["limit", "bound", "reached (min … max)", "largest violation", "at mesh nodes",
              "active: junctions at the bound", "active: within tolerance"]  # fmt: skip
    lines += _table(header, rows, "llrrrll")
    tolerance = _g(100 * ACTIVE_RTOL)
    lines += [
        "Active: an arc, or a touch at one instant (summary.json, `limits`). *Junctions at the "
        "bound*: where the value reaches its bound, extrapolated from its margin outside the "
        "arc (`start_at_bound`, `end_at_bound`), the estimate of the junction times. *Within "
        f"tolerance*: where the value is within {tolerance} % of the bound's size of the bound "
        "(`start`, `end`), located on the solution's interpolant between mesh nodes; an arc's "
        "ends there lie outside its junctions by about that tolerance over the rate at which "
        "the value leaves its bound.",
        "",
    ]
    smoothing = getattr(solution, "smoothing", None)
    lines += _smoothing_lines(smoothing)
    lines += _plan_lines((smoothing or {}).get("plan"))
    return lines


#: What the plan written is, by ``summary.json["limits"]["plan"]["kind"]`` (docs/outputs.md).
_PLAN_KINDS = {
    "least-violating": "the optimum at the least-violating limits (a constrained extremal)",
    "asked": "the optimum at the asked limits, found from the direct method's plan within them",
    "tightest-reached": "the plan at the tightest limits the continuation reached",
    "least-violating-direct": "the direct method's least-violating plan, with its own controls "
    "(not a constrained extremal: the indirect solve from it did not converge)",
    "asked-direct": "the direct method's plan within the asked limits, with its own controls "
    "(not a constrained extremal: the indirect solve from it did not converge)",
}


#: How the least-violating limits were found, by ``summary.json["limits"]["plan"]["sense"]``.
_PLAN_SENSES = {
    "least-peak": "least-peak sense: each limit left relaxed to the least bound a plan keeps",
    "l1": "l1 sense: the least total excess over the limits",
}


def _plan_lines(plan) -> list[str]:
    """Which plan a solve that could not reach the asked limits by its continuation wrote."""
    if not isinstance(plan, dict):
        return []
    kind = str(plan.get("kind"))
    text = f"Plan written: {_PLAN_KINDS.get(kind, kind)}"
    sense = _PLAN_SENSES.get(str(plan.get("sense")))
    if sense and kind.startswith("least-violating"):
        text += f" ({sense})"
    if plan.get("nodes"):
        text += f", on {plan['nodes']} nodes of the trapezoidal transcription"
    return [text + ".", ""]


def _smoothing_lines(smoothing) -> list[str]:
    """The smoothing of the limits by the solve, when it had one (a direct plan had none)."""
    if not smoothing or "parameter" not in smoothing:
        return []
    reached, target = smoothing.get("reached"), smoothing.get("target")
    text = (
        f"Smoothing of the limits: {smoothing.get('parameter', 'parameter')} from "
        f"{_g(smoothing.get('start'), 3)} to {_g(reached, 3)} in {smoothing.get('steps', '–')} "
        f"step(s), target {_g(target, 3)}"
    )
    if reached is None or target is None or not math.isclose(reached, target, rel_tol=1e-9):
        text += " — **not driven to its end: the result does not solve the limited problem**"
    return [text + ".", ""]


def _residual_rows(solution) -> list[list[str]]:
    """The vibration left after tf (flexbvp.model.free_vibration), when the arm has a flexible
    link and a window was asked for."""
    residual, metrics = solution.residual, solution.metrics
    rows = [["energy at tf, elastic + kinetic (J)", _g(metrics["residual_energy"], 4)]]
    if residual is not None and residual.t.size:
        periods = residual.t[-1] / residual.period
        rows.insert(
            0,
            [
                f"residual vibration: largest tip deflection in {_g(periods, 3)} periods "
                f"({_g(residual.t[-1], 4)} s) after tf, joints braked at tf (m)",
                _g(metrics["residual_vibration"], 4),
            ],
        )
    return rows


def _solver_section(solution) -> list[str]:
    stats = solution.stats
    lines = ["## Solver", ""]
    lines += _table(
        ["method", "time (s)", "nodes", "iterations", "max residual", "continuation steps"],
        [
            [
                stats.method,
                _g(stats.time_s, 3),
                str(stats.nodes),
                str(stats.iterations),
                _g(stats.max_residual, 3),
                str(stats.continuation_steps),
            ]
        ],
        "lrrrrr",
    )
    if stats.fallback:
        lines += [f"Fallback: {stats.fallback}", ""]
    check = solution.second_order.describe()
    lines += [f"{check[0].upper()}{check[1:]}.", ""]
    lines += _extremals_table(solution.extremals)
    if stats.steps:
        R = np.asarray(solution.problem.objective.R, dtype=float)
        rows = []
        for k, step in enumerate(stats.steps, start=1):
            scale = step.get("R_scale")
            weight = _matrix(R * scale) if scale is not None else "–"
            if step.get("phase") == "homotopy":  # a step in the fields, at the requested R
                fields = ", ".join(f"{k} = {_g(v, 4)}" for k, v in step.get("fields", {}).items())
                weight = f"s = {_g(step.get('s'), 4)}: {fields}"
            rows.append(
                [
                    str(k),
                    _g(scale, 4),
                    weight,
                    "yes" if step.get("success") else "no",
                    str(step.get("nodes", "–")),
                    str(step.get("iterations", "–")),
                    _g(step.get("time_s"), 3),
                    str(step.get("message", "")),
                ]
            )
        lines += ["Continuation (each step starts from the previous one):", ""]
        lines += _table(
            ["step", "R scale", "R", "converged", "nodes", "iterations", "time (s)", "message"],
            rows,
            "rrrlrrrl",
        )
    return lines


def _extremals_table(extremals: list[dict]) -> list[str]:
    """Every distinct extremal the search found, the returned one marked."""
    if not extremals:
        return []
    rows = [
        [
            str(k),
            _g(e["cost"]),
            _g(e["J_deflection"]),
            _g(e["J_joint_velocity"]),
            e["second_order"],
            e["how"],
            "**returned**" if e["chosen"] else "",
        ]
        for k, e in enumerate(extremals, start=1)
    ]
    lines = ["Extremals found (distinct solutions of the necessary conditions):", ""]
    lines += _table(["#", "cost", "J1", "J2", "second order", "found by", ""], rows, "rrrrlll")
    return lines


def _figures_section(folder: Path) -> list[str]:
    figures = folder / "figures"
    present = [(name, caption) for name, caption in _FIGURES.items() if (figures / name).is_file()]
    if not present:
        return []
    lines = ["## Figures", ""]
    for name, caption in present:
        alt = name.rsplit(".", 1)[0].replace("_", " ")
        lines += [f"![{alt}](figures/{name})", "", f"*{caption}*", ""]
    return lines


def write_report_markdown(solution, folder) -> Path:
    """Write ``report.md`` into a run's output folder.

    Figures are linked (relatively, ``figures/<name>``) only when they are already in
    ``folder/figures``, so call this after the figures are drawn.

    Parameters
    ----------
    solution : flexbvp.solution.Solution
    folder : path-like
        The (staging) output folder.

    Returns
    -------
    Path
        The file written.
    """
    folder = Path(folder)
    state = "converged" if solution.success else "did **not** converge"
    lines = [
        f"# {solution.problem.name}",
        "",
        f"flexbvp {__version__}: the solver ({solution.stats.method}) {state}: {solution.message}",
        "",
    ]
    lines += _problem_section(solution)
    lines += _metrics_section(solution)
    lines += _limits_section(solution)
    warnings = solution.warnings
    lines += ["## Warnings", ""]
    lines += [f"- {warning}" for warning in warnings] if warnings else ["None."]
    lines.append("")
    if solution.notes:
        lines += ["## Notes", ""] + [f"- {note}" for note in solution.notes] + [""]
    lines += _solver_section(solution)
    lines += _figures_section(folder)
    path = folder / "report.md"
    path.write_text("\n".join(lines).rstrip() + "\n", encoding="utf-8")
    return path
