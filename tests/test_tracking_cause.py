"""The tracking warning names its cause (flexbvp.diagnostics): the path's break, or the result.

The path's breaks are the problem-file check's own (flexbvp.config.tip_path.path_breaks); the
results here are stand-ins with what the tracking check reads of a solution (its samples'
tracking error, the arm's reach, the tolerance, the status), so that each cause is met exactly.
"""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from flexbvp.diagnostics import STATUS_LIMITS, _tracking
from flexbvp.expressions import parse_expression

T_FINAL = 2.0
SMOOTH = "0.7 + 0.3*sin(pi*t/2)"
KINKED = "0.7 + 0.3*abs(t - 1)"  # its first derivative jumps at t = 1 s


def _result(
    path: str, *, status: int = 0, success: bool = True, error: float = 1e-3, smoothing=None
):
    """A stand-in result whose tip is ``error`` m off the path ``x = path`` at t = 1 s."""
    t = np.linspace(0.0, T_FINAL, 201)
    samples = {"t": t, "tracking_error": error * np.exp(-((t - 1.0) ** 2) / 0.01)}
    solution = SimpleNamespace(
        arm=SimpleNamespace(properties=[SimpleNamespace(length=0.5), SimpleNamespace(length=0.5)]),
        problem=SimpleNamespace(
            solver=SimpleNamespace(tol=1e-6),
            task=SimpleNamespace(tip=(("x", parse_expression(path, allow_t=True)),)),
        ),
        t_final=T_FINAL,
        status=status,
        success=success,
        smoothing=smoothing,
    )
    return solution, samples


#: ``summary.json["limits"]`` of the three ways a limited search ends short
#: (flexbvp.search.limited, docs/outputs.md), and what the cause says of each
LIMITED_ENDS = [
    ({"plan": {"kind": "least-violating"}}, "this is the least-violating plan"),
    ({"plan": {"kind": "least-violating-direct"}}, "this is the least-violating plan"),
    ({"plan": {"kind": "tightest-reached"}}, "the plan at the tightest limits reached"),
    (
        {"parameter": "eps", "reached": 1.04e-7, "target": 1e-7},
        "the plan at the smallest smoothing reached (eps = 1.04e-07, target 1e-07)",
    ),
]


@pytest.mark.parametrize(("smoothing", "expected"), LIMITED_ENDS)
def test_a_smooth_path_left_by_a_limited_search_ended_short_says_which_plan_it_is(
    smoothing, expected
):
    tracking = _tracking(*_result(SMOOTH, status=STATUS_LIMITS, success=False, smoothing=smoothing))
    assert tracking.off_path
    text = tracking.describe()
    assert "not twice continuously differentiable" not in text
    assert "the path is twice continuously differentiable" in text
    assert expected in text
    if "least-violating" not in expected:
        assert "least-violating" not in text  # a smoothing stopped short is no such plan


def test_a_path_with_a_kink_is_named_as_the_cause_with_where_it_breaks():
    text = _tracking(*_result(KINKED, status=STATUS_LIMITS, success=False)).describe()
    assert "the path is not twice continuously differentiable" in text
    assert "x(t) has a kink at t = 1 s" in text
    assert "least-violating" not in text


@pytest.mark.parametrize(
    ("success", "expected"),
    [(False, "the solve did not converge"), (True, "more than solver.tol allows")],
)
def test_a_smooth_path_left_by_another_result_says_what_the_result_is(success, expected):
    text = _tracking(*_result(SMOOTH, success=success)).describe()
    assert expected in text
    assert "not twice continuously differentiable" not in text


def test_a_result_on_the_path_has_no_cause():
    tracking = _tracking(*_result(KINKED, error=1e-9))  # bound 1e-6 m: on the path
    assert not tracking.off_path
    assert tracking.cause == ""
