"""The Python client of the ABBRA service: :class:`AbbraClient` and :class:`AsyncAbbraClient`.

Both speak the HTTP surface of DESIGN.md (``/api/v1``) over httpx. Every operation is
written once, in :mod:`app.client.operations`, as a generator of effects (an HTTP
:class:`~app.client.calls.Call`, opening the stream, receiving a message); each class here is
only an interpreter of those effects, blocking or asyncio, and its methods are the operations
bound to it (``get_task = blocking(operations.get_task)``)::

    with AbbraClient("http://127.0.0.1:8000", token=None) as robot:
        task = robot.create_task("goto", target=(3, 4), deadline_s=120, label="kitchen")
        print(task["id"], task["estimate"])
        with robot.stream(types={"task"}) as stream:
            for message in stream:  # a snapshot first, then changes
                ...

An HTTP error status raises :class:`~app.client.errors.ApiError` (status, the server's message,
the field it names); no answer at all raises :class:`~app.client.errors.ServerUnreachable`.
Values are the service's JSON as dicts (see the task shape in DESIGN.md).
"""

from __future__ import annotations

import contextlib
import os
from collections.abc import Callable, Collection, Coroutine
from functools import wraps
from types import TracebackType
from typing import Any, Concatenate, ParamSpec, Self, TypeVar

import httpx

from app.client import operations as ops
from app.client.calls import Call, decode, default_headers
from app.client.errors import ServerUnreachable
from app.client.operations import Effect, Operation, Subscribe
from app.client.stream import AsyncStream, Stream, stream_url

DEFAULT_URL = "http://127.0.0.1:8000"
URL_ENV = "ABBRA_URL"
TOKEN_ENV = "ABBRA_API_TOKEN"

P = ParamSpec("P")
T = TypeVar("T")


def default_url() -> str:
    """``$ABBRA_URL`` or the service's default address."""
    return os.environ.get(URL_ENV) or DEFAULT_URL


def blocking(op: Callable[P, Operation[T]]) -> Callable[Concatenate[AbbraClient, P], T]:
    """The operation as a method of the blocking client."""

    @wraps(op)
    def method(self: AbbraClient, /, *args: P.args, **kwargs: P.kwargs) -> T:
        return self.run(op(*args, **kwargs))

    return method


def awaitable(
    op: Callable[P, Operation[T]],
) -> Callable[Concatenate[AsyncAbbraClient, P], Coroutine[Any, Any, T]]:
    """The operation as a coroutine method of the asyncio client."""

    @wraps(op)
    async def method(self: AsyncAbbraClient, /, *args: P.args, **kwargs: P.kwargs) -> T:
        return await self.run(op(*args, **kwargs))

    return method


def _closed(base_url: str) -> ServerUnreachable:
    return ServerUnreachable(base_url, "the stream closed")


class _Base:
    base_url: str
    token: str | None

    def _stream_args(self) -> tuple[str, dict[str, str]]:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        return stream_url(self.base_url), headers

    def _error(self, err: httpx.TransportError) -> ServerUnreachable:
        return ServerUnreachable(self.base_url, str(err) or type(err).__name__)


class AbbraClient(_Base):
    """Blocking client; pass ``http=`` (any ``httpx.Client``, e.g. a TestClient) to reuse one."""

    def __init__(
        self,
        base_url: str | None = None,
        *,
        token: str | None = None,
        timeout_s: float = 10.0,
        transport: httpx.BaseTransport | None = None,
        http: httpx.Client | None = None,
    ) -> None:
        self.base_url = (base_url or default_url()).rstrip("/")
        self.token = token
        self._own = http is None
        self._http = http or httpx.Client(
            base_url=self.base_url, timeout=timeout_s, transport=transport
        )
        self._http.headers.update(default_headers(token))

    def __enter__(self) -> Self:
        return self

    def __exit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        self.close()

    def close(self) -> None:
        if self._own:
            self._http.close()

    def send(self, call: Call) -> Any:
        """Make one :class:`Call` and decode the answer."""
        try:
            response = self._http.request(
                call.method, call.path, params=call.params, json=call.json, headers=call.headers
            )
        except httpx.TransportError as err:
            raise self._error(err) from err
        return decode(call, response)

    def run(self, op: Operation[T]) -> T:
        """Do an operation's effects one after another; its value."""
        with contextlib.ExitStack() as scope:
            stream: Stream | None = None
            reply: Any = None
            error: BaseException | None = None
            while True:
                try:
                    effect: Effect = op.throw(error) if error is not None else op.send(reply)
                except StopIteration as done:
                    value: T = done.value
                    return value
                reply, error = None, None
                try:
                    if isinstance(effect, Call):
                        reply = self.send(effect)
                    elif isinstance(effect, Subscribe):
                        stream = scope.enter_context(self.stream(effect.types))
                    else:
                        assert stream is not None, "Receive before Subscribe"
                        reply = stream.recv(timeout_s=effect.timeout_s)
                        if reply is None:
                            raise _closed(self.base_url)
                except Exception as err:
                    error = err

    def stream(
        self, types: Collection[str] | None = None, *, open_timeout_s: float = 10.0
    ) -> Stream:
        """The WebSocket stream; use as ``with client.stream() as s: for msg in s: ...``."""
        url, headers = self._stream_args()
        return Stream(url, headers=headers, types=types, open_timeout_s=open_timeout_s)

    create_task = blocking(ops.create_task)
    submit = blocking(ops.submit)
    submit_batch = blocking(ops.submit_batch)
    list_tasks = blocking(ops.list_tasks)
    get_task = blocking(ops.get_task)
    cancel_task = blocking(ops.cancel_task)
    task_events = blocking(ops.task_events)
    all_tasks = blocking(ops.all_tasks)
    robot = blocking(ops.robot)
    robots = blocking(ops.robots)
    estop = blocking(ops.estop)
    release = blocking(ops.release)
    auctions = blocking(ops.auctions)
    auction_history = blocking(ops.auction_history)
    map = blocking(ops.map)
    time = blocking(ops.time_now)
    health = blocking(ops.health)
    metrics_text = blocking(ops.metrics_text)
    wait_for = blocking(ops.wait_for)


