"""The direct method's path in s with free final time (benchmarks/direct_casadi.py) and the
minimum-time reference it wrote (tests/data/min_time_reference.json).

With CasADi (extra ``bench``), the transcription against problems whose answers are known
another way:

- the task on a path in s, through the chain rule, against the task on the same path written in
  t for a timing law s(t) that is not uniform (two derivations of g'' in CasADi);
- the s-path problem with tf fixed and s = t/tf forced reproduces ``DirectProblem`` on the path
  in t (problem 1 at tf = 2: x = 2 cos(2 s) with s = t/2 is the paper's x = 2 cos(t)) on the
  same mesh, far inside the mesh's discretisation error;
- the free-tf machinery on the double integrator x'' = u from rest at d to rest at 0: with cost
  w tf + int u^2/2 the optimum tf = (18 d^2 / w)^(1/4), cost 4/3 w tf (closed form; u is linear
  so Hermite-Simpson is exact); the minimum time under |u| <= 1, tf = 2 sqrt(d) (bang-bang,
  switch at tf/2); a lower bound on tf that binds when the optimum lies below it;
- the minimum-time case on a small mesh: the torque bounds hold at every collocation point and
  bind, s' >= 0 holds, the motion ends at rest, and tf lies within the small mesh's
  discretisation error of the reference (which the benchmark computed on finer meshes).

Without CasADi: the reference file's layout and its extrapolated numbers recomputed from the raw
ones it records.
"""

from __future__ import annotations

import json
import math
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
REFERENCE = ROOT / "tests" / "data" / "min_time_reference.json"
sys.path.insert(0, str(ROOT / "benchmarks"))

import bench_min_time  # noqa: E402  (the benchmarks folder is not a package)


def relaxed(bound: float) -> float:
    """The bound as IPOPT holds it (``bound_relax_factor`` 1e-8), twice that for round-off."""
    return abs(bound) + 2e-8 * max(1.0, abs(bound))


@pytest.fixture(scope="module")
def reference() -> dict:
    return json.loads(REFERENCE.read_text(encoding="utf-8"))


# ----------------------------------------------------------------------------- the reference file


def test_reference_file_has_the_layout_bench_min_time_writes(reference):
    assert reference["schema_version"] == bench_min_time.SCHEMA_VERSION
    assert reference["success"]
    for key in ("t_final", "cost", "junctions", "peak_torque", "s_dot_binds_inside"):
        assert "source" in reference[key], key
    intervals = [mesh["intervals"] for mesh in reference["meshes"]]
    assert intervals == sorted(intervals) and len(intervals) >= 3
    for mesh in reference["meshes"]:
        assert mesh["status"] == "Solve_Succeeded"
    assert {"value", "min_inside", "arcs"} <= set(reference["s_dot_binds_inside"])
    case = reference["case"]
    assert case["path"] == ["2*cos(2*s)"] and case["R"] == case["R_s"]
    assert case["t_final_range"] == [0.5, 10.0] and case["s_dot"] == [0.0, 0.0]


def test_reference_values_are_the_richardson_extrapolation_of_the_meshes_recorded(reference):
    meshes = reference["meshes"][-3:]
    ratio = meshes[2]["intervals"] / meshes[1]["intervals"]
    for key in ("t_final", "cost"):
        values = [mesh[key] for mesh in meshes]
        entry = reference[key]
        assert entry["values"] == values
        d1, d2 = values[0] - values[1], values[1] - values[2]
        if entry["order"] is None:
            assert entry["value"] == values[2]
            continue
        order = math.log(d1 / d2) / math.log(ratio)
        assert entry["order"] == pytest.approx(order, rel=1e-12)
        extrapolated = values[2] + (values[2] - values[1]) / (ratio**order - 1)
        assert entry["value"] == pytest.approx(extrapolated, rel=1e-14)
        assert entry["error"] == pytest.approx(max(abs(extrapolated - values[2]), abs(d2)))
        # the indirect solver is to agree with tf to 1e-4 (tests/test_minimum_time.py): the
        # reference must be well finer
        assert entry["error"] < 1e-4 / 4 * entry["value"], key


