"""The service's WebSocket stream (``/api/v1/stream``) as an iterator of JSON messages.

The service sends a ``snapshot`` first, then ``auction``, ``robot``, ``task`` and ``metrics``
messages as things change (each a JSON object with a ``type``). :class:`Stream` (blocking) and
:class:`AsyncStream` (asyncio) connect with the bearer token, optionally keep only some
types, and translate failures into the client's errors: a refused handshake becomes
:class:`~app.client.errors.ApiError` with its HTTP status (401 without a good token); a server
that goes away mid-stream ends the iteration when it closed cleanly and raises
:class:`~app.client.errors.ServerUnreachable` otherwise. ``recv(timeout_s=...)`` raises
``TimeoutError`` when nothing arrives in time, so tests and scripts never wait forever.
"""

from __future__ import annotations

import asyncio
import contextlib
import json
import time
from collections.abc import AsyncIterator, Collection, Iterator
from types import TracebackType
from typing import Any, Self
from urllib.parse import urlsplit, urlunsplit

from websockets.asyncio.client import ClientConnection as AsyncConnection
from websockets.asyncio.client import connect as async_connect
from websockets.exceptions import ConnectionClosed, InvalidHandshake, InvalidStatus
from websockets.sync.client import ClientConnection as SyncConnection
from websockets.sync.client import connect as sync_connect

from app.client.errors import ApiError, ServerUnreachable, describe_body

STREAM_PATH = "/api/v1/stream"
NORMAL_CLOSE = frozenset({1000, 1001})
MAX_MESSAGE_BYTES = 16 * 1024 * 1024

Message = dict[str, Any]


def stream_url(base_url: str) -> str:
    """``http://host:8000`` -> ``ws://host:8000/api/v1/stream`` (https -> wss)."""
    parts = urlsplit(base_url)
    scheme = {"http": "ws", "https": "wss", "ws": "ws", "wss": "wss"}.get(parts.scheme)
    if scheme is None:
        raise ValueError(f"url: must start with http:// or https://, got {base_url!r}")
    path = parts.path.rstrip("/") + STREAM_PATH
    return urlunsplit((scheme, parts.netloc, path, "", ""))


def _handshake_error(url: str, err: Exception) -> Exception:
    if isinstance(err, InvalidStatus):
        response = err.response
        body: Any = response.body.decode("utf-8", "replace") if response.body else ""
        with contextlib.suppress(ValueError):
            body = json.loads(body) if body else body
        message, field = describe_body(body)
        if message == "no details given":
            message = response.reason_phrase or "the server refused the stream"
        return ApiError(
            response.status_code, message, body=body, field=field, method="GET", path=STREAM_PATH
        )
    return ServerUnreachable(url, str(err) or type(err).__name__)


def _closed_error(url: str, err: ConnectionClosed) -> Exception | None:
    """None for a clean close (the iteration ends), else the error to raise."""
    frame = err.rcvd
    if frame is None:
        return ServerUnreachable(url, "the connection dropped")
    if frame.code in NORMAL_CLOSE:
        return None
    if 4000 <= frame.code < 5000:
        # The convention for application close codes: 4000 + the HTTP status (4401, 4403...).
        return ApiError(frame.code - 4000, frame.reason or "stream closed", path=STREAM_PATH)
    if frame.code == 1008:
        return ApiError(401, frame.reason or "policy violation", path=STREAM_PATH)
    return ServerUnreachable(url, f"stream closed ({frame.code} {frame.reason})".strip())


def _decode(raw: str | bytes) -> Message:
    try:
        value = json.loads(raw)
    except ValueError:
        text = raw if isinstance(raw, str) else raw.decode("utf-8", "replace")
        return {"type": "unknown", "raw": text[:1000]}
    if not isinstance(value, dict):
        return {"type": "unknown", "value": value}
    return value


class _Filter:
    """What both streams share: where to connect, and which messages to keep."""

    def __init__(
        self,
        url: str,
        *,
        headers: dict[str, str] | None = None,
        types: Collection[str] | None = None,
        open_timeout_s: float = 10.0,
    ) -> None:
        self.url = url
        self.types = frozenset(types) if types else None
        self._headers = headers or {}
        self._open_timeout_s = open_timeout_s

    def _wanted(self, raw: str | bytes) -> Message | None:
        message = _decode(raw)
        if self.types is None or message.get("type") in self.types:
            return message
        return None


class Stream(_Filter):
    """A blocking connection to the stream; a context manager and an iterator of messages."""

    _ws: SyncConnection | None = None

    def open(self) -> Self:
        try:
            connection = sync_connect(
                self.url,
                additional_headers=self._headers,
                open_timeout=self._open_timeout_s,
                max_size=MAX_MESSAGE_BYTES,
                proxy=None,
            )
            # Entering the connection is the supported (non-legacy) way to hold it open.
            self._ws = connection.__enter__()
        except (InvalidHandshake, OSError, TimeoutError) as err:
            raise _handshake_error(self.url, err) from err
        return self

    def __enter__(self) -> Self:
        return self.open()

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        if self._ws is not None:
            self._ws.close()
            self._ws = None

    def recv(self, timeout_s: float | None = None) -> Message | None:
        """The next message of a wanted type; None when the server closed cleanly."""
        if self._ws is None:
            self.open()
        assert self._ws is not None
        deadline = None if timeout_s is None else time.monotonic() + timeout_s
        while True:
            left_s = None if deadline is None else max(0.0, deadline - time.monotonic())
            try:
                raw = self._ws.recv(timeout=left_s)
            except ConnectionClosed as err:
                problem = _closed_error(self.url, err)
                if problem is None:
                    return None
                raise problem from err
            if (message := self._wanted(raw)) is not None:
                return message

    def __iter__(self) -> Iterator[Message]:
        while (message := self.recv()) is not None:
            yield message


class AsyncStream(_Filter):
    """The asyncio twin of :class:`Stream`: ``async with``, ``async for``, ``await recv()``."""

    _ws: AsyncConnection | None = None

    async def open(self) -> Self:
        try:
            self._ws = await async_connect(
                self.url,
                additional_headers=self._headers,
                open_timeout=self._open_timeout_s,
                max_size=MAX_MESSAGE_BYTES,
                proxy=None,
            )
        except (InvalidHandshake, OSError, TimeoutError) as err:
            raise _handshake_error(self.url, err) from err
        return self

    async def __aenter__(self) -> Self:
        return await self.open()

    async def __aexit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.close()

    async def close(self) -> None:
        if self._ws is not None:
            await self._ws.close()
            self._ws = None

    async def recv(self, timeout_s: float | None = None) -> Message | None:
        """The next message of a wanted type; None when the server closed cleanly."""
        if self._ws is None:
            await self.open()
        assert self._ws is not None
        async with asyncio.timeout(timeout_s):
            while True:
                try:
                    raw = await self._ws.recv()
                except ConnectionClosed as err:
                    problem = _closed_error(self.url, err)
                    if problem is None:
                        return None
                    raise problem from err
                if (message := self._wanted(raw)) is not None:
                    return message

    def __aiter__(self) -> AsyncIterator[Message]:
        return self._messages()

    async def _messages(self) -> AsyncIterator[Message]:
        while (message := await self.recv()) is not None:
            yield message
