"""Request and response models of the HTTP API (pydantic v2).

Requests are strict about what they accept (unknown fields, non-finite numbers, oversize
strings are 422 with the field named); responses document the shapes in OpenAPI and allow
extra fields, so the service can grow them without breaking clients.
"""

from __future__ import annotations

from datetime import datetime
from typing import Annotated, Any, Literal

from pydantic import BaseModel, ConfigDict, Field

from app.arbiter.goal import Constraint, DeadlineReading, LatePolicy
from app.runtime.commands import TaskRequest
from app.tasks import TaskKind

MAX_COORD_M = 1e6
"""Coordinates beyond a thousand kilometres are typos (and near 1e308 they overflow)."""

Coordinate = Annotated[
    float, Field(strict=True, allow_inf_nan=False, ge=-MAX_COORD_M, le=MAX_COORD_M)
]
"""A number of metres: a JSON number, not ``true`` or ``"3"`` (strict), and finite."""
Name = Annotated[str, Field(min_length=1, max_length=100, pattern=r"^[^\x00-\x1f\x7f-\x9f]+$")]
"""Printable text: no control characters (NUL, terminal escapes) and valid Unicode."""


class Point(BaseModel):
    model_config = ConfigDict(extra="forbid")

    x: Coordinate = Field(description="metres from the left edge of the map")
    y: Coordinate = Field(description="metres from the bottom edge of the map")


class TaskCreate(BaseModel):
    """A task request. ``goto``/``drop`` take a ``target``; ``visit``/``find``/``pick`` an
    ``object``. The deadline is ``deadline_s`` (seconds from now) or ``deadline_at`` (ISO 8601
    on the robot's clock, see ``GET /api/v1/time``). This model checks the shape; what the
    fields mean together is checked once, by the runtime (``app.runtime.validate``)."""

    model_config = ConfigDict(
        extra="forbid",
        json_schema_extra={
            "examples": [
                {
                    "kind": "goto",
                    "target": {"x": 3, "y": 4},
                    "deadline_s": 120,
                    "constraint": "critical",
                    "label": "kitchen",
                },
                {"kind": "find", "object": "green-cup"},
            ]
        },
    )

    kind: TaskKind
    target: Point | None = None
    object: Name | None = None
    deadline_s: Annotated[float, Field(strict=True, allow_inf_nan=False, gt=0, le=1e7)] | None = (
        None
    )
    deadline_at: datetime | None = None
    constraint: Constraint | None = None
    late_policy: LatePolicy | None = None
    reading: DeadlineReading | None = Field(
        default=None,
        description="finish (default): done by the deadline; start: started by it (paper phase 2)",
    )
    label: Name | None = None
    requester: Name | None = None
    bidding: Literal["paper", "plus"] | None = Field(
        default=None,
        description="paper (eqs. 5-7) or plus (ABBRA-plus); default: the server's --bidding",
    )

    def request(self) -> TaskRequest:
        """The runtime's request (what the one validator, ``app.runtime.validate``, reads)."""
        target = None if self.target is None else (self.target.x, self.target.y)
        fields = self.model_dump(exclude={"target", "robot"})
        return TaskRequest(**fields, target=target)


class Out(BaseModel):
    model_config = ConfigDict(extra="allow")


class Estimate(BaseModel):
    time_left_s: float | None = Field(description="estimated seconds to finish from now")
    feasible: bool | None = Field(
        description="whether the estimate fits before the deadline; null without an estimate"
    )


class TaskOut(Out):
    id: str
    kind: TaskKind
    label: str
    status: str
    requested_at: str
    deadline_at: str | None
    constraint: str | None
    estimate: Estimate
    late: bool
    completed_at: str | None
    target: dict[str, float] | None
    object: str | None
    requester: str | None
    slack_s: float | None
    error: str | None
    requested_t: float
    deadline_t: float | None
    bidding: str = Field(default="paper", description="how the task bids: paper or plus")
    reading: str | None = Field(
        default=None, description='how its deadline reads: "finish" or "start" by it (or null)'
    )
    started_t: float | None = Field(
        default=None, description="robot time one of its behaviors first won a resource"
    )


class EventOut(Out):
    seq: int
    kind: str
    t: float
    at: str
    detail: str | None


class ErrorOut(BaseModel):
    detail: Any
    field: str | None = None


class Pose(BaseModel):
    x: float | None
    y: float | None
    heading: float | None


class Velocity(BaseModel):
    linear: float | None
    angular: float | None


class RobotOut(Out):
    t: float | None
    pose: Pose
    velocity: Velocity
    mode: str
    resources: dict[str, dict[str, Any] | None]
    driver: dict[str, Any]


class MapObject(Out):
    name: str
    color: str
    position: list[float] | None


class MapOut(Out):
    size: list[float]
    walls: list[list[float]]
    objects: list[MapObject]
    origin: list[float] = Field(description="lower-left corner [x0, y0] in the map frame")
    resolution: float = Field(description="metres per cell of the map (or planning raster)")
    grid: dict[str, Any] | None = Field(
        default=None, description="a ROS map's picture: image URL, width, height, grey levels"
    )


class TimeOut(Out):
    t: float | None = Field(description="robot seconds since this run's epoch")
    now: str = Field(description="the robot's clock as ISO 8601 UTC (deadline_at reads on it)")
    wall: str = Field(description="the real wall clock, ISO 8601 UTC")
    speed: float


ERRORS: dict[int | str, dict[str, Any]] = {
    code: {"model": ErrorOut, "description": text}
    for code, text in {
        400: "an ambiguous request (e.g. two Authorization headers)",
        401: "missing or wrong bearer token",
        403: "a cross-site request (its Origin is not allowed)",
        404: "no such resource",
        405: "a method this path does not serve",
        409: "conflict (a finished task, a reused key)",
        413: "body too large",
        415: "a body that is not declared application/json",
        422: "invalid request; the body names the field",
        429: "too many active tasks, requests or streams",
        503: "the store cannot save right now; nothing was accepted",
    }.items()
}
"""Every refusal the API can answer, declared once for all ``/api/v1`` operations."""
