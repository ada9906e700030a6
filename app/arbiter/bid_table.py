"""The bid table: one round's bids on one resource as columns, rows in task order.

Every round is decided from a :class:`BidTable`, however its bids were made. Bids come in
*blocks*: :func:`offers_block` turns offers made one by one into columns,
:mod:`app.arbiter.bidder_groups` makes one block per group of behaviors that bid in columns,
and :func:`table_of_bids` takes plain :class:`~app.arbiter.auction.Bid` objects (the
specification's input, a recorded round). :func:`merge` concatenates the blocks in task
order, the tie rule's input order.

Validation happens here, once (with :func:`~app.arbiter.column_auction.row_problems`): a
malformed row leaves the round and goes to ``fail`` with a message naming its behavior (the
arbiter fails that task; :func:`table_of_bids` raises ``ValueError``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from app.arbiter.auction import Bid, column_name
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
    """Rows of bids from one source; ``owners[local[r]]`` made row ``r``, ``keys`` are the
    task order, ``time_left`` is as bid (0 under "start by"), ``offered`` as offered."""

    owners: Sequence[Owner | None]
    local: IntArray
    ids: list[str]
    values: dict[str, FloatArray]
    higher: dict[str, bool | BoolArray]
    deadline: FloatArray
    time_left: FloatArray
    offered: FloatArray
    start: FloatArray
    keys: IntArray
    kind_of: dict[str, str]


class _Broken(Exception):
    """A row that cannot become columns (the message says why)."""


def _number(raw: Any, what: str) -> float:
    try:
        return float(raw)
    except (TypeError, ValueError):
        raise _Broken(f"{what} is {raw!r}, not a number") from None


def _block(
    ids: Sequence[str],
    metrics: Sequence[Any],
    scalars: Sequence[Sequence[Any]],
    keys: Sequence[int],
    owners: Sequence[Owner | None],
    fail: Callable[[int, str], None],
) -> Block | None:
    """Columns of rows given one by one (``scalars``: time_left as bid, as offered, deadline,
    start per row); a malformed row goes to ``fail(row, message)``."""
    n = len(ids)
    values: dict[str, FloatArray] = {}
    present: dict[str, BoolArray] = {}
    highs: dict[str, BoolArray] = {}
    kind_of: dict[str, str] = {}
    broken: dict[int, str] = {}
    nums = np.full((4, n), np.nan)
    for i in range(n):
        try:
            named: dict[str, None] = {}
            for m in metrics[i]:
                kind = m.kind
                if m.better != "lower" and m.better != "higher":
                    raise _Broken(
                        f"metric {kind!r} has better={m.better!r}, expected 'lower' or 'higher'"
                    )
                v = _number(m.value, f"metric {kind!r}")
                col = column_name(kind, named)
                named[col] = None
                while col in values and kind_of.get(col, col) != kind:
                    col += "@"  # a kind literally named like another's repeat ("d#2")
                if col not in values:
                    values[col], present[col] = np.full(n, np.nan), np.zeros(n, dtype=bool)
                    highs[col] = np.zeros(n, dtype=bool)
                    if col != kind:
                        kind_of[col] = kind
                values[col][i], present[col][i] = v, True
                highs[col][i] = m.better == "higher"
            for j, what in enumerate(("time_left", "time_left", "deadline", "start")):
                raw = scalars[i][j]
                if raw is not None or j < 2:
                    nums[j, i] = x = _number(raw, what)
                    if j >= 2 and x != x:
                        raise _Broken(f"{what} is {raw!r}, not a finite number")
        except _Broken as exc:
            broken[i] = f"bid of behavior {ids[i]!r}: {exc}"
        except Exception as exc:  # not even shaped like an offer of metrics
            broken[i] = f"bid of behavior {ids[i]!r}: malformed offer ({exc!r})"
    tl, off, dl, st = nums
    for i, message in row_problems(ids, values, present, dl, off, st).items():
        broken.setdefault(i, message)
    rows = np.arange(n, dtype=np.int64)
    if broken:
        for i in sorted(broken):
            fail(i, broken[i])
        rows = np.array([i for i in range(n) if i not in broken], dtype=np.int64)
        if len(rows) == 0:
            return None
        values = {c: v[rows] for c, v in values.items() if bool(present[c][rows].any())}
    return Block(
        owners=owners,
        local=rows,
        ids=[ids[i] for i in rows.tolist()] if broken else list(ids),
        values=values,
        higher={c: highs[c][rows] for c in values},
        deadline=dl[rows],
        time_left=tl[rows],
        offered=off[rows],
        start=st[rows],
        keys=np.asarray(keys, dtype=np.int64)[rows],
        kind_of={c: k for c, k in kind_of.items() if c in values},
    )


def offers_block(entries: Sequence[Entry], fail: Callable[[Owner, str], None]) -> Block | None:
    """A block from offers made one by one; an invalid offer fails its task (via ``fail``)."""
    if not entries:
        return None
    scalars = []
    for e in entries:
        offered = getattr(e.offer, "time_left", None)
        scalars.append((0.0 if e.by_start else offered, offered, e.deadline, e.start))
    return _block(
        [e.owner.behavior.id for e in entries],
        [e.offer.metrics for e in entries],
        scalars,
        [e.key for e in entries],
        [e.owner for e in entries],
        lambda i, message: fail(entries[i].owner, message),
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

    def owner(self, row: int) -> Owner | None:
        b = self.blocks[int(self.block_of[row])]
        return b.owners[int(b.local[int(self.row_in_block[row])])]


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
    scalars = []
    for b in bids:
        tl = 0.0 if b.time_left is None else b.time_left
        scalars.append((tl, tl, b.deadline, b.start))
    block = _block(
        [b.behavior for b in bids],
        [b.metrics for b in bids],
        scalars,
        list(range(len(bids))),
        [None] * len(bids),
        lambda i, message: problems.append(message),
    )
    if problems:
        raise ValueError(problems[0])
    return merge([] if block is None else [block])


def merge(blocks: Sequence[Block]) -> BidTable:
    """Concatenate ``blocks`` into one table sorted by task order."""
    keys = np.concatenate([b.keys for b in blocks]) if blocks else np.zeros(0, dtype=np.int64)
    perm = None if bool(np.all(np.diff(keys) >= 0)) else np.argsort(keys, kind="stable")

    def cat(cols: Sequence[npt.NDArray[Any]]) -> npt.NDArray[Any]:
        out = cols[0] if len(cols) == 1 else np.concatenate(cols) if cols else np.zeros(0)
        return out if perm is None else out[perm]

    sizes = [len(b.ids) for b in blocks]
    block_of = cat([np.full(n, i, dtype=np.int64) for i, n in enumerate(sizes)])
    row_in_block = cat([np.arange(n, dtype=np.int64) for n in sizes])
    kind_of: dict[str, str] = {}
    for b in blocks:
        kind_of.update(b.kind_of)
    values: dict[str, FloatArray] = {}
    higher: dict[str, bool] = {}
    higher_rows: dict[str, BoolArray] = {}
    for c in dict.fromkeys(c for b in blocks for c in b.values):
        values[c] = cat([b.values.get(c, np.full(len(b.ids), np.nan)) for b in blocks])
        flags = cat([np.broadcast_to(b.higher.get(c, False), len(b.ids)) for b in blocks])
        present = flags[~np.isnan(values[c])]
        higher[c] = bool(present[0]) if len(present) else False
        if bool(np.any(present != higher[c])):
            higher_rows[c] = flags
    ids = blocks[0].ids if len(blocks) == 1 else [i for b in blocks for i in b.ids]
    if perm is not None:
        ids = [ids[i] for i in perm.tolist()]
    arrays = BidArrays(
        behaviors=ids,  # never mutated once built: no copy
        values=values,
        higher=higher,
        deadline=cat([b.deadline for b in blocks]),
        time_left=cat([b.time_left for b in blocks]),
        start=cat([b.start for b in blocks]),
        higher_rows=higher_rows,
        kind_of=kind_of,
    )
    return BidTable(blocks, arrays, block_of, row_in_block, cat([b.offered for b in blocks]))
