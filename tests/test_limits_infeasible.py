"""A limit no plan can keep, through the command line: exit 1, a message naming the limit, the
asked bound and the least bound a plan keeps (the least-peak plan, flexbvp.direct.least_peak),
and the optimum at that bound written: here, where the indirect solve from it fails, the direct
method's plan itself, with its own controls.

Problem 1's tip follows x = 2 cos t, so at t = 1 s it moves at |x'| = 2 sin 1 = 1.68 m/s, and at
t = pi/2 at 2 m/s. The rigid tip (the paper's task point) is x = L1 cos th1 + L2 cos(th1 + th2),
so |x'| <= (L1 + L2) |th1'| + L2 |th2'| = 6 |th1'| + 4 |th2'| m: with both joint rates at most 0.01
rad/s the tip moves at most 0.1 m/s, and no motion follows the path; a plan that keeps
|th2'| <= 0.01 needs |th1'| >= (2 - 0.04) / 6 = 0.3267 rad/s at t = pi/2.
"""

from __future__ import annotations

import json
import math
import os
import re
import subprocess

import numpy as np
import pytest
import yaml
from cli_helpers import run, solve_in_process

from flexbvp.examples import example_text
from flexbvp.saved_solution import load_solution
from flexbvp.search.least_violation import LEAST_PEAK_MARGIN

#: The least joint-1 rate of a plan that keeps |th2'| <= 0.01 (module docstring).
JOINT_1_LEAST = (2.0 - 4 * 0.01) / 6.0


