"""The task registry: every task the service accepted, its public record and its event log.

A :class:`TaskRecord` is what the API shows and the store persists. It holds the
:class:`~app.tasks.TaskSpec` (on this run's robot clock) and the absolute instants as ISO
8601 UTC strings; :meth:`TaskRecord.stored` gives the clock-free form written to SQLite, and
:meth:`TaskRecord.from_stored` maps it back onto a new run's clock.

The :class:`TaskRegistry` indexes records by id and by ``Idempotency-Key`` and keeps the set
of unfinished ones (for the active-task limit) without scanning.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass, field
from typing import Any

import orjson

from app.arbiter.goal import Constraint, DeadlineReading, LatePolicy
from app.jsonio import dumps
from app.runtime.clock import Clock, from_wall, iso, parse_iso, to_wall
from app.tasks import TaskKind, TaskSpec

FINISHED = frozenset({"completed", "missed", "cancelled", "failed"})
STATUSES = ("queued", "active", "completed", "missed", "cancelled", "failed")


@dataclass(slots=True)
class TaskRecord:
    spec: TaskSpec
    ord: int
    requested_at: str
    deadline_at: str | None
    status: str = "queued"
    estimate_s: float | None = None
    feasible: bool = True
    finished_t: float | None = None
    finished_at: str | None = None
    error: str | None = None
    idempotency_key: str | None = None
    request_hash: str | None = None
    events: list[dict[str, Any]] = field(default_factory=list)

    @property
    def id(self) -> str:
        return self.spec.id

    @property
    def finished(self) -> bool:
        return self.status in FINISHED

    def next_event(
        self, kind: str, t_s: float, clock: Clock, detail: str | None = None, **extra: Any
    ) -> dict[str, Any]:
        """Append an event with the next ``seq`` and return it."""
        event: dict[str, Any] = {
            "seq": len(self.events) + 1,
            "task": self.id,
            "kind": kind,
            "t": round(t_s, 4),
            "at": iso(to_wall(clock, t_s)),
            "detail": detail,
        }
        event.update(extra)
        self.events.append(event)
        return event

    def finish(self, status: str, t_s: float, clock: Clock, error: str | None = None) -> None:
        self.status = status
        self.finished_t = t_s
        self.finished_at = iso(to_wall(clock, t_s))
        if error is not None:
            self.error = error

    def refresh_estimate(self, estimate_s: float | None, now_s: float) -> None:
        if estimate_s is None or estimate_s != estimate_s:
            return
        self.estimate_s = estimate_s
        deadline = self.spec.deadline_t
        self.feasible = deadline is None or now_s + estimate_s <= deadline

    # -- views ---------------------------------------------------------------------------
    def slack_s(self, now_s: float) -> float | None:
        deadline = self.spec.deadline_t
        if deadline is None:
            return None
        if self.status == "completed" and self.finished_t is not None:
            return round(deadline - self.finished_t, 3)
        if self.finished:
            return None
        return round(deadline - now_s - (self.estimate_s or 0.0), 3)

    def late(self, now_s: float) -> bool:
        deadline = self.spec.deadline_t
        if deadline is None:
            return False
        if self.status == "completed":
            return self.finished_t is not None and self.finished_t > deadline
        if self.status == "missed":
            return True
        if self.finished:
            return False
        return now_s + (self.estimate_s or 0.0) > deadline

    def public(self, now_s: float) -> dict[str, Any]:
        """The task as REST and the stream show it."""
        s = self.spec
        completed = self.status == "completed"
        finished_t = None if self.finished_t is None else round(self.finished_t, 4)
        return {
            "id": s.id,
            "kind": s.kind.value,
            "label": s.label,
            "status": self.status,
            "requested_at": self.requested_at,
            "deadline_at": self.deadline_at,
            "constraint": s.constraint.value if s.deadline_t is not None else None,
            "late_policy": s.late_policy.value,
            "bidding": s.bidding,
            "estimate": {
                "time_left_s": None if self.estimate_s is None else round(self.estimate_s, 3),
                "feasible": self.feasible,
            },
            "late": self.late(now_s),
            "completed_at": self.finished_at if completed else None,
            "finished_at": self.finished_at,
            "target": None if s.target is None else {"x": s.target[0], "y": s.target[1]},
            "object": s.object,
            "requester": s.requester,
            "slack_s": self.slack_s(now_s),
            "error": self.error,
            "requested_t": round(s.requested_t, 4),
            "deadline_t": None if s.deadline_t is None else round(s.deadline_t, 4),
            "completed_t": finished_t if completed else None,
            "finished_t": finished_t,
        }

    def stored(self) -> dict[str, Any]:
        """Clock-free form for the store: absolute instants only."""
        s = self.spec
        return {
            "id": s.id,
            "ord": self.ord,
            "kind": s.kind.value,
            "label": s.label,
            "status": self.status,
            "requested_at": self.requested_at,
            "deadline_at": self.deadline_at,
            "constraint": s.constraint.value,
            "late_policy": s.late_policy.value,
            "reading": s.reading.value,
            "bidding": s.bidding,
            "target": None if s.target is None else list(s.target),
            "object": s.object,
            "requester": s.requester,
            "estimate_s": self.estimate_s,
            "feasible": self.feasible,
            "finished_at": self.finished_at,
            "error": self.error,
            "idempotency_key": self.idempotency_key,
            "request_hash": self.request_hash,
            "extra": s.extra,
        }

    @classmethod
    def from_stored(
        cls, data: dict[str, Any], events: list[dict[str, Any]], clock: Clock
    ) -> TaskRecord:
        """Rebuild a record on ``clock`` (instants become this run's robot seconds)."""
        deadline_at = data.get("deadline_at")
        target = data.get("target")
        spec = TaskSpec(
            id=data["id"],
            kind=TaskKind(data["kind"]),
            label=data["label"],
            requested_t=from_wall(clock, parse_iso(data["requested_at"])),
            target=None if target is None else (float(target[0]), float(target[1])),
            object=data.get("object"),
            deadline_t=None if deadline_at is None else from_wall(clock, parse_iso(deadline_at)),
            constraint=Constraint(data.get("constraint", "critical")),
            late_policy=LatePolicy(data.get("late_policy", "drop")),
            reading=DeadlineReading(data.get("reading", "finish")),
            requester=data.get("requester"),
            bidding=data.get("bidding", "paper"),
            extra=dict(data.get("extra") or {}),
        )
        finished_at = data.get("finished_at")
        return cls(
            spec=spec,
            ord=int(data["ord"]),
            requested_at=data["requested_at"],
            deadline_at=deadline_at,
            status=data["status"],
            estimate_s=data.get("estimate_s"),
            feasible=bool(data.get("feasible", True)),
            finished_t=None if finished_at is None else from_wall(clock, parse_iso(finished_at)),
            finished_at=finished_at,
            error=data.get("error"),
            idempotency_key=data.get("idempotency_key"),
            request_hash=data.get("request_hash"),
            events=list(events),
        )


Packed = tuple[str, int, bytes]
"""A finished record as the registry keeps it: status, ord, and the record with its event log
as JSON. Tuples of strings, ints and bytes are not tracked by Python's cyclic garbage
collector, so thousands of finished tasks add nothing to its full collections."""


class TaskRegistry:
    """Records by id (in submission order), by idempotency key, and the unfinished set.

    Finished records are kept packed (:data:`Packed`) and unpacked on access: a service that
    has taken 100,000 tasks would otherwise hold several hundred thousand live objects, and
    every full garbage collection walks all of them (tens of milliseconds per 10,000 tasks,
    inside whatever the event loop is doing, the control loop included).
    """

    def __init__(self, clock: Clock) -> None:
        self._clock = clock
        self._records: dict[str, TaskRecord | Packed] = {}
        self._by_key: dict[str, str] = {}
        self._unfinished: set[str] = set()
        self.next_ord = 1

    def __len__(self) -> int:
        return len(self._records)

    def __contains__(self, task_id: object) -> bool:
        return task_id in self._records

    def add(self, record: TaskRecord) -> None:
        self._records[record.id] = record
        self.next_ord = max(self.next_ord, record.ord + 1)
        if record.idempotency_key is not None:
            self._by_key[record.idempotency_key] = record.id
        if record.finished:
            self._pack(record)
        else:
            self._unfinished.add(record.id)

    def allocate_ord(self) -> int:
        """The next submission number (also used for default labels)."""
        n = self.next_ord
        self.next_ord += 1
        return n

    def get(self, task_id: str) -> TaskRecord | None:
        found = self._records.get(task_id)
        return None if found is None else self._unpack(found)

    def active(self, task_id: str) -> TaskRecord | None:
        """The record of an unfinished task, or ``None`` (unknown or finished; a finished
        record is not unpacked: the control loop asks this for every event)."""
        found = self._records.get(task_id)
        return found if isinstance(found, TaskRecord) and not found.finished else None

    def status(self, task_id: str) -> str | None:
        """A task's status without unpacking it (``None``: unknown)."""
        found = self._records.get(task_id)
        return None if found is None else _status(found)

    def by_key(self, key: str) -> TaskRecord | None:
        task_id = self._by_key.get(key)
        return None if task_id is None else self.get(task_id)

    def finished(self, record: TaskRecord) -> None:
        """Tell the registry ``record`` reached a final status (it is packed from now on:
        later changes to this object are not seen)."""
        self._unfinished.discard(record.id)
        if record.id in self._records:
            self._pack(record)

    @property
    def active_count(self) -> int:
        return len(self._unfinished)

    def unfinished(self) -> list[TaskRecord]:
        out = []
        for task_id in self._unfinished:
            found = self._records.get(task_id)
            if isinstance(found, TaskRecord):
                out.append(found)
        return out

    def all(self) -> Iterable[TaskRecord]:
        return [self._unpack(r) for r in self._records.values()]

    def page(
        self, statuses: frozenset[str] | None, limit: int, offset: int
    ) -> tuple[list[TaskRecord], int]:
        """Records in submission order, filtered by status; returns (page, total matching)."""
        items: list[TaskRecord | Packed]
        if statuses is None:
            items = list(self._records.values())
        elif statuses <= {"queued", "active"}:
            active = [r for r in self.unfinished() if r.status in statuses]
            active.sort(key=_ord)
            items = list(active)
        else:
            items = [r for r in self._records.values() if _status(r) in statuses]
        return [self._unpack(r) for r in items[offset : offset + limit]], len(items)

    def recent(self, finished_limit: int) -> list[TaskRecord]:
        """Every unfinished record plus the latest ``finished_limit`` finished ones."""
        out: list[TaskRecord] = []
        finished = 0
        for r in reversed(self._records.values()):
            if isinstance(r, TaskRecord) and not r.finished:
                out.append(r)
            elif finished < finished_limit:
                out.append(self._unpack(r))
                finished += 1
        out.reverse()
        return out

    def _pack(self, record: TaskRecord) -> None:
        payload = dumps({"record": record.stored(), "events": record.events})
        self._records[record.id] = (record.status, record.ord, payload)

    def _unpack(self, found: TaskRecord | Packed) -> TaskRecord:
        if isinstance(found, TaskRecord):
            return found
        data = orjson.loads(found[2])
        return TaskRecord.from_stored(data["record"], data["events"], self._clock)


def _ord(record: TaskRecord) -> int:
    return record.ord


def _status(found: TaskRecord | Packed) -> str:
    return found.status if isinstance(found, TaskRecord) else found[0]
