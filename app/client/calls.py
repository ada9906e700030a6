"""The HTTP surface of the service as data: what each call is, and what its answer means.

Sans-I/O, like h11: :class:`Calls` builds a :class:`Call` (method, path, query, body,
headers) for each endpoint of DESIGN.md, and :func:`decode` turns an ``httpx.Response``
into a value or an :class:`~app.client.errors.ApiError`. The sync and async clients only
move the bytes between the two, so both behave the same by construction.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Any
from urllib.parse import quote

import httpx

from app.client.errors import ApiError, describe_body
from app.client.payloads import check_status

API = "/api/v1"

Json = dict[str, Any]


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
    def create_batch(bodies: list[Json]) -> Call:
        return Call("POST", f"{API}/tasks:batch", json=bodies, listing=True)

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
    def events(task_id: str, after: int | None) -> Call:
        call = Calls.task(task_id, "/events")
        if after is None:
            return call
        if after < 0:
            raise ValueError(f"after: must be 0 or more, got {after}")
        return Call(call.method, call.path, params={"after": after}, listing=True)

    @staticmethod
    def robot_action(verb: str, robot: str | None) -> Call:
        if robot is None:
            return Call("POST", f"{API}/robot/{verb}")
        if not robot.strip():
            raise ValueError("robot: must not be empty")
        return Call("POST", f"{API}/robots/{quote(robot, safe='')}/{verb}")

    @staticmethod
    def auction_history(since: float | None, resource: str | None) -> Call:
        params: dict[str, Any] = {}
        if since is not None:
            params["since"] = since
        if resource is not None:
            params["resource"] = resource
        return Call("GET", f"{API}/auctions", params=params or None, listing=True)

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


def default_headers(token: str | None) -> dict[str, str]:
    headers = {"Accept": "application/json", "User-Agent": "abbra-client"}
    if token:
        headers["Authorization"] = f"Bearer {token}"
    return headers
