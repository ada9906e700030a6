"""Bidder groups: thousands of homogeneous tasks bid as columns, not one by one.

A task is *batchable* when it is one behavior whose class bids in columns
(:meth:`~app.arbiter.behavior.Behavior.offer_batch`; the real goto does), with no
prerequisites and no custom ``achieved``/``estimate``. Then the step's rules are array
operations: the goal is achieved when the behavior is done, the late rule
(:func:`app.arbiter.goal.late`) compares columns, the bids are column slices validated by
:func:`~app.arbiter.column_auction.row_problems`. The arbiter keeps one :class:`BidderGroup`
per (class, resource), rebuilt when its membership changes, and asks the class once a cycle.
Anything unusual (the hook raises, returns ``None`` or columns of the wrong shape) falls
back to asking each behavior: the per-behavior API stays the reference.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from app.arbiter.behavior import BatchOffer, Behavior
from app.arbiter.bid_table import Block, IntArray, Owner
from app.arbiter.column_auction import BoolArray, FloatArray, row_problems
from app.arbiter.goal import DeadlineReading, Goal, GoalStatus, late


def batchable(task: Goal) -> bool:
    if len(task.behaviors) != 1 or task._achieved is not None or task._estimate is not None:
        return False
    b = task.behaviors[0]
    return isinstance(b, Behavior) and not b.prerequisites and type(b).batched()


@dataclass(slots=True)
class Collected:
    """What a group produced this cycle; ``fallback``: ask the behaviors one by one."""

    block: Block | None
    completed: list[Owner]
    missed: list[tuple[Owner, float]]
    activated: list[Owner]
    invalid: list[tuple[Owner, str]] = field(default_factory=list)
    fallback: bool = False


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
        self._dirty = True
        self.owners: list[Owner] = []
        self.behaviors = Members([])
        self.index: dict[str, int] = {}
        self.estimate: list[float] | None = None
        """Each member's estimate from the latest collect (row order)."""
        self.task_ids: list[str] = []
        self._finite = True

    def add(self, task: Goal, key: int) -> None:
        self.members[task.id] = (task, key)
        self._dirty = True

    def discard(self, task_id: str) -> None:
        if self.members.pop(task_id, None) is not None:
            self._dirty = True

    def __len__(self) -> int:
        return len(self.members)

    def won(self, task_id: str) -> None:
        i = self.index.get(task_id)
        if i is not None and not self._dirty:
            self.ever_won[i] = True

    def estimate_of(self, task_id: str) -> float | None:
        i = self.index.get(task_id)
        return None if i is None or self.estimate is None else self.estimate[i]

    def estimates(self) -> dict[str, float] | None:
        """Task id -> finite estimate of the latest collect; ``None`` when the membership
        changed since (then each task's ``last_estimate`` tells)."""
        if self.estimate is None or self._dirty:
            return None
        pairs = zip(self.task_ids, self.estimate, strict=True)
        return dict(pairs) if self._finite else {t: e for t, e in pairs if math.isfinite(e)}

    def _rebuild(self) -> None:
        old = self.estimate
        for i, o in enumerate(self.owners):  # estimates so far become plain values
            if old is not None:
                o.task._last_estimate = old[i]
            o.task.estimate_source = None
        tasks = [(t, k) for t, k in self.members.values() if not t.status.finished]
        self.members = {t.id: (t, k) for t, k in tasks}
        goals = [t for t, _ in tasks]
        behaviors: list[Behavior] = [t.behaviors[0] for t in goals]  # type: ignore[misc]
        self.owners = [Owner(t, t, b) for t, b in zip(goals, behaviors, strict=True)]
        self.behaviors = Members(behaviors)
        self.task_ids = [t.id for t in goals]
        self.index = {t: i for i, t in enumerate(self.task_ids)}
        self.id_list = [b.id for b in behaviors]
        self.ids = np.array(self.id_list, dtype=object)
        self.estimate = None
        source = self.estimate_of
        times = [t.time for t in goals]
        for t in goals:
            t.estimate_source = source
        self.keys: IntArray = np.array([k for _, k in tasks], dtype=np.int64)
        self.deadline: FloatArray = np.array([c.deadline if c else math.nan for c in times])
        self.start: FloatArray = np.array([t.start for t in goals], dtype=float)
        self.droppable: BoolArray = np.array([c is not None and c.droppable for c in times])
        start_by = DeadlineReading.START
        self.by_start: BoolArray = np.array(
            [c is not None and c.reading is start_by for c in times]
        )
        self.ever_won: BoolArray = np.array([t.ever_won for t in goals], dtype=bool)
        self.active: BoolArray = np.array([t.status is GoalStatus.ACTIVE for t in goals])
        self._dirty = False

    def collect(self, snapshot: Any, now: float) -> Collected:
        """Done checks, offers, the late rule and the block of bids, all as columns."""
        if self._dirty:
            self._rebuild()
        out = Collected(None, [], [], [])
        n = len(self.behaviors)
        if n == 0:
            return out
        try:
            done = np.asarray(self.cls.done_batch(self.behaviors, snapshot, now), dtype=bool)
            if done.shape != (n,):
                raise ValueError(f"done_batch returned shape {done.shape}, not ({n},)")
            if done.any():
                out.completed = [self.owners[i] for i in np.flatnonzero(done).tolist()]
                self._dirty = True
                return out  # the arbiter finishes them and asks again (membership changed)
            offer = self.cls.offer_batch(self.behaviors, snapshot, now)
            if offer is None:
                raise ValueError("offer_batch declined")
            values, higher, time_left, bidding, estimate = _columns(offer, n)
        except Exception:
            out.fallback = True
            return out

        self.estimate = estimate.tolist()
        self._finite = bool(np.isfinite(estimate).all())
        dropped = late(now, estimate, self.deadline, self.droppable, self.by_start, self.ever_won)
        if dropped.any():
            out.missed = [(self.owners[i], float(estimate[i])) for i in np.flatnonzero(dropped)]
            bidding = bidding & ~dropped
            self._dirty = True
        present = {k: ~np.isnan(v) for k, v in values.items()}
        found = row_problems(self.id_list, values, present, self.deadline, time_left, self.start)
        bad = [i for i in sorted(found) if bidding[i]]
        if bad:
            out.invalid = [(self.owners[i], found[i]) for i in bad]
            bidding = bidding.copy()
            bidding[bad] = False
            self._dirty = True
        new = bidding & ~self.active
        if new.any():
            out.activated = [self.owners[i] for i in np.flatnonzero(new).tolist()]
            self.active |= new
        rows = np.flatnonzero(bidding)
        if len(rows) == 0:
            return out
        every = len(rows) == n
        tl = np.where(self.by_start, 0.0, time_left)

        def cut(col: Any) -> Any:
            return col if every else col[rows]

        out.block = Block(
            owners=self.owners,
            local=rows.astype(np.int64),
            ids=self.id_list if every else self.ids[rows].tolist(),
            values={k: cut(v) for k, v in values.items()},
            higher=dict(higher),
            deadline=cut(self.deadline),
            time_left=cut(tl),
            offered=cut(time_left),
            start=cut(self.start),
            keys=cut(self.keys),
            kind_of={c: "time" for c in values if c == "time:metric"},
        )
        return out


