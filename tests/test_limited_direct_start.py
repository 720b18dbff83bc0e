"""The limited search's direct start (flexbvp.search.limited.START = "direct").

Problem 1 with the torque of joint 1 bounded at 0.8 of the unconstrained peak (the bound of
tests/data/limits_reference.json): the default search starts the limited problem from the
direct method's optimum within the limit, takes no step of the walk in the limit values, and
ends on the walk's optimum (the search before the direct start) and on the CasADi direct
method's Richardson cost.
"""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import numpy as np
import pytest

import flexbvp.search.limited as limited
from flexbvp import load_example, solve
from flexbvp.config.schema import Limits

REFERENCE = Path(__file__).resolve().parent / "data" / "limits_reference.json"


@pytest.fixture(scope="module")
def case() -> dict:
    return json.loads(REFERENCE.read_text(encoding="utf-8"))["cases"]["p1-torque-0.8"]


def _solve(case, start: str, monkeypatch):
    monkeypatch.setattr(limited, "START", start)
    limits = Limits(torque=tuple(case["limits"]["torque"]))
    return solve(dataclasses.replace(load_example("paper-deflection"), limits=limits))


def test_the_direct_start_reaches_the_walks_optimum_without_walking(case, monkeypatch):
    assert limited.START == "direct"  # the default
    direct = _solve(case, "direct", monkeypatch)
    walk = _solve(case, "walk", monkeypatch)
    for solution in (direct, walk):
        assert solution.success, solution.message
        assert solution.smoothing["reached"] == limited.EPS_TARGET
    phases = {step["phase"] for step in direct.stats.steps}
    assert "direct" in phases and "limits" not in phases
    assert "limits" in {step["phase"] for step in walk.stats.steps}
    bound = case["limits"]["torque"][0]
    for points in (direct.evaluate(direct.mesh), direct.samples):
        assert np.max(np.abs(points["tau"][0])) <= bound * (1 + 1e-12)
    assert direct.cost["total"] == pytest.approx(walk.cost["total"], rel=1e-7)
    assert direct.cost["total"] == pytest.approx(case["cost"], rel=1e-5)
