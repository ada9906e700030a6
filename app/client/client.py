"""The Python client of the ABBRA service: :class:`AbbraClient` and :class:`AsyncAbbraClient`.

Both speak the HTTP surface of DESIGN.md (``/api/v1``) over httpx and differ only in how
they wait. What a call *is* (method, path, query, body, headers) is built once, by the
pure functions of :class:`Calls`; what an answer *means* (JSON, an error, a list of tasks) is
decoded once, by :func:`decode`. The two classes just move the bytes, like a sans-I/O protocol
with two transports::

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

import os
import time
from collections.abc import Collection, Mapping
from datetime import datetime
from types import TracebackType
from typing import Any, Self

import httpx

from app.client.calls import API, Call, Calls, Json, decode, default_headers
from app.client.errors import ServerUnreachable
from app.client.payloads import FINAL, task_body
from app.client.stream import AsyncStream, Stream, stream_url

DEFAULT_URL = "http://127.0.0.1:8000"
URL_ENV = "ABBRA_URL"
TOKEN_ENV = "ABBRA_API_TOKEN"
PAGE_SIZE = 500
"""Tasks per page when listing them all (the service allows up to 1,000)."""


def default_url() -> str:
    """``$ABBRA_URL`` or the service's default address."""
    return os.environ.get(URL_ENV) or DEFAULT_URL


def _unfinished(pending: Collection[str]) -> str:
    return f"tasks still unfinished: {', '.join(sorted(pending))}"


