"""``WS /api/v1/stream``: a ``snapshot`` first, then ``auction``, ``robot``, ``task`` and
``metrics`` messages (shapes in :mod:`app.runtime.views`).

Each client gets its own bounded queue in the hub (the snapshot is queued first, so nothing
can overtake it) and a sender task that drains it. The hub is fed once per cycle from the
loop's thread (:class:`~app.runtime.hub.StreamFeed`), so a slow client loses its oldest
frames and never delays the loop or other clients. With ``ABBRA_API_TOKEN`` set the
handshake needs the token (``?token=`` or a bearer header) and is refused with HTTP 401.
"""

from __future__ import annotations

import asyncio
import contextlib
from typing import Any

from fastapi import APIRouter, WebSocket, WebSocketDisconnect
from fastapi.responses import JSONResponse

from app.api.deps import Shell, websocket_token_ok
from app.runtime import views
from app.runtime.hub import Subscriber

router = APIRouter(tags=["stream"])


@router.websocket("/stream")
async def stream(websocket: WebSocket) -> None:
    shell: Shell = websocket.app.state.shell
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
    hub, control = shell.hub, shell.control
    sub = hub.subscribe(first=snapshot_of(shell))
    control.metrics.stream_clients.set(len(hub))
    clients: set[asyncio.Task[None]] = websocket.app.state.stream_tasks
    sender = asyncio.create_task(_send(websocket, sub), name="abbra-stream-sender")
    receiver = asyncio.create_task(_drain(websocket), name="abbra-stream-receiver")
    clients.update((sender, receiver))
    try:
        await asyncio.wait((sender, receiver), return_when=asyncio.FIRST_COMPLETED)
    finally:
        hub.unsubscribe(sub)
        control.metrics.stream_clients.set(len(hub))
        for task in (sender, receiver):
            task.cancel()
            with contextlib.suppress(BaseException):
                await task
            clients.discard(task)
        with contextlib.suppress(Exception):
            await websocket.close()


def snapshot_of(shell: Shell) -> dict[str, Any]:
    """The ``snapshot`` message of the shell's latest state."""
    control = shell.control
    return views.snapshot_message(
        shell.state,
        world=control.world,
        resources=control.resources,
        clock=control.clock,
        settings=shell.settings,
        summary=control.metrics.summary(),
        clients=len(shell.hub),
        dropped=shell.hub.dropped,
    )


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
