"""The fleet's side of the task routes: :class:`FleetTasks` is the
:class:`~app.api.routes.tasks.TaskService` the fleet service answers the single robot's
``/api/v1/tasks`` routes with (:func:`~app.api.routes.tasks.task_router`).

A body is checked by the single robot's validator (:func:`~app.runtime.validate.make_spec`:
what the kind needs, the deadline ahead, the place on the map, the object in the world) and
becomes a :class:`~app.fleet.schemas.TaskOrder` with an absolute deadline. One task is
auctioned before the 201 (or pinned with ``robot``); a batch is committed unassigned, so
its 201 carries ``robot: null`` (a bid round per task would hold the answer for seconds on
1,000 tasks) and the dispatcher auctions them within ``TICK_S``. ``?robot=`` lists that
robot's tasks among the unfinished and recently finished ones.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Annotated, Any

from fastapi import Query

from app.api.schemas import Name, TaskCreate
from app.arbiter.goal import DeadlineReading
from app.behaviors.library import Library
from app.clock import from_wall, to_wall, wall_now
from app.fleet.records import FleetTask
from app.fleet.schemas import Point, TaskOrder
from app.fleet.service import FleetService
from app.runtime.errors import NotFound, Rejected
from app.runtime.validate import indexed, make_spec

View = dict[str, Any]


class FleetTaskCreate(TaskCreate):
    """A task request as for one robot, plus ``robot`` to pin it to one robot."""

    robot: Name | None = None


def robot_filter(
    robot: Annotated[str | None, Query(description="only this robot's recent tasks")] = None,
) -> str | None:
    return robot


class FleetTasks:
    def __init__(self, svc: FleetService, library: Library) -> None:
        self.svc = svc
        self.library = library
        """For validation only: the fleet's map and objects."""

    def view(self, task: FleetTask) -> View:
        return task.public(self.svc.clock, wall_now())

    def order_of(self, body: TaskCreate, ord_hint: int) -> TaskOrder:
        svc, library = self.svc, self.library
        if body.reading is DeadlineReading.START:  # the fleet's routes plan finish times
            raise Rejected("reading: a fleet reads every deadline as finish-by", "reading")
        task_id = svc.new_id()
        label = body.label or f"{body.kind.value}-{ord_hint}"
        spec = make_spec(
            body.request(), task_id=task_id, label=label, now_s=from_wall(svc.clock, wall_now()),
            clock=svc.clock, library=library, late_policy=library.late_policy,
        )  # fmt: skip
        deadline = None if spec.deadline_t is None else to_wall(svc.clock, spec.deadline_t)
        return TaskOrder(
            id=task_id,
            kind=body.kind.value,
            label=label,
            target=None if body.target is None else Point(x=body.target.x, y=body.target.y),
            object=body.object,
            deadline_at=deadline,
            constraint=None if deadline is None else (body.constraint or "critical"),  # type: ignore[arg-type]
            late_policy=body.late_policy,  # type: ignore[arg-type]
            bidding=body.bidding,
            requester=body.requester,
        )

    async def submit(
        self, bodies: Sequence[TaskCreate], key: str | None, digest: str | None, *, batch: bool
    ) -> tuple[list[View], bool]:
        known = await self.svc.ledger.replay(key, len(bodies), digest)
        if known is not None:  # before validation, as for one robot: a retry is not re-judged
            now = wall_now()
            return [t.public(self.svc.clock, now) for t in known], True
        first = self.svc.ledger.last_ord + 1
        if not batch:
            robot = getattr(bodies[0], "robot", None)
            order = self.order_of(bodies[0], first)
            task, replayed = await self.svc.submit(order, robot=robot, key=key, digest=digest)
            return [self.view(task)], replayed
        orders = []
        for i, body in enumerate(bodies):
            try:
                if getattr(body, "robot", None) is not None:
                    raise Rejected("robot: pin tasks one by one (POST /api/v1/tasks)", "robot")
                orders.append(self.order_of(body, first + i))
            except Rejected as exc:
                raise indexed(exc, i) from exc
        tasks, replayed = await self.svc.submit_batch(orders, key, digest)
        now = wall_now()
        return [t.public(self.svc.clock, now) for t in tasks], replayed

    async def page(
        self, statuses: frozenset[str] | None, limit: int, offset: int, robot: str | None
    ) -> tuple[list[View], int]:
        if robot is None:
            found, total = await self.svc.ledger.page(statuses, limit, offset)
        else:
            mine = [
                t for t in self.svc.tasks.values()
                if t.robot == robot and (statuses is None or t.status in statuses)
            ]  # fmt: skip
            found, total = mine[offset : offset + limit], len(mine)
        now = wall_now()
        return [t.public(self.svc.clock, now) for t in found], total

    async def find(self, task_id: str) -> tuple[View, Sequence[View]]:
        task = await self.svc.ledger.get(task_id)
        if task is None:
            raise NotFound(f"id: no task {task_id!r}", "id")
        return self.view(task), task.events

    async def cancel(self, task_id: str) -> View:
        return self.view(await self.svc.cancel(task_id))