class AsyncAbbraClient(_Base):
    """Asyncio client; ``transport=httpx.ASGITransport(app)`` talks to an app in-process."""

    def __init__(
        self,
        base_url: str | None = None,
        *,
        token: str | None = None,
        timeout_s: float = 10.0,
        transport: httpx.AsyncBaseTransport | None = None,
        http: httpx.AsyncClient | None = None,
        max_connections: int = 100,
    ) -> None:
        self.base_url = (base_url or default_url()).rstrip("/")
        self.token = token
        self._own = http is None
        limits = httpx.Limits(max_connections=max_connections)
        self._http = http or httpx.AsyncClient(
            base_url=self.base_url, timeout=timeout_s, transport=transport, limits=limits
        )
        self._http.headers.update(default_headers(token))

    async def __aenter__(self) -> Self:
        return self

    async def __aexit__(
        self, kind: type[BaseException] | None, exc: BaseException | None, tb: TracebackType | None
    ) -> None:
        await self.aclose()

    async def aclose(self) -> None:
        if self._own:
            await self._http.aclose()

    async def send(self, call: Call) -> Any:
        """Make one :class:`Call` and decode the answer."""
        try:
            response = await self._http.request(
                call.method, call.path, params=call.params, json=call.json, headers=call.headers
            )
        except httpx.TransportError as err:
            raise self._error(err) from err
        return decode(call, response)

    async def run(self, op: Operation[T]) -> T:
        """Do an operation's effects one after another; its value."""
        async with contextlib.AsyncExitStack() as scope:
            stream: AsyncStream | None = None
            reply: Any = None
            error: BaseException | None = None
            while True:
                try:
                    effect: Effect = op.throw(error) if error is not None else op.send(reply)
                except StopIteration as done:
                    value: T = done.value
                    return value
                reply, error = None, None
                try:
                    if isinstance(effect, Call):
                        reply = await self.send(effect)
                    elif isinstance(effect, Subscribe):
                        stream = await scope.enter_async_context(self.stream(effect.types))
                    else:
                        assert stream is not None, "Receive before Subscribe"
                        reply = await stream.recv(timeout_s=effect.timeout_s)
                        if reply is None:
                            raise _closed(self.base_url)
                except Exception as err:
                    error = err

    def stream(
        self, types: Collection[str] | None = None, *, open_timeout_s: float = 10.0
    ) -> AsyncStream:
        """``async with client.stream({"task"}) as s: async for msg in s: ...``."""
        url, headers = self._stream_args()
        return AsyncStream(url, headers=headers, types=types, open_timeout_s=open_timeout_s)

    create_task = awaitable(ops.create_task)
    submit = awaitable(ops.submit)
    submit_batch = awaitable(ops.submit_batch)
    list_tasks = awaitable(ops.list_tasks)
    get_task = awaitable(ops.get_task)
    cancel_task = awaitable(ops.cancel_task)
    task_events = awaitable(ops.task_events)
    all_tasks = awaitable(ops.all_tasks)
    robot = awaitable(ops.robot)
    robots = awaitable(ops.robots)
    estop = awaitable(ops.estop)
    release = awaitable(ops.release)
    auctions = awaitable(ops.auctions)
    auction_history = awaitable(ops.auction_history)
    map = awaitable(ops.map)
    time = awaitable(ops.time_now)
    health = awaitable(ops.health)
    metrics_text = awaitable(ops.metrics_text)
    wait_for = awaitable(ops.wait_for)
