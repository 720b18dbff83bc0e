"""The minimum-time example by flexbvp, against the direct method's reference:
``python benchmarks/bench_min_time.py --indirect [--output FILE.md] [--reference FILE.json]
[--joint-velocity W1,W2]``.

``flexbvp example minimum-time`` (the paper's arm at rest to rest along ``x = 2 cos(2 s)``
under ``|tau| <= (80, 5)`` N m, ``R = R_s = 1e-4``) solved by ``flexbvp.solve`` as the problem
file asks; the model is built first, outside the timed region (a warm code cache loads it). The
report (default ``benchmarks/results/min_time.md``): ``t_final``, the cost and its parts, the
nodes, the solves of each phase of the search, the path speed's record, the end state, the
peak torques and the active arcs, each beside the reference
(``tests/data/min_time_reference.json``, written by ``bench_min_time.py`` from the direct
method) with the difference relative to ``t_final``; the wall time and the processor time of
the solve (this process's and its children's). ``--joint-velocity`` adds ``|theta_dot_i| <= w_i``
to the example's limits (a state limit; its reference made by ``bench_min_time.py`` with the
same option); its arcs are reported beside the torques'. ``--state-target EPS`` ends the
smoothing under a state limit at ``EPS`` instead of
``flexbvp.search.smoothing_end.EPS_STATE_TARGET`` (a measurement of where it should end:
docs/solver.md,
"The timing law"). The report gives each limit's share of the smoothed cost (``int eps cost_scale
b dt``: the state limits' penalties one by one, the torque barriers together, the rest).

Two junctions per arc end, both by ``flexbvp.limits.activity``: where the margin to the bound
reaches ``ACTIVE_RTOL`` = 1e-3 of its size (the ends of the active interval, ``start``,
``end``), and where the torque reaches its bound (``start_at_bound``, ``end_at_bound``: the
margin outside the arc extrapolated to zero, the reference's own rule; the barrier keeps a
standoff on the arc, so the margin never reaches zero). The first lies outside the second by
about 1e-3 of the bound over the rate at which the torque leaves it; the table shows both.
"""

from __future__ import annotations

import dataclasses
import json
import platform
import resource
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
RESULTS = HERE / "results" / "min_time.md"
REFERENCE = HERE.parent / "tests" / "data" / "min_time_reference.json"


def _processor_time() -> float:
    """This process's and its finished children's user and system time (s)."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    children = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def measure(
    progress,
    rates=None,
    command: str = "python benchmarks/bench_min_time.py --indirect",
    state_target: float | None = None,
) -> dict:
    """Solve the example (with ``|theta_dot_i| <= rates[i]`` too when given) and gather the
    report's figures."""
    from flexbvp import solve
    from flexbvp.examples import load_example
    from flexbvp.limits.activity import ACTIVE_RTOL, limit_activity
    from flexbvp.planner import build

    if state_target is not None:
        import flexbvp.search.smoothing_end as smoothing_end

        smoothing_end.EPS_STATE_TARGET = float(state_target)
    problem = load_example("minimum-time")
    if rates is not None:
        problem = dataclasses.replace(
            problem, limits=dataclasses.replace(problem.limits, joint_velocity=tuple(rates))
        )
    planning = build(problem)  # the model and its code: set-up, not timed
    wall, processor = time.perf_counter(), _processor_time()
    solution = solve(problem, planning=planning, progress=progress)
    wall, processor = time.perf_counter() - wall, _processor_time() - processor
    end = solution.evaluate(np.array([solution.t_final]))
    arcs = []
    for entry in limit_activity(solution):
        if entry.kind not in ("torque", "joint_velocity"):
            continue
        for interval in entry.intervals:
            arcs.append(
                {
                    "limit": f"{entry.kind} {entry.number}",
                    "side": interval.side,
                    "kind": "touch" if interval.touch else "arc",
                    "start": interval.start,
                    "end": interval.end,
                    "start_at_bound": interval.start_at_bound,
                    "end_at_bound": interval.end_at_bound,
                }
            )
    return {
        "command": command,
        "limits": problem.to_dict().get("limits"),
        "date": time.strftime("%Y-%m-%d %H:%M UTC", time.gmtime()),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "success": bool(solution.success),
        "status": int(solution.status),
        "message": solution.message,
        "t_final": solution.t_final,
        "cost": dict(solution.cost),
        "nodes": int(solution.stats.nodes),
        "solves": int(solution.stats.continuation_steps),
        "iterations": int(solution.stats.iterations),
        "phases": (solution.free_time or {}).get("phases", []),
        "path_speed": (solution.free_time or {}).get("path_speed"),
        "smoothing": solution.smoothing,
        "end_state": {
            name: float(np.max(np.abs(end[name]))) for name in ("theta_dot", "phi", "phi_dot")
        }
        | {"s_dot": float(end["s_dot"][0, 0]), "s_minus_1": float(end["s"][0, 0] - 1.0)},
        "peak_torque": [float(v) for v in np.max(np.abs(solution.samples["tau"]), axis=1)],
        "active_rtol": ACTIVE_RTOL,
        "arcs": arcs,
        "shares": barrier_shares(solution),
        "wall_s": wall,
        "processor_s": processor,
    }


