"""The seam the runtime depends on: the behavior library and its snapshot, as a Protocol.

The runtime needs only this much of ``app.behaviors.Library``, so it type-checks without
importing the real library (which imports the arbiter, the maps and the behaviors).
"""

from __future__ import annotations

from typing import Any, Protocol

from app.arbiter.goal import Goal
from app.robot.driver import Observation
from app.tasks import TaskKind, TaskSpec

Point = tuple[float, float]


class BehaviorLibrary(Protocol):
    def validate(self, spec: TaskSpec) -> None:
        """Raise ``ValueError("field: problem")`` for a request this world cannot serve."""

    def standing_goals(self) -> list[Goal]: ...

    def snapshot(self, obs: Observation, now: float) -> Any: ...

    def build_goal(self, spec: TaskSpec, *, validated: bool = False) -> Goal:
        """The goal for ``spec``; ``validated``: :meth:`validate` already passed on it."""
        ...

    def estimate(self, spec: TaskSpec, snap: Any) -> float | None:
        """Seconds to finish, ``None`` while the place of the task's object is unknown."""

    def unlocated(self) -> frozenset[str]:
        """Ids of the tasks whose object's place is unknown as of the last snapshot."""
        ...

    def unplanned(self, kind: TaskKind, target: Point | None, name: str | None) -> Point | None:
        """A goal point whose path field is still to be computed (costly), or ``None``."""

    def plan_ahead(self, point: Point) -> None: ...

    def path_for(self, task_id: str, snap: Any) -> list[Point] | None: ...

    def sightings(self) -> dict[str, Point]:
        """Where the robot believes the objects it has seen are."""
        ...
