"""The loop's task table: every task's record from request to final status, in bounded memory.

A task lives here while it is unfinished, then among the ``recent_tasks`` most recently
finished, then only in the store. The table turns requests into records and goals
(:meth:`TaskTable.accept`, all or nothing) and the arbiter's events into new records
(:meth:`TaskTable.apply`), and queues the store rows and stream events each change makes. The
:class:`~app.runtime.control.ControlLoop` that owns it adds and cancels the goals.
"""

from __future__ import annotations

import asyncio
import contextlib
import secrets
import time
from collections.abc import Awaitable, Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any, TypeVar

from app.arbiter import EventKind, StepResult
from app.arbiter.goal import Goal, LatePolicy
from app.clock import Clock, iso, to_wall
from app.runtime.commands import Submit, Submitted, TaskRequest
from app.runtime.errors import Conflict, Rejected, TooMany, Unavailable
from app.runtime.metrics import LoopMetrics
from app.runtime.state import TaskEvent
from app.runtime.taskrecord import FINISHED, Event, TaskRecord
from app.runtime.validate import indexed, make_spec, rejected
from app.settings import Settings
from app.store import Rows, Store, StoredTask
from app.store_unsaved import Retry
from app.tasks import TaskSpec

if TYPE_CHECKING:
    from app.behaviors.library import Library

_HOLDING = frozenset({EventKind.WON, EventKind.LOST})
"""Resource changes: in the event log, on the stream only with ``stream_all_events``."""

SLICE_S = 0.001
"""Seconds of work on a batch between two pauses (``command_window_s``, 3 ms, is longer: a
slice never reaches into a paced wake-up, however costly each request of the batch is)."""

RowItem = tuple[dict[str, Any] | None, Event | None, str]
In = TypeVar("In")
Out = TypeVar("Out")


@dataclass(frozen=True, slots=True)
class Accepted:
    """A submission's new records and goals, and the commit its answer waits for."""

    records: tuple[TaskRecord, ...]
    goals: tuple[Goal, ...]
    commit: asyncio.Future[Any]


