"""The fleet's task allocation: each robot's predicted schedule, its bids, the award and the
re-auction. Pure (no I/O, no clock, no asyncio): time comes in as ``now``, travel times
through a :data:`~app.fleet.routes.Travel` function. The fleet service (NATS) and
``abbra bench fleet`` run exactly this code.

API (see also ``notes/fleet-allocation.md``):

* :class:`Task` (id, point, deadline = latest arrival, service seconds) and
  :class:`RobotPlan` (robot id, the point and time it is next free, its open stops in
  order, ``home`` for the return leg): plain frozen data, what an agent holds.
* :func:`predict` → :class:`Schedule`: the rollout of the robot's plan (arrival, ``eta`` =
  predicted completion, slack and lateness per stop, travel). :meth:`Schedule.eta` is the
  live ETA the API shows.
* :func:`bid` → :class:`Bid`: the robot's offer for a new task: predicted completion and
  marginal travel of the cheapest place that keeps every on-time task on time;
  ``feasible=False`` if it would miss its own deadline or make another task miss. With
  ``deep=True`` an infeasible insertion is retried with ABBRA-plus's own rollouts of the
  whole plan (:func:`app.arbiter.plus.rollout`), which may reorder it.
* :func:`award` picks the best bid under an :class:`AwardRule` (marginal travel plus a
  price on lost slack: lateness risk); :func:`assign` gives the winner's new plan (the bid's
  order, then :func:`app.fleet.routes.improve` on the receiving robot's route).
* :func:`auction` allocates a batch (a sequential single-item auction: every round all
  robots bid on every open task, the task with the largest regret is awarded first).
* :func:`lost_robot` and :func:`predicted_misses` + :func:`reauction` handle re-auction
  (a robot lost; a task predicted to miss); :func:`rebalance` moves tasks between robots
  when that saves travel without making anything late.
* :func:`replan` is what the fleet does between requests (after each batch's awards):
  :func:`rebalance`, then neighbourhood re-auctions (ruin and recreate through
  :func:`auction`) that place waiting tasks first and then lower travel plus a price on
  each task's waiting; :data:`ONLINE` / :data:`OFFLINE` are the measured settings.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

from app.fleet.exchange import eject, plan_cost, reauction_neighbourhood, rebalance
from app.fleet.routes import INF, Travel, euclidean
from app.fleet.schedule import (
    Bid,
    Prepared,
    RobotPlan,
    Schedule,
    Stop,
    Task,
    assign,
    bid,
    predict,
    prepare,
)

__all__ = [
    "OFFLINE",
    "ONLINE",
    "AuctionResult",
    "AwardRule",
    "Bid",
    "Replan",
    "RobotPlan",
    "Schedule",
    "Stop",
    "Task",
    "assign",
    "auction",
    "award",
    "bid",
    "euclidean",
    "lost_robot",
    "plan_cost",
    "predict",
    "predicted_misses",
    "reauction",
    "reauction_neighbourhood",
    "rebalance",
    "replan",
    "score",
]


@dataclass(frozen=True, slots=True)
class AwardRule:
    """How the fleet compares feasible bids: ``score = marginal_travel + risk_weight *
    max(0, slack_target - min_slack) + eta_weight * (eta - now)``; lowest wins.

    The risk term prices lateness risk: a bid that leaves the robot's schedule with less
    than ``slack_target`` seconds of slack on some task pays for the shortfall, so a
    slightly longer detour on a relaxed robot beats a cheap one that leaves no room for a
    delay. Defaults (marginal travel alone) are the measured offline rule; tasks arriving over
    time use :data:`ONLINE`'s (``eta_weight=0.2``; ``RESULTS.md``, fleet benchmark)."""

    risk_weight: float = 0.0
    slack_target: float = 0.0
    eta_weight: float = 0.0
    regret: bool = True
    """Batches: award the task whose best bid beats its second best by most, first."""


def score(b: Bid, rule: AwardRule, now: float) -> float:
    """The award score of a bid (lower is better; ``inf`` when infeasible)."""
    if not b.feasible:
        return INF
    risk = max(0.0, rule.slack_target - b.min_slack) if rule.risk_weight else 0.0
    return b.marginal_travel + rule.risk_weight * risk + rule.eta_weight * (b.eta - now)


