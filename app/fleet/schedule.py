"""A robot's side of the fleet auction: its plan, its predicted schedule, its bid.

A :class:`RobotPlan` is what an agent holds (where and when it is next free, its open stops
in order); :func:`predict` rolls it out into a :class:`Schedule` (arrival, ETA and slack per
stop); :func:`bid` prices a new task against it (the cheapest place that keeps every on-time
task on time, or ABBRA-plus's own rollouts of the whole plan when ``deep``); :func:`assign`
gives the plan after an award, improved locally. Pure: no I/O, no clock; see
:mod:`app.fleet.allocation` for the fleet's side and the API summary.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, replace

from app.fleet.routes import (
    EPS,
    INF,
    Point,
    Travel,
    Visit,
    arrivals,
    best_insertion,
    improve,
    route_travel,
    slack_suffix,
)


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


def visits(plan: RobotPlan, tasks: Mapping[str, Task]) -> list[Task]:
    return [tasks[t] for t in plan.stops]


@dataclass(frozen=True, slots=True)
class Prepared:
    """A plan's arrival times and slack, computed once for many bids on it."""

    seq: list[Task]
    t0: float
    arrive: list[float]
    suffix: list[float]


def prepare(
    plan: RobotPlan, tasks: Mapping[str, Task], now: float, travel: Travel = math.dist
) -> Prepared:
    seq = visits(plan, tasks)
    t0 = plan.start(now)
    arr = arrivals(plan.point, t0, seq, travel)
    return Prepared(seq, t0, arr, slack_suffix(arr, seq))


def predict(
    plan: RobotPlan, tasks: Mapping[str, Task], now: float, travel: Travel = math.dist
) -> Schedule:
    """The robot's predicted schedule: its stops served in plan order from its free point."""
    seq = visits(plan, tasks)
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
    prepared: Prepared | None = None,
) -> Bid:
    """The robot's bid for ``task`` given its plan (``tasks`` holds its open tasks;
    ``prepared``: :func:`prepare` of this plan, to share between many bids)."""
    pre = prepared or prepare(plan, tasks, now, travel)
    seq, t0, arr = pre.seq, pre.t0, pre.arrive
    busy = (arr[-1] + seq[-1].service if seq else t0) - now
    ins = best_insertion(
        plan.point, t0, seq, task, travel, plan.home, arrive=arr, suffix=pre.suffix
    )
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
    seq = [allt[t] for t in ids]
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
        seq = [tasks[t] for t in stops]
        order = improve(plan.point, plan.start(now), seq, travel, plan.home)
        stops = tuple(stops[i] for i in order)
    return replace(plan, stops=stops)
