"""The mutex: an auction house for one resource.

Each cycle the mutex collects the bids of the behaviors that need its resource, runs the
auction (eqs. 5-7) and awards the round. It remembers the last winner, the incumbent that
ties go to, so a resource does not flip between equal bidders.
"""

from __future__ import annotations

from collections.abc import Sequence

from app.arbiter.auction import AuctionResult, Bid, BidArrays, auction, auction_levels
from app.arbiter.auction import TIME_KEY, pick_winner, validate_bids

#: From this many bidders on, the mutex uses the vectorised auction.
VECTORISE_FROM = 64


class Mutex:
    """Auction house for ``resource``; holds the incumbent between rounds."""

    def __init__(self, resource: str) -> None:
        self.resource = resource
        self.holder: str | None = None

    def award(self, bids: Sequence[Bid], now: float) -> AuctionResult:
        """Run the round over ``bids`` and make the winner the new holder."""
        if len(bids) < VECTORISE_FROM or _has_repeated_kinds(bids):
            result = auction(bids, now, incumbent=self.holder)
        else:
            result = _auction_columns(bids, now, self.holder)
        self.holder = result.winner
        return result

    def release(self, behavior: str) -> None:
        if self.holder == behavior:
            self.holder = None


def _has_repeated_kinds(bids: Sequence[Bid]) -> bool:
    for b in bids:
        kinds = {m.kind for m in b.metrics}
        if len(kinds) != len(b.metrics) or TIME_KEY in kinds:
            return True
    return False


def _auction_columns(bids: Sequence[Bid], now: float, incumbent: str | None) -> AuctionResult:
    validate_bids(bids)
    arrays = BidArrays.from_bids(bids)
    levels_arr, parts = auction_levels(arrays, now)
    names = arrays.behaviors
    levels = dict(zip(names, levels_arr.tolist(), strict=True))
    columns = {k: v.tolist() for k, v in parts.items()}
    contributions: dict[str, dict[str, float]] = {}
    for i, name in enumerate(names):
        contributions[name] = {k: col[i] for k, col in columns.items() if col[i] == col[i]}
    winner = pick_winner(names, levels, incumbent)
    return AuctionResult(winner=winner, levels=levels, contributions=contributions)
