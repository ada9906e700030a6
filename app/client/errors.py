"""Errors the ABBRA client raises: one typed exception per way a call can fail.

The service answers bad requests with a 4xx and a JSON body that says what is wrong
(FastAPI's ``{"detail": "..."}`` or, for validation, ``{"detail": [{"loc": [...], "msg": ...}]}``).
:class:`ApiError` keeps the HTTP status and turns that body into one readable message, naming
the field when the server named one, so a script can branch on ``err.status`` and a person can
read ``str(err)``. :class:`ServerUnreachable` is for the cases where no answer came back at all.
"""

from __future__ import annotations

from typing import Any


class AbbraError(Exception):
    """Base class of every error the client raises."""


class ServerUnreachable(AbbraError):
    """No HTTP answer: connection refused, timeout, DNS failure, broken stream."""

    def __init__(self, url: str, reason: str) -> None:
        super().__init__(f"cannot reach the ABBRA service at {url}: {reason}")
        self.url = url
        self.reason = reason


class ApiError(AbbraError):
    """The service answered with an HTTP error status (4xx or 5xx)."""

    def __init__(
        self,
        status: int,
        message: str,
        *,
        body: Any = None,
        field: str | None = None,
        method: str = "",
        path: str = "",
        retry_after_s: float | None = None,
    ) -> None:
        where = f" on {method} {path}" if method else ""
        super().__init__(f"HTTP {status}{where}: {message}")
        self.status = status
        self.message = message
        self.body = body
        self.field = field
        self.method = method
        self.path = path
        self.retry_after_s = retry_after_s

    @property
    def is_validation(self) -> bool:
        """The request itself was bad (400, 413, 422): fix the input, don't retry."""
        return self.status in (400, 413, 422)


def _field_of(loc: Any) -> str | None:
    """``["body", "target", "x"]`` -> ``"target.x"`` (drop the request-part prefix)."""
    if not isinstance(loc, list | tuple):
        return None
    parts = [str(p) for p in loc]
    if parts and parts[0] in ("body", "query", "path", "header"):
        parts = parts[1:]
    return ".".join(parts) or None


def describe_body(body: Any) -> tuple[str, str | None]:
    """A readable message and the first field named in an error body from the service.

    Understands FastAPI's ``detail`` (a string, a dict or a list of validation errors) and the
    common ``error`` / ``message`` / ``field`` keys; anything else is shown as it came.
    """
    if isinstance(body, dict):
        detail = body.get("detail")
        if isinstance(detail, list) and detail:
            parts: list[str] = []
            first_field: str | None = None
            for item in detail:
                if isinstance(item, dict):
                    msg = str(item.get("msg") or item.get("message") or item)
                    msg = msg.removeprefix("Value error, ")  # pydantic's wrapper of ValueError
                    name = _field_of(item.get("loc")) or item.get("field")
                    if not name and (leading := _leading_field(msg)):
                        name, msg = leading, msg.split(":", 1)[1].strip()
                    first_field = first_field or (str(name) if name else None)
                    parts.append(f"{name}: {msg}" if name else msg)
                else:
                    parts.append(str(item))
            return "; ".join(parts), first_field
        if isinstance(detail, dict):
            return describe_body(detail)
        field = body.get("field")
        field_name = str(field) if field else None
        for key in ("detail", "message", "error"):
            value = body.get(key)
            if isinstance(value, str) and value:
                if field_name and not value.startswith(field_name):
                    return f"{field_name}: {value}", field_name
                return value, field_name or _leading_field(value)
        return str(body), field_name
    if isinstance(body, str) and body:
        return body[:500], None
    return "no details given", None


def _leading_field(message: str) -> str | None:
    """``"target: (3.0, 4.0) is inside a wall"`` -> ``"target"`` (the service's convention)."""
    head, sep, _ = message.partition(":")
    if sep and head and " " not in head.strip() and len(head) <= 40:
        return head.strip()
    return None
