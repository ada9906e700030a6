"""Error bodies: every refusal is JSON that names the problem (and the field, when known).

* the runtime's domain errors (:mod:`app.runtime.errors`) -> the status :data:`STATUS`
  gives them, with ``{"detail": "field: problem", "field": "field"}``;
* pydantic's request validation -> 422 ``{"detail": [{"loc", "msg", "type"}], "field"}``,
  ``field`` naming the first error's place (``"target.x"``, ``"[3].target"`` in a batch);
* a body larger than the limit -> 413 (see :class:`BodyLimit`).
"""

from __future__ import annotations

import json
import math
from typing import Any

from fastapi import FastAPI, Request
from fastapi.encoders import jsonable_encoder
from fastapi.exceptions import RequestValidationError
from fastapi.responses import JSONResponse
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.runtime.errors import Conflict, NotFound, Rejected, RequestError, TooMany, Unavailable

STATUS = {Rejected: 422, NotFound: 404, Conflict: 409, TooMany: 429, Unavailable: 503}


def _json_safe(value: Any) -> Any:
    """Non-finite floats (which JSON cannot carry) become strings such as ``"NaN"``, and
    strings that are not valid Unicode are escaped."""
    if isinstance(value, float) and not math.isfinite(value):
        return repr(value).replace("nan", "NaN").replace("inf", "Infinity")
    if isinstance(value, str):  # a lone surrogate (``"\ud800"`` in the JSON) cannot be encoded
        return value.encode("utf-8", "backslashreplace").decode("utf-8")
    if isinstance(value, dict):
        return {str(k): _json_safe(v) for k, v in value.items()}
    if isinstance(value, list | tuple):
        return [_json_safe(v) for v in value]
    return value


def install_handlers(app: FastAPI) -> None:
    @app.exception_handler(RequestValidationError)
    async def _validation_error(request: Request, exc: RequestValidationError) -> JSONResponse:
        errors = _json_safe(jsonable_encoder(exc.errors()))
        field = _place(errors[0]["loc"]) if errors else None
        return JSONResponse({"detail": errors, "field": field}, status_code=422)

    @app.exception_handler(RequestError)
    async def _request_error(request: Request, exc: RequestError) -> JSONResponse:
        status = STATUS.get(type(exc), 400)
        headers = {"retry-after": "1"} if status == 429 else None
        body = {"detail": exc.message, "field": exc.field}
        return JSONResponse(body, status_code=status, headers=headers)


def _place(loc: Any) -> str | None:
    """``("body", 3, "target", "x")`` -> ``"[3].target.x"``; ``("body",)`` -> ``"body"``."""
    parts = list(loc)
    if len(parts) > 1 and parts[0] in ("body", "query", "path", "header"):
        del parts[0]
    out = ""
    for p in parts:
        out += f"[{p}]" if isinstance(p, int) else (f".{p}" if out else str(p))
    return out or None


class _TooLarge(Exception):
    pass


class BodyLimit:
    """ASGI middleware: refuse request bodies over ``max_bytes`` with 413 (declared or not)."""

    def __init__(self, app: ASGIApp, max_bytes: int, large: tuple[str, int] | None = None) -> None:
        self.app = app
        self.max_bytes = max_bytes
        self.large = dict([large] if large else [])
        """Path -> limit: one path that takes larger bodies (the task batch)."""

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] != "http":
            await self.app(scope, receive, send)
            return
        max_bytes = self.large.get(scope.get("path", ""), self.max_bytes)
        declared = dict(scope.get("headers") or []).get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > max_bytes:
            await _refuse(send, int(declared), max_bytes)
            return
        seen = 0
        started = False
        too_large = False

        async def counted() -> Message:
            nonlocal seen, too_large
            message = await receive()
            if message["type"] == "http.request":
                seen += len(message.get("body", b""))
                if seen > max_bytes:
                    too_large = True
                    raise _TooLarge
            return message

        async def tracked(message: Message) -> None:
            nonlocal started
            if too_large:  # the app turned our exception into some error: answer 413
                if message["type"] == "http.response.start" and not started:
                    started = True
                    await _refuse(send, seen, max_bytes)
                return
            if message["type"] == "http.response.start":
                started = True
            await send(message)

        try:
            await self.app(scope, counted, tracked)
        except _TooLarge:
            if not started:
                await _refuse(send, seen, max_bytes)


async def _refuse(send: Send, size: int, max_bytes: int) -> None:
    detail = f"body: {size} bytes is more than the limit of {max_bytes} bytes"
    await send_error(send, 413, detail, "body")


async def send_error(send: Send, status: int, detail: str, field: str | None) -> None:
    """A JSON error answer written straight to ASGI (for middleware, before any route)."""
    body = json.dumps({"detail": detail, "field": field}).encode()
    headers = [(b"content-type", b"application/json"), (b"content-length", str(len(body)).encode())]
    await send({"type": "http.response.start", "status": status, "headers": headers})
    await send({"type": "http.response.body", "body": body})
