"""The fleet protocol's messages, version 1: pydantic models, JSON on the wire.

Each message carries ``v`` (the protocol version, 1). Within a version fields are only ever
added, with defaults, and readers ignore fields they do not know, so an older agent and a newer
fleet service still understand each other; a change that is not additive is version 2 on
``abbra.v2`` subjects (see :mod:`app.fleet.subjects`). Times on the wire are absolute UTC
instants (ISO 8601), the same on every machine whatever each robot's ``--speed``.

* :class:`Heartbeat` - an agent's state and its predicted schedule, 4 times a second.
* :class:`BidRequest` / :class:`BidReply` - one task offered to every live agent; the reply is
  what the agent's own plan predicts (completion time, added travel, whether every deadline
  still holds).
* :class:`Order` - the fleet's durable instruction to one robot: ``assign`` a task (with its
  ``attempt``: a task re-auctioned to another robot gets the next attempt), ``revoke`` it (it
  went elsewhere) or ``cancel`` it (a person cancelled it).
* :class:`TaskEvent` - an agent's report on one task attempt (accepted, active, completed,
  missed, failed, cancelled, revoked), numbered per attempt so replays are idempotent.
* :class:`Stop` - e-stop or release, for one robot or all.
"""

from __future__ import annotations

from datetime import datetime
from typing import Literal, TypeVar

from pydantic import BaseModel, ConfigDict, Field

VERSION: Literal[1] = 1

#: What a task attempt can be, as an agent reports it (the single-robot statuses).
Status = Literal["queued", "active", "completed", "missed", "cancelled", "failed"]
OrderOp = Literal["assign", "revoke", "cancel"]
FINISHED: frozenset[str] = frozenset({"completed", "missed", "cancelled", "failed"})


class Message(BaseModel):
    model_config = ConfigDict(extra="ignore", frozen=True)
    v: Literal[1] = VERSION

    def encode(self) -> bytes:
        return self.model_dump_json().encode()


M = TypeVar("M", bound=Message)


def decode(cls: type[M], data: bytes) -> M:
    """Parse one message (pydantic's ``ValidationError`` when it is not a valid ``cls``)."""
    return cls.model_validate_json(data)


class Point(BaseModel):
    model_config = ConfigDict(frozen=True)
    x: float
    y: float


class Pose(BaseModel):
    model_config = ConfigDict(frozen=True)
    x: float
    y: float
    heading: float


class Velocity(BaseModel):
    model_config = ConfigDict(frozen=True)
    linear: float
    angular: float


class TaskOrder(BaseModel):
    """A task as the fleet hands it to a robot: already validated, deadline absolute."""

    model_config = ConfigDict(frozen=True)
    id: str
    kind: str
    label: str
    target: Point | None = None
    object: str | None = None
    deadline_at: datetime | None = None
    constraint: Literal["critical", "preferred"] | None = None
    late_policy: Literal["drop", "escalate"] | None = None
    bidding: Literal["paper", "plus"] | None = None
    requester: str | None = None


class PlannedTask(BaseModel):
    """One unfinished task in a robot's predicted schedule (in the order it plans them)."""

    model_config = ConfigDict(frozen=True)
    id: str
    attempt: int
    status: Status
    eta_at: datetime | None = None
    """Predicted completion; ``None`` when it cannot be predicted (an object of unknown place)."""
    feasible: bool | None = None


class Heartbeat(Message):
    robot_id: str
    boot: str
    """Random per agent process: a new value means the agent restarted."""
    seq: int
    sent_at: datetime
    speed: float = 1.0
    mode: Literal["running", "estopped", "fault"]
    fault: str | None = None
    pose: Pose
    velocity: Velocity
    driver: dict[str, object] = Field(default_factory=dict)
    resources: list[str] = Field(default_factory=list)
    plan: list[PlannedTask] = Field(default_factory=list)
    path: list[tuple[float, float]] | None = None
    """Waypoints of the drive's current task (the dashboard draws them)."""
    link_buffered: int = 0
    """Events still waiting to reach JetStream (non-zero after NATS was away)."""
    drive_mps: float | None = None
    """The robot's nominal driving speed: the fleet's re-planning predicts its travel as
    straight lines at this speed (``None``: unknown; the fleet then leaves its plan alone)."""


class BidRequest(Message):
    round: str
    task: TaskOrder
    reply_by: datetime
    exclude: list[str] = Field(default_factory=list)
    """Robots that must not bid (the one the task is being taken from)."""
    only: str | None = None
    """Only this robot answers (a task pinned to it: the quote checks it can do it)."""


class BidReply(Message):
    round: str
    robot_id: str
    ok: bool
    """False: this robot cannot do the task at all (``reason`` and ``field`` say why)."""
    reason: str | None = None
    field: str | None = None
    eta_at: datetime | None = None
    marginal_s: float | None = None
    """Travel seconds the task adds to the robot's plan."""
    feasible: bool = True
    """False: the task, or another one already planned, would miss its deadline (then
    ``eta_at`` is its completion at the end of the plan: how late it would be here)."""
    open_tasks: int = 0
    min_slack_s: float | None = None
    """The least deadline slack left on the robot's on-time tasks if it takes this one."""
    busy_s: float = 0.0
    """Robot seconds until the robot is through with what it already has."""


class Order(Message):
    op: OrderOp
    task_id: str
    attempt: int
    task: TaskOrder | None = None
    issued_at: datetime


class TaskEvent(Message):
    robot_id: str
    task_id: str
    attempt: int
    seq: int
    kind: str
    status: Status
    at: datetime
    detail: str | None = None
    eta_at: datetime | None = None

    @property
    def msg_id(self) -> str:
        return f"{self.robot_id}:{self.task_id}:{self.attempt}:{self.seq}"


class Stop(Message):
    action: Literal["estop", "release"]
    issued_at: datetime
    reason: str | None = None
