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
import re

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
