"""The task desk: intake, cancellation, restore and the event log of every task.

The desk turns API requests into persisted records and goals (``submit``, ``cancel``), and
the arbiter's per-cycle events into status changes, event-log entries, store writes and
``task`` stream messages (``record_events``). It never touches the arbiter directly: goals
to add and ids to cancel go to the runtime's inbox, applied at the next cycle boundary.
"""

from __future__ import annotations

import asyncio
import contextlib
import uuid
from collections import deque
from collections.abc import Awaitable, Callable, Iterable
from typing import Any

from app.arbiter import EventKind, StepResult
from app.arbiter.goal import Goal, LatePolicy
from app.runtime.clock import Clock, iso, to_wall
from app.runtime.hub import Hub
from app.runtime.intake import (
    Conflict,
    NotFound,
    Rejected,
    TaskRequest,
    TooMany,
    Unavailable,
    field_of,
    make_spec,
)
from app.runtime.metrics import LoopMetrics
from app.runtime.ports import BehaviorLibrary
from app.runtime.registry import TaskRecord, TaskRegistry
from app.settings import Settings
from app.store import Store

_FINAL = {
    EventKind.COMPLETED: "completed",
    EventKind.MISSED: "missed",
    EventKind.CANCELLED: "cancelled",
    EventKind.FAILED: "failed",
}

_HOLDING = frozenset({EventKind.WON, EventKind.LOST})
"""Resource changes: in the event log, on the stream only with ``stream_all_events`` (the
``auction`` and ``robot`` messages already show who holds what)."""

Op = tuple[str, Any]
"""An inbox entry: ``("add", goal)`` or ``("cancel", task_id)``."""


