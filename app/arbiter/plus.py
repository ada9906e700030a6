"""ABBRA-plus: the paper's auction with a temporal term that looks ahead.

The paper's activation level (eqs. 5-7) rates each bid on its own: how close, how urgent.
It cannot see that serving task ``a`` first makes another task's deadline impossible, and
on the TSPTW benchmarks that is where its missed deadlines come from. ABBRA-plus keeps the
auction (every cycle, every bid gets a level, the highest wins) and subtracts penalties
that look ahead from each bid, using the travel times *between* task locations:

* ``kill``: how many other tasks, reachable in time now, could no longer be reached by
  their deadlines if the robot served this bid's task first
  (``now + time_left[a] + between[a, b] > deadline[b]``);
* ``chain``: how many of the ``chain`` earliest-deadline tasks would be missed when served
  in deadline order after this bid's task (a short earliest-deadline-first look-ahead);
* ``plan``: how many deadlines the *reference plan* would miss if this bid's task went
  first (an insertion-feasibility check, ``O(n * plan)``). The plan is the auction's own
  imagined future (:class:`PlusPlanner`): new tasks are inserted where they cost no
  deadline; when that fails (and for the first plan) the auction is rolled out forward
  (:func:`rollout`) with a small portfolio of look-ahead settings and the rollout that
  misses fewest deadlines, then travels least, is kept. After each round the winner goes
  first in the plan, so the plan never gets worse by following the auction.

``level = paper level - PLAN_WEIGHT * plan - KILL_WEIGHT * kill - CHAIN_WEIGHT * chain - ...``:
the penalties are whole counts, so a bid that dooms fewer tasks always wins, and the
paper's level (distance and urgency, in ``[0, 1]``) decides among equally safe bids.

Everything is pure numpy on columns (state between rounds is plain data in the planner):
:func:`plus_levels` for arrays, and :class:`PlusRule`, the
:attr:`app.arbiter.mutex.Mutex.rule` hook that makes a mutex bid this way
(``TaskSpec.bidding == "plus"``). A round costs ``O(n^2)`` for ``n`` bidders (about half a
millisecond for 100); a re-plan costs a few rollouts of ``O(n^3)`` and happens only when
new tasks do not fit the plan.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from app.arbiter.columns import BidArrays, FloatArray, auction_levels

if TYPE_CHECKING:
    from app.arbiter.arbiter import Arbiter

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
    """The look-ahead counts ``kill`` and ``chain`` for every bid (see module doc).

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
    With ``plan`` (default) the rule keeps a :class:`PlusPlanner` between rounds.

    ``applies(behavior_id)``, when given, selects the bids that bid the plus way (tasks
    with ``TaskSpec.bidding == "plus"``); the others keep their paper level but still count
    as tasks a plus bid must not doom. ``rollouts_per_round`` defaults to 1 here (a service
    loop must not stall on a re-plan; see :class:`PlusPlanner`).
    """

    def __init__(
        self,
        between: Callable[[Sequence[str]], FloatArray],
        config: PlusConfig | None = None,
        *,
        plan: bool = True,
        applies: Callable[[str], bool] | None = None,
        rollouts_per_round: int | None = 1,
    ) -> None:
        self.between = between
        self.config = config or PlusConfig()
        self.planner = (
            PlusPlanner(self.config, rollouts_per_round=rollouts_per_round) if plan else None
        )
        self.applies = applies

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
        # Only bids with a deadline and a finite estimate take part in the look-ahead; the
        # others (standing behaviors, unknown locations) keep their paper level.
        tl_all, dl_all = arrays.time_left, arrays.deadline
        rows = np.flatnonzero(~np.isnan(dl_all) & np.isfinite(tl_all))
        out = dict(parts)
        plus = levels.copy()
        if len(rows):
            sub = matrix[np.ix_(rows, rows)]
            sub = np.where(np.isfinite(sub), sub, UNREACHABLE_S)
            tl, dl, base = tl_all[rows], dl_all[rows], levels[rows]
            if self.planner is None:
                extra = penalties(now, tl, dl, sub, self.config)
                plus[rows] = combine(base, extra)
            else:
                starts = np.where(np.isnan(arrays.start), now, arrays.start)[rows]
                keys = [arrays.behaviors[int(i)] for i in rows]
                got, extra = self.planner.levels(keys, now, base, tl, dl, sub, float(starts.min()))
                plus[rows] = got
            for k, v in extra.items():
                col = np.full(n, np.nan)
                col[rows] = v
                out[f"plus:{k}"] = col
        if self.applies is not None:
            mask = np.array([self.applies(b) for b in arrays.behaviors], dtype=bool)
            plus = np.where(mask, plus, levels)
        return plus, out


def install(
    arbiter: Arbiter,
    between: Callable[[Sequence[str]], FloatArray],
    *,
    resource: str = "drive",
    applies: Callable[[str], bool] | None = None,
    config: PlusConfig | None = None,
    rollouts_per_round: int | None = 1,
) -> PlusRule:
    """Make ``arbiter``'s ``resource`` mutex bid the plus way; returns the rule."""
    rule = PlusRule(between, config, applies=applies, rollouts_per_round=rollouts_per_round)
    arbiter.mutexes[resource].rule = rule
    return rule


