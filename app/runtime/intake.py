"""Task intake: from a request (what a person typed) to a validated :class:`TaskSpec`.

The API parses JSON into a :class:`TaskRequest` (pydantic has already checked types and
finiteness); :func:`make_spec` puts it on the robot's clock and checks what only the robot
can know: whether the deadline is still ahead, whether this robot has the resources the kind
needs, and (through the behavior library) whether the target is on the map and outside the
walls and the object exists. Every refusal is a :class:`RequestError` that names the field.
"""

from __future__ import annotations

import math
from collections.abc import Collection
from dataclasses import dataclass
from datetime import datetime

from app.arbiter.goal import Constraint, DeadlineReading, LatePolicy
from app.runtime.clock import Clock, from_wall, iso, to_wall
from app.runtime.ports import BehaviorLibrary
from app.tasks import NEEDS_OBJECT, NEEDS_TARGET, TaskKind, TaskSpec


class RequestError(Exception):
    """A request the service refuses; ``status`` is the HTTP status it maps to."""

    status = 400

    def __init__(self, message: str, field: str | None = None) -> None:
        super().__init__(message)
        self.message = message
        self.field = field


class Rejected(RequestError):
    """Invalid task (422)."""

    status = 422


class NotFound(RequestError):
    status = 404


class Conflict(RequestError):
    status = 409


class TooMany(RequestError):
    """A limit was reached (429)."""

    status = 429


class Unavailable(RequestError):
    """The service cannot take it right now (503), e.g. the store failed."""

    status = 503


@dataclass(frozen=True, slots=True)
class TaskRequest:
    kind: TaskKind
    target: tuple[float, float] | None = None
    object: str | None = None
    deadline_s: float | None = None
    """Relative to the moment the service accepts it, in robot seconds."""
    deadline_at: datetime | None = None
    """Absolute, on the robot's UTC (see ``GET /api/v1/time``)."""
    constraint: Constraint | None = None
    late_policy: LatePolicy | None = None
    reading: DeadlineReading | None = None
    """``finish`` (default: done by the deadline) or ``start`` (paper phase 2)."""
    label: str | None = None
    requester: str | None = None
    bidding: str | None = None
    """``paper`` or ``plus``; ``None``: the server's ``bidding`` setting."""


#: The bidding modes a task may ask for (``TaskSpec.bidding``).
BIDDINGS = ("paper", "plus")


def make_spec(
    req: TaskRequest,
    *,
    task_id: str,
    label: str,
    now_s: float,
    clock: Clock,
    library: BehaviorLibrary,
    resources: Collection[str],
    late_policy: LatePolicy,
    bidding: str = "paper",
) -> TaskSpec:
    """A validated spec on the robot clock, or :class:`Rejected` naming the problem.

    ``bidding`` is the server's default for requests that do not say how to bid."""
    if req.bidding is not None and req.bidding not in BIDDINGS:
        raise Rejected(f"bidding: must be 'paper' or 'plus', got {req.bidding!r}", "bidding")
    if req.kind in NEEDS_TARGET and req.target is None:
        raise Rejected(f"target: kind {req.kind.value!r} needs a target {{x, y}}", "target")
    if req.kind in NEEDS_OBJECT and not req.object:
        raise Rejected(f"object: kind {req.kind.value!r} needs an object name", "object")
    if req.target is not None and not all(math.isfinite(v) for v in req.target):
        raise Rejected(f"target: {req.target!r} is not a pair of finite numbers", "target")
    if req.deadline_s is not None and req.deadline_at is not None:
        raise Rejected("deadline_s: give deadline_s or deadline_at, not both", "deadline_s")

    deadline_t: float | None = None
    if req.deadline_s is not None:
        if not math.isfinite(req.deadline_s):
            raise Rejected(f"deadline_s: {req.deadline_s!r} is not a finite number", "deadline_s")
        if req.deadline_s <= 0:
            raise Rejected(
                f"deadline_s: {req.deadline_s} s is not in the future (must be > 0)", "deadline_s"
            )
        deadline_t = now_s + req.deadline_s
    elif req.deadline_at is not None:
        deadline_t = from_wall(clock, req.deadline_at)
        if deadline_t <= now_s:
            raise Rejected(
                f"deadline_at: {iso(req.deadline_at)} is in the past "
                f"(the robot's time is {iso(to_wall(clock, now_s))}; see GET /api/v1/time)",
                "deadline_at",
            )

    needed = library.resources_for(req.kind)
    missing = sorted(set(needed) - set(resources))
    if missing:
        raise Rejected(
            f"kind: {req.kind.value!r} needs resource {', '.join(missing)}, which this robot "
            f"lacks (it has {', '.join(sorted(resources))})",
            "kind",
        )
    constraint = req.constraint or Constraint.CRITICAL
    try:
        spec = TaskSpec(
            id=task_id,
            kind=req.kind,
            label=label,
            requested_t=now_s,
            target=req.target,
            object=req.object,
            deadline_t=deadline_t,
            constraint=constraint,
            late_policy=req.late_policy or late_policy,
            reading=req.reading or DeadlineReading.FINISH,
            requester=req.requester,
            bidding=req.bidding or bidding,
        )
        library.validate(spec)
    except ValueError as exc:
        raise Rejected(str(exc), field_of(str(exc))) from exc
    return spec


def field_of(message: str) -> str | None:
    """The field a library message starts with (``"target: ..."`` -> ``"target"``)."""
    head, sep, _ = message.partition(":")
    head = head.strip()
    if sep and head.isidentifier():
        return head
    return None
