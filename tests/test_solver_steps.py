"""The one record of a search step (flexbvp.solver_steps), as summary.json's ``solver.steps``
holds it for each search: the R-continuation (flexbvp.planner), the limits' phases
(flexbvp.search.limit_records.step_dict) and the timing law's (flexbvp.search.timing_law).

The expected records are the shape of ``solver.steps`` (docs/outputs.md: ``R_scale``,
``success``, ``nodes``, ``iterations``, ``time_s``, ``message``, ``refused``; a phase after the
R-continuation adds ``phase`` and its parameter in ``fields``), key order included (json.dumps
keeps it), written out by hand."""

from __future__ import annotations

import json

import pytest

from flexbvp.search import limit_records, timing_law
from flexbvp.solver_steps import solver_step
from flexbvp.solvers.continuation_records import StepRecord

STEP = StepRecord(
    p=0.25, success=False, nodes=412, niter=7, time_s=1.5, message="no", refused="guard"
)
COMMON = {
    "success": False,
    "nodes": 412,
    "iterations": 7,
    "time_s": 1.5,
    "message": "no",
    "refused": "guard",
}


def _as_written(record: dict) -> str:
    return json.dumps(record)


def test_an_R_continuation_step_has_its_R_scale_and_no_phase():
    assert _as_written(solver_step(STEP, R_scale=STEP.p)) == _as_written(
        {"R_scale": 0.25, **COMMON}
    )


def test_a_later_phase_names_itself_and_its_parameter_at_the_requested_R():
    record = solver_step(STEP, phase="eps", fields={"eps": 1e-9})
    assert _as_written(record) == _as_written(
        {"R_scale": 1.0, "phase": "eps", "fields": {"eps": 1e-9}, **COMMON}
    )


def test_a_phase_without_its_parameter_is_refused():
    with pytest.raises(ValueError, match="phase and its fields"):
        solver_step(STEP, phase="eps")


@pytest.mark.parametrize(
    ("phase", "field", "value"),
    [
        ("limits", "limit factor", 0.25),
        ("direct", "limit factor", 0.25),
        ("homotopy", "s", 0.25 - 1.0),  # p = 1 + s along solver.homotopy on limits
        ("eps", "eps", 0.25),
    ],
)
def test_the_limited_search_keeps_step_dict(phase, field, value):
    assert _as_written(limit_records.step_dict(phase, STEP)) == _as_written(
        {"R_scale": 1.0, "phase": phase, "fields": {field: value}, **COMMON}
    )


def test_the_timing_law_search_records_its_phases_in_the_same_shape():
    assert _as_written(timing_law._step_dict("R", STEP)) == _as_written({"R_scale": 0.25, **COMMON})
    assert _as_written(timing_law._step_dict("release", STEP)) == _as_written(
        {"R_scale": 1.0, "phase": "release", "fields": {"time weight": 0.25}, **COMMON}
    )
