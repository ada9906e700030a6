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
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass, field, replace

from app.fleet.routes import (
    EPS,
    INF,
    Point,
    Travel,
    Visit,
    arrivals,
    best_insertion,
    euclidean,
    improve,
    route_travel,
)

__all__ = [
    "AuctionResult",
    "AwardRule",
    "Bid",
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
    "predict",
    "predicted_misses",
    "reauction",
    "rebalance",
    "score",
]


@dataclass(frozen=True, slots=True)
class Task:
    """A task to place: a visit to ``point`` reached by ``deadline`` (``inf``: none),
    taking ``service`` seconds there."""

    id: str
    point: Point
    deadline: float = INF
    service: float = 0.0

    @property
    def visit(self) -> Visit:
        return Visit(self.point, self.deadline, self.service)


@dataclass(frozen=True, slots=True)
class RobotPlan:
    """What one robot intends: free at ``point`` at ``free_at`` (after the task it is doing
    now, which is not in ``stops``), then ``stops`` in order; ``home`` closes the route for
    the travel figure (``None``: an open route)."""

    robot: str
    point: Point
    free_at: float
    stops: tuple[str, ...] = ()
    home: Point | None = None

    def start(self, now: float) -> float:
        """When the robot can leave ``point``: it cannot leave in the past."""
        return max(self.free_at, now)


@dataclass(frozen=True, slots=True)
class Stop:
    task: str
    arrive: float
    eta: float
    """Predicted completion: arrival plus service."""
    slack: float
    """Deadline minus arrival (negative: predicted late)."""

    @property
    def late(self) -> bool:
        return self.slack < -EPS


@dataclass(frozen=True, slots=True)
class Schedule:
    robot: str
    stops: tuple[Stop, ...]
    travel: float
    """From the robot's free point through every stop (and home)."""

    def eta(self) -> dict[str, float]:
        """``{task id: predicted completion}``: the live ETA of every open task."""
        return {s.task: s.eta for s in self.stops}

    @property
    def late(self) -> tuple[str, ...]:
        return tuple(s.task for s in self.stops if s.late)


def _visits(plan: RobotPlan, tasks: Mapping[str, Task]) -> list[Visit]:
    return [tasks[t].visit for t in plan.stops]


def predict(
    plan: RobotPlan, tasks: Mapping[str, Task], now: float, travel: Travel = math.dist
) -> Schedule:
    """The robot's predicted schedule: its stops served in plan order from its free point."""
    seq = _visits(plan, tasks)
    arr = arrivals(plan.point, plan.start(now), seq, travel)
    stops = tuple(
        Stop(t, a, a + v.service, v.deadline - a)
        for t, a, v in zip(plan.stops, arr, seq, strict=True)
    )
    return Schedule(plan.robot, stops, route_travel(plan.point, seq, travel, plan.home))


@dataclass(frozen=True, slots=True)
class Bid:
    robot: str
    task: str
    feasible: bool
    eta: float = INF
    """Predicted completion of the task if awarded (``inf`` when infeasible)."""
    marginal_travel: float = INF
    """Travel added to the robot's route by taking the task."""
    min_slack: float = INF
    """Smallest deadline slack left on the robot's on-time tasks if awarded."""
    stops: tuple[str, ...] = ()
    """The robot's stop order with the task in it (what :func:`assign` starts from)."""
    busy: float = 0.0
    """Seconds from ``now`` until the robot is free of everything it already has."""


def bid(
    plan: RobotPlan,
    task: Task,
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    *,
    deep: bool = False,
) -> Bid:
    """The robot's bid for ``task`` given its plan (``tasks`` holds its open tasks)."""
    seq = _visits(plan, tasks)
    t0 = plan.start(now)
    arr = arrivals(plan.point, t0, seq, travel)
    busy = (arr[-1] + seq[-1].service if seq else t0) - now
    ins = best_insertion(plan.point, t0, seq, task.visit, travel, plan.home, arrive=arr)
    if ins is not None:
        stops = (*plan.stops[: ins.position], task.id, *plan.stops[ins.position :])
        return Bid(
            plan.robot,
            task.id,
            True,
            ins.arrive + task.service,
            ins.marginal_travel,
            ins.min_slack,
            stops,
            busy,
        )
    if deep and plan.stops:
        got = _rollout_bid(plan, task, tasks, now, travel)
        if got is not None:
            return replace(got, busy=busy)
    return Bid(plan.robot, task.id, False, busy=busy)


