"""Every client operation, written once, as a generator of the I/O it needs (sans-I/O).

An operation is a generator function: it yields an *effect* and is sent back the effect's
result, until it returns its value. There are three effects: a :class:`~app.client.calls.Call`
(one HTTP request; the result is the decoded answer), :class:`Subscribe` (open the stream;
the result is ``None``) and :class:`Receive` (the next stream message, or ``TimeoutError``
thrown in). An error doing an effect is thrown into the generator where it yielded, so an
operation handles errors like plain code::

    def get_task(task_id: str) -> Operation[Json]:
        return (yield Calls.task(task_id))

The blocking and the asyncio client (``app.client.client``) are two small interpreters of
these effects, so both make the same requests and raise the same errors by construction.
"""

from __future__ import annotations

import time
from collections.abc import Collection, Generator, Mapping
from dataclasses import dataclass
from datetime import datetime
from typing import Any, TypeVar

from app.client.calls import API, Call, Calls, Json
from app.client.payloads import FINAL, task_body

PAGE_SIZE = 500
"""Tasks per page when listing them all (the service allows up to 1,000)."""


@dataclass(frozen=True, slots=True)
class Subscribe:
    """Open the WebSocket stream for this operation, keeping only ``types`` (all when None)."""

    types: frozenset[str] | None


@dataclass(frozen=True, slots=True)
class Receive:
    """The next wanted stream message; ``TimeoutError`` after ``timeout_s``.

    A stream the server closes raises :class:`~app.client.errors.ServerUnreachable`.
    """

    timeout_s: float


T = TypeVar("T")
Effect = Call | Subscribe | Receive
Operation = Generator[Effect, Any, T]
"""What an operation function returns; ``T`` is the type of its value."""


# -- tasks ------------------------------------------------------------------------------------
def create_task(
    kind: str,
    *,
    target: tuple[float, float] | Mapping[str, float] | None = None,
    object: str | None = None,
    deadline_s: float | None = None,
    deadline_at: str | datetime | None = None,
    constraint: str | None = None,
    label: str | None = None,
    requester: str | None = None,
    robot: str | None = None,
    idempotency_key: str | None = None,
    extra: Mapping[str, Any] | None = None,
) -> Operation[Json]:
    """Submit a task; the answer already says whether its deadline looks feasible."""
    more = dict(extra or {})
    if robot is not None:
        more["robot"] = robot
    body = task_body(
        kind,
        target=target,
        object=object,
        deadline_s=deadline_s,
        deadline_at=deadline_at,
        constraint=constraint,
        label=label,
        requester=requester,
        extra=more or None,
    )
    return (yield Calls.create_task(body, idempotency_key))


def submit(body: Json, *, idempotency_key: str | None = None) -> Operation[Json]:
    """Post a ready-made task body as it is (the server validates it)."""
    return (yield Calls.create_task(body, idempotency_key))


def submit_batch(bodies: list[Json]) -> Operation[list[Json]]:
    """Post up to 1,000 task bodies at once: all are created (in order), or none."""
    return (yield Calls.create_batch(bodies))


def list_tasks(
    status: str | None = None, *, limit: int | None = None, offset: int | None = None
) -> Operation[list[Json]]:
    return (yield Calls.list_tasks(status, limit, offset))


def get_task(task_id: str) -> Operation[Json]:
    return (yield Calls.task(task_id))


def cancel_task(task_id: str) -> Operation[Json]:
    return (yield Calls.task(task_id, method="DELETE"))


def task_events(task_id: str, *, after: int | None = None) -> Operation[list[Json]]:
    """The task's lifecycle log (``seq`` 1, 2, ...), only ``seq > after`` when given."""
    return (yield Calls.events(task_id, after))


def all_tasks(status: str | None = None, *, page_size: int = PAGE_SIZE) -> Operation[list[Json]]:
    """Every task matching ``status``, fetched page by page."""
    tasks: list[Json] = []
    while True:
        page = yield Calls.list_tasks(status, page_size, len(tasks))
        tasks.extend(page)
        if len(page) < page_size:
            return tasks


# -- robots and the rest ------------------------------------------------------------------------
def robot() -> Operation[Json]:
    return (yield Calls.get(f"{API}/robot"))


def robots() -> Operation[list[Json]]:
    """Every robot of a fleet service: ``[{id, pose, mode, tasks, alive, ...}]``."""
    return (yield Calls.get(f"{API}/robots"))


def estop(robot: str | None = None) -> Operation[Json]:
    """Stop the robot (every robot of a fleet), or only ``robot`` when given."""
    return (yield Calls.robot_action("estop", robot))


def release(robot: str | None = None) -> Operation[Json]:
    return (yield Calls.robot_action("release", robot))


def auctions() -> Operation[Json]:
    return (yield Calls.get(f"{API}/auctions/latest"))


def auction_history(
    since: float | None = None, resource: str | None = None
) -> Operation[list[Json]]:
    """Winner changes ``[{t, resource, task, behavior}]`` since robot time ``since``."""
    return (yield Calls.auction_history(since, resource))


def map() -> Operation[Json]:
    return (yield Calls.get(f"{API}/map"))


def time_now() -> Operation[Json]:
    return (yield Calls.get(f"{API}/time"))


def health() -> Operation[Json]:
    return (yield Calls.get("/healthz"))


def metrics_text() -> Operation[str]:
    """``/metrics`` in Prometheus text format (see :func:`app.client.metrics.parse`)."""
    return (yield Calls.get("/metrics", text=True))


def _unfinished(pending: Collection[str]) -> str:
    return f"tasks still unfinished: {', '.join(sorted(pending))}"


def wait_for(task_ids: Collection[str], *, timeout_s: float = 600.0) -> Operation[dict[str, Json]]:
    """Wait until every task has a final status; their final records by id.

    Event-driven: subscribes to the stream first, then reads each task once (so one that
    finished before the subscription is not missed), then follows ``task`` messages.
    Raises ``TimeoutError`` when ``timeout_s`` passes first.
    """
    pending, done = set(task_ids), {}
    deadline = time.monotonic() + timeout_s
    yield Subscribe(frozenset({"snapshot", "task"}))
    yield Receive(timeout_s)  # the snapshot: we are subscribed
    for task_id in sorted(pending):
        task = yield Calls.task(task_id)
        if task.get("status") in FINAL:
            done[task_id] = task
    pending -= set(done)
    while pending:
        left_s = deadline - time.monotonic()
        if left_s <= 0:
            raise TimeoutError(_unfinished(pending))
        try:
            message = yield Receive(left_s)
        except TimeoutError:
            raise TimeoutError(_unfinished(pending)) from None
        task = message.get("task") or {}
        if task.get("id") in pending and task.get("status") in FINAL:
            done[task["id"]] = task
            pending.discard(task["id"])
    return done


__all__ = [
    "PAGE_SIZE",
    "Effect",
    "Operation",
    "Receive",
    "Subscribe",
    "all_tasks",
    "auction_history",
    "auctions",
    "cancel_task",
    "create_task",
    "estop",
    "get_task",
    "health",
    "list_tasks",
    "map",
    "metrics_text",
    "release",
    "robot",
    "robots",
    "submit",
    "submit_batch",
    "task_events",
    "time_now",
    "wait_for",
]
