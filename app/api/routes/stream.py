"""``WS /api/v1/stream``: a ``snapshot`` first, then ``auction``, ``robot``, ``task`` and
``metrics`` messages (shapes in :mod:`app.runtime.views`), each client drained from its own
queue in the hub (:mod:`app.runtime.hub` says why a slow client cannot delay the loop).
"""

from __future__ import annotations

import asyncio
import collections
import contextlib
from typing import Any, Protocol

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse

from app.api.deps import authorized
from app.runtime.hub import Hub, Subscriber

router = APIRouter(tags=["stream"])


class StreamSource(Protocol):
    """What the stream serves (``app.state.stream``): the robot's shell, or the fleet."""

    @property
    def hub(self) -> Hub: ...

    def snapshot(self) -> dict[str, Any] | str: ...


@router.websocket("/stream")
async def stream(websocket: WebSocket) -> None:
    source: StreamSource = websocket.app.state.stream
    if not authorized(websocket, websocket.query_params.get("token")):
        await _deny(websocket, 401, "authorization: the stream needs ?token= or a bearer token")
        return
    per_client: collections.Counter[str] = websocket.app.state.streams_per_client
    client = websocket.client.host if websocket.client is not None else "unknown"
    limit = websocket.app.state.settings.max_streams_per_client
    if per_client[client] >= limit:
        await _deny(websocket, 429, f"stream: {client} already has {limit} streams open")
        return
    per_client[client] += 1
    try:
        await _serve(websocket, source)
    finally:
        per_client -= collections.Counter([client])  # in place; a client at 0 leaves


async def _deny(websocket: WebSocket, status: int, detail: str) -> None:
    """Refuse the handshake with an HTTP answer (uvicorn has the denial extension)."""
    await websocket.send_denial_response(JSONResponse({"detail": detail}, status_code=status))


async def _serve(websocket: WebSocket, source: StreamSource) -> None:
    await websocket.accept()
    hub, connected = source.hub, websocket.app.state.web_metrics.stream_clients
    sub = hub.subscribe(first=source.snapshot())
    connected.set(len(hub))
    clients: set[asyncio.Task[None]] = websocket.app.state.stream_tasks
    sender = asyncio.create_task(_send(websocket, sub), name="abbra-stream-sender")
    receiver = asyncio.create_task(_drain(websocket), name="abbra-stream-receiver")
    clients.update((sender, receiver))
    try:
        await asyncio.wait((sender, receiver), return_when=asyncio.FIRST_COMPLETED)
    finally:
        hub.unsubscribe(sub)
        connected.set(len(hub))
        for task in (sender, receiver):
            task.cancel()
            with contextlib.suppress(BaseException):
                await task
            clients.discard(task)
        with contextlib.suppress(Exception):
            await websocket.close()


async def _send(websocket: WebSocket, sub: Subscriber) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
        while True:
            await websocket.send_text(await sub.get())


async def _drain(websocket: WebSocket) -> None:
    """Read (and ignore) what the client sends, to notice when it goes away."""
    with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
