"""What a step reports: the events (what happened to which task) and each resource's round.

An :class:`AuctionRecord` keeps the round's input (replay it with
:func:`~app.arbiter.decision.redecide`), its outcome, and :class:`BidRecord` rows for views,
each built when first read (a round of 10,000 bidders should not build 10,000 records).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Sequence
from dataclasses import dataclass
from enum import StrEnum
from typing import Any

import numpy as np

from app.arbiter.auction import Metric
from app.arbiter.bid_table import BidTable
from app.arbiter.decision import RoundInput, RoundOutcome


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
    """As offered (under the "start by" reading the bid itself used 0)."""

    def to_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)


@dataclass(frozen=True, slots=True)
class AuctionRecord:
    """One resource's round; ``winner`` and ``winner_task``: who holds it after the round."""

    resource: str
    t: float
    winner: str | None
    winner_task: str | None
    bids: LazyBids | BestBids
    bid_count: int
    """How many bid (``bids`` may hold only the best: a copy for another process)."""
    input: RoundInput | None = None
    """What the decision read (``None``: nobody bid)."""
    outcome: RoundOutcome | None = None

    @property
    def holder(self) -> tuple[str, str] | None:
        if self.winner is None or self.winner_task is None:
            return None
        return self.winner_task, self.winner


class BestBids(tuple[BidRecord, ...]):
    """A round's best bids, best first (what another process gets of a huge round; empty
    when nobody bid)."""

    def top(self, n: int) -> list[BidRecord]:
        return list(self[:n])


class LazyBids(Sequence[BidRecord]):
    """The round's bid records, each built when first read (row order = task order)."""

    __slots__ = ("_cache", "_outcome", "_table")

    def __init__(self, table: BidTable, outcome: RoundOutcome) -> None:
        self._table = table
        self._outcome = outcome
        self._cache: dict[int, BidRecord] = {}

    def __len__(self) -> int:
        return len(self._table)

    def __getitem__(self, i: int) -> BidRecord:  # type: ignore[override]
        if not 0 <= i < len(self):
            raise IndexError(i)
        if i not in self._cache:
            self._cache[i] = self._build(i)
        return self._cache[i]

    def top(self, n: int) -> list[BidRecord]:
        """The ``n`` records with the highest levels, best first (cheap for huge rounds)."""
        return [self[int(r)] for r in np.argsort(-self._outcome.levels, kind="stable")[:n]]

    def _build(self, row: int) -> BidRecord:
        table, out = self._table, self._outcome
        owner = table.owners[row]
        assert owner is not None
        a = table.arrays
        metrics = tuple(
            Metric(a.kind(c), float(v[row]), a.better(c, row))
            for c, v in a.values.items()
            if v[row] == v[row]
        )
        dl = float(a.deadline[row])
        return BidRecord(
            behavior=a.behaviors[row],
            task=owner.task.id,
            kind=owner.behavior.kind,
            metrics=metrics,
            contributions=out.contributions(row),
            level=float(out.levels[row]),
            deadline=None if dl != dl else dl,
            time_left=float(table.offered[row]),
        )


@dataclass(slots=True)
class StepResult:
    """What one control cycle decided, per resource: the command (``None``: nothing holds
    it) and the round's record; and the events."""

    commands: dict[str, Any]
    events: list[Event]
    auctions: dict[str, AuctionRecord]

    @property
    def holders(self) -> dict[str, tuple[str, str] | None]:
        return {r: a.holder for r, a in self.auctions.items()}
