"""The bid table: one round's bids on one resource as columns, rows in task order.

Every round is decided from a :class:`BidTable`, however its bids were made: offers made one
by one (:func:`offers_table`), a bidder group's columns, plain :class:`Bid` objects (the
specification's input, a recorded round: :func:`table_of_bids`); :func:`merge` joins them in
task order, the tie rule's input order. Validation happens once, in :func:`checked`: a
malformed row leaves the table and goes to ``fail`` with a message naming its behavior.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from app.arbiter.auction import Bid, column_name
from app.arbiter.behavior import Behavior, Offer
from app.arbiter.column_auction import BidArrays, BoolArray, FloatArray
from app.arbiter.goal import DeadlineReading, Goal

IntArray = npt.NDArray[np.int64]
Fail = Callable[[int, str], None]
#: A bid given row by row: behavior id, metrics, time_left as bid and as offered, deadline,
#: start.
Row = tuple[str, Any, Any, Any, Any, Any]


@dataclass(frozen=True, slots=True)
class Owner:
    """Who made a row's bid: the task, the (sub-)goal the behavior serves, the behavior."""

    task: Goal
    leaf: Goal
    behavior: Behavior


@dataclass(frozen=True, slots=True)
class BidTable:
    """Bids as columns and, per row, who made it, the ``time_left`` it offered (the bid
    itself used 0 under "start by") and its task-order key."""

    arrays: BidArrays
    owners: Sequence[Owner | None]
    offered: FloatArray
    keys: IntArray

    def __len__(self) -> int:
        return len(self.arrays)

    def rows(self, keep: IntArray) -> BidTable:
        """Only the rows ``keep`` (a column none of them carries goes)."""
        a, picks = self.arrays, keep.tolist()
        values = {c: v[keep] for c, v in a.values.items() if not np.isnan(v[keep]).all()}
        highs = {c: h[keep] if isinstance(h := a.higher[c], np.ndarray) else h for c in values}
        kinds = {c: k for c, k in a.kind_of.items() if c in values}
        ids = [a.behaviors[i] for i in picks]
        arrays = BidArrays(
            ids, values, highs, a.deadline[keep], a.time_left[keep], a.start[keep], kinds
        )
        owners = [self.owners[i] for i in picks]
        return BidTable(arrays, owners, self.offered[keep], self.keys[keep])


def checked(
    table: BidTable,
    fail: Fail,
    broken: Mapping[int, str] | None = None,
) -> BidTable | None:
    """``table`` without the rows the auction cannot take (a number not finite where given,
    neither a metric nor a deadline), each reported to ``fail(row, message)``; ``broken``:
    rows already found malformed (their message wins)."""
    a, found = table.arrays, dict(broken or {})
    ids = a.behaviors

    def flag(mask: BoolArray, what: str, col: FloatArray) -> None:
        for i in np.flatnonzero(mask).tolist():
            found.setdefault(
                i, f"bid of behavior {ids[i]!r}: {what} is {float(col[i])!r}, not a finite number"
            )

    carried = np.zeros(len(a), dtype=bool)
    for column, vals in a.values.items():
        flag(np.isinf(vals), f"metric {column!r}", vals)
        carried |= ~np.isnan(vals)
    flag(np.isinf(a.deadline), "deadline", a.deadline)
    flag(np.isinf(a.start), "start", a.start)
    flag(~np.isfinite(a.time_left), "time_left", a.time_left)
    for i in np.flatnonzero(~carried & np.isnan(a.deadline)).tolist():
        found.setdefault(i, f"bid of behavior {ids[i]!r}: has neither metrics nor a deadline")
    if not found:
        return table
    for i in sorted(found):
        fail(i, found[i])
    keep = np.array([i for i in range(len(table)) if i not in found], dtype=np.int64)
    return table.rows(keep) if len(keep) else None


class _Broken(Exception):
    """A row that cannot become columns (the message says why)."""


def _number(raw: Any, what: str) -> float:
    try:
        return float(raw)
    except (TypeError, ValueError):
        raise _Broken(f"{what} is {raw!r}, not a number") from None