def test_joint_rates_too_low_for_the_path_end_in_exit_1_with_the_plan_written(tmp_path):
    document = yaml.safe_load(example_text("paper-deflection"))
    document["limits"] = {"joint_velocity": [0.01, 0.01]}
    process = solve_in_process(tmp_path, document)
    assert process.returncode == 1, process.stderr
    assert "Traceback" not in process.stderr
    out = tmp_path / "out"
    assert {"summary.json", "trajectory.csv", "solution.npz", "report.md"} <= {
        p.name for p in out.iterdir()
    }
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is False
    message = summary["message"]
    # the warning on the terminal is the whole message
    assert f"warning: the solver did not converge: {message}" in process.stderr
    items = summary["limits"]["items"]
    assert [item["kind"] for item in items] == ["joint_velocity", "joint_velocity"]
    # by the bound above, some joint rate must exceed 1.68 / 10 m = 0.168 rad/s somewhere
    assert max(item["violation"] for item in items) >= 0.168 - 0.01
    # the least-peak plan keeps the joint-2 rate and needs at least the closed-form joint-1
    # rate; the indirect solve at those limits, whose plan rides the joint-2 bound from start to
    # end, does not converge, so the plan written is the direct optimum at them itself
    found = re.search(
        r"limits\.joint_velocity\.0: asked at most 0\.01 rad/s, the least bound a plan keeps "
        r"is ([0-9.e+-]+) rad/s",
        message,
    )
    assert found is not None, message
    assert "limits.joint_velocity.1: asked" not in process.stderr
    least = float(found.group(1))
    assert JOINT_1_LEAST <= least <= 1.01 * JOINT_1_LEAST
    assert message.startswith("the limits cannot be met: limits.joint_velocity.0: asked")
    plan = summary["limits"]["plan"]
    assert plan["kind"] == "least-violating-direct" and plan["sense"] == "least-peak"
    assert (
        "the plan written is the direct method's optimum at those least bounds on "
        f"{plan['nodes']} nodes, with its own controls" in message
    )
    # the indirect solve from the 200-interval direct plan keeps a continuation step's node
    # budget, 5 times the plan's 201 nodes (at least 600; docs/solver.md), and the message
    # says that budget, not the solver's node limit, is what it ran out of
    assert (
        "(the indirect solve from it did not converge: the solve at the start value limits = 1 "
        "failed: this step's node budget (1005) exceeded;" in message
    )
    assert "The maximum number of mesh nodes is exceeded" not in message
    assert [(s["limit"], s["side"]) for s in plan["left"]] == [("limits.joint_velocity.0", "upper")]
    (left,) = plan["left"]
    assert left["least"] == pytest.approx(least, rel=1e-5)
    # the plan written keeps the relaxed bound, just beyond the least one
    relaxed = plan["relaxed_limits"]["limits.joint_velocity.0"][1]
    exact = left["least"]
    assert relaxed == pytest.approx(exact + LEAST_PEAK_MARGIN * (exact - 0.01), rel=1e-9)
    assert left["reached"] <= relaxed * (1 + 1e-9)
    # Jacobi's check claims nothing about a plan that is not an extremal
    assert summary["second_order"]["checked"] is False
    assert "not applicable" in summary["second_order"]["unavailable"]
    # the plan written keeps the joint-2 rate at every node of solution.npz (between them the
    # trapezoidal plan is interpolated, and summary.json says how far it goes) and needs about
    # the closed-form joint-1 rate
    with np.load(out / "solution.npz") as saved:
        t, nodes = saved["t"], saved["y"]
    assert t.size == plan["nodes"]
    rates = nodes[[2, 3]]  # x = [theta_1, theta_2, theta_dot_1, theta_dot_2, phi, phi_dot]
    assert np.max(np.abs(rates[1])) <= 0.01 * (1 + 1e-4)
    assert JOINT_1_LEAST <= np.max(np.abs(rates[0])) <= 1.02 * JOINT_1_LEAST
    (rate_2,) = [item for item in items if item["name"] == "theta_dot_2"]
    assert rate_2["violation_at_nodes"] <= 1e-4 * 0.01
    table = np.genfromtxt(out / "trajectory.csv", delimiter=",", names=True)
    assert summary["tracking"]["off_path"] is False
    assert summary["tracking"]["max_error"] <= summary["tracking"]["bound"]
    assert all(math.isfinite(summary["cost"][key]) for key in ("total", "state", "control"))
    # the folder reloads to the same controls and torques, and draws
    solution = load_solution(out)
    np.testing.assert_allclose(solution.evaluate(t)["theta_dot"], rates, rtol=0, atol=1e-12)
    again = solution.evaluate(table["t"])
    np.testing.assert_allclose(again["u"][0], table["u_1"], rtol=1e-9, atol=1e-9)
    for i in (1, 2):
        np.testing.assert_allclose(again["tau"][i - 1], table[f"tau_{i}"], rtol=1e-9, atol=1e-9)
    code, _, err = run(["plot", str(out)])
    assert code == 0, err


def _least_peak_plan_written(tmp_path, document, run_solve):
    """The outputs of ``document`` solved by ``run_solve(folder, document)``, which must end in
    exit 1 with the least-peak plan itself written: its summary, its message's least bound
    (what the message names), the saved plan's nodes and the reloaded solution."""
    process = run_solve(tmp_path, document)
    assert process.returncode == 1, process.stderr
    assert "Traceback" not in process.stderr
    out = tmp_path / "out"
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    message = summary["message"]
    assert f"warning: the solver did not converge: {message}" in process.stderr
    assert "the plan written is the least-peak plan itself, which keeps those least bounds" in (
        message
    )
    assert "no optimum at them was found: the direct method at the relaxed limits" in message
    plan = summary["limits"]["plan"]
    assert plan["kind"] == "least-violating-direct" and plan["sense"] == "least-peak"
    assert plan["direct_plan"] == "least-peak"
    with np.load(out / "solution.npz") as saved:
        t = saved["t"]
    assert t.size == plan["nodes"]
    return summary, message, plan, t, load_solution(out)


def _named_least(message: str, label: str, unit: str) -> float:
    """The least bound the message names for ``label``'s upper side."""
    found = re.search(
        rf"{re.escape(label)}: asked at most [0-9.e+-]+ {unit}, the least bound a plan keeps "
        r"is ([0-9.e+-]+) " + unit,
        message,
    )
    assert found is not None, message
    return float(found.group(1))


