"""``/api/v1/tasks``: create, list (``?status=``, ``limit``, ``offset``), get, cancel, events.

Create and cancel are normally answered by :mod:`app.api.hot` (the same checks and answers
without the framework's per-request dispatch cost); these routes describe them in OpenAPI
and answer whatever the hot path hands back, such as a body that does not validate.

A created task is persisted before the 201 is sent, and joins the auctions on the next
cycle. ``Idempotency-Key`` makes a retried POST return the same task (also across restarts,
the key is stored with the task); reusing a key with a different body is 409.
"""

from __future__ import annotations

import hashlib
import json
from typing import Annotated, Any

from fastapi import APIRouter, Header, Query, Response

from app.api.deps import Mutating, RuntimeDep
from app.api.schemas import ErrorOut, EventOut, TaskCreate, TaskOut
from app.jsonio import dumps
from app.runtime.intake import NotFound, Rejected, TaskRequest
from app.runtime.registry import STATUSES

router = APIRouter(prefix="/tasks", tags=["tasks"])

ERRORS: dict[int | str, dict[str, Any]] = {
    401: {"model": ErrorOut, "description": "missing or wrong bearer token"},
    404: {"model": ErrorOut, "description": "no such task"},
    409: {"model": ErrorOut, "description": "conflict"},
    413: {"model": ErrorOut, "description": "body too large"},
    422: {"model": ErrorOut, "description": "invalid request; the body names the field"},
    429: {"model": ErrorOut, "description": "too many active tasks or requests"},
}


def _json(content: Any, status_code: int = 200, headers: dict[str, str] | None = None) -> Response:
    """A JSON answer without re-validating it against the response model (the hot path)."""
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


def request_digest(body: TaskCreate) -> str:
    """What an ``Idempotency-Key`` is bound to: a hash of the request's canonical JSON."""
    canonical = json.dumps(body.model_dump(mode="json", exclude_none=True), sort_keys=True)
    return hashlib.sha256(canonical.encode()).hexdigest()


@router.post("", status_code=201, response_model=TaskOut, dependencies=Mutating, responses=ERRORS)
async def create_task(
    body: TaskCreate,
    runtime: RuntimeDep,
    idempotency_key: Annotated[str | None, Header(max_length=200)] = None,
) -> Response:
    """Accept a task; the answer tells the estimate and whether the deadline looks feasible."""
    digest = None if idempotency_key is None else request_digest(body)
    record, replayed = await runtime.submit(
        request_of(body), idempotency_key=idempotency_key, request_hash=digest
    )
    headers = {"Location": f"/api/v1/tasks/{record.id}"}
    if replayed:
        headers["Idempotent-Replayed"] = "true"
    return _json(record.public(runtime.now), 201, headers)


@router.get("", response_model=list[TaskOut])
async def list_tasks(
    runtime: RuntimeDep,
    status: Annotated[
        str | None, Query(description="comma-separated: " + ", ".join(STATUSES))
    ] = None,
    limit: Annotated[int, Query(ge=1, le=10000)] = 100,
    offset: Annotated[int, Query(ge=0)] = 0,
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
    page, total = runtime.tasks.page(statuses, limit, offset)
    now = runtime.now
    return _json([r.public(now) for r in page], headers={"X-Total-Count": str(total)})


@router.get("/{task_id}", response_model=TaskOut, responses=ERRORS)
async def get_task(task_id: str, runtime: RuntimeDep) -> Response:
    record = runtime.tasks.get(task_id)
    if record is None:
        raise NotFound(f"id: no task {task_id!r}", "id")
    return _json(record.public(runtime.now))


@router.get("/{task_id}/events", response_model=list[EventOut], responses=ERRORS)
async def task_events(
    task_id: str,
    runtime: RuntimeDep,
    after: Annotated[int, Query(ge=0, description="only events with a larger seq")] = 0,
) -> list[dict[str, Any]]:
    """The task's append-only lifecycle log, ``seq`` 1, 2, ..."""
    record = runtime.tasks.get(task_id)
    if record is None:
        raise NotFound(f"id: no task {task_id!r}", "id")
    return [e for e in record.events if e["seq"] > after]


@router.delete("/{task_id}", response_model=TaskOut, dependencies=Mutating, responses=ERRORS)
async def cancel_task(task_id: str, runtime: RuntimeDep) -> Response:
    """Cancel: the task ends ``cancelled`` and leaves the auctions on the next cycle."""
    record = await runtime.cancel(task_id)
    return _json(record.public(runtime.now))
