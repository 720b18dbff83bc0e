"""Where a bound on problem 1's joint-2 torque (the flexible link's joint) stops being feasible.

Oracles, each independent of flexbvp's planners:

- the torque-free elbow, integrated: with ``tau_2`` affine in the control at a given state,
  ``tau_2(x, u) = a(x) + b(x) u``, the motion along the task with ``tau_2 = 0`` is the reduced
  dynamics ``x' = f(t, x, u)`` with ``u = -a(x) / b(x)``, integrated by SciPy's DOP853 from the
  problem's start. ``b = d tau_2 / du`` is small along it (0.03 to 0.26 N m per rad/s^2:
  the shoulder's acceleration barely moves the elbow's torque), so ``u = -a / b`` is a law of
  high gain, and the motion runs away in finite time: ``|u|`` passes 1e3 rad/s^2 at about
  t = 1.51 s and 1e6 about a hundredth of a second later, before tf = 2 s (which is why
  integrating it takes minutes without a stop: the step size falls without end). So
  ``|tau_2| <= 0`` admits no plan, unlike ``tau_1 = 0`` (the same integration reaches tf, so
  every positive joint-1 bound is feasible: tests/test_torque_edge.py);
- CasADi + IPOPT (the ``bench`` extra, benchmarks/direct_casadi.py), Hermite-Simpson on 200
  graded intervals from the unconstrained optimum: a plan keeps ``|tau_2| <= 0.19`` N m at
  every node and midpoint, while IPOPT finds the problem locally infeasible at 0.18 N m and
  below (benchmarks/results/joint2_edge.md, ``python benchmarks/bench_joint2_edge.py``). That
  plan keeps the bound at its collocation points only: its control alternates between them (up
  to 2135 rad/s^2), and the motion it drives reaches 2.87 N m between them
  (benchmarks/results/joint2_limits.md, "At 0.2 N m"; docs/solver.md, "Why the search does not
  reach 0.2 N m on the elbow"), so it says where that mesh's plans end, not the arm's.
"""

from __future__ import annotations

import dataclasses
import json
import os
import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from flexbvp import load_example, solve
from flexbvp.config.schema import Limits
from flexbvp.planner import build

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "benchmarks"))
from unactuated_motion import zero_torque_control  # noqa: E402

T_FINAL = 2.0
#: |u| beyond these (rad/s^2) count as the torque-free motion's breakdown: the unconstrained
#: optimum's control is of order 10 rad/s^2 at most (its boundary layer at t = 0).
RUNAWAY = (1e3, 1e6)


@pytest.fixture(scope="module")
def planning():
    return build(load_example("paper-deflection"))


def _torque_free_motion(planning, joint):
    """The motion along the task with ``tau_joint = 0`` (the control of
    ``benchmarks/unactuated_motion.py``), integrated until ``|u|`` exceeds :data:`RUNAWAY` or
    ``tf``."""
    ocp = planning.ocp

    def control(t, x):
        return zero_torque_control(planning, joint, t, x)

    def rhs(t, x):
        u = np.array([[control(t, x)]])
        return ocp.state_derivative(np.atleast_1d(t), x.reshape(-1, 1), u)[:, 0]

    def first(t, x):
        return RUNAWAY[0] - abs(control(t, x))

    def second(t, x):
        return RUNAWAY[1] - abs(control(t, x))

    second.terminal = True
    return solve_ivp(
        rhs,
        (0.0, T_FINAL),
        ocp.x0,
        method="DOP853",
        rtol=1e-9,
        atol=1e-12,
        events=(first, second),
    )


def test_the_torque_free_elbow_meets_an_impasse_point_before_the_final_time(planning):
    motion = _torque_free_motion(planning, joint=1)
    assert motion.status == 1, motion.message  # the runaway ended it, not tf
    (t_thousand,), (t_million,) = motion.t_events
    # a blow-up in finite time: the control grows a thousandfold in a few hundredths of a second
    assert 1.50 < t_thousand < t_million < 1.53
    (x_end,) = motion.y_events[1]
    assert np.all(np.isfinite(x_end))


# ------------------------------------------------------------------ a bound above the edge
FEASIBLE = 0.19  # N m: kept at IPOPT's collocation points (module docstring: not along its motion)
CASADI_INTERVALS = 200


