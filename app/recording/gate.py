"""A token check in front of the Foxglove server, which has none of its own.

:class:`TokenGate` listens on the public Foxglove port (its own thread and asyncio loop,
the ``websockets`` server), refuses the handshake with 401 unless the client shows the API
token (``Authorization: Bearer <token>``, or ``?token=<token>`` for the Foxglove app, which
cannot set headers), and otherwise opens a connection to the SDK's server on loopback with
the client's subprotocol and relays frames both ways until either side closes.
"""

from __future__ import annotations

import asyncio
import contextlib
import hmac
import threading
from http import HTTPStatus
from urllib.parse import parse_qs, urlsplit

from websockets.asyncio.client import ClientConnection, connect
from websockets.asyncio.server import Server, ServerConnection, serve
from websockets.datastructures import Headers
from websockets.exceptions import ConnectionClosed
from websockets.http11 import Request, Response

SUBPROTOCOLS = ["foxglove.sdk.v1"]
"""What the SDK's server speaks (it refuses the older foxglove.websocket.v1)."""
MAX_FRAME = 64 << 20


def presented_token(request: Request) -> str | None:
    auth = request.headers.get("Authorization", "")
    if auth.lower().startswith("bearer "):
        return auth[7:].strip()
    values = parse_qs(urlsplit(request.path).query).get("token")
    return values[0] if values else None


class TokenGate:
    """Admit clients that show ``token``; relay them to ``127.0.0.1:upstream_port``."""

    def __init__(self, host: str, port: int, *, upstream_port: int, token: str) -> None:
        self.upstream = f"ws://127.0.0.1:{upstream_port}"
        self.token = token
        self._loop = asyncio.new_event_loop()
        self._server: Server | None = None
        self._ready = threading.Event()
        self._error: BaseException | None = None
        self._thread = threading.Thread(
            target=self._run, args=(host, port), name="abbra-foxglove-gate", daemon=True
        )
        self._thread.start()
        self._ready.wait(10.0)
        if self._error is not None:
            raise self._error
        assert self._server is not None
        self.port: int = self._server.sockets[0].getsockname()[1]

    def _run(self, host: str, port: int) -> None:
        asyncio.set_event_loop(self._loop)

        async def start() -> Server:
            return await serve(
                self._relay,
                host,
                port,
                subprotocols=SUBPROTOCOLS,  # type: ignore[arg-type]
                process_request=self._check,
                max_size=MAX_FRAME,
            )

        try:
            self._server = self._loop.run_until_complete(start())
        except BaseException as exc:
            self._error = exc
            self._ready.set()
            return
        self._ready.set()
        self._loop.run_forever()

    def _check(self, connection: ServerConnection, request: Request) -> Response | None:
        got = presented_token(request)
        if got is not None and hmac.compare_digest(got.encode(), self.token.encode()):
            return None
        return Response(
            HTTPStatus.UNAUTHORIZED.value,
            "Unauthorized",
            Headers({"Content-Type": "application/json", "WWW-Authenticate": "Bearer"}),
            b'{"detail": "missing or wrong token (Authorization: Bearer, or ?token=)"}',
        )

    async def _relay(self, client: ServerConnection) -> None:
        proto = client.subprotocol or SUBPROTOCOLS[0]
        async with connect(self.upstream, subprotocols=[proto], max_size=MAX_FRAME) as up:  # type: ignore[list-item]
            await _pipe_both(client, up)

    def close(self) -> None:
        async def stop() -> None:
            if self._server is not None:
                self._server.close()
                await self._server.wait_closed()

        if self._thread.is_alive():
            fut = asyncio.run_coroutine_threadsafe(stop(), self._loop)
            with contextlib.suppress(Exception):
                fut.result(5.0)
            self._loop.call_soon_threadsafe(self._loop.stop)
            self._thread.join(5.0)


async def _pipe_both(a: ServerConnection, b: ClientConnection) -> None:
    async def pipe(src: ServerConnection | ClientConnection,
                   dst: ServerConnection | ClientConnection) -> None:  # fmt: skip
        with contextlib.suppress(ConnectionClosed):
            async for frame in src:
                await dst.send(frame)

    tasks = [asyncio.create_task(pipe(a, b)), asyncio.create_task(pipe(b, a))]
    _, pending = await asyncio.wait(tasks, return_when=asyncio.FIRST_COMPLETED)
    for t in pending:
        t.cancel()
    await a.close()
    await b.close()
