"""One resource's round inside a step: gather the bids, award them, record them lazily.

The arbiter hands a round *blocks* of rows: one block for behaviors that offered one by
one (:func:`scalar_block`), one per batch group (:mod:`app.arbiter.batch`). :func:`decide`
merges them into columns in task order (the "input order" of the tie rule), runs the
mutex (scalar ``auction`` for small rounds, the column form for big ones, same numbers)
and returns an :class:`Outcome`; small rounds of per-behavior offers skip numpy entirely
(:class:`ScalarRows`, :func:`decide_small`). :mod:`app.arbiter.records` turns an outcome's
rows into bid records only when someone reads them.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np
import numpy.typing as npt

from app.arbiter.auction import AuctionResult, Bid, Metric, validate_bid
from app.arbiter.columns import BidArrays, BoolArray, FloatArray
from app.arbiter.mutex import VECTORISE_FROM, ColumnAward, Mutex

if TYPE_CHECKING:
    from app.arbiter.behavior import Behavior, Offer
    from app.arbiter.goal import Goal

IntArray = npt.NDArray[np.int64]


@dataclass(frozen=True, slots=True)
class Owner:
    """Who made a row's bid: the task, the (sub-)goal the behavior serves, the behavior."""

    task: Goal
    leaf: Goal
    behavior: Behavior


@dataclass(slots=True)
class Block:
    """Rows of bids from one source. ``local[r]`` indexes ``owners`` for row ``r``."""

    owners: Sequence[Owner]
    local: IntArray
    ids: list[str]
    values: dict[str, FloatArray]
    higher: dict[str, bool | BoolArray]
    deadline: FloatArray
    time_left: FloatArray
    """As bid (0 under the "start by" reading)."""
    offered: FloatArray
    """As offered (what the records show)."""
    start: FloatArray
    keys: IntArray
    """Task order; rows are sorted by it across blocks."""
    metrics: Sequence[Sequence[Metric]] | None = None
    """Original metrics per row (scalar blocks); ``None``: rebuilt from the columns."""
    repeated: bool = False
    """A row repeats a metric kind: only the scalar auction can take the round."""


@dataclass(slots=True)
class Entry:
    """A behavior that offered this cycle (scalar path)."""

    owner: Owner
    offer: Offer
    deadline: float | None
    start: float | None
    by_start: bool
    key: int


def valid_entries(entries: Sequence[Entry], fail: Callable[[Owner, str], None]) -> list[Entry]:
    """The entries whose offers make valid bids; each invalid one fails its task."""
    rows: list[Entry] = []
    isfinite = math.isfinite
    for e in entries:
        offer = e.offer
        try:  # the quick check; the full one (for its message) only when this fails
            ok = (bool(offer.metrics) or e.deadline is not None) and isfinite(offer.time_left)
            for m in offer.metrics:
                ok = ok and isfinite(m.value) and (m.better == "lower" or m.better == "higher")
            ok = ok and (e.start is None or isfinite(e.start))
        except Exception:
            ok = False
        if not ok:
            name = e.owner.behavior.id
            try:
                validate_bid(Bid(name, offer.metrics, e.deadline, offer.time_left, e.start))
            except ValueError as exc:
                fail(e.owner, str(exc))
                continue
            except Exception as exc:  # not even shaped like an offer of metrics
                fail(e.owner, f"bid of behavior {name!r}: malformed offer ({exc!r})")
                continue
        rows.append(e)
    return rows


class ScalarRows:
    """A small round of per-behavior offers, kept as Python objects (no numpy)."""

    def __init__(self, rows: Sequence[Entry]) -> None:
        self.rows = rows
        self.ids = [e.owner.behavior.id for e in rows]

    def __len__(self) -> int:
        return len(self.rows)

    def owner(self, row: int) -> Owner:
        return self.rows[row].owner

    def metrics(self, row: int) -> tuple[Metric, ...]:
        return tuple(self.rows[row].offer.metrics)

    def deadline_at(self, row: int) -> float | None:
        return self.rows[row].deadline

    def offered_at(self, row: int) -> float:
        return float(self.rows[row].offer.time_left)

    def bids(self) -> list[Bid]:
        return [
            Bid(
                e.owner.behavior.id,
                e.offer.metrics,
                e.deadline,
                0.0 if e.by_start else e.offer.time_left,
                e.start,
            )
            for e in self.rows
        ]


