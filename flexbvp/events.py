"""What a solve reports while it runs: event objects sent to a sink (docs/solver.md, "The
solve at a glance").

A *sink* is any callable taking one event. The solvers and the search only build events and
hand them on; turning them into text is the business of the edges: the command line prints
:attr:`Event.text`, ``report.md`` lists the steps, and a library user gets every event through
:mod:`logging` (the ``"flexbvp"`` logger: steps and notes at INFO, warnings at WARNING, path
starts and ends and the singular configurations an iterate met at DEBUG, each record carrying
its event as ``record.event``) or through a sink of their own (``flexbvp.solve(problem,
events=sink)``). A plain ``progress(line)`` callable still works: it
receives the events' text (:func:`text_sink`).

This module is low in the layers (it imports nothing of the package), so that ``solvers/`` can
build its events without knowing SymPy, the planner or the search.
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from dataclasses import dataclass

__all__ = [
    "Caution",
    "Event",
    "LOGGER",
    "Note",
    "PathEnded",
    "PathStarted",
    "Sink",
    "SingularCrossing",
    "Step",
    "emit",
    "fan_out",
    "log_event",
    "note_sink",
    "text_sink",
]

#: The library's logger; silent unless the application configures logging.
LOGGER = logging.getLogger("flexbvp")
LOGGER.addHandler(logging.NullHandler())


@dataclass(frozen=True)
class Event:
    """Something a solve reports. ``text`` is how a log line reads it; ``level`` its weight."""

    @property
    def text(self) -> str:  # pragma: no cover - every event defines its own
        raise NotImplementedError

    @property
    def level(self) -> int:
        return logging.INFO


#: ``sink(event)``: where events go.
Sink = Callable[[Event], None]


@dataclass(frozen=True)
class Note(Event):
    """A line of information (a lower layer's progress text among them)."""

    message: str

    @property
    def text(self) -> str:
        return self.message


@dataclass(frozen=True)
class Caution(Event):
    """Something the user may have to act on (a fallback taken, a path given up)."""

    message: str

    @property
    def text(self) -> str:
        return f"warning: {self.message}"

    @property
    def level(self) -> int:
        return logging.WARNING


@dataclass(frozen=True)
class Step(Event):
    """One solve of a continuation.

    ``p`` is the continuation's own parameter; ``where`` how the caller names it (``"R = 1e-06"``,
    or, relabelled by a homotopy, ``"s = 0.1, robot.payload.mass = 0.005 kg"``); ``how`` the
    start's stage (``"start"``, ``"start again, to tol"``) or ``"factor 10"``; ``outcome`` one of
    ``"converged"``, ``"refused"``, ``"failed"`` with ``reason`` for the last two.
    """

    index: int
    p: float
    where: str
    how: str
    outcome: str
    reason: str
    nodes: int
    iterations: int
    time_s: float
    factor: float = 1.0
    start: bool = False  # one of the solves at the start value (``how`` names its stage)
    kind: str = "continuation"

    @property
    def converged(self) -> bool:
        return self.outcome == "converged"

    @property
    def text(self) -> str:
        if self.outcome == "converged":
            outcome = "converged"
        elif self.outcome == "refused":
            outcome = f"converged but refused ({self.reason})"
        else:
            outcome = f"failed ({self.reason})"
        return (
            f"{self.kind} step {self.index}: {self.where} ({self.how}) {outcome}, "
            f"{self.nodes} nodes, {self.iterations} iterations, {self.time_s:.2f} s"
        )


@dataclass(frozen=True)
class PathStarted(Event):
    """The search starts one of its paths (``solver.starts``, docs/solver.md)."""

    path: str

    @property
    def text(self) -> str:
        return f"search: the {self.path} path"

    @property
    def level(self) -> int:
        # the paths' own notes say what they do; the start and end are for a log's structure
        return logging.DEBUG


@dataclass(frozen=True)
class PathEnded(Event):
    """A path of the search ended: on an extremal of ``cost`` (NaN: on none)."""

    path: str
    cost: float
    verdict: str

    @property
    def text(self) -> str:
        if self.cost != self.cost:  # NaN: no extremal
            return f"search: the {self.path} path ended on no extremal"
        return f"search: the {self.path} path ended (cost {self.cost:.6g}, {self.verdict})"

    @property
    def level(self) -> int:
        return logging.DEBUG


@dataclass(frozen=True)
class SingularCrossing(Event):
    """A solver iterate (or a direct start) met a configuration where the dependent joints
    cannot follow the task, at ``time`` (None: not known)."""

    time: float | None
    source: str = "iterate"

    @property
    def text(self) -> str:
        at = "" if self.time is None else f" near t = {self.time:.4g} s"
        return f"a {self.source} met a singular configuration{at}"

    @property
    def level(self) -> int:
        # an iterate's crossing is routine inside Newton's method: a debugging detail
        return logging.DEBUG


def emit(sink: Sink | None, event: Event) -> None:
    """``sink(event)``, when there is a sink."""
    if sink is not None:
        sink(event)


def log_event(event: Event) -> None:
    """Send ``event`` to the ``"flexbvp"`` logger at its level, the event on the record."""
    if LOGGER.isEnabledFor(event.level):
        LOGGER.log(event.level, "%s", event.text, extra={"event": event})


def text_sink(progress: Callable[[str], None]) -> Sink:
    """A sink that gives ``progress`` the text of every event of INFO weight or more."""

    def sink(event: Event) -> None:
        if event.level >= logging.INFO:
            progress(event.text)

    return sink


def note_sink(sink: Sink | None) -> Callable[[str], None]:
    """A ``progress(line)`` callable for the lower layers that speak in lines (the model's
    derivation, the code cache, the direct transcription): each line a :class:`Note`."""

    def progress(line: str) -> None:
        emit(sink, Note(line))

    return progress


def fan_out(*sinks: Sink | None) -> Sink:
    """One sink that hands each event to every sink given (None: skipped), in order."""
    listed = tuple(sink for sink in sinks if sink is not None)

    def sink(event: Event) -> None:
        for each in listed:
            each(event)

    return sink