def test_casadi_keeps_the_bound_at_its_collocation_points_just_above_its_edge():
    # the independent method: Hermite-Simpson in CasADi + IPOPT (the bench extra), started
    # from its own unconstrained optimum
    ca = pytest.importorskip("casadi")
    from direct_casadi import ChainArm, DirectProblem

    problem = load_example("paper-deflection")
    arm = ChainArm(ca, problem)
    free = DirectProblem(ca, arm, problem, CASADI_INTERVALS, full_model=True)
    assert free.solve()["success"]
    start = [free.opti.debug.value(v) for v in free.vars]
    limited = dataclasses.replace(problem, limits=Limits(torque=(None, FEASIBLE)))
    direct = DirectProblem(ca, arm, limited, CASADI_INTERVALS)
    for variable, value in zip(direct.vars, start, strict=True):
        direct.opti.set_initial(variable, value)
    result = direct.solve()
    assert result["success"], result["status"]
    torque = result["torque"][1]  # every node and midpoint
    assert np.max(np.abs(torque)) <= FEASIBLE * (1 + 1e-7)
    # the bound binds: the plan rides it (the unconstrained one peaks at 0.926 N m)
    assert np.max(np.abs(torque)) == pytest.approx(FEASIBLE, rel=1e-6)


# ------------------------------------------------- the limited search on the elbow's bounds
# References: the direct method of benchmarks/direct_casadi.py (CasADi + IPOPT, Hermite-Simpson
# on 800 and 1600 graded intervals, Richardson extrapolated; 1600 and 3200 at 0.25 N m, whose
# cost changed by 3e-6 between 800 and 1600, and 3200 and 6400 at 0.215 N m, whose cost changed
# by 1.4e-8 between 1600 and 3200 and 9.9e-10 between 3200 and 6400), cases p1-torque2-B of
# tests/data/limits_reference.json, written by benchmarks/bench_limits.py.
REFERENCE = Path(__file__).resolve().parent / "data" / "limits_reference.json"
LONG = os.environ.get("FLEXBVP_LONG_TESTS") == "1"


#: Arcs (by their place in time) whose junctions are not checked to the direct mesh's step,
#: only for overlap: arcs on which the bound's multiplier stays near zero, so the torque keeps
#: a margin of 1e-7 to 3e-6 of the bound's size at eps = 1e-7 and the smoothed junctions move
#: slowly with eps (0.3 N m: the first arc's junctions 8e-3 s and 5e-3 s outside the direct
#: method's, whose Hermite-Simpson nodes sit on the bound there and its midpoints off it; the
#: second's 2.0e-3 s against a largest step of 1.9e-3 s). 0.25 N m: the first arc, whose start
#: the direct method does not settle: 0.1137 s on 400 and 800 intervals, 0.1154 s on 1600,
#: 0.1167 s on 3200, where its plan grazes the bound in a string of one-point arcs (flexbvp's
#: 0.1136 s; the arc's end and the other four arcs' junctions agree to the finest step).
#: 0.215 N m: the last arc (about 1.63 to 1.67 s), where flexbvp's torque keeps a margin of
#: 2.9e-6 N m at eps = 1e-7 (on the other five arcs 2e-9 to 9e-8 N m) and the direct method's
#: 3200-interval plan grazes the bound in a string of one-point arcs (1.639 to 1.666 s, against
#: flexbvp's 1.634 to 1.673 s) and the 6400-interval one, the reference's finest, stays off it
#: by more than its active tolerance (1e-6 of the bound): such an arc need not be among the
#: finest plan's; the other five arcs' junctions agree to the finest step.
WEAKLY_ACTIVE = {0.3: (0, 1), 0.25: (0,), 0.215: (5,)}


def _reference(bound):
    return json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"][f"p1-torque2-{bound:g}"]


def _direct_arcs(case):
    """The finest direct mesh's active arcs of ``tau_2``, those that share an end merged (next
    to some arcs the Hermite-Simpson plan has its nodes on the bound and its midpoints just off
    it, which the reference lists as arcs of one point each)."""
    (limit,) = case["limits_finest"]
    merged = []
    for arc in limit["arcs"]:
        if merged and arc["start"] == merged[-1]["end"]:
            merged[-1] = {**merged[-1], "end": arc["end"], "end_bracket": arc["end_bracket"]}
        else:
            merged.append(dict(arc))
    return merged


