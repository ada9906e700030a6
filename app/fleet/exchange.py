"""Moves between robots that the fleet makes when it has time, never making an on-time task
late: re-auctioning a task its holder would gladly give away (relocate), swapping the
tails of two routes (2-opt*), and making room for a task nobody can take (ejection: a
robot gives one of its tasks to another so the newcomer fits). Pure: no I/O, no clock.
"""

from __future__ import annotations

import math
import random
from collections.abc import Mapping, Sequence
from dataclasses import replace
from typing import TYPE_CHECKING

from app.fleet.routes import (
    INF,
    Route,
    Travel,
    arrivals,
    best_tail_swap,
    improve,
    route_travel,
)
from app.fleet.schedule import Bid, RobotPlan, Task, assign, bid, visits

if TYPE_CHECKING:
    from app.fleet.allocation import AwardRule


def _travel(plan: RobotPlan, tasks: Mapping[str, Task], travel: Travel) -> float:
    return route_travel(plan.point, visits(plan, tasks), travel, plan.home)


def plan_cost(
    plan: RobotPlan,
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    eta_weight: float = 0.0,
) -> float:
    """What the re-auctions minimise for one robot: its route's travel plus ``eta_weight``
    times the sum of its stops' waiting (arrival minus ``now``). The second term prefers
    plans that serve tasks sooner, which spreads work over the robots and keeps them near
    where the next requests come from; 0 is travel alone (all tasks known at once)."""
    cost = _travel(plan, tasks, travel)
    if eta_weight and plan.stops:
        arr = arrivals(plan.point, plan.start(now), visits(plan, tasks), travel)
        cost += eta_weight * (sum(arr) - now * len(arr))
    return cost


def _route(plan: RobotPlan, tasks: Mapping[str, Task], now: float) -> Route:
    return Route(plan.point, plan.start(now), visits(plan, tasks), plan.home)


def relocate_pass(
    out: dict[str, RobotPlan], tasks: Mapping[str, Task], now: float, travel: Travel
) -> int:
    """One sweep: every task moves to the robot whose bid undercuts what its holder saves
    by giving it away (``out`` is changed in place); returns the number of moves."""
    moves = 0
    for rid in list(out):
        k = 0
        while k < len(out[rid].stops):
            plan = out[rid]
            t = plan.stops[k]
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
            if best is None:
                k += 1
                continue
            out[rid] = without
            out[best.robot] = assign(out[best.robot], best, tasks, now, travel)
            moves += 1
    return moves


def tail_swap_pass(
    out: dict[str, RobotPlan], tasks: Mapping[str, Task], now: float, travel: Travel
) -> int:
    """One sweep of 2-opt* over every pair of robots (in place); returns the moves."""
    moves = 0
    ids = list(out)
    for x in range(len(ids)):
        for y in range(x + 1, len(ids)):
            a, b = out[ids[x]], out[ids[y]]
            if not a.stops and not b.stops:
                continue
            got = best_tail_swap(_route(a, tasks, now), _route(b, tasks, now), travel)
            if got is None:
                continue
            _, i, j = got
            out[a.robot] = _tidy(replace(a, stops=a.stops[:i] + b.stops[j:]), tasks, now, travel)
            out[b.robot] = _tidy(replace(b, stops=b.stops[:j] + a.stops[i:]), tasks, now, travel)
            moves += 1
    return moves


def _tidy(plan: RobotPlan, tasks: Mapping[str, Task], now: float, travel: Travel) -> RobotPlan:
    if len(plan.stops) < 2:
        return plan
    order = improve(plan.point, plan.start(now), visits(plan, tasks), travel, plan.home)
    return replace(plan, stops=tuple(plan.stops[i] for i in order))


