"""The auction: paper equations 5, 6 and 7.

A mutex (an auction house for one resource) collects one :class:`Bid` per behavior that
wants the resource this cycle and awards it to the highest activation level.

* Equation 6 (non-temporal metrics): for each metric kind ``k`` the mutex takes
  ``M_k = max |value|`` over the bids that carry ``k``. A bid's contribution is
  ``1 - |v| / M_k`` when lower is better and ``|v| / M_k`` when higher is better.
  When ``M_k == 0`` the contribution is 1.0 (lower) or 0.0 (higher).
* Equation 7 (the temporal term, key ``"time"``): a bid with a deadline gets
  ``exp(-(deadline - now - time_left) / D)`` with ``D = max(deadline) - min(start)`` over
  the bids of this auction that have a deadline.
* Equation 5: the activation level is the mean of a bid's contributions.

Ties (levels equal within :data:`TIE_EPSILON`) go to the incumbent when it is among the
tied, otherwise to the tied bid that comes first in the input order.

Everything here is pure: ``now`` comes in as an argument.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Literal

import numpy as np
import numpy.typing as npt

Better = Literal["lower", "higher"]

#: Levels closer than this are a tie.
TIE_EPSILON = 1e-9
#: Key of the temporal contribution in :attr:`AuctionResult.contributions`.
TIME_KEY = "time"
#: Exponents of equation 7 are clamped to this range so every level stays finite.
MAX_EXPONENT = 700.0
MIN_EXPONENT = -745.0
#: Stand-in for ``D`` when ``max(deadline) - min(start) <= 0``.
MIN_HORIZON_S = 1e-9


@dataclass(frozen=True, slots=True)
class Metric:
    """One measurement a behavior bids with (distance to goal, blob size, ...)."""

    kind: str
    value: float
    better: Better = "lower"


@dataclass(frozen=True, slots=True)
class Bid:
    """A behavior's bid for one resource in one auction round.

    ``deadline``, ``time_left`` and ``start`` are seconds on the same clock as ``now``.
    ``time_left`` defaults to 0 and ``start`` to ``now``.
    """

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

    def ranking(self) -> list[str]:
        """Behavior ids from the highest level to the lowest."""
        return sorted(self.levels, key=lambda b: -self.levels[b])


def _finite(value: float | None, what: str, behavior: str) -> None:
    if value is not None and not math.isfinite(value):
        raise ValueError(f"bid of behavior {behavior!r}: {what} is {value!r}, not a finite number")


def validate_bids(bids: Sequence[Bid]) -> None:
    """Raise ``ValueError`` naming the behavior for any malformed bid."""
    seen: set[str] = set()
    for bid in bids:
        name = bid.behavior
        if name in seen:
            raise ValueError(f"bid of behavior {name!r}: duplicate behavior id in one auction")
        seen.add(name)
        if not bid.metrics and bid.deadline is None:
            raise ValueError(f"bid of behavior {name!r}: has neither metrics nor a deadline")
        for m in bid.metrics:
            if m.better not in ("lower", "higher"):
                raise ValueError(
                    f"bid of behavior {name!r}: metric {m.kind!r} has better={m.better!r}, "
                    "expected 'lower' or 'higher'"
                )
            _finite(m.value, f"metric {m.kind!r}", name)
        _finite(bid.deadline, "deadline", name)
        _finite(bid.time_left, "time_left", name)
        _finite(bid.start, "start", name)


def temporal_contribution(deadline: float, now: float, time_left: float, horizon_s: float) -> float:
    """Equation 7 with its degenerate cases guarded (always finite, never NaN)."""
    d = horizon_s if horizon_s > 0.0 else MIN_HORIZON_S
    slack = deadline - now - time_left
    if slack == 0.0:
        return 1.0
    exponent = min(max(-slack / d, MIN_EXPONENT), MAX_EXPONENT)
    return math.exp(exponent)


def temporal_horizon(bids: Sequence[Bid], now: float) -> float:
    """``D = max(deadline) - min(start)`` over the bids that have a deadline."""
    deadlines = [b.deadline for b in bids if b.deadline is not None]
    if not deadlines:
        return 0.0
    starts = [b.start if b.start is not None else now for b in bids if b.deadline is not None]
    return max(deadlines) - min(starts)


def pick_winner(
    order: Sequence[str], levels: Mapping[str, float], incumbent: str | None
) -> str | None:
    """The tie rule: highest level; ties to the incumbent, else to the first in ``order``."""
    if not order:
        return None
    best = max(levels[b] for b in order)
    tied = [b for b in order if levels[b] >= best - TIE_EPSILON]
    if incumbent is not None and incumbent in tied:
        return incumbent
    return tied[0]


def auction(bids: Sequence[Bid], now: float, incumbent: str | None = None) -> AuctionResult:
    """Run one auction round over ``bids`` at time ``now`` (paper eqs. 5-7)."""
    if not math.isfinite(now):
        raise ValueError(f"auction: now is {now!r}, not a finite number")
    validate_bids(bids)
    if not bids:
        return AuctionResult(winner=None)

    maxima: dict[str, float] = {}
    for bid in bids:
        for m in bid.metrics:
            maxima[m.kind] = max(maxima.get(m.kind, 0.0), abs(m.value))
    horizon = temporal_horizon(bids, now)

    levels: dict[str, float] = {}
    contributions: dict[str, dict[str, float]] = {}
    for bid in bids:
        parts: list[float] = []
        named: dict[str, float] = {}
        for m in bid.metrics:
            top = maxima[m.kind]
            if m.better == "lower":
                c = 1.0 if top == 0.0 else 1.0 - abs(m.value) / top
            else:
                c = 0.0 if top == 0.0 else abs(m.value) / top
            parts.append(c)
            key = m.kind if m.kind != TIME_KEY else f"{TIME_KEY}:metric"
            n = 2
            while key in named:
                key = f"{m.kind}#{n}"
                n += 1
            named[key] = c
        if bid.deadline is not None:
            t = temporal_contribution(
                bid.deadline,
                now,
                bid.time_left if bid.time_left is not None else 0.0,
                horizon,
            )
            parts.append(t)
            named[TIME_KEY] = t
        levels[bid.behavior] = math.fsum(parts) / len(parts)
        contributions[bid.behavior] = named

    winner = pick_winner([b.behavior for b in bids], levels, incumbent)
    return AuctionResult(winner=winner, levels=levels, contributions=contributions)


# --------------------------------------------------------------------------------------
# Vectorised form for the hot path (thousands of bidders). Same numbers as ``auction``.
# --------------------------------------------------------------------------------------

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True, slots=True)
class BidArrays:
    """Column form of a set of bids on one resource.

    ``values[k]`` holds metric ``k`` for every bidder, NaN where a bidder does not carry it;
    ``higher[k]`` tells whether higher is better for ``k``. ``deadline`` is NaN where a
    bidder has no deadline. ``time_left`` and ``start`` are per bidder (``start`` NaN means
    ``now``).
    """

    behaviors: Sequence[str]
    values: Mapping[str, FloatArray]
    higher: Mapping[str, bool]
    deadline: FloatArray
    time_left: FloatArray
    start: FloatArray

    @classmethod
    def from_bids(cls, bids: Sequence[Bid]) -> BidArrays:
        n = len(bids)
        kinds: dict[str, bool] = {}
        for b in bids:
            for m in b.metrics:
                kinds.setdefault(m.kind, m.better == "higher")
        values = {k: np.full(n, np.nan) for k in kinds}
        for i, b in enumerate(bids):
            for m in b.metrics:
                values[m.kind][i] = m.value
        nan = float("nan")
        return cls(
            behaviors=[b.behavior for b in bids],
            values=values,
            higher=kinds,
            deadline=np.array([nan if b.deadline is None else b.deadline for b in bids], float),
            time_left=np.array([b.time_left or 0.0 for b in bids], float),
            start=np.array([nan if b.start is None else b.start for b in bids], float),
        )


def auction_levels(arrays: BidArrays, now: float) -> tuple[FloatArray, dict[str, FloatArray]]:
    """Activation levels (and contributions per kind, NaN where absent) of ``arrays``.

    Assumes at most one metric of each kind per bid and finite inputs (validate first).
    """
    n = len(arrays.behaviors)
    total = np.zeros(n)
    count = np.zeros(n)
    parts: dict[str, FloatArray] = {}
    for kind, vals in arrays.values.items():
        present = ~np.isnan(vals)
        mags = np.abs(vals)
        top = float(np.max(mags, where=present, initial=0.0))
        if arrays.higher[kind]:
            c = np.zeros(n) if top == 0.0 else mags / top
        else:
            c = np.ones(n) if top == 0.0 else 1.0 - mags / top
        c = np.where(present, c, np.nan)
        parts[kind] = c
        total += np.where(present, c, 0.0)
        count += present
    has_deadline = ~np.isnan(arrays.deadline)
    if has_deadline.any():
        starts = np.where(np.isnan(arrays.start), now, arrays.start)
        horizon = float(np.max(arrays.deadline[has_deadline]) - np.min(starts[has_deadline]))
        d = horizon if horizon > 0.0 else MIN_HORIZON_S
        slack = arrays.deadline - now - arrays.time_left
        with np.errstate(invalid="ignore", over="ignore"):
            expo = np.clip(-slack / d, MIN_EXPONENT, MAX_EXPONENT)
            t = np.where(slack == 0.0, 1.0, np.exp(expo))
        t = np.where(has_deadline, t, np.nan)
        parts[TIME_KEY] = t
        total += np.where(has_deadline, t, 0.0)
        count += has_deadline
    with np.errstate(invalid="ignore", divide="ignore"):
        levels = total / count
    return levels, parts


def auction_vectorised(
    arrays: BidArrays, now: float, incumbent: str | None = None
) -> tuple[str | None, FloatArray]:
    """Winner and levels of a column-form auction; the tie rule of :func:`auction`."""
    n = len(arrays.behaviors)
    if n == 0:
        return None, np.zeros(0)
    levels, _ = auction_levels(arrays, now)
    best = float(np.max(levels))
    tied = np.flatnonzero(levels >= best - TIE_EPSILON)
    if incumbent is not None:
        for i in tied:
            if arrays.behaviors[int(i)] == incumbent:
                return incumbent, levels
    return arrays.behaviors[int(tied[0])], levels
