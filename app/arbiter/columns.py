"""The auction in column form: numpy arrays for thousands of bidders, same numbers.

:func:`app.arbiter.auction.auction` walks bids one by one; here a whole round is a handful
of array operations. :class:`BidArrays` holds one column per metric kind (NaN where a
bidder does not carry the kind) plus the deadline, ``time_left`` and ``start`` columns, and
:func:`auction_levels` computes equations 5-7 for every row at once with exactly the guards
of the scalar form (quarter-scale recomputation on overflow, ``D <= 0``, clamped
exponents). The results agree with ``auction`` to the last bit or two of ``exp``; the tie
rule (:func:`pick_index`) is the same.

Limits of the column form: a bid carries each metric kind at most once (the scalar form
takes repeats), and NaN in a metric column means "does not carry it", so NaN values must
be caught before (``from_bids`` validates the bids first; :meth:`BidArrays.problems` finds
infinities and empty rows).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from app.arbiter.auction import (
    MAX_EXPONENT,
    MIN_EXPONENT,
    MIN_HORIZON_S,
    TIME_KEY,
    TIME_METRIC_KEY,
    Bid,
    tie_tolerance,
    validate_bids,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


class RepeatedKind(ValueError):
    """A bid carries one metric kind twice: only the scalar ``auction`` takes that."""


@dataclass(frozen=True, slots=True)
class BidArrays:
    """Column form of a set of bids on one resource.

    ``values[k]`` holds metric ``k`` for every bidder, NaN where a bidder does not carry it;
    ``higher[k]`` tells whether higher is better for ``k``, and ``higher_rows[k]`` (only for
    kinds on which bidders disagree) gives it per row. ``deadline`` is NaN where a bidder
    has no deadline; ``time_left`` is per bidder (0 by default) and ``start`` NaN means
    ``now``.
    """

    behaviors: Sequence[str]
    values: Mapping[str, FloatArray]
    higher: Mapping[str, bool]
    deadline: FloatArray
    time_left: FloatArray
    start: FloatArray
    higher_rows: Mapping[str, BoolArray] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.behaviors)

    @classmethod
    def from_bids(cls, bids: Sequence[Bid], *, validate: bool = True) -> BidArrays:
        """Columns of ``bids``, validated unless ``validate`` is false.

        Raises ``ValueError`` (naming the behavior) for malformed bids and for a bid that
        repeats a metric kind, which only :func:`~app.arbiter.auction.auction` can take.
        Validation runs on the columns; the per-bid check only runs to word an error.
        """
        try:
            arrays, clean = _columns_of(bids)
        except RepeatedKind:
            raise
        except (TypeError, ValueError):
            arrays, clean = None, False
        if validate and not clean:
            validate_bids(bids)  # raises with the behavior's name
        if arrays is None:
            raise ValueError("bid columns: a bid is malformed")
        return arrays

    def problems(self) -> list[tuple[int, str]]:
        """``(row, message)`` for every malformed row; messages name the behavior."""
        n = len(self.behaviors)
        found: dict[int, str] = {}

        def flag(mask: BoolArray, what: str) -> None:
            for i in np.flatnonzero(mask).tolist():
                found.setdefault(
                    i,
                    f"bid of behavior {self.behaviors[i]!r}: {what}, not a finite number",
                )

        carried = np.zeros(n, dtype=bool)
        for kind, vals in self.values.items():
            if vals.shape != (n,):
                raise ValueError(f"bid columns: metric {kind!r} has shape {vals.shape}, not ({n},)")
            flag(np.isinf(vals), f"metric {kind!r} is infinite")
            carried |= ~np.isnan(vals)
        for name, col in (("deadline", self.deadline), ("start", self.start)):
            if col.shape != (n,):
                raise ValueError(f"bid columns: {name} has shape {col.shape}, not ({n},)")
            flag(np.isinf(col), f"{name} is infinite")
        if self.time_left.shape != (n,):
            raise ValueError(f"bid columns: time_left has shape {self.time_left.shape}, not ({n},)")
        flag(~np.isfinite(self.time_left), "time_left is not finite")
        empty = ~carried & np.isnan(self.deadline)
        for i in np.flatnonzero(empty).tolist():
            found.setdefault(
                i, f"bid of behavior {self.behaviors[i]!r}: has neither metrics nor a deadline"
            )
        return sorted(found.items())

    def validate(self) -> None:
        """Raise ``ValueError`` naming the first malformed row's behavior."""
        bad = self.problems()
        if bad:
            raise ValueError(bad[0][1])


