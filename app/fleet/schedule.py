"""A robot's predicted schedule and its bid for one more task (pure: no clock, no I/O).

The agent keeps its open tasks in the order it plans to serve them (each new task goes where
its bid said: the cheapest insertion). :func:`predict` rolls that order out from where the
robot is now (travel seconds between places come from the caller: the robot's own map and
speed) and gives every task its predicted completion; :func:`quote` is the bid: the place
for the new task that adds the least travel while no deadline is missed, or, when there is
no such place, the one that completes it earliest, marked infeasible.

Times are robot seconds; a task with no known place (``point is None``: an object nobody has
seen) has no prediction and is planned last.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass

Point = tuple[float, float]
Travel = Callable[[Point, Point], float]
EPS = 1e-6


@dataclass(frozen=True, slots=True)
class Stop:
    task_id: str
    point: Point | None
    deadline_t: float = math.inf


@dataclass(frozen=True, slots=True)
class Quote:
    position: int
    eta_t: float | None
    marginal_s: float | None
    feasible: bool


def predict(
    start: Point, now_t: float, stops: Sequence[Stop], travel: Travel
) -> list[float | None]:
    """Predicted completion of every stop, in order (``None`` past an unknown place)."""
    out: list[float | None] = []
    t = now_t
    here: Point | None = start
    for stop in stops:
        if stop.point is None or here is None:
            out.append(None)
            here = None
            continue
        t += travel(here, stop.point)
        out.append(t)
        here = stop.point
    return out


def _misses(etas: Sequence[float | None], stops: Sequence[Stop]) -> int:
    return sum(
        1 for e, s in zip(etas, stops, strict=True) if e is not None and e > s.deadline_t + EPS
    )


def _travel_of(start: Point, stops: Sequence[Stop], travel: Travel) -> float:
    total, here = 0.0, start
    for stop in stops:
        if stop.point is None:
            break
        total += travel(here, stop.point)
        here = stop.point
    return total


def quote(start: Point, now_t: float, stops: Sequence[Stop], new: Stop, travel: Travel) -> Quote:
    """Where ``new`` would go in ``stops`` and what that predicts (the agent's bid).

    Feasible: ``new`` and every stop that was on time stay on time. Among feasible places the
    least added travel wins (ties: the earlier place); with none, the earliest completion.
    """
    if new.point is None:
        return Quote(len(stops), None, None, True)
    base_misses = _misses(predict(start, now_t, stops, travel), stops)
    base_travel = _travel_of(start, stops, travel)
    known = sum(1 for s in stops if s.point is not None)
    best: tuple[float, int, float] | None = None  # (added travel, position, eta)
    earliest: tuple[float, int, float] | None = None
    for k in range(known + 1):
        seq = [*stops[:k], new, *stops[k:]]
        etas = predict(start, now_t, seq, travel)
        eta = etas[k]
        assert eta is not None
        added = _travel_of(start, seq, travel) - base_travel
        if earliest is None or eta < earliest[0] - EPS:
            earliest = (eta, k, added)
        ok = eta <= new.deadline_t + EPS and _misses(etas, seq) <= base_misses
        if ok and (best is None or added < best[0] - 1e-9):
            best = (added, k, eta)
    if best is not None:
        return Quote(best[1], best[2], best[0], True)
    assert earliest is not None
    return Quote(earliest[1], earliest[0], earliest[2], False)


@dataclass(frozen=True, slots=True)
class Offer:
    """One robot's answer to a bid request, as the fleet compares them."""

    robot_id: str
    eta_t: float | None
    marginal_s: float | None
    feasible: bool
    open_tasks: int = 0


#: Weight of the predicted completion (seconds from now) against the added travel: without
#: it the robot nearest a cluster of tasks would be given all of them, one after the other.
WAIT_WEIGHT = 0.5


def award(offers: Sequence[Offer], now_t: float) -> Offer | None:
    """The winning offer: feasible before infeasible. Among feasible ones the least
    ``marginal_s + WAIT_WEIGHT * (eta - now)``; among infeasible ones the earliest completion
    (the least late). Unknown figures count as infinite; ties go to fewer open tasks, then id."""

    def key(o: Offer) -> tuple[int, float, int, str]:
        eta = math.inf if o.eta_t is None else o.eta_t - now_t
        added = math.inf if o.marginal_s is None else o.marginal_s
        cost = added + WAIT_WEIGHT * eta if o.feasible else eta
        return (0 if o.feasible else 1, round(cost, 6), o.open_tasks, o.robot_id)

    return min(offers, key=key) if offers else None
