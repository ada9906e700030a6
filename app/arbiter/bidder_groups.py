"""Bidder groups: thousands of homogeneous tasks bid as columns, not one by one.

A task is *batchable* when it is one behavior whose class bids in columns (``offer_batch``;
the real goto does), with no prerequisites and no custom ``achieved``/``estimate``. Then the
done checks, the late rule (:func:`app.arbiter.goal.late`) and the bids are array operations.
The arbiter keeps one :class:`BidderGroup` per (class, resource), rebuilt when its membership
changes. When a hook raises, declines or gives columns of the wrong shape, the arbiter asks
each behavior instead: the per-behavior API stays the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from app.arbiter.auction import TIME_KEY, TIME_METRIC_KEY, column_name
from app.arbiter.behavior import Behavior
from app.arbiter.bid_table import BidTable, Owner, checked
from app.arbiter.column_auction import BidArrays
from app.arbiter.goal import DeadlineReading, Goal, GoalStatus, finite_estimates, late


def batchable(task: Goal) -> Behavior | None:
    """The task's behavior when it can join a bidder group, else ``None``."""
    if len(task.behaviors) != 1 or task._achieved is not None or task._estimate is not None:
        return None
    b = task.behaviors[0]
    if not isinstance(b, Behavior) or b.prerequisites:
        return None
    return b if type(b).offer_batch.__func__ is not Behavior.offer_batch.__func__ else None  # type: ignore[attr-defined]


@dataclass(slots=True)
class Collected:
    """What a group produced this cycle, for the arbiter to report."""

    table: BidTable | None = None
    completed: list[Owner] = field(default_factory=list)
    missed: list[tuple[Owner, float]] = field(default_factory=list)
    activated: list[Owner] = field(default_factory=list)
    invalid: list[tuple[Owner, str]] = field(default_factory=list)


class Members(list[Behavior]):
    """A group's behaviors in order; the same object (and its ``memo``, where a batch hook
    keeps what it derived from them) until the membership changes."""

    def __init__(self, behaviors: list[Behavior]) -> None:
        super().__init__(behaviors)
        self.memo: dict[object, Any] = {}


class BidderGroup:
    """The batchable tasks of one behavior class on one resource, in the order added."""

    def __init__(self, cls: type[Behavior], resource: str) -> None:
        self.cls = cls
        self.resource = resource
        self.members: dict[str, tuple[Goal, int]] = {}
        self.dirty = True  # _rebuild makes the columns (owners, index, ...) before one is read
        self.estimate: list[float] | None = None
        """Each member's estimate from the latest collect (row order)."""

    def add(self, task: Goal, key: int) -> None:
        self.members[task.id] = (task, key)
        self.dirty = True

    def discard(self, task_id: str) -> None:
        if self.members.pop(task_id, None) is not None:
            self.dirty = True

    def won(self, task_id: str) -> None:
        if not self.dirty:  # else the rebuild reads the task's ever_won
            self.ever_won[self.index[task_id]] = True

    def estimates(self) -> dict[str, float]:
        """Task id -> finite estimate of the latest collect, of the members still here (the
        tasks' own ``last_estimate`` when they were asked one by one)."""
        if self.estimate is None:
            return finite_estimates(t for t, _ in self.members.values())
        pairs = zip(self.index, self.estimate, strict=True)
        if self.finite and not self.dirty:
            return dict(pairs)
        return {t: e for t, e in pairs if math.isfinite(e) and t in self.members}

    def _rebuild(self) -> None:  # members: unfinished (the arbiter discards a task that ends)
        goals = [t for t, _ in self.members.values()]
        self.behaviors = Members([t.behaviors[0] for t in goals])  # type: ignore[misc]
        self.owners = [Owner(t, t, b) for t, b in zip(goals, self.behaviors, strict=True)]
        self.index = {t.id: i for i, t in enumerate(goals)}
        self.ids = [b.id for b in self.behaviors]
        times = [t.time for t in goals]
        self.keys = np.array([k for _, k in self.members.values()], dtype=np.int64)
        self.deadline = np.array([c.deadline if c else math.nan for c in times], dtype=float)
        self.start = np.array([t.start for t in goals], dtype=float)
        self.droppable = np.array([c is not None and c.droppable for c in times], dtype=bool)
        start_by = DeadlineReading.START
        self.by_start = np.array([c is not None and c.reading is start_by for c in times], bool)
        self.ever_won = np.array([t.ever_won for t in goals], dtype=bool)
        self.active = np.array([t.status is GoalStatus.ACTIVE for t in goals], dtype=bool)
        self.dirty = False

    def collect(self, snapshot: Any, now: float) -> Collected | None:
        """Done checks, offers, the late rule and the table of bids, all as columns
        (``None``: ask the behaviors one by one)."""
        if self.dirty:
            self._rebuild()
        self.estimate = None
        out = Collected()
        n = len(self.owners)
        if n == 0:
            return out
        try:
            done = _column(self.cls.done_batch(self.behaviors, snapshot, now), n, bool)
            if done.any():
                out.completed = [self.owners[i] for i in np.flatnonzero(done).tolist()]
                return out  # the arbiter finishes them and asks again (membership changed)
            offer = self.cls.offer_batch(self.behaviors, snapshot, now)
            if offer is None:
                return None  # declined
            values = {column_name(k, {}): _column(col, n) for k, col in offer.metrics.items()}
            time_left = np.broadcast_to(np.asarray(offer.time_left, dtype=float), (n,))
            bidding = np.ones(n, bool) if offer.bidding is None else _column(offer.bidding, n, bool)
            estimate = np.where(bidding, time_left, 0.0)
            if offer.estimate is not None:
                estimate = np.broadcast_to(np.asarray(offer.estimate, dtype=float), (n,))
        except Exception:
            return None

        self.estimate = estimate.tolist()
        self.finite = bool(np.isfinite(estimate).all())
        dropped = late(now, estimate, self.deadline, self.droppable, self.by_start, self.ever_won)
        if dropped.any():
            out.missed = [(self.owners[i], float(estimate[i])) for i in np.flatnonzero(dropped)]
            bidding &= ~dropped
        rows = np.flatnonzero(bidding)
        bid_left = np.where(self.by_start, 0.0, time_left)
        kind_of = {c: TIME_KEY for c in values if c == TIME_METRIC_KEY}
        higher = dict.fromkeys(values, False)
        arrays = BidArrays(self.ids, values, higher, self.deadline, bid_left, self.start, kind_of)
        table = BidTable(arrays, self.owners, time_left, self.keys)
        table = table if len(rows) == n else table.rows(rows)

        def fail(i: int, message: str) -> None:
            out.invalid.append((self.owners[rows[i]], message))
            bidding[rows[i]] = False

        out.table = checked(table, fail) if len(rows) else None
        new = bidding & ~self.active
        if new.any():
            out.activated = [self.owners[i] for i in np.flatnonzero(new).tolist()]
            self.active |= new
        return out


def _column(col: npt.ArrayLike, n: int, dtype: type = float) -> npt.NDArray[Any]:
    """``col`` as an array of ``n`` values (``ValueError`` otherwise: ask one by one)."""
    arr: npt.NDArray[Any] = np.array(col, dtype=dtype)
    if arr.shape != (n,):
        raise ValueError(f"a batch column has shape {arr.shape}, not ({n},)")
    return arr
