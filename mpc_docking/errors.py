"""Exceptions raised by mpc-docking."""

from __future__ import annotations


class MpcDockingError(Exception):
    """Base class of all errors raised on purpose by this package."""


class ScenarioError(MpcDockingError, ValueError):
    """A scenario file is malformed: names the field, the offending value and the reason."""

    def __init__(self, field: str, value: object, reason: str, *, source: str = "") -> None:
        self.field = field
        self.value = value
        self.reason = reason
        self.source = source
        where = f"{source}: " if source else ""
        super().__init__(f"{where}{field} = {value!r}: {reason}")


class ResultDirError(MpcDockingError, ValueError):
    """A result directory cannot be reported on (missing, empty, a truncated or corrupt
    file); the message is one line naming the file and the problem."""
