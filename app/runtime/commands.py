"""Commands: the only way other threads and loops change the control loop.

``await handle.call(command)`` (a :class:`~app.runtime.thread.LoopThread` or a
:class:`~app.runtime.control.ControlLoop` stepped by hand) hands a command to the loop, which
answers it between cycles, as soon as it arrives. Refusals raise :mod:`app.runtime.errors`
classes.
"""

from __future__ import annotations

from dataclasses import dataclass
from datetime import datetime
from typing import TYPE_CHECKING

from app.arbiter.goal import Constraint, DeadlineReading, LatePolicy
from app.tasks import TaskKind, plain_reduce

if TYPE_CHECKING:
    from app.runtime.taskrecord import TaskRecord


@dataclass(frozen=True, slots=True)
class TaskRequest:
    """What a person asked for, before validation (the API's body, a scenario's task)."""

    kind: TaskKind
    target: tuple[float, float] | None = None
    object: str | None = None
    deadline_s: float | None = None
    """Relative to the moment the loop accepts it, in robot seconds."""
    deadline_at: datetime | None = None
    """Absolute, on the robot's UTC (see ``GET /api/v1/time``)."""
    constraint: Constraint | None = None
    late_policy: LatePolicy | None = None
    """``None``: the server's (or the scenario's) default."""
    reading: DeadlineReading | None = None
    """``finish`` (default: done by the deadline) or ``start`` (paper phase 2)."""
    label: str | None = None
    requester: str | None = None
    bidding: str | None = None
    """``paper`` or ``plus``; ``None``: the server's ``bidding`` setting."""
    __reduce__ = plain_reduce


@dataclass(frozen=True, slots=True)
class Submit:
    """Create tasks: all of ``requests`` or none, answered (:class:`Submitted`) after the SQLite
    commit. With ``idempotency_key`` a retry gets the same tasks back (``Submitted.replayed``);
    the key bound to another ``request_hash`` is a :class:`~app.runtime.errors.Conflict`."""

    requests: tuple[TaskRequest, ...]
    idempotency_key: str | None = None
    request_hash: str | None = None
    __reduce__ = plain_reduce


@dataclass(frozen=True, slots=True)
class Submitted:
    """The created (or replayed) tasks, in request order."""

    tasks: tuple[TaskRecord, ...]
    replayed: bool = False
    __reduce__ = plain_reduce


@dataclass(frozen=True, slots=True)
class Cancel:
    """End the task ``cancelled``, answered (its ``TaskRecord``) after the commit."""

    task_id: str


@dataclass(frozen=True, slots=True)
class EStop:
    """Stop now (zero velocity at once and every cycle until :class:`Release`); tasks keep
    their place, their deadlines keep running. ``EStop`` and ``Release`` answer ``None``."""


@dataclass(frozen=True, slots=True)
class Release:
    """Let the auctions drive the robot again from the next cycle."""


@dataclass(frozen=True, slots=True)
class Auctions:
    """The latest rounds with every bid (``limit``: only the best), answered with the
    ``auctions`` view: built by the loop, which holds the bid tables."""

    limit: int | None = None


Command = Submit | Cancel | EStop | Release | Auctions
