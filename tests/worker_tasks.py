"""Calls for a pool worker in the sweep's tests (a spawned worker imports this module by name)."""

from __future__ import annotations

import signal
import time
from pathlib import Path


def sleep_deaf_to_sigterm(ready: str, seconds: float) -> None:
    """Block SIGTERM, say so by creating the file ``ready``, then sleep: a worker in a long call
    into compiled code, whose deferred handler a SIGTERM never reaches."""
    signal.pthread_sigmask(signal.SIG_BLOCK, {signal.SIGTERM})
    Path(ready).touch()
    time.sleep(seconds)
