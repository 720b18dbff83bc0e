"""``Solution.__repr__`` and ``_repr_html_``: what a notebook shows of a result."""

from __future__ import annotations

import pytest

pytestmark = pytest.mark.slow


def test_repr_shows_success_method_costs_metrics_and_warnings(paper_joint_velocity):
    text = repr(paper_joint_velocity)
    lines = text.splitlines()
    assert lines[0].startswith("<Solution 'paper-joint-velocity': converged")
    assert f"method {paper_joint_velocity.stats.method}" in lines[0]
    assert text.endswith(">")
    # the paper's J2 of problem 2 is 0.0959 (Homaei and Keshmiri, Table 1)
    row = next(line for line in lines if line.strip().startswith("J_joint_velocity"))
    assert row.split()[1].startswith("0.0959")
    assert any(line.strip().startswith("cost") and "= state" in line for line in lines)
    warnings = paper_joint_velocity.warnings
    assert warnings  # the projected initial state at least
    assert f"{len(warnings)} warning" in text
    assert all(len(line) <= 100 for line in lines)
    assert len(lines) <= 12 + len(warnings)


def test_html_repr_has_every_warning_whole_and_escaped(paper_joint_velocity):
    from html import escape

    html = paper_joint_velocity._repr_html_()
    assert html.startswith("<div>") and html.endswith("</div>")
    assert "<table>" in html and "J_joint_velocity" in html
    for warning in paper_joint_velocity.warnings:
        assert f"<li>{escape(warning)}</li>" in html
    assert "'paper-joint-velocity'" not in html  # quotes escaped
