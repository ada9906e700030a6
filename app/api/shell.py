"""The single robot's :class:`Shell`: what the routes reach the running loop through, and
its side of the task routes (:class:`~app.api.routes.tasks.TaskService`) and the stream.

``loop`` takes commands and gives the latest frozen state; ``control`` is there for its
static parts only (world, resources, clock, store for reads, metrics, library): its state
belongs to the loop's thread. Unfinished and recently finished tasks are read from the
latest state, older ones from the store.
"""

from __future__ import annotations

import asyncio
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any, Protocol

from app.api.schemas import TaskCreate
from app.runtime import views
from app.runtime.commands import Cancel, Command, Submit, Submitted, TaskRequest
from app.runtime.control import ControlLoop
from app.runtime.errors import NotFound
from app.runtime.hub import Hub, encode
from app.runtime.state import CycleState
from app.runtime.taskrecord import TaskRecord
from app.settings import Settings

_planning = asyncio.Lock()


class LoopHandle(Protocol):
    """A :class:`~app.runtime.thread.LoopThread`, or a ControlLoop stepped by hand."""

    @property
    def state(self) -> CycleState: ...

    async def call(self, cmd: Command) -> Any: ...


@dataclass(frozen=True, slots=True)
class Shell:
    loop: LoopHandle
    control: ControlLoop
    hub: Hub
    settings: Settings
    _snapshots: dict[int, tuple[CycleState, str]] = field(default_factory=dict)

    @property
    def state(self) -> CycleState:
        return self.loop.state

    def snapshot(self) -> str:
        """The stream's first message (:mod:`app.api.routes.stream`) of the latest state, as
        JSON text.

        Clients that connect while the state is the same share one message (a burst of
        connections builds and encodes it once per state, not once per client, and every
        queue holds the same text: no task event is missed, since no newer state exists;
        only its client count may be a few behind)."""
        state = self.state
        built = self._snapshots.get(id(state))
        if built is not None and built[0] is state:
            return built[1]
        control, hub = self.control, self.hub
        message = encode(views.snapshot_message(
            state, world=control.world, resources=control.resources, clock=control.clock,
            settings=self.settings, summary=control.metrics.summary(), clients=len(hub),
            dropped=hub.dropped,
        ))  # fmt: skip
        self._snapshots.clear()
        self._snapshots[id(state)] = (state, message)
        return message

    def clients(self, n: int) -> None:
        self.control.metrics.stream_clients.set(n)

    async def submit(
        self, bodies: Sequence[TaskCreate], key: str | None, digest: str | None, *, batch: bool
    ) -> tuple[list[dict[str, Any]], bool]:
        requests = [b.request() for b in bodies]
        await self._plan(requests)
        result: Submitted = await self.loop.call(Submit(tuple(requests), key, digest))
        state = self.state
        return [state.public(r) for r in result.tasks], result.replayed

    async def _plan(self, requests: list[TaskRequest]) -> None:
        """Compute the path fields new goals need (milliseconds each) in a worker thread,
        before the loop sees the requests, so no control cycle waits for one."""
        library = self.control.library
        points = {
            p for r in requests if (p := library.unplanned(r.kind, r.target, r.object)) is not None
        }
        if points:
            async with _planning:
                for point in points:
                    await asyncio.to_thread(library.plan_ahead, point)

    async def page(
        self, statuses: frozenset[str] | None, limit: int, offset: int, robot: str | None
    ) -> tuple[list[dict[str, Any]], int]:
        state, clock = self.state, self.control.clock
        rows, total = await self.control.store.page(statuses, limit, offset)
        page = []
        for data in rows:
            record = state.task(data["id"]) or TaskRecord.from_stored(data, [], clock)
            if statuses is None or record.status in statuses:
                page.append(state.public(record))
        return page, total

    async def find(self, task_id: str) -> tuple[dict[str, Any], Sequence[dict[str, Any]]]:
        record = self.state.task(task_id)
        if record is None:
            stored = await self.control.store.get_task(task_id)
            if stored is None:
                raise NotFound(f"id: no task {task_id!r}", "id")
            record = TaskRecord.from_stored(stored.data, stored.events, self.control.clock)
        return self.state.public(record), record.events

    async def cancel(self, task_id: str) -> dict[str, Any]:
        record: TaskRecord = await self.loop.call(Cancel(task_id))
        return self.state.public(record)
