"""ABBRA-plus: the paper's auction with penalties that look ahead (the equations).

The paper's activation level (eqs. 5-7) rates each bid on its own: how close, how urgent.
It cannot see that serving task ``a`` first makes another task's deadline impossible, and
on the TSPTW benchmarks that is where its missed deadlines come from. ABBRA-plus keeps the
auction (every cycle, every bid gets a level, the highest wins) and subtracts penalties
that look ahead from each bid, using the travel times *between* task locations:

* ``kill``: how many other tasks, reachable in time now, could no longer be reached by
  their deadlines if this bid's task went first (``now + time_left[a] + between[a, b] >
  deadline[b]``);
* ``chain``: how many of the ``chain`` earliest-deadline tasks would be missed served in
  deadline order after this bid's task;
* ``plan``: how many deadlines the reference plan would miss if this bid's task went first
  (:mod:`app.plus.plan`).

``level = paper level - PLAN_WEIGHT * plan - KILL_WEIGHT * kill - CHAIN_WEIGHT * chain``:
whole counts, so a bid that dooms fewer tasks always wins and the paper's level (eqs. 5-7,
``auction_levels``, in ``[0, 1]``) decides among equally safe bids. The mutex's rule is
:class:`app.plus.rule.PlusRule`.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from app.arbiter.column_auction import BidArrays, FloatArray, auction_levels

#: Penalty per task a bid would make infeasible.
KILL_WEIGHT = 1000.0
#: Penalty per task missed in the short earliest-deadline-first look-ahead.
CHAIN_WEIGHT = 10.0
#: Stand-in travel time for goals the map cannot connect (keeps every level finite).
UNREACHABLE_S = 1e9
#: Arrivals within this of a deadline count as on time.
EPS = 1e-9


@dataclass(frozen=True, slots=True)
class PlusConfig:
    """``chain``: length of the earliest-deadline-first look-ahead (0: off);
    ``horizon_scale``: of eq. 7's ``D`` in the base level (1.0: the paper's)."""

    chain: int = 4
    horizon_scale: float = 1.0

    def to_list(self) -> list[float]:
        return [self.chain, self.horizon_scale]

    @classmethod
    def from_list(cls, raw: Sequence[float]) -> PlusConfig:
        return cls(int(raw[0]), float(raw[1]))


def base_levels(
    now: float,
    distance: FloatArray,
    deadline: FloatArray,
    time_left: FloatArray,
    start: float,
    horizon_scale: float = 1.0,
) -> FloatArray:
    """Eqs. 5-7 for bids with one ``distance`` metric and a deadline (NaN or inf: none),
    all requested at ``start`` (an imagined round)."""
    n = len(distance)
    arrays = BidArrays(
        behaviors=range(n),  # type: ignore[arg-type]
        values={"distance": np.asarray(distance, dtype=np.float64)},
        higher={"distance": False},
        deadline=np.where(np.isinf(deadline), np.nan, deadline),
        time_left=np.asarray(time_left, dtype=np.float64),
        start=np.full(n, float(start)),
    )
    return auction_levels(arrays, now, horizon_scale=horizon_scale)[0]


def penalties(
    now: float,
    time_left: FloatArray,
    deadline: FloatArray,
    between: FloatArray,
    config: PlusConfig = PlusConfig(),
) -> dict[str, FloatArray]:
    """The counts ``kill`` and ``chain`` for every bid; ``between[a, b]``: travel from bid
    ``a``'s goal to ``b``'s; a NaN deadline (none) is never doomed but can doom others."""
    n = len(time_left)
    dl = np.where(np.isnan(deadline), np.inf, deadline)
    arrive = now + time_left  # at a's goal, if served first
    feasible = arrive <= dl + EPS  # reachable now (the others are already lost)
    after = arrive[:, None] + between  # at b, going via a
    eye = np.eye(n, dtype=bool)
    killed = (after > dl[None, :] + EPS) & feasible[None, :] & ~eye
    out = {"kill": killed.sum(axis=1).astype(np.float64)}

    order = np.argsort(dl, kind="stable")
    order = order[np.isfinite(dl[order]) & feasible[order]]
    if config.chain > 0 and len(order) > 1:
        seq = order[: config.chain + 1]
        cur = np.arange(n)
        t = arrive.copy()
        lost = np.zeros(n)
        used = np.zeros(n)
        for e in seq.tolist():
            skip = (cur == e) | (np.arange(n) == e) | (used >= config.chain)
            t_e = t + between[cur, e]
            ok = t_e <= dl[e] + EPS
            lost += ~ok & ~skip
            go = ok & ~skip
            used += ~skip
            cur = np.where(go, e, cur)
            t = np.where(go, t_e, t)
        out["chain"] = lost
    else:
        out["chain"] = np.zeros(n)
    return out


def combine(base: FloatArray, parts: dict[str, FloatArray]) -> FloatArray:
    return base - KILL_WEIGHT * parts["kill"] - CHAIN_WEIGHT * parts["chain"]


def plus_levels(
    now: float,
    distance: FloatArray,
    deadline: FloatArray,
    time_left: FloatArray,
    between: FloatArray,
    start: float,
    config: PlusConfig = PlusConfig(),
) -> tuple[FloatArray, dict[str, FloatArray]]:
    base = base_levels(now, distance, deadline, time_left, start, config.horizon_scale)
    parts = penalties(now, time_left, deadline, between, config)
    return combine(base, parts), parts
