"""``/api/v1/tasks``: create (one, or a batch), list, get, cancel, events, written once
against :class:`TaskService` (the robot's :class:`~app.api.shell.Shell`, the fleet's
:class:`~app.fleet.tasks.FleetTasks`). An ``Idempotency-Key`` is bound to its body's digest,
stored with the tasks: a retry returns the same task(s), also across restarts; the same key
with another body is 409.
"""

# No ``from __future__ import annotations``: FastAPI reads the signatures of the routes that
# task_router builds, whose body model is one of its arguments.

import hashlib
import json
from collections.abc import Callable, Sequence
from typing import Annotated, Any, Protocol

from fastapi import APIRouter, Body, Depends, Header, Query, Request, Response

from app.api.deps import Mutating
from app.api.schemas import EventOut, TaskCreate, TaskOut
from app.jsonio import dumps
from app.runtime.errors import Rejected
from app.runtime.taskrecord import STATUSES

View = dict[str, Any]
KNOWN = ", ".join(STATUSES)


class TaskService(Protocol):
    """Whoever holds the tasks (``app.state.tasks``); refusals are :mod:`app.runtime.errors`."""

    async def submit(
        self, bodies: Sequence[TaskCreate], key: str | None, digest: str | None, *, batch: bool
    ) -> tuple[list[View], bool]:
        """Create all of ``bodies`` or none, committed before it returns: (views, replayed)."""

    async def page(
        self, statuses: frozenset[str] | None, limit: int, offset: int, robot: str | None
    ) -> tuple[list[View], int]:
        """One page in submission order, and the number of tasks matching the filter."""

    async def find(self, task_id: str) -> tuple[View, Sequence[View]]:
        """The task's view and its events (``NotFound``)."""

    async def cancel(self, task_id: str) -> View: ...


async def get_tasks(request: Request) -> TaskService:
    return request.app.state.tasks


Tasks = Annotated[TaskService, Depends(get_tasks)]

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


def json_response(
    content: Any, status: int = 200, headers: dict[str, str] | None = None
) -> Response:
    return Response(dumps(content), status, headers, media_type="application/json")


def request_digest(key: str | None, bodies: Sequence[TaskCreate]) -> str | None:
    """What an ``Idempotency-Key`` is bound to: a hash of the request's canonical JSON."""
    if key is None:
        return None
    dumped = [b.model_dump(mode="json", exclude_none=True) for b in bodies]
    canonical = json.dumps(dumped[0] if len(dumped) == 1 else dumped, sort_keys=True)
    return hashlib.sha256(canonical.encode()).hexdigest()


def task_router(
    body_model: type[TaskCreate] = TaskCreate,
    list_filter: Callable[..., str | None] = lambda: None,
) -> APIRouter:
    """The task routes for ``body_model`` bodies; ``list_filter`` (a dependency) gives the
    list route's ``robot`` filter."""
    router = APIRouter(prefix="/tasks", tags=["tasks"])

    @router.post("", status_code=201, response_model=TaskOut, dependencies=Mutating)
    async def create_task(
        body: body_model,  # type: ignore[valid-type]
        tasks: Tasks,
        key: KeyHeader = None,
    ) -> Response:
        """Accept a task; the answer tells its estimate and whether its deadline is feasible."""
        digest = request_digest(key, [body])
        (view,), replayed = await tasks.submit([body], key, digest, batch=False)
        headers = {"Location": f"/api/v1/tasks/{view['id']}"}
        if replayed:
            headers["Idempotent-Replayed"] = "true"
        return json_response(view, 201, headers)

    @router.post(":batch", status_code=201, response_model=list[TaskOut], dependencies=Mutating)
    async def create_tasks(
        request: Request,
        tasks: Tasks,
        bodies: Annotated[list[body_model], Body(min_length=1)],  # type: ignore[valid-type]
        key: KeyHeader = None,
    ) -> Response:
        """Accept up to ``max_batch_tasks`` tasks at once: all of them, in order, in one
        commit, or none (422 naming the index of the first bad body)."""
        limit = request.app.state.settings.max_batch_tasks
        if len(bodies) > limit:
            raise Rejected(f"body: {len(bodies)} tasks is more than the limit of {limit}", "body")
        views, replayed = await tasks.submit(bodies, key, request_digest(key, bodies), batch=True)
        return json_response(views, 201, {"Idempotent-Replayed": "true"} if replayed else None)

    @router.get("", response_model=list[TaskOut])
    async def list_tasks(
        tasks: Tasks,
        robot: Annotated[str | None, Depends(list_filter)],
        status: Annotated[str | None, Query(description="comma-separated: " + KNOWN)] = None,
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
                    f"status: unknown status {', '.join(unknown)} (one of {KNOWN})", "status"
                )
        page, total = await tasks.page(statuses, limit, offset, robot)
        return json_response(page, headers={"X-Total-Count": str(total)})

    @router.get("/{task_id}", response_model=TaskOut)
    async def get_task(task_id: str, tasks: Tasks) -> Response:
        return json_response((await tasks.find(task_id))[0])

    @router.get("/{task_id}/events", response_model=list[EventOut])
    async def task_events(
        task_id: str,
        tasks: Tasks,
        after: Annotated[int, Query(ge=0, description="only events with a larger seq")] = 0,
    ) -> Response:
        """The task's append-only lifecycle log, ``seq`` 1, 2, ..."""
        events = (await tasks.find(task_id))[1]
        return json_response([e for e in events if e["seq"] > after])

    @router.delete("/{task_id}", response_model=TaskOut, dependencies=Mutating)
    async def cancel_task(task_id: str, tasks: Tasks) -> Response:
        """Cancel: the task ends ``cancelled`` and leaves the auctions on the next cycle."""
        return json_response(await tasks.cancel(task_id))

    return router
