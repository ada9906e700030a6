"""ABBRA's pure core: metrics, bids, the auction, mutexes, goals, behaviors, the arbiter.

Nothing in this package does I/O, reads the clock or touches asyncio: time comes in as
``now``. See ``auction`` for the paper's equations 5-7 and ``arbiter`` for one control cycle.
"""

from app.arbiter.arbiter import Arbiter, StepResult
from app.arbiter.auction import (
    AuctionResult,
    Bid,
    Metric,
    auction,
    temporal_contribution,
    tie_tolerance,
)
from app.arbiter.behavior import (
    BatchOffer,
    Behavior,
    FunctionBehavior,
    FusionBehavior,
    Offer,
    Retirement,
)
from app.arbiter.columns import BidArrays, auction_levels, auction_vectorised, pick_index
from app.arbiter.events import AuctionRecord, BidRecord, Event, EventKind
from app.arbiter.goal import (
    Constraint,
    DeadlineReading,
    Goal,
    GoalStatus,
    LatePolicy,
    ParallelBehavior,
    TimeConstraint,
)
from app.arbiter.mutex import ColumnAward, Mutex

__all__ = [
    "Arbiter",
    "AuctionRecord",
    "AuctionResult",
    "BatchOffer",
    "Behavior",
    "Bid",
    "BidArrays",
    "BidRecord",
    "ColumnAward",
    "Constraint",
    "DeadlineReading",
    "Event",
    "EventKind",
    "FunctionBehavior",
    "FusionBehavior",
    "Goal",
    "GoalStatus",
    "LatePolicy",
    "Metric",
    "Mutex",
    "Offer",
    "ParallelBehavior",
    "Retirement",
    "StepResult",
    "TimeConstraint",
    "auction",
    "auction_levels",
    "auction_vectorised",
    "pick_index",
    "temporal_contribution",
    "tie_tolerance",
]