def scalar_block(entries: Sequence[Entry], fail: Callable[[Owner, str], None]) -> Block | None:
    """A block from per-behavior offers; an invalid offer fails its task (via ``fail``)."""
    rows = valid_entries(entries, fail)
    if not rows:
        return None
    n = len(rows)
    values: dict[str, list[float]] = {}
    highs: dict[str, list[bool]] = {}
    repeated = False
    for i, e in enumerate(rows):
        for m in e.offer.metrics:
            col = values.get(m.kind)
            if col is None:
                col = values[m.kind] = [np.nan] * n
                highs[m.kind] = [False] * n
            elif col[i] == col[i]:
                repeated = True
            col[i] = float(m.value)
            highs[m.kind][i] = m.better == "higher"
    offered = np.array([float(e.offer.time_left) for e in rows])
    by_start = np.array([e.by_start for e in rows], dtype=bool)
    return Block(
        owners=[e.owner for e in rows],
        local=np.arange(n, dtype=np.int64),
        ids=[e.owner.behavior.id for e in rows],
        values={k: np.array(v) for k, v in values.items()},
        higher={k: np.array(v, dtype=bool) for k, v in highs.items()},
        deadline=np.array([e.deadline for e in rows], dtype=float),
        time_left=np.where(by_start, 0.0, offered),
        offered=offered,
        start=np.array([e.start for e in rows], dtype=float),
        keys=np.array([e.key for e in rows], dtype=np.int64),
        metrics=[tuple(e.offer.metrics) for e in rows],
        repeated=repeated,
    )


@dataclass(slots=True)
class Merged:
    """All blocks of a round as one set of columns, rows in task order."""

    blocks: Sequence[Block]
    arrays: BidArrays
    block_of: IntArray
    row_in_block: IntArray
    offered: FloatArray

    @property
    def ids(self) -> Sequence[str]:
        return self.arrays.behaviors

    def __len__(self) -> int:
        return len(self.arrays)

    def deadline_at(self, row: int) -> float | None:
        dl = float(self.arrays.deadline[row])
        return None if dl != dl else dl

    def offered_at(self, row: int) -> float:
        return float(self.offered[row])

    def owner(self, row: int) -> Owner:
        b = self.blocks[int(self.block_of[row])]
        return b.owners[int(b.local[int(self.row_in_block[row])])]

    def metrics(self, row: int) -> tuple[Metric, ...]:
        b = self.blocks[int(self.block_of[row])]
        r = int(self.row_in_block[row])
        if b.metrics is not None:
            return tuple(b.metrics[r])
        out = []
        for kind, col in b.values.items():
            v = float(col[r])
            if v == v:
                h = b.higher[kind]
                high = bool(h if isinstance(h, bool) else h[r])
                out.append(Metric(kind, v, "higher" if high else "lower"))
        return tuple(out)

    def bids(self) -> list[Bid]:
        a = self.arrays
        dl, tl, st = a.deadline.tolist(), a.time_left.tolist(), a.start.tolist()
        return [
            Bid(
                a.behaviors[i],
                self.metrics(i),
                None if dl[i] != dl[i] else dl[i],
                tl[i],
                None if st[i] != st[i] else st[i],
            )
            for i in range(len(a))
        ]


