"""The sweep's progress on stderr: a bar on a terminal, plain lines elsewhere (docs/sweep.md).

On a terminal one line is redrawn in place: points done of the total, failures, points in
flight and the time left (from this run's pace). Anywhere else (a log file, CI) each finished
point prints one line with the same counts, so that a log reads as a record of the run.
"""

from __future__ import annotations

import sys
import time

from .. import streams

__all__ = ["SweepProgress"]

_BAR = 24  # characters of the bar


def _duration(seconds: float) -> str:
    seconds = int(round(seconds))
    hours, rest = divmod(seconds, 3600)
    minutes, seconds = divmod(rest, 60)
    return f"{hours}:{minutes:02d}:{seconds:02d}" if hours else f"{minutes:02d}:{seconds:02d}"


class SweepProgress:
    """``start(total, done)``, then ``finished(line, failed)`` per point and ``note(line)``.

    Parameters
    ----------
    stream : text stream, default stderr
    quiet : bool
        Say nothing.
    bar : bool or None
        Draw the bar (None: when ``stream`` is a terminal).
    """

    def __init__(self, stream=None, *, quiet: bool = False, bar: bool | None = None):
        self.stream = stream if stream is not None else sys.stderr
        self.quiet = quiet
        self.bar = self._isatty() if bar is None else bar
        self.total = self.done = self.failed = self.running = 0
        self._done_before = 0
        self._began = time.perf_counter()
        self._drawn = False

    def _isatty(self) -> bool:
        try:
            return bool(self.stream.isatty())
        except (AttributeError, ValueError):
            return False

    def start(self, total: int, done: int, failed: int = 0) -> None:
        self.total, self.done, self.failed = total, done, failed
        self._done_before = done
        self._began = time.perf_counter()
        self._draw()

    def counts(self) -> str:
        left = self._left()
        parts = [f"{self.done}/{self.total} done", f"{self.failed} failed"]
        if self.running:
            parts.append(f"{self.running} running")
        if left is not None:
            parts.append(f"{_duration(left)} left")
        return ", ".join(parts)

    def _left(self) -> float | None:
        solved = self.done - self._done_before
        if solved <= 0 or self.done >= self.total:
            return None
        pace = (time.perf_counter() - self._began) / solved
        return pace * (self.total - self.done)

    def _write(self, text: str) -> None:
        # a reader that has gone (`2>&1 | head`) ends the progress, never the sweep
        if not self.quiet and not streams.write(self.stream, text):
            self.quiet = True

    def _draw(self) -> None:
        if self.quiet or not self.bar:
            return
        filled = int(_BAR * self.done / max(self.total, 1))
        line = f"\r[{'#' * filled}{'.' * (_BAR - filled)}] {self.counts()}"
        self._write(f"{line}\x1b[K")
        self._drawn = True

    def _clear(self) -> None:
        if self._drawn:
            self._write("\r\x1b[K")
            self._drawn = False

    def note(self, line: str) -> None:
        """A line of its own (the bar is drawn again below it)."""
        if self.quiet:
            return
        self._clear()
        self._write(f"{line}\n")
        self._draw()

    def running_now(self, count: int) -> None:
        self.running = count
        self._draw()

    def finished(self, line: str, failed: bool) -> None:
        """One point finished: ``line`` says how (printed as such without a bar)."""
        self.done += 1
        self.failed += int(failed)
        self.running = max(0, self.running - 1)
        if self.quiet:
            return
        if self.bar:
            self._draw()
        else:
            self._write(f"{line} ({self.counts()})\n")

    def close(self) -> None:
        if self._drawn and not self.quiet:
            self._write("\n")
            self._drawn = False


class StageCounter:
    """Counts through a long stage (checking 100 000 points) and says how far it is, at most
    every ``every`` seconds, so that no stage is silent for long: ``checking the points: 12000
    of 100000 (00:40 left)``.

    ``say`` receives each line; nothing is said for a stage shorter than ``every``.
    """

    def __init__(self, what: str, total: int, say, every: float = 10.0):
        self.what, self.total, self.say, self.every = what, total, say, every
        self._began = self._said = time.perf_counter()

    def count(self, done: int) -> None:
        now = time.perf_counter()
        if now - self._said < self.every or not 0 < done < self.total:
            return
        self._said = now
        left = (now - self._began) / done * (self.total - done)
        self.say(f"{self.what}: {done} of {self.total} ({_duration(left)} left)")