def _temporal(arrays: BidArrays, now: float, has: BoolArray) -> FloatArray:
    """Equation 7 per row (NaN where a row has no deadline), guarded like the scalar form."""
    deadline = arrays.deadline
    latest = float(np.fmax.reduce(deadline))  # fmax skips the NaNs of rows without one
    starts = np.where(np.isnan(arrays.start), now, arrays.start)
    earliest = float(np.min(np.where(has, starts, np.inf)))
    with np.errstate(over="ignore", invalid="ignore"):
        horizon = latest - earliest
        slack = deadline - now - arrays.time_left
        quarter = np.isinf(slack)
        if not math.isfinite(horizon):
            quarter = has.copy()
        if quarter.any():  # recompute overflowing rows at a quarter scale (exact in binary)
            slack = np.where(quarter, deadline * 0.25 - now * 0.25 - arrays.time_left * 0.25, slack)
            h = np.where(quarter, latest * 0.25 - earliest * 0.25, horizon)
            expo = -slack / np.where(h <= 0.0, MIN_HORIZON_S, h)
        else:
            expo = -slack / (horizon if horizon > 0.0 else MIN_HORIZON_S)
        # slack == 0 gives -0.0 / h = -0.0 and exp(-0.0) = 1: the scalar special case holds;
        # rows without a deadline are NaN all the way through.
        np.clip(expo, MIN_EXPONENT, MAX_EXPONENT, out=expo)
        return np.exp(expo)


def auction_levels(arrays: BidArrays, now: float) -> tuple[FloatArray, dict[str, FloatArray]]:
    """Activation levels (and contributions per kind, NaN where absent) of ``arrays``.

    Assumes at most one metric of each kind per bid and finite inputs (validate first).
    The temporal column is under ``"time"``; a metric named ``"time"`` under
    ``"time:metric"``, as in :func:`~app.arbiter.auction.auction`.
    """
    n = len(arrays.behaviors)
    total = np.zeros(n)
    count: FloatArray | float = 0.0
    parts: dict[str, FloatArray] = {}
    for kind, vals in arrays.values.items():
        present = ~np.isnan(vals)
        every = bool(present.all())
        mags = np.abs(vals)
        top = float(np.fmax.reduce(mags)) if n else 0.0
        if top != top or top == 0.0:  # all absent, or M_k == 0
            low_c: FloatArray = np.where(present, 1.0, np.nan)
            high_c: FloatArray = np.where(present, 0.0, np.nan)
        else:
            high_c = mags / top  # NaN where absent
            low_c = 1.0 - high_c
        rows = arrays.higher_rows.get(kind)
        if rows is not None:
            c = np.where(rows, high_c, low_c)
        else:
            c = high_c if arrays.higher[kind] else low_c
        parts[TIME_METRIC_KEY if kind == TIME_KEY else kind] = c
        if every:
            total += c
            count = count + 1.0
        else:
            total += np.where(present, c, 0.0)
            count = count + present
    has_deadline = ~np.isnan(arrays.deadline)
    if has_deadline.any():
        t = _temporal(arrays, now, has_deadline)
        parts[TIME_KEY] = t
        if has_deadline.all():
            total += t
            count = count + 1.0
        else:
            total += np.where(has_deadline, t, 0.0)
            count = count + has_deadline
    with np.errstate(invalid="ignore", divide="ignore"):
        levels: FloatArray = total / count
    return levels, parts


