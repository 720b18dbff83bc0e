"""What the boundary-problem solver is working on at this moment, for a progress line to say.

One collocation solve of a large arm can refine its mesh for a minute or more without the
search saying anything (it reports once per step, before and after). The collocation methods
note here, after each mesh's Newton iterations, the mesh they are on and how far its residuals
are from the tolerance; the command line's heartbeat (:mod:`flexbvp.cli`) adds that note to its
"still working" line, so that a user sees a long solve advance rather than only its duration.

The note is one string, replaced by a single assignment (atomic for the interpreter), read by
another thread without a lock: at worst the heartbeat reads the note before last. A process
forked for a background start notes into its own copy, which no heartbeat reads.
"""

from __future__ import annotations

from contextlib import contextmanager

__all__ = ["current", "note", "noting"]

_note = ""


def note(text: str) -> None:
    """Say what the running solve is doing now (one short clause, no final period)."""
    global _note
    _note = text


def current() -> str:
    """The running solve's last note; empty when no solve is running."""
    return _note


@contextmanager
def noting():
    """The span of one solve: its notes are cleared when it ends, however it ends, so that
    a heartbeat after it (writing the outputs, the next step starting) says nothing stale."""
    try:
        yield
    finally:
        note("")
