"""Where the smoothing of the limits ends (docs/solver.md, "Where the smoothing ends"), for every
search that smooths: :data:`EPS_STATE_TARGET` under a state limit (a joint angle or rate, a tip
deflection, the path speed ``s_dot >= 0``), whose penalties' share of the smoothed cost falls
only like ``eps^(1/2)``, else :data:`EPS_TARGET`;
and where the deeper target is not reached, the smoothing made again from the same start to
``EPS_TARGET``, whose plan meets every test too, at the larger cost error measured there;
unless every step of the first smoothing tried an ``eps`` above ``EPS_TARGET``: made again, its
steps would be the same ones and it would stop where the first did (the step rule of
:class:`flexbvp.solvers.step_control.StepController` sees the target only in a step that
reaches it)."""

from __future__ import annotations

from collections.abc import Callable
from typing import TypeVar

from ..events import Note, Sink, emit
from ..ocp.limits import LimitedProblem

__all__ = [
    "EPS_STATE_TARGET",
    "EPS_TARGET",
    "SMOOTHING_RESUMES",
    "smoothed_to_target",
    "smoothing_target",
]

#: Where the smoothing ends under torque and acceleration limits. Measured on problem 1
#: (docs/solver.md): the cost's error is about 5.7e-2 eps relative under a torque limit, at this
#: eps the solve's own floor.
EPS_TARGET = 1e-7
#: Where the smoothing ends under a state limit (joint angle or rate, tip deflection, the path
#: speed): there the cost's error falls only like eps^(1/2) to eps^(2/3) (an arc of a joint
#: rate, a touch of the tip's deflection), about the barriers' own share of the smoothed cost;
#: docs/solver.md, "Where the smoothing ends", has the measured shares at both targets
#: (benchmarks/bench_smoothing_end.py).
EPS_STATE_TARGET = 1e-9
#: How many times a smoothing that stalls short of its target is resumed from where it
#: stalled, while each gets further (:class:`flexbvp.solvers.smoothing.SmoothingSchedule`);
#: once: docs/solver.md, "Where the smoothing ends".
SMOOTHING_RESUMES = 1

Result = TypeVar("Result")


def smoothing_target(limited: LimitedProblem) -> float:
    """The ``eps`` the smoothing of ``limited``'s limits ends at."""
    return EPS_STATE_TARGET if limited.state_items else EPS_TARGET


def smoothed_to_target(
    limited: LimitedProblem,
    smooth: Callable[[float], tuple[Result, str | None]],
    events: Sink | None = None,
) -> Result:
    """``smooth(target)`` to :func:`smoothing_target` of ``limited``, again to ``EPS_TARGET``
    where it stops short of a deeper target (the module docstring says when not).

    ``smooth(target) -> (result, short, deepest)``: the result of the smoothing from its start
    to ``target``, why it stopped short of it (None where it got there, or where the search
    failed elsewhere, which a shallower target would not mend), and the smallest ``eps`` any
    of its steps tried (None: not known, and the smoothing is made again)."""
    target = smoothing_target(limited)
    result, short, deepest = smooth(target)
    if short is None or target == EPS_TARGET:
        return result
    if deepest is not None and deepest > EPS_TARGET:
        emit(
            events,
            Note(
                f"limits: the smoothing to eps = {target:g} did not converge ({short}); every "
                f"step tried an eps above {EPS_TARGET:g}, so made again to it, it would stop "
                "at the same place: not made again"
            ),
        )
        return result
    emit(
        events,
        Note(
            f"limits: the smoothing to eps = {target:g} did not converge ({short}); again "
            f"from its start, to eps = {EPS_TARGET:g}"
        ),
    )
    return smooth(EPS_TARGET)[0]