def merge(blocks: Sequence[Block]) -> Merged:
    """Concatenate ``blocks`` into columns sorted by task order."""
    if len(blocks) == 1:
        b = blocks[0]
        n = len(b.ids)
        perm: IntArray | None = None
        if n > 1 and bool(np.any(np.diff(b.keys) < 0)):
            perm = np.argsort(b.keys, kind="stable")
        block_of = np.zeros(n, dtype=np.int64)
        row_in_block = np.arange(n, dtype=np.int64)
    else:
        keys = np.concatenate([b.keys for b in blocks])
        perm = np.argsort(keys, kind="stable")
        block_of = np.concatenate(
            [np.full(len(b.ids), i, dtype=np.int64) for i, b in enumerate(blocks)]
        )
        row_in_block = np.concatenate([np.arange(len(b.ids), dtype=np.int64) for b in blocks])
    n = len(block_of)
    kinds: dict[str, None] = {}
    for b in blocks:
        kinds.update(dict.fromkeys(b.values))

    def cat(cols: Sequence[FloatArray]) -> FloatArray:
        out = cols[0] if len(cols) == 1 else np.concatenate(cols)
        return out if perm is None else out[perm]

    def catb(cols: Sequence[BoolArray]) -> BoolArray:
        out = cols[0] if len(cols) == 1 else np.concatenate(cols)
        return out if perm is None else out[perm]

    values: dict[str, FloatArray] = {}
    higher: dict[str, bool] = {}
    higher_rows: dict[str, BoolArray] = {}
    for k in kinds:
        values[k] = cat(
            [b.values[k] if k in b.values else np.full(len(b.ids), np.nan) for b in blocks]
        )
        flags = catb(
            [
                np.broadcast_to(np.asarray(b.higher.get(k, False), dtype=bool), len(b.ids))
                for b in blocks
            ]
        )
        present = ~np.isnan(values[k])
        first = bool(flags[present][0]) if present.any() else False
        higher[k] = first
        if bool(np.any(flags[present] != first)):
            higher_rows[k] = flags
    ids: list[str]
    if len(blocks) == 1 and perm is None:
        ids = blocks[0].ids  # never mutated once built: no copy
    else:
        ids = [i for b in blocks for i in b.ids]
        if perm is not None:
            ids = [ids[i] for i in perm.tolist()]
    arrays = BidArrays(
        behaviors=ids,
        values=values,
        higher=higher,
        deadline=cat([b.deadline for b in blocks]),
        time_left=cat([b.time_left for b in blocks]),
        start=cat([b.start for b in blocks]),
        higher_rows=higher_rows,
    )
    if perm is not None:
        block_of, row_in_block = block_of[perm], row_in_block[perm]
    offered = cat([b.offered for b in blocks])
    assert len(ids) == n
    return Merged(blocks, arrays, block_of, row_in_block, offered)


@dataclass(frozen=True, slots=True)
class Outcome:
    """A decided round: the winning row, and each row's level and contributions."""

    merged: Merged | ScalarRows
    index: int | None
    columns: ColumnAward | None = None
    result: AuctionResult | None = None

    def level(self, row: int) -> float:
        if self.columns is not None:
            return float(self.columns.levels[row])
        assert self.result is not None
        return self.result.levels[self.merged.ids[row]]

    def contributions(self, row: int) -> dict[str, float]:
        if self.columns is not None:
            return self.columns.contributions(row)
        assert self.result is not None
        return dict(self.result.contributions[self.merged.ids[row]])


def decide(mutex: Mutex, merged: Merged, now: float) -> Outcome:
    """Award the round: scalar ``auction`` for small or repeated-kind rounds, else columns."""
    arrays = merged.arrays
    small = len(arrays) < VECTORISE_FROM
    if small or any(b.repeated for b in merged.blocks):
        result = mutex.award(merged.bids(), now) if small else _scalar(mutex, merged, now)
        index = None if result.winner is None else arrays.behaviors.index(result.winner)
        return Outcome(merged, index, result=result)
    award = mutex.award_columns(arrays, now)
    return Outcome(merged, award.index, columns=award)


def decide_small(mutex: Mutex, rows: ScalarRows, now: float) -> Outcome:
    """Award a small round of per-behavior offers with the scalar ``auction``."""
    result = mutex.award(rows.bids(), now)
    index = None if result.winner is None else rows.ids.index(result.winner)
    return Outcome(rows, index, result=result)


def _scalar(mutex: Mutex, merged: Merged, now: float) -> AuctionResult:
    from app.arbiter.auction import auction

    result = auction(merged.bids(), now, incumbent=mutex.holder)
    mutex.holder = result.winner
    return result