def empty_route_pass(
    out: dict[str, RobotPlan],
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel,
    *,
    max_stops: int = 12,
) -> int:
    """Try to hand every task of a lightly loaded robot to the others (its whole route
    goes, and with it the trip out and back); kept when it lowers the total travel.
    Returns the number of routes emptied."""
    moves = 0
    for rid in sorted(out, key=lambda r: len(out[r].stops)):
        plan = out[rid]
        if not plan.stops or len(plan.stops) > max_stops:
            continue
        trial = {r: p for r, p in out.items() if r != rid}
        ok = True
        for t in sorted(plan.stops, key=lambda x: tasks[x].deadline):
            best: Bid | None = None
            for other in trial.values():
                b = bid(other, tasks[t], tasks, now, travel)
                if b.feasible and (best is None or b.marginal_travel < best.marginal_travel):
                    best = b
            if best is None:
                ok = False
                break
            trial[best.robot] = assign(trial[best.robot], best, tasks, now, travel)
        if not ok:
            continue
        emptied = replace(plan, stops=())
        before = sum(_travel(p, tasks, travel) for p in out.values())
        after = sum(_travel(p, tasks, travel) for p in trial.values())
        after += _travel(emptied, tasks, travel)
        if after < before - 1e-6:
            out.update(trial)
            out[rid] = emptied
            moves += 1
    return moves


def rebalance(
    plans: Mapping[str, RobotPlan],
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    *,
    max_rounds: int = 20,
) -> tuple[dict[str, RobotPlan], int]:
    """Relocate and 2-opt* sweeps until one finds nothing (at most ``max_rounds``); returns
    the new plans and the number of moves. Every move lowers the total travel."""
    out = dict(plans)
    moves = 0
    for _ in range(max_rounds):
        got = relocate_pass(out, tasks, now, travel) + tail_swap_pass(out, tasks, now, travel)
        got += empty_route_pass(out, tasks, now, travel)
        moves += got
        if not got:
            break
    return out, moves


def reauction_neighbourhood(
    plans: Mapping[str, RobotPlan],
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
    *,
    unplaced: Sequence[str] = (),
    iterations: int = 100,
    seed: int = 0,
    size: tuple[int, int] = (5, 15),
    tidy: bool = True,
    eta_weight: float = 0.0,
    near: int | None = None,
    rule: AwardRule | None = None,
    keep_held: bool = False,
) -> tuple[dict[str, RobotPlan], list[str]]:
    """Ruin and recreate, as re-auctions: take a task and its nearest neighbours off their
    robots, auction them again (with the ``unplaced`` ones) and keep the result when it
    leaves fewer tasks unplaced, or as many at a lower :func:`plan_cost` (travel, plus
    ``eta_weight`` times the summed waiting of the tasks). ``iterations`` rounds, a seeded
    generator (the same seed gives the same plans). ``near``: only the robots that held
    the pulled tasks, the ``near`` others closest to the neighbourhood and the closest to
    each unplaced task bid (``None``: every robot). ``rule``: the recreate's award rule
    (default :class:`~app.fleet.allocation.AwardRule`'s). ``keep_held``: at as many
    unplaced, they must be the same tasks (a held task gives way only to two waiting
    ones); else a held task may swap with a waiting one that costs less. Returns the
    plans and the tasks still unplaced."""
    from app.fleet.allocation import AwardRule, auction  # the fleet's own auction recreates

    award_rule = AwardRule() if rule is None else rule

    rng = random.Random(seed)
    out = dict(plans)
    left = list(unplaced)

    costs = {r: plan_cost(p, tasks, now, travel, eta_weight) for r, p in out.items()}
    cost = sum(costs.values())
    held = [t for p in out.values() for t in p.stops]
    if not held:
        return out, left
    for _ in range(iterations):
        held = [t for p in out.values() for t in p.stops]
        if not held:
            break
        # half the time around a task nobody could take (make room where it is needed)
        around_waiting = bool(left) and rng.random() < 0.5
        pick = rng.choice(left) if around_waiting else rng.choice(held)
        centre = tasks[pick].point
        q = min(len(held), rng.randint(*size))
        pulled = set(sorted(held, key=lambda t: travel(centre, tasks[t].point))[:q])
        bidders = _bidders(out, pulled, centre, [tasks[t].point for t in left], near, tasks, travel)
        stripped = {
            r: p if pulled.isdisjoint(p.stops) else replace(p, stops=_without(p.stops, pulled))
            for r, p in out.items()
            if r in bidders
        }
        todo = [tasks[t] for t in rng.sample(sorted(pulled), len(pulled))]
        waiting = [tasks[t] for t in left]
        # the auction awards the largest regret first, ties in the order offered: around a
        # waiting task the waiting ones go first, so a held task may give way to two of them
        todo = waiting + todo if around_waiting and keep_held else todo + waiting
        res = auction(stripped, todo, tasks, now, travel, award_rule, local=False, deep=False)
        changed = {
            r: (_tidy(p, tasks, now, travel) if tidy and p is not stripped[r] else p)
            for r, p in res.plans.items()
            if p is not out[r]
        }
        new_costs = {r: plan_cost(p, tasks, now, travel, eta_weight) for r, p in changed.items()}
        new_cost = cost + sum(new_costs.values()) - sum(costs[r] for r in changed)
        # fewer waiting, or as many (with keep_held the same ones) at a lower cost
        fewer = len(res.unplaced) < len(left)
        same = len(res.unplaced) == len(left) and (not keep_held or set(res.unplaced) <= set(left))
        if fewer or (same and new_cost < cost - 1e-6):
            out = {**out, **changed}
            costs.update(new_costs)
            left, cost = list(res.unplaced), new_cost
    return out, left


