"""The one domain validator: from a :class:`~app.runtime.commands.TaskRequest` to a spec.

Pydantic (``app.api.schemas``) checks the shape of a body; meaning is checked here, once, for
the API, the batch route, the fleet's agents and scenario runs alike (with the behavior
library: this robot's resources, the world's places and objects). Each refusal is a
:class:`~app.runtime.errors.Rejected` that names the field.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

from app.arbiter.goal import Constraint, DeadlineReading, LatePolicy
from app.clock import Clock, from_wall, iso, to_wall
from app.runtime.commands import TaskRequest
from app.runtime.errors import Rejected
from app.tasks import NEEDS_OBJECT, NEEDS_TARGET, TaskSpec

if TYPE_CHECKING:
    from app.behaviors.library import Library

#: The bidding modes a task may ask for (``TaskSpec.bidding``).
BIDDINGS = ("paper", "plus")

#: The furthest a deadline may lie ahead, in robot seconds (about 115 days): beyond it a
#: date is a typo, and far enough beyond it cannot even be written back as a date.
MAX_AHEAD_S = 1e7


def make_spec(
    req: TaskRequest,
    *,
    task_id: str,
    label: str,
    now_s: float,
    clock: Clock,
    library: Library,
    late_policy: LatePolicy,
    bidding: str = "paper",
) -> TaskSpec:
    """A validated spec on the robot clock, or :class:`Rejected` naming the problem;
    ``late_policy`` and ``bidding`` are the defaults for requests that do not say."""
    try:
        _check(req)
        spec = TaskSpec(
            id=task_id,
            kind=req.kind,
            label=label,
            requested_t=now_s,
            target=req.target,
            object=req.object,
            deadline_t=_deadline_t(req, now_s, clock),
            constraint=req.constraint or Constraint.CRITICAL,
            late_policy=req.late_policy or late_policy,
            reading=req.reading or DeadlineReading.FINISH,
            requester=req.requester,
            bidding=req.bidding or bidding,
        )
        library.validate(spec)  # resources, the place on the map, the object in the world
    except ValueError as exc:
        raise rejected(str(exc)) from exc
    return spec


def _check(req: TaskRequest) -> None:
    if req.bidding is not None and req.bidding not in BIDDINGS:
        raise ValueError(f"bidding: must be 'paper' or 'plus', got {req.bidding!r}")
    if req.kind in NEEDS_TARGET and req.target is None:
        raise ValueError(f"target: kind {req.kind.value!r} needs a target {{x, y}}")
    if req.kind in NEEDS_OBJECT and not req.object:
        raise ValueError(f"object: kind {req.kind.value!r} needs an object name")
    if req.target is not None and not all(math.isfinite(v) for v in req.target):
        raise ValueError(f"target: {req.target!r} is not a pair of finite numbers")
    if req.deadline_s is not None and req.deadline_at is not None:
        raise ValueError("deadline_s: give deadline_s or deadline_at, not both")


def _deadline_t(req: TaskRequest, now_s: float, clock: Clock) -> float | None:
    if req.deadline_s is not None:
        if not math.isfinite(req.deadline_s):
            raise ValueError(f"deadline_s: {req.deadline_s!r} is not a finite number")
        if req.deadline_s <= 0:
            raise ValueError(f"deadline_s: {req.deadline_s} s is not in the future (must be > 0)")
        return now_s + req.deadline_s
    if req.deadline_at is None:
        return None
    deadline_t = from_wall(clock, req.deadline_at)
    if deadline_t > now_s + MAX_AHEAD_S:
        raise ValueError(
            f"deadline_at: {req.deadline_at.isoformat()} is more than {MAX_AHEAD_S:g} s "
            "ahead of the robot's time"
        )
    if deadline_t <= now_s:
        raise ValueError(
            f"deadline_at: {iso(req.deadline_at)} is in the past "
            f"(the robot's time is {iso(to_wall(clock, now_s))}; see GET /api/v1/time)"
        )
    return deadline_t


def rejected(message: str) -> Rejected:
    """A refusal naming the field its message starts with (``"target: ..."`` -> ``target``)."""
    head, sep, _ = message.partition(":")
    return Rejected(message, head.strip() if sep and head.strip().isidentifier() else None)


def indexed(exc: Rejected, index: int) -> Rejected:
    """The same refusal for item ``index`` of a batch (``field`` becomes ``[i].field``)."""
    where = f"[{index}]" if exc.field is None else f"[{index}].{exc.field}"
    text = exc.message if exc.field is None else exc.message.removeprefix(f"{exc.field}: ")
    return Rejected(f"{where}: {text}", where)