def _solved(bound):
    problem = dataclasses.replace(
        load_example("paper-deflection"), limits=Limits(torque=(None, bound))
    )
    return solve(problem)


def _check_against_the_direct_method(solution, bound):
    from flexbvp.limits.activity import limit_activity
    from flexbvp.search.limited import EPS_TARGET

    case = _reference(bound)
    assert solution.success, solution.message
    # the smoothing driven to its end
    assert solution.smoothing["reached"] == EPS_TARGET
    # within the bound to round-off at every node and on the uniform samples
    for points in (solution.evaluate(solution.mesh), solution.samples):
        assert np.max(np.abs(points["tau"][1])) <= bound * (1 + 1e-12)
    assert solution.cost["total"] == pytest.approx(case["cost"], rel=1e-5)
    # the arcs: each junction (where tau_2 reaches its bound) within the finest direct mesh's
    # largest step of the direct method's
    (activity,) = [entry for entry in limit_activity(solution) if entry.kind == "torque"]
    arcs = [interval for interval in activity.intervals if not interval.touch]
    direct = _direct_arcs(case)
    step = case["meshes"][-1]["largest_step"]
    weak = WEAKLY_ACTIVE.get(bound, ())
    if len(direct) == len(arcs) - len(weak):  # the finest plan just off the bound on those
        arcs, weak = [arc for k, arc in enumerate(arcs) if k not in weak], ()
    assert len(arcs) == len(direct)
    for k, (interval, arc) in enumerate(zip(arcs, direct, strict=True)):
        if k in weak:  # the same arc, overlapping the direct method's
            assert interval.start_at_bound < arc["end"] and arc["start"] < interval.end_at_bound
            continue
        assert abs(interval.start_at_bound - arc["start"]) <= step
        assert abs(interval.end_at_bound - arc["end"]) <= step


@pytest.mark.parametrize("bound", [0.5, 0.3, 0.25, 0.215])
def test_an_elbow_bound_converges_on_the_direct_methods_optimum(bound):
    # 0.3 and 0.25 N m: the elbow's torque stops depending on the control (its coefficient
    # crosses zero) inside an active arc, where the barrier's gap is a small difference of
    # large torque terms; formed in double, its round-off put a floor under the polish that
    # 0.25 N m did not pass (docs/solver.md, "The elbow's torque").
    # 0.215 N m, just below where the walk in the limits stalls (0.2157 N m): the indirect
    # solve from the 200-interval direct plan ran out of its node budget, and the search
    # ended with exit 1 before its direct start was refined to 400 intervals, from which the
    # indirect solve converges (docs/solver.md, "0.215 N m: the refined direct start")
    _check_against_the_direct_method(_solved(bound), bound)


def test_the_cli_at_a_quarter_newton_metre_converges(tmp_path):
    # as a user would: the example, its limit changed to |tau_2| <= 0.25 N m, flexbvp solve.
    # Before the limited torque was formed in long double, the search reached eps's target at
    # the loose tolerance and the polish to tol failed on the barrier's round-off: exit 1
    if not LONG:
        pytest.skip("about a minute of processor time (FLEXBVP_LONG_TESTS=1)")
    import csv
    import subprocess

    import yaml

    text = subprocess.run(
        [sys.executable, "-m", "flexbvp", "example", "paper-deflection-torque-limited"],
        check=True,
        capture_output=True,
        text=True,
    ).stdout
    document = yaml.safe_load(text)
    document["limits"] = {"torque": [None, 0.25]}
    path = tmp_path / "p.yaml"
    path.write_text(yaml.safe_dump(document), encoding="utf-8")
    out = tmp_path / "out"
    command = [sys.executable, "-m", "flexbvp", "solve", str(path), "-o", str(out), "--no-plots"]
    done = subprocess.run(command, capture_output=True, text=True, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is True
    with (out / "trajectory.csv").open(encoding="utf-8") as handle:
        torque = [float(row["tau_2"]) for row in csv.DictReader(handle)]
    assert max(abs(value) for value in torque) <= 0.25 * (1 + 1e-12)