class _Base:
    base_url: str
    token: str | None

    def _stream_args(self) -> tuple[str, dict[str, str]]:
        headers = {"Authorization": f"Bearer {self.token}"} if self.token else {}
        return stream_url(self.base_url), headers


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
            raise ServerUnreachable(self.base_url, str(err) or type(err).__name__) from err
        return decode(call, response)

    # -- tasks ---------------------------------------------------------------------------
    def create_task(
        self,
        kind: str,
        *,
        target: tuple[float, float] | Mapping[str, float] | None = None,
        object: str | None = None,
        deadline_s: float | None = None,
        deadline_at: str | datetime | None = None,
        constraint: str | None = None,
        label: str | None = None,
        requester: str | None = None,
        idempotency_key: str | None = None,
        extra: Mapping[str, Any] | None = None,
    ) -> Json:
        """Submit a task; the answer already says whether its deadline looks feasible."""
        body = task_body(
            kind,
            target=target,
            object=object,
            deadline_s=deadline_s,
            deadline_at=deadline_at,
            constraint=constraint,
            label=label,
            requester=requester,
            extra=extra,
        )
        return self.submit(body, idempotency_key=idempotency_key)

    def submit(self, body: Json, *, idempotency_key: str | None = None) -> Json:
        """Post a ready-made task body as it is (the server validates it)."""
        result: Json = self.send(Calls.create_task(body, idempotency_key))
        return result

    def list_tasks(
        self, status: str | None = None, *, limit: int | None = None, offset: int | None = None
    ) -> list[Json]:
        result: list[Json] = self.send(Calls.list_tasks(status, limit, offset))
        return result

    def get_task(self, task_id: str) -> Json:
        result: Json = self.send(Calls.task(task_id))
        return result

    def cancel_task(self, task_id: str) -> Json:
        result: Json = self.send(Calls.task(task_id, method="DELETE"))
        return result

    def task_events(self, task_id: str, *, after: int | None = None) -> list[Json]:
        """The task's lifecycle log (``seq`` 1, 2, ...), only ``seq > after`` when given."""
        result: list[Json] = self.send(Calls.events(task_id, after))
        return result

    def all_tasks(self, status: str | None = None, *, page_size: int = PAGE_SIZE) -> list[Json]:
        """Every task matching ``status``, fetched page by page."""
        tasks: list[Json] = []
        while True:
            page = self.list_tasks(status, limit=page_size, offset=len(tasks))
            tasks.extend(page)
            if len(page) < page_size:
                return tasks

    # -- robot and the rest --------------------------------------------------------------
    def robot(self) -> Json:
        result: Json = self.send(Calls.get(f"{API}/robot"))
        return result

    def estop(self) -> Json:
        result: Json = self.send(Calls.post(f"{API}/robot/estop"))
        return result

    def release(self) -> Json:
        result: Json = self.send(Calls.post(f"{API}/robot/release"))
        return result

    def auctions(self) -> Json:
        result: Json = self.send(Calls.get(f"{API}/auctions/latest"))
        return result

    def map(self) -> Json:
        result: Json = self.send(Calls.get(f"{API}/map"))
        return result

    def time(self) -> Json:
        result: Json = self.send(Calls.get(f"{API}/time"))
        return result

    def health(self) -> Json:
        result: Json = self.send(Calls.get("/healthz"))
        return result

    def metrics_text(self) -> str:
        """``/metrics`` in Prometheus text format (see :func:`app.client.metrics.parse`)."""
        result: str = self.send(Calls.get("/metrics", text=True))
        return result

    def wait_for(self, task_ids: Collection[str], *, timeout_s: float = 600.0) -> dict[str, Json]:
        """Block until every task has a final status; their final records by id.

        Event-driven: subscribes to the stream first, then reads each task once (so one that
        finished before the subscription is not missed), then follows ``task`` messages.
        Raises ``TimeoutError`` when ``timeout_s`` passes first.
        """
        pending, done = set(task_ids), {}
        deadline = time.monotonic() + timeout_s
        with self.stream(types={"snapshot", "task"}) as stream:
            if stream.recv(timeout_s=timeout_s) is None:  # the snapshot: we are subscribed
                raise ServerUnreachable(self.base_url, "the stream closed")
            for task_id in sorted(pending):
                task = self.get_task(task_id)
                if task.get("status") in FINAL:
                    done[task_id] = task
            pending -= set(done)
            while pending:
                left_s = deadline - time.monotonic()
                if left_s <= 0:
                    raise TimeoutError(_unfinished(pending))
                try:
                    message = stream.recv(timeout_s=left_s)
                except TimeoutError:
                    raise TimeoutError(_unfinished(pending)) from None
                if message is None:
                    raise ServerUnreachable(self.base_url, "the stream closed")
                task = message.get("task") or {}
                if task.get("id") in pending and task.get("status") in FINAL:
                    done[task["id"]] = task
                    pending.discard(task["id"])
        return done

    def stream(
        self, types: Collection[str] | None = None, *, open_timeout_s: float = 10.0
    ) -> Stream:
        """The WebSocket stream; use as ``with client.stream() as s: for msg in s: ...``."""
        url, headers = self._stream_args()
        return Stream(url, headers=headers, types=types, open_timeout_s=open_timeout_s)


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
        try:
            response = await self._http.request(
                call.method, call.path, params=call.params, json=call.json, headers=call.headers
            )
        except httpx.TransportError as err:
            raise ServerUnreachable(self.base_url, str(err) or type(err).__name__) from err
        return decode(call, response)

    async def create_task(
        self,
        kind: str,
        *,
        target: tuple[float, float] | Mapping[str, float] | None = None,
        object: str | None = None,
        deadline_s: float | None = None,
        deadline_at: str | datetime | None = None,
        constraint: str | None = None,
        label: str | None = None,
        requester: str | None = None,
        idempotency_key: str | None = None,
        extra: Mapping[str, Any] | None = None,
    ) -> Json:
        body = task_body(
            kind,
            target=target,
            object=object,
            deadline_s=deadline_s,
            deadline_at=deadline_at,
            constraint=constraint,
            label=label,
            requester=requester,
            extra=extra,
        )
        return await self.submit(body, idempotency_key=idempotency_key)

    async def submit(self, body: Json, *, idempotency_key: str | None = None) -> Json:
        result: Json = await self.send(Calls.create_task(body, idempotency_key))
        return result

    async def list_tasks(
        self, status: str | None = None, *, limit: int | None = None, offset: int | None = None
    ) -> list[Json]:
        result: list[Json] = await self.send(Calls.list_tasks(status, limit, offset))
        return result

    async def get_task(self, task_id: str) -> Json:
        result: Json = await self.send(Calls.task(task_id))
        return result

    async def cancel_task(self, task_id: str) -> Json:
        result: Json = await self.send(Calls.task(task_id, method="DELETE"))
        return result

    async def task_events(self, task_id: str, *, after: int | None = None) -> list[Json]:
        result: list[Json] = await self.send(Calls.events(task_id, after))
        return result

    async def all_tasks(
        self, status: str | None = None, *, page_size: int = PAGE_SIZE
    ) -> list[Json]:
        tasks: list[Json] = []
        while True:
            page = await self.list_tasks(status, limit=page_size, offset=len(tasks))
            tasks.extend(page)
            if len(page) < page_size:
                return tasks

    async def robot(self) -> Json:
        result: Json = await self.send(Calls.get(f"{API}/robot"))
        return result

    async def estop(self) -> Json:
        result: Json = await self.send(Calls.post(f"{API}/robot/estop"))
        return result

    async def release(self) -> Json:
        result: Json = await self.send(Calls.post(f"{API}/robot/release"))
        return result

    async def auctions(self) -> Json:
        result: Json = await self.send(Calls.get(f"{API}/auctions/latest"))
        return result

    async def map(self) -> Json:
        result: Json = await self.send(Calls.get(f"{API}/map"))
        return result

    async def time(self) -> Json:
        result: Json = await self.send(Calls.get(f"{API}/time"))
        return result

    async def health(self) -> Json:
        result: Json = await self.send(Calls.get("/healthz"))
        return result

    async def metrics_text(self) -> str:
        result: str = await self.send(Calls.get("/metrics", text=True))
        return result

    async def wait_for(
        self, task_ids: Collection[str], *, timeout_s: float = 600.0
    ) -> dict[str, Json]:
        """The asyncio twin of :meth:`AbbraClient.wait_for`."""
        pending, done = set(task_ids), {}
        deadline = time.monotonic() + timeout_s
        async with self.stream(types={"snapshot", "task"}) as stream:
            if await stream.recv(timeout_s=timeout_s) is None:
                raise ServerUnreachable(self.base_url, "the stream closed")
            for task_id in sorted(pending):
                task = await self.get_task(task_id)
                if task.get("status") in FINAL:
                    done[task_id] = task
            pending -= set(done)
            while pending:
                left_s = deadline - time.monotonic()
                if left_s <= 0:
                    raise TimeoutError(_unfinished(pending))
                try:
                    message = await stream.recv(timeout_s=left_s)
                except TimeoutError:
                    raise TimeoutError(_unfinished(pending)) from None
                if message is None:
                    raise ServerUnreachable(self.base_url, "the stream closed")
                task = message.get("task") or {}
                if task.get("id") in pending and task.get("status") in FINAL:
                    done[task["id"]] = task
                    pending.discard(task["id"])
        return done

    def stream(
        self, types: Collection[str] | None = None, *, open_timeout_s: float = 10.0
    ) -> AsyncStream:
        """``async with client.stream({"task"}) as s: async for msg in s: ...``."""
        url, headers = self._stream_args()
        return AsyncStream(url, headers=headers, types=types, open_timeout_s=open_timeout_s)