def barrier_shares(solution) -> dict[str, float]:
    """``{limit: int eps cost_scale b dt}`` on the solution's mesh: each state limit's penalty
    (it depends on the state alone), and the torque barriers together (the rest of the total:
    the torque law minimises over all of them at once)."""
    from flexbvp.ocp.costs import integrate_on_mesh

    ocp = solution.ocp
    if not getattr(ocp, "items", ()):
        return {}

    def share(limited) -> float:
        values = integrate_on_mesh(
            solution.mesh, solution.y, lambda t, y: limited.barrier_cost(t, y, 1.0)[None, :]
        )
        return float(values[0])

    shares = {item.label: share(ocp.at(items=(item,))) for item in ocp.state_items}
    if ocp.control_items:
        shares["torque barriers"] = share(ocp) - sum(shares.values())
    return shares


def _relative(value: float, reference: float, scale: float) -> str:
    return f"{(value - reference) / scale:+.2e}"


def markdown(found: dict, reference: dict) -> str:
    tf_ref = reference["t_final"]["value"]
    cost_ref = reference["cost"]["value"]
    tf = found["t_final"]
    meshes = ", ".join(str(m["intervals"]) for m in reference["meshes"][-3:])
    junctions = reference["junctions"]
    refined = [mesh for mesh in reference.get("refined_meshes", []) if mesh.get("used")]
    junction_mesh = (
        f"{refined[-1]['intervals']} intervals, the {refined[-1]['base_intervals']}-interval "
        f"mesh refined x{refined[-1]['factor']} around the junctions, step "
        f"{junctions['step']:.2e} s there; their convergence and spread in min_time_direct.md"
        if refined
        else f"{reference['meshes'][-1]['intervals']} intervals"
    )
    lines = [
        "# Minimum time along the paper's path under torque bounds (flexbvp)",
        "",
        f"`{found['command']}`, {found['date']}. Python {found['python']}, numpy "
        f"{found['numpy']}. `flexbvp example minimum-time` solved by `flexbvp.solve` as the "
        "problem file asks (the model built first, not timed), against the direct method's "
        "reference (`tests/data/min_time_reference.json`, `bench_min_time.py`: CasADi, "
        f"Hermite-Simpson, tf and the cost by Richardson over {meshes} intervals; "
        "[min_time_direct.md](min_time_direct.md)).",
        "",
        f"Limits: `{json.dumps(found['limits'])}`.",
        "",
        f"Solve: {'converged' if found['success'] else 'FAILED'} (status {found['status']}): "
        f"{found['message']}",
        "",
        f"Wall time {found['wall_s']:.1f} s, processor time {found['processor_s']:.1f} s "
        "(this process and its children; the wall time depends on the machine's load, the "
        f"processor time much less); {found['solves']} solves, {found['iterations']} Newton "
        f"iterations, {found['nodes']} nodes at the end.",
        "",
        "| quantity | flexbvp | direct method | difference | relative |",
        "|---|---|---|---|---|",
        f"| t_final (s) | {tf:.8f} | {tf_ref:.8f} "
        f"(error estimate {reference['t_final']['error']:.1e}) | {tf - tf_ref:+.2e} | "
        f"{_relative(tf, tf_ref, tf_ref)} |",
        f"| cost (tf + R int(u^2 + v^2)) | {found['cost']['total']:.8f} | {cost_ref:.8f} | "
        f"{found['cost']['total'] - cost_ref:+.2e} | "
        f"{_relative(found['cost']['total'], cost_ref, cost_ref)} |",
        "| peak abs(tau) (N m) | "
        + ", ".join(f"{v:.7g}" for v in found["peak_torque"])
        + " | "
        + ", ".join(f"{v:.7g}" for v in reference["peak_torque"]["values"])
        + " | | |",
        "",
        "Active arcs (`flexbvp.limits.activity`): flexbvp's ends of each active interval "
        "(margin 1e-3 of the bound's size) and its junctions where the torque reaches its "
        "bound (the margin outside the arc extrapolated to zero), against the direct method's "
        "(the torque reaching its bound, extrapolated from the points off the arc, "
        f"{junction_mesh}); differences relative to the reference's t_final.",
        "",
        "| limit | side | end | flexbvp (1e-3 rule) | flexbvp (at the bound) | direct | "
        "difference / tf (1e-3 rule) | difference / tf (at the bound) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    expected = reference["junctions"]["arcs"]
    for mine, theirs in zip(found["arcs"], expected, strict=False):
        for end in ("start", "end"):
            lines.append(
                f"| {mine['limit']} | {mine['side']} | {end} | {mine[end]:.7f} | "
                f"{mine[end + '_at_bound']:.7f} | {theirs[end]:.7f} | "
                f"{_relative(mine[end], theirs[end], tf_ref)} | "
                f"{_relative(mine[end + '_at_bound'], theirs[end], tf_ref)} |"
            )
    if len(found["arcs"]) != len(expected):
        lines += ["", f"flexbvp finds {len(found['arcs'])} arcs, the direct method "
                  f"{len(expected)}: " + json.dumps(found["arcs"])]  # fmt: skip
    speed = found["path_speed"] or {}
    smoothing = found["smoothing"] or {}
    cost = found["cost"]["total"]
    lines += [
        "",
        f"Smoothing: eps from {smoothing.get('start')} to {smoothing.get('target')}, reached "
        f"{smoothing.get('reached')}; each limit's share of the smoothed cost (int eps "
        "cost_scale b dt, not in the cost above): "
        + ", ".join(f"{k} {v:.2e} ({v / cost:.1e} of the cost)" for k, v in found["shares"].items())
        + ".",
        "",
        "End state at t_final (largest magnitude): "
        + ", ".join(f"{k} {v:.1e}" for k, v in found["end_state"].items())
        + ".",
        "",
        f"Path speed `s_dot >= 0`: least value {speed.get('min', float('nan')):.3g} 1/s; "
        + (
            "solved with the limit (the plan without it runs backwards)"
            if speed.get("limited")
            else "held without the limit"
        )
        + ".",
        "",
        "Phases of the search:",
        "",
        "| phase | converged | t_final (s) | eps | solves | time (s) |",
        "|---|---|---|---|---|---|",
    ]
    for phase in found["phases"]:
        eps = "" if phase["eps"] is None else f"{phase['eps']:.0e}"
        lines.append(
            f"| {phase['name']} | {'yes' if phase['success'] else 'no'} | "
            f"{phase['t_final']:.7f} | {eps} | {phase['steps']} | {phase['time_s']:.1f} |"
        )
    lines.append("")
    return "\n".join(lines)


def main(
    output: str | Path = RESULTS,
    reference: str | Path = REFERENCE,
    rates=None,
    argv=None,
    state_target: float | None = None,
) -> int:
    from direct_casadi import command_line

    def progress(message: str) -> None:
        print(message, file=sys.stderr, flush=True)

    found = measure(progress, rates, command_line("bench_min_time.py", argv), state_target)
    # read after the solve: the reference as it stands when the comparison is made
    document = json.loads(Path(reference).read_text(encoding="utf-8"))
    text = markdown(found, document)
    output = Path(output)
    output.parent.mkdir(parents=True, exist_ok=True)
    output.write_text(text, encoding="utf-8")
    print(text)
    progress(f"written to {output}")
    return 0 if found["success"] else 1
