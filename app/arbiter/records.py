"""Bid records built on demand from a decided round.

A step reports every bid of every auction (:class:`~app.arbiter.events.AuctionRecord`),
but a round of 10,000 bidders should not build 10,000 records nobody looks at.
:class:`LazyBids` is the record's ``bids`` sequence: it builds a
:class:`~app.arbiter.events.BidRecord` when an item is read (and keeps it), and
:meth:`LazyBids.top` picks the best ones straight from the level column.
"""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from typing import overload

import numpy as np

from app.arbiter.events import BidRecord
from app.arbiter.rounds import Outcome


class LazyBids(Sequence[BidRecord]):
    """The round's bid records, built on access (row order = task order)."""

    __slots__ = ("_cache", "_outcome")

    def __init__(self, outcome: Outcome | None) -> None:
        self._outcome = outcome
        self._cache: dict[int, BidRecord] = {}

    def __len__(self) -> int:
        return 0 if self._outcome is None else len(self._outcome.merged)

    @overload
    def __getitem__(self, i: int) -> BidRecord: ...
    @overload
    def __getitem__(self, i: slice) -> Sequence[BidRecord]: ...
    def __getitem__(self, i: int | slice) -> BidRecord | Sequence[BidRecord]:
        if isinstance(i, slice):
            return [self[j] for j in range(*i.indices(len(self)))]
        n = len(self)
        if not -n <= i < n:
            raise IndexError(i)
        i %= n
        rec = self._cache.get(i)
        if rec is None:
            rec = self._cache[i] = self._build(i)
        return rec

    def __iter__(self) -> Iterator[BidRecord]:
        for i in range(len(self)):
            yield self[i]

    def __eq__(self, other: object) -> bool:
        if isinstance(other, Sequence) and not isinstance(other, str):
            return len(self) == len(other) and list(self) == list(other)
        return NotImplemented

    __hash__ = None  # type: ignore[assignment]

    def __repr__(self) -> str:
        return f"<LazyBids {len(self)} bids>"

    def top(self, n: int) -> list[BidRecord]:
        """The ``n`` records with the highest levels, best first."""
        out = self._outcome
        if out is None:
            return []
        if out.columns is not None:
            levels = out.columns.levels
        else:
            levels = np.array([out.level(r) for r in range(len(self))])
        order = np.argsort(-levels, kind="stable")[:n]
        return [self[int(r)] for r in order]

    def _build(self, row: int) -> BidRecord:
        out = self._outcome
        assert out is not None
        m = out.merged
        owner = m.owner(row)
        return BidRecord(
            behavior=m.ids[row],
            task=owner.task.id,
            kind=owner.behavior.kind,
            metrics=m.metrics(row),
            contributions=out.contributions(row),
            level=out.level(row),
            deadline=m.deadline_at(row),
            time_left=m.offered_at(row),
        )
