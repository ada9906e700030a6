"""The bid table: one round's bids on one resource as columns, rows in task order.

Every round is decided from a :class:`BidTable`, however its bids were made. Bids come in
*blocks*: :func:`offers_block` turns the offers behaviors made one by one into columns,
:mod:`app.arbiter.bidder_groups` makes one block per group of behaviors that bid in
columns, and :func:`table_of_bids` takes plain :class:`~app.arbiter.auction.Bid` objects
(the specification's input, a recorded round). :func:`merge` concatenates the blocks in
task order, the "input order" of the tie rule.

Validation happens here, once, on the columns (:func:`~app.arbiter.column_auction.row_problems`):
a malformed row is taken out of the round and reported to ``fail`` with a message naming
its behavior (the arbiter fails that task; :func:`table_of_bids` raises ``ValueError``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from app.arbiter.auction import TIME_KEY, TIME_METRIC_KEY, Bid, Metric
from app.arbiter.column_auction import BidArrays, BoolArray, FloatArray, row_problems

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
class Entry:
    """A behavior that offered this cycle, one by one."""

    owner: Owner
    offer: Offer
    deadline: float | None
    start: float | None
    by_start: bool
    key: int


@dataclass(slots=True)
class Block:
    """Rows of bids from one source. ``local[r]`` indexes ``owners`` for row ``r``."""

    owners: Sequence[Owner | None]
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
    kind_of: dict[str, str]


def column_name(kind: str, taken: dict[str, Any]) -> str:
    """The column (= contribution key) of a metric, as the scalar ``auction`` names it."""
    key = kind if kind != TIME_KEY else TIME_METRIC_KEY
    n = 2
    while key in taken:
        key = f"{kind}#{n}"
        n += 1
    return key


def _block(
    ids: Sequence[str],
    metrics: Sequence[Any],
    deadline: Sequence[float | None],
    time_left: Sequence[Any],
    offered: Sequence[Any],
    start: Sequence[float | None],
    keys: Sequence[int],
    owners: Sequence[Owner | None],
    fail: Callable[[int, str], None],
) -> Block | None:
    """Columns of rows given one by one; a malformed row goes to ``fail(row, message)``."""
    n = len(ids)
    values: dict[str, list[float]] = {}
    present: dict[str, list[bool]] = {}
    highs: dict[str, list[bool]] = {}
    kind_of: dict[str, str] = {}
    broken: dict[int, str] = {}
    tl = np.full(n, np.nan)
    off = np.full(n, np.nan)
    dl = np.full(n, np.nan)
    st = np.full(n, np.nan)
    for i in range(n):
        name = ids[i]
        try:
            named: dict[str, None] = {}
            for m in metrics[i]:
                kind, value, better = m.kind, m.value, m.better
                if better != "lower" and better != "higher":
                    raise _Broken(
                        f"metric {kind!r} has better={better!r}, expected 'lower' or 'higher'"
                    )
                try:
                    v = float(value)
                except (TypeError, ValueError):
                    raise _Broken(f"metric {kind!r} is {value!r}, not a number") from None
                col = column_name(kind, named)
                named[col] = None
                while col in values and kind_of.get(col, col) != kind:
                    col += "@"  # a kind literally named like another's repeat ("d#2")
                if col not in values:
                    values[col] = [np.nan] * n
                    present[col] = [False] * n
                    highs[col] = [False] * n
                    if col != kind:
                        kind_of[col] = kind
                values[col][i] = v
                present[col][i] = True
                highs[col][i] = better == "higher"
            for raw, out in ((time_left[i], tl), (offered[i], off)):
                try:
                    out[i] = float(raw)
                except (TypeError, ValueError):
                    raise _Broken(f"time_left is {raw!r}, not a number") from None
            for what, raw, out in (("deadline", deadline[i], dl), ("start", start[i], st)):
                if raw is None:
                    continue
                try:
                    out[i] = float(raw)
                except (TypeError, ValueError):
                    raise _Broken(f"{what} is {raw!r}, not a number") from None
                if out[i] != out[i]:
                    raise _Broken(f"{what} is {raw!r}, not a finite number")
        except _Broken as exc:
            broken[i] = f"bid of behavior {name!r}: {exc}"
        except Exception as exc:  # not even shaped like an offer of metrics
            broken[i] = f"bid of behavior {name!r}: malformed offer ({exc!r})"
    cols = {c: np.array(v, dtype=float) for c, v in values.items()}
    has = {c: np.array(v, dtype=bool) for c, v in present.items()}
    for i, message in row_problems(
        ids, cols, has, dl, np.where(np.isnan(off), 0.0, off), st
    ).items():
        broken.setdefault(i, message)
    rows = np.arange(n, dtype=np.int64)
    if broken:
        for i in sorted(broken):
            fail(i, broken[i])
        rows = np.array([i for i in range(n) if i not in broken], dtype=np.int64)
        if len(rows) == 0:
            return None
        cols = {c: v[rows] for c, v in cols.items() if bool(has[c][rows].any())}
    return Block(
        owners=owners,
        local=rows,
        ids=[ids[i] for i in rows.tolist()] if broken else list(ids),
        values=cols,
        higher={c: np.array(highs[c], dtype=bool)[rows] for c in cols},
        deadline=dl[rows],
        time_left=tl[rows],
        offered=off[rows],
        start=st[rows],
        keys=np.asarray(keys, dtype=np.int64)[rows],
        kind_of={c: k for c, k in kind_of.items() if c in cols},
    )


class _Broken(Exception):
    """A row that cannot become columns (the message says why)."""


def offers_block(entries: Sequence[Entry], fail: Callable[[Owner, str], None]) -> Block | None:
    """A block from offers made one by one; an invalid offer fails its task (via ``fail``)."""
    if not entries:
        return None
    offers = [e.offer for e in entries]
    offered = [getattr(o, "time_left", None) for o in offers]
    return _block(
        ids=[e.owner.behavior.id for e in entries],
        metrics=[o.metrics for o in offers],
        deadline=[e.deadline for e in entries],
        time_left=[0.0 if e.by_start else t for e, t in zip(entries, offered, strict=True)],
        offered=offered,
        start=[e.start for e in entries],
        keys=[e.key for e in entries],
        owners=[e.owner for e in entries],
        fail=lambda i, message: fail(entries[i].owner, message),
    )


@dataclass(slots=True)
class BidTable:
    """All blocks of a round as one set of columns (:class:`BidArrays`), rows in task order."""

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

    def start_at(self, row: int) -> float | None:
        st = float(self.arrays.start[row])
        return None if st != st else st

    def owner(self, row: int) -> Owner | None:
        b = self.blocks[int(self.block_of[row])]
        return b.owners[int(b.local[int(self.row_in_block[row])])]

    def metrics(self, row: int) -> tuple[Metric, ...]:
        """The row's metrics, one per column it carries (column order)."""
        a = self.arrays
        out = []
        for column, col in a.values.items():
            v = float(col[row])
            if v == v:
                rows = a.higher_rows.get(column)
                high = bool(rows[row]) if rows is not None else a.higher[column]
                out.append(Metric(a.kind(column), v, "higher" if high else "lower"))
        return tuple(out)

    def bids(self) -> list[Bid]:
        """The rows as :class:`Bid` objects (the specification's input)."""
        a = self.arrays
        tl = a.time_left.tolist()
        return [
            Bid(a.behaviors[i], self.metrics(i), self.deadline_at(i), tl[i], self.start_at(i))
            for i in range(len(a))
        ]


