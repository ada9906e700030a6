"""The hot routes: task submission and cancellation served without the framework's dispatch.

``POST /api/v1/tasks`` and ``DELETE /api/v1/tasks/{id}`` are what scripts call in bulk. Served
by FastAPI, each request spends more CPU in routing, dependency solving and response
handling than in the service's own work (validation, the estimate, the store), and the
service has one core's worth of Python to share with the control loop. This ASGI app sits in
front of the framework (:class:`~app.api.app.ServiceApp`) and answers exactly those two
routes itself, for requests it can fully handle:

- the same body-size limit as :class:`~app.api.errors.BodyLimit` (413), checked as it reads;
- the same bearer-token check and per-client rate limit as the routes' dependencies
  (:mod:`app.api.deps`), with the same 401/429 bodies and headers;
- the body validated by the same pydantic model (:class:`~app.api.schemas.TaskCreate`);
- the same runtime calls (``submit``, ``cancel``) and the same JSON answers, with the same
  :class:`~app.runtime.intake.RequestError` bodies as the app's error handler.

Whatever it does not fully handle (a body that does not validate, an unusual content type,
an oversized ``Idempotency-Key``, a token problem) is passed to the FastAPI route with the
body it already read, so every error keeps the framework's canonical shape. The FastAPI
routes stay as they are: they describe these endpoints in OpenAPI and answer the rest.
Tests check that the two give the same answers (``tests/service/test_hot_routes.py``).
"""

from __future__ import annotations

from typing import Any

from fastapi import HTTPException
from pydantic import ValidationError
from starlette.types import ASGIApp, Message, Receive, Scope, Send

from app.api.deps import auth_refusal, rate_refusal
from app.api.errors import refuse_too_large, request_error_answer
from app.api.routes.tasks import request_digest, request_of
from app.api.schemas import TaskCreate
from app.jsonio import dumps
from app.runtime.intake import RequestError
from app.runtime.loop import Runtime

TASKS = "/api/v1/tasks"
_TASK_PREFIX = TASKS + "/"
_MAX_KEY = 200
"""Longest ``Idempotency-Key`` accepted (as the route's ``Header(max_length=200)``)."""


class HotTasks:
    """ASGI app serving task creation and cancellation (anything else: ``app``)."""

    def __init__(self, app: ASGIApp, max_bytes: int) -> None:
        self.app = app
        self.max_bytes = max_bytes

    async def __call__(self, scope: Scope, receive: Receive, send: Send) -> None:
        if scope["type"] == "http":
            path = _route_path(scope)
            method = scope["method"]
            if method == "POST" and path == TASKS:
                await self._create(scope, receive, send)
                return
            if method == "DELETE" and path.startswith(_TASK_PREFIX):
                task_id = path[len(_TASK_PREFIX) :]
                if task_id and "/" not in task_id:
                    await self._cancel(scope, receive, send, task_id)
                    return
        await self.app(scope, receive, send)

    async def _create(self, scope: Scope, receive: Receive, send: Send) -> None:
        state = scope["app"].state
        headers = _headers(scope)
        if await self._refused(scope, send, headers):
            return
        body = await _read_body(receive, self.max_bytes)
        if len(body) > self.max_bytes:
            await refuse_too_large(send, len(body), self.max_bytes)
            return
        key = headers.get(b"idempotency-key")
        content_type = headers.get(b"content-type", b"application/json")
        task: TaskCreate | None = None
        if (key is None or len(key) <= _MAX_KEY) and content_type.startswith(b"application/json"):
            try:
                task = TaskCreate.model_validate_json(body)
            except ValidationError:
                task = None
        if task is None:  # the route answers with the framework's canonical error
            scope.setdefault("state", {})["abbra_limited"] = True
            await self.app(scope, _replay(body, receive), send)
            return
        runtime: Runtime = state.runtime
        idempotency_key = None if key is None else key.decode("latin-1")
        digest = None if idempotency_key is None else request_digest(task)
        try:
            record, replayed = await runtime.submit(
                request_of(task), idempotency_key=idempotency_key, request_hash=digest
            )
        except RequestError as exc:
            await _answer_request_error(send, exc)
            return
        extra = [(b"location", f"{TASKS}/{record.id}".encode())]
        if replayed:
            extra.append((b"idempotent-replayed", b"true"))
        await _answer(send, 201, record.public(runtime.now), extra)

    async def _cancel(self, scope: Scope, receive: Receive, send: Send, task_id: str) -> None:
        if await self._refused(scope, send, _headers(scope)):
            return
        runtime: Runtime = scope["app"].state.runtime
        try:
            record = await runtime.cancel(task_id)
        except RequestError as exc:
            await _answer_request_error(send, exc)
            return
        await _answer(send, 200, record.public(runtime.now))

    async def _refused(self, scope: Scope, send: Send, headers: dict[bytes, bytes]) -> bool:
        """Answer 413 for a declared oversized body (as :class:`~app.api.errors.BodyLimit`),
        then 401 or 429 (as the routes' dependencies); whether it answered."""
        declared = headers.get(b"content-length")
        if declared is not None and declared.isdigit() and int(declared) > self.max_bytes:
            await refuse_too_large(send, int(declared), self.max_bytes)
            return True
        refusal = _refusal(scope["app"].state, scope, headers)
        if refusal is not None:
            await _answer_http_error(send, refusal)
            return True
        return False


