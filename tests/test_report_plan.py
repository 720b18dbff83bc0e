"""report.md says which plan a limited solve that could not meet its limits wrote
(``summary.json["limits"]["plan"]``, docs/outputs.md): its kind, and how its limits were found."""

from __future__ import annotations

from flexbvp.report_markdown import _plan_lines


def test_a_least_peak_plan_is_named_with_its_sense_and_nodes():
    (line, _) = _plan_lines({"kind": "least-violating-direct", "sense": "least-peak", "nodes": 801})
    assert line.startswith("Plan written: the direct method's least-violating plan")
    assert "least-peak sense: each limit left relaxed to the least bound a plan keeps" in line
    assert line.endswith("on 801 nodes of the trapezoidal transcription.")


def test_an_l1_plan_says_so_and_a_plan_of_another_kind_has_no_sense():
    (line, _) = _plan_lines({"kind": "least-violating", "sense": "l1"})
    assert "l1 sense: the least total excess" in line
    (line, _) = _plan_lines({"kind": "tightest-reached", "sense": "l1"})
    assert line == "Plan written: the plan at the tightest limits the continuation reached."


def test_no_plan_no_line():
    assert _plan_lines(None) == []
