"""The exceptions flexbvp raises for misuse.

Non-convergence is never an exception: it is a result with ``success = False``.
These are raised only when the input itself is wrong or an internal invariant breaks; the
CLI maps them to exit codes (docs/outputs.md).
"""


class FlexbvpError(Exception):
    """Base class of every exception flexbvp raises on purpose."""


class ConfigError(FlexbvpError, ValueError):
    """A problem file (or the equivalent dict) is invalid.

    ``problems`` lists every problem found, each prefixed with its path in the
    document, e.g. ``robot.links[1].youngs_modulus must be > 0 (got -71000000000.0)``.
    """

    def __init__(self, problems, source=None):
        if isinstance(problems, str):
            problems = [problems]
        self.problems = list(problems)
        self.source = source
        super().__init__("\n".join(self.problems))


class ExpressionError(FlexbvpError, ValueError):
    """An expression string uses something outside the whitelist or does not parse."""


class ModelError(FlexbvpError, ValueError):
    """An arm or a task that cannot be modelled (e.g. a redundancy that does not fit)."""


class SingularReductionError(FlexbvpError, RuntimeError):
    """The dependent-joint block of the acceleration system lost rank.

    ``time`` is the first time at which it happened, when known.
    """

    def __init__(self, message, time=None):
        self.time = time
        super().__init__(message)


class CacheError(FlexbvpError, RuntimeError):
    """The code cache folder cannot be used (not writable, not a folder)."""


class IntegrationError(FlexbvpError, RuntimeError):
    """An initial-value integration (e.g. of a first guess) stopped before its end.

    ``time`` is where it stopped, when known.
    """

    def __init__(self, message, time=None):
        self.time = time
        super().__init__(message)


class OutputLocationError(FlexbvpError, ValueError):
    """An output folder that cannot be used: refused before any work is done (exit 2)."""


class Interrupted(BaseException):
    """A stop signal (SIGTERM, SIGHUP) received by the CLI, raised so that cleanup runs.

    A ``BaseException`` like ``KeyboardInterrupt`` (which SIGINT raises): no ``except Exception``
    may swallow it. ``signum`` is the signal's number.
    """

    def __init__(self, signum: int):
        self.signum = signum
        super().__init__(f"signal {signum}")


class GuessTimeLimitError(IntegrationError):
    """A first-guess integration that did not finish within its time budget."""


class NoFirstGuessError(FlexbvpError, RuntimeError):
    """No first guess could be built (every way of following the task stopped).

    A solver outcome, not an input error: the CLI exits 1 (not converged) with its message.
    """


class FlexbvpWarning(UserWarning):
    """Base class of the warnings flexbvp issues (the CLI prints them as ``warning: ...``)."""


class CacheWarning(FlexbvpWarning):
    """The code cache folder could hold code another user wrote: a private one is used."""
