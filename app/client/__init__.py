"""A small Python client of the ABBRA service (sync and async, over httpx and websockets).

``AbbraClient`` / ``AsyncAbbraClient`` cover the HTTP surface of DESIGN.md; ``client.stream()``
iterates the WebSocket stream; errors are :class:`ApiError` (HTTP status and the server's
message) or :class:`ServerUnreachable`. The ``abbra task|watch|estop|release`` verbs
(``app.client.cli``) are built on it.
"""

from __future__ import annotations

from app.client.calls import Call, Calls
from app.client.client import DEFAULT_URL, AbbraClient, AsyncAbbraClient
from app.client.errors import AbbraError, ApiError, ServerUnreachable
from app.client.payloads import task_body
from app.client.stream import AsyncStream, Stream, stream_url

__all__ = [
    "DEFAULT_URL",
    "AbbraClient",
    "AbbraError",
    "ApiError",
    "AsyncAbbraClient",
    "AsyncStream",
    "Call",
    "Calls",
    "ServerUnreachable",
    "Stream",
    "stream_url",
    "task_body",
]
