"""The Python client of the ABBRA service: :class:`AbbraClient` and :class:`AsyncAbbraClient`.

Both speak the HTTP surface of DESIGN.md (``/api/v1``) over httpx and differ only in how
they wait. What a call *is* (method, path, query, body, headers) is built once, by the
pure functions of :class:`Calls`; what an answer *means* (JSON, an error, a list of tasks) is
decoded once, by :func:`decode`. The two classes just move the bytes, like a sans-I/O protocol
with two transports::

    with AbbraClient("http://127.0.0.1:8000", token=None) as robot:
        task = robot.create_task("goto", target=(3, 4), deadline_s=120, label="kitchen")
        print(task["id"], task["estimate"])
        for message in robot.stream(types={"task"}):
            ...

An HTTP error status raises :class:`~app.client.errors.ApiError` (status, the server's message,
the field it names); no answer at all raises :class:`~app.client.errors.ServerUnreachable`.
Values are the service's JSON as dicts (see the task shape in DESIGN.md).
"""

from __future__ import annotations

import os
from collections.abc import Collection, Mapping
from dataclasses import dataclass, field
from datetime import datetime
from types import TracebackType
from typing import Any, Self
from urllib.parse import quote

import httpx

from app.client.errors import ApiError, ServerUnreachable, describe_body
from app.client.payloads import check_status, task_body
from app.client.stream import AsyncStream, Stream, stream_url

API = "/api/v1"
DEFAULT_URL = "http://127.0.0.1:8000"
URL_ENV = "ABBRA_URL"
TOKEN_ENV = "ABBRA_API_TOKEN"

Json = dict[str, Any]


def default_url() -> str:
    """``$ABBRA_URL`` or the service's default address."""
    return os.environ.get(URL_ENV) or DEFAULT_URL


@dataclass(frozen=True, slots=True)
class Call:
    """One HTTP request to make, and how to read its answer."""

    method: str
    path: str
    params: dict[str, Any] | None = None
    json: Any = None
    headers: dict[str, str] = field(default_factory=dict)
    text: bool = False
    """The answer is plain text (``/metrics``), not JSON."""
    listing: bool = False
    """The answer is a list, possibly wrapped as ``{"tasks": [...]}`` or ``{"items": [...]}``."""


class Calls:
    """The HTTP surface as pure functions returning :class:`Call` (no I/O here)."""

    @staticmethod
    def create_task(body: Json, idempotency_key: str | None = None) -> Call:
        headers = {"Idempotency-Key": idempotency_key} if idempotency_key else {}
        return Call("POST", f"{API}/tasks", json=body, headers=headers)

    @staticmethod
    def list_tasks(status: str | None, limit: int | None, offset: int | None) -> Call:
        params: dict[str, Any] = {}
        if check_status(status) is not None:
            params["status"] = status
        if limit is not None:
            params["limit"] = limit
        if offset is not None:
            params["offset"] = offset
        return Call("GET", f"{API}/tasks", params=params or None, listing=True)

    @staticmethod
    def task(task_id: str, suffix: str = "", method: str = "GET") -> Call:
        if not task_id or not task_id.strip():
            raise ValueError("id: must not be empty")
        return Call(method, f"{API}/tasks/{quote(task_id, safe='')}{suffix}", listing=bool(suffix))

    @staticmethod
    def get(path: str, *, text: bool = False) -> Call:
        return Call("GET", path, text=text)

    @staticmethod
    def post(path: str) -> Call:
        return Call("POST", path)


def _listing(path: str, body: Any) -> list[Json]:
    if isinstance(body, list):
        return body
    if isinstance(body, dict):
        for key in ("tasks", "items", "events", "data", "results"):
            if isinstance(body.get(key), list):
                items: list[Json] = body[key]
                return items
    raise ApiError(200, f"expected a list, got {type(body).__name__}", body=body, path=path)


def decode(call: Call, response: httpx.Response) -> Any:
    """The value of an answer, or :class:`ApiError` for an error status."""
    if response.status_code >= 400:
        try:
            body: Any = response.json()
        except ValueError:
            body = response.text
        message, field_name = describe_body(body)
        retry = response.headers.get("Retry-After")
        try:
            retry_after_s = float(retry) if retry is not None else None
        except ValueError:
            retry_after_s = None
        raise ApiError(
            response.status_code,
            message,
            body=body,
            field=field_name,
            method=call.method,
            path=call.path,
            retry_after_s=retry_after_s,
        )
    if call.text:
        return response.text
    if response.status_code == 204 or not response.content:
        return {}
    try:
        value = response.json()
    except ValueError:
        raise ApiError(
            response.status_code, "the answer is not JSON", body=response.text, path=call.path
        ) from None
    return _listing(call.path, value) if call.listing else value


def _headers(token: str | None) -> dict[str, str]:
    headers = {"Accept": "application/json", "User-Agent": "abbra-client"}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    return headers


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
        self._http.headers.update(_headers(token))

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

    def task_events(self, task_id: str) -> list[Json]:
        result: list[Json] = self.send(Calls.task(task_id, "/events"))
        return result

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
        self._http.headers.update(_headers(token))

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

    async def task_events(self, task_id: str) -> list[Json]:
        result: list[Json] = await self.send(Calls.task(task_id, "/events"))
        return result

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

    def stream(
        self, types: Collection[str] | None = None, *, open_timeout_s: float = 10.0
    ) -> AsyncStream:
        """``async with client.stream({"task"}) as s: async for msg in s: ...``."""
        url, headers = self._stream_args()
        return AsyncStream(url, headers=headers, types=types, open_timeout_s=open_timeout_s)