class _OneIteration:
    """``solve_direct`` stopped after one iteration where it solves within limits (not in the
    elastic mode): the direct solve at the relaxed limits then fails, as it does below the
    elbow torque's edge (test below), and the least-peak plan is what is written."""

    def __init__(self, solve_direct):
        self.solve_direct = solve_direct

    def __call__(self, *args, **kwargs):
        if kwargs.get("limits") and kwargs.get("elastic") is None:
            kwargs["max_iterations"] = 1
        return self.solve_direct(*args, **kwargs)


def test_where_the_direct_solve_at_the_least_bounds_fails_the_least_peak_plan_is_written(
    tmp_path, monkeypatch
):
    # the joint-rate case above, with the direct solve at the relaxed limits made to fail
    import flexbvp.search.least_violation as least_violation

    monkeypatch.setattr(
        least_violation, "solve_direct", _OneIteration(least_violation.solve_direct)
    )

    def in_this_process(folder, document):
        path = folder / "problem.yaml"
        path.write_text(yaml.safe_dump(document), encoding="utf-8")
        code, _, err = run(["solve", str(path), "-o", str(folder / "out"), "--no-plots"])
        return subprocess.CompletedProcess(["flexbvp", "solve"], code, "", err)

    document = yaml.safe_load(example_text("paper-deflection"))
    document["limits"] = {"joint_velocity": [0.01, 0.01]}
    summary, message, plan, t, solution = _least_peak_plan_written(
        tmp_path, document, in_this_process
    )
    assert "no convergence in 1 iterations" in plan["direct_failure"]
    least = _named_least(message, "limits.joint_velocity.0", "rad/s")
    (left,) = plan["left"]
    assert left["least"] == pytest.approx(least, rel=1e-5)
    # the least-peak plan's own peak is the least bound: it keeps it, not a relaxed one
    assert left["reached"] == pytest.approx(left["least"], rel=1e-12)
    assert JOINT_1_LEAST <= least <= 1.01 * JOINT_1_LEAST
    # at every node of the saved plan, from its states: joint 1 within the least bound named,
    # joint 2 within its asked one
    rates = solution.evaluate(t)["theta_dot"]
    assert np.max(np.abs(rates[0])) <= left["least"] * (1 + 1e-9)
    assert np.max(np.abs(rates[0])) == pytest.approx(left["least"], rel=1e-9)
    assert np.max(np.abs(rates[1])) <= 0.01 * (1 + 1e-6)


@pytest.mark.skipif(
    os.environ.get("FLEXBVP_LONG_TESTS") != "1",
    reason="four to six minutes of processor time; FLEXBVP_LONG_TESTS=1 runs it",
)
def test_an_elbow_torque_bound_below_its_edge_writes_the_least_peak_plan(tmp_path):
    # problem 1 under |tau_2| <= 0.05 N m: no plan keeps it (the edge lies near 0.18 N m,
    # docs/solver.md); the direct solve at the least bound found does not converge, and the
    # least-peak plan itself, which keeps that bound, is written
    document = yaml.safe_load(example_text("paper-deflection"))
    document["limits"] = {"torque": [None, 0.05]}
    summary, message, plan, t, solution = _least_peak_plan_written(
        tmp_path, document, solve_in_process
    )
    least = _named_least(message, "limits.torque.1", "N m")
    upper = next(s for s in plan["left"] if s["side"] == "upper")
    assert upper["least"] == pytest.approx(least, rel=1e-5)
    assert upper["reached"] == pytest.approx(upper["least"], rel=1e-12)
    # the plan's own elbow torque at every node, from its saved states and controls
    torque = solution.evaluate(t)["tau"][1]
    assert np.max(np.abs(torque)) <= upper["least"] * (1 + 1e-9)
    assert np.max(np.abs(torque)) == pytest.approx(upper["least"], rel=1e-6)
    # well below the unconstrained optimum's peak of 0.926 N m, above the edge's 0.17 N m
    assert 0.17 <= least <= 0.25