def pick_index(
    levels: FloatArray,
    behaviors: Sequence[str],
    incumbent: str | None = None,
) -> int | None:
    """Row of the winner: highest level; ties to the incumbent, else to the first row."""
    if len(levels) == 0:
        return None
    best = float(np.max(levels))
    tied = np.flatnonzero(levels >= best - tie_tolerance(best))
    if incumbent is not None and len(tied) > 1:
        for i in tied.tolist():
            if behaviors[i] == incumbent:
                return int(i)
    return int(tied[0])


def auction_vectorised(
    arrays: BidArrays, now: float, incumbent: str | None = None
) -> tuple[str | None, FloatArray]:
    """Winner and levels of a column-form auction; the tie rule of ``auction``."""
    if len(arrays.behaviors) == 0:
        return None, np.zeros(0)
    levels, _ = auction_levels(arrays, now)
    i = pick_index(levels, arrays.behaviors, incumbent)
    return (None if i is None else arrays.behaviors[i]), levels


def _columns_of(bids: Sequence[Bid]) -> tuple[BidArrays, bool]:
    """Build the columns with list comprehensions and numpy; also whether all looks valid.

    Raises :class:`RepeatedKind` for a repeated metric kind; ``TypeError``/``ValueError``
    for values that are not numbers.
    """
    n = len(bids)
    ids = [b.behavior for b in bids]
    counts = np.array([len(b.metrics) for b in bids], dtype=np.int64)
    flat = [m for b in bids for m in b.metrics]
    kinds = [m.kind for m in flat]
    vals = np.array([m.value for m in flat], dtype=float)
    betters = [m.better for m in flat]
    owner = np.repeat(np.arange(n, dtype=np.int64), counts)
    kind_arr = np.array(kinds, dtype=object)
    higher_flat = np.array([b == "higher" for b in betters], dtype=bool)
    values: dict[str, FloatArray] = {}
    higher: dict[str, bool] = {}
    higher_rows: dict[str, BoolArray] = {}
    distinct = list(dict.fromkeys(kinds))
    for k in distinct:
        sel = slice(None) if len(distinct) == 1 else kind_arr == k
        rows = owner[sel]
        if len(rows) > 1 and int(np.bincount(rows).max()) > 1:
            i = int(rows[np.flatnonzero(np.bincount(rows)[rows] > 1)[0]])
            raise RepeatedKind(
                f"bid of behavior {ids[i]!r}: metric kind {k!r} appears twice; "
                "the column form takes each kind once (use auction())"
            )
        col = np.full(n, np.nan)
        col[rows] = vals[sel]
        values[k] = col
        flags = higher_flat[sel]
        higher[k] = bool(flags[0]) if len(flags) else False
        if bool(np.any(flags != higher[k])):
            per_row = np.zeros(n, dtype=bool)
            per_row[rows] = flags
            higher_rows[k] = per_row
    dl = [b.deadline for b in bids]
    tl = [b.time_left for b in bids]
    st = [b.start for b in bids]
    deadline = np.array(dl, dtype=float)
    time_left = np.array(tl, dtype=float)
    start = np.array(st, dtype=float)
    clean = (
        len(set(ids)) == n
        and bool(np.isfinite(vals).all())
        and set(betters) <= {"lower", "higher"}
        and all(
            int(np.isnan(a).sum()) == raw.count(None) and not bool(np.isinf(a).any())
            for a, raw in ((deadline, dl), (time_left, tl), (start, st))
        )
        and not bool(np.any((counts == 0) & np.isnan(deadline)))
    )
    arrays = BidArrays(
        behaviors=ids,
        values=values,
        higher=higher,
        deadline=deadline,
        time_left=np.where(np.isnan(time_left), 0.0, time_left),
        start=start,
        higher_rows=higher_rows,
    )
    return arrays, clean
