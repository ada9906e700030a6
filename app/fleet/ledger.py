"""The fleet service's task table: every task's record, persisted, and published.

:class:`Ledger` holds the :class:`~app.fleet.records.FleetTask` of every task the service
accepted, writes them through the single-writer :class:`~app.store.Store` (a new task is
committed before :meth:`Ledger.commit` returns, so before any 201), and puts each change on
the stream hub. :meth:`Ledger.apply` is where an agent's report moves a task: only reports
for the task's current attempt on its current robot count, and nothing moves a finished task.
"""

from __future__ import annotations

import asyncio
from datetime import UTC, datetime
from typing import Any

from app.fleet.records import FleetTask
from app.fleet.schemas import TaskEvent, TaskOrder
from app.runtime.clock import Clock
from app.runtime.errors import Unavailable
from app.runtime.hub import Hub
from app.store import Store


class Ledger:
    def __init__(self, store: Store, clock: Clock, hub: Hub) -> None:
        self.store = store
        self.clock = clock
        self.hub = hub
        self.tasks: dict[str, FleetTask] = {}
        self.unfinished: dict[str, FleetTask] = {}
        """The unfinished ones (what the service's loops walk)."""
        self.by_key: dict[str, str] = {}
        self.last_ord = 0

    async def open(self) -> list[FleetTask]:
        """Open the store and load every task (the unfinished ones are returned)."""
        await asyncio.to_thread(self.store.open)
        for row in await asyncio.to_thread(self.store.load):
            task = FleetTask.from_stored(row.data, row.events)
            self.tasks[task.id] = task
            if not task.finished:
                self.unfinished[task.id] = task
            self.last_ord = max(self.last_ord, task.ord)
            if task.idempotency_key:
                self.by_key[task.idempotency_key] = task.id
        return list(self.unfinished.values())

    async def close(self) -> None:
        await asyncio.to_thread(self.store.close)

    def by_idempotency(self, key: str | None) -> FleetTask | None:
        return None if key is None or key not in self.by_key else self.tasks[self.by_key[key]]

    def new(self, order: TaskOrder, key: str | None = None, detail: str | None = None) -> FleetTask:
        self.last_ord += 1
        task = FleetTask(order, self.last_ord, datetime.now(UTC), idempotency_key=key)
        task.add_event("accepted", task.requested_at, self.clock, detail=detail)
        return task

    async def commit(self, tasks: list[FleetTask]) -> None:
        """Persist new tasks with their events so far (one group commit), then register them."""
        try:
            for task in tasks:
                self.store.save_task_nowait(task.stored(), task.events[0])
                for ev in task.events[1:]:
                    self.store.add_event_nowait(task.id, ev)
            await self.store.flush()
        except Exception as exc:
            raise Unavailable(f"store: the task was not saved: {exc}") from exc
        for task in tasks:
            self.tasks[task.id] = task
            self.unfinished[task.id] = task
            if task.idempotency_key is not None:
                self.by_key[task.idempotency_key] = task.id
            self.publish(task, task.events[-1])

    def record(self, task: FleetTask, event: dict[str, Any] | None) -> None:
        """Queue the task's new state (and event) for the store and the stream."""
        if task.finished:
            self.unfinished.pop(task.id, None)
        self.store.save_task_nowait(task.stored(), event)
        if event is not None:
            self.publish(task, event)

    async def record_now(self, task: FleetTask, event: dict[str, Any]) -> None:
        if task.finished:
            self.unfinished.pop(task.id, None)
        await self.store.save_task(task.stored(), event)
        self.publish(task, event)

    def apply(self, ev: TaskEvent) -> FleetTask | None:
        """An agent's report; the task when it counted (the current attempt), else ``None``."""
        task = self.tasks.get(ev.task_id)
        if task is None or task.finished:
            return None
        if ev.attempt != task.attempt or ev.robot_id != task.robot or ev.kind == "revoked":
            return None  # an older attempt: the task has moved on
        task.status = ev.status
        if task.finished:
            task.finished_at = ev.at
            if ev.status in ("failed", "missed"):
                task.error = ev.detail
        kind = "received" if ev.kind == "accepted" else ev.kind  # the robot's side of it
        self.record(task, task.add_event(kind, ev.at, self.clock, detail=ev.detail))
        return task

    def publish(self, task: FleetTask, event: dict[str, Any]) -> None:
        if len(self.hub):
            view = task.public(self.clock, datetime.now(UTC))
            self.hub.publish({"type": "task", "event": event, "task": view})
