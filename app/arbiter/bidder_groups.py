"""Bidder groups: thousands of homogeneous tasks bid as columns, not one by one.

A task is *batchable* when it is a single behavior whose class overrides
:meth:`~app.arbiter.behavior.Behavior.offer_batch`, with no prerequisites, no parallel
children and no custom ``achieved``/``estimate`` (the real goto does: a service robot
holds thousands of gotos). For such a task the step's rules reduce to array operations:
the goal is achieved when the behavior is done, the estimate is the behavior's own, the
late rule (:func:`app.arbiter.goal.late`) compares columns, and the bids are column
slices validated by the one bid validation
(:func:`~app.arbiter.column_auction.row_problems`). The arbiter keeps one
:class:`BidderGroup` per (class, resource), rebuilt only when its membership changes, and
asks the class once per cycle.

Anything unusual (the batch hook raises, returns ``None`` or columns of the wrong shape)
falls back to asking each behavior, so the per-behavior API stays the reference.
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
    """One behavior whose class bids in columns; no prerequisites, parallel children or
    custom achieved/estimate."""
    if len(task.behaviors) != 1 or task._achieved is not None or task._estimate is not None:
        return False
    b = task.behaviors[0]
    return isinstance(b, Behavior) and not b.prerequisites and type(b).batched()


@dataclass(slots=True)
class Collected:
    """What a group produced this cycle: a block of bids, and tasks that finished."""

    block: Block | None
    completed: list[Owner]
    missed: list[tuple[Owner, float]]
    activated: list[Owner]
    invalid: list[tuple[Owner, str]] = field(default_factory=list)
    fallback: bool = False
    """The batch hook failed or declined: ask the behaviors one by one this cycle."""


class Members(list[Behavior]):
    """A group's behaviors in order; the same object (and its ``memo``, where a batch hook
    keeps what it derived from them, e.g. target columns) until the membership changes."""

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
        """The estimate of ``task_id`` from the latest collect (the task's last_estimate)."""
        i = self.index.get(task_id)
        if i is None or self.estimate is None:
            return None
        return self.estimate[i]

    def estimates(self) -> dict[str, float] | None:
        """Task id -> finite estimate of the latest collect, for every member; ``None`` when
        the membership changed since (then each task's ``last_estimate`` tells)."""
        if self.estimate is None or self._dirty:
            return None
        if self._finite:
            return dict(zip(self.task_ids, self.estimate, strict=True))
        return {t: e for t, e in zip(self.task_ids, self.estimate, strict=True) if math.isfinite(e)}

    def _rebuild(self) -> None:
        old = self.estimate
        for i, o in enumerate(self.owners):  # estimates so far become plain values
            if old is not None:
                o.task._last_estimate = old[i]
            if o.task.id not in self.members or o.task.status.finished:
                o.task.estimate_source = None
        tasks = [(t, k) for t, k in self.members.values() if not t.status.finished]
        self.members = {t.id: (t, k) for t, k in tasks}
        self.owners = []
        behaviors: list[Behavior] = []
        for t, _ in tasks:
            b = t.behaviors[0]
            assert isinstance(b, Behavior)
            self.owners.append(Owner(t, t, b))
            behaviors.append(b)
        self.behaviors = Members(behaviors)
        self.index = {t.id: i for i, (t, _) in enumerate(tasks)}
        self.task_ids = [t.id for t, _ in tasks]
        self.id_list = [b.id for b in self.behaviors]
        self.ids = np.array(self.id_list, dtype=object)
        self.estimate = None
        for t, _ in tasks:
            t.estimate_source = self.estimate_of
        self.keys: IntArray = np.array([k for _, k in tasks], dtype=np.int64)
        nan = float("nan")
        self.deadline: FloatArray = np.array(
            [t.time.deadline if t.time else nan for t, _ in tasks], dtype=float
        )
        self.start: FloatArray = np.array([t.start for t, _ in tasks], dtype=float)
        self.droppable: BoolArray = np.array(
            [t.time is not None and t.time.droppable for t, _ in tasks], dtype=bool
        )
        self.by_start: BoolArray = np.array(
            [t.time is not None and t.time.reading is DeadlineReading.START for t, _ in tasks],
            dtype=bool,
        )
        self.ever_won: BoolArray = np.array([t.ever_won for t, _ in tasks], dtype=bool)
        self.active: BoolArray = np.array(
            [t.status is GoalStatus.ACTIVE for t, _ in tasks], dtype=bool
        )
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
        except Exception:
            out.fallback = True
            return out
        if done.any():
            out.completed = [self.owners[i] for i in np.flatnonzero(done).tolist()]
            self._dirty = True
            return out  # the arbiter finishes them and asks again (membership changed)
        try:
            offer = self.cls.offer_batch(self.behaviors, snapshot, now)
            if offer is None:
                out.fallback = True
                return out
            values, higher, time_left, bidding, estimate = _columns(offer, n)
        except Exception:
            out.fallback = True
            return out

        self.estimate = estimate.tolist()
        self._finite = bool(np.isfinite(estimate).all())
        dropped = late(
            now,
            estimate,
            self.deadline,
            droppable=self.droppable,
            by_start=self.by_start,
            ever_won=self.ever_won,
        )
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
        out.block = Block(
            owners=self.owners,
            local=rows.astype(np.int64),
            ids=self.id_list if every else self.ids[rows].tolist(),
            values={k: v if every else v[rows] for k, v in values.items()},
            higher=dict(higher),
            deadline=self.deadline if every else self.deadline[rows],
            time_left=tl if every else tl[rows],
            offered=time_left if every else time_left[rows],
            start=self.start if every else self.start[rows],
            keys=self.keys if every else self.keys[rows],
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
        values["time:metric" if kind == "time" else kind] = arr
        better = offer.better.get(kind, "lower")
        if better not in ("lower", "higher"):
            raise ValueError(f"offer_batch: metric {kind!r} has better={better!r}")
        higher["time:metric" if kind == "time" else kind] = better == "higher"
    time_left = np.broadcast_to(np.asarray(offer.time_left, dtype=float), (n,))
    if offer.bidding is None:
        bidding = np.ones(n, dtype=bool)
    else:
        bidding = np.asarray(offer.bidding, dtype=bool)
        if bidding.shape != (n,):
            raise ValueError(f"offer_batch: bidding has shape {bidding.shape}, not ({n},)")
    if offer.estimate is None:
        estimate = np.where(bidding, time_left, 0.0)
    else:
        estimate = np.broadcast_to(np.asarray(offer.estimate, dtype=float), (n,))
    return values, higher, time_left, bidding, estimate