def _columns(
    offer: BatchOffer, n: int
) -> tuple[dict[str, FloatArray], dict[str, bool | BoolArray], FloatArray, BoolArray, FloatArray]:
    """The offer's columns checked for shape: values, higher, time_left, bidding, estimate."""
    values: dict[str, FloatArray] = {}
    higher: dict[str, bool | BoolArray] = {}
    for kind, col in offer.metrics.items():
        arr = np.asarray(col, dtype=float)
        if arr.shape != (n,):
            raise ValueError(f"offer_batch: metric {kind!r} has shape {arr.shape}, not ({n},)")
        better = offer.better.get(kind, "lower")
        if better not in ("lower", "higher"):
            raise ValueError(f"offer_batch: metric {kind!r} has better={better!r}")
        column = "time:metric" if kind == "time" else kind
        values[column], higher[column] = arr, better == "higher"
    time_left = np.broadcast_to(np.asarray(offer.time_left, dtype=float), (n,))
    bidding = np.ones(n, dtype=bool) if offer.bidding is None else np.asarray(offer.bidding, bool)
    if bidding.shape != (n,):
        raise ValueError(f"offer_batch: bidding has shape {bidding.shape}, not ({n},)")
    if offer.estimate is None:
        return values, higher, time_left, bidding, np.where(bidding, time_left, 0.0)
    estimate = np.broadcast_to(np.asarray(offer.estimate, dtype=float), (n,))
    return values, higher, time_left, bidding, estimate
