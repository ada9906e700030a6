"""A task's record: what the API shows, the store persists and the stream sends.

:class:`TaskRecord` is immutable: the control loop replaces a task's record on every change
(a new event, a new status), so a record handed to another thread (in a
:class:`~app.runtime.state.CycleState`) never changes under its reader. It holds the
:class:`~app.tasks.TaskSpec` (on this run's robot clock) and the absolute instants as ISO
8601 UTC strings; :meth:`TaskRecord.stored` gives the clock-free form written to SQLite and
:meth:`TaskRecord.from_stored` maps it back onto a new run's clock.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

from app.arbiter.goal import Constraint, DeadlineReading, LatePolicy
from app.clock import Clock, from_wall, parse_iso
from app.tasks import TaskKind, TaskSpec, plain_reduce

FINISHED = frozenset({"completed", "missed", "cancelled", "failed"})
STATUSES = ("queued", "active", "completed", "missed", "cancelled", "failed")

Event = dict[str, Any]
"""One entry of a task's event log: ``seq``, ``task``, ``kind``, ``t``, ``at``, ``detail``..."""


@dataclass(frozen=True, slots=True)
class TaskRecord:
    spec: TaskSpec
    ord: int
    requested_at: str
    deadline_at: str | None
    status: str = "queued"
    estimate_s: float | None = None
    """The estimate when the record last changed (live ones: ``CycleState.estimates``)."""
    finished_t: float | None = None
    finished_at: str | None = None
    error: str | None = None
    idempotency_key: str | None = None
    request_hash: str | None = None
    started_t: float | None = None
    """When one of its behaviors first won a resource (what a "start by" deadline reads)."""
    events: tuple[Event, ...] = ()
    __reduce__ = plain_reduce

    @property
    def id(self) -> str:
        return self.spec.id

    @property
    def finished(self) -> bool:
        return self.status in FINISHED

    def with_event(
        self, kind: str, t_s: float, at: str, detail: str | None = None,
        changes: dict[str, Any] | None = None, **extra: Any,
    ) -> TaskRecord:  # fmt: skip
        """This record with one more event (the next ``seq``) at robot time ``t_s`` (``at``:
        the same instant in ISO 8601) and ``changes`` to its fields."""
        event = {
            "seq": len(self.events) + 1,
            "task": self.spec.id,
            "kind": kind,
            "t": round(t_s, 4),
            "at": at,
            "detail": detail,
        }
        event.update(extra)
        values = list(plain_reduce(self)[1])  # no fields() per call
        for name, value in (changes or {}).items():
            values[_INDEX[name]] = value
        values[-1] = (*self.events, event)
        return TaskRecord(*values)

    def public(self, now_s: float, estimate_s: float | None = None) -> dict[str, Any]:
        """The task as REST and the stream show it (``estimate_s``: the live estimate)."""
        s = self.spec
        est = self.estimate_s if estimate_s is None or self.finished else estimate_s
        if est is not None and est != est:
            est = None
        completed = self.status == "completed"
        deadline = s.deadline_t
        finished_t = None if self.finished_t is None else round(self.finished_t, 4)
        by_start = deadline is not None and s.reading is DeadlineReading.START
        started = self.started_t if self.started_t is not None or not completed else finished_t
        if deadline is None:
            late, slack = False, None
        elif by_start and started is not None:  # "start by": met or not once it has started
            late, slack = started > deadline, round(deadline - started, 3)
        elif by_start and not self.finished:
            late, slack = now_s > deadline, round(deadline - now_s, 3)
        elif completed and self.finished_t is not None:
            late = self.finished_t > deadline
            slack = round(deadline - self.finished_t, 3)
        elif self.finished:
            late, slack = self.status == "missed", None
        else:
            late = now_s + (est or 0.0) > deadline
            slack = round(deadline - now_s - (est or 0.0), 3)
        feasible = None if est is None and not self.finished and not by_start else not late
        return {
            "id": s.id,
            "kind": s.kind.value,
            "label": s.label,
            "status": self.status,
            "requested_at": self.requested_at,
            "deadline_at": self.deadline_at,
            "constraint": s.constraint.value if deadline is not None else None,
            "late_policy": s.late_policy.value,
            "reading": s.reading.value if deadline is not None else None,
            "bidding": s.bidding,
            "estimate": {
                "time_left_s": None if est is None else round(est, 3),
                "feasible": feasible,
            },
            "late": late,
            "completed_at": self.finished_at if completed else None,
            "finished_at": self.finished_at,
            "target": None if s.target is None else {"x": s.target[0], "y": s.target[1]},
            "object": s.object,
            "requester": s.requester,
            "slack_s": slack,
            "error": self.error,
            "requested_t": round(s.requested_t, 4),
            "deadline_t": None if deadline is None else round(deadline, 4),
            "completed_t": finished_t if completed else None,
            "finished_t": finished_t,
            "started_t": None if self.started_t is None else round(self.started_t, 4),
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
            "finished_at": self.finished_at,
            "error": self.error,
            "idempotency_key": self.idempotency_key,
            "request_hash": self.request_hash,
            "started_at": _first_won(self.events),
            "extra": s.extra,
        }

    @classmethod
    def from_stored(cls, data: dict[str, Any], events: list[Event], clock: Clock) -> TaskRecord:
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
        won = data.get("started_at") or _first_won(events)  # a page's rows carry no events
        return cls(
            spec=spec,
            ord=int(data["ord"]),
            requested_at=data["requested_at"],
            deadline_at=deadline_at,
            status=data["status"],
            estimate_s=data.get("estimate_s"),
            finished_t=None if finished_at is None else from_wall(clock, parse_iso(finished_at)),
            finished_at=finished_at,
            error=data.get("error"),
            idempotency_key=data.get("idempotency_key"),
            request_hash=data.get("request_hash"),
            started_t=None if won is None else from_wall(clock, parse_iso(won)),
            events=tuple(events),
        )


_INDEX = {name: i for i, name in enumerate(TaskRecord.__slots__)}  # events: the last


def _first_won(events: Sequence[Event]) -> str | None:
    """When a behavior of the task first won a resource (ISO 8601), from its event log."""
    return next((e["at"] for e in events if e.get("kind") == "won"), None)