def test_reference_bounds_cut_the_unbounded_optimum_and_bind_on_arcs(reference):
    bounds = reference["case"]["torque"]
    peaks = reference["bound_from"]["unbounded_peak_torque"]
    assert all(bound < peak for bound, peak in zip(bounds, peaks, strict=True))
    finest = reference["meshes"][-1]
    for limit in finest["limits"]:
        bound = bounds[limit["index"]]
        assert limit["bound"] == [-bound, bound]
        assert limit["max_violation"] <= relaxed(bound) - bound
        assert limit["arcs"], limit["index"]
    # bounded, the motion is slower than without the bounds
    assert reference["t_final"]["value"] > reference["bound_from"]["unbounded_t_final"]
    residuals = finest["end_state"].values()
    assert max(abs(v) for v in residuals) < 1e-8


def test_reference_junctions_lie_within_a_step_of_their_brackets(reference):
    # the bracket: the last collocation point on the arc and the first off it. The junction is
    # fitted to points further off, and may lie among the arc's last points (kept off the bound
    # by IPOPT's gap), but not a step beyond them
    step = reference["junctions"]["step"]
    for arc in reference["junctions"]["arcs"]:
        assert arc["start"] <= arc["end"]
        for key in ("start", "end"):
            lo, hi = arc[f"{key}_bracket"]
            assert hi - lo <= step * (1 + 1e-12)
            assert lo - step <= arc[key] <= hi + step
        assert arc["change_from_coarser"] is not None and arc["change_from_coarser"] < 2 * step


def test_reference_junctions_converge_as_the_mesh_is_refined_around_them(reference):
    # each interior junction on the uniform meshes and the refinements around the junctions:
    # the step there halves from column to column, and the last change must be well below the
    # 1e-4 of tf to which the indirect solver is to agree (as tf's error estimate is)
    tf = reference["t_final"]["value"]
    rows = reference["junction_convergence"]
    assert len(rows) == 5  # tau_1's arc runs to tf: its start; tau_2's two arcs: both ends
    # the junctions come from the finest refinement that has the uniform mesh's arcs
    used = [mesh for mesh in reference["refined_meshes"] if mesh["used"]]
    finest = used[-1]
    assert finest["success"] and finest["junctions_in_windows"]
    assert reference["junctions"]["step"] == finest["local_step"]
    for mesh in reference["refined_meshes"]:
        if not mesh["used"]:
            assert mesh["factor"] > finest["factor"]  # only the finest may split an arc
    for row in rows:
        values = row["values"]
        steps = [v["step"] for v in values]
        assert steps == sorted(steps, reverse=True)
        assert values[-1]["intervals"] == finest["intervals"]
        assert abs(values[-1]["change"]) < 1e-4 / 4 * tf, row
        # the reference's junction is the finest refinement's
        arc = next(
            a
            for a in reference["junctions"]["arcs"]
            if a["limit"] == row["limit"] and a["side"] == row["side"]
        )
        assert arc[row["end_of_arc"]] == values[-1]["time"]


# ----------------------------------------------------------------------------- with CasADi


@pytest.fixture(scope="module")
def casadi():
    return pytest.importorskip("casadi")


def test_casadi_path_in_s_refuses_t(casadi):
    from direct_casadi import casadi_path

    s = casadi.SX.sym("s")
    assert float(casadi.substitute(casadi_path(casadi, "2*cos(2*s)", s, "s"), s, 0.5)) == (
        pytest.approx(2 * math.cos(1.0))
    )
    with pytest.raises(ValueError, match="unknown name 't'"):
        casadi_path(casadi, "2*cos(2*s) + t", s, "s")


