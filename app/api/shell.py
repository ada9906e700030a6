"""The single robot's :class:`Shell`: what the routes reach the running loop through (its
:class:`~app.api.routes.tasks.TaskService` and stream source). ``loop`` takes commands and
gives the latest frozen state; ``control`` lends its static parts only (docs/loop-process.md):
its state belongs to the loop. Tasks are read from the latest state, else from the store.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from prometheus_client import CollectorRegistry, Counter, Gauge

from app.api.schemas import TaskCreate
from app.jsonio import dumps_text
from app.runtime import views
from app.runtime.commands import Cancel, Submit, Submitted
from app.runtime.control import ControlLoop
from app.runtime.errors import NotFound, TooMany
from app.runtime.hub import Hub
from app.runtime.process import LoopProcess
from app.runtime.state import CycleState
from app.runtime.taskrecord import TaskRecord
from app.runtime.thread import LoopThread
from app.settings import Settings


class WebMetrics:
    """The web server's own figures; ``/metrics`` is the loop's text, then this registry's."""

    def __init__(self) -> None:
        r = self.registry = CollectorRegistry()
        self.stream_clients = Gauge("abbra_stream_clients", "WebSocket clients", registry=r)
        self.stream_dropped = Counter(
            "abbra_stream_dropped", "Stream messages dropped for slow clients", registry=r
        )
        self.rejected = Counter(
            "abbra_requests_rejected", "Requests refused", ["reason"], registry=r
        )


LoopHandle = LoopThread | ControlLoop | LoopProcess  # a ControlLoop: stepped by hand
LoopParts = ControlLoop | LoopProcess  # a LoopProcess has copies of the static parts


@dataclass(slots=True)
class Shell:
    loop: LoopHandle
    control: LoopParts
    hub: Hub
    settings: Settings
    web: WebMetrics
    _snapshot: tuple[CycleState | None, str] = (None, "")  # the latest state's

    @property
    def state(self) -> CycleState:
        return self.loop.state

    def snapshot(self) -> str:
        """The stream's first message (:mod:`app.api.routes.stream`), as JSON text. Clients
        that connect while the state is the same share one: a burst of connections encodes it
        once per state (no task event is missed, since no newer state exists)."""
        state, control, hub = self.state, self.control, self.hub
        if self._snapshot[0] is not state:
            message = views.snapshot_message(
                state,
                world=control.world,
                resources=control.resources,
                clock=control.clock,
                settings=self.settings,
                summary=control.summary(),
                clients=len(hub),
                dropped=hub.dropped,
            )
            self._snapshot = (state, dumps_text(message))
        return self._snapshot[1]

    async def submit(
        self, bodies: Sequence[TaskCreate], key: str | None, digest: str | None, *, batch: bool
    ) -> tuple[list[dict[str, Any]], bool]:
        requests = tuple(b.request() for b in bodies)
        try:
            result: Submitted = await self.loop.call(Submit(requests, key, digest))
        except TooMany:
            self.web.rejected.labels("active_limit").inc()
            raise
        state = self.state
        return [state.public(r) for r in result.tasks], result.replayed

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
