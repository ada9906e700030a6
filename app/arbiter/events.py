"""Plain-value events the arbiter reports each step (what happened to which task)."""

from __future__ import annotations

from dataclasses import dataclass
from enum import StrEnum
from typing import Any


class EventKind(StrEnum):
    """What happened to a task (or one of its sub-goals) this cycle."""

    ACTIVE = "active"
    """One of its behaviors bid for the first time."""
    WON = "won"
    """One of its behaviors was awarded a resource it did not hold."""
    LOST = "lost"
    """One of its behaviors held a resource and was pre-empted."""
    COMPLETED = "completed"
    """Its goal was achieved (``goal`` names a sub-goal when it is not the task itself)."""
    MISSED = "missed"
    """A critical deadline could no longer be met and the drop policy ended it."""
    CANCELLED = "cancelled"
    FAILED = "failed"
    """A behavior raised; ``detail`` holds the error."""


@dataclass(frozen=True, slots=True)
class Event:
    kind: EventKind
    task: str
    t: float
    goal: str | None = None
    behavior: str | None = None
    resource: str | None = None
    detail: str | None = None

    def to_dict(self) -> dict[str, Any]:
        return {
            "kind": self.kind.value,
            "task": self.task,
            "t": self.t,
            "goal": self.goal,
            "behavior": self.behavior,
            "resource": self.resource,
            "detail": self.detail,
        }
