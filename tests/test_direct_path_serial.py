"""The direct path on one core (``parallel=False``): nothing done twice between the phases."""

from __future__ import annotations

from flexbvp import SolveOptions, load_example
from flexbvp.direct import transcription as transcription_module
from flexbvp.planner import build
from flexbvp.search.solve import solve


def test_each_start_on_one_core_builds_its_transcription_once(monkeypatch):
    # problem 1's two starts (coasting, rest) agree, so only the direct path runs: one NLP
    # each, the one its SQP solved; rebuilding it is for a result sent back from a fork
    problem = load_example("paper-deflection")
    planning = build(problem)
    built = []
    original = transcription_module.Transcription.__init__

    def counted(self, *args, **kwargs):
        built.append(args[1].size if len(args) > 1 else None)
        original(self, *args, **kwargs)

    monkeypatch.setattr(transcription_module.Transcription, "__init__", counted)
    options = SolveOptions.from_problem(problem).replace(parallel=False)
    solution = solve(problem, options=options, planning=planning)
    assert solution.success
    assert len(built) == 2
