"""Plain-value events the arbiter reports each step (what happened to which task)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from enum import StrEnum
from typing import Any


class EventKind(StrEnum):
    """What happened to a task this cycle: a behavior bid for the first time (active), won
    or lost a resource; its goal (or the sub-goal ``goal``) completed; the drop policy
    ended it (missed); it was cancelled; a behavior raised (failed, ``detail``: the error)."""

    ACTIVE = "active"
    WON = "won"
    LOST = "lost"
    COMPLETED = "completed"
    MISSED = "missed"
    CANCELLED = "cancelled"
    FAILED = "failed"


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
        return {**dataclasses.asdict(self), "kind": self.kind.value}
