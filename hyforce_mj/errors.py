"""One exception hierarchy. Every message names the field (or the cause) in one line."""

from __future__ import annotations

import difflib
from collections.abc import Sequence


def suggest(key: str, valid: Sequence[str], listing: str = "valid keys") -> str:
    """The tail of an "unknown ..." message: ``"; did you mean 'x'?"`` for the closest of
    ``valid`` (difflib), else ``"; <listing>: a, b, ..."``."""
    near = difflib.get_close_matches(key, list(valid), n=1)
    if near:
        return f"; did you mean '{near[0]}'?"
    return f"; {listing}: {', '.join(valid)}"


class HyforceError(Exception):
    """Base class of all errors the project raises on purpose."""


class InputError(HyforceError):
    """Bad user input (CLI exit code 2). ``field`` is the dotted name of the culprit."""

    def __init__(self, field: str, message: str) -> None:
        self.field = field
        self.message = message
        super().__init__(f"{field}: {message}" if field else message)

    def __reduce__(self) -> tuple[type, tuple[str, str]]:  # picklable across worker processes
        return (type(self), (self.field, self.message))


class ScenarioError(InputError):
    """A scenario file or value is invalid."""


class DesignError(InputError):
    """The design procedure has no solution; ``field`` names the violated condition."""


class RunError(HyforceError):
    """A run failed (CLI exit code 3): diverged, Zeno guard, saturation past its limit.
    ``termination``: the run's (e.g. "zeno"), "" when the error is not a run's end."""

    def __init__(self, message: str, termination: str = "") -> None:
        self.message, self.termination = message, termination
        super().__init__(message)

    @property
    def headline(self) -> str:
        """The CLI's line after "hyforce: ": ``run failed (zeno): mode chatters ...``
        (``run failed: MESSAGE`` without a termination), the words said once."""
        return f"run failed{f' ({self.termination})' if self.termination else ''}: {self.message}"

    def __reduce__(self) -> tuple[type, tuple[str, str]]:
        return (type(self), (self.message, self.termination))


class OutputError(HyforceError):
    """A result could not be written (CLI exit code 3): ``path`` and the OS reason
    (``strerror``, e.g. "No space left on device"); ``target`` is left as it was."""

    def __init__(self, path: str, reason: str, target: str = "") -> None:
        self.path, self.reason, self.target = path, reason, target
        left = f"; {target} left as it was" if target and target != path else ""
        super().__init__(f"cannot write {path}: {reason}{left}")

    def __reduce__(self) -> tuple[type, tuple[str, str, str]]:
        return (type(self), (self.path, self.reason, self.target))
