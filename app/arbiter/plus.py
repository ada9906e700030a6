"""ABBRA-plus: the paper's auction with a temporal term that looks one step ahead.

The paper's activation level (eqs. 5-7) rates each bid on its own: how close, how urgent.
It cannot see that serving task ``a`` first makes another task's deadline impossible, and
on the TSPTW benchmarks that is where its missed deadlines come from. ABBRA-plus keeps the
auction (every cycle, every bid gets a level, the highest wins) and subtracts penalties
that look one step ahead from each bid, using the travel times *between* task locations:

* ``kill``: how many other tasks, reachable in time now, could no longer be reached by
  their deadlines if the robot served this bid's task first
  (``now + time_left[a] + between[a, b] > deadline[b]``);
* ``pairs``: among the ``urgent`` tasks with the earliest deadlines, how many pairs could no
  longer both be served, in either order, after this bid's task;
* ``chain``: how many of the ``chain`` earliest-deadline tasks would be missed when served
  in deadline order after this bid's task (a short earliest-deadline-first look-ahead).

``level = paper level - KILL_WEIGHT * kill - PAIR_WEIGHT * pairs - CHAIN_WEIGHT * chain``:
the penalties are whole counts, so a bid that dooms fewer tasks always wins, and the
paper's level (distance and urgency, in ``[0, 1]``) decides among equally safe bids. The
paper's temporal term uses a shorter horizon (``horizon_scale``), which weighs urgency a
little less against distance than eq. 7 does.

Everything is pure numpy on columns: :func:`plus_levels` for arrays, and :class:`PlusRule`,
the :attr:`app.arbiter.mutex.Mutex.rule` hook that makes a mutex bid this way
(``TaskSpec.bidding == "plus"``). Cost per round: ``O(n^2 + n * urgent^2)`` for ``n``
bidders, well under a millisecond for 100.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

import numpy as np

from app.arbiter.columns import BidArrays, FloatArray, auction_levels

#: Penalty per task a bid would make infeasible.
KILL_WEIGHT = 1000.0
#: Penalty per urgent pair that could no longer both be served.
PAIR_WEIGHT = 10.0
#: Penalty per task missed in the short earliest-deadline-first look-ahead.
CHAIN_WEIGHT = 10.0
#: Arrivals within this of a deadline count as on time.
EPS = 1e-9


@dataclass(frozen=True, slots=True)
class PlusConfig:
    urgent: int = 0
    """How many earliest-deadline tasks the pair check looks at (0: off; on Dumas it
    changed nothing beyond noise, so it is off by default)."""
    chain: int = 4
    """Length of the earliest-deadline-first look-ahead (0: off)."""
    horizon_scale: float = 1.0
    """Scale of eq. 7's horizon ``D`` in the base level (1.0: the paper's)."""


def base_levels(
    now: float,
    distance: FloatArray,
    deadline: FloatArray,
    time_left: FloatArray,
    start: float,
    horizon_scale: float = 1.0,
) -> FloatArray:
    """Eqs. 5-7 for bids with one ``distance`` metric and a deadline (NaN: none)."""
    top = float(distance.max(initial=0.0))
    c_dist = np.ones_like(distance) if top == 0.0 else 1.0 - np.abs(distance) / top
    has = ~np.isnan(deadline)
    if not has.any():
        return c_dist
    horizon = (float(np.max(deadline[has])) - start) * horizon_scale
    d = horizon if horizon > 0.0 else 1e-9
    with np.errstate(invalid="ignore", over="ignore"):
        c_time = np.exp(np.clip(-(deadline - now - time_left) / d, -745.0, 700.0))
    return np.where(has, (c_dist + c_time) / 2.0, c_dist)


def penalties(
    now: float,
    time_left: FloatArray,
    deadline: FloatArray,
    between: FloatArray,
    config: PlusConfig = PlusConfig(),
) -> dict[str, FloatArray]:
    """The look-ahead counts ``kill``, ``pairs`` and ``chain`` for every bid (see module doc).

    ``between[a, b]`` is the travel time from bid ``a``'s goal to bid ``b``'s; a deadline
    of NaN means none (such a bid is never doomed, but can doom others).
    """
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
    if config.urgent > 1 and len(order) > 2:
        u = order[: config.urgent + 1]
        tb = after[:, u]  # (n, U): arrival at urgent b after a
        ok_b = tb <= dl[u][None, :] + EPS
        tbc = tb[:, :, None] + between[np.ix_(u, u)][None, :, :]
        ok_bc = ok_b[:, :, None] & (tbc <= dl[u][None, None, :] + EPS)
        pair_ok = ok_bc | ok_bc.transpose(0, 2, 1)
        # count pairs b < c, neither of them a, both still reachable alone after a
        alive = ok_b & (u[None, :] != np.arange(n)[:, None])
        both = alive[:, :, None] & alive[:, None, :]
        upper = np.triu(np.ones((len(u), len(u)), dtype=bool), k=1)
        out["pairs"] = (both & ~pair_ok & upper[None]).sum(axis=(1, 2)).astype(np.float64)
    else:
        out["pairs"] = np.zeros(n)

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
    """The plus level: the paper's level minus the weighted look-ahead counts."""
    return (
        base
        - KILL_WEIGHT * parts["kill"]
        - PAIR_WEIGHT * parts["pairs"]
        - CHAIN_WEIGHT * parts["chain"]
    )


def plus_levels(
    now: float,
    distance: FloatArray,
    deadline: FloatArray,
    time_left: FloatArray,
    between: FloatArray,
    start: float,
    config: PlusConfig = PlusConfig(),
) -> tuple[FloatArray, dict[str, FloatArray]]:
    """Levels of the plus auction for one-metric (distance) bids; highest wins."""
    base = base_levels(now, distance, deadline, time_left, start, config.horizon_scale)
    parts = penalties(now, time_left, deadline, between, config)
    return combine(base, parts), parts


class PlusRule:
    """A :attr:`Mutex.rule <app.arbiter.mutex.Mutex.rule>`: the plus auction over columns.

    ``between(ids)`` returns the travel-time matrix between the goals of the bidding
    behaviors ``ids`` (seconds, ``inf`` where unknown); the behavior library supplies it
    from its cached distance fields, the benchmark from the instance matrix. The base level
    is eqs. 5-7 over every metric the bids carry (exactly the paper's numbers), so bids
    without a deadline or with other metrics still take part; the penalties come on top.
    """

    def __init__(
        self,
        between: Callable[[Sequence[str]], FloatArray],
        config: PlusConfig = PlusConfig(),
    ) -> None:
        self.between = between
        self.config = config

    def __call__(self, arrays: BidArrays, now: float) -> tuple[FloatArray, dict[str, FloatArray]]:
        levels, parts = auction_levels(arrays, now)
        n = len(arrays)
        if n == 0:
            return levels, parts
        matrix = np.asarray(self.between(list(arrays.behaviors)), dtype=np.float64)
        if matrix.shape != (n, n):
            raise ValueError(
                f"plus bidding: between() gave a {matrix.shape} matrix for {n} bidders"
            )
        matrix = np.where(np.isnan(matrix), math.inf, matrix)
        extra = penalties(now, arrays.time_left, arrays.deadline, matrix, self.config)
        out = dict(parts)
        out.update({f"plus:{k}": v for k, v in extra.items()})
        return combine(levels, extra), out
