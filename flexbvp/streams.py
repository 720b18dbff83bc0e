"""Writing progress to a stream whose reader may go away (``flexbvp solve x.yaml 2>&1 | head``).

Progress is a courtesy: when its reader has gone, the run must go on, finish its work and write
its results, saying nothing more. :func:`write` reports whether the text went out; a stream that
failed is pointed at the null device (:func:`silence`), so that no later write, and not the
interpreter's final flush either, fails on it again.
"""

from __future__ import annotations

import os

__all__ = ["silence", "write"]

#: What writing to a stream whose reader has gone raises: EPIPE, or a stream already closed.
GONE = (BrokenPipeError, ValueError)


def write(stream, text: str) -> bool:
    """Write and flush ``text``; False (and the stream silenced) if its reader has gone."""
    try:
        stream.write(text)
        stream.flush()
    except GONE:
        silence(stream)
        return False
    return True


def silence(stream) -> None:
    """Point ``stream``'s file descriptor at the null device (a stream that is not a file, as a
    test's ``StringIO``, is left as it is: it cannot fail that way)."""
    try:
        fd = stream.fileno()
    except (AttributeError, ValueError, OSError):
        return
    devnull = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(devnull, fd)
    finally:
        os.close(devnull)
    try:  # what is still buffered from the failed write goes to the null device as well
        stream.flush()
    except GONE:
        pass
