"""The auction: paper equations 5, 6 and 7.

A mutex (an auction house for one resource) collects one :class:`Bid` per behavior that
wants the resource this cycle and awards it to the highest activation level.

* Equation 6 (non-temporal metrics): for each metric kind ``k`` the mutex takes
  ``M_k = max |value|`` over the bids that carry ``k``. A bid's contribution is
  ``1 - |v| / M_k`` when lower is better and ``|v| / M_k`` when higher is better.
  When ``M_k == 0`` the contribution is 1.0 (lower) or 0.0 (higher).
* Equation 7 (the temporal term, key ``"time"``): a bid with a deadline gets
  ``exp(-(deadline - now - time_left) / D)`` with ``D = max(deadline) - min(start)`` over
  the bids of this auction that have a deadline. ``time_left`` defaults to 0, ``start`` to
  ``now``.
* Equation 5: the activation level is the mean of a bid's contributions.

Degenerate cases are guarded so that every level is finite and never NaN: ``D <= 0`` is
replaced by :data:`MIN_HORIZON_S` (a deadline at or before every start: the term is ~0
when the bid still has slack and huge when it is late), exponents are clamped to
``[MIN_EXPONENT, MAX_EXPONENT]``, and differences that overflow a float are recomputed at
a quarter scale (exact in binary, so the ratio is the same number).

Ties (levels equal within :func:`tie_tolerance`, i.e. 1e-9 for every level up to 1,000)
go to the incumbent when it is among the tied, otherwise to the tied bid that comes first
in the input order.

This is the executable specification: the arbiter decides with the column (numpy) form in
:mod:`app.arbiter.column_auction`, and the tests check that it gives these numbers.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any, Literal

Better = Literal["lower", "higher"]

#: Levels closer than this tie; above a level of 1,000 ties are relative (docs/choices.md).
TIE_EPSILON = 1e-9
TIE_RELATIVE = 1e-12
#: Key of the temporal contribution in :attr:`AuctionResult.contributions`.
TIME_KEY = "time"
#: Key under which a *metric* named ``"time"`` is reported (the temporal term owns "time").
TIME_METRIC_KEY = "time:metric"
#: Eq. 7's exponents are clamped to this range; ``D <= 0`` is replaced by MIN_HORIZON_S.
MAX_EXPONENT = 700.0
MIN_EXPONENT = -745.0
MIN_HORIZON_S = 1e-9


@dataclass(frozen=True, slots=True)
class Metric:
    """One measurement a behavior bids with (distance to goal, blob size, ...)."""

    kind: str
    value: float
    better: Better = "lower"


@dataclass(frozen=True, slots=True)
class Bid:
    """A behavior's bid for one resource in one round (seconds on the clock of ``now``)."""

    behavior: str
    metrics: Sequence[Metric] = ()
    deadline: float | None = None
    time_left: float | None = None
    start: float | None = None


@dataclass(frozen=True, slots=True)
class AuctionResult:
    """The outcome of one auction round."""

    winner: str | None
    levels: dict[str, float] = field(default_factory=dict)
    contributions: dict[str, dict[str, float]] = field(default_factory=dict)


def temporal_exponent(
    deadline: float, now: float, time_left: float, latest: float, earliest: float
) -> float:
    """The exponent of eq. 7, ``-(deadline - now - time_left) / (latest - earliest)``, guarded."""
    slack = deadline - now - time_left
    horizon = latest - earliest
    if not (math.isfinite(slack) and math.isfinite(horizon)):
        slack = deadline * 0.25 - now * 0.25 - time_left * 0.25
        horizon = latest * 0.25 - earliest * 0.25
    if slack == 0.0:
        return 0.0
    if horizon <= 0.0:
        horizon = MIN_HORIZON_S
    return min(max(-slack / horizon, MIN_EXPONENT), MAX_EXPONENT)


def tie_tolerance(best: float) -> float:
    """How close to ``best`` a level must be to tie with it: 1e-9, relative above 1,000."""
    return max(TIE_EPSILON, TIE_RELATIVE * abs(best))


def column_name(kind: str, taken: Mapping[str, Any]) -> str:
    """The contribution key of a metric: its kind; ``"time:metric"`` for a metric called
    ``"time"``; ``"kind#2"``, ``"kind#3"`` ... for a kind the bid already carries."""
    key = kind if kind != TIME_KEY else TIME_METRIC_KEY
    n = 2
    while key in taken:
        key = f"{kind}#{n}"
        n += 1
    return key


def metric_contribution(value: float, top: float, better: str) -> float:
    """Equation 6 for one value given ``M_k = top``."""
    if better == "lower":
        return 1.0 if top == 0.0 else 1.0 - abs(value) / top
    return 0.0 if top == 0.0 else abs(value) / top


def auction(bids: Sequence[Bid], now: float, incumbent: str | None = None) -> AuctionResult:
    """Run one auction round over ``bids`` at time ``now`` (paper eqs. 5-7); a malformed
    bid raises ``ValueError`` naming its behavior."""
    from app.arbiter.bid_table import table_of_bids  # the one bid validation

    if not math.isfinite(now):
        raise ValueError(f"auction: now is {now!r}, not a finite number")
    table_of_bids(bids)
    if not bids:
        return AuctionResult(winner=None)
    maxima: dict[str, float] = {}
    for bid in bids:
        for m in bid.metrics:
            maxima[m.kind] = max(maxima.get(m.kind, 0.0), abs(float(m.value)))
    timed = [b for b in bids if b.deadline is not None]
    latest = max((float(b.deadline) for b in timed), default=0.0)  # type: ignore[arg-type]
    earliest = min((now if b.start is None else float(b.start) for b in timed), default=0.0)

    levels: dict[str, float] = {}
    contributions: dict[str, dict[str, float]] = {}
    for bid in bids:
        named: dict[str, float] = {}
        for m in bid.metrics:
            c = metric_contribution(float(m.value), maxima[m.kind], m.better)
            named[column_name(m.kind, named)] = c
        if bid.deadline is not None:
            time_left = 0.0 if bid.time_left is None else float(bid.time_left)
            expo = temporal_exponent(float(bid.deadline), now, time_left, latest, earliest)
            named[TIME_KEY] = math.exp(expo)
        levels[bid.behavior] = math.fsum(named.values()) / len(named)
        contributions[bid.behavior] = named

    best = max(levels.values())  # the tie rule: to the incumbent, else the first bid
    tied = [b for b, level in levels.items() if level >= best - tie_tolerance(best)]
    winner = incumbent if incumbent in tied else tied[0]
    return AuctionResult(winner=winner, levels=levels, contributions=contributions)
