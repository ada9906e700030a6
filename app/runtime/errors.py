"""Why the runtime refuses a command: domain errors that name the field, never an HTTP code.

The API maps each class to a status (``app.api.errors``). ``field`` is the offending request
field (``"target"``, ``"[3].target"`` in a batch) or ``None``.
"""

from __future__ import annotations


class RequestError(Exception):
    """A command the runtime refuses."""

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message, field)  # both in ``args``: the error pickles
        self.message = message
        self.field = field

    def __str__(self) -> str:
        return self.message


class Rejected(RequestError):
    """The request is invalid for this robot and world."""


class NotFound(RequestError):
    """No such task."""


class Conflict(RequestError):
    """The request contradicts what already happened (finished task, reused key)."""


class TooMany(RequestError):
    """A limit was reached (active tasks)."""


class Unavailable(RequestError):
    """The runtime cannot take it right now (the store failed, the loop is stopping)."""
