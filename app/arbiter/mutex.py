"""The mutex: an auction house for one resource.

Each cycle the mutex's round is decided by :func:`app.arbiter.decision.decide` with the
mutex's :attr:`Mutex.rule` (eqs. 5-7 unless ABBRA-plus is installed). The mutex remembers
the last winner, the incumbent that ties go to, so a resource does not flip between equal
bidders. :meth:`Mutex.award` runs a round over plain :class:`Bid` objects (the same path).
"""

from __future__ import annotations

from collections.abc import Sequence

from app.arbiter.auction import AuctionResult, Bid
from app.arbiter.bid_table import BidTable, table_of_bids
from app.arbiter.decision import PaperRule, RoundInput, RoundOutcome, Rule, decide


class Mutex:
    """Auction house for ``resource``; holds the incumbent between rounds."""

    def __init__(self, resource: str, rule: Rule | None = None) -> None:
        self.resource = resource
        self.holder: str | None = None
        self.rule: Rule = rule or PaperRule()
        """The bidding rule: :class:`PaperRule` (eqs. 5-7) or ``PlusRule``."""

    def decide(self, table: BidTable, now: float) -> tuple[RoundInput, RoundOutcome]:
        """Decide the round over ``table`` and make the winner the new holder."""
        round_input, outcome = decide(self.rule, table, now, self.resource, self.holder)
        self.holder = outcome.winner
        return round_input, outcome

    def award(self, bids: Sequence[Bid], now: float) -> AuctionResult:
        """Run the round over ``bids`` (``ValueError`` naming a malformed one)."""
        table = table_of_bids(bids)
        _, outcome = self.decide(table, now)
        return outcome.to_result(table.ids)

    def release(self, behavior: str) -> None:
        if self.holder == behavior:
            self.holder = None
