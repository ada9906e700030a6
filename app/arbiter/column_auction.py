"""The auction in column form: numpy arrays for thousands of bidders, the same numbers.

:func:`app.arbiter.auction.auction` walks bids one by one (the specification); the arbiter
runs this form. A :class:`BidArrays` holds one column per metric (NaN where a bidder does not
carry it) plus the deadline, ``time_left`` and ``start`` columns; :func:`auction_levels` is
equations 5-7 for every row at once with the scalar form's guards, :func:`pick_index` the
same tie rule, and :func:`row_problems` the one bid validation. A column is named like the
contribution it yields (``"time:metric"``, ``"kind#2"``: see ``column_name``); ``kind_of``
maps it to its metric kind, over which ``M_k`` is taken. (A kind literally named like
another's repeat, ``"d#2"`` beside two ``"d"``, gets an ``"@"``: same levels, one key differs.)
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
    Better,
    tie_tolerance,
)

FloatArray = npt.NDArray[np.float64]
BoolArray = npt.NDArray[np.bool_]


@dataclass(frozen=True, slots=True)
class BidArrays:
    """Column form of the bids on one resource (rows in the tie rule's input order).

    ``higher[c]``: whether higher is better (``higher_rows[c]`` per row, for columns where
    bidders disagree); ``kind_of[c]``: the kind when it is not ``c``; NaN ``deadline``: none,
    NaN ``start``: ``now``.
    """

    behaviors: Sequence[str]
    values: Mapping[str, FloatArray]
    higher: Mapping[str, bool]
    deadline: FloatArray
    time_left: FloatArray
    start: FloatArray
    higher_rows: Mapping[str, BoolArray] = field(default_factory=dict)
    kind_of: Mapping[str, str] = field(default_factory=dict)

    def __len__(self) -> int:
        return len(self.behaviors)

    def kind(self, column: str) -> str:
        return self.kind_of.get(column, column)

    def better(self, column: str, row: int) -> Better:
        rows = self.higher_rows.get(column)
        high = bool(rows[row]) if rows is not None else self.higher[column]
        return "higher" if high else "lower"


def row_problems(
    ids: Sequence[str],
    values: Mapping[str, FloatArray],
    present: Mapping[str, BoolArray],
    deadline: FloatArray,
    time_left: FloatArray,
    start: FloatArray,
) -> dict[int, str]:
    """The bid validation: ``{row: message}`` for rows the auction cannot take.

    A carried metric must be finite, ``time_left`` finite, ``deadline`` and ``start``
    finite or absent (NaN), and a row needs a metric or a deadline.
    """
    n = len(ids)
    found: dict[int, str] = {}

    def flag(mask: BoolArray, what: str, col: FloatArray | None = None) -> None:
        for i in np.flatnonzero(mask).tolist():
            shown = "" if col is None else f" is {float(col[i])!r},"
            found.setdefault(i, f"bid of behavior {ids[i]!r}: {what}{shown} not a finite number")

    carried = np.zeros(n, dtype=bool)
    for column, vals in values.items():
        if vals.shape != (n,):
            raise ValueError(f"bid columns: metric {column!r} has shape {vals.shape}, not ({n},)")
        has = present[column]
        flag(has & ~np.isfinite(vals), f"metric {column!r}", vals)
        carried |= has
    for name, col in (("deadline", deadline), ("start", start)):
        if col.shape != (n,):
            raise ValueError(f"bid columns: {name} has shape {col.shape}, not ({n},)")
        flag(np.isinf(col), name, col)
    if time_left.shape != (n,):
        raise ValueError(f"bid columns: time_left has shape {time_left.shape}, not ({n},)")
    flag(~np.isfinite(time_left), "time_left", time_left)
    for i in np.flatnonzero(~carried & np.isnan(deadline)).tolist():
        found.setdefault(i, f"bid of behavior {ids[i]!r}: has neither metrics nor a deadline")
    return found


def _temporal(arrays: BidArrays, now: float, has: BoolArray, scale: float) -> FloatArray:
    """Equation 7 per row (NaN where a row has no deadline), guarded like the scalar form;
    ``D`` times ``scale`` (1.0 everywhere but in ABBRA-plus's imagined rounds)."""
    deadline = arrays.deadline
    latest = float(np.fmax.reduce(deadline))  # fmax skips the NaNs of rows without one
    starts = np.where(np.isnan(arrays.start), now, arrays.start)
    earliest = float(np.min(np.where(has, starts, np.inf)))
    with np.errstate(over="ignore", invalid="ignore"):
        horizon = latest - earliest
        if scale != 1.0:
            horizon = horizon * scale
        slack = deadline - now - arrays.time_left
        quarter = np.isinf(slack)
        if not math.isfinite(horizon):
            quarter = has.copy()
        if quarter.any():  # recompute overflowing rows at a quarter scale (exact in binary)
            slack = np.where(quarter, deadline * 0.25 - now * 0.25 - arrays.time_left * 0.25, slack)
            h = np.where(quarter, (latest * 0.25 - earliest * 0.25) * scale, horizon)
            expo = -slack / np.where(h <= 0.0, MIN_HORIZON_S, h)
        else:
            expo = -slack / (horizon if horizon > 0.0 else MIN_HORIZON_S)
        # slack == 0 gives -0.0 / h = -0.0 and exp(-0.0) = 1: the scalar special case holds;
        # rows without a deadline are NaN all the way through.
        np.clip(expo, MIN_EXPONENT, MAX_EXPONENT, out=expo)
        return np.exp(expo)


def auction_levels(
    arrays: BidArrays, now: float, *, horizon_scale: float = 1.0
) -> tuple[FloatArray, dict[str, FloatArray]]:
    """Activation levels (and contributions per column, NaN where absent) of ``arrays``.

    Assumes finite inputs (validate first). The temporal column is under ``"time"``;
    ``horizon_scale`` scales eq. 7's ``D`` (ABBRA-plus's rollouts try a few).
    """
    n = len(arrays.behaviors)
    total = np.zeros(n)
    count: FloatArray | float = 0.0
    parts: dict[str, FloatArray] = {}
    tops: dict[str, float] = {}
    for column, vals in arrays.values.items():
        kind = arrays.kind(column)
        top = float(np.fmax.reduce(np.abs(vals))) if n else 0.0
        tops[kind] = top if kind not in tops else float(np.fmax(tops[kind], top))
    for column, vals in arrays.values.items():
        present = ~np.isnan(vals)
        top = tops[arrays.kind(column)]
        if top != top or top == 0.0:  # all absent, or M_k == 0
            low_c: FloatArray = np.where(present, 1.0, np.nan)
            high_c: FloatArray = np.where(present, 0.0, np.nan)
        else:
            high_c = np.abs(vals) / top  # NaN where absent
            low_c = 1.0 - high_c
        rows = arrays.higher_rows.get(column)
        if rows is not None:
            c = np.where(rows, high_c, low_c)
        else:
            c = high_c if arrays.higher[column] else low_c
        parts[column] = c
        if bool(present.all()):
            total += c
            count = count + 1.0
        else:
            total += np.where(present, c, 0.0)
            count = count + present
    has_deadline = ~np.isnan(arrays.deadline)
    if has_deadline.any():
        t = _temporal(arrays, now, has_deadline, horizon_scale)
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