def test_path_in_s_by_the_chain_rule_is_the_path_in_t_of_the_same_motion(casadi):
    """X(s(t)) with s = t^2/8 written as a path of t (CasADi differentiates it in t) against
    the path of s with s' = t/4, s'' = 1/4 (``path_in_s``'s chain rule): g, g', theta'',
    Phi'' and tau agree at random states."""
    from direct_casadi import ChainArm

    from flexbvp import load_example, parse_problem

    document = load_example("paper-deflection").to_dict()
    document["task"]["tip"] = {"x": "2*cos(2*(t**2/8))"}
    problem = parse_problem(document, source="paper-deflection on x = 2 cos(t^2/4)")
    arm = ChainArm(casadi, problem)
    in_s = arm.path_in_s(["2*cos(2*s)"])
    rng = np.random.default_rng(3)
    for _ in range(20):
        t = rng.uniform(0.0, 2.0)
        s, s_dot, v = t**2 / 8, t / 4, 1 / 4
        q, qd, u = rng.uniform(-1, 1, 4), rng.uniform(-1, 1, 4), rng.uniform(-5, 5, 1)
        expected = [*arm.constraint(t, q[:2], qd[:2]), *arm.accelerations(t, q, qd, u)]
        expected.append(arm.torques(t, q, qd, u))
        mine = [*in_s.constraint(s, s_dot, q[:2], qd[:2])]
        mine += [*in_s.accelerations(s, s_dot, v, q, qd, u), in_s.torques(s, s_dot, v, q, qd, u)]
        for a, b in zip(mine, expected, strict=True):
            np.testing.assert_allclose(np.array(a), np.array(b), rtol=1e-12, atol=1e-11)


def test_s_path_with_uniform_timing_reproduces_the_t_path_direct_problem(casadi):
    from direct_casadi import GRADING, ChainArm, DirectProblem, PathTimingCase, PathTimingProblem

    from flexbvp import load_example

    problem = load_example("paper-deflection")  # x = 2 cos(t), tf = 2
    arm = ChainArm(casadi, problem)
    intervals = 40
    in_t = DirectProblem(casadi, arm, problem, intervals).solve()
    case = PathTimingCase.from_problem(
        problem,
        path=("2*cos(2*s)",),
        t_final_range=(2.0, 2.0),
        time_weight=0.0,
        minimum_time=False,
        R_s=1e-6,
    )
    in_s = PathTimingProblem(
        casadi, arm, case, intervals, grading=GRADING, prescribed_timing=True
    ).solve()
    assert in_t["success"] and in_s["success"]
    assert in_s["t_final"] == pytest.approx(2.0, rel=1e-14)
    np.testing.assert_allclose(in_s["s"], in_s["t"] / 2, rtol=0, atol=1e-12)
    # the same NLP: agreement to IPOPT's tolerance, while this mesh's discretisation error is
    # 0.29 relative (the cost on 40 intervals, 0.00242, against 0.00188 converged)
    assert in_s["cost"] == pytest.approx(in_t["cost"], rel=1e-8)
    np.testing.assert_allclose(in_s["theta"], in_t["theta"], rtol=0, atol=1e-8)
    np.testing.assert_allclose(in_s["phi"], in_t["phi"], rtol=0, atol=1e-9)


def _double_integrator(ca, running, intervals, t_final_range, weight, d, bound=None):
    """x'' = u from rest at d to rest at 0 by ``FreeTimeTranscription``."""
    from direct_casadi import FreeTimeTranscription

    x, z, u = ca.SX.sym("x", 2), ca.SX.sym("z", 0), ca.SX.sym("u", 1)
    f = ca.Function("f", [x, z, u], [ca.vertcat(x[1], u)])
    extra = {}
    if bound is not None:
        extra = {"path": ca.Function("u", [x, z, u], [u]), "path_lower": [-bound]}
        extra["path_upper"] = [bound]
    L = ca.Function("L", [x, z, u], [running(u)])
    problem = FreeTimeTranscription(ca, f, L, (2, 0, 1), intervals, t_final_range, weight, **extra)
    for node, position in ((0, d), (-1, 0.0)):
        problem.fix(node, 0, position)
        problem.fix(node, 1, 0.0)
    problem.start(1.0, lambda tau: (np.vstack([d * (1 - tau), 0 * tau]), None, 0 * tau[None]))
    return problem.solve()


@pytest.mark.parametrize(("d", "w"), [(1.0, 1.0), (0.3, 5.0)])
def test_free_time_double_integrator_energy_optimum_is_the_closed_form(casadi, d, w):
    result = _double_integrator(casadi, lambda u: u**2 / 2, 10, (0.1, 10.0), w, d)
    t_final = (18 * d**2 / w) ** 0.25
    assert result["success"]
    assert result["t_final"] == pytest.approx(t_final, rel=1e-9)
    assert result["cost"] == pytest.approx(4 / 3 * w * t_final, rel=1e-9)


