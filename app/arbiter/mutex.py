"""The mutex: an auction house for one resource.

Each cycle the mutex collects the bids of the behaviors that need its resource, runs the
auction (eqs. 5-7) and awards the round. It remembers the last winner, the incumbent that
ties go to, so a resource does not flip between equal bidders.

Two entry points give the same numbers: :meth:`Mutex.award` takes :class:`Bid` objects
and returns an :class:`AuctionResult` (dicts per behavior); :meth:`Mutex.award_columns`
takes a :class:`BidArrays` and returns a :class:`ColumnAward` (arrays), which is what the
arbiter uses so that a round over thousands of bidders costs a few array operations.
"""

from __future__ import annotations

import contextlib
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from app.arbiter.auction import AuctionResult, Bid, auction
from app.arbiter.columns import BidArrays, FloatArray, RepeatedKind, auction_levels, pick_index

#: From this many bidders on, :meth:`Mutex.award` uses the column form.
VECTORISE_FROM = 64

#: An alternative bidding rule: ``(columns, now) -> (levels, contribution columns)``.
LevelRule = Callable[[BidArrays, float], tuple[FloatArray, dict[str, FloatArray]]]


@dataclass(frozen=True, slots=True)
class ColumnAward:
    """A round decided in column form: the winning row and every row's numbers."""

    arrays: BidArrays
    levels: FloatArray
    parts: dict[str, FloatArray]
    """Contribution columns per kind (``"time"`` for eq. 7), NaN where a row lacks it."""
    index: int | None
    """Row of the winner, ``None`` when there were no bids."""

    @property
    def winner(self) -> str | None:
        return None if self.index is None else self.arrays.behaviors[self.index]

    def contributions(self, row: int) -> dict[str, float]:
        return {k: float(c[row]) for k, c in self.parts.items() if c[row] == c[row]}

    def to_result(self) -> AuctionResult:
        names = list(self.arrays.behaviors)
        levels = dict(zip(names, self.levels.tolist(), strict=True))
        keys = list(self.parts)
        arrs = list(self.parts.values())
        # Rows that carry the same kinds build their dicts together from column slices.
        signature = np.zeros(len(names), dtype=np.int64)
        for j, a in enumerate(arrs):
            signature |= (~np.isnan(a)).astype(np.int64) << j
        rows_dicts: list[dict[str, float]] = [{} for _ in names]
        for sig in np.unique(signature).tolist():
            rows = np.flatnonzero(signature == sig)
            ks = [k for j, k in enumerate(keys) if sig >> j & 1]
            cols = [arrs[j][rows].tolist() for j in range(len(keys)) if sig >> j & 1]
            for r, values in zip(rows.tolist(), zip(*cols, strict=True), strict=False):
                rows_dicts[r] = dict(zip(ks, values, strict=True))
        contributions = dict(zip(names, rows_dicts, strict=True))
        return AuctionResult(winner=self.winner, levels=levels, contributions=contributions)


class Mutex:
    """Auction house for ``resource``; holds the incumbent between rounds."""

    def __init__(self, resource: str, rule: LevelRule | None = None) -> None:
        self.resource = resource
        self.holder: str | None = None
        self.rule = rule
        """Bidding mode hook: ``None`` is eqs. 5-7; e.g. :class:`app.arbiter.plus.PlusRule`."""

    def award(self, bids: Sequence[Bid], now: float) -> AuctionResult:
        """Run the round over ``bids`` and make the winner the new holder."""
        arrays = None
        if len(bids) >= VECTORISE_FROM or self.rule is not None:
            with contextlib.suppress(RepeatedKind):  # a rule needs columns: no repeated kinds
                arrays = BidArrays.from_bids(bids)  # validates (on the columns)
        if arrays is None:
            result = auction(bids, now, incumbent=self.holder)
            self.holder = result.winner
            return result
        return self.award_columns(arrays, now).to_result()

    def award_columns(self, arrays: BidArrays, now: float) -> ColumnAward:
        """Run the round over validated columns and make the winner the new holder."""
        if len(arrays) == 0:
            self.holder = None
            return ColumnAward(arrays, np.zeros(0), {}, None)
        levels, parts = (self.rule or auction_levels)(arrays, now)
        index = pick_index(levels, arrays.behaviors, self.holder)
        award = ColumnAward(arrays, levels, parts, index)
        self.holder = award.winner
        return award

    def release(self, behavior: str) -> None:
        if self.holder == behavior:
            self.holder = None
