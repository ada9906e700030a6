"""What every request must be before it reaches a route (ASGI middleware); the first rule
broken is refused in the error shape of :mod:`app.api.errors`.

Why the rules: two Authorization headers are ambiguous (which one did the token check read?).
A browser page on another site can reach 127.0.0.1 with the operator's network position, so
changes and the stream are refused when their ``Origin`` is neither the service's own nor in
``--allow-origin`` (scripts send none); a mutating body must be declared JSON, so an HTML
form or a ``text/plain`` "simple request" is never parsed as a task. Bodies are counted as
they are read too, since a chunked body declares no length.
"""

from __future__ import annotations

from starlette.datastructures import Headers
from starlette.exceptions import HTTPException
from starlette.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.settings import Settings

MUTATING = frozenset({"POST", "PUT", "PATCH", "DELETE"})


class Gate:
    def __init__(self, app: ASGIApp, settings: Settings) -> None:
        self.app = app
        self.allow_origins = {o.rstrip("/").lower() for o in settings.allow_origins}
        self.max_bytes = settings.max_body_bytes
        self.batch_bytes = settings.max_batch_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] not in ("http", "websocket"):
            await self.app(scope, receive, send)
            return
        limit = self.batch_bytes if scope["path"] == "/api/v1/tasks:batch" else self.max_bytes
        problem = self.problem(scope, limit)
        if problem is None:
            await self.app(scope, counted(receive, limit), send)
        elif scope["type"] == "websocket":  # before accept: the server answers the handshake 403
            await send({"type": "websocket.close", "code": 1008, "reason": problem[1][:120]})
        else:
            status, detail, field = problem
            await JSONResponse({"detail": detail, "field": field}, status)(scope, receive, send)

    def problem(self, scope: Scope, limit: int) -> tuple[int, str, str] | None:
        """(status, detail, field) of the first rule the request breaks, else ``None``."""
        headers = Headers(scope=scope)
        if len(headers.getlist("authorization")) > 1:
            return 400, "authorization: send one Authorization header, not several", "Authorization"
        method = scope.get("method", "GET")
        origin = headers.get("origin")
        changes = scope["type"] == "websocket" or method in MUTATING
        if changes and origin is not None and not self.origin_ok(origin, scope, headers):
            why = "same origin only; the operator can allow it with --allow-origin"
            detail = f"origin: requests from {origin[:100]} may not change this robot ({why})"
            return 403, detail, "Origin"
        length = headers.get("content-length", "").strip()
        has_body = "transfer-encoding" in headers or length not in ("", "0")
        if method in MUTATING and has_body:  # a WebSocket handshake has no method
            media = headers.get("content-type", "").split(";", 1)[0].strip().lower()
            if media != "application/json" and not media.endswith("+json"):
                got = media[:60] or "none"
                detail = f"content-type: send the body as application/json (got {got})"
                return 415, detail, "content-type"
        if scope["type"] == "http" and length.isdigit() and int(length) > limit:
            return 413, TooLarge(int(length), limit).detail, "body"
        return None

    def origin_ok(self, origin: str, scope: Scope, headers: Headers) -> bool:
        text = origin.rstrip("/").lower()
        if text in self.allow_origins:
            return True
        host = headers.get("host")
        secure = scope.get("scheme") in ("https", "wss")
        return host is not None and text == f"{'https' if secure else 'http'}://{host.lower()}"


def counted(receive: Receive, limit: int) -> Receive:
    """``receive``, raising :class:`TooLarge` once the body read passes ``limit`` (a
    WebSocket's messages have no ``body``)."""
    size = 0

    async def read() -> Message:
        nonlocal size
        message = await receive()
        size += len(message.get("body", b""))
        if size > limit:
            raise TooLarge(size, limit)
        return message

    return read


class TooLarge(HTTPException):
    """413 for a body that passes the limit while a route reads it: FastAPI lets an
    HTTPException out of the body read (any other error would become its 400), and
    :mod:`app.api.errors` answers it with the field named."""

    def __init__(self, size: int, limit: int) -> None:
        super().__init__(413, f"body: {size} bytes is more than the limit of {limit} bytes")