def award(bids: Iterable[Bid], rule: AwardRule, now: float) -> Bid | None:
    """The winning bid (lowest score; ties go to the robot with the earlier eta), or
    ``None`` when no bid is feasible."""
    best: tuple[float, float, str] | None = None
    win: Bid | None = None
    for b in bids:
        if not b.feasible:
            continue
        key = (score(b, rule, now), b.eta, b.robot)
        if best is None or key < best:
            best, win = key, b
    return win


@dataclass
class AuctionResult:
    plans: dict[str, RobotPlan]
    awarded: list[tuple[str, str]] = field(default_factory=list)
    """``(task id, robot id)`` in the order they were awarded."""
    unplaced: list[str] = field(default_factory=list)
    """Tasks no robot could take without a miss (predicted to miss wherever they go)."""


def auction(
    plans: Mapping[str, RobotPlan],
    new: Sequence[Task],
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    rule: AwardRule = AwardRule(),
    *,
    local: bool = True,
    deep: bool = True,
    on_award: Callable[[str, str], None] | None = None,
) -> AuctionResult:
    """Allocate ``new`` tasks over the robots (``tasks`` holds every open task, the new
    ones included). One round per award: every robot bids on every unplaced task (only the
    robot that just won re-bids; the others' bids still hold), the task with the largest
    regret (best bid's score minus the second best; one feasible bid: infinite) is awarded
    first (``rule.regret``; else the tasks go in the order given). Tasks no robot can
    take are retried with ``deep`` bids (ABBRA-plus rollouts), then left unplaced.
    ``on_award(task, robot)`` is called after each award (the benchmark times rounds)."""
    out = dict(plans)
    res = AuctionResult(out)
    left = list(new)
    # per robot: {task id: (score, bid)} of its current plan (dropped when the plan changes)
    cache: dict[str, dict[str, tuple[float, Bid]]] = {rid: {} for rid in out}
    prep: dict[str, Prepared] = {}
    while left:
        pick: tuple[float, int, Bid] | None = None
        for i, task in enumerate(left if rule.regret else left[:1]):
            # the best two feasible bids by (score, eta, robot): the winner and the regret
            k1: tuple[float, float, str] | None = None
            b1: Bid | None = None
            s2 = INF
            for rid, plan in out.items():
                mine = cache[rid]
                got = mine.get(task.id)
                if got is None:
                    pre = prep.get(rid)
                    if pre is None:
                        pre = prep[rid] = prepare(plan, tasks, now, travel)
                    b = bid(plan, task, tasks, now, travel, prepared=pre)
                    got = mine[task.id] = (score(b, rule, now), b)
                sc, b = got
                if not b.feasible:
                    continue
                key = (sc, b.eta, b.robot)
                if k1 is None or key < k1:
                    if k1 is not None:
                        s2 = k1[0]
                    k1, b1 = key, b
                elif sc < s2:
                    s2 = sc
            if k1 is None or b1 is None:
                continue
            regret = s2 - k1[0]
            if pick is None or regret > pick[0] + 1e-9:
                pick = (regret, i, b1)
        if pick is None:
            # nothing fits by insertion: make room (ejection), else deep bids (whole-plan
            # ABBRA-plus rollouts), one task at a time
            task = left.pop(0)
            room = eject(out, task, tasks, now, travel) if deep else None
            if room is not None:
                changed = [r for r in room if room[r] is not out[r]]
                out.update(room)
                holder = next(r for r in changed if task.id in room[r].stops)
                _awarded(res, task.id, holder, on_award)
                for r in changed:
                    cache[r] = {}
                    prep.pop(r, None)
                continue
            won = award(
                (bid(p, task, tasks, now, travel, deep=deep) for p in out.values()), rule, now
            )
            if won is None:
                res.unplaced.append(task.id)
                continue
        else:
            won = pick[2]
            task = left.pop(pick[1])
        out[won.robot] = assign(out[won.robot], won, tasks, now, travel, local=local)
        _awarded(res, task.id, won.robot, on_award)
        cache[won.robot] = {}
        prep.pop(won.robot, None)
    return res


def _awarded(
    res: AuctionResult, task: str, robot: str, on_award: Callable[[str, str], None] | None
) -> None:
    res.awarded.append((task, robot))
    if on_award is not None:
        on_award(task, robot)


def predicted_misses(
    plans: Mapping[str, RobotPlan], tasks: Mapping[str, Task], now: float, travel: Travel
) -> list[str]:
    """Open tasks whose predicted arrival is after their deadline (re-auction candidates)."""
    out: list[str] = []
    for plan in plans.values():
        out.extend(predict(plan, tasks, now, travel).late)
    return out