def _without(stops: tuple[str, ...], pulled: set[str]) -> tuple[str, ...]:
    return tuple(t for t in stops if t not in pulled)


def _bidders(
    plans: Mapping[str, RobotPlan],
    pulled: set[str],
    centre: tuple[float, float],
    waiting: Sequence[tuple[float, float]],
    near: int | None,
    tasks: Mapping[str, Task],
    travel: Travel,
) -> set[str]:
    """The robots that bid in one neighbourhood re-auction (see ``near`` above)."""
    holders = {r for r, p in plans.items() if not pulled.isdisjoint(p.stops)}
    if near is None or len(plans) <= len(holders) + near:
        return set(plans)
    others = [r for r in plans if r not in holders]

    def gap(r: str, q: tuple[float, float]) -> float:
        p = plans[r]
        return min([travel(q, p.point), *(travel(q, tasks[t].point) for t in p.stops)])

    out = holders | set(sorted(others, key=lambda r: (gap(r, centre), r))[:near])
    for q in waiting:
        out.add(min(others, key=lambda r: (gap(r, q), r)))
    return out


def eject(
    plans: Mapping[str, RobotPlan],
    task: Task,
    tasks: Mapping[str, Task],
    now: float,
    travel: Travel = math.dist,
) -> dict[str, RobotPlan] | None:
    """Make room for ``task`` that no robot can take as it is: some robot gives one of its
    open tasks to another robot (or to itself, re-inserted after the newcomer) so that
    everything fits; the cheapest such pair of moves, or ``None``. ``tasks`` must hold
    ``task``."""
    best: tuple[float, dict[str, RobotPlan]] | None = None
    base = {rid: _travel(p, tasks, travel) for rid, p in plans.items()}
    for rid, plan in plans.items():
        for k, y in enumerate(plan.stops):
            without = replace(plan, stops=plan.stops[:k] + plan.stops[k + 1 :])
            got = bid(without, task, tasks, now, travel)
            if not got.feasible:
                continue
            with_x = assign(without, got, tasks, now, travel, local=False)
            cost_x = _travel(with_x, tasks, travel) - base[rid]
            for oid, other in plans.items():
                target = with_x if oid == rid else other
                b = bid(target, tasks[y], tasks, now, travel)
                if not b.feasible:
                    continue
                total = cost_x + b.marginal_travel
                if best is not None and total >= best[0]:
                    continue
                new = dict(plans)
                new[rid] = with_x
                new[oid] = assign(target, b, tasks, now, travel)
                best = (total, new)
    return None if best is None else best[1]


__all__ = [
    "INF",
    "eject",
    "empty_route_pass",
    "plan_cost",
    "reauction_neighbourhood",
    "rebalance",
    "relocate_pass",
    "tail_swap_pass",
]
