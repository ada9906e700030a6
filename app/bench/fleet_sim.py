"""K robots serving one VRPTW instance's customers as visit tasks, in continuous time.

Robots start at the depot, move at speed 1 on straight lines and spend the customer's
service time there. Each robot holds a :class:`~app.fleet.allocation.RobotPlan` (the fleet
service's own data): where and when it is next free, and its open stops in order. A robot
commits to its first stop when it leaves for it (it does not turn round part-way) and then
no one can take that task from it; everything after it may be re-planned.

Events are the request instants (``offline``: every task at 0; ``online``: each at its
ready time, deadline = due time in both) and, while some task waits unassigned in the pool,
the instants a robot becomes free. At each event the policy runs (its wall and CPU time per
award, and per event with new requests, are recorded); then a task in the pool that no
robot can reach by its deadline any more is dropped (missed). A robot arriving after a
deadline makes that task late (missed too; the allocation never plans one). ``travel`` sums
every leg driven plus each robot's return to the depot at the end (offline the plans close
at the depot; online they are open, as in the fleet service).
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field, replace
from enum import StrEnum
from typing import Protocol

from app.bench.vrptw import VrptwInstance
from app.fleet.allocation import RobotPlan, Task
from app.fleet.routes import EPS, Point

travel_s = math.dist


class Reading(StrEnum):
    OFFLINE = "offline"
    ONLINE = "online"


@dataclass
class Fleet:
    """What a policy sees and changes at an event."""

    now: float
    plans: dict[str, RobotPlan]
    tasks: dict[str, Task]
    """Every requested task not yet completed or dropped (committed ones included)."""
    pool: list[str]
    """Requested tasks that no robot holds yet, in request order."""
    depot: Point
    award_ms: list[float] = field(default_factory=list)
    award_cpu_ms: list[float] = field(default_factory=list)
    improve_ms: list[float] = field(default_factory=list)
    """Wall time of each improvement (abbra-fleet: exchanges and neighbourhood
    re-auctions after a batch of requests)."""
    request_ms: list[float] = field(default_factory=list)
    request_cpu_ms: list[float] = field(default_factory=list)
    """Wall and CPU time of the policy's whole answer to each event that brings new
    requests (awards and any improvement: what a request waits for; for PyVRP one solve)."""

    def idle(self) -> list[str]:
        return [r for r, p in self.plans.items() if not p.stops and p.free_at <= self.now + EPS]

    def timer(self) -> Callable[[], None]:
        """Call the returned function after each award: it records the time since the
        previous call (or since :meth:`timer`)."""
        last = [time.perf_counter(), time.thread_time()]

        def tick() -> None:
            w, c = time.perf_counter(), time.thread_time()
            self.award_ms.append((w - last[0]) * 1e3)
            self.award_cpu_ms.append((c - last[1]) * 1e3)
            last[0], last[1] = w, c

        return tick


class FleetPolicy(Protocol):
    name: str

    def decide(self, fleet: Fleet, new: list[str]) -> None:
        """Called at every event with the ids of the tasks requested now (added to
        ``fleet.pool`` already); it moves tasks from the pool into plans."""
        ...


@dataclass
class FleetResult:
    name: str
    klass: str
    tasks: int
    robots: int
    missed: int = 0
    served: int = 0
    """Tasks completed on time."""
    late: int = 0
    dropped: int = 0
    travel: float = 0.0
    best_known: float | None = None
    award_ms: list[float] = field(default_factory=list)
    award_cpu_ms: list[float] = field(default_factory=list)
    improve_ms: list[float] = field(default_factory=list)
    request_ms: list[float] = field(default_factory=list)
    request_cpu_ms: list[float] = field(default_factory=list)
    robots_used: int = 0
    wall_s: float = 0.0

    @property
    def travel_ratio(self) -> float | None:
        if self.best_known is None or self.best_known <= 0:
            return None
        return self.travel / self.best_known

    def to_dict(self) -> dict[str, object]:
        ms = sorted(self.award_ms)
        return {
            "name": self.name,
            "class": self.klass,
            "tasks": self.tasks,
            "robots": self.robots,
            "robots_used": self.robots_used,
            "missed": self.missed,
            "served": self.served,
            "late": self.late,
            "travel": round(self.travel, 4),
            "best_known": self.best_known,
            "travel_ratio": None if self.travel_ratio is None else round(self.travel_ratio, 5),
            "awards": len(ms),
            "decision_ms_median": round(ms[len(ms) // 2], 4) if ms else 0.0,
            "decision_ms_max": round(ms[-1], 3) if ms else 0.0,
            "wall_s": round(self.wall_s, 3),
        }


def simulate(
    inst: VrptwInstance, policy: FleetPolicy, reading: Reading | str, robots: int | None = None
) -> FleetResult:
    """Run ``policy`` on ``inst`` with ``robots`` robots (default: the file's K)."""
    reading = Reading(reading)
    k = robots or inst.robots
    t_start = time.perf_counter()
    all_tasks = {
        str(i + 1): Task(str(i + 1), inst.points[i], inst.due[i], inst.service[i])
        for i in range(inst.n_tasks)
    }
    req = {t: (0.0 if reading is Reading.OFFLINE else inst.ready[int(t) - 1]) for t in all_tasks}
    future = sorted(all_tasks, key=lambda t: (req[t], all_tasks[t].deadline, int(t)))
    # offline the routes close at the depot (every task is known: the return leg is part of
    # the plan); online a robot plans open routes, as in the fleet service (it stays where
    # its last task is, ready for the next request); the return is driven at the end either way
    home = inst.depot if reading is Reading.OFFLINE else None
    plans = {f"r{j}": RobotPlan(f"r{j}", inst.depot, 0.0, (), home=home) for j in range(k)}
    fleet = Fleet(0.0, plans, {}, [], inst.depot)
    res = FleetResult(inst.name, inst.klass, inst.n_tasks, k, best_known=inst.best_known)
    used: set[str] = set()
    fi = 0

    def advance(until: float) -> None:
        """Robots leave for their first stops at every instant before ``until``."""
        for rid, p in list(fleet.plans.items()):
            while p.stops and p.free_at < until - EPS:
                t = fleet.tasks[p.stops[0]]
                leg = travel_s(p.point, t.point)
                arrive = p.free_at + leg
                res.travel += leg
                used.add(rid)
                if arrive > t.deadline + EPS:
                    res.late += 1
                else:
                    res.served += 1
                del fleet.tasks[t.id]
                p = replace(p, point=t.point, free_at=arrive + t.service, stops=p.stops[1:])
            fleet.plans[rid] = p

    while True:
        next_req = req[future[fi]] if fi < len(future) else math.inf
        nxt = next_req
        if fleet.pool:  # the next instant a robot is free again (after its next stop)
            nxt = min([nxt, *(_next_free(p, fleet) for p in fleet.plans.values())])
        if math.isinf(nxt):
            break
        advance(nxt)
        fleet.now = nxt
        for rid, p in fleet.plans.items():
            if not p.stops and p.free_at < nxt:
                fleet.plans[rid] = replace(p, free_at=nxt)  # idle: it waited here
        new: list[str] = []
        while fi < len(future) and req[future[fi]] <= nxt + EPS:
            t = future[fi]
            fleet.tasks[t] = all_tasks[t]
            fleet.pool.append(t)
            new.append(t)
            fi += 1
        w0, c0 = time.perf_counter(), time.thread_time()
        policy.decide(fleet, new)
        if new:
            fleet.request_ms.append((time.perf_counter() - w0) * 1e3)
            fleet.request_cpu_ms.append((time.thread_time() - c0) * 1e3)
        _drop_unreachable(fleet, res)
    advance(math.inf)
    for t in fleet.pool:
        del fleet.tasks[t]
    res.dropped += len(fleet.pool)
    fleet.pool.clear()
    for p in fleet.plans.values():
        res.travel += travel_s(p.point, inst.depot)
    res.missed = res.dropped + res.late
    res.award_ms = fleet.award_ms
    res.award_cpu_ms = fleet.award_cpu_ms
    res.improve_ms = fleet.improve_ms
    res.request_ms = fleet.request_ms
    res.request_cpu_ms = fleet.request_cpu_ms
    res.robots_used = len(used)
    res.wall_s = time.perf_counter() - t_start
    return res


def _next_free(p: RobotPlan, fleet: Fleet) -> float:
    """When robot ``p`` is next free: after the stop it is on, else after its first stop
    (``inf`` when it stands idle)."""
    if p.free_at > fleet.now + EPS:
        return p.free_at
    if not p.stops:
        return math.inf
    t = fleet.tasks[p.stops[0]]
    return p.start(fleet.now) + travel_s(p.point, t.point) + t.service


def _drop_unreachable(fleet: Fleet, res: FleetResult) -> None:
    keep: list[str] = []
    for tid in fleet.pool:
        t = fleet.tasks[tid]
        soonest = min(p.start(fleet.now) + travel_s(p.point, t.point) for p in fleet.plans.values())
        if soonest > t.deadline + EPS:
            del fleet.tasks[tid]
            res.dropped += 1
        else:
            keep.append(tid)
    fleet.pool[:] = keep
