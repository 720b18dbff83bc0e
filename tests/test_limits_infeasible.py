"""A limit no plan can keep, through the command line: exit 1, a message naming the limit, the
least-violating plan sought, and, where it cannot be found, the plan at the tightest limits
reached written with its violation in summary.json.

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

import yaml
from cli_helpers import solve_in_process

from flexbvp.examples import example_text


def test_joint_rates_too_low_for_the_path_end_in_exit_1_with_the_plan_written(tmp_path):
    document = yaml.safe_load(example_text("paper-deflection"))
    document["limits"] = {"joint_velocity": [0.01, 0.01]}
    run = solve_in_process(tmp_path, document)
    assert run.returncode == 1, run.stderr
    assert "Traceback" not in run.stderr
    out = tmp_path / "out"
    assert {"summary.json", "trajectory.csv", "solution.npz", "report.md"} <= {
        p.name for p in out.iterdir()
    }
    summary = json.loads((out / "summary.json").read_text(encoding="utf-8"))
    assert summary["success"] is False
    message = summary["message"]
    assert message.startswith("the limits could not be moved to the asked values")
    for label in ("limits.joint_velocity.0", "limits.joint_velocity.1"):
        assert label in message and label in run.stderr
    # the warning on the terminal is the whole message, the plan's violation included
    assert f"warning: the solver did not converge: {message}" in run.stderr
    # the plan kept says how far it leaves each limit, and summary.json has the same figures
    assert "the plan kept, at the tightest limits reached, leaves limits.joint_velocity.0 by" in (
        message
    )
    items = summary["limits"]["items"]
    assert [item["kind"] for item in items] == ["joint_velocity", "joint_velocity"]
    # by the bound above, some joint rate must exceed 1.68 / 10 m = 0.168 rad/s somewhere
    assert max(item["violation"] for item in items) >= 0.168 - 0.01
    # the least-violating plan was sought: its direct plan keeps the joint-2 rate and needs at
    # least the closed-form joint-1 rate; the indirect solve at those limits, whose plan rides
    # the joint-2 bound from start to end, does not converge, and the message says so
    found = re.search(
        r"limits\.joint_velocity\.0: asked at most 0\.01 rad/s, the least-violating plan "
        r"reaches ([0-9.e+-]+) rad/s",
        run.stderr,
    )
    assert found is not None, run.stderr
    assert "limits.joint_velocity.1: asked" not in run.stderr
    assert float(found.group(1)) >= (2.0 * math.sin(1.57) - 4 * 0.01) / 6.0
    assert "no least-violating plan was found (" in message
    assert message.endswith("so the plan written is the one at the tightest limits reached")
    assert summary["limits"]["plan"]["kind"] == "tightest-reached"
