"""ABBRA-plus's reference plan: the auction imagining its own next rounds.

The ``plan`` penalty counts the deadlines the plan would miss if a bid's task went first
(:func:`plan_violations`, ``O(n * plan)``). :class:`PlusPlanner` keeps the plan: newcomers
are inserted where they cost no deadline (:func:`insert`); when that fails (and at first)
the auction is rolled out forward (:func:`rollout`) with a small portfolio of settings and
the rollout missing fewest deadlines, then travelling least, is kept; each round's winner
goes first. The state is plain data, so a round can be decided again from a record.
:func:`predict_schedule` rolls a robot's own auction forward (a fleet's allocation).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt

from app.arbiter.column_auction import BoolArray, FloatArray
from app.plus.levels import (
    EPS,
    UNREACHABLE_S,
    PlusConfig,
    base_levels,
    combine,
    penalties,
    plus_levels,
)

#: Penalty per deadline the reference plan would miss if this bid's task went first.
PLAN_WEIGHT = 1e6
#: The look-ahead settings the plan is rolled out with; the best rollout is kept.
PORTFOLIO = tuple(
    PlusConfig(chain=c, horizon_scale=h) for c in (2, 3, 4, 5) for h in (1.0, 0.7, 1.4)
)


@dataclass(frozen=True, slots=True)
class Rollout:
    """Bid indices in the order the imagined auctions serve them (reached at ``arrivals``)
    and drop them as late (``dropped``)."""

    order: list[int]
    missed: int
    travel: float
    arrivals: list[float] = field(default_factory=list)
    dropped: list[int] = field(default_factory=list)


def rollout(
    now: float,
    time_left: FloatArray,
    deadline: FloatArray,
    between: FloatArray,
    start: float,
    config: PlusConfig,
    *,
    plus: bool = True,
    droppable: BoolArray | None = None,
) -> Rollout:
    """Run the auction forward in imagination: serve the winner, drop what is late, bid again
    from there. ``plus``: plus levels, else eqs. 5-7; ``droppable``: default all."""
    n = len(time_left)
    dl = np.where(np.isnan(deadline), np.inf, deadline)
    drop_dl = dl if droppable is None else np.where(droppable, dl, np.inf)
    left = np.ones(n, dtype=bool)
    t = now
    times = time_left
    order: list[int] = []
    arrivals: list[float] = []
    dropped: list[int] = []
    travel = 0.0
    while True:
        late = left & (t + times > drop_dl + EPS)
        dropped.extend(np.flatnonzero(late).tolist())
        left &= ~late
        idx = np.flatnonzero(left)
        if len(idx) == 0:
            return Rollout(order, len(dropped), travel, arrivals, dropped)
        d = times[idx]
        if plus:
            levels, _ = plus_levels(t, d, dl[idx], d, between[np.ix_(idx, idx)], start, config)
        else:
            levels = base_levels(t, d, dl[idx], d, start, config.horizon_scale)
        w = int(idx[int(np.argmax(levels))])
        t += float(times[w])
        travel += float(times[w])
        order.append(w)
        arrivals.append(t)
        left[w] = False
        times = between[w]


@dataclass(frozen=True, slots=True)
class Schedule:
    """A robot's predicted service of its open tasks: the order, when each is reached (the
    clock of ``now``), the tasks it would drop as late, the travel."""

    order: list[str]
    arrival: dict[str, float]
    missed: list[str]
    travel_s: float


def predict_schedule(
    now: float,
    tasks: Sequence[str],
    time_left: npt.ArrayLike,
    deadline: npt.ArrayLike,
    between: npt.ArrayLike,
    *,
    start: float | None = None,
    rule: str = "paper",
    config: PlusConfig | None = None,
    droppable: npt.ArrayLike | None = None,
) -> Schedule:
    """When one robot serves each of its open ``tasks``: its own auction rolled out (pure).

    ``time_left[i]``: seconds from the robot to task ``i``'s goal; ``deadline[i]`` (NaN:
    none); ``between[i, j]``: seconds from goal ``i`` to goal ``j`` (inf: unreachable);
    ``start``: eq. 7's ``EarliestST`` (default ``now``); ``rule``: ``"paper"`` or ``"plus"``
    (penalties, no plan); ``droppable[i]`` (default all): the drop policy may end task ``i``.
    Each imagined round bids the travel time as ``distance`` and ``time_left``.
    """
    if rule not in ("paper", "plus"):
        raise ValueError(f"rule: {rule!r} is not 'paper' or 'plus'")
    tl = np.asarray(time_left, dtype=np.float64)
    dl = np.asarray(deadline, dtype=np.float64)
    m = np.asarray(between, dtype=np.float64)
    n = len(tasks)
    if tl.shape != (n,) or dl.shape != (n,) or m.shape != (n, n):
        raise ValueError(
            f"predict_schedule: {n} tasks need time_left ({n},), deadline ({n},) and "
            f"between ({n}, {n}); got {tl.shape}, {dl.shape}, {m.shape}"
        )
    tl = np.where(np.isfinite(tl), tl, UNREACHABLE_S)
    m = np.where(np.isfinite(m), m, UNREACHABLE_S)
    drop = None if droppable is None else np.asarray(droppable, dtype=bool).reshape(n)
    r = rollout(
        now, tl, dl, m, now if start is None else start, config or PlusConfig(),
        plus=rule == "plus", droppable=drop,
    )  # fmt: skip
    ids = list(tasks)
    return Schedule(
        order=[ids[i] for i in r.order],
        arrival={ids[i]: t for i, t in zip(r.order, r.arrivals, strict=True)},
        missed=[ids[i] for i in r.dropped],
        travel_s=r.travel,
    )


def plan_violations(
    now: float,
    time_left: FloatArray,
    deadline: FloatArray,
    between: FloatArray,
    plan: Sequence[int],
) -> FloatArray:
    """For every bid ``a``: deadlines missed along ``[a] + (plan without a)``; moving ``a``
    to the front shifts the stops before its old place by one amount, those after by another."""
    n = len(time_left)
    dl = np.where(np.isnan(deadline), np.inf, deadline)
    own = (now + time_left > dl + EPS).astype(np.float64)
    if not plan:
        return own
    p = np.asarray(plan, dtype=np.int64)
    size = len(p)
    links = between[p[:-1], p[1:]]
    cum = np.concatenate([[0.0], np.cumsum(links)])  # travel from p[0] to p[j]
    pos = np.full(n, -1, dtype=np.int64)
    pos[p] = np.arange(size)
    # removing p[j] from the plan changes the travel of everything after it by gap[j]
    gap = np.zeros(size)
    if size > 2:
        gap[1:-1] = between[p[:-2], p[2:]] - links[:-1] - links[1:]
    first = p[0]
    shift = now + time_left + between[:, first]  # arrival at p[0] via a
    arrive = shift[:, None] + cum[None, :]
    cols = np.arange(size)[None, :]
    where = pos[:, None]
    in_plan = where >= 0
    safe_gap = gap[np.maximum(pos, 0)]
    after = in_plan & (cols > where)
    arrive = arrive + np.where(after, safe_gap[:, None], 0.0)
    # a == p[0]: the plan as it is (arrival at p[0] is now + time_left)
    is_first = pos == 0
    arrive[is_first] = (now + time_left[first] + cum)[None, :]
    late = arrive > dl[p][None, :] + EPS
    late &= ~(in_plan & (cols == where))  # a itself is counted by ``own``
    if is_first.any():
        late[is_first, 0] = False
    return own + late.sum(axis=1)


class PlusPlanner:
    """Plus bidding with a reference plan kept between rounds (the state is plain data).

    Each bid's level is the plus level minus ``PLAN_WEIGHT`` per deadline the plan would miss
    with that bid first. Bids are keys (behavior ids, node numbers), so the plan survives
    rounds whose bidders differ. ``rollouts_per_round``: ``None`` runs a re-plan's rollouts
    at once (one slow round), ``1`` spreads them over the next rounds (anytime).
    """

    def __init__(
        self,
        config: PlusConfig | None = None,
        portfolio: Sequence[PlusConfig] = PORTFOLIO,
        *,
        rollouts_per_round: int | None = None,
    ) -> None:
        if rollouts_per_round is not None and rollouts_per_round < 1:
            raise ValueError(f"rollouts_per_round is {rollouts_per_round!r}; use None or >= 1")
        self.config = config or PlusConfig()
        self.portfolio = tuple(portfolio)
        self.rollouts_per_round = rollouts_per_round
        self.plan: list[object] = []
        self.known: set[object] = set()
        self.replans = 0
        self._todo: list[PlusConfig] = []

    def state(self, keys: Sequence[object] | None = None) -> dict[str, Any]:
        """The planner as plain values (``keys``: only what a round over them reads)."""
        known = self.known if keys is None else [k for k in keys if k in self.known]
        return {
            "plan": list(self.plan),
            "known": list(known),
            "todo": [c.to_list() for c in self._todo],
            "replans": self.replans,
            "portfolio": [c.to_list() for c in self.portfolio],
            "rollouts_per_round": self.rollouts_per_round,
        }

    @classmethod
    def from_state(cls, config: PlusConfig, state: Mapping[str, Any]) -> PlusPlanner:
        planner = cls(
            config,
            [PlusConfig.from_list(c) for c in state["portfolio"]],
            rollouts_per_round=state["rollouts_per_round"],
        )
        planner.adopt(state)
        return planner

    def adopt(self, state: Mapping[str, Any]) -> None:
        """Take the plan a round ended with."""
        self.plan = list(state["plan"])
        self.known.update(state["known"])
        self._todo = [PlusConfig.from_list(c) for c in state["todo"]]
        self.replans = int(state["replans"])

    def levels(
        self,
        keys: Sequence[object],
        now: float,
        base: FloatArray,
        time_left: FloatArray,
        deadline: FloatArray,
        between: FloatArray,
        start: float,
    ) -> tuple[FloatArray, dict[str, FloatArray]]:
        index = {k: i for i, k in enumerate(keys)}
        plan = [index[k] for k in self.plan if k in index]
        new = [i for i, k in enumerate(keys) if k not in self.known]
        if new:
            plan = self._update(plan, new, now, time_left, deadline, between)
            self.known.update(keys)
        if self._todo:
            plan = self._roll(plan, now, time_left, deadline, between, start)
        parts = penalties(now, time_left, deadline, between, self.config)
        parts["plan"] = plan_violations(now, time_left, deadline, between, plan)
        levels = combine(base, parts) - PLAN_WEIGHT * parts["plan"]
        if len(levels):
            w = int(np.argmax(levels))  # the winner goes first in the plan from now on
            plan = [w] + [i for i in plan if i != w]
        self.plan = [keys[i] for i in plan]
        return levels, parts

    def _update(
        self,
        plan: list[int],
        new: list[int],
        now: float,
        time_left: FloatArray,
        deadline: FloatArray,
        between: FloatArray,
    ) -> list[int]:
        dl = np.where(np.isnan(deadline), np.inf, deadline)
        ok = bool(plan)  # a first plan is always rolled out too
        for x in sorted(new, key=lambda i: dl[i]):
            plan, added = insert(now, time_left, dl, between, plan, x)
            ok = ok and added == 0
        if not ok:
            self.replans += 1
            self._todo = list(self.portfolio)
        return plan

    def _roll(
        self,
        plan: list[int],
        now: float,
        time_left: FloatArray,
        deadline: FloatArray,
        between: FloatArray,
        start: float,
    ) -> list[int]:
        budget = len(self._todo) if self.rollouts_per_round is None else self.rollouts_per_round
        missed, travel = _score(now, time_left, deadline, between, plan)
        best = ((missed + len(time_left) - len(plan), travel), plan)  # unplanned count as missed
        for cfg in self._todo[:budget]:
            r = rollout(now, time_left, deadline, between, start, cfg)
            score = (r.missed + 0.0, r.travel)
            if score < best[0]:
                best = (score, r.order)
        del self._todo[:budget]
        return best[1]


def insert(
    now: float,
    time_left: FloatArray,
    dl: FloatArray,
    between: FloatArray,
    plan: list[int],
    x: int,
) -> tuple[list[int], int]:
    """``plan`` with ``x`` where it adds the fewest late arrivals (then the least travel),
    and how many it adds."""
    if not plan:
        return [x], int(now + time_left[x] > dl[x] + EPS)
    p = np.asarray(plan, dtype=np.int64)
    size = len(p)
    legs = np.concatenate([[time_left[p[0]]], between[p[:-1], p[1:]]])
    arrive = now + np.cumsum(legs)  # along the plan as it is
    late_now = arrive > dl[p] + EPS
    before_t = np.concatenate([[now], arrive])  # time leaving the previous stop, per slot q
    to_x = np.concatenate([[time_left[x]], between[p, x]])  # previous stop -> x, per slot
    at_x = before_t + to_x  # (size + 1,)
    from_x = np.concatenate([between[x, p], [0.0]])
    old_leg = np.concatenate([legs, [0.0]])
    delay = to_x + from_x - old_leg  # how much later everything from slot q on arrives
    delay[-1] = 0.0
    cols = np.arange(size)[None, :]
    slots = np.arange(size + 1)[:, None]
    shifted = arrive[None, :] + np.where(cols >= slots, delay[:, None], 0.0)
    late = (shifted > dl[p][None, :] + EPS).sum(axis=1) - late_now.sum()
    added = late + (at_x > dl[x] + EPS)
    cost = delay.copy()
    cost[-1] = to_x[-1]
    q = int(np.lexsort((cost, added))[0])
    return [*plan[:q], x, *plan[q:]], int(added[q])


def _score(
    now: float, time_left: FloatArray, deadline: FloatArray, between: FloatArray, plan: list[int]
) -> tuple[float, float]:
    """(deadlines missed, travel) when serving ``plan`` in order, skipping late tasks."""
    dl = np.where(np.isnan(deadline), np.inf, deadline)
    t = now
    travel = 0.0
    missed = 0.0
    cur: int | None = None
    for j in plan:
        step = float(time_left[j] if cur is None else between[cur, j])
        if t + step > dl[j] + EPS:
            missed += 1
            continue
        t += step
        travel += step
        cur = j
    return missed, travel