def test_free_time_double_integrator_stops_at_the_lower_bound_of_tf(casadi):
    # w = 1: the optimum (18)^(1/4) = 2.06 s lies below the range [3, 10]
    result = _double_integrator(casadi, lambda u: u**2 / 2, 10, (3.0, 10.0), 1.0, 1.0)
    assert result["success"]
    assert result["t_final"] == pytest.approx(3.0, rel=1e-8)
    assert result["cost"] == pytest.approx(3.0 + 6 / 27, rel=1e-8)  # w tf + 6 d^2 / tf^3


@pytest.mark.parametrize("intervals", [10, 40])
def test_free_time_double_integrator_minimum_time_under_a_control_bound(casadi, intervals):
    d = 2.25
    result = _double_integrator(casadi, lambda u: 0 * u, intervals, (0.1, 10.0), 1.0, d, 1.0)
    assert result["success"]
    # an even mesh has a node at the switch tf/2: bang-bang exactly, to IPOPT's relaxation of
    # the bound (1e-8)
    assert result["t_final"] == pytest.approx(2 * math.sqrt(d), rel=1e-7)
    # u = -1, then +1 from the switch on (the node at the switch holds 0, the mean)
    u = np.concatenate([result["u"][0], result["u_mid"][0]])[result["order"]]
    switch = result["t_final"] / 2
    t = result["points_t"]
    np.testing.assert_allclose(u[t < switch - 1e-6], -1, atol=2e-8)
    np.testing.assert_allclose(u[t > switch + 1e-6], 1, atol=2e-8)


# from the smooth start IPOPT reaches the reference's optimum on 100 intervals; on coarser meshes
# (50, 60) it can end on spurious solutions whose torques chatter between nodes and midpoints
SMALL_MESH = 100


@pytest.fixture(scope="module")
def minimum_time(casadi):
    """The minimum-time case on the small mesh: its case, the arm and the direct solution."""
    from direct_casadi import ChainArm, PathTimingProblem

    case = bench_min_time.minimum_time_case()
    arm = ChainArm(casadi, case.problem)
    return case, arm, PathTimingProblem(casadi, arm, case, SMALL_MESH).solve()


def test_minimum_time_case_on_a_small_mesh_keeps_the_bounds_and_ends_at_rest(
    minimum_time, reference
):
    case, _, result = minimum_time
    assert result["success"]
    bounds = case.problem.limits.torque
    tau = result["torque"]
    assert tau.shape[1] == 2 * SMALL_MESH + 1  # every node and midpoint
    for joint, bound in enumerate(bounds):
        assert np.max(np.abs(tau[joint])) <= relaxed(bound)
        assert np.max(np.abs(tau[joint])) == pytest.approx(bound, rel=1e-7)
    assert np.min(result["limited"][0]) >= -1e-8  # s' >= 0 (IPOPT's relaxation)
    end = bench_min_time.end_state(result)
    assert max(abs(v) for v in end.values()) < 1e-9
    # the small mesh's tf against the reference from the fine meshes (400 to 1600 intervals)
    assert result["t_final"] == pytest.approx(reference["t_final"]["value"], rel=1e-4)


def test_minimum_time_case_free_tf_is_the_minimum_over_fixed_tf(casadi, minimum_time):
    """The free-tf optimum against the same problem with tf fixed on either side of it: the
    cost w tf + min int L (fixed tf) is larger at both, and the parabola through the three
    puts its vertex at the free optimum (to well inside the spacing)."""
    import dataclasses

    from direct_casadi import PathTimingProblem

    case, arm, free = minimum_time
    assert free["success"]
    t_star, delta = free["t_final"], 0.004
    costs = []
    for t_final in (t_star - delta, t_star + delta):
        fixed = dataclasses.replace(case, t_final_range=(t_final, t_final))
        direct = PathTimingProblem(casadi, arm, fixed, SMALL_MESH)
        direct.start_from(free)
        result = direct.solve()
        assert result["success"]
        costs.append(result["cost"])
    below, above = costs
    assert below > free["cost"] and above > free["cost"]
    curvature = (below - 2 * free["cost"] + above) / delta**2
    vertex = t_star - (above - below) / (2 * delta) / curvature
    assert abs(vertex - t_star) < delta / 20
