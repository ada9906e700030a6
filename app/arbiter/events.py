"""Plain-value events and auction records the arbiter reports each step."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Any

from app.arbiter.auction import Metric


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


@dataclass(frozen=True, slots=True)
class BidRecord:
    """One bid as the mutex saw it, with what the auction made of it."""

    behavior: str
    task: str
    kind: str
    metrics: Sequence[Metric]
    contributions: dict[str, float]
    level: float
    deadline: float | None
    time_left: float

    def to_dict(self) -> dict[str, Any]:
        return {
            "behavior": self.behavior,
            "task": self.task,
            "kind": self.kind,
            "metrics": [
                {"kind": m.kind, "value": m.value, "better": m.better} for m in self.metrics
            ],
            "contributions": dict(self.contributions),
            "level": self.level,
            "deadline": self.deadline,
            "time_left": self.time_left,
        }


@dataclass(frozen=True, slots=True)
class AuctionRecord:
    """One resource's round: every bid and the winner."""

    resource: str
    t: float
    winner: str | None
    winner_task: str | None
    bids: Sequence[BidRecord] = field(default_factory=tuple)

    def top(self, n: int) -> list[BidRecord]:
        """The ``n`` bids with the highest levels, best first (cheap for huge rounds)."""
        fast = getattr(self.bids, "top", None)
        if fast is not None:
            return list(fast(n))
        return sorted(self.bids, key=lambda b: -b.level)[:n]

    def to_dict(self, limit: int | None = None) -> dict[str, Any]:
        """Plain JSON-ready form; ``limit`` keeps only the best ``limit`` bids."""
        bids = self.bids if limit is None or limit >= len(self.bids) else self.top(limit)
        return {
            "resource": self.resource,
            "t": self.t,
            "winner": self.winner,
            "winner_task": self.winner_task,
            "bids": [b.to_dict() for b in bids],
        }
