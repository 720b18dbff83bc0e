"""A tip path that is not twice continuously differentiable on [0, t_final] is refused.

The reference values are closed forms: ``a - b*abs(t - c)`` has its kink at ``t = c`` with
``X'`` jumping from ``b`` to ``-b``; ``(t - c)/abs(t - c)`` is the sign function (a step of 2 at
``c``); ``((t - c) + abs(t - c))**2`` is ``4 (t - c)**2`` after ``c`` and 0 before, so ``X''``
jumps by 8.
"""

import math
import re

import numpy as np
import pytest
from cli_helpers import example_file, run
from hypothesis import given
from hypothesis import strategies as st
from numpy.testing import assert_allclose
from test_config import minimal, problems_of

from flexbvp.config import parse_problem
from flexbvp.config.tip_path import path_breaks
from flexbvp.exceptions import ConfigError
from flexbvp.expressions import parse_expression


def _with_tip(tip: dict, t_final: float = 2.0) -> dict:
    document = minimal()
    document["task"]["tip"] = tip
    document["task"]["t_final"] = t_final
    return document


def _breaks(text: str, t_final: float = 2.0):
    return path_breaks(parse_expression(text, allow_t=True), t_final)


@pytest.mark.parametrize(
    ("tip", "expected"),
    [
        # the kinked path of the report: 0.6 m off the path after a "converged" solve
        (
            {"x": "2 - 0.3*abs(t-1)"},
            r"^task\.tip\.x: has a kink at t = 1 s \(its first derivative jumps by 0\.6 m/s, "
            r"from 0\.3 to -0\.3\): a tip path must be twice continuously differentiable on "
            r"\[0, t_final\]",
        ),
        # the paper's path with a small kink
        (
            {"x": "2*cos(t) + 0.1*abs(t-1.003)"},
            r"^task\.tip\.x: has a kink at t = 1\.003 s \(its first derivative jumps by 0\.2 m/s",
        ),
        # a step: 1.8 before t = 1.01, 2.0 after
        (
            {"x": "1.9 + 0.1*(t - 1.01)/abs(t - 1.01)"},
            r"^task\.tip\.x: jumps at t = 1\.01 s \(by 0\.2 m, from 1\.8 to 2\)",
        ),
        # a jump of X'' only (X and X' continuous)
        (
            {"x": "2 - 0.1*((t - 1) + abs(t - 1))**2"},
            r"^task\.tip\.x: its second derivative jumps at t = 1 s \(by 0\.8 m/s\^2",
        ),
        # the field named is the one that breaks
        (
            {"x": "1 + 0.4*cos(t)", "y": "1 + 0.2*abs(t - 0.5)"},
            r"^task\.tip\.y: has a kink at t = 0\.5 s",
        ),
        # X'' unbounded between grid points (|u|**1.5 has X'' = 0.15 |u|**-0.5)
        (
            {"x": "2 - 0.1*abs(t - 1.0037)**1.5"},
            r"^task\.tip\.x: its second derivative is unbounded ",
        ),
        # a kink exactly at t = 0: the formula's X'(0) is 0, the path's slope is 0.1
        (
            {"x": "2 - 0.1*abs(t)"},
            r"^task\.tip\.x: its first derivative at t = 0 s, the start of \[0, t_final\], is "
            r"0 m/s by the formula but tends to -0\.1 m/s from inside",
        ),
        # a kink made by sqrt of a square, away from any grid point
        ({"x": "2 - 0.1*sqrt((t - 1.2345)**2)"}, r"^task\.tip\.x: has a kink at t = 1\.2345 s"),
    ],
)
def test_a_path_with_a_jump_or_kink_is_refused_naming_field_and_time(tip, expected):
    (line,) = problems_of(_with_tip(tip))
    assert re.match(expected, line), line


@pytest.mark.parametrize(
    "text",
    [
        "2 - 0.1*abs(t + 5)",  # abs whose argument never vanishes on [0, 2]
        "2 - 0.1*abs(t - 1)**3",  # C2: X'' = -0.6 |t - 1|
        "2 - 0.1*abs(t - 1)**2",  # (t - 1)**2 itself
        "1.8 + 0.01*((t - 1) + abs(t - 1))**3",  # 8 (t - 1)**3 after t = 1, X'' continuous
        "2 - 0.1*sqrt((t + 1)**2)",  # t + 1 on [0, 2]
        "2 - 0.1*abs(t - 2)**3",  # a break of X''' at the end
        "2*cos(t)/abs(2 + t)",
    ],
)
def test_a_smooth_path_written_with_abs_passes(text):
    problem = parse_problem(_with_tip({"x": text}))
    assert problem.task.tip[0][1].source == text


@given(
    kink=st.floats(0.05, 1.95),
    slope=st.floats(1e-3, 1.0),
    phase=st.floats(0.0, 2 * math.pi),
)
def test_any_kink_is_found_at_its_time(kink, slope, phase):
    breaks = _breaks(f"1.5 + 0.2*sin(t + {phase!r}) + {slope!r}*abs(t - {kink!r})")
    assert len(breaks) == 1
    (found,) = breaks
    assert found.order == 1 and not found.unbounded
    assert found.time == pytest.approx(kink, rel=1e-12, abs=1e-12)
    assert found.after - found.before == pytest.approx(2 * slope, rel=1e-6)