def _table(
    rows: Sequence[Row], owners: Sequence[Owner | None], keys: Sequence[int], fail: Fail
) -> BidTable | None:
    n = len(rows)
    values: dict[str, FloatArray] = {}
    highs: dict[str, BoolArray] = {}
    kind_of: dict[str, str] = {}
    broken: dict[int, str] = {}
    nums = np.full((4, n), np.nan)
    for i, (behavior, metrics, *scalars) in enumerate(rows):
        try:
            named: dict[str, None] = {}
            for m in metrics:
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
                if v != v:  # NaN in a column is "not carried": given, it is an error
                    raise _Broken(f"metric {col!r} is nan, not a finite number")
                if col not in values:
                    values[col], highs[col] = np.full(n, np.nan), np.zeros(n, dtype=bool)
                    if col != kind:
                        kind_of[col] = kind
                values[col][i] = v
                highs[col][i] = m.better == "higher"
            for j, what in enumerate(("time_left", "time_left", "deadline", "start")):
                if scalars[j] is not None or j < 2:
                    nums[j, i] = x = _number(scalars[j], what)
                    if j >= 2 and x != x:
                        raise _Broken(f"{what} is {scalars[j]!r}, not a finite number")
        except _Broken as exc:
            broken[i] = f"bid of behavior {behavior!r}: {exc}"
        except Exception as exc:  # not even shaped like an offer of metrics
            broken[i] = f"bid of behavior {behavior!r}: malformed offer ({exc!r})"
    tl, off, dl, st = nums
    arrays = BidArrays([r[0] for r in rows], values, highs, dl, tl, st, kind_of)
    table = BidTable(arrays, owners, off, np.asarray(keys, dtype=np.int64))
    return checked(table, fail, broken)


def offers_table(
    entries: Sequence[tuple[Owner, Offer, int]], fail: Callable[[Owner, str], None]
) -> BidTable | None:
    """The table of offers made one by one (owner, offer, task-order key); an invalid offer
    fails its task (via ``fail``)."""
    if not entries:
        return None
    rows: list[Row] = []
    for owner, offer, _ in entries:
        tc, start = owner.leaf.effective_time()
        offered = getattr(offer, "time_left", None)
        bid_left = 0.0 if tc is not None and tc.reading is DeadlineReading.START else offered
        deadline = None if tc is None else tc.deadline
        metrics = getattr(offer, "metrics", None)
        rows.append((owner.behavior.id, metrics, bid_left, offered, deadline, start))
    owners = [o for o, _, _ in entries]
    return _table(rows, owners, [k for _, _, k in entries], lambda i, m: fail(owners[i], m))


def table_of_bids(bids: Sequence[Bid]) -> BidTable:
    """The table of plain bids; ``ValueError`` naming the behavior for a malformed one."""
    rows: list[Row] = []
    seen: set[str] = set()
    for b in bids:
        if b.behavior in seen:
            raise ValueError(
                f"bid of behavior {b.behavior!r}: duplicate behavior id in one auction"
            )
        seen.add(b.behavior)
        tl = 0.0 if b.time_left is None else b.time_left
        rows.append((b.behavior, b.metrics, tl, tl, b.deadline, b.start))
    problems: list[str] = []
    table = _table(rows, [None] * len(rows), range(len(rows)), lambda i, m: problems.append(m))
    if problems or table is None:
        raise ValueError(problems[0])
    return table


def merge(tables: Sequence[BidTable]) -> BidTable:
    """One table of the rows of ``tables`` in task order (stably: a task's rows keep theirs)."""
    keys = np.concatenate([t.keys for t in tables])
    order = None if bool(np.all(keys[1:] >= keys[:-1])) else np.argsort(keys, kind="stable")

    def cat(cols: Sequence[npt.NDArray[Any]]) -> npt.NDArray[Any]:
        out = cols[0] if len(cols) == 1 else np.concatenate(cols)
        return out if order is None else out[order]

    def rows(lists: Sequence[Sequence[Any]]) -> Sequence[Any]:
        out = lists[0] if len(lists) == 1 else list(itertools.chain.from_iterable(lists))
        return out if order is None else [out[i] for i in order.tolist()]

    parts = [t.arrays for t in tables]
    values: dict[str, FloatArray] = {}
    higher: dict[str, bool | BoolArray] = {}
    for c in dict.fromkeys(c for a in parts for c in a.values):
        values[c] = cat([a.values.get(c, np.full(len(a), np.nan)) for a in parts])
        higher[c] = cat([np.broadcast_to(a.higher.get(c, False), len(a)) for a in parts])
    dl, tl, st = (cat([getattr(a, f) for a in parts]) for f in ("deadline", "time_left", "start"))
    kinds = {c: k for a in parts for c, k in a.kind_of.items()}
    arrays = BidArrays(rows([a.behaviors for a in parts]), values, higher, dl, tl, st, kinds)
    offered = cat([t.offered for t in tables])
    return BidTable(arrays, rows([t.owners for t in tables]), offered, cat([keys]))
