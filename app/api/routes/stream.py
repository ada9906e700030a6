"""``WS /api/v1/stream``: a ``snapshot`` first, then ``auction``, ``robot``, ``task`` and
``metrics`` messages (shapes in interfaces.md section 4).

Each client gets its own bounded queue in the hub (the snapshot is queued first, so nothing
can overtake it) and a sender task that drains it; the loop only ever enqueues, so a slow
client loses its oldest frames and never delays the loop or other clients. The senders share
the event loop with the control loop, so near the loop's next wake-up (the last
``QUIET_SHARE`` of its tick) they hold their frames and send them right after the cycle: a
wake-up is then never queued behind a burst of sends to many clients. With
``ABBRA_API_TOKEN`` set the handshake needs the token (``?token=`` or a bearer header) and is
refused with HTTP 401 otherwise.
"""

from __future__ import annotations

import asyncio
import contextlib

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse

from app.api.deps import websocket_token_ok
from app.runtime.hub import Subscriber
from app.runtime.loop import Runtime

router = APIRouter(tags=["stream"])

QUIET_SHARE = 0.35
"""Share of each loop tick, before the next wake-up, in which senders hold their frames."""


@router.websocket("/stream")
async def stream(websocket: WebSocket) -> None:
    runtime: Runtime = websocket.app.state.runtime
    if not websocket_token_ok(websocket):
        denial = JSONResponse(
            {"detail": "authorization: the stream needs ?token= or a bearer token"},
            status_code=401,
        )
        if "websocket.http.response" in websocket.scope.get("extensions", {}):
            await websocket.send_denial_response(denial)
        else:
            await websocket.close(code=4401, reason="unauthorized")
        return
    await websocket.accept()
    sub = runtime.hub.subscribe(first=runtime.views.snapshot_message())
    runtime.metrics.stream_clients.set(len(runtime.hub))
    clients: set[asyncio.Task[None]] = websocket.app.state.stream_tasks
    sender = asyncio.create_task(_send(websocket, sub, runtime), name="abbra-stream-sender")
    receiver = asyncio.create_task(_drain(websocket), name="abbra-stream-receiver")
    clients.update((sender, receiver))
    try:
        await asyncio.wait((sender, receiver), return_when=asyncio.FIRST_COMPLETED)
    finally:
        runtime.hub.unsubscribe(sub)
        runtime.metrics.stream_clients.set(len(runtime.hub))
        for task in (sender, receiver):
            task.cancel()
            with contextlib.suppress(BaseException):
                await task
            clients.discard(task)
        with contextlib.suppress(Exception):
            await websocket.close()


async def _send(websocket: WebSocket, sub: Subscriber, runtime: Runtime) -> None:
    with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
        while True:
            text = await sub.get()
            await runtime.clear_of_the_loop(QUIET_SHARE * runtime.tick_s)
            await websocket.send_text(text)


async def _drain(websocket: WebSocket) -> None:
    """Read (and ignore) what the client sends, to notice when it goes away."""
    with contextlib.suppress(WebSocketDisconnect, RuntimeError, OSError):
        while True:
            message = await websocket.receive()
            if message["type"] == "websocket.disconnect":
                return