def _rollout_bid(
    plan: RobotPlan, task: Task, tasks: Mapping[str, Task], now: float, travel: Travel
) -> Bid | None:
    """ABBRA-plus's rollouts of the plan with ``task`` added: an order missing nothing."""
    from app.fleet.rollout import rollout_orders

    ids = (*plan.stops, task.id)
    allt = {**tasks, task.id: task}
    seq = [allt[t].visit for t in ids]
    t0 = plan.start(now)
    on_time = [
        a <= v.deadline + EPS
        for a, v in zip(arrivals(plan.point, t0, seq[:-1], travel), seq[:-1], strict=True)
    ]
    old = route_travel(plan.point, seq[:-1], travel, plan.home)
    for order in rollout_orders(plan.point, t0, seq, travel):
        cand = [seq[i] for i in order]
        arr = arrivals(plan.point, t0, cand, travel)
        ok = all(
            a <= v.deadline + EPS or (i < len(on_time) and not on_time[i])
            for i, a, v in zip(order, arr, cand, strict=True)
        )
        if ok and len(order) == len(seq):
            k = order.index(len(seq) - 1)
            slack = min(
                (v.deadline - a for a, v in zip(arr, cand, strict=True) if a <= v.deadline + EPS),
                default=INF,
            )
            marginal = route_travel(plan.point, cand, travel, plan.home) - old
            return Bid(
                plan.robot,
                task.id,
                True,
                arr[k] + task.service,
                marginal,
                slack,
                tuple(ids[i] for i in order),
            )
    return None


@dataclass(frozen=True, slots=True)
class AwardRule:
    """How the fleet compares feasible bids: ``score = marginal_travel + risk_weight *
    max(0, slack_target - min_slack) + eta_weight * (eta - now)``; lowest wins.

    The risk term prices lateness risk: a bid that leaves the robot's schedule with less
    than ``slack_target`` seconds of slack on some task pays for the shortfall, so a
    slightly longer detour on a relaxed robot beats a cheap one that leaves no room for a
    delay. Defaults are the measured ones (``RESULTS.md``, fleet benchmark)."""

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


def assign(
    plan: RobotPlan,
    won: Bid,
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    *,
    local: bool = True,
) -> RobotPlan:
    """The winner's new plan: the bid's order, improved locally (never making a task late)."""
    if won.robot != plan.robot:
        raise ValueError(f"bid of robot {won.robot!r} assigned to robot {plan.robot!r}")
    stops = won.stops
    if local and len(stops) > 1:
        seq = [tasks[t].visit for t in stops]
        order = improve(plan.point, plan.start(now), seq, travel, plan.home)
        stops = tuple(stops[i] for i in order)
    return replace(plan, stops=stops)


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
    cache: dict[tuple[str, str], Bid] = {}
    while left:
        pick: tuple[float, int, Bid] | None = None
        for i, task in enumerate(left if rule.regret else left[:1]):
            scores: list[tuple[float, Bid]] = []
            for rid, plan in out.items():
                b = cache.get((rid, task.id))
                if b is None:
                    b = bid(plan, task, tasks, now, travel)
                    cache[(rid, task.id)] = b
                if b.feasible:
                    scores.append((score(b, rule, now), b))
            if not scores:
                continue
            scores.sort(key=lambda sb: (sb[0], sb[1].eta, sb[1].robot))
            regret = INF if len(scores) == 1 else scores[1][0] - scores[0][0]
            if pick is None or regret > pick[0] + 1e-9:
                pick = (regret, i, scores[0][1])
        if pick is None:
            # nothing fits by insertion: deep bids (whole-plan rollouts), one task at a time
            task = left.pop(0)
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
        res.awarded.append((task.id, won.robot))
        if on_award is not None:
            on_award(task.id, won.robot)
        for key in [k for k in cache if k[0] == won.robot]:
            del cache[key]
    return res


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


def rebalance(
    plans: Mapping[str, RobotPlan],
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    *,
    max_moves: int = 1000,
) -> tuple[dict[str, RobotPlan], int]:
    """Move single tasks to another robot where that saves travel and keeps everything on
    time (re-auctioning a task its holder would gladly give away); returns the new plans and
    the number of moves."""
    out = dict(plans)
    moves = 0
    changed = True
    while changed and moves < max_moves:
        changed = False
        for rid in list(out):
            plan = out[rid]
            for t in plan.stops:
                k = plan.stops.index(t)
                without = replace(plan, stops=plan.stops[:k] + plan.stops[k + 1 :])
                gain = _travel(plan, tasks, travel) - _travel(without, tasks, travel)
                best: Bid | None = None
                for oid, other in out.items():
                    if oid == rid:
                        continue
                    b = bid(other, tasks[t], tasks, now, travel)
                    if (
                        b.feasible
                        and b.marginal_travel < gain - 1e-6
                        and (best is None or b.marginal_travel < best.marginal_travel)
                    ):
                        best = b
                if best is not None:
                    out[rid] = without
                    out[best.robot] = assign(out[best.robot], best, tasks, now, travel)
                    moves += 1
                    changed = True
                    break
    return out, moves


def _travel(plan: RobotPlan, tasks: Mapping[str, Task], travel: Travel) -> float:
    return route_travel(plan.point, _visits(plan, tasks), travel, plan.home)