# --------------------------------------------------------------------------------------
# The reference plan: the auction imagining its own next cycles.
# --------------------------------------------------------------------------------------

#: Penalty per deadline the reference plan would miss if this bid's task went first.
PLAN_WEIGHT = 1e6
#: The look-ahead settings the plan is rolled out with; the best rollout is kept.
PORTFOLIO = tuple(
    PlusConfig(chain=c, horizon_scale=h) for c in (2, 3, 4, 5) for h in (1.0, 0.7, 1.4)
)


@dataclass(frozen=True, slots=True)
class Rollout:
    order: list[int]
    """Bid indices in the order the imagined auctions serve them."""
    missed: int
    travel: float


def rollout(
    now: float,
    time_left: FloatArray,
    deadline: FloatArray,
    between: FloatArray,
    start: float,
    config: PlusConfig,
) -> Rollout:
    """Run the plus auction forward in imagination: serve the winner, drop what is late,
    bid again from there, until nothing is left."""
    n = len(time_left)
    dl = np.where(np.isnan(deadline), np.inf, deadline)
    left = np.ones(n, dtype=bool)
    t = now
    times = time_left
    order: list[int] = []
    missed = 0
    travel = 0.0
    while True:
        late = left & (t + times > dl + EPS)
        missed += int(late.sum())
        left &= ~late
        idx = np.flatnonzero(left)
        if len(idx) == 0:
            return Rollout(order, missed, travel)
        d = times[idx]
        levels, _ = plus_levels(t, d, dl[idx], d, between[np.ix_(idx, idx)], start, config)
        w = int(idx[int(np.argmax(levels))])
        t += float(times[w])
        travel += float(times[w])
        order.append(w)
        left[w] = False
        times = between[w]


def plan_violations(
    now: float,
    time_left: FloatArray,
    deadline: FloatArray,
    between: FloatArray,
    plan: Sequence[int],
) -> FloatArray:
    """For every bid ``a``: deadlines missed along ``[a] + (plan without a)``.

    ``O(n * len(plan))``: the plan's cumulative travel is shared, moving ``a`` to the front
    shifts the tasks before its old place by one amount and those after by another.
    """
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
    """Plus bidding with a reference plan kept between rounds (pure: state is data).

    Each round every bid gets the plus level minus ``PLAN_WEIGHT`` per deadline the plan
    would miss if that bid's task were served first (:func:`plan_violations`). The plan is
    the auction's own imagined future: when bids appear that the plan does not know, it is
    rolled out again (:func:`rollout`) with each setting of ``portfolio`` and the rollout
    that misses fewest deadlines (then travels least) is kept, unless the old plan with
    the newcomers appended is as good. After a round the winner moves to the front.

    Bids are identified by keys (behavior ids or node numbers) so the plan survives
    rounds whose bidder sets differ.

    ``rollouts_per_round`` bounds the work of one round: ``None`` runs every rollout of a
    re-plan at once (the best plan soonest, one slow round); ``1`` spreads them over the
    next rounds (anytime: the insertion plan first, a better rollout as soon as it is
    found), which keeps every round of a service loop short.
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
        """Levels for one round given the paper's ``base`` levels; updates the plan."""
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
        """Newcomers join the plan where they cost no deadline; else a re-plan is queued."""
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
        """Run queued rollouts (all, or ``rollouts_per_round``); keep the best plan."""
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
    """``plan`` with ``x`` at the place that adds the fewest late arrivals (then the least
    travel), and how many it adds. ``O(len(plan)^2)`` array work."""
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