class TaskTable:
    def __init__(
        self,
        *,
        clock: Clock,
        library: Library,
        store: Store,
        metrics: LoopMetrics,
        settings: Settings,
        late_policy: LatePolicy,
        pause: Callable[[], Awaitable[None]],
    ) -> None:
        """``pause``: awaited between slices of a big batch."""
        self.clock = clock
        self.pause = pause
        self.library = library
        self.store = store
        self.metrics = metrics
        self.settings = settings
        self.late_policy = late_policy
        self._unfinished: dict[str, TaskRecord] = {}
        self._recent: dict[str, TaskRecord] = {}  # oldest first (a dict copies 20x faster)
        self._inflight: dict[str, asyncio.Future[tuple[TaskRecord, ...] | None]] = {}
        self.next_ord = 1
        self.events: list[TaskEvent] = []  # since the loop last published a cycle's state
        self._rows: list[RowItem] = []
        metrics.watch_store(store.unsaved)
        self._views: tuple[Mapping[str, TaskRecord], Mapping[str, TaskRecord]] | None = None
        self._finished = {s: metrics.tasks_finished.labels(s) for s in FINISHED}

    @property
    def active_count(self) -> int:
        return len(self._unfinished)

    def get(self, task_id: str) -> TaskRecord | None:
        return self._unfinished.get(task_id) or self._recent.get(task_id)

    def active(self, task_id: str) -> TaskRecord | None:
        return self._unfinished.get(task_id)

    def views(self) -> tuple[Mapping[str, TaskRecord], Mapping[str, TaskRecord]]:
        """(unfinished, recent) as copies nobody changes afterwards."""
        if self._views is None:
            self._views = (dict(self._unfinished), dict(self._recent))
            self.metrics.tasks_active.set(len(self._unfinished))
        return self._views

    async def replay(self, cmd: Submit) -> Submitted | None:
        """The tasks an earlier submission with the same key created, or ``None``, in which
        case this submission holds the key until it is answered (concurrent retries wait)."""
        key = cmd.idempotency_key
        if key is None:
            return None
        while (inflight := self._inflight.get(key)) is not None:
            if (found := await asyncio.shield(inflight)) is not None:
                break
            # the first attempt failed: wait for the next one, or try afresh
        else:
            self._inflight[key] = asyncio.get_running_loop().create_future()
            try:
                found = await self._find_keyed(key, len(cmd.requests))
            except BaseException:
                self._settle(key, None)
                raise
            if not found:
                return None
            self._settle(key, found)
        if cmd.request_hash is not None and found[0].request_hash not in (None, cmd.request_hash):
            raise Conflict(
                "Idempotency-Key: this key was already used with a different body",
                "Idempotency-Key",
            )
        return Submitted(found, replayed=True)

    async def _find_keyed(self, key: str, n: int) -> tuple[TaskRecord, ...]:
        found: list[TaskRecord] = []
        for i in range(n):
            stored = await self.store.find_key(key if i == 0 else f"{key}#{i}")
            if stored is None:
                break
            record = self.get(stored.data["id"]) or self._from_stored(stored)
            if record is None:
                break
            found.append(record)
        return tuple(found)

    async def accept(
        self,
        cmd: Submit,
        now: float,
        snap: Any,
        plan: Callable[[Sequence[TaskSpec]], Awaitable[None]],
    ) -> Accepted:
        """Validate every request (all or nothing), then ``plan`` their paths (so a refused
        batch costs no path sweep), then record them and queue their commit."""
        n = len(cmd.requests)
        key = cmd.idempotency_key
        try:
            if self.active_count + n > self.settings.max_active_tasks:
                raise TooMany(
                    f"too many active tasks ({self.active_count} + {n}, limit "
                    f"{self.settings.max_active_tasks}); cancel some or wait for them to finish"
                )
            specs = await self.each(cmd.requests, lambda i, req: self._spec(req, now))
            await plan([spec for _, spec in specs])
            at = self.at(now)

            def build(i: int, item: tuple[int, TaskSpec]) -> tuple[TaskRecord, Goal]:
                k = key if key is None or i == 0 else f"{key}#{i}"
                return self._build(*item, at, snap, k, cmd.request_hash)

            built = await self.each(specs, build)
        except BaseException:
            self._settle(key, None)
            raise
        records = tuple(r for r, _ in built)
        for record in records:
            self.put(record)
            self.events.append(TaskEvent(record, record.events[-1]))
        rows = Rows.many([(r.stored(), r.events[-1], r.id) for r in records])
        return Accepted(records, tuple(g for _, g in built), self.store.write(rows))

    async def each(self, items: Sequence[In], fn: Callable[[int, In], Out]) -> list[Out]:
        """``fn`` on every item of a batch, in slices (a cycle may run between two); a
        refusal names the item's index (``[3].target``)."""
        out: list[Out] = []
        until = time.perf_counter() + SLICE_S
        for i, item in enumerate(items):
            if time.perf_counter() > until:
                await self.pause()
                until = time.perf_counter() + SLICE_S
            try:
                out.append(fn(i, item))
            except Rejected as exc:
                raise exc if len(items) == 1 else indexed(exc, i) from None
        return out

    async def committed(self, accepted: Accepted, key: str | None) -> Submitted:
        """Wait for the commit; on failure the tasks are forgotten (:class:`Unavailable`)."""
        try:
            await accepted.commit
        except Exception as exc:
            for record in accepted.records:
                self.forget(record.id)
            self._settle(key, None)
            raise Unavailable(f"store: the task could not be saved ({exc})") from exc
        self.metrics.tasks_submitted.inc(len(accepted.records))
        tasks = tuple(self.get(r.id) or r for r in accepted.records)  # failed already, maybe
        self._settle(key, tasks)
        return Submitted(tasks)

    def accept_now(
        self, req: TaskRequest, now: float, snap: Any, key: str | None, task_id: str | None
    ) -> tuple[TaskRecord, Goal]:
        """Accept one request without waiting for a commit (a scenario's tasks)."""
        record, goal = self._build(*self._spec(req, now, task_id), self.at(now), snap, key, None)
        self.note(record)
        self.metrics.tasks_submitted.inc()
        return record, goal

    def _settle(self, key: str | None, tasks: tuple[TaskRecord, ...] | None) -> None:
        """Release ``key``: its retries waiting get ``tasks`` (``None``: this attempt failed)."""
        fut = None if key is None else self._inflight.pop(key, None)
        if fut is not None:
            fut.set_result(tasks)

    def _spec(
        self, req: TaskRequest, now: float, task_id: str | None = None
    ) -> tuple[int, TaskSpec]:
        """The request validated (:func:`make_spec`), with its place in submission order."""
        ord_ = self.next_ord
        spec = make_spec(
            req,
            task_id=task_id or secrets.token_hex(6),
            label=req.label or f"{req.kind.value}-{ord_}",
            now_s=now,
            clock=self.clock,
            library=self.library,
            late_policy=self.late_policy,
            bidding=self.settings.bidding,
        )
        self.next_ord += 1
        return ord_, spec

    def _build(
        self, ord_: int, spec: TaskSpec, at: str, snap: Any, key: str | None, digest: str | None
    ) -> tuple[TaskRecord, Goal]:
        try:
            goal = self.library.build_goal(spec, validated=True)
        except ValueError as exc:
            raise rejected(str(exc)) from exc
        estimate: float | None = None
        if snap is not None:
            with contextlib.suppress(Exception):
                estimate = self.library.estimate(spec, snap)
        deadline_at = None if spec.deadline_t is None else self.at(spec.deadline_t)
        record = TaskRecord(
            spec, ord_, at, deadline_at, "queued", estimate, None, None, None, key, digest
        )
        return record.with_event("accepted", spec.requested_t, at, status="queued"), goal

    def at(self, t_s: float) -> str:
        """Robot time ``t_s`` as an ISO 8601 UTC instant."""
        return iso(to_wall(self.clock, t_s))

    def put(self, record: TaskRecord) -> None:
        """Add or replace a task's record (a finished one moves to the recent cache)."""
        self._views = None
        if not record.finished:
            self._unfinished[record.id] = record
            return
        self._unfinished.pop(record.id, None)
        self._recent.pop(record.id, None)  # to the end
        self._recent[record.id] = record
        while len(self._recent) > self.settings.recent_tasks:
            self.store.unsaved.evicted(self._recent.pop(next(iter(self._recent))))

    def forget(self, task_id: str) -> None:
        """Drop a task that was never committed."""
        self._views = None
        self._unfinished.pop(task_id, None)
        self._recent.pop(task_id, None)
        self.store.unsaved.forget(task_id)

    def note(self, record: TaskRecord, *, stream: bool = True, row: bool = True) -> None:
        """Keep ``record`` after its latest event; queue that event (and, with ``row``, the
        task row) for the store and the event for the stream."""
        event = record.events[-1]
        self.put(record)
        self.events.append(TaskEvent(record, event, stream))
        self._rows.append((record.stored() if row else None, event, record.id))

    def finish(
        self,
        record: TaskRecord,
        status: str,
        now: float,
        detail: str | None,
        estimate_s: float | None = None,
        extra: dict[str, Any] | None = None,
        at: str | None = None,
    ) -> TaskRecord:
        """End a task with ``status`` at ``now`` (``at``: the same instant in ISO 8601);
        its final event is recorded and queued."""
        at = at or self.at(now)
        changes = {
            "status": status, "finished_t": now, "finished_at": at,
            "estimate_s": record.estimate_s if estimate_s is None else estimate_s,
            "error": detail if status == "failed" and detail is not None else record.error,
        }  # fmt: skip
        record = record.with_event(status, now, at, detail, changes, **(extra or {}))
        self.note(record)
        self._finished[status].inc()
        return record

    def apply(self, result: StepResult, now: float, estimates: Mapping[str, float]) -> None:
        """The cycle's task events: status changes, event-log entries, store rows."""
        at = self.at(now)
        for ev in result.events:
            record = self._unfinished.get(ev.task)
            if record is None:
                continue
            extra = {"goal": ev.goal, "behavior": ev.behavior, "resource": ev.resource}
            kind = ev.kind.value
            if kind in FINISHED and ev.goal in (None, ev.task):
                self.finish(record, kind, now, ev.detail, estimates.get(ev.task), extra, at)
                continue
            if ev.kind is EventKind.COMPLETED:
                kind = "subgoal_completed"
            changes: dict[str, Any] | None = None
            if ev.kind is EventKind.ACTIVE and record.status == "queued":
                changes = {"status": "active"}
            elif ev.kind is EventKind.WON and record.started_t is None:
                changes = {"started_t": now}
            record = record.with_event(kind, now, at, ev.detail, changes, **extra)
            stream = self.settings.stream_all_events or ev.kind not in _HOLDING or bool(changes)
            self.note(record, stream=stream, row=ev.kind is EventKind.ACTIVE)

    def flush(self) -> asyncio.Future[Any] | None:
        """Hand the rows queued since the last flush (and, unless one is in flight, a retry
        of what failed before: :mod:`app.store_unsaved`) to the store; the loop does not
        wait, the future tells who wants to know."""
        retry = self.store.unsaved.retry(self.get, self.store.commits)
        if not self._rows and retry is None:
            return None
        items, self._rows = self._rows, []
        rows = Rows.many(items) + (retry.rows if retry else Rows())  # current records win
        commit = self.store.write(rows)
        evicted = self.store.unsaved.take_evicted()
        commit.add_done_callback(lambda f: self._committed(f, rows, retry, evicted))
        return commit

    def _committed(
        self, commit: asyncio.Future[Any], rows: Rows, retry: Retry | None, evicted: list[str]
    ) -> None:
        ok = not commit.cancelled() and commit.exception() is None
        if not ok:
            self.metrics.store_unsaved_dropped.inc(self.store.unsaved.failed(rows))
        if retry is not None:
            self.store.unsaved.settled(retry, ok, self.store.commits)
        self.store.unsaved.answered(evicted)

    def restore(
        self, live: Sequence[StoredTask], recent: Sequence[StoredTask], top_ord: int, now: float
    ) -> list[Goal]:
        """Bring back stored tasks; returns the goals of the unfinished ones to rejoin
        (a critical deadline that passed while the service was down: ``missed``)."""
        self.next_ord = top_ord + 1
        for item in recent:
            record = self._from_stored(item)
            if record is not None:
                self.put(record)
        goals: list[Goal] = []
        for item in live:
            record = self._from_stored(item)
            if record is None:
                continue
            tc = record.spec.time_constraint()
            if tc is not None and tc.deadline <= now and tc.droppable:
                self.finish(record, "missed", now, "the deadline passed while the service was down")
                continue
            try:
                goals.append(self.library.build_goal(record.spec))
            except Exception as exc:
                self.finish(record, "failed", now, f"restore: {type(exc).__name__}: {exc}")
                continue
            self.note(record.with_event("restored", now, self.at(now), "back after a restart"))
        return goals

    def _from_stored(self, item: StoredTask) -> TaskRecord | None:
        try:
            return TaskRecord.from_stored(item.data, item.events, self.clock)
        except (KeyError, ValueError, TypeError):
            return None