def table_of_bids(bids: Sequence[Bid]) -> BidTable:
    """The table of plain bids; ``ValueError`` naming the behavior for a malformed one."""
    seen: set[str] = set()
    for b in bids:
        if b.behavior in seen:
            raise ValueError(
                f"bid of behavior {b.behavior!r}: duplicate behavior id in one auction"
            )
        seen.add(b.behavior)
    problems: list[str] = []
    tl = [0.0 if b.time_left is None else b.time_left for b in bids]
    block = _block(
        ids=[b.behavior for b in bids],
        metrics=[b.metrics for b in bids],
        deadline=[b.deadline for b in bids],
        time_left=tl,
        offered=tl,
        start=[b.start for b in bids],
        keys=list(range(len(bids))),
        owners=[None] * len(bids),
        fail=lambda i, message: problems.append(message),
    )
    if problems:
        raise ValueError(problems[0])
    return merge([] if block is None else [block])


def merge(blocks: Sequence[Block]) -> BidTable:
    """Concatenate ``blocks`` into one table sorted by task order."""
    perm: IntArray | None = None
    if len(blocks) == 1:
        b = blocks[0]
        n = len(b.ids)
        if n > 1 and bool(np.any(np.diff(b.keys) < 0)):
            perm = np.argsort(b.keys, kind="stable")
        block_of = np.zeros(n, dtype=np.int64)
        row_in_block = np.arange(n, dtype=np.int64)
    elif blocks:
        keys = np.concatenate([b.keys for b in blocks])
        perm = np.argsort(keys, kind="stable")
        block_of = np.concatenate(
            [np.full(len(b.ids), i, dtype=np.int64) for i, b in enumerate(blocks)]
        )
        row_in_block = np.concatenate([np.arange(len(b.ids), dtype=np.int64) for b in blocks])
    else:
        block_of = row_in_block = np.zeros(0, dtype=np.int64)

    def cat(cols: Sequence[npt.NDArray[Any]]) -> npt.NDArray[Any]:
        if not cols:
            return np.zeros(0)
        out = cols[0] if len(cols) == 1 else np.concatenate(cols)
        return out if perm is None else out[perm]

    columns: dict[str, None] = {}
    kind_of: dict[str, str] = {}
    for b in blocks:
        columns.update(dict.fromkeys(b.values))
        kind_of.update(b.kind_of)
    values: dict[str, FloatArray] = {}
    higher: dict[str, bool] = {}
    higher_rows: dict[str, BoolArray] = {}
    for c in columns:
        values[c] = cat(
            [b.values[c] if c in b.values else np.full(len(b.ids), np.nan) for b in blocks]
        )
        flags = cat(
            [
                np.broadcast_to(np.asarray(b.higher.get(c, False), dtype=bool), len(b.ids))
                for b in blocks
            ]
        )
        present = ~np.isnan(values[c])
        first = bool(flags[present][0]) if present.any() else False
        higher[c] = first
        if bool(np.any(flags[present] != first)):
            higher_rows[c] = flags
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
        kind_of=kind_of,
    )
    if perm is not None:
        block_of, row_in_block = block_of[perm], row_in_block[perm]
    return BidTable(blocks, arrays, block_of, row_in_block, cat([b.offered for b in blocks]))