def _route_path(scope: Scope) -> str:
    """The path inside the app (without a ``root_path`` the server may have put in front)."""
    path: str = scope["path"]
    root: str = scope.get("root_path", "")
    if root and path.startswith(root):
        return path[len(root) :] or "/"
    return path


def _headers(scope: Scope) -> dict[bytes, bytes]:
    return dict(scope["headers"])


def _refusal(state: Any, scope: Scope, headers: dict[bytes, bytes]) -> HTTPException | None:
    """401 or 429 exactly as the routes' ``Mutating`` dependencies would answer, or None."""
    authorization = headers.get(b"authorization")
    refusal = auth_refusal(
        state.settings, None if authorization is None else authorization.decode("latin-1")
    )
    if refusal is not None:
        return refusal
    client = scope.get("client")
    return rate_refusal(state, client[0] if client else "unknown")


async def _read_body(receive: Receive, max_bytes: int) -> bytes:
    """The request body; reading stops once it is over ``max_bytes`` (the caller refuses)."""
    chunks = []
    size = 0
    while True:
        message = await receive()
        if message["type"] != "http.request":
            break
        chunk = message.get("body", b"")
        chunks.append(chunk)
        size += len(chunk)
        if size > max_bytes or not message.get("more_body", False):
            break
    return b"".join(chunks)


def _replay(body: bytes, receive: Receive) -> Receive:
    """A ``receive`` that hands ``body`` over once, then defers to the real one."""
    sent = False

    async def replayed() -> Message:
        nonlocal sent
        if not sent:
            sent = True
            return {"type": "http.request", "body": body, "more_body": False}
        return await receive()

    return replayed


async def _answer(
    send: Send,
    status: int,
    content: Any,
    headers: list[tuple[bytes, bytes]] | None = None,
) -> None:
    body = dumps(content)
    raw = [(b"content-length", str(len(body)).encode()), (b"content-type", b"application/json")]
    await send({"type": "http.response.start", "status": status, "headers": raw + (headers or [])})
    await send({"type": "http.response.body", "body": body})


async def _answer_http_error(send: Send, exc: HTTPException) -> None:
    extra = [(k.lower().encode(), v.encode()) for k, v in (exc.headers or {}).items()]
    await _answer(send, exc.status_code, {"detail": exc.detail}, extra)


async def _answer_request_error(send: Send, exc: RequestError) -> None:
    status, content, headers = request_error_answer(exc)
    extra = [(k.encode(), v.encode()) for k, v in headers]
    await _answer(send, status, content, extra)
