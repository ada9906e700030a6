"""A reverse proxy that serves an ABBRA server under a path prefix (``/robot/...``), the way
a site might mount the dashboard. HTTP is forwarded with httpx, the stream is bridged frame
by frame with the ``websockets`` client. Just enough to prove the page uses relative URLs.
"""

from __future__ import annotations

import asyncio
import contextlib
import threading
import time
from typing import Any

import httpx
import uvicorn
import websockets
from starlette.applications import Starlette
from starlette.requests import Request
from starlette.responses import RedirectResponse, Response
from starlette.routing import Route, WebSocketRoute
from starlette.websockets import WebSocket, WebSocketDisconnect

from tests.browser.harness import free_port

HOP_HEADERS = {"connection", "keep-alive", "transfer-encoding", "content-length", "host"}


def create_proxy(upstream: str, prefix: str) -> Starlette:
    """``upstream`` like ``http://127.0.0.1:8000/``; ``prefix`` like ``/robot``."""

    async def http(request: Request) -> Response:
        path = request.path_params.get("path", "")
        async with httpx.AsyncClient(base_url=upstream, timeout=10.0) as client:
            r = await client.request(
                request.method,
                "/" + path,
                params=request.query_params,
                content=await request.body(),
                # Host passes through, as nginx's ``proxy_set_header Host $host`` does: the
                # service checks a browser's Origin against it.
                headers={
                    k: v
                    for k, v in request.headers.items()
                    if k.lower() not in HOP_HEADERS - {"host"}
                },
            )
        headers = {k: v for k, v in r.headers.items() if k.lower() not in HOP_HEADERS}
        headers.pop("content-encoding", None)
        return Response(r.content, status_code=r.status_code, headers=headers)

    async def bare(request: Request) -> Response:
        return RedirectResponse(prefix + "/")

    async def stream(ws: WebSocket) -> None:
        url = upstream.replace("http://", "ws://").rstrip("/") + "/api/v1/stream"
        if ws.url.query:
            url += "?" + ws.url.query
        async with websockets.connect(url) as up:
            await ws.accept()

            async def down() -> None:
                async for frame in up:
                    await ws.send_text(frame if isinstance(frame, str) else frame.decode())

            async def upward() -> None:
                with contextlib.suppress(WebSocketDisconnect):
                    while True:
                        await up.send(await ws.receive_text())

            tasks = [asyncio.create_task(down()), asyncio.create_task(upward())]
            _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
            for t in pending:
                t.cancel()

    return Starlette(
        routes=[
            WebSocketRoute(prefix + "/api/v1/stream", stream),
            Route(prefix, bare),
            Route(prefix + "/{path:path}", http, methods=["GET", "POST", "DELETE", "PUT"]),
        ]
    )


class PrefixProxy:
    """The proxy running in a thread on a free port; ``url`` ends with the prefix and a slash."""

    def __init__(self, upstream: str, prefix: str = "/robot") -> None:
        port = free_port()
        self.url = f"http://127.0.0.1:{port}{prefix}/"
        config = uvicorn.Config(
            create_proxy(upstream, prefix), host="127.0.0.1", port=port, log_level="warning"
        )
        self._server = uvicorn.Server(config)
        self._thread = threading.Thread(target=self._server.run, daemon=True)

    def __enter__(self) -> PrefixProxy:
        self._thread.start()
        deadline = time.monotonic() + 20
        while not self._server.started:
            if time.monotonic() > deadline:
                raise RuntimeError("the prefix proxy did not start")
            time.sleep(0.05)  # poll interval while uvicorn binds
        return self

    def __exit__(self, *exc: Any) -> None:
        self._server.should_exit = True
        self._thread.join(timeout=10)