_SMOOTH_PARTS = ["sin(t)", "cos(2*t)", "exp(-t)", "atan(t - 1)", "tanh(3*t - 2)", "t**2", "t"]


@given(
    parts=st.lists(
        st.tuples(st.sampled_from(_SMOOTH_PARTS), st.floats(-1.0, 1.0)), min_size=1, max_size=4
    ),
    shift=st.floats(0.1, 10.0),
    power=st.sampled_from(["3", "4", "2"]),
)
def test_random_smooth_paths_pass(parts, shift, power):
    # smooth terms, an abs that never vanishes on [0, 2], and an abs to a whole power >= 2
    smooth = " + ".join(f"({c!r})*{part}" for part, c in parts)
    text = f"{smooth} + 0.1*abs(t + {shift!r}) + 0.1*abs(t - 1)**{power} + 1/(3 + sin(t))"
    assert _breaks(text) == []


def test_cli_check_and_solve_refuse_a_kinked_path_with_exit_2(tmp_path):
    for path_text, time in (
        ("2 - 0.3*abs(t-1)", "1"),
        ("2*cos(t) + 0.1*abs(t-1.003)", "1.003"),
        ("1.9 + 0.1*(t - 1.01)/abs(t - 1.01)", "1.01"),
        # a step on a grid point, where the formula itself is 0/0: named as the step it is
        ("1.9 + 0.1*(t - 1)/abs(t - 1)", "1"),
    ):
        problem = example_file(tmp_path, replace=[('x: "2*cos(t)"', f'x: "{path_text}"')])
        code, out, err = run(["check", str(problem)])
        assert code == 2 and out == ""
        assert err.startswith("error: task.tip.x: ") and f"at t = {time} s" in err
        output = tmp_path / "out"
        code, out, err = run(["solve", str(problem), "-o", str(output), "--quiet"])
        assert code == 2 and f"at t = {time} s" in err
        assert not output.exists()


def test_a_break_beyond_t_final_is_not_a_break():
    # the kink at t = 3 lies outside [0, 2]
    parse_problem(_with_tip({"x": "2 - 0.1*abs(t - 3)"}))
    with pytest.raises(ConfigError, match=r"^task\.tip\.x: has a kink at t = 3 s"):
        parse_problem(_with_tip({"x": "2 - 0.1*abs(t - 3)"}, t_final=4.0))


def test_a_kink_next_to_the_end_is_named_with_its_own_time():
    (found,) = _breaks("2 - 0.1*abs(t - 1.999999)")
    assert found.time == pytest.approx(1.999999, abs=1e-12) and found.edge is None
    (line,) = problems_of(_with_tip({"x": "2 - 0.1*abs(t - 1.999999)"}))
    assert line.startswith("task.tip.x: has a kink at t = 1.999999 s")


def test_every_kink_of_a_path_with_thousands_is_found():
    # sin(40 t) = 1/2 at 40 t = pi/6 + 2 pi k and 5 pi/6 + 2 pi k: 637 + 637 times in [0, 100]
    k = np.arange(637)
    expected = np.sort(np.concatenate([np.pi / 6 + 2 * np.pi * k, 5 * np.pi / 6 + 2 * np.pi * k]))
    expected /= 40
    breaks = _breaks("2 - 0.1*abs(sin(40*t) - 0.5)", t_final=100.0)
    assert_allclose([b.time for b in breaks], expected, rtol=0, atol=1e-12)
    # X' jumps by 2 * 0.1 * |40 cos(40 t)| there, with |cos(40 t)| = cos(pi/6)
    assert_allclose([abs(b.after - b.before) for b in breaks], 8 * np.cos(np.pi / 6), rtol=1e-6)


@given(at=st.floats(0.05, 1.95), height=st.floats(1e-3, 1.0))
def test_any_step_is_found_with_its_height(at, height):
    # (t - a)/abs(t - a) is -1 before a and 1 after: a step of 2 * height/2 = height
    breaks = _breaks(f"1.5 + 0.2*cos(t) + {height / 2!r}*(t - {at!r})/abs(t - {at!r})")
    (found,) = breaks
    assert found.order == 0 and found.time == pytest.approx(at, rel=1e-12, abs=1e-12)
    assert found.after - found.before == pytest.approx(height, rel=1e-6)


@given(at=st.floats(0.05, 1.95), curvature=st.floats(1e-2, 1.0))
def test_any_jump_of_the_second_derivative_is_found_with_its_size(at, curvature):
    # c ((t - a) + abs(t - a))**2 is 0 before a and 4 c (t - a)**2 after: X'' jumps by 8 c
    (found,) = _breaks(f"1.5 + 0.2*sin(t) + {curvature!r}*((t - {at!r}) + abs(t - {at!r}))**2")
    assert found.order == 2 and found.time == pytest.approx(at, rel=1e-12, abs=1e-12)
    assert found.after - found.before == pytest.approx(8 * curvature, rel=1e-6)
