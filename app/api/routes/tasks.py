"""``/api/v1/tasks``: create (one, or a batch), list (``?status=``, ``limit``, ``offset``),
get, cancel, events.

A created task is persisted before the 201 is sent, and joins the auctions on the next
cycle. ``POST /api/v1/tasks:batch`` creates up to ``max_batch_tasks`` at once, all or
nothing, in one commit; a bad body is a 422 whose ``field`` names its index (``[3].target``).
``Idempotency-Key`` makes a retried POST return the same task(s) (also across restarts, the
key is stored); reusing a key with a different body is 409. Unfinished and recently
finished tasks are read from the loop's latest state, older ones from the store.
"""

from __future__ import annotations

import asyncio
import hashlib
import json
from typing import Annotated, Any

from fastapi import APIRouter, Body, Header, Query, Response

from app.api.deps import Mutating, Shell, ShellDep
from app.api.schemas import EventOut, TaskCreate, TaskOut
from app.jsonio import dumps
from app.runtime.commands import Cancel, Submit, Submitted, TaskRequest
from app.runtime.errors import NotFound, Rejected
from app.runtime.taskrecord import STATUSES, TaskRecord

router = APIRouter(prefix="/tasks", tags=["tasks"])

KeyHeader = Annotated[
    str | None,
    Header(
        alias="Idempotency-Key",
        min_length=1,
        max_length=200,
        pattern=r"^[!-~]([ -~]*[!-~])?$",
        description="printable ASCII, 1-200 characters: retries with the same key and body "
        "return the same task(s)",
    ),
]

_planning = asyncio.Lock()


def _json(content: Any, status_code: int = 200, headers: dict[str, str] | None = None) -> Response:
    return Response(dumps(content), status_code, headers, media_type="application/json")


def request_of(body: TaskCreate) -> TaskRequest:
    return TaskRequest(
        kind=body.kind,
        target=None if body.target is None else (body.target.x, body.target.y),
        object=body.object,
        deadline_s=body.deadline_s,
        deadline_at=body.deadline_at,
        constraint=body.constraint,
        late_policy=body.late_policy,
        label=body.label,
        requester=body.requester,
        bidding=body.bidding,
    )


def request_digest(bodies: list[TaskCreate]) -> str:
    """What an ``Idempotency-Key`` is bound to: a hash of the request's canonical JSON."""
    dumped = [b.model_dump(mode="json", exclude_none=True) for b in bodies]
    canonical = json.dumps(dumped[0] if len(dumped) == 1 else dumped, sort_keys=True)
    return hashlib.sha256(canonical.encode()).hexdigest()


async def _plan(shell: Shell, requests: list[TaskRequest]) -> None:
    """Compute the path fields new goals need (milliseconds each) in a worker thread, before
    the loop sees the requests, so no control cycle waits for one."""
    library = shell.control.library
    points = {
        p for r in requests if (p := library.unplanned(r.kind, r.target, r.object)) is not None
    }
    if points:
        async with _planning:
            for point in points:
                await asyncio.to_thread(library.plan_ahead, point)


async def _submit(shell: Shell, bodies: list[TaskCreate], key: str | None) -> Submitted:
    requests = [request_of(b) for b in bodies]
    await _plan(shell, requests)
    digest = None if key is None else request_digest(bodies)
    result: Submitted = await shell.loop.call(Submit(tuple(requests), key, digest))
    return result


def _public(shell: Shell, record: TaskRecord) -> dict[str, Any]:
    return shell.state.public(record)


@router.post("", status_code=201, response_model=TaskOut, dependencies=Mutating)
async def create_task(
    body: TaskCreate, shell: ShellDep, idempotency_key: KeyHeader = None
) -> Response:
    """Accept a task; the answer tells the estimate and whether the deadline looks feasible."""
    result = await _submit(shell, [body], idempotency_key)
    record = result.tasks[0]
    headers = {"Location": f"/api/v1/tasks/{record.id}"}
    if result.replayed:
        headers["Idempotent-Replayed"] = "true"
    return _json(_public(shell, record), 201, headers)


@router.post(
    ":batch",
    status_code=201,
    response_model=list[TaskOut],
    dependencies=Mutating,
)
async def create_tasks(
    shell: ShellDep,
    bodies: Annotated[list[TaskCreate], Body(min_length=1)],
    idempotency_key: KeyHeader = None,
) -> Response:
    """Accept up to ``max_batch_tasks`` tasks at once: all of them, in order, in one
    commit, or none (422 naming the index of the first bad body)."""
    limit = shell.settings.max_batch_tasks
    if len(bodies) > limit:
        raise Rejected(f"body: {len(bodies)} tasks is more than the limit of {limit}", "body")
    result = await _submit(shell, bodies, idempotency_key)
    headers = {"Idempotent-Replayed": "true"} if result.replayed else None
    return _json([_public(shell, r) for r in result.tasks], 201, headers)


@router.get("", response_model=list[TaskOut])
async def list_tasks(
    shell: ShellDep,
    status: Annotated[
        str | None,
        Query(description="comma-separated: " + ", ".join(STATUSES)),
    ] = None,
    limit: Annotated[int, Query(ge=1, le=10000)] = 100,
    offset: Annotated[int, Query(ge=0, le=2**53)] = 0,
) -> Response:
    """Tasks in submission order; ``X-Total-Count`` gives the number matching the filter."""
    statuses = None
    if status:
        statuses = frozenset(s.strip() for s in status.split(",") if s.strip())
        unknown = sorted(statuses - set(STATUSES))
        if unknown:
            raise Rejected(
                f"status: unknown status {', '.join(unknown)} (one of {', '.join(STATUSES)})",
                "status",
            )
    state = shell.state
    rows, total = await shell.control.store.page(statuses, limit, offset)
    clock = shell.control.clock
    page = []
    for data in rows:
        record = state.task(data["id"]) or TaskRecord.from_stored(data, [], clock)
        if statuses is None or record.status in statuses:
            page.append(state.public(record))
    return _json(page, headers={"X-Total-Count": str(total)})


async def _find(shell: Shell, task_id: str) -> TaskRecord:
    record = shell.state.task(task_id)
    if record is not None:
        return record
    stored = await shell.control.store.get_task(task_id)
    if stored is None:
        raise NotFound(f"id: no task {task_id!r}", "id")
    return TaskRecord.from_stored(stored.data, stored.events, shell.control.clock)


@router.get("/{task_id}", response_model=TaskOut)
async def get_task(task_id: str, shell: ShellDep) -> Response:
    return _json(_public(shell, await _find(shell, task_id)))


@router.get("/{task_id}/events", response_model=list[EventOut])
async def task_events(
    task_id: str,
    shell: ShellDep,
    after: Annotated[int, Query(ge=0, description="only events with a larger seq")] = 0,
) -> Response:
    """The task's append-only lifecycle log, ``seq`` 1, 2, ..."""
    record = await _find(shell, task_id)
    return _json([e for e in record.events if e["seq"] > after])


@router.delete("/{task_id}", response_model=TaskOut, dependencies=Mutating)
async def cancel_task(task_id: str, shell: ShellDep) -> Response:
    """Cancel: the task ends ``cancelled`` and leaves the auctions on the next cycle."""
    record: TaskRecord = await shell.loop.call(Cancel(task_id))
    return _json(_public(shell, record))
