"""The seam between a fleet agent and the robot it speaks for.

:class:`RobotPort` is all the agent needs of "the robot runtime": take a task (committed to
the robot's own store before it returns, so an acknowledged order survives a crash), drop one,
quote one (the bid, from the robot's predicted schedule), e-stop and release, and a cheap
:meth:`RobotPort.status` (the latest state and the schedule with a completion prediction per
open task). Task events come back through the ``on_event`` callback, possibly from another
thread. :class:`app.fleet.local.LocalRobot` implements it over the real control loop; the
benchmark's lightweight agents implement it in memory.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from typing import Any, Literal, Protocol

from app.fleet.schemas import PlannedTask, TaskOrder


@dataclass(frozen=True, slots=True)
class Refusal:
    """This robot cannot take the task at all (the field that makes it so, as in a 422)."""

    reason: str
    field: str | None = None


@dataclass(frozen=True, slots=True)
class Bid:
    eta_at: datetime | None
    marginal_s: float | None
    feasible: bool
    open_tasks: int
    min_slack_s: float | None = None
    busy_s: float = 0.0


@dataclass(frozen=True, slots=True)
class LocalEvent:
    """One lifecycle event of one task attempt, numbered (``seq``) by the robot's own log."""

    task_id: str
    attempt: int
    seq: int
    kind: str
    status: Literal["queued", "active", "completed", "missed", "cancelled", "failed"]
    at: datetime
    detail: str | None = None


@dataclass(frozen=True, slots=True)
class RobotStatus:
    mode: Literal["running", "estopped", "fault"]
    fault: str | None
    pose: tuple[float, float, float]
    velocity: tuple[float, float]
    plan: list[PlannedTask]
    driver: dict[str, Any] = field(default_factory=dict)
    resources: list[str] = field(default_factory=list)
    speed: float = 1.0
    path: list[tuple[float, float]] | None = None
    drive_mps: float | None = None
    """Nominal driving speed (the heartbeat's ``drive_mps``)."""


EventSink = Callable[[LocalEvent], None]


class RobotPort(Protocol):
    async def start(self, on_event: EventSink) -> None:
        """Start the robot (restoring the tasks it had); events go to ``on_event``."""
        ...

    async def close(self) -> None:
        """Stop with zero velocity as the last command."""
        ...

    async def quote(self, task: TaskOrder) -> Bid | Refusal: ...

    async def accept(self, task: TaskOrder, attempt: int) -> Refusal | None:
        """Take the task (idempotent for the same id and attempt); ``None`` once committed."""
        ...

    async def drop(self, task_id: str, attempt: int, why: Literal["cancel", "revoke"]) -> bool:
        """End the task's attempts up to ``attempt`` here (a person cancelled it, or it went
        to another robot); a later attempt the robot already has is left alone."""
        ...

    async def estop(self) -> None: ...

    async def release(self) -> None: ...

    def status(self) -> RobotStatus: ...