class TaskDesk:
    """Every task's record, from request to final status."""

    def __init__(
        self,
        *,
        clock: Clock,
        library: BehaviorLibrary,
        store: Store,
        metrics: LoopMetrics,
        hub: Hub,
        settings: Settings,
        resources: list[str],
        inbox: deque[Op],
    ) -> None:
        self.clock = clock
        self.library = library
        self.store = store
        self.metrics = metrics
        self.hub = hub
        self.settings = settings
        self.resources = resources
        self._inbox = inbox
        self.tasks = TaskRegistry(clock)
        self.late_policy = LatePolicy(settings.late_policy)
        self.last_snap: Any = None
        """The latest snapshot (for estimates at submission), set by the runtime each cycle."""
        self._inflight: dict[str, asyncio.Future[TaskRecord]] = {}
        self._pending = 0
        self.make_room: Callable[[], Awaitable[None]] | None = None
        """Awaited before costly planning; the runtime sets it to wait for room in its tick."""
        self._planning = asyncio.Lock()

    @property
    def now(self) -> float:
        return self.clock.now()

    async def submit(
        self,
        req: TaskRequest,
        *,
        idempotency_key: str | None = None,
        request_hash: str | None = None,
    ) -> tuple[TaskRecord, bool]:
        """Accept a task: validated, persisted, queued. Returns (record, replayed).

        Once validated, persisting and registering run shielded: a request cancelled while
        the store writes still ends with the task both on disk and in the registry.

        A request to a goal the map has no path field for yet first has that field computed
        (:meth:`_plan_ahead`), one at a time and where it fits between control cycles.
        """
        await self._plan_ahead(req)
        if idempotency_key is not None:
            existing = self.tasks.by_key(idempotency_key)
            inflight = self._inflight.get(idempotency_key)
            if existing is None and inflight is not None:
                with contextlib.suppress(asyncio.CancelledError):
                    existing = await asyncio.shield(inflight)
                if existing is None and not inflight.cancelled():
                    raise asyncio.CancelledError  # this request itself was cancelled
            if existing is not None:
                if request_hash is not None and existing.request_hash not in (None, request_hash):
                    raise Conflict(
                        "Idempotency-Key: this key was already used with a different body",
                        "Idempotency-Key",
                    )
                return existing, True
        if self.tasks.active_count + self._pending >= self.settings.max_active_tasks:
            self.metrics.rejected.labels("active_limit").inc()
            raise TooMany(
                f"too many active tasks ({self.tasks.active_count}, limit "
                f"{self.settings.max_active_tasks}); cancel some or wait for them to finish"
            )
        record, goal = self._accept(req, idempotency_key, request_hash)
        fut: asyncio.Future[TaskRecord] | None = None
        if idempotency_key is not None:
            fut = asyncio.get_running_loop().create_future()
            self._inflight[idempotency_key] = fut
        self._pending += 1
        commit = asyncio.ensure_future(self._commit(record, goal, fut))
        return await asyncio.shield(commit), False

    async def _plan_ahead(self, req: TaskRequest) -> None:
        point = self.library.unplanned(req.kind, req.target, req.object)
        if point is None:
            return
        async with self._planning:
            if self.library.unplanned(req.kind, req.target, req.object) is None:
                return  # another request planned the same goal meanwhile
            if self.make_room is not None:
                await self.make_room()
            self.library.plan_ahead(point)

    async def _commit(
        self, record: TaskRecord, goal: Goal, fut: asyncio.Future[TaskRecord] | None
    ) -> TaskRecord:
        first = record.events[-1]
        try:
            await self.store.insert_task(record.stored(), first)
        except Exception as exc:
            error = Unavailable(f"store: the task could not be saved ({exc})")
            if fut is not None:
                fut.set_exception(error)
                fut.exception()  # retrieved: waiting retries raise it themselves
            raise error from exc
        else:
            self.tasks.add(record)
            self._inbox.append(("add", goal))
            self.metrics.tasks_submitted.inc()
            self.metrics.tasks_active.set(self.tasks.active_count)
            if fut is not None:
                fut.set_result(record)
            self.publish_task(record, first)
            return record
        finally:
            self._pending -= 1
            if record.idempotency_key is not None:
                self._inflight.pop(record.idempotency_key, None)

    def _accept(
        self, req: TaskRequest, key: str | None, request_hash: str | None
    ) -> tuple[TaskRecord, Goal]:
        now = self.now
        task_id = uuid.uuid4().hex[:12]
        ord_ = self.tasks.allocate_ord()
        label = req.label or f"{req.kind.value}-{ord_}"
        spec = make_spec(
            req,
            task_id=task_id,
            label=label,
            now_s=now,
            clock=self.clock,
            library=self.library,
            resources=self.resources,
            late_policy=self.late_policy,
            bidding=self.settings.bidding,
        )
        try:
            goal = self.library.build_goal(spec, validated=True)  # make_spec validated it
        except ValueError as exc:
            raise Rejected(str(exc), field_of(str(exc))) from exc
        record = TaskRecord(
            spec=spec,
            ord=ord_,
            requested_at=iso(to_wall(self.clock, now)),
            deadline_at=None
            if spec.deadline_t is None
            else iso(to_wall(self.clock, spec.deadline_t)),
            idempotency_key=key,
            request_hash=request_hash,
        )
        if self.last_snap is not None:
            try:
                record.refresh_estimate(self.library.estimate(spec, self.last_snap), now)
            except Exception:
                record.estimate_s = None
        record.next_event("accepted", now, self.clock, detail=None, status="queued")
        return record, goal

    async def cancel(self, task_id: str) -> TaskRecord:
        """Cancel an unfinished task now; it leaves the auctions on the next cycle."""
        record = self.tasks.get(task_id)
        if record is None:
            raise NotFound(f"id: no task {task_id!r}", "id")
        if record.finished:
            raise Conflict(f"id: task {task_id!r} is already {record.status}; nothing to cancel")
        now = self.now
        record.finish("cancelled", now, self.clock)
        event = record.next_event("cancelled", now, self.clock, detail="cancelled by request")
        self.tasks.finished(record)
        self._inbox.append(("cancel", task_id))
        self.metrics.tasks_finished.labels("cancelled").inc()
        self.metrics.tasks_active.set(self.tasks.active_count)
        await self.store.save_task(record.stored(), event)
        self.publish_task(record, event)
        return record

    def record_events(self, result: StepResult, now: float) -> None:
        for ev in result.events:
            record = self.tasks.active(ev.task)
            if record is None:
                continue
            root = ev.goal in (None, ev.task)
            extra = {"goal": ev.goal, "behavior": ev.behavior, "resource": ev.resource}
            if ev.kind in _FINAL and root:
                self.finish(record, _FINAL[ev.kind], now, ev.detail, extra)
                continue
            kind = ev.kind.value
            if ev.kind is EventKind.COMPLETED:
                kind = "subgoal_completed"
            elif ev.kind is EventKind.ACTIVE and record.status == "queued":
                record.status = "active"
            event = record.next_event(kind, now, self.clock, ev.detail, **extra)
            if ev.kind is EventKind.ACTIVE:
                self.store.save_task_nowait(record.stored(), event)
            else:
                self.store.add_event_nowait(record.id, event)
            if self.settings.stream_all_events or ev.kind not in _HOLDING:
                self.publish_task(record, event)

    def finish(
        self,
        record: TaskRecord,
        status: str,
        now: float,
        detail: str | None,
        extra: dict[str, Any] | None = None,
    ) -> None:
        record.finish(status, now, self.clock, error=detail if status == "failed" else None)
        event = record.next_event(status, now, self.clock, detail, **(extra or {}))
        self.tasks.finished(record)
        self.metrics.tasks_finished.labels(status).inc()
        self.metrics.tasks_active.set(self.tasks.active_count)
        self.store.save_task_nowait(record.stored(), event)
        self.publish_task(record, event)

    def refresh_estimates(self, goals: Iterable[Goal], now: float) -> None:
        for goal in goals:
            record = self.tasks.active(goal.id)
            if record is not None:
                record.refresh_estimate(goal.last_estimate, now)

    async def restore(self, now: float) -> None:
        """Bring back stored tasks; unfinished ones rejoin (past critical deadlines: missed)."""
        stored = await asyncio.to_thread(self.store.load)
        for item in stored:
            try:
                record = TaskRecord.from_stored(item.data, item.events, self.clock)
            except (KeyError, ValueError, TypeError):
                continue
            self.tasks.add(record)
            if record.finished:
                continue
            spec = record.spec
            tc = spec.time_constraint()
            if tc is not None and tc.deadline <= now and tc.droppable:
                self.finish(record, "missed", now, "the deadline passed while the service was down")
                continue
            try:
                goal = self.library.build_goal(spec)
            except Exception as exc:
                self.finish(record, "failed", now, f"restore: {type(exc).__name__}: {exc}")
                continue
            event = record.next_event("restored", now, self.clock, "back after a restart")
            self.store.save_task_nowait(record.stored(), event)
            self._inbox.append(("add", goal))
        self.metrics.tasks_active.set(self.tasks.active_count)
        await self.store.flush()

    def publish_task(self, record: TaskRecord, event: dict[str, Any]) -> None:
        if len(self.hub):
            self.hub.publish(
                {
                    "type": "task",
                    "t": round(self.now, 4),
                    "event": event,
                    "task": record.public(self.now),
                }
            )
