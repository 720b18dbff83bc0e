"""The record of one solve of a search, as :attr:`flexbvp.solution.SolverStats.steps` holds it
and ``summary.json`` writes it (``solver.steps``): the one shape of every search's steps (the
R-continuation of :mod:`flexbvp.planner`, the limits' phases of
:mod:`flexbvp.search.limited`, the timing law's of :mod:`flexbvp.search.timing_law`)."""

from __future__ import annotations

__all__ = ["solver_step"]


def solver_step(
    step, *, R_scale: float = 1.0, phase: str | None = None, fields: dict | None = None
) -> dict:
    """The record of ``step`` (a :class:`~flexbvp.solvers.continuation_records.StepRecord`),
    solved at ``R_scale`` times the requested R.

    A step of a later phase than the R-continuation (at the requested R) names its ``phase``
    and the parameter it was solved at (``fields``, ``{name: value}``); the R-continuation's
    steps have neither, their parameter being ``R_scale`` itself."""
    if (phase is None) != (fields is None):
        raise ValueError("a step's phase and its fields go together")
    return {
        "R_scale": float(R_scale),
        **({} if phase is None else {"phase": phase, "fields": fields}),
        "success": bool(step.success),
        "nodes": int(step.nodes),
        "iterations": int(step.niter),
        "time_s": float(step.time_s),
        "message": str(step.message),
        "refused": str(step.refused),
    }