def reauction(
    plans: Mapping[str, RobotPlan],
    task_ids: Sequence[str],
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    rule: AwardRule = AwardRule(),
) -> AuctionResult:
    """Take ``task_ids`` off whatever robot holds them and auction them again (a task no
    robot can fit goes back where it was: it is still predicted late, but it has a robot)."""
    pulled = set(task_ids)
    held = {t: rid for rid, p in plans.items() for t in p.stops if t in pulled}
    stripped = {
        rid: replace(p, stops=tuple(t for t in p.stops if t not in pulled))
        for rid, p in plans.items()
    }
    res = auction(stripped, [tasks[t] for t in task_ids if t in held], tasks, now, travel, rule)
    for t in list(res.unplaced):
        rid = held[t]
        p = res.plans[rid]
        res.plans[rid] = replace(p, stops=(*p.stops, t))
    return res


def lost_robot(
    plans: Mapping[str, RobotPlan],
    lost: str,
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    rule: AwardRule = AwardRule(),
) -> AuctionResult:
    """Re-auction a lost robot's open tasks among the others (``unplaced``: no one fits)."""
    gone = plans[lost]
    rest = {rid: p for rid, p in plans.items() if rid != lost}
    order = sorted(gone.stops, key=lambda t: tasks[t].deadline)
    return auction(rest, [tasks[t] for t in order], tasks, now, travel, rule)


@dataclass(frozen=True, slots=True)
class Replan:
    """How the fleet re-plans between requests (:func:`replan`). Iteration-counted, not
    timed: the same plans, seed and settings give the same result on any machine."""

    exchange: bool = True
    """:func:`rebalance` first (relocate, 2-opt*, emptying light routes)."""
    iterations: int = 20
    """Neighbourhood re-auctions per call."""
    per_task: int = 0
    """More re-auctions per task in the batch (an offline batch of 100: 300)."""
    eta_weight: float = 0.05
    """Price of each task's waiting, in travel seconds per second of arrival
    (:func:`~app.fleet.exchange.plan_cost`)."""
    near: int | None = None
    """Bidders per re-auction beyond the holders (``None``: every robot)."""
    rule: AwardRule = AwardRule()
    """The award rule of the requests' auctions and of the re-auctions' recreate."""
    retry_iterations: int = 0
    """Re-auctions when a robot comes free while tasks wait (no new request)."""
    keep_held: bool = True
    """A task a robot holds gives way only to two waiting ones (never swapped for one that
    costs less: what the robot accepted stays accepted unless that serves more)."""


#: Tasks arriving over time (measured: RESULTS.md, fleet allocation, online): 20
#: re-auctions per request batch and 10 whenever a robot comes free while tasks wait; the
#: awards and the re-auctions price waiting (0.2 and 0.05 s of travel per second of
#: arrival), so robots serve sooner and stay spread where the next requests come from.
ONLINE = Replan(rule=AwardRule(eta_weight=0.2), retry_iterations=10)
#: Every task known at once: travel alone, 3 re-auctions per task of the batch; nothing is
#: promised yet, so a held task may swap with a waiting one that costs less.
OFFLINE = Replan(iterations=0, per_task=3, eta_weight=0.0, keep_held=False)


def replan(
    plans: Mapping[str, RobotPlan],
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    *,
    unplaced: Sequence[str] = (),
    batch: int = 1,
    settings: Replan = ONLINE,
    seed: int = 0,
) -> tuple[dict[str, RobotPlan], list[str]]:
    """Improve the open (not yet started) stops of every robot after a batch of ``batch``
    requests: moves that keep every on-time task on time and either place one more of
    the ``unplaced`` tasks (a held task may give way only for two) or cost less (travel
    plus the waiting price). Returns the plans and the tasks still unplaced."""
    out = dict(plans)
    if settings.exchange:
        out, _ = rebalance(out, tasks, now, travel)
    its = settings.iterations + settings.per_task * batch
    if not its:
        return out, list(unplaced)
    return reauction_neighbourhood(
        out,
        tasks,
        now,
        travel,
        unplaced=unplaced,
        iterations=its,
        seed=seed,
        tidy=False,
        eta_weight=settings.eta_weight,
        near=settings.near,
        rule=settings.rule,
        keep_held=settings.keep_held,
    )
